"""Stage 4: clustering of the gap points (scikit-learn DBSCAN, HDBSCAN or k-means).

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

__all__ = ["cluster_points", "METHODS"]

METHODS = ("dbscan", "hdbscan", "kmeans")


def cluster_points(points: np.ndarray, *, method: str = "dbscan", eps: float = 0.006,
                   min_samples: int = 10, min_cluster_size: int = 15, k: int = 4,
                   seed: int = 0) -> np.ndarray:
    """Cluster (N, 3) points; returns (N,) int labels, -1 = noise.

    Args:
        points: (N, 3) points (m).
        method: ``"dbscan"`` (eps, min_samples), ``"hdbscan"`` (min_cluster_size) or
            ``"kmeans"`` (k clusters, no noise).
        eps: DBSCAN neighbourhood radius (m).
        min_samples: DBSCAN core-point neighbours.
        min_cluster_size: HDBSCAN smallest cluster.
        k: k-means clusters (clipped to the number of points).
        seed: k-means initialisation seed.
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
    elif method == "kmeans":
        kk = int(min(k, n))
        labels = KMeans(n_clusters=kk, n_init=3, random_state=seed).fit_predict(pts)
    else:
        raise InputError(f"clustering: expected one of {', '.join(METHODS)}, found {method!r}")
    return np.asarray(labels, dtype=np.int64)
