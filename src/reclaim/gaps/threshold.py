"""Stage 3: the surface plane and the depth threshold between surface and gap points.

* :func:`fit_surface` fits a plane ``depth = c0 + c1 * a + c2 * b`` to the rim band of the
  footprint (robustly, twice trimmed) so that a tilted device or camera does not smear the
  depth histogram; depths are then measured from it ("levelled depth").
* :func:`depth_threshold` runs Otsu, minimum, Li or Yen (scikit-image) on the histogram of the
  levelled depth, or takes a fixed value. The histogram starts 1 mm above the surface: parts
  standing on the surface cannot be gaps and must not pull the threshold. The surface level is
  the median depth of the points on the surface side (the thesis' definition). When the gap
  side is not clearly below the surface (a closed lid, a backside: one mode plus noise) the
  result says ``bimodal=False`` with the reason, and the detector reports no gaps.

    >>> rng = np.random.default_rng(1)
    >>> d = np.concatenate([rng.normal(0.35, 3e-4, 9000), rng.normal(0.356, 3e-4, 1000)])
    >>> t = depth_threshold(d, method="otsu", surface_hint=0.35)
    >>> t.bimodal, 0.3505 < t.value < 0.3555, round(t.surface, 4)
    (True, True, 0.35)
    >>> depth_threshold(rng.normal(0.35, 3e-4, 10000), method="otsu", surface_hint=0.35).bimodal
    False
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["SurfacePlane", "fit_surface", "column_median", "DepthThreshold", "depth_threshold", "METHODS"]

METHODS = ("otsu", "minimum", "li", "yen")


@dataclass(frozen=True)
class SurfacePlane:
    """``depth(a, b) = level + slope_a * (a - a0) + slope_b * (b - b0)``."""

    level: float
    slope_a: float = 0.0
    slope_b: float = 0.0
    a0: float = 0.0
    b0: float = 0.0
    n_points: int = 0
    noise: float = 0.0

    def tilt(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The plane's depth minus its level at (a0, b0)."""
        return self.slope_a * (np.asarray(a) - self.a0) + self.slope_b * (np.asarray(b) - self.b0)

    @property
    def tilt_deg(self) -> float:
        return float(np.degrees(np.arctan(np.hypot(self.slope_a, self.slope_b))))


def fit_surface(ab: np.ndarray, depth: np.ndarray, *, level: bool = True, window_m: float = 0.003,
                max_points: int = 20000, seed: int = 0, near_share: float = 0.2) -> SurfacePlane:
    """Fit the surface plane to rim points (robust: window around the median, two trims).

    Args:
        ab: (N, 2) plane coordinates of the rim points (m).
        depth: (N,) depths (m).
        level: fit the tilt; False gives a flat plane at the median depth.
        window_m: first fit only uses points within this of the median depth (m).
        max_points: fit on at most this many points (a fixed random subset).
        seed: seed of that subset.
        near_share: when at least this share of the points lies clearly above the fitted plane
            (more than ``window_m`` and 5 noise sigmas nearer), the plane is fitted again from
            them, and kept when it holds that share: the rim band of a drive whose rim is only
            2-3 mm wide lies mostly on the floor inside it, and its median is the floor.
    """
    n = len(depth)
    if n == 0:
        raise InputError("surface: no points to fit the surface plane to")
    if n > max_points:
        idx = np.random.default_rng(seed).choice(n, max_points, replace=False)
        ab, depth = ab[idx], depth[idx]
    med = float(np.median(depth))
    if not level or len(depth) < 10:
        mad = float(np.median(np.abs(depth - med))) * 1.4826
        return SurfacePlane(level=med, n_points=len(depth), noise=mad)
    a0, b0 = (float(v) for v in np.median(ab, axis=0))
    plane = _fit_from(ab, depth, med, a0, b0, window_m)
    # the band may lie mostly below a narrow rim (a floor seen just inside it): the rim is the
    # nearest level holding a fair share of the band, so refit from there when one stands clear
    res = depth - (plane.level + plane.tilt(ab[:, 0], ab[:, 1]))
    above = res < -max(window_m, 5.0 * plane.noise)
    if above.mean() >= near_share:
        nearer = _fit_from(ab, depth, float(np.median(depth[above])), a0, b0, window_m)
        if nearer.n_points >= near_share * len(depth):
            plane = nearer
    return plane


def _fit_from(ab: np.ndarray, depth: np.ndarray, med: float, a0: float, b0: float,
              window_m: float) -> SurfacePlane:
    """The trimmed plane fit started from the points within ``window_m`` of ``med``."""
    sel = np.abs(depth - med) <= window_m
    coef = np.array([med, 0.0, 0.0])
    mad = 0.0
    for _ in range(3):
        if sel.sum() < 10:
            break
        A = np.column_stack([np.ones(int(sel.sum())), ab[sel, 0] - a0, ab[sel, 1] - b0])
        coef, *_ = np.linalg.lstsq(A, depth[sel], rcond=None)
        res = depth - (coef[0] + coef[1] * (ab[:, 0] - a0) + coef[2] * (ab[:, 1] - b0))
        mad = float(np.median(np.abs(res[sel]))) * 1.4826
        sel = np.abs(res) <= max(3.0 * mad, 3e-4)
    return SurfacePlane(level=float(coef[0]), slope_a=float(coef[1]), slope_b=float(coef[2]),
                        a0=a0, b0=b0, n_points=int(sel.sum()), noise=mad)


def column_median(ab: np.ndarray, depth: np.ndarray, keep: np.ndarray, *, cell: float = 0.001,
                  window_m: float = 0.005) -> np.ndarray:
    """The median depth around each point: a median filter on the plane's depth raster.

    The kept points are rasterised in the plane (mean depth per cell; empty cells take the
    nearest cell's value), filtered with a ``window_m`` square median filter and read back
    at every point. Thresholding this instead of each point's own depth keeps noisy patches
    (reflections, 1 mm noise) from scattering "gap" points over the surface.

    Args:
        ab: (N, 2) plane coordinates (m).
        depth: (N,) depths (m).
        keep: (N,) bool, points that enter the raster (the others only read it).
        cell: raster cell (m).
        window_m: filter window (m).

    Returns:
        (N,) filtered depths.
    """
    from scipy.ndimage import distance_transform_edt, median_filter

    if not keep.any():
        return np.asarray(depth, dtype=np.float64).copy()
    origin = ab[keep].min(axis=0)
    ij = np.floor((ab - origin) / cell).astype(np.int64)
    ij[:, 0] = np.clip(ij[:, 0], 0, None)
    ij[:, 1] = np.clip(ij[:, 1], 0, None)
    kij = ij[keep]
    shape = (int(kij[:, 1].max()) + 1, int(kij[:, 0].max()) + 1)
    ij[:, 0] = np.minimum(ij[:, 0], shape[1] - 1)
    ij[:, 1] = np.minimum(ij[:, 1], shape[0] - 1)
    flat = kij[:, 1] * shape[1] + kij[:, 0]
    cnt = np.bincount(flat, minlength=shape[0] * shape[1]).reshape(shape)
    ds = np.bincount(flat, weights=depth[keep], minlength=shape[0] * shape[1]).reshape(shape)
    empty = cnt == 0
    img = np.where(empty, 0.0, ds / np.maximum(cnt, 1))
    if empty.any():
        _, (ri, ci) = distance_transform_edt(empty, return_indices=True)
        img = img[ri, ci]
    size = max(int(round(window_m / cell)) | 1, 1)
    filt = median_filter(img, size=size, mode="nearest")
    return filt[ij[:, 1], ij[:, 0]]


@dataclass(frozen=True)
class DepthThreshold:
    """The surface / gap split of the levelled depths.

    Attributes:
        value: depth beyond which a point is a gap point (m, levelled depth).
        raw: what the method returned (before ``min_threshold_depth_m``).
        method: method name or ``"fixed"``.
        surface: median depth of the surface-side points (m).
        bimodal: whether the gap side is clearly below the surface.
        reason: why not, if not.
        n_gap: points on the gap side.
        gap_depth: mean depth of the gap side below the surface (m).
    """

    value: float
    raw: float
    method: str
    surface: float
    bimodal: bool
    reason: str = ""
    n_gap: int = 0
    gap_depth: float = 0.0


def depth_threshold(depth: np.ndarray, *, method: str | float = "otsu", surface_hint: float | None = None,
                    nbins: int = 256, above_m: float = 0.001, min_threshold_depth_m: float = 0.001,
                    min_gap_depth_m: float = 0.0015, min_gap_points: int = 10,
                    max_li_points: int = 50000) -> DepthThreshold:
    """Split levelled depths into surface and gap side.

    Args:
        depth: (N,) levelled depths (m; larger = deeper).
        method: ``"otsu"``, ``"minimum"``, ``"li"``, ``"yen"`` or a fixed depth (m).
        surface_hint: the surface level from the rim (m); None = the median depth.
        nbins: histogram bins.
        above_m: the histogram starts this far above ``surface_hint`` (m).
        min_threshold_depth_m: an automatic threshold is raised to at least
            ``surface_hint + min_threshold_depth_m``.
        min_gap_depth_m: the gap side must lie this far below the surface on average.
        min_gap_points: and hold at least this many points.
        max_li_points: Li's method runs on a fixed subsample of at most this many depths.

    Returns:
        The threshold, surface level and the bimodality verdict.
    """
    from skimage.filters import threshold_li, threshold_minimum, threshold_otsu, threshold_yen

    d = np.asarray(depth, dtype=np.float64)
    if d.size == 0:
        return DepthThreshold(np.nan, np.nan, str(method), np.nan, False, "no points")
    hint = float(np.median(d)) if surface_hint is None else float(surface_hint)
    lo = hint - above_m
    vals = d[d >= lo]
    name = method if isinstance(method, str) else "fixed"
    if isinstance(method, str) and method not in METHODS:
        raise InputError(f"threshold: expected one of {', '.join(METHODS)} or a number, found {method!r}")

    def verdict(t: float, raw: float, reason: str = "") -> DepthThreshold:
        surf_side = vals[vals <= t]
        if surface_hint is not None:
            # the thesis' median of the surface side, taken near the rim's level: a hub or a
            # step inside an emptied bay lies on the surface side of a deep threshold too
            near = surf_side[np.abs(surf_side - hint) <= 3 * above_m]
            surf_side = near if len(near) >= 10 else surf_side
        surface = float(np.median(surf_side)) if len(surf_side) else hint
        gap = vals[vals > t]
        gdepth = float(gap.mean() - surface) if len(gap) else 0.0
        if not reason:
            if len(gap) < min_gap_points:
                reason = f"only {len(gap)} points below the threshold"
            elif gdepth < min_gap_depth_m:
                reason = (f"the points below the threshold lie only {gdepth * 1e3:.2f} mm below the surface "
                          f"(< {min_gap_depth_m * 1e3:.2f} mm): one mode plus noise")
        return DepthThreshold(float(t), float(raw), name, surface, not reason, reason, int(len(gap)), gdepth)

    if not isinstance(method, str):
        t = float(method)
        return verdict(t, t)
    if len(vals) < 2 or float(vals.max() - vals.min()) <= 0:
        return DepthThreshold(np.nan, np.nan, name, hint, False, "all depths equal")
    hi = float(vals.max())
    counts, edges = np.histogram(vals, bins=int(nbins), range=(lo, hi))
    centers = 0.5 * (edges[:-1] + edges[1:])
    try:
        if method == "otsu":
            raw = float(threshold_otsu(hist=(counts, centers)))
        elif method == "yen":
            raw = float(threshold_yen(hist=(counts, centers)))
        elif method == "minimum":
            raw = float(threshold_minimum(hist=(counts, centers)))
        else:
            sub = vals
            if len(sub) > max_li_points:
                sub = np.random.default_rng(0).choice(sub, max_li_points, replace=False)
            raw = float(threshold_li(sub))
    except (RuntimeError, ValueError) as exc:
        return DepthThreshold(np.nan, np.nan, name, hint, False, f"{method} threshold failed: {exc}")
    t = max(raw, hint + min_threshold_depth_m)
    return verdict(t, raw)
