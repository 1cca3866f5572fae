"""A local surface for multi-level devices: the envelope a lever slides on.

An opened drive is not one surface with holes: its rim, platter, magnet and floor lie at
different depths, so one plane (the thesis' surface) makes the whole interior one "gap" of a
hundred cubic centimetres or more. Here the surface is the morphological closing of the device's
top envelope with a disc (``radius_m``): it bridges every cavity narrower than about twice the
radius and follows every part wider than that, so a gap is what lies below a part's level
between parts. The renderer's ground truth uses the same definition (8 mm radius, 2 mm deep).

:class:`LocalSurface` has the interface of :class:`~reclaim.gaps.threshold.SurfacePlane`
(``tilt``, ``level``, ``noise``, ``tilt_deg``, ``slope_a``/``slope_b``), so the detector's
thresholds, clustering and volumes run unchanged on depths levelled by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["LocalSurface"]


@dataclass
class LocalSurface:
    """Depth of the local surface on a grid (depth grows into the device).

    Attributes:
        grid: (h, w) surface depth per cell (m).
        origin: (a0, b0) of cell (0, 0)'s corner (m).
        cell: cell size (m).
        level: the reference level (median surface depth) that ``tilt`` is measured from.
        noise: depth noise of the surface (m), carried over from the plane fit.
    """

    grid: np.ndarray
    origin: tuple[float, float]
    cell: float
    level: float
    noise: float = 0.0
    slope_a: float = 0.0
    slope_b: float = 0.0

    @classmethod
    def fit(cls, ab: np.ndarray, depth: np.ndarray, *, cell: float = 0.001, radius_m: float = 0.008,
            noise: float = 0.0, median_cells: int = 1) -> LocalSurface:
        """The closing of the top envelope of points (``ab`` (N, 2) m, ``depth`` (N,) m).

        ``median_cells``: side of a median filter over the envelope's cells before the closing
        (1 = none); noisy depth (speckle on specular surfaces) otherwise lifts the envelope to its
        highest outliers and the whole noisy surface comes out as a shallow gap.
        """
        ab = np.asarray(ab, np.float64)
        depth = np.asarray(depth, np.float64)
        lo = ab.min(axis=0) - 2 * cell
        idx = np.floor((ab - lo) / cell).astype(np.int64)
        w, h = idx.max(axis=0) + 3
        top = np.full((h, w), np.inf)
        np.minimum.at(top, (idx[:, 1], idx[:, 0]), depth)
        seen = np.isfinite(top)
        if not seen.all():  # unobserved cells take the nearest observed top
            _, (iy, ix) = ndimage.distance_transform_edt(~seen, return_indices=True)
            top = top[iy, ix]
        if median_cells > 1:  # speckle (a mirror platter's depth) must not lift the envelope
            top = ndimage.median_filter(top, size=int(median_cells), mode="nearest")
        r = max(1, int(round(radius_m / cell)))
        yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
        disc = (xx * xx + yy * yy) <= r * r
        # closing of the height (= -depth) is minus the opening of the depth
        surf = ndimage.grey_dilation(ndimage.grey_erosion(top, footprint=disc, mode="nearest"), footprint=disc,
                                     mode="nearest")
        level = float(np.median(surf[seen]))
        return cls(surf, (float(lo[0]), float(lo[1])), float(cell), level, float(noise))

    def depth_at(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Surface depth at plane coordinates (nearest cell, clamped to the grid)."""
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        i = np.clip(np.floor((a - self.origin[0]) / self.cell).astype(np.int64), 0, self.grid.shape[1] - 1)
        j = np.clip(np.floor((b - self.origin[1]) / self.cell).astype(np.int64), 0, self.grid.shape[0] - 1)
        return self.grid[j, i]

    def tilt(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The surface's depth minus its reference level (the plane's ``tilt``)."""
        return self.depth_at(a, b) - self.level

    @property
    def tilt_deg(self) -> float:
        return 0.0
