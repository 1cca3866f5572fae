"""Stage 2: voxel downsampling and statistical outlier removal (SOR).

SOR as in PCL and the thesis: for every point the mean distance to its ``k`` nearest
neighbours; points whose mean distance exceeds ``mean + alpha * std`` of all those means are
dropped. On a voxel-downsampled cloud the neighbour count is scaled by the density ratio, so
that the neighbourhood covers the same area as ``k`` neighbours of the full cloud (the thesis'
k = 150 at 0.35 mm point spacing becomes about 19 voxel centroids at 1 mm), which makes the
stage about a hundred times cheaper while keeping its reach.

    >>> rng = np.random.default_rng(0)
    >>> plane = np.column_stack([rng.uniform(0, 0.05, (2000, 2)), np.zeros(2000)])
    >>> cloud = np.vstack([plane, [[0.025, 0.025, 0.03]]])  # one point far above the plane
    >>> bool(statistical_outlier_mask(cloud, k=20, alpha=2.0).keep[-1])
    False
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["VoxelGrid", "voxel_downsample", "SORResult", "statistical_outlier_mask"]


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """Voxel centroids of a cloud and the voxel of every input point.

    Attributes:
        centroids: (M, 3) float64 mean of the points in each occupied voxel.
        inverse: (N,) int64 voxel index of each input point.
        counts: (M,) int64 number of points per voxel.
        size: voxel edge (m).
    """

    centroids: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray
    size: float


def voxel_downsample(points: np.ndarray, size: float) -> VoxelGrid:
    """Average the points of every occupied cube of edge ``size``.

    Args:
        points: (N, 3) finite float points (m).
        size: voxel edge (m), > 0.

    Returns:
        The voxel centroids and the point-to-voxel map.
    """
    if not size > 0:
        raise InputError(f"voxel_size_m: expected a positive size, found {size}")
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) == 0:
        return VoxelGrid(np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64), size)
    ijk = np.floor((pts - pts.min(axis=0)) / size).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) >= 2.0**62:
        raise InputError(f"voxel_size_m: {size} m is too small for a cloud spanning "
                         f"{(pts.max(axis=0) - pts.min(axis=0)).tolist()} m")
    key = (ijk[:, 2] * dims[1] + ijk[:, 1]) * dims[0] + ijk[:, 0]
    del ijk
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.ravel().astype(np.int64)
    m = len(counts)
    cent = np.empty((m, 3))
    for j in range(3):
        cent[:, j] = np.bincount(inverse, weights=pts[:, j], minlength=m)
    cent /= counts[:, None]
    return VoxelGrid(cent, inverse, counts.astype(np.int64), float(size))


@dataclass(frozen=True, eq=False)
class SORResult:
    """Outcome of the statistical outlier removal.

    Attributes:
        keep: (N,) bool, points kept.
        mean_distance: (N,) mean distance to the k nearest neighbours (m).
        threshold: the cut ``mean + alpha * std`` (m).
        k: neighbours actually used.
        neighbours: (N, k + 1) int indices of each point's nearest neighbours (itself first),
            when asked for with ``return_neighbours``.
    """

    keep: np.ndarray
    mean_distance: np.ndarray
    threshold: float
    k: int
    neighbours: np.ndarray | None = None


def statistical_outlier_mask(points: np.ndarray, *, k: int = 150, alpha: float = 1.0,
                             workers: int = -1, return_neighbours: bool = False) -> SORResult:
    """Statistical outlier removal on ``points`` with ``k`` neighbours.

    Args:
        points: (N, 3) finite points (m).
        k: neighbours per point (clipped to N - 1).
        alpha: multiplier of the standard deviation.
        workers: threads for the k-d tree query (-1 = all cores).
        return_neighbours: keep the neighbour indices (for a neighbourhood median later).

    Returns:
        The keep mask and the statistics behind it.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 3:
        return SORResult(np.ones(n, dtype=bool), np.zeros(n), float("inf"), 0,
                         np.arange(n)[:, None] if return_neighbours else None)
    kk = int(min(max(k, 1), n - 1))
    tree = cKDTree(pts, balanced_tree=False, compact_nodes=False)
    dist, nbr = tree.query(pts, k=kk + 1, workers=workers)
    mean = dist[:, 1:].mean(axis=1)
    thr = float(mean.mean() + alpha * mean.std())
    return SORResult(mean <= thr, mean, thr, kk, nbr if return_neighbours else None)
