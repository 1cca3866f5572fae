"""Overlapping tiles merged with weighted blending (no seams), for high-resolution inference.

:func:`tile_starts` places tiles so they cover an axis with at least the requested overlap;
:func:`blend_weights` gives each tile a weight that ramps down over the overlap (a raised
cosine, never zero); :func:`predict_tiled` runs a per-tile predictor and divides the weighted sum
by the summed weights, so a constant or linear field comes back exactly, whatever the tiling.

Example:
    >>> import numpy as np
    >>> img = np.random.default_rng(0).random((300, 500, 3), dtype=np.float32)
    >>> out = predict_tiled(lambda t: t[..., 0], img, tile=128, overlap=32)
    >>> bool(np.allclose(out, img[..., 0]))
    True
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import InputError

__all__ = ["tile_starts", "blend_weights", "predict_tiled"]


def tile_starts(n: int, tile: int, overlap: int) -> list[int]:
    """Start offsets of tiles of length ``tile`` covering ``[0, n)`` with >= ``overlap`` shared pixels.

    When ``n <= tile`` a single tile starts at 0 (the caller pads or shrinks it). The tiles
    are spread evenly, the last one ending exactly at ``n``.
    """
    if tile <= 0 or overlap < 0 or overlap >= tile:
        raise InputError(f"tiles: expected 0 <= overlap < tile, found tile {tile}, overlap {overlap}")
    if n <= tile:
        return [0]
    k = math.ceil((n - overlap) / (tile - overlap))
    k = max(k, 2)
    return [int(round(i * (n - tile) / (k - 1))) for i in range(k)]


def blend_weights(h: int, w: int, overlap: int, *, top: bool = False, bottom: bool = False,
                  left: bool = False, right: bool = False) -> np.ndarray:
    """(h, w) float32 weights of one tile: 1 inside, a raised-cosine ramp over ``overlap`` pixels.

    A side flagged ``top``/``bottom``/``left``/``right`` lies on the image border and keeps
    weight 1 up to its edge (no neighbour takes over there).
    """
    def ramp(n: int, lo: bool, hi: bool) -> np.ndarray:
        r = np.ones(n, np.float32)
        m = min(overlap, n // 2)
        if m > 0:
            t = (np.arange(m, dtype=np.float32) + 0.5) / m
            up = (0.5 - 0.5 * np.cos(np.pi * t)).astype(np.float32) * 0.999 + 0.001
            if not lo:
                r[:m] = up
            if not hi:
                r[n - m:] = up[::-1]
        return r

    return np.outer(ramp(h, top, bottom), ramp(w, left, right)).astype(np.float32)


def predict_tiled(predict: Callable[[np.ndarray], np.ndarray], image: np.ndarray, *, tile: int, overlap: int,
                  multiple: int = 1) -> np.ndarray:
    """Run ``predict`` on overlapping tiles of ``image`` and blend the outputs without seams.

    Args:
        predict: maps an (h, w, C) tile to an (h, w) float map.
        image: (H, W, C) array (any dtype ``predict`` accepts).
        tile: tile side in pixels; an image side shorter than ``tile`` gets one tile of its own
            length (rounded up to ``multiple`` by reflection padding).
        overlap: pixels shared by neighbouring tiles (blended over this width).
        multiple: every tile side is padded (by reflection) to a multiple of this (32 for a UNet).

    Returns:
        (H, W) float32 map.
    """
    H, W = image.shape[:2]
    if H == 0 or W == 0:
        raise InputError(f"image: expected a non-empty image, found {W}x{H}")
    acc = np.zeros((H, W), np.float32)
    wsum = np.zeros((H, W), np.float32)
    th, tw = min(tile, H), min(tile, W)
    ys, xs = tile_starts(H, th, min(overlap, th - 1)), tile_starts(W, tw, min(overlap, tw - 1))
    for y in ys:
        for x in xs:
            patch = image[y:y + th, x:x + tw]
            ph, pw = (-th) % multiple, (-tw) % multiple
            if ph or pw:
                mode = "reflect" if th > ph and tw > pw else "edge"
                patch = np.pad(patch, ((0, ph), (0, pw)) + ((0, 0),) * (image.ndim - 2), mode=mode)
            out = np.asarray(predict(patch), np.float32)[:th, :tw]
            wt = blend_weights(th, tw, overlap, top=y == 0, bottom=y + th >= H, left=x == 0, right=x + tw >= W)
            acc[y:y + th, x:x + tw] += out * wt
            wsum[y:y + th, x:x + tw] += wt
    return acc / wsum
