"""Gap detection in point clouds: where a lever or a gripper finger can enter.

The thesis' six stages, one module each, and the detector that runs them:

* :mod:`~reclaim.gaps.roi`: passthrough region of interest, by hand or from the device
  footprint; the depth-axis convention (:func:`axis_spec`).
* :mod:`~reclaim.gaps.denoise`: voxel grid and statistical outlier removal.
* :mod:`~reclaim.gaps.threshold`: surface plane and depth threshold (Otsu, minimum, Li, Yen,
  fixed) with a bimodality test.
* :mod:`~reclaim.gaps.cluster`: DBSCAN, HDBSCAN, k-means.
* :mod:`~reclaim.gaps.volume`: the thesis' hull correction, the integrated volume, the
  opening outline and the lever affordance.
* :mod:`~reclaim.gaps.detector`: :class:`GapDetector`, :func:`detect_gaps`, :class:`GapResult`.

Heavy libraries (scikit-learn, scikit-image) are imported inside the functions that use them.
"""

from __future__ import annotations

from .detector import GapDetector, GapResult, SkippedCluster, detect_gaps, small_openings
from .roi import axis_spec

__all__ = ["GapDetector", "GapResult", "SkippedCluster", "detect_gaps", "small_openings", "axis_spec"]
