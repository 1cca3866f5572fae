"""Geometry benchmark: prints one JSON line.

Mono calibration of OpenCV's 13 sample boards (time, RMS, fx), SGBM on the Middlebury aloe pair
(time and bad-pixel rate > 2 px, ours vs OpenCV's samples/python/stereo_match.py settings), and
projecting / lifting 1,000,000 points. Median of a few runs after a warm-up; seeds pinned.

    .venv/bin/python benchmarks/bench_geometry.py
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from reclaim.config import StereoConfig
from reclaim.geometry import (
    OPENCV_SAMPLE_SGBM,
    Board,
    PinholeCamera,
    bad_pixel_rate,
    calibrate_mono,
    compute_disparity,
)


def _time(fn, repeat=3):
    fn()  # warm-up
    ts = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def main() -> None:
    data = None
    for cand in (Path(__file__).resolve().parents[1].parent / "shared" / "data", Path("/work/shared/data")):
        if (cand / "opencv-samples").is_dir():
            data = cand / "opencv-samples"
            break
    res: dict = {"bench": "geometry", "cpu_threads": cv2.getNumThreads()}
    if data is not None:
        files = [data / f"left{i:02d}.jpg" for i in range(1, 15) if i != 10]
        t, cal = _time(lambda: calibrate_mono(files, board=Board(9, 6, 0.025), fix_aspect_ratio=True))
        res.update({"mono_calib_13_s": round(t, 3), "mono_rms_px": round(cal.rms_px, 4),
                    "mono_fx": round(cal.camera.fx, 2), "mono_cx": round(cal.camera.cx, 2),
                    "mono_cy": round(cal.camera.cy, 2), "opencv_reference": {"fx": 535.92, "rms": 0.3926}})
        Lc = cv2.imread(str(data / "aloeL.jpg"))
        Rc = cv2.imread(str(data / "aloeR.jpg"))
        L, R = cv2.cvtColor(Lc, cv2.COLOR_BGR2GRAY), cv2.cvtColor(Rc, cv2.COLOR_BGR2GRAY)
        gt = cv2.imread(str(data / "aloeGT.png"), cv2.IMREAD_UNCHANGED).astype(np.float64)
        cfg = StereoConfig(num_disparities=160)
        t_ours, d_ours = _time(lambda: compute_disparity(L, R, config=cfg))
        sample = cv2.StereoSGBM_create(**OPENCV_SAMPLE_SGBM)
        # stereo_match.py's settings verbatim on its colour input, at full size
        t_cv, d_cv = _time(lambda: compute_disparity(Lc, Rc, matcher=sample))
        b_ours, b_cv = bad_pixel_rate(d_ours, gt), bad_pixel_rate(d_cv, gt)
        res.update({"aloe_size": list(L.shape[::-1]),
                    "sgbm_ours": {"config": cfg.to_dict(), "s": round(t_ours, 3),
                                  **{k: round(v, 4) for k, v in b_ours.items() if k != "n"}},
                    "sgbm_opencv_sample": {"s": round(t_cv, 3),
                                           **{k: round(v, 4) for k, v in b_cv.items() if k != "n"}},
                    "bad_definition": "bad = share of GT pixels with |d - gt| > 2 px or no estimate; "
                                      "bad_valid = over pixels with an estimate"})
    rng = np.random.default_rng(0)
    cam = PinholeCamera.from_params(535.9, 535.9, 342.3, 235.6, dist=(-0.266, -0.0386, 0.00178, -0.00028, 0.238),
                                    width=640, height=480)
    P = np.column_stack([rng.uniform(-0.3, 0.3, (1_000_000, 2)), rng.uniform(0.5, 1.0, 1_000_000)])
    t_proj, uv = _time(lambda: cam.project(P))
    t_lift, back = _time(lambda: cam.unproject(uv, P[:, 2]))
    res.update({"project_1M_s": round(t_proj, 3), "unproject_1M_s": round(t_lift, 3),
                "round_trip_max_px": float(np.abs(cam.project(back) - uv).max())})
    print(json.dumps(res))


if __name__ == "__main__":
    main()
