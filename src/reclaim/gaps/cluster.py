"""Stage 4: clustering of the gap points (scikit-learn DBSCAN, HDBSCAN, k-means, or grid regions).

Labels are ``0..K-1`` per cluster and ``-1`` for noise, which is discarded.

    >>> rng = np.random.default_rng(0)
    >>> a = rng.normal([0, 0, 0], 0.001, (200, 3))
    >>> b = rng.normal([0.05, 0, 0], 0.001, (200, 3))
    >>> labels = cluster_points(np.vstack([a, b]), method="dbscan", eps=0.004, min_samples=5)
    >>> sorted(set(labels.tolist()))
    [0, 1]
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["cluster_points", "grid_components", "METHODS"]

METHODS = ("dbscan", "hdbscan", "kmeans", "grid")


def cluster_points(points: np.ndarray, *, method: str = "dbscan", eps: float = 0.006,
                   min_samples: int = 10, min_cluster_size: int = 15, k: int = 4,
                   seed: int = 0, cell: float = 0.001, core_cells: int = 6,
                   origin: np.ndarray | None = None) -> np.ndarray:
    """Cluster (N, 3) points; returns (N,) int labels, -1 = noise.

    Args:
        points: (N, 3) points (m).
        method: ``"dbscan"`` (eps, min_samples), ``"hdbscan"`` (min_cluster_size),
            ``"kmeans"`` (k clusters, no noise) or ``"grid"`` (connected regions of the in-plane
            grid, :func:`grid_components`: cell, core_cells, min_samples as the least points).
        eps: DBSCAN neighbourhood radius (m).
        min_samples: DBSCAN core-point neighbours.
        min_cluster_size: HDBSCAN smallest cluster.
        k: k-means clusters (clipped to the number of points).
        seed: k-means initialisation seed.
        cell: grid cell (m).
        core_cells: grid: occupied cells of a 3 x 3 block that make its centre a core (1..9).
        origin: grid: the (a, b) corner of the grid (default the points' minimum); voxel
            centroids on the voxel grid's origin fall into their own voxel's cell.
    """
    from sklearn.cluster import DBSCAN, HDBSCAN, KMeans

    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if method == "dbscan":
        labels = DBSCAN(eps=eps, min_samples=min_samples, n_jobs=-1).fit_predict(pts)
    elif method == "hdbscan":
        if n < max(min_cluster_size, 2):
            return np.full(n, -1, dtype=np.int64)
        labels = HDBSCAN(min_cluster_size=min_cluster_size, copy=True).fit_predict(pts)
    elif method == "grid":
        labels = grid_components(pts[:, :2], cell=cell, core_cells=core_cells, min_points=min_samples,
                                 origin=origin)
    elif method == "kmeans":
        kk = int(min(k, n))
        labels = KMeans(n_clusters=kk, n_init=3, random_state=seed).fit_predict(pts)
    else:
        raise InputError(f"clustering: expected one of {', '.join(METHODS)}, found {method!r}")
    return np.asarray(labels, dtype=np.int64)


def grid_components(ab: np.ndarray, *, cell: float = 0.001, core_cells: int = 6, min_points: int = 10,
                    origin: np.ndarray | None = None) -> np.ndarray:
    """Connected regions of the cells the points occupy on an in-plane grid; (N,) labels, -1 = none.

    DBSCAN on the grid's own lattice: a cell is a core when at least ``core_cells`` of the nine
    cells of its 3 x 3 block are occupied; cores connect through their eight neighbours, and an
    occupied cell that is no core joins a core it touches. With 6 a strip one cell wide (3 of 9)
    joins nothing, so two cavities meeting only through a neck one cell wide stay two; 1 is plain
    8-connectivity. It does not depend on the points' density, as DBSCAN's ``min_samples`` does
    on voxel centroids at an ``eps`` near the voxel size. Regions of fewer than ``min_points``
    points are dropped.

    >>> ab = np.array([(i, j) for i in range(5) for j in range(5)] +  # two 5 x 5 cell blocks joined
    ...               [(5, 2), (6, 2)] + [(i, j) for i in range(7, 12) for j in range(5)]) + 0.5  # by a neck
    >>> lab = grid_components(ab, cell=1.0, min_points=5)
    >>> sorted(set(lab.tolist())), int(lab[25]), int(lab[0] != lab[-1])
    ([0, 1], 0, 1)
    """
    from scipy import ndimage

    ab = np.asarray(ab, np.float64)
    if len(ab) == 0:
        return np.zeros(0, np.int64)
    if not 1 <= core_cells <= 9:
        raise InputError(f"grid clustering: core_cells must be 1..9, found {core_cells}")
    lo = ab.min(axis=0) if origin is None else np.asarray(origin, np.float64)[:2]
    ij = np.floor((ab - lo) / cell).astype(np.int64)
    ij -= ij.min(axis=0) - 1
    w, h = ij.max(axis=0) + 2
    occ = np.zeros((int(h), int(w)), bool)
    occ[ij[:, 1], ij[:, 0]] = True
    block = np.ones((3, 3), bool)
    if core_cells > 1:  # cores connect; an occupied cell beside a core takes its label
        core = occ & (ndimage.correlate(occ.astype(np.uint8), block.astype(np.uint8), mode="constant") >= core_cells)
        lab, n = ndimage.label(core, structure=block)
        lab = np.where(core, lab, np.where(occ, ndimage.grey_dilation(lab, footprint=block), 0))
    else:
        lab, n = ndimage.label(occ, structure=block)
    labels = lab[ij[:, 1], ij[:, 0]].astype(np.int64) - 1
    size = np.bincount(labels[labels >= 0], minlength=n)
    keep = size >= min_points
    remap = np.full(n + 1, -1, np.int64)
    remap[:n][keep] = np.arange(int(keep.sum()))
    return remap[labels]
