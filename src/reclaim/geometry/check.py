"""The ruler check: hand-measured world points against the six transformations.

Given world points measured by hand (e.g. marks on the table measured with a ruler) and
where they appear in the monocular and the stereo image, :func:`ruler_check` reports, per
point and overall, the error in mm of each transformation of the thesis:

* ``mono_to_world``: the mono pixel lifted (depth given, else the table plane) vs the truth;
* ``world_to_mono``: the truth projected into the mono image vs the marked pixel (px, and mm
  at the point's depth);
* ``stereo_to_world`` / ``world_to_stereo``: the same for the stereo (left) camera;
* ``stereo_to_mono``: the stereo pixel lifted (depth given, else the table plane) and carried
  into the mono camera frame, against the mono mark at that depth (mm, and the pixel error of
  its projection against the mark); needs both marks; the world truth is not used;
* ``mono_to_stereo``: the other way round.

The CSV read by :func:`read_ruler_points` (and ``reclaim calibrate check``) has a header
and the columns ``id, x_m, y_m, z_m, mono_u, mono_v, stereo_u, stereo_v`` and optionally
``mono_depth_m, stereo_depth_m``; an empty cell means "not visible" / "not known".
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CalibrationError, InputError
from .camera import as_points
from .project import Projector

__all__ = ["RulerPoints", "RulerCheck", "ruler_check", "read_ruler_points", "TRANSFORMATIONS"]

TRANSFORMATIONS = ("mono_to_world", "world_to_mono", "stereo_to_world", "world_to_stereo",
                   "stereo_to_mono", "mono_to_stereo")
REQUIRED = ("id", "x_m", "y_m", "z_m", "mono_u", "mono_v", "stereo_u", "stereo_v")
OPTIONAL = ("mono_depth_m", "stereo_depth_m")


@dataclass(frozen=True)
class RulerPoints:
    """Hand-measured points.

    Attributes:
        ids: (N,) names.
        world: (N, 3) world coordinates (m) at the monocular view's table state.
        mono_px: (N, 2) where they appear in the mono image (NaN = not visible).
        stereo_px: (N, 2) where they appear in the stereo (left) image (NaN = not visible).
        mono_depth: (N,) z depth (m) in the mono camera, NaN = use the table plane.
        stereo_depth: (N,) z depth (m) in the stereo camera, NaN = use the table plane.
    """

    ids: tuple[str, ...]
    world: np.ndarray
    mono_px: np.ndarray
    stereo_px: np.ndarray
    mono_depth: np.ndarray
    stereo_depth: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)


def _num(cell: str | None, where: str) -> float:
    if cell is None or cell.strip() == "":
        return float("nan")
    try:
        return float(cell)
    except ValueError:
        raise InputError(f"{where}: expected a number, found {cell!r}") from None


def read_ruler_points(path: str | Path) -> RulerPoints:
    """Read the ruler-check CSV (columns in the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise InputError("ruler-check CSV not found", path=p)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
            header = rows[0].keys() if rows else []
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"not a readable CSV ({exc})", path=p) from exc
    if not rows:
        raise InputError(f"expected a header {','.join(REQUIRED)} and at least one row, found none",
                         path=p)
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(f"missing columns {missing}; expected {','.join(REQUIRED)}"
                         f"[,{','.join(OPTIONAL)}], found {list(header)}", path=p)
    vals = {c: np.array([_num(r.get(c), f"{p}: row {i + 2} column {c}") for i, r in enumerate(rows)])
            for c in REQUIRED[1:] + OPTIONAL}
    world = np.column_stack([vals["x_m"], vals["y_m"], vals["z_m"]])
    if not np.isfinite(world).all():
        bad = [rows[i]["id"] for i in np.flatnonzero(~np.isfinite(world).all(axis=1))]
        raise InputError(f"world coordinates x_m, y_m, z_m are required for every point; missing for {bad}",
                         path=p)
    return RulerPoints(tuple(str(r["id"]) for r in rows), world,
                       np.column_stack([vals["mono_u"], vals["mono_v"]]),
                       np.column_stack([vals["stereo_u"], vals["stereo_v"]]),
                       vals["mono_depth_m"], vals["stereo_depth_m"])


@dataclass(frozen=True)
class RulerCheck:
    """Result of :func:`ruler_check`.

    Attributes:
        ids: point names.
        errors_mm: per transformation, (N,) error in mm (NaN where the point is not visible).
        errors_px: per transformation, (N,) pixel error where one applies (else NaN).
        n_sources: per transformation, how each lifted point got its depth.
    """

    ids: tuple[str, ...]
    errors_mm: dict[str, np.ndarray]
    errors_px: dict[str, np.ndarray]
    sources: dict[str, np.ndarray] = field(default_factory=dict)

    def summary(self) -> dict[str, dict[str, float | int | None]]:
        """Per transformation: n, mean, RMS and max error in mm (and mean px)."""
        out: dict[str, dict[str, float | int | None]] = {}
        for t in TRANSFORMATIONS:
            e = self.errors_mm[t]
            ok = np.isfinite(e)
            px = self.errors_px[t]
            pk = np.isfinite(px)
            out[t] = {"n": int(ok.sum()),
                      "mean_mm": float(e[ok].mean()) if ok.any() else None,
                      "rms_mm": float(np.sqrt((e[ok] ** 2).mean())) if ok.any() else None,
                      "max_mm": float(e[ok].max()) if ok.any() else None,
                      "mean_px": float(px[pk].mean()) if pk.any() else None}
        return out

    def per_point(self) -> list[dict[str, Any]]:
        rows = []
        for i, pid in enumerate(self.ids):
            row: dict[str, Any] = {"id": pid}
            for t in TRANSFORMATIONS:
                v = self.errors_mm[t][i]
                row[f"{t}_mm"] = float(v) if np.isfinite(v) else None
            rows.append(row)
        return rows

    def to_dict(self) -> dict[str, Any]:
        return {"summary": self.summary(), "points": self.per_point()}


def ruler_check(points: RulerPoints, projector: Projector, *, mono: str = "monocular",
                stereo: str = "stereo", mono_angle_deg: float | None = 0.0,
                stereo_angle_deg: float | None = 45.0) -> RulerCheck:
    """Errors of the six transformations on hand-measured points.

    Args:
        points: the measured points; world coordinates are at the mono view's table state.
        projector: cameras and frame graph of the rig.
        mono: monocular camera frame name.
        stereo: stereo (left) camera frame name.
        mono_angle_deg: table angle of the monocular view.
        stereo_angle_deg: table angle of the stereo view.
    """
    if len(points) == 0:
        raise CalibrationError("ruler check: no points")
    for cam in (mono, stereo):
        projector.camera(cam)
    Xw = as_points(points.world, "world points", 3)
    n = len(Xw)
    em: dict[str, np.ndarray] = {}
    ep: dict[str, np.ndarray] = {}
    srcs: dict[str, np.ndarray] = {}
    views = {"mono": (mono, mono_angle_deg, points.mono_px, points.mono_depth),
             "stereo": (stereo, stereo_angle_deg, points.stereo_px, points.stereo_depth)}
    for key, (cam, ang, px, dep) in views.items():
        M = projector.relate(cam, projector.world, target_angle=ang, source_angle=mono_angle_deg)
        Xc = Xw @ M[:3, :3].T + M[:3, 3]
        vis = np.isfinite(px).all(axis=1)
        # pixel -> world
        e = np.full(n, np.nan)
        s = np.full(n, "none", dtype=object)
        if vis.any():
            L = projector.lift(px[vis], cam, angle_deg=ang, depth=dep[vis],
                               frame_angle_deg=mono_angle_deg)
            e[vis] = np.linalg.norm(L.points - Xw[vis], axis=1) * 1000
            s[vis] = L.source
        em[f"{key}_to_world"], srcs[f"{key}_to_world"] = e, s.astype(str)
        ep[f"{key}_to_world"] = np.full(n, np.nan)
        # world -> pixel
        proj = projector.camera(cam).project(Xc)
        epx = np.linalg.norm(proj - px, axis=1)
        back = projector.camera(cam).unproject(px, Xc[:, 2]) if n else np.zeros((0, 3))
        em[f"world_to_{key}"] = np.linalg.norm(back - Xc, axis=1) * 1000
        ep[f"world_to_{key}"] = epx
    for a, b in (("stereo", "mono"), ("mono", "stereo")):
        cam_a, ang_a, px_a, dep_a = views[a]
        cam_b, ang_b, px_b, _ = views[b]
        vis = np.isfinite(px_a).all(axis=1) & np.isfinite(px_b).all(axis=1)
        e = np.full(n, np.nan)
        epx = np.full(n, np.nan)
        if vis.any():
            L = projector.lift(px_a[vis], cam_a, angle_deg=ang_a, depth=dep_a[vis], frame=cam_b,
                               frame_angle_deg=ang_b)
            seen = projector.camera(cam_b).unproject(px_b[vis], L.points[:, 2])
            e[vis] = np.linalg.norm(L.points - seen, axis=1) * 1000
            epx[vis] = np.linalg.norm(projector.camera(cam_b).project(L.points) - px_b[vis], axis=1)
        em[f"{a}_to_{b}"], ep[f"{a}_to_{b}"] = e, epx
    return RulerCheck(points.ids, em, ep, srcs)
