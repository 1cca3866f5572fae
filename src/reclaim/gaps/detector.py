"""The gap detector: the six stages in order, with diagnostics.

``GapDetector(config).detect(cloud)`` runs passthrough ROI -> voxel grid + statistical
outlier removal -> surface plane + depth threshold -> clustering -> volume (hull correction and
integrated) -> volume filter, and returns a :class:`GapResult` holding the
:class:`reclaim.scene.Gap` entities (ids ``gap_0``, ``gap_1``, ... by decreasing volume) and
what happened on the way (stage counts, threshold, surface level, skipped clusters with
their reasons, warnings, timings).

    >>> from reclaim.synth.clouds import make_drive_cloud
    >>> sc = make_drive_cloud(7, width=320, height=240, fx=500.0)
    >>> res = detect_gaps(sc.points)
    >>> len(res.gaps) == len(sc.gaps)
    True
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ..config import GapConfig
from ..errors import InputError, ShapeError
from ..scene import Entities, Gap, Observation
from .cluster import cluster_points
from .denoise import statistical_outlier_mask, voxel_downsample
from .roi import axis_spec, select_roi
from .threshold import SurfacePlane, column_median, depth_threshold, fit_surface
from .volume import (
    corrected_hull,
    integrated_volume,
    lever_affordance,
    opening_outline,
    orient_faces,
)

__all__ = ["GapDetector", "GapResult", "SkippedCluster", "detect_gaps", "small_openings"]


@dataclass(frozen=True)
class SkippedCluster:
    """A cluster that did not become a gap, and why."""

    cluster: int
    n_points: int
    reason: str
    volume_cm3: float | None = None
    center_xyz: tuple[float, float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"cluster": self.cluster, "n_points": self.n_points, "reason": self.reason,
                "volume_cm3": _num(self.volume_cm3),
                "center_xyz": None if self.center_xyz is None else [_num(v) for v in self.center_xyz]}


def _opening_area_cm2(gap: Gap, plane: list[int]) -> float:
    """Area of a gap's opening outline in the plane (shoelace; cm2)."""
    o = np.asarray(gap.opening, np.float64)
    if o.ndim != 2 or len(o) < 3:
        return 0.0
    x, y = o[:, plane[0]], o[:, plane[1]]
    return float(0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))) * 1e4


def _opening_and_mean_depth(integ: Any, vol_cm3: float) -> tuple[float, float]:
    """(area of a cluster's opening outline in cm2, its mean depth in m: volume over that area; inf
    where the outline encloses nothing).
    """
    ol = opening_outline(integ.opening, integ.origin, integ.cell)
    area_cm2 = abs(float(cv2.contourArea(ol.astype(np.float32)))) * 1e4 if len(ol) >= 3 else 0.0
    return area_cm2, (vol_cm3 / area_cm2 * 1e-2 if area_cm2 > 0 else math.inf)


def small_openings(result: GapResult, config: Any) -> set[str]:
    """Ids of the gaps of a local-surface ``result`` that only a lowered ``local_small_opening_cm2`` let
    through: volume under ``local_min_volume_cm3`` and opening under ``config.local_small_opening_cm2``
    (``config``: the :class:`~reclaim.config.GapConfig` whose opening rule is the usual one).
    """
    if result.surface_mode != "local":
        return set()
    vmin = max(config.min_volume_cm3, config.local_min_volume_cm3)
    plane = list(axis_spec(config.depth_axis).plane)
    return {g.id for g in result.gaps
            if g.volume_cm3 < vmin and _opening_area_cm2(g, plane) < config.local_small_opening_cm2}


def _num(v: float | None) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


@dataclass(frozen=True, eq=False)
class GapResult:
    """What :meth:`GapDetector.detect` found.

    Attributes:
        gaps: the gaps (ids ``gap_0``...).
        labels: (N,) int32 per input point: index of its gap, -1 for none.
        n_input: points given; n_invalid: NaN/inf points dropped (plus those a reader dropped);
        n_roi: points in the region of interest; n_working: voxels (or points) the stages ran on;
        n_after_sor: working points kept by the outlier removal; n_gap_points: working points
        below the threshold; n_clusters: clusters found (before skipping).
        threshold: the threshold as a coordinate on the depth axis (cloud frame, m; at the
            plane's reference point when the surface is tilted), None when not reached.
        threshold_raw: what the method returned, same units.
        threshold_method: ``otsu``, ``minimum``, ``li``, ``yen`` or ``fixed``.
        threshold_low: the hysteresis noise floor as a coordinate (None without hysteresis).
        surface_m: the surface level as a coordinate on the depth axis (m).
        bimodal: whether the depth histogram had a gap mode.
        roi: the passthrough limits used [x0, x1, y0, y1, z0, z1] (m).
        tilt_deg: tilt of the fitted surface plane against the depth axis.
        sor_k: neighbours the outlier removal used on the working points.
        skipped: clusters dropped, with reasons.
        warnings: what went wrong or was assumed.
        timings: seconds per stage and ``total``.
        surface_mode: ``plane`` (the thesis' surface) or ``local`` (the local surface of a
            multi-level device).
        no_table: the automatic region found no table around the device (it fills the view).
        plane_too_deep: ``surface="auto"`` only: below the rim plane lay more than twice
            ``max_volume_cm3`` (a multi-level device), so the plane's clusters were not measured.
    """

    gaps: Entities
    labels: np.ndarray
    n_input: int = 0
    n_invalid: int = 0
    n_roi: int = 0
    n_working: int = 0
    n_after_sor: int = 0
    n_gap_points: int = 0
    n_clusters: int = 0
    threshold: float | None = None
    threshold_raw: float | None = None
    threshold_method: str = ""
    threshold_low: float | None = None
    surface_m: float | None = None
    bimodal: bool = False
    roi: list[float] | None = None
    tilt_deg: float = 0.0
    sor_k: int = 0
    skipped: tuple[SkippedCluster, ...] = ()
    warnings: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)
    surface_mode: str = "plane"
    no_table: bool = False
    plane_too_deep: bool = False

    def __len__(self) -> int:
        return len(self.gaps)

    def __iter__(self):
        return iter(self.gaps)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready diagnostics and gaps (no NaN)."""
        return {
            "gaps": [g.to_dict() for g in self.gaps],
            "n_input": self.n_input, "n_invalid": self.n_invalid, "n_roi": self.n_roi,
            "n_working": self.n_working, "n_after_sor": self.n_after_sor,
            "n_gap_points": self.n_gap_points, "n_clusters": self.n_clusters,
            "threshold": _num(self.threshold), "threshold_raw": _num(self.threshold_raw),
            "threshold_method": self.threshold_method, "threshold_low": _num(self.threshold_low),
            "surface_m": _num(self.surface_m),
            "bimodal": self.bimodal,
            "roi": None if self.roi is None else [_num(v) for v in self.roi],
            "tilt_deg": self.tilt_deg, "sor_k": self.sor_k,
            "skipped": [s.to_dict() for s in self.skipped], "warnings": list(self.warnings),
            "timings": {k: float(v) for k, v in self.timings.items()}, "surface_mode": self.surface_mode,
            "no_table": self.no_table, "plane_too_deep": self.plane_too_deep,
        }


def _points_of(cloud: Any) -> tuple[np.ndarray, int]:
    if isinstance(cloud, Observation):
        if cloud.cloud is None:
            raise InputError("gaps: the observation has no point cloud")
        return cloud.cloud, int(cloud.meta.get("n_invalid", 0) or 0)
    try:
        pts = np.asarray(cloud, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError("cloud", "an (N, 3) array of numbers", type(cloud).__name__) from exc
    if pts.ndim != 2 or pts.shape[1] != 3:
        if pts.size == 0:
            return np.zeros((0, 3)), 0
        raise ShapeError("cloud", "an (N, 3) array of points", pts.shape)
    return pts, 0


class GapDetector:
    """Gap detection in a point cloud, built once from a :class:`reclaim.config.GapConfig`.

    Args:
        config: the configuration (defaults if None).
        **overrides: field overrides, e.g. ``clustering="hdbscan"``.
    """

    def __init__(self, config: GapConfig | None = None, **overrides: Any) -> None:
        cfg = config if config is not None else GapConfig()
        if overrides:
            cfg = cfg.with_overrides(dict(overrides), where="GapDetector")
        self.config = cfg

    def detect(self, cloud: np.ndarray | Observation) -> GapResult:
        """Find the gaps in ``cloud``: (N, 3) points (m) or an Observation with a cloud.

        With ``surface="auto"`` (the default) the thesis' plane surface is tried first; when it
        finds a "gap" above the volume filter (the whole interior of a multi-level device below
        its rim) or one whose opening is wider than ``level_area_cm2`` (a platter below the rim),
        the gaps are measured again against the local surface
        (:class:`~reclaim.gaps.surface.LocalSurface`). So it is when the plane finds nothing on a
        device that fills the view (the region found no table around it): there the "rim band"
        is the edge of the view, not a rim. And when the plane finds nothing elsewhere, the local
        surface looks too (its rim band may lie on an inner level, as on a 2.5" drive whose platter
        fills it); its gaps are taken where it finds any, else the plane's answer stands.

        An Observation with a rig gives the table plane (the world's z = 0) to the automatic
        region (:func:`~reclaim.gaps.roi.table_roi`, ``GapConfig.rig_table``).
        """
        mode = self.config.surface
        res = self._detect(cloud, local=mode == "local", plane_probe=mode == "auto")
        if mode != "auto":
            return dataclasses.replace(res, surface_mode=mode)
        too_big = res.plane_too_deep or any(s.volume_cm3 is not None and s.volume_cm3 > self.config.max_volume_cm3
                                            for s in res.skipped)
        plane_ab = list(axis_spec(self.config.depth_axis).plane)
        wide = any(_opening_area_cm2(g, plane_ab) > self.config.level_area_cm2 for g in res.gaps)
        # a device filling the view (no table around it, no rim band at its edge) is an opened
        # device seen close up: when the plane finds nothing there, its levels need the local surface
        close_up = res.no_table and not res.gaps
        # nor does the plane find pockets below the level its rim band lies on (a 2.5" drive's
        # platter fills its band): when it finds nothing, the local surface looks once more, and
        # its answer stands only where it finds something
        retry = too_big or wide or close_up
        if retry or not res.gaps:
            local = self._detect(cloud, local=True)
            if not retry and not local.gaps:
                return dataclasses.replace(res, surface_mode="plane")
            why = (f"put more than {2 * self.config.max_volume_cm3:g} cm3 below its level" if res.plane_too_deep else
                   f"made its interior one gap above {self.config.max_volume_cm3:g} cm3" if too_big else
                   f"made a lower level one gap wider than {self.config.level_area_cm2:g} cm2" if wide else
                   "found nothing on a device that fills the view" if close_up else
                   "found nothing (its rim band may lie on an inner level)")
            note = f"multi-level device: the plane surface {why}; gaps measured against the local surface"
            return dataclasses.replace(local, warnings=(*local.warnings, note), surface_mode="local",
                                       plane_too_deep=res.plane_too_deep)
        return dataclasses.replace(res, surface_mode="plane")

    def _detect(self, cloud: np.ndarray | Observation, *, local: bool, plane_probe: bool = False) -> GapResult:
        cfg = self.config
        t_start = time.perf_counter()
        timings: dict[str, float] = {}
        last = [t_start]

        def lap(name: str) -> None:
            now = time.perf_counter()
            timings[name] = now - last[0]
            last[0] = now

        pts, reader_invalid = _points_of(cloud)
        n_input = len(pts)
        ax = axis_spec(cfg.depth_axis)
        finite = np.isfinite(pts).all(axis=1)
        n_bad = int(n_input - np.count_nonzero(finite))
        if n_bad:
            valid_idx = np.nonzero(finite)[0]
            P = pts[valid_idx]
        else:
            valid_idx = None
            P = pts
        labels_out = np.full(n_input, -1, dtype=np.int32)
        warnings: list[str] = []
        if n_bad:
            warnings.append(f"dropped {n_bad} NaN/inf points")
        diag: dict[str, Any] = {"n_input": n_input, "n_invalid": n_bad + reader_invalid,
                                "threshold_method": cfg.threshold if isinstance(cfg.threshold, str) else "fixed"}

        def finish(gaps: list[Gap] | None = None, **kw: Any) -> GapResult:
            timings["total"] = time.perf_counter() - t_start
            diag.update(kw)
            return GapResult(gaps=Entities(gaps or []), labels=labels_out, warnings=tuple(warnings),
                             timings=timings, **diag)

        lap("validate")
        if len(P) < cfg.min_points:
            warnings.append(f"only {len(P)} valid points (< {cfg.min_points}): no gaps")
            return finish()

        # 1. passthrough ROI (the table from the rig where the observation has one)
        heights = _table_heights(cloud, P, warnings) if cfg.rig_table and cfg.roi is None and cfg.auto_roi \
            else None
        roi = select_roi(P, roi=cfg.roi, auto=cfg.auto_roi, depth_axis=cfg.depth_axis,
                         margin_m=cfg.roi_margin_m, heights=heights)
        warnings.extend(roi.warnings)
        R_idx = np.nonzero(roi.mask)[0]
        diag["roi"] = roi.limits
        diag["no_table"] = roi.no_table
        diag["n_roi"] = len(R_idx)
        lap("roi")
        if len(R_idx) == 0:
            warnings.append("the region of interest is empty: no gaps")
            return finish()
        if len(R_idx) < cfg.min_points:
            warnings.append(f"only {len(R_idx)} points in the region of interest (< {cfg.min_points}): no gaps")
            return finish()
        L = ax.to_local(P[R_idx])
        border = roi.border_distance[R_idx]

        # 2. voxel grid + statistical outlier removal
        if cfg.voxel_size_m:
            vg = voxel_downsample(L, cfg.voxel_size_m)
            W, inv = vg.centroids, vg.inverse
        else:
            W, inv = L, np.arange(len(L))
        lap("voxel")
        if cfg.voxel_size_m:
            # SOR on a grid twice as coarse (outliers lie 3 mm and more off the surface); the
            # neighbour count keeps the reach of k neighbours of the full cloud, in [8, 32]
            cg = voxel_downsample(W, 2.0 * cfg.voxel_size_m)
            k_eff = int(np.clip(round(cfg.sor_k * len(cg.centroids) / len(L)), min(8, cfg.sor_k), 32))
            sor = statistical_outlier_mask(cg.centroids, k=k_eff, alpha=cfg.sor_alpha)
            keep_w = sor.keep[cg.inverse]
        else:
            sor = statistical_outlier_mask(W, k=cfg.sor_k, alpha=cfg.sor_alpha)
            keep_w = sor.keep
        keep_p = keep_w[inv]
        diag.update(n_working=len(W), n_after_sor=int(keep_w.sum()), sor_k=sor.k)
        lap("sor")

        # 3. surface plane (rim band) and depth threshold
        band = keep_p & (border < cfg.surface_band_m)
        if band.sum() < 30:
            band = keep_p
        if not band.any():
            warnings.append("no points left after outlier removal: no gaps")
            return finish()
        plane = fit_surface(L[band, :2], L[band, 2], level=cfg.level_surface,
                            near_share=cfg.surface_near_share)
        if local:
            from .surface import LocalSurface

            plane = LocalSurface.fit(W[keep_w, :2], W[keep_w, 2], cell=cfg.voxel_size_m or cfg.grid_cell_m,
                                     radius_m=cfg.local_surface_radius_m, noise=plane.noise,
                                     median_cells=cfg.local_surface_median_cells)
        dW = W[:, 2] - plane.tilt(W[:, 0], W[:, 1])
        dP = L[:, 2] - plane.tilt(L[:, 0], L[:, 1])
        diag["tilt_deg"] = plane.tilt_deg
        # neighbourhood median of the levelled depth: the threshold sees the local depth, so
        # that noisy patches (reflections) do not produce scattered "gap" points
        dW_med = column_median(W[:, :2], dW, keep_w, cell=cfg.voxel_size_m or cfg.grid_cell_m) \
            if cfg.median_depth else dW
        lap("level")
        method = cfg.threshold if isinstance(cfg.threshold, str) else ax.sign * float(cfg.threshold)
        th = depth_threshold(dW_med[keep_w], method=method, surface_hint=plane.level, nbins=cfg.threshold_bins,
                             min_threshold_depth_m=cfg.min_threshold_depth_m,
                             min_gap_depth_m=cfg.min_gap_depth_m, min_gap_points=cfg.dbscan_min_samples)
        diag.update(threshold=_coord(ax.sign, th.value), threshold_raw=_coord(ax.sign, th.raw),
                    surface_m=_coord(ax.sign, th.surface), bimodal=th.bimodal, n_gap_points=th.n_gap)
        lap("threshold")
        if not th.bimodal:
            warnings.append(f"depth histogram not bimodal ({th.reason}): no gaps")
            return finish()
        S = th.surface

        # 4. clustering of the gap voxels (grown down to the noise floor with hysteresis)
        t_low = th.value
        if cfg.hysteresis and isinstance(cfg.threshold, str):
            t_low = min(th.value, S + max(cfg.min_threshold_depth_m, 4.0 * plane.noise))
        diag["threshold_low"] = _coord(ax.sign, t_low)
        gw = np.nonzero(keep_w & (dW_med > t_low))[0]
        if plane_probe and not local and len(gw):
            # the rim plane of a multi-level device puts its whole interior below the surface:
            # when everything below it holds more than twice the volume filter's upper end, the
            # local surface will be used anyway, so the plane's clustering is skipped
            cell = cfg.voxel_size_m or cfg.grid_cell_m
            ij = np.floor(W[gw, :2] / cell).astype(np.int64)
            key = ij[:, 0] * 1_000_003 + ij[:, 1]
            _, inv_c = np.unique(key, return_inverse=True)
            col = np.zeros(int(inv_c.max()) + 1)
            np.maximum.at(col, inv_c.ravel(), dW_med[gw] - S)
            below_cm3 = float(col.sum()) * cell * cell * 1e6
            if below_cm3 > 2.0 * cfg.max_volume_cm3:
                lap("cluster")
                return finish(plane_too_deep=True, n_clusters=0)
        Wl = np.column_stack([W[gw, 0], W[gw, 1], cfg.cluster_depth_scale * dW[gw]])
        clustering = cfg.local_clustering if local and cfg.local_clustering != "same" else cfg.clustering
        lab_w = cluster_points(Wl, method=clustering, eps=cfg.dbscan_eps_m, min_samples=cfg.dbscan_min_samples,
                               min_cluster_size=cfg.hdbscan_min_cluster_size, k=cfg.kmeans_k,
                               cell=cfg.voxel_size_m or cfg.grid_cell_m, core_cells=cfg.grid_core_cells,
                               origin=L.min(axis=0) if cfg.voxel_size_m else None)
        vox_label = np.full(len(W), -1, dtype=np.int64)
        vox_label[gw] = lab_w
        skipped: list[SkippedCluster] = []
        ids = np.unique(lab_w[lab_w >= 0])
        if t_low < th.value and len(ids):
            # a cluster needs a core: voxels below the threshold or min_gap_depth_m deep
            t_core = min(th.value, S + cfg.min_gap_depth_m)
            core = np.bincount(lab_w[(lab_w >= 0) & (dW_med[gw] > t_core)], minlength=int(ids.max()) + 1)
            size = np.bincount(lab_w[lab_w >= 0], minlength=int(ids.max()) + 1)
            for c in ids[core[ids] < 3]:
                skipped.append(SkippedCluster(int(c), int(size[c]), "no core deeper than "
                                              f"{(t_core - S) * 1e3:.2f} mm (hysteresis)"))
                vox_label[vox_label == c] = -1
            ids = ids[core[ids] >= 3]
        if cfg.median_depth and len(ids):
            # the median narrows a gap at its rim: voxels whose own depth is below the floor and
            # that lie next to a gap voxel join that gap
            from scipy.spatial import cKDTree

            member = np.nonzero(vox_label >= 0)[0]
            extra = np.nonzero(keep_w & (vox_label < 0) & (dW > t_low))[0]
            if len(member) and len(extra):
                dist, j = cKDTree(W[member]).query(W[extra], k=1, distance_upper_bound=1.8 * cfg.voxel_size_m
                                                   if cfg.voxel_size_m else 0.002, workers=-1)
                ok = np.isfinite(dist)
                vox_label[extra[ok]] = vox_label[member[j[ok]]]
        lab_p = vox_label[inv]
        lab_p[~(keep_p & (dP > t_low))] = -1
        diag["n_clusters"] = len(ids)
        lap("cluster")

        # 5./6. volume, opening, lever; volume filter
        order = np.argsort(lab_p, kind="stable")
        sorted_lab = lab_p[order]
        kept_idx = np.nonzero(keep_p)[0]
        K_ab, K_lab = L[kept_idx, :2], lab_p[kept_idx]
        if len(R_idx) < len(P):
            # points outside the region (the table, the view's edge) are seen surface too: an
            # opening must not grow over them as if they were hidden floor
            out_ab = ax.to_local(P[~roi.mask])[:, :2]
            lo, hi = L[:, :2].min(axis=0) - 0.01, L[:, :2].max(axis=0) + 0.01
            out_ab = out_ab[np.all((out_ab >= lo) & (out_ab <= hi), axis=1)]
            K_ab = np.vstack([K_ab, out_ab])
            K_lab = np.concatenate([K_lab, np.full(len(out_ab), -1, K_lab.dtype)])
        found: list[tuple[float, Gap]] = []
        for c in ids:
            lo, hi = np.searchsorted(sorted_lab, [c, c + 1])
            ci = order[lo:hi]
            if len(ci) < 4:
                skipped.append(SkippedCluster(int(c), len(ci), f"fewer than 4 points ({len(ci)})"))
                continue
            Q = np.column_stack([L[ci, 0], L[ci, 1], dP[ci]])
            hull = corrected_hull(Q, surface=S)
            if not hull.ok:
                skipped.append(SkippedCluster(int(c), len(ci), hull.reason))
                continue
            amin, amax = Q[:, :2].min(axis=0) - 3 * cfg.grid_cell_m, Q[:, :2].max(axis=0) + 3 * cfg.grid_cell_m
            near = np.all((K_ab >= amin) & (K_ab <= amax), axis=1) & (K_lab != c)
            integ = integrated_volume(Q[:, :2], Q[:, 2] - S, K_ab[near], cell=cfg.grid_cell_m)
            use_hull = cfg.volume_method == "hull"
            vol_cm3 = (hull.volume_m3 if use_hull else integ.volume_m3) * 1e6
            verts = ax.from_local(np.column_stack([hull.vertices[:, :2], hull.vertices[:, 2]
                                                   + plane.tilt(hull.vertices[:, 0], hull.vertices[:, 1])]))
            center = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
            depth_cells = integ.depth[np.isfinite(integ.depth)]
            depth_m = float(depth_cells.max()) if len(depth_cells) else float(np.max(Q[:, 2] - S))
            if depth_m < cfg.min_gap_depth_m:
                skipped.append(SkippedCluster(int(c), len(ci), f"too shallow: {depth_m * 1e3:.2f} mm deep "
                                              f"(< {cfg.min_gap_depth_m * 1e3:.2f} mm)", vol_cm3, tuple(center)))
                continue
            vmin = max(cfg.min_volume_cm3, cfg.local_min_volume_cm3) if local else cfg.min_volume_cm3
            vmax = max(cfg.max_volume_cm3, cfg.local_max_volume_cm3) if local else cfg.max_volume_cm3
            opening: tuple[float, float] | None = None  # (area cm2, mean depth m), measured once
            if local and cfg.local_small_volume_cm3 <= vol_cm3 < vmin:
                # a small pocket between parts is kept where its opening is wide; the disc's corner
                # slivers (an open floor's inside corners) open less
                opening = _opening_and_mean_depth(integ, vol_cm3)
                area_cm2, mean_m = opening
                if area_cm2 >= cfg.local_small_opening_cm2 and mean_m >= cfg.local_small_mean_depth_m:
                    vmin = max(cfg.min_volume_cm3, cfg.local_small_volume_cm3)
                else:
                    skipped.append(SkippedCluster(int(c), len(ci), f"volume {vol_cm3:.3g} cm3 under {vmin:g}, "
                                                  f"opening {area_cm2:.2f} cm2 (>= {cfg.local_small_opening_cm2:g} "
                                                  f"needed), mean depth {mean_m * 1e3:.1f} mm (>= "
                                                  f"{cfg.local_small_mean_depth_m * 1e3:g} needed)",
                                                  vol_cm3, tuple(center)))
                    continue
            if not (vmin <= vol_cm3 <= vmax):
                skipped.append(SkippedCluster(int(c), len(ci), f"volume {vol_cm3:.3g} cm3 outside "
                                              f"[{vmin:g}, {vmax:g}]",
                                              vol_cm3, tuple(center)))
                continue
            if local and clustering == "grid" and integ.opening.any():
                # a grid region is one connected piece of the voxel grid, so its opening is one piece
                # too; one scattered in many small pieces is cells of wall shadow and noise beside an
                # open floor (an empty bay's walls), not a cavity. (DBSCAN's clusters may join pockets
                # a wall parts, whose openings are then pieces of their own.)
                n_pc, _, st, _ = cv2.connectedComponentsWithStats(integ.opening.astype(np.uint8), connectivity=8)
                piece = float(st[1:, cv2.CC_STAT_AREA].max()) / float(integ.opening.sum())
                if piece < cfg.local_min_opening_piece:
                    skipped.append(SkippedCluster(int(c), len(ci), f"opening in {n_pc - 1} pieces, the largest "
                                                  f"{piece:.0%} of it (< {cfg.local_min_opening_piece:.0%})",
                                                  vol_cm3, tuple(center)))
                    continue
            if cfg.min_mean_depth_m > 0:
                mean_m = (opening or _opening_and_mean_depth(integ, vol_cm3))[1]
                if mean_m < cfg.min_mean_depth_m:
                    skipped.append(SkippedCluster(int(c), len(ci), f"{mean_m * 1e3:.2f} mm deep on average (volume "
                                                  f"over opening; >= {cfg.min_mean_depth_m * 1e3:g} mm needed)",
                                                  vol_cm3, tuple(center)))
                    continue
            gap = self._gap(ci, Q, S, plane, ax, hull, integ, verts, center, vol_cm3, depth_m,
                            "hull" if use_hull else "integrated", P, R_idx, valid_idx)
            found.append((vol_cm3, gap))
        found.sort(key=lambda t: -t[0])
        gaps = []
        for i, (_, g) in enumerate(found):
            g = g.replace(id=f"gap_{i}")
            labels_out[g.point_indices] = i
            gaps.append(g)
        lap("volume")
        return finish(gaps, skipped=tuple(skipped))

    @staticmethod
    def _gap(ci, Q, S, plane: SurfacePlane, ax, hull, integ, verts, center, vol_cm3, depth_m, method,
             P, R_idx, valid_idx) -> Gap:
        faces = orient_faces(verts, hull.faces)
        pts_idx = R_idx[ci]
        centroid = P[pts_idx].mean(axis=0)
        ol = opening_outline(integ.opening, integ.origin, integ.cell)
        opening = ax.from_local(np.column_stack([ol, S + plane.tilt(ol[:, 0], ol[:, 1])])) if len(ol) \
            else np.zeros((0, 3))
        lever = lever_affordance(integ, surface=S)
        lever_at = lever_dir = lever_w = None
        if lever is not None:
            at = lever.at.copy()
            at[2] += plane.tilt(at[0], at[1])
            lever_at = ax.from_local(at)[0]
            dv = lever.direction.copy()
            dv[2] += plane.slope_a * dv[0] + plane.slope_b * dv[1]
            vec = np.zeros(3)
            vec[ax.plane[0]], vec[ax.plane[1]], vec[ax.index] = dv[0], dv[1], ax.sign * dv[2]
            lever_dir = vec / np.linalg.norm(vec)
            lever_w = lever.width_m
        c_local = ax.to_local(center[None, :])[0]
        surface_here = ax.sign * (S + float(plane.tilt(c_local[0], c_local[1])))
        point_indices = pts_idx if valid_idx is None else valid_idx[pts_idx]
        return Gap(id="gap", label="gap", score=float(np.clip(integ.observed_fraction, 0.0, 1.0)),
                   center_xyz=center, centroid_xyz=centroid, volume_cm3=float(vol_cm3), volume_method=method,
                   n_points=len(ci), depth_m=depth_m, surface_m=surface_here, hull_vertices=verts,
                   hull_faces=faces, point_indices=np.sort(point_indices), opening=opening,
                   lever_at=lever_at, lever_direction=lever_dir, lever_width_m=lever_w)


def _table_heights(cloud: Any, P: np.ndarray, warnings: list[str]) -> np.ndarray | None:
    """Height of each point above the table (m) through the observation's rig, else None."""
    if not isinstance(cloud, Observation) or cloud.rig is None:
        return None
    from ..errors import ReclaimError
    from ..geometry import Projector

    rig = cloud.rig
    try:
        # points fixed on the table, brought to the table's flat pose: z is the height above it
        M = Projector.from_rig(rig).relate("world", rig.cloud_frame, target_angle=0.0,
                                           source_angle=cloud.table_angle_deg or 0.0)
    except ReclaimError as exc:
        warnings.append(f"rig: no table plane for the region of interest ({exc}); finding it in the cloud")
        return None
    M = np.asarray(M, np.float64)
    return P @ M[2, :3] + M[2, 3]


def _coord(sign: float, d: float) -> float | None:
    return None if d is None or not np.isfinite(d) else float(sign * d)


def detect_gaps(cloud: np.ndarray | Observation, *, config: GapConfig | None = None, **overrides: Any) -> GapResult:
    """Function form of :class:`GapDetector`: ``detect_gaps(points, clustering="hdbscan")``."""
    return GapDetector(config, **overrides).detect(cloud)
