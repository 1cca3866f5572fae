"""Wire segmentation: UNet wire mask, wire segments (skeleton polylines, widths, cut points), datagen.

* :class:`WireSegmenter` (:mod:`reclaim.wires.segmenter`): ``segment(rgb) -> Entities[Wire]``,
  ``predict_mask(rgb) -> (H, W) float32``; loads the shipped weights once.
* :func:`wire_segments` (:mod:`reclaim.wires.segments`): mask -> Wire entities.
* :mod:`reclaim.wires.tiling`: overlapping tiles blended without seams.
* :mod:`reclaim.wires.datagen`: the thesis' heavy-augmentation generator (many samples from a
  few annotated images).
* :mod:`reclaim.wires.model`, :mod:`reclaim.wires.train`: the UNet and its training.
* :mod:`reclaim.wires.dataset`: the data-folder layout (images/, masks/, distractors/).

Names load lazily, so ``import reclaim.wires`` does not import torch.
"""

from __future__ import annotations

from .._lazy import attach

_WHERE = {
    "WireSegmenter": "segmenter", "working_scale": "segmenter",
    "wire_segments": "segments", "skeleton_graph": "segments",
    "predict_tiled": "tiling", "tile_starts": "tiling", "blend_weights": "tiling",
    "datagen": "datagen", "augment_sample": "datagen",
    "build_unet": "model", "train_wires": "train",
    "list_samples": "dataset", "write_sample": "dataset", "read_sample": "dataset",
}

__getattr__, __dir__, __all__ = attach(__name__, _WHERE)
