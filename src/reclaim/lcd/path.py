"""The milling path: an anticlockwise rectangle on the frame, just outside the screen.

The tool centre runs ``safety_margin_mm + tool_radius_mm`` outside the screen outline (the
inner frame edge), so the cut's inner side keeps ``safety_margin_mm`` off the screen. It starts
at the rectangle's corner at the start corner, plunges to ``recess + cut_depth_extra_mm`` below
the frame top (the depth comes from sensor 2's frame and screen plateaus), goes round
anticlockwise seen from above (+z), retracts and returns to where the head was at the start of
the scan. Coordinates are the track frame's (mm); z is the tool tip's height above the track.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import LcdConfig
from .geometry import TVGeometry

__all__ = ["Move", "MillingPath", "milling_path"]


@dataclass(frozen=True)
class Move:
    """One step of the path.

    Attributes:
        kind: ``rapid`` (G0), ``plunge``/``cut`` (G1), ``pause`` (M0), ``spindle_on`` (M3),
            ``spindle_off`` (M5).
        x, y, z: target (mm, track frame); ``None`` = unchanged.
        feed_mm_min: feed of a G1 move.
        comment: what the move is for.
    """

    kind: str
    x: float | None = None
    y: float | None = None
    z: float | None = None
    feed_mm_min: float | None = None
    comment: str = ""

    def to_dict(self) -> dict:
        d: dict = {"kind": self.kind}
        for k in ("x", "y", "z", "feed_mm_min"):
            v = getattr(self, k)
            if v is not None:
                d[k] = round(float(v), 3)
        if self.comment:
            d["comment"] = self.comment
        return d


@dataclass(frozen=True, eq=False)
class MillingPath:
    """A proposed cut, for the operator to confirm.

    Attributes:
        corner: start corner.
        start_xy_mm: the start point (tool centre), the rectangle's corner at ``corner``.
        rectangle_xy_mm: (5, 2) tool-centre corners in cutting order, anticlockwise, closed
            (last = first).
        initial_xy_mm: where the head was at the scan's start; the path returns there.
        z_safe_mm, z_cut_mm: travel height and cutting height of the tool tip.
        cut_depth_mm: depth of the cut below the frame top.
        offset_mm: tool centre distance outside the screen outline.
        moves: the whole sequence.
    """

    corner: str
    start_xy_mm: tuple[float, float]
    rectangle_xy_mm: np.ndarray
    initial_xy_mm: tuple[float, float]
    z_safe_mm: float
    z_cut_mm: float
    cut_depth_mm: float
    offset_mm: float
    tool_radius_mm: float
    safety_margin_mm: float
    feed_mm_min: float
    spindle_rpm: float
    moves: tuple[Move, ...]

    @property
    def signed_area_mm2(self) -> float:
        """Shoelace area of the rectangle: positive for anticlockwise."""
        p = self.rectangle_xy_mm
        return float(0.5 * np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1]))

    def to_dict(self) -> dict:
        r = lambda v: round(float(v), 3)  # noqa: E731
        return {"corner": self.corner, "start_xy_mm": [r(v) for v in self.start_xy_mm],
                "rectangle_xy_mm": [[r(a), r(b)] for a, b in self.rectangle_xy_mm],
                "direction": "anticlockwise", "initial_xy_mm": [r(v) for v in self.initial_xy_mm],
                "z_safe_mm": r(self.z_safe_mm), "z_cut_mm": r(self.z_cut_mm),
                "cut_depth_mm": r(self.cut_depth_mm), "offset_mm": r(self.offset_mm),
                "tool_radius_mm": r(self.tool_radius_mm), "safety_margin_mm": r(self.safety_margin_mm),
                "feed_mm_min": r(self.feed_mm_min), "spindle_rpm": r(self.spindle_rpm),
                "moves": [m.to_dict() for m in self.moves]}


def milling_path(geom: TVGeometry, *, initial_xy_mm: tuple[float, float],
                 config: LcdConfig | None = None) -> MillingPath:
    """The anticlockwise milling rectangle for a measured TV.

    Args:
        geom: the measured TV (checked with :func:`~reclaim.lcd.geometry.check_geometry`).
        initial_xy_mm: head position to return to (mm, track frame).
        config: margin, tool, feeds, heights.

    Returns:
        The :class:`MillingPath`.

    Example:
        >>> from reclaim.lcd.geometry import TVGeometry
        >>> g = TVGeometry("top-right", 500, 300, {"left": 20, "right": 20, "top": 20, "bottom": 20},
        ...                (0, 0, 500, 300), (20, 20, 480, 280), 60, 54, 6, {}, {}, {})
        >>> p = milling_path(g, initial_xy_mm=(600, 150))
        >>> p.start_xy_mm, p.rectangle_xy_mm[1].tolist(), p.z_cut_mm, p.signed_area_mm2 > 0
        ((488.0, 288.0), [12.0, 288.0], 53.0, True)
    """
    cfg = config or LcdConfig()
    off = cfg.safety_margin_mm + cfg.tool_radius_mm
    ix0, iy0, ix1, iy1 = geom.inner_xyxy_mm
    x0, y0, x1, y1 = ix0 - off, iy0 - off, ix1 + off, iy1 + off
    if geom.corner == "top-right":
        pts = [(x1, y1), (x0, y1), (x0, y0), (x1, y0), (x1, y1)]
    else:
        pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    rect = np.asarray(pts, dtype=np.float64)
    depth = geom.recess_mm + cfg.cut_depth_extra_mm
    z_cut = geom.frame_top_z_mm - depth
    z_safe = geom.frame_top_z_mm + cfg.safe_z_mm
    sx, sy = float(rect[0, 0]), float(rect[0, 1])
    moves = [Move("rapid", z=z_safe, comment="up to the travel height"),
             Move("rapid", x=sx, y=sy, comment="to the start point")]
    if cfg.confirm_pause:
        moves.append(Move("pause", comment="operator: confirm the start point, then resume"))
    moves += [Move("spindle_on", comment=f"spindle on {cfg.spindle_rpm:g} rpm"),
              Move("plunge", z=z_cut, feed_mm_min=cfg.plunge_feed_mm_min,
                   comment=f"plunge {depth:.2f} mm into the frame")]
    sides = ("top", "left", "bottom", "right") if geom.corner == "top-right" else ("bottom", "right", "top", "left")
    for (x, y), side in zip(rect[1:], sides, strict=True):
        moves.append(Move("cut", x=float(x), y=float(y), feed_mm_min=cfg.feed_mm_min, comment=f"{side} side"))
    moves += [Move("rapid", z=z_safe, comment="retract"), Move("spindle_off"),
              Move("rapid", x=float(initial_xy_mm[0]), y=float(initial_xy_mm[1]),
                   comment="back to the initial position")]
    return MillingPath(corner=geom.corner, start_xy_mm=(sx, sy), rectangle_xy_mm=rect,
                       initial_xy_mm=(float(initial_xy_mm[0]), float(initial_xy_mm[1])),
                       z_safe_mm=z_safe, z_cut_mm=z_cut, cut_depth_mm=depth, offset_mm=off,
                       tool_radius_mm=cfg.tool_radius_mm, safety_margin_mm=cfg.safety_margin_mm,
                       feed_mm_min=cfg.feed_mm_min, spindle_rpm=cfg.spindle_rpm, moves=tuple(moves))
