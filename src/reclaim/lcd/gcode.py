"""Plain G-code of a milling path: G21 (mm), G90 (absolute), G0/G1 with feed, M3/M5, M0, M30.

The program is a *proposal*: its header says so, it stops (M0) at the start point for the
operator to confirm when ``confirm_pause`` is on, and reclaim never sends it anywhere. The
coordinates are the track frame's; the controller's work offset (e.g. G54) must put the
track frame's origin at the fixation edge's face and z = 0 on the track surface.
"""

from __future__ import annotations

from .geometry import TVGeometry
from .path import MillingPath

__all__ = ["to_gcode"]


def _n(v: float) -> str:
    s = f"{v:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _c(text: str) -> str:
    """A G-code comment; parentheses inside are not allowed, so they become brackets."""
    return "(" + text.replace("(", "[").replace(")", "]") + ")"


def to_gcode(path: MillingPath, geometry: TVGeometry, *, version: str = "") -> str:
    r"""The G-code program of ``path``, with the measured geometry in comments.

    Args:
        path: the milling path.
        geometry: the TV it was computed from (written into the header).
        version: reclaim's version for the header.

    Returns:
        The program text (lines end with ``\\n``).
    """
    g, s = geometry, geometry.sigmas_mm
    fr = g.frame_mm
    lines = [
        "%",
        _c("PROPOSAL by reclaim " + (version + " " if version else "") +
           "- NOT SENT TO ANY MACHINE: the operator checks it and confirms the start point before cutting"),
        _c(f"start corner {path.corner}; start point X{_n(path.start_xy_mm[0])} Y{_n(path.start_xy_mm[1])}"),
        _c(f"TV W = {g.width_mm:.2f} +- {s['width']:.2f} mm, H = {g.height_mm:.2f} +- {s['height']:.2f} mm"),
        _c(f"frames left {fr['left']:.2f}, right {fr['right']:.2f}, top {fr['top']:.2f}, "
           f"bottom {fr['bottom']:.2f} mm"),
        _c(f"outline X{_n(g.outer_xyxy_mm[0])}..{_n(g.outer_xyxy_mm[2])} "
           f"Y{_n(g.outer_xyxy_mm[1])}..{_n(g.outer_xyxy_mm[3])}; screen "
           f"X{_n(g.inner_xyxy_mm[0])}..{_n(g.inner_xyxy_mm[2])} Y{_n(g.inner_xyxy_mm[1])}..{_n(g.inner_xyxy_mm[3])}"),
        _c(f"frame top z = {g.frame_top_z_mm:.2f} mm, screen surface z = {g.screen_z_mm:.2f} +- "
           f"{s['screen_z']:.2f} mm, recess {g.recess_mm:.2f} mm, cut depth {path.cut_depth_mm:.2f} mm"),
        _c(f"tool radius {path.tool_radius_mm:g} mm, safety margin {path.safety_margin_mm:g} mm "
           f"off the screen; anticlockwise"),
        _c("track frame: x along the fixation edge, y away from it, z up from the track"),
        "G21 " + _c("millimetres"),
        "G90 " + _c("absolute coordinates"),
        "G17 " + _c("XY plane"),
    ]
    for m in path.moves:
        words: list[str] = []
        if m.kind == "rapid":
            words.append("G0")
        elif m.kind in ("cut", "plunge"):
            words.append("G1")
        elif m.kind == "pause":
            lines.append("M0 " + _c(m.comment))
            continue
        elif m.kind == "spindle_on":
            lines.append(f"M3 S{_n(path.spindle_rpm)} " + _c(m.comment))
            continue
        elif m.kind == "spindle_off":
            lines.append("M5 " + _c("spindle off"))
            continue
        for axis in ("x", "y", "z"):
            v = getattr(m, axis)
            if v is not None:
                words.append(f"{axis.upper()}{_n(v)}")
        if m.feed_mm_min is not None:
            words.append(f"F{_n(m.feed_mm_min)}")
        lines.append(" ".join(words) + (" " + _c(m.comment) if m.comment else ""))
    lines += ["M30 " + _c("end"), "%"]
    return "\n".join(lines) + "\n"
