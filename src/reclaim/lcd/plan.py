"""From the two sensors' scans to a proposed milling path, or a refusal with its reasons.

Rules (safety first):

* each pass must show its four edges in the expected order, else refuse;
* a broken frame at the start corner marks that corner damaged: from the default corner
  (top-right) the answer is "rescan from bottom-left"; when both corners are damaged it is
  "manual mode";
* the placement and size checks of :func:`~reclaim.lcd.geometry.check_geometry` must pass;
* only then a :class:`~reclaim.lcd.path.MillingPath` is proposed. Nothing is sent to a machine.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from ..config import LcdConfig
from ..errors import InputError
from .edges import PassEdges, detect_pass
from .geometry import TVGeometry, check_geometry, measure
from .path import MillingPath, milling_path
from .scan import CORNERS, Scan, check_corner, other_corner

__all__ = ["SCHEMA", "LcdResult", "plan", "plan_tv"]

SCHEMA = "reclaim.lcd/1"


@dataclass(frozen=True, eq=False)
class LcdResult:
    """The answer for one TV; falsy unless a path is proposed.

    Attributes:
        ok: a path is proposed (``mode == "automatic"``).
        mode: ``automatic`` (path proposed), ``refused`` (a check failed), ``rescan`` (the
            corner scanned is damaged: scan ``next_corner``) or ``manual`` (both corners damaged).
        corner: the corner whose scans were used last.
        reasons: why there is no path (empty when ``ok``).
        geometry: the measured TV, where the passes allowed measuring it.
        path: the proposed path, only when ``ok``.
        passes: per corner, sensor number -> :class:`~reclaim.lcd.edges.PassEdges`.
        damaged_corners: corners found or declared damaged.
        next_corner: the corner to scan next (``rescan`` only).
        timing_ms: computation time.
    """

    ok: bool
    mode: str
    corner: str | None
    reasons: tuple[str, ...] = ()
    geometry: TVGeometry | None = None
    path: MillingPath | None = None
    passes: dict[str, dict[int, PassEdges]] = field(default_factory=dict)
    damaged_corners: tuple[str, ...] = ()
    next_corner: str | None = None
    timing_ms: float = 0.0

    def __bool__(self) -> bool:
        return self.ok

    def to_dict(self, *, config: LcdConfig | None = None) -> dict:
        """JSON-ready dict (schema ``reclaim.lcd/1``); never NaN."""
        from .._codec import clean_json

        d = {"schema": SCHEMA, "ok": self.ok, "mode": self.mode, "corner": self.corner,
             "reasons": list(self.reasons), "damaged_corners": list(self.damaged_corners),
             "next_corner": self.next_corner,
             "note": "proposal only: the operator confirms the start point; nothing was sent to a machine",
             "geometry": self.geometry.to_dict() if self.geometry else None,
             "path": self.path.to_dict() if self.path else None,
             "passes": {c: {str(s): p.to_dict() for s, p in ps.items()} for c, ps in self.passes.items()},
             "timing_ms": round(self.timing_ms, 3)}
        if config is not None:
            d["config"] = config.to_dict()
        return clean_json(d)

    def to_json(self, *, config: LcdConfig | None = None) -> str:
        return json.dumps(self.to_dict(config=config), indent=2, allow_nan=False)

    def gcode(self) -> str:
        """The G-code of the proposed path.

        Raises:
            InputError: there is no path (the reasons are in the message).
        """
        if not self.ok or self.path is None or self.geometry is None:
            raise InputError("no milling path to write: " + "; ".join(self.reasons))
        from .. import __version__
        from .gcode import to_gcode

        return to_gcode(self.path, self.geometry, version=__version__)


def _check_pair(scan1: Scan, scan2: Scan) -> None:
    if scan1.sensor != 1:
        raise InputError(f"expected sensor 1's scan first, found sensor {scan1.sensor}", path=scan1.source)
    if scan2.sensor != 2:
        raise InputError(f"expected sensor 2's scan second, found sensor {scan2.sensor}", path=scan2.source)


def plan(scan1: Scan, scan2: Scan, *, corner: str | None = None, damaged: Iterable[str] = (),
         config: LcdConfig | None = None) -> LcdResult:
    """Measure the TV from one corner's two scans and propose the milling path.

    Args:
        scan1: sensor 1's pass (along y).
        scan2: sensor 2's pass (along x).
        corner: the start corner; defaults to the scans' header, then ``"top-right"``.
        damaged: corners already known to be damaged (by the operator or an earlier scan).
        config: :class:`~reclaim.config.LcdConfig`.

    Returns:
        The :class:`LcdResult`.

    Raises:
        InputError: the scans are malformed (wrong sensor, not a straight pass ...).
    """
    t0 = time.perf_counter()
    cfg = config or LcdConfig()
    _check_pair(scan1, scan2)
    corner = check_corner(corner or scan2.corner or scan1.corner or CORNERS[0])
    known = tuple(check_corner(c, where="damaged") for c in dict.fromkeys(damaged))
    p1 = detect_pass(scan1, corner=corner, config=cfg)
    p2 = detect_pass(scan2, corner=corner, config=cfg)
    passes = {corner: {1: p1, 2: p2}}
    ms = lambda: (time.perf_counter() - t0) * 1e3  # noqa: E731
    if p1.damaged or p2.damaged or corner in known:
        dmg = tuple(dict.fromkeys((*known, corner)))
        why = [p.problem for p in (p1, p2) if p.damaged] or [f"the {corner} corner is marked damaged"]
        alt = other_corner(corner)
        if alt in dmg:
            return LcdResult(False, "manual", corner, (*why, "both start corners are damaged: manual mode"),
                             passes=passes, damaged_corners=dmg, timing_ms=ms())
        return LcdResult(False, "rescan", corner, (*why, f"{corner} corner damaged: scan from the {alt} corner"),
                         passes=passes, damaged_corners=dmg, next_corner=alt, timing_ms=ms())
    problems = tuple(p.problem for p in (p1, p2) if p.problem)
    if problems:
        return LcdResult(False, "refused", corner, ("the scan does not show the four edges: " + problems[0],
                                                    *problems[1:]),
                         passes=passes, damaged_corners=known, timing_ms=ms())
    geom = measure(p1, p2)
    reasons = check_geometry(geom, config=cfg)
    if reasons:
        return LcdResult(False, "refused", corner, tuple(reasons), geometry=geom, passes=passes,
                         damaged_corners=known, timing_ms=ms())
    initial = (float(scan2.x_mm[0]), float(scan2.y_mm[0]))
    path = milling_path(geom, initial_xy_mm=initial, config=cfg)
    return LcdResult(True, "automatic", corner, (), geometry=geom, path=path, passes=passes,
                     damaged_corners=known, timing_ms=ms())


def plan_tv(scans: Mapping[str, tuple[Scan, Scan]], *, damaged: Iterable[str] = (),
            config: LcdConfig | None = None) -> LcdResult:
    """The whole rule: default corner first, the alternative when it is damaged, else manual.

    Args:
        scans: corner -> (sensor 1 scan, sensor 2 scan); either corner may be missing.
        damaged: corners declared damaged by the operator (their scans are not used).
        config: :class:`~reclaim.config.LcdConfig`.

    Returns:
        The :class:`LcdResult` of the corner that decided; ``passes`` holds every corner tried.
    """
    t0 = time.perf_counter()
    for c in scans:
        check_corner(c, where="scans")
    known = list(dict.fromkeys(check_corner(c, where="damaged") for c in damaged))
    tried: dict[str, dict[int, PassEdges]] = {}
    reasons: list[str] = [f"the {c} corner is marked damaged" for c in known]
    for corner in CORNERS:
        if corner in known:
            continue
        if corner not in scans:
            return LcdResult(False, "rescan", None, (*reasons, f"no scans from the {corner} corner: scan it"),
                             passes=tried, damaged_corners=tuple(known), next_corner=corner,
                             timing_ms=(time.perf_counter() - t0) * 1e3)
        s1, s2 = scans[corner]
        res = plan(s1, s2, corner=corner, damaged=known, config=config)
        tried.update(res.passes)
        if res.mode == "rescan" or corner in res.damaged_corners:
            known = list(res.damaged_corners)
            reasons += [r for r in res.reasons if "scan from the" not in r]
            continue
        return LcdResult(res.ok, res.mode, res.corner, (*reasons, *res.reasons) if not res.ok else (),
                         geometry=res.geometry, path=res.path, passes=tried,
                         damaged_corners=tuple(known), timing_ms=(time.perf_counter() - t0) * 1e3)
    return LcdResult(False, "manual", None,
                     tuple(dict.fromkeys((*[r for r in reasons if "manual mode" not in r],
                                          "both start corners are damaged: manual mode"))),
                     passes=tried, damaged_corners=tuple(known),
                     timing_ms=(time.perf_counter() - t0) * 1e3)
