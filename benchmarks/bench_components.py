"""Time the component segmenter at 1382x986 and 4608x3288 and print one JSON line.

    python benchmarks/bench_components.py [--threads 2] [--repeat 3] [--weights FILE] [--tile]

A drive is rendered at 1382x986 (seed pinned) and scaled up to 4608x3288 for the photo-size
case. Reported per size: the median wall-clock seconds of ``segment`` after one warm-up call,
the median CPU seconds of the process over the same calls (on a shared machine the wall clock
includes waiting for a core; CPU seconds divided by the threads is what dedicated cores would
take at best), and the number of components found; plus the peak resident memory (MB), the
threads, the 1-minute load average and the model version.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--repeat", type=int, default=3, help="timed calls per size (after one warm-up)")
    ap.add_argument("--weights", default=None, help="weights file (default: the shipped model)")
    ap.add_argument("--tile", action="store_true", help="also look at 2x2 tiles")
    ap.add_argument("--internal-size", type=int, default=None, help="longest side the network sees")
    args = ap.parse_args(argv)

    import cv2
    import numpy as np
    import torch

    from reclaim.components import ComponentSegmenter
    from reclaim.config import ComponentConfig
    from reclaim.synth.render import render_scene

    torch.set_num_threads(args.threads)
    upd = {"tile": bool(args.tile)}
    if args.weights:
        upd["weights"] = args.weights
    if args.internal_size:
        upd["internal_size"] = args.internal_size
    cfg = ComponentConfig().model_copy(update=upd)
    seg = ComponentSegmenter(cfg)
    obs, _ = render_scene(np.random.default_rng([2024, 1]), size=(1382, 986), cloud=False, stage="lid_off")
    images = {"1382x986": obs.rgb, "4608x3288": cv2.resize(obs.rgb, (4608, 3288), interpolation=cv2.INTER_CUBIC)}
    res: dict[str, object] = {"bench": "components", "model": seg.version, "threads": args.threads,
                              "internal_size": cfg.internal_size, "tile": cfg.tile}
    for name, rgb in images.items():
        seg.segment(rgb)
        walls, cpus, n = [], [], 0
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            n = len(seg.segment(rgb))
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        res[f"seconds_{name}"] = round(statistics.median(walls), 3)
        res[f"cpu_seconds_{name}"] = round(statistics.median(cpus), 3)
        res[f"components_{name}"] = n
    res["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    res["load_avg_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
