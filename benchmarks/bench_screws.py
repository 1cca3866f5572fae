"""Screw block benchmark: speed and memory of ``ScrewDetector.detect``; prints one JSON line.

* ``time_1382_s`` / ``time_4608_s``: one photo, candidates and every classification included
  (one batched pass), median of 5 runs after a warm-up, models already loaded; on a rendered
  drive at 1382 x 986 and at 4608 x 3288 (rendered at that size), with the image scale known.
* ``candidates_s`` / ``classify_s``: the two stages of the 1382 x 986 run.
* ``n_candidates``: candidates classified in that run.
* ``time_1382_drives_s``: median / slowest ``detect`` over 20 other open drives at 1382 x 986 (seeds
  424243-62, one timed run each): the cost grows with the screws whose type needs the 8 views.
* ``peak_rss_mb``: peak resident memory of this process (``VmHWM``), the 4608 x 3288 run included.
* ``torch_threads``: torch's intra-op threads.

Run: ``.venv/bin/python benchmarks/bench_screws.py`` (about two minutes on 2 cores).
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np
from _common import peak_rss_mb

from reclaim.screws import ScrewDetector
from reclaim.synth import render_scene


def _time(det, rgb, mpp, n=5):
    det.detect(rgb, mm_per_px=mpp)
    ts, parts = [], []
    for _ in range(n):
        t = time.perf_counter()
        found = det.detect(rgb, mm_per_px=mpp)
        ts.append(time.perf_counter() - t)
        parts.append(dict(det.timings, n_found=sum(s.label == "screw" for s in found)))
    return statistics.median(ts), parts[-1]


def main() -> None:
    import torch

    det = ScrewDetector()
    out = {"bench": "screws", "torch_threads": torch.get_num_threads()}
    for W, H, key in ((1382, 986, "1382"), (4608, 3288, "4608")):
        # an open drive (clamp, magnet, arm and bracket screws, empty holes and other artefacts):
        # seed 424242's random stage was an empty bay with no screw, 2 candidates
        obs, truth = render_scene(np.random.default_rng(424242), size=(W, H), stage="lid_off", cloud=False)
        mpp = float(truth.metadata["mm_per_px_table"])
        t, parts = _time(det, obs.rgb, mpp)
        out[f"time_{key}_s"] = round(t, 3)
        if key == "1382":
            out["candidates_s"] = round(parts["candidates"], 3)
            out["classify_s"] = round(parts["classify"], 3)
            out["n_candidates"] = int(parts["n_candidates"])
            out["n_screws_true"] = int(sum(sc.label == "screw" for sc in truth.screws))
            out["n_screws_found"] = int(parts["n_found"])
    ts = []
    for seed in range(424243, 424263):
        obs, truth = render_scene(np.random.default_rng(seed), size=(1382, 986), stage="lid_off", cloud=False)
        mpp = float(truth.metadata["mm_per_px_table"])
        det.detect(obs.rgb, mm_per_px=mpp)  # its own warm-up: the first pass over new sizes
        t = time.perf_counter()
        det.detect(obs.rgb, mm_per_px=mpp)
        ts.append(time.perf_counter() - t)
    out["time_1382_drives_s"] = [round(statistics.median(ts), 3), round(max(ts), 3)]
    out["peak_rss_mb"] = round(peak_rss_mb(), 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
