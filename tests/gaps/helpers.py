"""Synthetic clouds shared by the gap tests (half resolution: same view, a quarter of the points)."""

from __future__ import annotations

import functools

from reclaim.synth.clouds import make_drive_cloud

HALF = {"width": 320, "height": 240, "fx": 500.0}


@functools.lru_cache(maxsize=16)
def half_cloud(seed: int, variant: str = "open", frame: str = "sensor"):
    return make_drive_cloud(seed, variant=variant, frame=frame, **HALF)


@functools.lru_cache(maxsize=4)
def full_cloud(seed: int, variant: str = "open"):
    """The sensor the targets are defined for: 640 x 480 from 0.35 m."""
    return make_drive_cloud(seed, variant=variant)
