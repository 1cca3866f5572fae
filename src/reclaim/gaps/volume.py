"""Stage 5: gap volume (the thesis' hull correction and an integrated volume), opening, lever.

All functions here work in *local* coordinates ``(a, b, d)``: ``a, b`` span the plane, ``d``
is the levelled depth (larger = deeper), so the surface is the plane ``d = surface``.

* :func:`corrected_hull` (thesis): the cluster's boundary points are duplicated at the surface
  depth and the convex hull of both is the gap solid. Duplicating the vertices of the
  cluster's 3-D hull (as the thesis does) and duplicating the vertices of its 2-D hull in the
  plane give the same solid; the 2-D form also works for a flat cluster.
* :func:`integrated_volume`: the cluster is rasterised on a grid in the plane; each cell adds
  (share of its points that are gap points) x (mean depth below the surface) x (cell area);
  cells of the opening that no point saw (dropouts, reflective holes, occlusion shadows
  next to walls) take the depth of the nearest observed gap cell; cells seen as surface
  (a spindle hub inside a well) stay out. Unlike the hull it does not fill non-convex gaps.
* :func:`lever_affordance`: the widest place of the opening (largest inscribed circle),
  the rim point nearest to it and the direction from there down into the gap.

    >>> rng = np.random.default_rng(0)
    >>> ab = rng.uniform(0, 0.02, (4000, 2))          # a 20 x 20 mm pocket ...
    >>> d = 0.005 + rng.normal(0, 1e-4, 4000)          # ... 5 mm deep: 2 cm^3
    >>> pts = np.column_stack([ab, d])
    >>> round(corrected_hull(pts, surface=0.0).volume_m3 * 1e6, 1)  # the hull reaches the deepest noise
    2.1
    >>> around = rng.uniform(-0.01, 0.03, (16000, 2))    # the surface around it
    >>> around = around[~np.all((around >= 0) & (around <= 0.02), axis=1)]
    >>> round(integrated_volume(ab, d, around, cell=0.001).volume_m3 * 1e6, 2)  # random sampling: rim cells
    2.05
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "HullVolume",
    "corrected_hull",
    "IntegratedVolume",
    "integrated_volume",
    "opening_outline",
    "Lever",
    "lever_affordance",
    "orient_faces",
]


@dataclass(frozen=True, eq=False)
class HullVolume:
    """The corrected hull, or why there is none.

    Attributes:
        volume_m3: hull volume (m^3); NaN on failure.
        vertices: (V, 3) hull vertices (local coordinates).
        faces: (F, 3) triangles as indices into ``vertices``, outward oriented.
        reason: empty on success, else why the hull failed (flat, collinear, < 4 points).
    """

    volume_m3: float
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    reason: str = ""

    @property
    def ok(self) -> bool:
        return not self.reason


def orient_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Reorder each triangle of a convex hull so that its normal points outward."""
    if len(faces) == 0:
        return faces
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).copy()
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(p1 - p0, p2 - p0)
    out = (p0 + p1 + p2) / 3 - v.mean(axis=0)
    flip = np.einsum("ij,ij->i", n, out) < 0
    f[flip, 1], f[flip, 2] = f[flip, 2], f[flip, 1].copy()
    return f


def corrected_hull(points: np.ndarray, *, surface: float) -> HullVolume:
    """The thesis' volume correction: hull of the cluster plus its outline at the surface.

    Args:
        points: (N, 3) cluster points in local coordinates (a, b, depth).
        surface: surface depth (levelled, m).

    Returns:
        The hull and its volume; a failure reason for fewer than 4 points, points collinear
        in the plane, or a flat solid.
    """
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 4:
        return HullVolume(np.nan, reason=f"fewer than 4 points ({len(pts)})")
    ab = pts[:, :2]
    try:
        h2 = ConvexHull(ab)
    except QhullError:
        return HullVolume(np.nan, reason="points collinear in the plane (no opening)")
    if not h2.volume > 0:  # 2-D "volume" is the area
        return HullVolume(np.nan, reason="opening of zero area")
    top = np.column_stack([ab[h2.vertices], np.full(len(h2.vertices), surface)])
    allp = np.vstack([pts, top])
    try:
        h3 = ConvexHull(allp)
    except QhullError:
        return HullVolume(np.nan, reason="flat cluster: the hull has no volume")
    if not h3.volume > 0:
        return HullVolume(np.nan, reason="flat cluster: the hull has no volume")
    verts_idx = h3.vertices
    remap = np.full(len(allp), -1, dtype=np.int64)
    remap[verts_idx] = np.arange(len(verts_idx))
    verts = allp[verts_idx]
    faces = orient_faces(verts, remap[h3.simplices])
    return HullVolume(float(h3.volume), verts, faces)


@dataclass(frozen=True, eq=False)
class IntegratedVolume:
    """Volume integrated over the opening raster.

    Attributes:
        volume_m3: the volume (m^3).
        opening: (H, W) bool cells of the opening.
        depth: (H, W) depth below the surface per cell (m; NaN outside the opening).
        share: (H, W) share of each cell that belongs to the gap (0..1).
        origin: (2,) plane coordinates of cell (0, 0)'s corner (m).
        cell: cell size (m).
        observed_fraction: share of opening cells that held points.
    """

    volume_m3: float
    opening: np.ndarray
    depth: np.ndarray
    share: np.ndarray
    origin: np.ndarray
    cell: float
    observed_fraction: float

    @property
    def area_m2(self) -> float:
        return float(np.nansum(np.where(self.opening, self.share, 0.0)) * self.cell**2)


def integrated_volume(ab: np.ndarray, h: np.ndarray, other_ab: np.ndarray, *, cell: float = 0.001,
                      pad: int = 3, floor_ratio: float = 0.5, fill_m: float = 0.004,
                      min_per_cell: float = 6.0) -> IntegratedVolume:
    """Integrate the depth below the surface over the gap's opening.

    Per cell of the raster: the *floor* points of the gap (wall points, stacked in depth at the
    wall's place, carry no area) give the depth; the share of the cell that is gap is
    ``1 - (other points) / (points a full cell holds)``, so that a rim cell half on the
    surface counts half, whether its gap half was seen or hidden behind the wall. Unobserved
    cells next to the gap (the floor hidden by a wall seen at an angle, stereo occlusion,
    dropouts, reflective holes) join the opening through unobserved cells only, up to the
    observed surface, and take the depth of the nearest floor cell; surface seen inside (a
    spindle hub in a well) stays out. When the surface holds fewer than ``min_per_cell``
    points per cell the cell grows by 1.5 (up to three times).

    Args:
        ab: (N, 2) plane coordinates of the gap points (m).
        h: (N,) their depth below the surface (m, >= 0 for gap points).
        other_ab: (M, 2) plane coordinates of the other (surface) points near the gap.
        cell: raster cell (m).
        pad: empty cells around the cluster's box.
        floor_ratio: a gap point is a floor point when its depth is at least this share of
            the deepest point in its cell; the others lie on walls.
        fill_m: unobserved cells within this distance of the gap (through unobserved cells
            only) are occluded floor and join the opening (m).
        min_per_cell: least number of surface points per cell before the cell grows.

    Returns:
        The volume and the opening raster.
    """
    ab = np.asarray(ab, dtype=np.float64)
    h = np.clip(np.asarray(h, dtype=np.float64), 0.0, None)
    other_ab = np.asarray(other_ab, dtype=np.float64).reshape(-1, 2)
    res = None
    for _ in range(4):
        res, per_cell = _integrate(ab, h, other_ab, cell, pad, floor_ratio, fill_m)
        if per_cell >= min_per_cell:
            break
        cell *= 1.5
    assert res is not None
    return res


def _integrate(ab: np.ndarray, h: np.ndarray, other_ab: np.ndarray, cell: float, pad: int,
               floor_ratio: float, fill_m: float) -> tuple[IntegratedVolume, float]:
    from scipy.ndimage import binary_dilation, binary_fill_holes, distance_transform_edt

    origin = ab.min(axis=0) - pad * cell
    ij = np.floor((ab - origin) / cell).astype(np.int64)
    shape = (int(ij[:, 1].max()) + pad + 1, int(ij[:, 0].max()) + pad + 1)
    size = shape[0] * shape[1]
    flat = ij[:, 1] * shape[1] + ij[:, 0]
    hmax = np.zeros(size)
    np.maximum.at(hmax, flat, h)
    floor = h >= floor_ratio * hmax[flat]
    any_gap = (np.bincount(flat, minlength=size) > 0).reshape(shape)
    G = np.bincount(flat[floor], minlength=size).astype(np.float64).reshape(shape)
    Hs = np.bincount(flat[floor], weights=h[floor], minlength=size).reshape(shape)
    n_other = np.zeros(size)
    if len(other_ab):
        oij = np.floor((other_ab - origin) / cell).astype(np.int64)
        ok = (oij[:, 0] >= 0) & (oij[:, 0] < shape[1]) & (oij[:, 1] >= 0) & (oij[:, 1] < shape[0])
        n_other = np.bincount(oij[ok, 1] * shape[1] + oij[ok, 0], minlength=size).astype(np.float64)
    n_other = n_other.reshape(shape)
    occupied = G > 0
    pure_surface = (n_other > 0) & ~any_gap
    if pure_surface.sum() >= 8:
        n_full = float(np.median(n_other[pure_surface]))
    else:
        n_full = float(np.median(G[occupied])) if occupied.any() else 1.0
    unobserved = ~any_gap & (n_other == 0)
    grown = occupied
    if fill_m > 0:
        grown = binary_dilation(occupied, iterations=max(int(round(fill_m / cell)), 1),
                                mask=unobserved | occupied)
    # large holes inside the gap (a reflection) join it as a whole
    grown = grown | (binary_fill_holes(grown) & unobserved)
    ring = binary_dilation(grown, structure=np.ones((3, 3), dtype=bool)) & ~grown
    share = np.zeros(shape)
    partial = (grown | ring) & (n_other > 0)
    share[partial] = np.clip(1.0 - n_other[partial] / max(n_full, 1.0), 0.0, 1.0)
    share[grown & (n_other == 0)] = 1.0
    opening = (grown | ring) & (share > 0)
    depth = np.full(shape, np.nan)
    depth[occupied] = Hs[occupied] / G[occupied]
    fill = opening & ~occupied
    if fill.any() and occupied.any():
        _, (ri, ci) = distance_transform_edt(~occupied, return_indices=True)
        depth[fill] = depth[ri[fill], ci[fill]]
    depth[~opening] = np.nan
    share[~opening] = 0.0
    vol = float(np.nansum(share * np.nan_to_num(depth)) * cell * cell)
    n_open = int(opening.sum())
    observed = float((opening & occupied).sum() / n_open) if n_open else 0.0
    return IntegratedVolume(vol, opening, depth, share, origin, float(cell), observed), n_full


def opening_outline(opening: np.ndarray, origin: np.ndarray, cell: float) -> np.ndarray:
    """The longest outline of the opening mask as (M, 2) plane coordinates (m), closed."""
    from skimage.measure import find_contours

    if not opening.any():
        return np.zeros((0, 2))
    padded = np.pad(opening.astype(np.float64), 1)
    contours = find_contours(padded, 0.5)
    if not contours:
        return np.zeros((0, 2))
    c = max(contours, key=len)
    rows, cols = c[:, 0] - 1, c[:, 1] - 1
    return np.column_stack([origin[0] + (cols + 0.5) * cell, origin[1] + (rows + 0.5) * cell])


@dataclass(frozen=True)
class Lever:
    """A lever affordance in local coordinates.

    Attributes:
        at: (3,) contact point on the rim, at the surface (a, b, depth).
        direction: (3,) unit vector from ``at`` into the gap.
        width_m: diameter of the largest circle inscribed in the opening (m).
    """

    at: np.ndarray
    direction: np.ndarray
    width_m: float


def lever_affordance(vol: IntegratedVolume, *, surface: float) -> Lever | None:
    """Where a lever enters: the rim point nearest the widest place of the opening.

    The target is the centre of the opening's largest inscribed circle at half the local
    depth; the direction runs from the rim point to it (inward and down).
    """
    from scipy.ndimage import distance_transform_edt

    if not vol.opening.any():
        return None
    padded = np.pad(vol.opening, 1)
    edt, (ri, ci) = distance_transform_edt(padded, return_indices=True)
    r, c = np.unravel_index(int(np.argmax(edt)), edt.shape)
    width = max(2.0 * float(edt[r, c]) - 1.0, 1.0) * vol.cell
    centre = vol.origin + (np.array([c, r], dtype=np.float64) - 1 + 0.5) * vol.cell
    rim_cell = vol.origin + (np.array([ci[r, c], ri[r, c]], dtype=np.float64) - 1 + 0.5) * vol.cell
    u = rim_cell - centre
    nu = float(np.hypot(*u))
    u = u / nu if nu > 0 else np.array([1.0, 0.0])
    at_ab = centre + u * (width / 2)
    local_depth = vol.depth[r - 1, c - 1]
    local_depth = float(np.nanmedian(vol.depth)) if not np.isfinite(local_depth) else float(local_depth)
    target = np.array([centre[0], centre[1], surface + 0.5 * max(local_depth, vol.cell)])
    at = np.array([at_ab[0], at_ab[1], surface])
    dvec = target - at
    return Lever(at=at, direction=dvec / np.linalg.norm(dvec), width_m=width)
