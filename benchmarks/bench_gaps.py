"""Gap detection benchmark: speed, memory and accuracy; prints one JSON line.

* ``time_150k_s``: end-to-end ``GapDetector.detect`` on a 150,000-point synthetic drive cloud
  (a random subset of a 640 x 480 render), median of 7 runs after a warm-up, with per-stage
  medians.
* ``thesis_150k_s``: a re-implementation of the thesis authors' published pipeline on the same
  cloud, as they ran it: statistical outlier removal with k = 150 over the full cloud (one k-d
  tree query per point, single thread as PCL's filter), passthrough with hand limits, Otsu on the
  raw depth (256 bins), DBSCAN (eps 6 mm, scikit-learn's default min_samples 5) on every point
  below the threshold, the hull correction with Qhull's "QJ", the 0.1 to 50 cm^3 filter. Only
  here, not in the library.
* ``peak_rss_2m_mb``: peak resident memory of a fresh process that loads a ~2,000,000-point
  cloud (a 1728 x 1296 render) and runs the detector on it (``VmHWM`` of /proc/self/status:
  ``resource.getrusage``'s ru_maxrss is carried over ``exec`` from the parent on Linux).
* ``eval``: detection rate, precision, false positives, point and volume errors on 20 held-out
  synthetic drives (seeds 5000 to 5019, never used while tuning), for the default ("auto" =
  integrated) volume, the thesis' hull correction, and the thesis pipeline (first 5 seeds).

Run: ``.venv/bin/python benchmarks/bench_gaps.py`` (about three minutes on 2 cores).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from reclaim.config import GapConfig
from reclaim.eval.gaps import AnnotatedCloud, evaluate_detections
from reclaim.gaps import GapDetector
from reclaim.scene import Gap
from reclaim.synth.clouds import make_drive_cloud

HELD_OUT = list(range(5000, 5020))


def thesis_pipeline(points: np.ndarray, roi: list[float]) -> list[Gap]:
    """The thesis' six stages as published (ROS nodes), re-implemented on numpy/scipy/sklearn."""
    from scipy.spatial import ConvexHull, QhullError, cKDTree
    from skimage.filters import threshold_otsu
    from sklearn.cluster import DBSCAN

    dist, _ = cKDTree(points).query(points, k=151, workers=1)  # SOR over the full cloud, k = 150
    mean = dist[:, 1:].mean(axis=1)
    p = points[mean <= mean.mean() + 1.0 * mean.std()]
    lo, hi = np.asarray(roi)[0::2], np.asarray(roi)[1::2]
    p = p[np.all((p >= lo) & (p <= hi), axis=1)]
    depth = p[:, 2]
    t = threshold_otsu(depth, nbins=256)
    surface = float(np.median(depth[depth <= t]))
    g = p[depth > t]
    labels = DBSCAN(eps=0.006).fit_predict(g)
    gaps = []
    for k in sorted(set(labels) - {-1}):
        c = g[labels == k]
        if len(c) < 4:
            continue
        try:
            h = ConvexHull(c, qhull_options="QJ")
            top = c[h.vertices].copy()
            top[:, 2] = surface
            h2 = ConvexHull(np.vstack([c, top]), qhull_options="QJ")
        except QhullError:
            continue
        v = h2.points[h2.vertices]
        vol = h2.volume * 1e6
        if 0.1 <= vol <= 50.0:
            gaps.append(Gap(id=f"gap_{len(gaps)}", center_xyz=(v.min(0) + v.max(0)) / 2, volume_cm3=vol,
                            n_points=len(c), volume_method="thesis"))
    return gaps


def _summary(ev) -> dict:
    return {"detection_rate": round(ev.detection_rate, 4), "precision": round(ev.precision, 4),
            "false_positives": ev.false_positives, "annotated": ev.n_annotated, "matched": ev.n_matched,
            "volume_error_median": _r(ev.volume_error["median"]), "volume_error_mean": _r(ev.volume_error["mean"]),
            "volume_error_std": _r(ev.volume_error["std"]), "volume_error_var": _r(ev.volume_error["var"], 6),
            "point_error_median": _r(ev.point_error["median"]), "point_error_mean": _r(ev.point_error["mean"]),
            "point_error_std": _r(ev.point_error["std"])}


def _r(v, nd=4):
    return None if v is None else round(float(v), nd)


_MEMORY_CHILD = r"""
import json, sys, time
import numpy as np
from reclaim.gaps import GapDetector

def hwm():  # peak resident set of this process (VmHWM; ru_maxrss survives exec on Linux)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024

pts = np.load(sys.argv[1])
base = hwm()
t = time.perf_counter()
res = GapDetector().detect(pts)
dt = time.perf_counter() - t
peak = hwm()
print(json.dumps({"n": len(pts), "gaps": len(res.gaps), "s": dt, "peak_mb": peak, "after_load_mb": base}))
"""


def main() -> None:
    rng = np.random.default_rng(0)
    sc = make_drive_cloud(HELD_OUT[0])
    idx = np.sort(rng.choice(len(sc.points), 150_000, replace=False))
    cloud = sc.points[idx]
    det = GapDetector()
    first = det.detect(cloud)
    runs = []
    for _ in range(7):
        runs.append(det.detect(cloud))
    t150 = float(np.median([r.timings["total"] for r in runs]))
    stages = {k: round(float(np.median([r.timings[k] for r in runs])), 4) for k in runs[0].timings if k != "total"}

    # the thesis pipeline, with the ROI our automatic footprint found as its hand limits
    roi = first.roi
    thesis_times = []
    for _ in range(2):
        t = time.perf_counter()
        thesis_pipeline(cloud, roi)
        thesis_times.append(time.perf_counter() - t)
    from scipy.spatial import cKDTree

    t = time.perf_counter()
    cKDTree(cloud).query(cloud, k=151, workers=1)
    thesis_sor = time.perf_counter() - t

    # memory on ~2,000,000 points, in a fresh process
    big = make_drive_cloud(HELD_OUT[0], width=1728, height=1296, fx=2700.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "big.npy")
        np.save(path, big.points)
        del big
        out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, path], capture_output=True, text=True,
                             check=True)
    mem = json.loads(out.stdout.strip().splitlines()[-1])

    # accuracy on the held-out set
    clouds = [make_drive_cloud(s) for s in HELD_OUT]
    ann = [AnnotatedCloud.from_synthetic(c) for c in clouds]
    auto = evaluate_detections([(a, det.detect(a.points)) for a in ann])
    hull_det = GapDetector(GapConfig(volume_method="hull"))
    hull = evaluate_detections([(a, hull_det.detect(a.points)) for a in ann])
    thesis = evaluate_detections([(a, thesis_pipeline(a.points, det.detect(a.points).roi)) for a in ann[:5]])
    print(json.dumps({
        "benchmark": "gaps",
        "n_points": len(cloud),
        "time_150k_s": round(t150, 4),
        "stages_150k_s": stages,
        "thesis_150k_s": round(float(np.median(thesis_times)), 3),
        "thesis_sor_150k_s": round(thesis_sor, 3),
        "speedup": round(float(np.median(thesis_times)) / t150, 1),
        "peak_rss_2m_mb": round(mem["peak_mb"], 1),
        "rss_after_loading_2m_mb": round(mem["after_load_mb"], 1),
        "time_2m_s": round(mem["s"], 3),
        "n_points_2m": mem["n"],
        "eval": {"seeds": f"{HELD_OUT[0]}-{HELD_OUT[-1]}", "auto": _summary(auto), "hull": _summary(hull),
                 "thesis_pipeline_first5": _summary(thesis)},
        "cores": os.cpu_count(),
    }))


if __name__ == "__main__":
    main()
