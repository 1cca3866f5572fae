"""Start-up time of the CLI: `reclaim --help` and `reclaim info cloud.ply` (median of 7 runs).

Prints one JSON line. Targets (issue 2): both <= 0.6 s, with no torch import.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent / "reclaim"


def _time(args: list[str], n: int = 7) -> float:
    subprocess.run([str(BIN), *args], capture_output=True, check=False)  # warm the file cache
    runs = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = subprocess.run([str(BIN), *args], capture_output=True, check=False)
        runs.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise SystemExit(f"{args}: exit {r.returncode}: {r.stderr.decode()[-300:]}")
    return statistics.median(runs)


def main() -> None:
    out = {"benchmark": "cli_startup"}
    out["help_s"] = round(_time(["--help"]), 3)
    try:
        from reclaim.io.clouds import write_ply
    except ImportError:
        write_ply = None
    if write_ply is not None:
        with tempfile.TemporaryDirectory() as d:
            p = os.path.join(d, "cloud.ply")
            write_ply(p, np.random.default_rng(0).random((150_000, 3)))
            out["info_ply_150k_s"] = round(_time(["info", p]), 3)
    out["target_s"] = 0.6
    print(json.dumps(out))


if __name__ == "__main__":
    main()
