"""Stage 1: the passthrough region of interest, by hand or from the device footprint.

The depth axis convention: ``depth_axis`` names the cloud axis along which depth grows
(``"z"`` for a camera's optical frame, z forward; ``"-z"`` for a frame with z up from the
table). The other two axes span the *plane* (``a``, ``b``) in which footprints, openings and
rasters live; :func:`axis_spec` gives the indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["AxisSpec", "axis_spec", "RegionOfInterest", "passthrough", "auto_roi", "table_roi", "select_roi"]


@dataclass(frozen=True)
class AxisSpec:
    """Which cloud axis is depth and with which sign; the two plane axes."""

    index: int
    sign: float
    plane: tuple[int, int]

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Depth of each point (grows away from the sensor / into the device)."""
        return self.sign * points[:, self.index]

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) -> (N, 3) local coordinates (a, b, depth)."""
        return np.column_stack([points[:, self.plane[0]], points[:, self.plane[1]], self.depth(points)])

    def from_local(self, local: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_local`."""
        local = np.asarray(local, dtype=np.float64).reshape(-1, 3)
        out = np.empty_like(local)
        out[:, self.plane[0]] = local[:, 0]
        out[:, self.plane[1]] = local[:, 1]
        out[:, self.index] = self.sign * local[:, 2]
        return out


def axis_spec(depth_axis: str) -> AxisSpec:
    """Parse ``"x" | "y" | "z" | "-x" | "-y" | "-z"``."""
    name = depth_axis.strip().lower()
    sign = -1.0 if name.startswith("-") else 1.0
    key = name.lstrip("+-")
    if key not in ("x", "y", "z"):
        raise InputError(f"depth_axis: expected one of x, y, z, -x, -y, -z, found {depth_axis!r}")
    idx = "xyz".index(key)
    plane = tuple(i for i in range(3) if i != idx)
    return AxisSpec(idx, sign, (plane[0], plane[1]))


@dataclass(frozen=True, eq=False)
class RegionOfInterest:
    """The points kept by the passthrough and what is known about the footprint.

    Attributes:
        mask: (N,) bool, points inside the region.
        limits: [x0, x1, y0, y1, z0, z1] in the cloud frame (m); infinite where open.
        border_distance: (N,) float distance (m) of each point from the edge of the footprint
            in the plane (0 outside); the rim band near the edge gives the surface level.
        automatic: whether the footprint was found automatically.
        table_depth: depth of the table when one was found, else None.
        no_table: the automatic footprint found no table around the device (it fills the view).
        warnings: what went wrong or was assumed.
    """

    mask: np.ndarray
    limits: list[float]
    border_distance: np.ndarray
    automatic: bool
    table_depth: float | None = None
    no_table: bool = False
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n_inside(self) -> int:
        return int(np.count_nonzero(self.mask))


def passthrough(points: np.ndarray, limits: list[float] | tuple[float, ...] | np.ndarray) -> np.ndarray:
    """Boolean mask of points with ``lo <= coordinate <= hi`` on every axis.

    Args:
        points: (N, 3) float points (m).
        limits: [x0, x1, y0, y1, z0, z1] (m); use ``-inf`` / ``inf`` for an open side.

    Returns:
        (N,) bool mask.
    """
    lim = np.asarray(limits, dtype=np.float64).ravel()
    if lim.shape != (6,) or np.isnan(lim).any():
        raise InputError(f"roi: expected 6 numbers [x0, x1, y0, y1, z0, z1], found {np.asarray(limits).tolist()}")
    lo, hi = lim[0::2], lim[1::2]
    if (lo > hi).any():
        raise InputError(f"roi: every lower limit must be <= its upper limit, found {lim.tolist()}")
    return np.all((points >= lo) & (points <= hi), axis=1)


class _Grid:
    """A 2-D cell grid over the plane coordinates of a set of points."""

    def __init__(self, ab: np.ndarray, cell: float, pad: int = 1):
        self.cell = cell
        self.origin = ab.min(axis=0) - pad * cell
        ij = np.floor((ab - self.origin) / cell).astype(np.int64)
        self.shape = (int(ij[:, 1].max()) + pad + 1, int(ij[:, 0].max()) + pad + 1)
        self.flat = ij[:, 1] * self.shape[1] + ij[:, 0]

    def lookup(self, ab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ij = np.floor((ab - self.origin) / self.cell).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < self.shape[1]) & (ij[:, 1] >= 0) & (ij[:, 1] < self.shape[0])
        return np.where(ok, ij[:, 1] * self.shape[1] + ij[:, 0], 0), ok


def _border_distance(ab: np.ndarray, inside: np.ndarray, cell: float) -> np.ndarray:
    """Distance of each inside point to the edge of the filled footprint of the inside points."""
    from scipy.ndimage import binary_closing, binary_fill_holes, distance_transform_edt

    out = np.zeros(len(ab))
    if not inside.any():
        return out
    g = _Grid(ab[inside], cell, pad=2)
    occ = np.bincount(g.flat, minlength=g.shape[0] * g.shape[1]).reshape(g.shape) > 0
    foot = binary_fill_holes(binary_closing(occ, iterations=1) | occ)
    edt = distance_transform_edt(foot) * cell
    out[inside] = edt.ravel()[g.flat]
    return out


def _cell_means(g: _Grid, values: np.ndarray, fill: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per cell of ``g``: point count, occupied, mean of ``values`` (``fill`` where empty); flat arrays."""
    size = g.shape[0] * g.shape[1]
    cnt = np.bincount(g.flat, minlength=size)
    occ = cnt > 0
    mean = np.full(size, fill)
    mean[occ] = np.bincount(g.flat, weights=values, minlength=size)[occ] / cnt[occ]
    return cnt, occ, mean


def _largest_filled(dev: np.ndarray, bridge_cells: int = 0) -> np.ndarray | None:
    """The largest 8-connected region of the cell mask ``dev``, holes filled; None when empty.

    ``bridge_cells``: where the mask closed with a disc of this radius encloses a region more than
    ``_BRIDGED`` times as large, that closed mask's region is taken: a wall with an opening (the
    connector end of a 2.5" drive's casting, a notch the cloud does not see) then still encloses what
    lies inside it; then the same with a disc one and a half times as large, against the region taken
    so far. A closed wall keeps its own region, cell for cell; 0 = never closed.
    """
    from scipy.ndimage import binary_closing, binary_fill_holes, label

    def largest(mask: np.ndarray) -> np.ndarray | None:
        lab, nlab = label(mask, structure=np.ones((3, 3)))
        if nlab == 0:
            return None
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        return binary_fill_holes(lab == int(np.argmax(sizes)))

    foot = largest(dev)
    if foot is None or bridge_cells <= 0:
        return foot
    # the disc, then one and a half times it where that still encloses a region _BRIDGED times as large
    # (a 2.5" casting whose open end is wider than the first disc bridges)
    for r in (int(bridge_cells), int(round(1.5 * bridge_cells))):
        yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
        # padded, so that the closing's erosion does not eat the mask along the grid's edge
        closed = binary_closing(np.pad(dev, r + 1), structure=(xx * xx + yy * yy) <= r * r)[r + 1:-r - 1, r + 1:-r - 1]
        bridged = largest(closed)
        if bridged is not None and bridged.sum() > _BRIDGED * foot.sum():
            foot = bridged
    return foot


#: a footprint closed over openings in its walls is taken when it is this many times as large
#: (a closed rim gains only its inside corners, an open frame its whole inside)
_BRIDGED = 1.25


def _footprint_region(foot: np.ndarray, g: _Grid, keep: np.ndarray, ax: AxisSpec, cell_m: float,
                      margin_m: float) -> tuple[np.ndarray, list[float], np.ndarray, np.ndarray]:
    """Erode the footprint by ``margin_m``; the points in it (and ``keep``), the plane limits of the
    eroded footprint (depth limits open), each kept point's distance to its edge, the eroded footprint.
    """
    from scipy.ndimage import binary_erosion, distance_transform_edt

    it = int(math.ceil(margin_m / cell_m))
    if it > 0:
        foot = binary_erosion(foot, iterations=it)
    mask = foot.ravel()[g.flat] & keep
    lim = [-math.inf, math.inf] * 3
    rows, cols = np.nonzero(foot)
    if len(rows):
        lim[2 * ax.plane[0]], lim[2 * ax.plane[0] + 1] = (float(g.origin[0] + cols.min() * cell_m),
                                                          float(g.origin[0] + (cols.max() + 1) * cell_m))
        lim[2 * ax.plane[1]], lim[2 * ax.plane[1] + 1] = (float(g.origin[1] + rows.min() * cell_m),
                                                          float(g.origin[1] + (rows.max() + 1) * cell_m))
    bd = np.where(mask, (distance_transform_edt(foot) * cell_m).ravel()[g.flat], 0.0)
    return mask, lim, bd, foot


def table_roi(points: np.ndarray, heights: np.ndarray, *, depth_axis: str = "z", cell_m: float = 0.002,
              margin_m: float = 0.002, min_height_m: float = 0.008,
              clearance_m: float = 0.0015, bridge_m: float = 0.008) -> RegionOfInterest:
    """The device footprint when the table plane is known (a calibrated rig): no guessing.

    Cells of the plane grid whose mean height above the table exceeds ``min_height_m / 2`` are
    the device; its largest connected region, closed over openings in its walls (up to about 10 mm
    wide with ``bridge_m`` 8 mm), holes filled and shrunk by ``margin_m`` (also along the edge of the
    view), is the footprint. (Without the closing, the open connector end of a 2.5" drive's casting
    left its rim an open frame with nothing inside it.) Points in it more than ``clearance_m`` above the table
    are kept, so a floor just above the table (a thin 2.5" drive's bay) stays in, the table seen
    through a hole does not. A device with no table seen around it (it fills the view) is flagged
    ``no_table``.

    Args:
        points: (N, 3) finite points (m).
        heights: (N,) height of each point above the table (m), e.g. through the rig.
        depth_axis: see :func:`axis_spec`.
        cell_m: cell size of the footprint grid (m).
        margin_m: erosion of the footprint (m).
        min_height_m: least height of the device's rim above the table (m).
        clearance_m: points lower than this above the table are the table (m).
        bridge_m: radius of the closing over openings in the device's walls (m); 0 = none.
    """
    ax = axis_spec(depth_axis)
    n = len(points)
    h = np.asarray(heights, np.float64).reshape(-1)
    if h.shape != (n,):
        raise InputError(f"heights: expected {n} values (one per point), found {h.shape[0]}")
    empty = RegionOfInterest(mask=np.zeros(n, dtype=bool), limits=[-math.inf, math.inf] * 3,
                             border_distance=np.zeros(n), automatic=True,
                             warnings=("table ROI: nothing stands above the table",))
    if n < 10:
        return empty
    g = _Grid(points[:, list(ax.plane)], cell_m, pad=1)
    _, occ, cell_h = _cell_means(g, h, -np.inf)
    foot = _largest_filled((cell_h > 0.5 * min_height_m).reshape(g.shape), int(round(bridge_m / cell_m)))
    if foot is None:
        return empty
    # the device fills the view when the table seen beside it is under a tenth of the view
    occ2 = occ.reshape(g.shape)
    no_table = bool((occ2 & ~foot).sum() < 0.1 * occ2.sum())
    mask, lim, bd, foot = _footprint_region(foot, g, h > clearance_m, ax, cell_m, margin_m)
    if not foot.any():
        return empty
    warnings = ("table ROI: the device fills the view (no table seen around it)",) if no_table else ()
    return RegionOfInterest(mask=mask, limits=lim, border_distance=bd, automatic=True, no_table=no_table,
                            warnings=warnings)


def auto_roi(points: np.ndarray, *, depth_axis: str = "z", cell_m: float = 0.002,
             margin_m: float = 0.002, min_height_m: float = 0.008) -> RegionOfInterest:
    """Find the device footprint: the largest region standing above the table.

    Per 2 mm cell of the plane the mean depth is taken; Otsu's threshold on the cell depths
    splits device from table. The table is accepted when it lies at least ``min_height_m``
    deeper than the device and most of it touches the border of the view; the device is the
    largest connected region above it, with its holes filled (gaps, dropouts, an emptied bay
    are inside the footprint) and shrunk by ``margin_m`` (the side walls and mixed pixels at
    the device edge stay out). Points at the table's depth are left out.

    Args:
        points: (N, 3) finite points (m).
        depth_axis: see :func:`axis_spec`.
        cell_m: cell size of the footprint grid (m).
        margin_m: erosion of the footprint (m).
        min_height_m: least height of the device above the table (m).

    Returns:
        The region; where no table is seen (the cloud shows the device only) all points but a
        ``margin_m`` band along the edge of the view, flagged ``no_table``.
    """
    from scipy.ndimage import binary_dilation, binary_fill_holes, label
    from skimage.filters import threshold_otsu

    ax = axis_spec(depth_axis)
    n = len(points)
    everything = RegionOfInterest(mask=np.ones(n, dtype=bool), limits=[-math.inf, math.inf] * 3,
                                  border_distance=np.zeros(n), automatic=True)
    if n < 10:
        return everything
    ab = points[:, list(ax.plane)]
    d = ax.depth(points)
    g = _Grid(ab, cell_m, pad=1)
    cnt, occ, cell_depth = _cell_means(g, d, np.nan)
    vals = cell_depth[occ]
    warnings: list[str] = []
    table = None
    if len(vals) >= 8 and np.ptp(vals) > 1e-6:
        t = float(threshold_otsu(vals, nbins=256))
        deep = occ & (cell_depth > t)
        shallow = occ & ~deep
        if deep.any() and shallow.any():
            sep = float(np.median(cell_depth[deep]) - np.median(cell_depth[shallow]))
            lab, nlab = label(deep.reshape(g.shape), structure=np.ones((3, 3)))
            # the edge of the view: cells of the well-sampled region next to its outside
            dense = (cnt >= max(2.0, 0.25 * float(np.median(cnt[occ])))).reshape(g.shape)
            region = binary_fill_holes(dense)
            edge = region & binary_dilation(~region)
            border = np.unique(lab[edge])
            border = border[border > 0]
            on_border = np.isin(lab, border).sum() / max(int(deep.sum()), 1)
            if sep >= min_height_m and on_border >= 0.5:
                table = float(np.median(cell_depth[deep]))
    if table is None:
        # the device fills the view: the whole cloud less a margin along the edge of the view
        # (where the cut-off walls and mixed pixels of the frame lie)
        bd = _border_distance(ab, everything.mask, cell_m)
        mask = everything.mask & (bd > margin_m) if margin_m > 0 else everything.mask
        if not mask.any():
            mask = everything.mask
        return RegionOfInterest(mask=mask, limits=everything.limits, border_distance=np.where(mask, bd, 0.0),
                                automatic=True, no_table=True,
                                warnings=("automatic ROI: no table below the device; using the whole cloud "
                                          f"less {margin_m * 1e3:g} mm along the edge of the view",))
    d_hi = table - min_height_m / 2
    foot = _largest_filled((occ & (cell_depth < d_hi)).reshape(g.shape))
    if foot is None:
        return RegionOfInterest(mask=np.zeros(n, dtype=bool), limits=[-math.inf, math.inf] * 3,
                                border_distance=np.zeros(n), automatic=True, table_depth=table,
                                warnings=("automatic ROI: nothing stands above the table",))
    mask, lim, bd, foot = _footprint_region(foot, g, d < d_hi, ax, cell_m, margin_m)
    if not foot.any():
        warnings.append("automatic ROI: the device footprint vanished after the margin")
        for k in (2 * ax.plane[0], 2 * ax.plane[0] + 1, 2 * ax.plane[1], 2 * ax.plane[1] + 1):
            lim[k] = 0.0
    lo_d = float(d[mask].min()) if mask.any() else -math.inf
    lim[2 * ax.index], lim[2 * ax.index + 1] = sorted((ax.sign * lo_d, ax.sign * d_hi))
    return RegionOfInterest(mask=mask, limits=lim, border_distance=bd, automatic=True, table_depth=table,
                            warnings=tuple(warnings))


def select_roi(points: np.ndarray, *, roi: list[float] | None = None, auto: bool = True,
               depth_axis: str = "z", margin_m: float = 0.002, cell_m: float = 0.002,
               heights: np.ndarray | None = None) -> RegionOfInterest:
    """The region of interest: ``roi`` limits if given, else the automatic footprint or all.

    Args:
        points: (N, 3) finite points (m).
        roi: [x0, x1, y0, y1, z0, z1] (m) or None.
        auto: find the footprint automatically when ``roi`` is None.
        depth_axis: see :func:`axis_spec`.
        margin_m: footprint erosion for the automatic ROI (m).
        cell_m: footprint grid cell (m).
        heights: (N,) heights above the table (m) when the table plane is known (a rig): the
            automatic footprint is then :func:`table_roi`'s.
    """
    ax = axis_spec(depth_axis)
    if roi is not None:
        mask = passthrough(points, roi)
        ab = points[:, list(ax.plane)]
        return RegionOfInterest(mask=mask, limits=[float(v) for v in roi],
                                border_distance=_border_distance(ab, mask, cell_m), automatic=False)
    if auto and heights is not None:
        return table_roi(points, heights, depth_axis=depth_axis, cell_m=cell_m, margin_m=margin_m)
    if auto:
        return auto_roi(points, depth_axis=depth_axis, cell_m=cell_m, margin_m=margin_m)
    n = len(points)
    mask = np.ones(n, dtype=bool)
    return RegionOfInterest(mask=mask, limits=[-math.inf, math.inf] * 3,
                            border_distance=_border_distance(points[:, list(ax.plane)], mask, cell_m),
                            automatic=False)
