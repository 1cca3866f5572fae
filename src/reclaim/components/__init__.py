"""Component instance segmentation: the parts of an opened drive (and graphics card) as masks.

* :mod:`~reclaim.components.taxonomy`: the classes (drive and graphics card), colours, descriptions.
* :mod:`~reclaim.components.model`: torchvision Mask R-CNN on an FPN over ImageNet EfficientNet-Lite0.
* :mod:`~reclaim.components.segmenter`: :class:`ComponentSegmenter` (fixed internal size, masks
  pasted back at full resolution, optional tiling) -> :class:`~reclaim.scene.Component` entities.
* :mod:`~reclaim.components.data`: COCO / VIA data sets and the training augmentations.
* :mod:`~reclaim.components.training`: :func:`train_components` (fine-tuning with ``init``).

Names load lazily: ``import reclaim.components`` imports neither torch nor torchvision.

    >>> from reclaim.components import class_names
    >>> len(class_names("hdd"))
    11
"""

from __future__ import annotations

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "ComponentSegmenter": "segmenter", "paste_masks": "segmenter", "load_model": "segmenter",
    "build_model": "model", "train_components": "training", "load_dataset": "data",
    "ComponentClass": "taxonomy", "TAXONOMY": "taxonomy", "HDD_CLASSES": "taxonomy", "GPU_CLASSES": "taxonomy",
    "classes": "taxonomy", "class_names": "taxonomy", "get_class": "taxonomy", "canonical_label": "taxonomy",
    "color_of": "taxonomy",
})
