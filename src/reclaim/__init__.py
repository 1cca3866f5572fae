"""reclaim: state estimation for robotic e-waste disassembly.

From a top-down photo and a point cloud of an opened device reclaim finds its parts, screws,
wires and gaps, puts them into one world frame, relates them and keeps book of what changed.

Subpackages:
    scene       the data model (Observation, Rig, entities, Scene, SceneReport) and its JSON
    config      one pydantic model per block, YAML load/dump
    io          images, point clouds (PLY/PCD/NPY), calibration and annotation files
    geometry    cameras, calibration, frame graph, pixel <-> world projection
    gaps        gap detection in point clouds (passthrough, SOR, threshold, cluster, volume)
    lcd         LCD TV frame removal: range-scan edges and milling path
    synth       procedural scenes with exact ground truth
    eval        metrics (AP, mean-F, SSIM, IoU, gap matching)
    screws      Hough candidates, the screw/type classifier and the screw block
    components  instance segmentation of the parts (Mask R-CNN)
    wires       wire segmentation (UNet), wire segments and cut points
    nn          the ImageNet EfficientNet-Lite0 backbone, shipped weights, the training loop
    pipeline    the StateEstimator
    viz         overlays, report.html, scene.rrd
"""

from __future__ import annotations

import os
from importlib.metadata import PackageNotFoundError, version

# reclaim fetches nothing at run time: albumentations would otherwise ask PyPI for a newer
# version at import (and wait for the network)
os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")

try:
    __version__ = version("reclaim")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["__version__"]
