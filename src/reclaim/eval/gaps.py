"""Evaluation of the gap detector against annotated clouds (the thesis' tables 5.9 and 5.10).

Detections are matched to annotated gaps by centre distance (default 25 mm, as the thesis)
with the Hungarian method (``scipy.optimize.linear_sum_assignment``); a pair farther apart
than the distance is no match. Reported: detection rate (recall), precision, false positives
and, per matched gap, the error ``|1 - detected / annotated|`` in points and in volume with
its mean, standard deviation, variance and median.

Annotated clouds come from :mod:`reclaim.synth.clouds` (exact volumes and centres) or from a
cloud with a per-point ``label`` field (PCD as written by the point-cloud annotation tool the
thesis used; 0 = no gap, k = gap k). For those, each gap's centre and volume are measured from
its labelled points with :mod:`reclaim.gaps.volume` (the surface level is the median depth of
the unlabelled points around the gap).

    >>> from reclaim.synth.clouds import make_drive_cloud
    >>> clouds = [AnnotatedCloud.from_synthetic(make_drive_cloud(s, width=320, height=240, fx=500.0))
    ...           for s in (11, 12)]
    >>> ev = evaluate_gaps(clouds)
    >>> ev.precision >= 0.9 and ev.detection_rate >= 0.9
    True
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "AnnotatedGap",
    "AnnotatedCloud",
    "GapMatch",
    "GapEvaluation",
    "match_centers",
    "evaluate_detections",
    "evaluate_gaps",
    "synthetic_clouds",
    "load_annotated",
]


@dataclass(frozen=True)
class AnnotatedGap:
    """One annotated gap: its label, centre (m), volume (cm^3) and number of points."""

    label: int
    center_xyz: np.ndarray
    volume_cm3: float
    n_points: int


@dataclass(frozen=True, eq=False)
class AnnotatedCloud:
    """A cloud with its annotated gaps.

    Attributes:
        points: (N, 3) float64 points (m).
        labels: (N,) int per-point gap label (0 = none).
        gaps: the annotated gaps.
        depth_axis: the cloud's depth axis (see :func:`reclaim.gaps.axis_spec`).
        source: where it came from.
    """

    points: np.ndarray
    labels: np.ndarray
    gaps: tuple[AnnotatedGap, ...]
    depth_axis: str = "z"
    source: str = ""

    @classmethod
    def from_synthetic(cls, sc: Any) -> AnnotatedCloud:
        """From a :class:`reclaim.synth.clouds.SyntheticCloud` (exact truth)."""
        gaps = tuple(AnnotatedGap(g.label, np.asarray(g.center_xyz, dtype=np.float64), float(g.volume_cm3),
                                  int(g.n_points)) for g in sc.gaps)
        return cls(sc.points, sc.labels, gaps, sc.depth_axis, f"synthetic:{sc.variant}:seed={sc.seed}")

    @classmethod
    def from_labels(cls, points: np.ndarray, labels: np.ndarray, *, depth_axis: str = "z",
                    source: str = "", volume_method: str = "integrated",
                    grid_cell_m: float = 0.001) -> AnnotatedCloud:
        """From points and per-point labels: centres and volumes measured from the labels.

        Args:
            points: (N, 3) points (m).
            labels: (N,) integer labels, 0 = no gap (negative values count as 0).
            depth_axis: the cloud's depth axis.
            source: name for reports.
            volume_method: ``"integrated"`` or ``"hull"`` (the thesis' correction).
            grid_cell_m: cell of the integrated volume's raster (m).
        """
        from ..gaps.roi import axis_spec
        from ..gaps.volume import corrected_hull, integrated_volume

        pts = np.asarray(points, dtype=np.float64)
        lab = np.asarray(labels)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"{source or 'annotated cloud'}: expected (N, 3) points, found shape {pts.shape}")
        if lab.shape != (len(pts),):
            raise InputError(f"{source or 'annotated cloud'}: expected {len(pts)} labels, found shape {lab.shape}")
        if lab.dtype.kind == "f":
            if not np.all(np.isfinite(lab)) or not np.all(lab == np.round(lab)):
                raise InputError(f"{source or 'annotated cloud'}: labels must be whole numbers")
        lab = lab.astype(np.int64)
        finite = np.isfinite(pts).all(axis=1)
        pts, lab = pts[finite], np.where(lab[finite] > 0, lab[finite], 0)
        ax = axis_spec(depth_axis)
        local = ax.to_local(pts)
        unl = lab == 0
        gaps = []
        for k in np.unique(lab[lab > 0]):
            sel = lab == k
            q = local[sel]
            lo, hi = q[:, :2].min(axis=0) - 0.005, q[:, :2].max(axis=0) + 0.005
            ring = unl & np.all((local[:, :2] >= lo) & (local[:, :2] <= hi), axis=1)
            if ring.sum() < 3:
                ring = unl
            surface = float(np.median(local[ring, 2])) if ring.any() else float(q[:, 2].min())
            hull = corrected_hull(q, surface=surface)
            if volume_method == "hull":
                vol = hull.volume_m3 * 1e6 if hull.ok else 0.0
            else:
                vol = integrated_volume(q[:, :2], q[:, 2] - surface, local[ring, :2], cell=grid_cell_m).volume_m3 * 1e6
            if hull.ok:
                v = ax.from_local(hull.vertices)
                center = 0.5 * (v.min(axis=0) + v.max(axis=0))
            else:
                center = pts[sel].mean(axis=0)
            gaps.append(AnnotatedGap(int(k), center, float(vol), int(sel.sum())))
        return cls(pts, lab.astype(np.int32), tuple(gaps), depth_axis, source)

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], *, depth_axis: str = "z",
                  volume_method: str = "integrated") -> AnnotatedCloud:
        """From a PCD/PLY/NPZ file with a per-point ``label`` field."""
        from ..io.clouds import read_cloud

        obs = read_cloud(path)
        if "label" not in obs.cloud_fields:
            raise InputError(f"expected a per-point 'label' field, found fields {sorted(obs.cloud_fields)}",
                             path=path)
        return cls.from_labels(obs.cloud, np.asarray(obs.cloud_fields["label"]).reshape(-1),
                               depth_axis=depth_axis, source=str(path), volume_method=volume_method)


@dataclass(frozen=True)
class GapMatch:
    """One annotated gap and the detection matched to it (None when missed)."""

    source: str
    label: int
    detection: str | None
    distance_m: float | None
    annotated_points: int
    detected_points: int | None
    annotated_volume_cm3: float
    detected_volume_cm3: float | None

    @property
    def point_error(self) -> float | None:
        if self.detected_points is None or self.annotated_points == 0:
            return None
        return abs(1.0 - self.detected_points / self.annotated_points)

    @property
    def volume_error(self) -> float | None:
        if self.detected_volume_cm3 is None or self.annotated_volume_cm3 <= 0:
            return None
        return abs(1.0 - self.detected_volume_cm3 / self.annotated_volume_cm3)

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "label": self.label, "detection": self.detection,
                "distance_m": self.distance_m, "annotated_points": self.annotated_points,
                "detected_points": self.detected_points,
                "annotated_volume_cm3": self.annotated_volume_cm3,
                "detected_volume_cm3": self.detected_volume_cm3,
                "point_error": self.point_error, "volume_error": self.volume_error}


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    if len(v) == 0:
        return {"mean": None, "std": None, "var": None, "median": None, "max": None, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std()), "var": float(v.var()),
            "median": float(np.median(v)), "max": float(v.max()), "n": int(len(v))}


@dataclass(frozen=True)
class GapEvaluation:
    """Matching results over a set of clouds.

    Attributes:
        matches: one entry per annotated gap (matched or missed).
        false_positive_ids: ``source:gap_id`` of every unmatched detection.
        n_clouds: clouds evaluated.
        n_detected: detections over all clouds.
        max_distance_m: the matching distance.
        per_cloud: per cloud ``{"source", "annotated", "detected", "matched"}``.
    """

    matches: tuple[GapMatch, ...]
    false_positive_ids: tuple[str, ...]
    n_clouds: int
    n_detected: int
    max_distance_m: float
    per_cloud: tuple[dict[str, Any], ...] = field(default_factory=tuple)

    @property
    def n_annotated(self) -> int:
        return len(self.matches)

    @property
    def n_matched(self) -> int:
        return sum(m.detection is not None for m in self.matches)

    @property
    def false_positives(self) -> int:
        return len(self.false_positive_ids)

    @property
    def detection_rate(self) -> float:
        """Matched annotated gaps / annotated gaps (recall); 1 when nothing was annotated."""
        return self.n_matched / self.n_annotated if self.n_annotated else 1.0

    recall = detection_rate

    @property
    def precision(self) -> float:
        """Matched detections / detections; 1 when nothing was detected."""
        return self.n_matched / self.n_detected if self.n_detected else 1.0

    @property
    def point_error(self) -> dict[str, float | None]:
        return _stats([m.point_error for m in self.matches])

    @property
    def volume_error(self) -> dict[str, float | None]:
        return _stats([m.volume_error for m in self.matches])

    def to_dict(self) -> dict[str, Any]:
        return {"n_clouds": self.n_clouds, "n_annotated": self.n_annotated, "n_detected": self.n_detected,
                "n_matched": self.n_matched, "false_positives": self.false_positives,
                "detection_rate": self.detection_rate, "precision": self.precision,
                "point_error": self.point_error, "volume_error": self.volume_error,
                "max_distance_m": self.max_distance_m, "matches": [m.to_dict() for m in self.matches],
                "false_positive_ids": list(self.false_positive_ids), "per_cloud": list(self.per_cloud)}

    def __str__(self) -> str:
        def f(v: float | None, pct: bool = True) -> str:
            if v is None:
                return "-"
            return f"{100 * v:.1f}%" if pct else f"{v:.4f}"

        pe, ve = self.point_error, self.volume_error
        lines = [
            f"gap evaluation: {self.n_clouds} clouds, match distance {self.max_distance_m * 1e3:.0f} mm",
            f"  annotated {self.n_annotated}  detected {self.n_detected}  matched {self.n_matched}  "
            f"false positives {self.false_positives}",
            f"  detection rate {self.detection_rate:.3f}  precision {self.precision:.3f}",
            "",
            f"  {'error |1 - det/ann|':<22}{'mean':>9}{'std':>9}{'variance':>10}{'median':>9}{'max':>9}",
            f"  {'points':<22}{f(pe['mean']):>9}{f(pe['std']):>9}{f(pe['var'], False):>10}"
            f"{f(pe['median']):>9}{f(pe['max']):>9}",
            f"  {'volume':<22}{f(ve['mean']):>9}{f(ve['std']):>9}{f(ve['var'], False):>10}"
            f"{f(ve['median']):>9}{f(ve['max']):>9}",
        ]
        if self.matches:
            lines += ["", f"  {'cloud':<28}{'gap':>4}{'det':>8}{'dist mm':>9}{'pts ann':>9}{'pts det':>9}"
                          f"{'cm3 ann':>9}{'cm3 det':>9}{'vol err':>9}"]
            for m in self.matches:
                lines.append(
                    f"  {m.source[-28:]:<28}{m.label:>4}{(m.detection or '-'):>8}"
                    f"{'-' if m.distance_m is None else f'{m.distance_m * 1e3:.1f}':>9}"
                    f"{m.annotated_points:>9}{'-' if m.detected_points is None else m.detected_points:>9}"
                    f"{m.annotated_volume_cm3:>9.3f}"
                    f"{'-' if m.detected_volume_cm3 is None else f'{m.detected_volume_cm3:.3f}':>9}"
                    f"{f(m.volume_error):>9}")
        return "\n".join(lines)


def match_centers(detected: np.ndarray, annotated: np.ndarray, *,
                  max_distance: float = 0.025) -> list[tuple[int, int, float]]:
    """Hungarian matching of detected to annotated centres within ``max_distance`` (m).

    Args:
        detected: (D, 3) detected centres.
        annotated: (A, 3) annotated centres.
        max_distance: farthest centre distance of a match (m).

    Returns:
        ``(detected index, annotated index, distance)`` per match.
    """
    from scipy.optimize import linear_sum_assignment

    det = np.asarray(detected, dtype=np.float64).reshape(-1, 3)
    ann = np.asarray(annotated, dtype=np.float64).reshape(-1, 3)
    if len(det) == 0 or len(ann) == 0:
        return []
    dist = np.linalg.norm(det[:, None, :] - ann[None, :, :], axis=2)
    cost = np.where(dist <= max_distance, dist, 1e6 + dist)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c), float(dist[r, c])) for r, c in zip(rows, cols, strict=True)
            if dist[r, c] <= max_distance]


def evaluate_detections(pairs: Iterable[tuple[AnnotatedCloud, Any]], *,
                        max_distance: float = 0.025) -> GapEvaluation:
    """Score detections that are already made.

    Args:
        pairs: ``(annotated cloud, gaps)`` where gaps is a GapResult or a sequence of Gap.
        max_distance: matching distance (m).
    """
    matches: list[GapMatch] = []
    fps: list[str] = []
    per_cloud = []
    n_clouds = n_det = 0
    for ac, found in pairs:
        gaps = list(getattr(found, "gaps", found))
        n_clouds += 1
        n_det += len(gaps)
        det_c = np.array([g.center_xyz for g in gaps]).reshape(-1, 3)
        ann_c = np.array([g.center_xyz for g in ac.gaps]).reshape(-1, 3)
        pairs_ = match_centers(det_c, ann_c, max_distance=max_distance)
        by_ann = {a: (d, dist) for d, a, dist in pairs_}
        used = {d for d, _, _ in pairs_}
        for ai, ag in enumerate(ac.gaps):
            if ai in by_ann:
                d, dist = by_ann[ai]
                g = gaps[d]
                matches.append(GapMatch(ac.source, ag.label, g.id, dist, ag.n_points, int(g.n_points),
                                        ag.volume_cm3, float(g.volume_cm3)))
            else:
                matches.append(GapMatch(ac.source, ag.label, None, None, ag.n_points, None, ag.volume_cm3, None))
        fps.extend(f"{ac.source}:{gaps[d].id}" for d in range(len(gaps)) if d not in used)
        per_cloud.append({"source": ac.source, "annotated": len(ac.gaps), "detected": len(gaps),
                          "matched": len(pairs_)})
    return GapEvaluation(tuple(matches), tuple(fps), n_clouds, n_det, float(max_distance), tuple(per_cloud))


def evaluate_gaps(clouds: Iterable[AnnotatedCloud], *, detector: Any = None, config: Any = None,
                  max_distance: float | None = None) -> GapEvaluation:
    """Run the detector on each annotated cloud and score it.

    Args:
        clouds: the annotated clouds.
        detector: a :class:`reclaim.gaps.GapDetector` (built from ``config`` when None; the
            cloud's depth axis is used when the config does not set one).
        config: a :class:`reclaim.config.GapConfig` for that detector.
        max_distance: matching distance (m); default ``config.match_distance_m`` (25 mm).
    """
    from ..config import GapConfig
    from ..gaps import GapDetector

    cfg = config if config is not None else (detector.config if detector is not None else GapConfig())
    dist = float(cfg.match_distance_m if max_distance is None else max_distance)
    if not dist > 0 or not math.isfinite(dist):
        raise InputError(f"max_distance: expected a positive distance (m), found {max_distance}")
    detectors: dict[str, Any] = {}

    def run(ac: AnnotatedCloud):
        if detector is not None:
            return detector.detect(ac.points)
        axis = ac.depth_axis if config is None else cfg.depth_axis
        if axis not in detectors:
            detectors[axis] = GapDetector(cfg.model_copy(update={"depth_axis": axis}))
        return detectors[axis].detect(ac.points)

    return evaluate_detections(((ac, run(ac)) for ac in clouds), max_distance=dist)


def synthetic_clouds(seeds: Iterable[int], **kw: Any) -> list[AnnotatedCloud]:
    """Annotated synthetic clouds, one per seed (keywords go to ``make_drive_cloud``)."""
    from ..synth.clouds import make_drive_cloud

    return [AnnotatedCloud.from_synthetic(make_drive_cloud(int(s), **kw)) for s in seeds]


def load_annotated(paths: Iterable[str | os.PathLike[str]] | str | os.PathLike[str], *,
                   depth_axis: str = "z", volume_method: str = "integrated") -> list[AnnotatedCloud]:
    """Annotated clouds from files or folders (every ``*.pcd``, ``*.ply``, ``*.npz`` inside)."""
    items = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    files: list[Path] = []
    for p in map(Path, items):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in (".pcd", ".ply", ".npz"))
            if not found:
                raise InputError("expected annotated clouds (*.pcd, *.ply, *.npz) in this folder, found none", path=p)
            files.extend(found)
        elif p.is_file():
            files.append(p)
        else:
            raise InputError("no such file or folder", path=p)
    return [AnnotatedCloud.from_file(f, depth_axis=depth_axis, volume_method=volume_method) for f in files]
