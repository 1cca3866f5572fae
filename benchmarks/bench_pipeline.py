"""Whole-analysis benchmark (issue 9): one JSON line.

* ``time_1382_s``: ``StateEstimator.analyze`` of a rendered 1382 x 986 drive with its 150,000-point
  cloud, every block this install has, models already loaded; median of 3 after a warm-up.
* ``time_4608_s``: the same at 4608 x 3288 (image rendered at that size, 150,000-point cloud).
* ``blocks_*``: the per-block timings of those runs (blocks run concurrently where independent).
* ``peak_rss_mb``: peak resident memory of this process (``VmHWM``); the scenes are rendered in a
  child process (rendering 4608 x 3288 alone takes ~2 GB) and loaded from a temporary file.
* ``warnings``: blocks missing from this install, and the like.

Run: ``.venv/bin/python benchmarks/bench_pipeline.py`` (a few minutes on 2 cores).
"""

from __future__ import annotations

import json
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import peak_rss_mb

from reclaim.pipeline import StateEstimator
from reclaim.synth import render_scene


def _render(W: int, H: int, path: Path) -> None:
    obs, _ = render_scene(np.random.default_rng(31337), size=(W, H), n_points=150_000, stage="lid_off")
    path.write_bytes(pickle.dumps(obs))


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--render":
        _render(*map(int, sys.argv[2].split("x")), Path(sys.argv[3]))
        return
    est = StateEstimator()
    out: dict = {"bench": "pipeline"}
    tmp = Path(tempfile.mkdtemp())
    for (W, H), key in (((1382, 986), "1382"), ((4608, 3288), "4608")):
        f = tmp / f"{key}.pkl"
        subprocess.run([sys.executable, __file__, "--render", f"{W}x{H}", str(f)], check=True)
        obs = pickle.loads(f.read_bytes())
        f.unlink()
        est.analyze(obs)
        ts, last = [], None
        for i in range(3):
            t = time.perf_counter()
            last = est.analyze(obs, timestamp=1000.0 + 400 * i)  # new primary frame each time
            ts.append(time.perf_counter() - t)
        out[f"time_{key}_s"] = round(statistics.median(ts), 3)
        out[f"blocks_{key}"] = {k: round(v, 3) for k, v in last.timings.items()}
        out["cloud_points"] = int(len(obs.cloud))
        out["warnings"] = sorted({w.split(":")[0] + ": " + w.split(":")[1][:60] for w in last.warnings})
    out["peak_rss_mb"] = round(peak_rss_mb(), 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
