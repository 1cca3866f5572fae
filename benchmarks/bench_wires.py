"""Wire segmentation benchmark: speed and memory of the shipped model; prints one JSON line.

* ``time_1382x986_s`` / ``time_4608x3288_s``: ``WireSegmenter.segment`` (resize to the working
  scale, tiled UNet, resize back, threshold, wire segments) on a rendered wire scene of that
  size, median of ``--repeat`` runs after a warm-up, with ``predict_s`` (the network part) beside it.
* ``peak_rss_mb``: peak resident memory of this process (``VmHWM``).
* ``threads``: torch CPU threads used (``--threads``, default 1: on a shared, loaded machine one
  thread is several times faster than two; on an idle laptop try 2).

Run: ``.venv/bin/python benchmarks/bench_wires.py [--threads 1] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import cv2
import numpy as np
from _common import peak_rss_mb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--weights", default=None)
    args = ap.parse_args()

    from reclaim.config import WireConfig
    from reclaim.synth.wires import render_wire_scene
    from reclaim.wires import WireSegmenter

    seg = WireSegmenter(WireConfig(weights=args.weights), threads=args.threads)
    rgb, _, _, _ = render_wire_scene(np.random.default_rng(4242), size=(1382, 986), base="hdd")
    out = {"bench": "wires", "model": seg.version, "threads": args.threads}
    for w, h in ((1382, 986), (4608, 3288)):
        img = rgb if (w, h) == (1382, 986) else cv2.resize(rgb, (w, h), interpolation=cv2.INTER_CUBIC)
        seg.segment(img)  # warm-up
        tt, tp = [], []
        n = 0
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            prob = seg.predict_mask(img)
            t1 = time.perf_counter()
            n = len(seg.segment(img, prob=prob))
            t2 = time.perf_counter()
            tt.append(t2 - t0)
            tp.append(t1 - t0)
        out[f"time_{w}x{h}_s"] = round(statistics.median(tt), 3)
        out[f"predict_{w}x{h}_s"] = round(statistics.median(tp), 3)
        out[f"segments_{w}x{h}"] = n
    out["peak_rss_mb"] = round(peak_rss_mb(), 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
