"""Procedural scenes with exact ground truth.

* :mod:`reclaim.synth.render`: ``render_scene(rng, family, ...) -> (Observation, truth Scene)``,
  the 2.5-D renderer (height-field parts with materials -> RGB, depth, masks, cloud).
* :mod:`reclaim.synth.hdd`: hard-drive layouts, the 11 classes and the disassembly stages.
* :mod:`reclaim.synth.screwheads`: the 12 head types and the artefacts, drawn from geometry.
* :mod:`reclaim.synth.materials`: textures, materials, lighting and camera effects.
* :mod:`reclaim.synth.writer`: ``SampleWriter`` (COCO, VIA, crops, masks, depth, PLY, YAML, truth).
* :mod:`reclaim.synth.clouds`: drive-like 2.5-D point clouds from a stereo-like sensor model,
  with per-point gap labels and exact gap volumes (for the gap block).

Names are loaded lazily, so ``import reclaim.synth`` stays light.
"""

from __future__ import annotations

from .._lazy import attach

_WHERE = {
    "render_scene": "render", "render": "render", "Rendered": "render", "FAMILIES": "render",
    "STAGES": "render", "LIGHTINGS": "render",
    "SampleWriter": "writer", "CATEGORIES": "writer", "CROP_CLASSES": "writer",
    "HEAD_TYPES": "screwheads", "HEAD_TYPE_NAMES": "screwheads", "HeadType": "screwheads",
    "ARTEFACT_KINDS": "screwheads", "HDD_CLASSES": "hdd", "HDD_STAGES": "hdd",
    "make_drive_cloud": "clouds", "SyntheticCloud": "clouds",
    "render_wire_scene": "wires", "WIRE_BASES": "wires", "BOARD_STAGES": "board",
}

__getattr__, __dir__, __all__ = attach(__name__, _WHERE)
