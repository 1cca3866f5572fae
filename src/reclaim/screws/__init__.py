"""Screws: candidates, classifiers and the screw block.

* :mod:`reclaim.screws.types`: the 12 head types and their bits.
* :mod:`reclaim.screws.propose`: Hough candidates and their crops.
* :mod:`reclaim.screws.dataset`: the crop folder layout (offline mode) and crops labelled from renders.
* :mod:`reclaim.screws.classify`: the EfficientNet-Lite0 crop classifier and weighted ensembles.
* :mod:`reclaim.screws.train`: the thesis' training recipe.
* :mod:`reclaim.screws.detector`: :class:`ScrewDetector`, the block the pipeline runs.

Importing this package does not import torch; loading a model does.
"""

from .classify import Ensemble, Prediction, ScrewClassifier, TypeEnsemble, sweep_threshold
from .dataset import CLASSES, CropSet, label_candidates, read_crop_folder, render_crop_dataset
from .detector import ScrewDetector, load_typer, nms_circles, rig_mm_per_px
from .propose import Candidates, circle_iou, crop_candidates, device_roi, find_candidates
from .types import HEAD_TYPES, HeadType, bit_for, head_type, slug

__all__ = ["HEAD_TYPES", "HeadType", "bit_for", "head_type", "slug", "Candidates", "find_candidates",
           "crop_candidates", "device_roi", "circle_iou", "CLASSES", "CropSet", "label_candidates",
           "read_crop_folder", "render_crop_dataset", "ScrewClassifier", "Ensemble", "TypeEnsemble", "Prediction",
           "sweep_threshold", "ScrewDetector", "load_typer", "nms_circles", "rig_mm_per_px"]
