"""Speed of the renderer (issue 3): scenes per second at 1382x986 with cloud, seconds for one
4608x3288 scene, and the peak memory of streaming scenes to disk.

Prints one JSON line. Targets: >= 2 scenes/s at 1382x986 with cloud, <= 2 s at 4608x3288, on
2 cores. The machine may be shared: ``load_avg`` is printed with the figures.

    .venv/bin/python benchmarks/bench_synth.py [--n 12] [--big 8] [--gpu 4] [--gpu-big 4] [--stream 20]

The 4608x3288 figures vary with the scene (a closed drive's lid, a card's shroud and fans cost
most), so they are the median and the slowest of several seeds.

Like ``reclaim synth``, the benchmark keeps freed memory for the next arrays
(:func:`reclaim.memory.retain_freed_memory`, ``retained_memory`` in the output); ``--fresh-memory``
leaves glibc's default, which maps and zero-fills every large array anew.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time

import numpy as np

from reclaim.memory import retain_freed_memory
from reclaim.synth.render import render_scene
from reclaim.synth.writer import SampleWriter


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=12, help="scenes at 1382x986")
    ap.add_argument("--big", type=int, default=8, help="drive scenes at 4608x3288")
    ap.add_argument("--gpu-big", type=int, default=4, help="graphics-card scenes at 4608x3288")
    ap.add_argument("--stream", type=int, default=20, help="scenes streamed to disk (all outputs)")
    ap.add_argument("--gpu", type=int, default=4, help="graphics-card scenes at 1382x986")
    ap.add_argument("--fresh-memory", action="store_true", help="leave the allocator's default (see above)")
    a = ap.parse_args()
    retained = False if a.fresh_memory else retain_freed_memory()
    render_scene(np.random.default_rng(999), size=(1382, 986))  # warm-up (imports, caches)
    t = []
    for i in range(a.n):
        t0 = time.perf_counter()
        obs, _ = render_scene(np.random.default_rng(i), size=(1382, 986))
        t.append(time.perf_counter() - t0)
        assert obs.cloud is not None
    big = []
    for i in range(a.big):
        t0 = time.perf_counter()
        render_scene(np.random.default_rng(100 + i), size=(4608, 3288))
        big.append(time.perf_counter() - t0)
    gpu_big = []
    for i in range(a.gpu_big):
        t0 = time.perf_counter()
        render_scene(np.random.default_rng(300 + i), "gpu", size=(4608, 3288))
        gpu_big.append(time.perf_counter() - t0)
    gpu = []
    for i in range(a.gpu):
        t0 = time.perf_counter()
        render_scene(np.random.default_rng(200 + i), "gpu", size=(1382, 986))
        gpu.append(time.perf_counter() - t0)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        with SampleWriter(d) as w:
            for i in range(a.stream):
                obs, truth = render_scene(np.random.default_rng([7, i]), size=(1382, 986))
                w.write(obs, truth)
                del obs, truth
        stream_s = time.perf_counter() - t0
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({
        "bench": "synth",
        "scenes_per_s_1382x986": round(1.0 / statistics.median(t), 2),
        "median_s_1382x986": round(statistics.median(t), 3),
        "min_s_1382x986": round(min(t), 3),
        "median_s_4608x3288": round(statistics.median(big), 3) if big else None,
        "min_s_4608x3288": round(min(big), 3) if big else None,
        "max_s_4608x3288": round(max(big), 3) if big else None,
        "median_s_gpu_4608x3288": round(statistics.median(gpu_big), 3) if gpu_big else None,
        "max_s_gpu_4608x3288": round(max(gpu_big), 3) if gpu_big else None,
        "median_s_gpu_1382x986": round(statistics.median(gpu), 3) if gpu else None,
        "stream_scenes_per_s_all_outputs": round(a.stream / stream_s, 2),
        "peak_rss_mb": round(rss1 / 1024, 1),
        "rss_growth_while_streaming_mb": round((rss1 - rss0) / 1024, 1),
        "retained_memory": retained,
        "cpus": os.cpu_count(),
        "load_avg": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
