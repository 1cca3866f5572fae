"""Time reclaim.io.clouds readers on fixed-seed clouds; prints ONE JSON line.

Figures (seconds, median of 5 runs after one warm-up, file already written to a temp folder,
time includes reading the bytes from disk):

* ply_binary_1m_xyz_f32: 1,000,000 points, x y z float32 (target <= 0.15 s)
* ply_binary_1m_xyz_f32_rgb: the same + red green blue uchar (target <= 0.15 s)
* ply_ascii_300k_xyz_rgb: 300,000 points, x y z float + rgb uchar, ascii (target <= 1 s)
* pcd_binary_150k / pcd_binary_compressed_150k: 150,000 points x y z float32 + rgb
  (the compressed file written by reclaim: C LZF when python-lzf is installed, else literal
  runs), plus pcd_binary_compressed_150k_pure: the pure-Python LZF decoder on that file.
* pcd_pcl_mug_307k: PCL's own table_scene_mug_stereo_textured.pcd (binary_compressed,
  640 x 480) when ../shared/data is present.

Usage: python benchmarks/bench_io_clouds.py
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from reclaim.io import _lzf, clouds


def _median_time(fn, runs: int = 5) -> float:
    fn()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return round(statistics.median(times), 4)


def main() -> None:
    rng = np.random.default_rng(20240601)
    out: dict[str, object] = {"bench": "io_clouds", "lzf_c_extension": _lzf.HAVE_C}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        n = 1_000_000
        pts = rng.normal(size=(n, 3)).astype(np.float32)
        rgb = rng.integers(0, 256, (n, 3), dtype=np.uint8)
        clouds.write_ply(d / "a.ply", pts, points_dtype="float32")
        clouds.write_ply(d / "b.ply", pts, {"rgb": rgb}, points_dtype="float32")
        out["ply_binary_1m_xyz_f32"] = _median_time(lambda: clouds.read_cloud(d / "a.ply"))
        out["ply_binary_1m_xyz_f32_rgb"] = _median_time(lambda: clouds.read_cloud(d / "b.ply"))
        m = 300_000
        clouds.write_ply(d / "c.ply", pts[:m], {"rgb": rgb[:m]}, encoding="ascii",
                         points_dtype="float32")
        out["ply_ascii_300k_xyz_rgb"] = _median_time(lambda: clouds.read_cloud(d / "c.ply"), 3)
        k = 150_000
        clouds.write_pcd(d / "d.pcd", pts[:k], {"rgb": rgb[:k]}, points_dtype="float32")
        clouds.write_pcd(d / "e.pcd", pts[:k], {"rgb": rgb[:k]}, encoding="binary_compressed",
                         points_dtype="float32")
        out["pcd_binary_150k"] = _median_time(lambda: clouds.read_cloud(d / "d.pcd"))
        out["pcd_binary_compressed_150k"] = _median_time(lambda: clouds.read_cloud(d / "e.pcd"))
        have_c = _lzf._clzf
        _lzf._clzf = None
        try:
            out["pcd_binary_compressed_150k_pure"] = _median_time(
                lambda: clouds.read_cloud(d / "e.pcd"), 3)
        finally:
            _lzf._clzf = have_c
    mug = Path(__file__).resolve().parents[2] / "shared/data/pcl-clouds/table_scene_mug_stereo_textured.pcd"
    if mug.is_file():
        out["pcd_pcl_mug_307k"] = _median_time(lambda: clouds.read_cloud(mug))
        _lzf._clzf = None
        try:
            out["pcd_pcl_mug_307k_pure"] = _median_time(lambda: clouds.read_cloud(mug), 3)
        finally:
            _lzf._clzf = have_c
    print(json.dumps(out))


if __name__ == "__main__":
    main()
