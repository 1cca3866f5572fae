"""The TV's geometry from the two passes, and the safety checks on it.

Track frame (``docs/lcd.md``): x along the fixation edge, y away from it, z up from the track
surface; the fixation edge's face is the line y = 0 and the TV's bottom edge must lie on it.
Sensor 2's pass (along x) gives the left and right edges, hence W and the vertical frame widths;
sensor 1's pass (along y) gives the top and bottom edges, hence H and the horizontal frame
widths. The screen surface and the frame top come from the plateau heights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import LcdConfig
from .edges import PassEdges

__all__ = ["TVGeometry", "measure", "check_geometry"]


@dataclass(frozen=True)
class TVGeometry:
    """Measured TV, in the track frame (mm). Every value has a 1-sigma uncertainty.

    Attributes:
        corner: the start corner whose passes were used.
        width_mm, height_mm: outer size W and H.
        frame_mm: frame (bezel) width per side: ``left``, ``right``, ``top``, ``bottom``.
        outer_xyxy_mm: TV outline ``(x0, y0, x1, y1)``, x0 < x1, y0 < y1.
        inner_xyxy_mm: screen outline, same order.
        frame_top_z_mm: height of the frame top above the track (all four sides).
        screen_z_mm: height of the screen surface above the track (sensor 2).
        recess_mm: frame top minus screen surface (sensor 2).
        frame_tops_mm: frame top height seen at each side.
        sigmas_mm: uncertainty of each of the above, by the same names
            (``width``, ``height``, ``frame_left`` ..., ``x0``..., ``frame_top_z``, ``screen_z``,
            ``recess``).
        noise_mm: reading noise of each sensor (``"1"``, ``"2"``).
    """

    corner: str
    width_mm: float
    height_mm: float
    frame_mm: dict[str, float]
    outer_xyxy_mm: tuple[float, float, float, float]
    inner_xyxy_mm: tuple[float, float, float, float]
    frame_top_z_mm: float
    screen_z_mm: float
    recess_mm: float
    frame_tops_mm: dict[str, float]
    sigmas_mm: dict[str, float]
    noise_mm: dict[str, float]

    def to_dict(self) -> dict:
        r = lambda v: round(float(v), 3)  # noqa: E731
        return {"corner": self.corner, "width_mm": r(self.width_mm), "height_mm": r(self.height_mm),
                "frame_mm": {k: r(v) for k, v in self.frame_mm.items()},
                "outer_xyxy_mm": [r(v) for v in self.outer_xyxy_mm],
                "inner_xyxy_mm": [r(v) for v in self.inner_xyxy_mm],
                "frame_top_z_mm": r(self.frame_top_z_mm), "screen_z_mm": r(self.screen_z_mm),
                "recess_mm": r(self.recess_mm),
                "frame_tops_mm": {k: r(v) for k, v in self.frame_tops_mm.items()},
                "sigmas_mm": {k: round(float(v), 4) for k, v in self.sigmas_mm.items()},
                "noise_mm": {k: round(float(v), 4) for k, v in self.noise_mm.items()}}


def _hyp(*v: float) -> float:
    return math.sqrt(sum(x * x for x in v))


def measure(pass1: PassEdges, pass2: PassEdges) -> TVGeometry:
    """Combine sensor 1's and sensor 2's passes (both with four edges) into a :class:`TVGeometry`.

    Args:
        pass1: sensor 1's pass (along y), ``ok``.
        pass2: sensor 2's pass (along x), ``ok``, from the same corner.

    Raises:
        ValueError: a pass lacks its four edges or the corners differ (a programming error:
            :func:`reclaim.lcd.plan` checks this first).
    """
    if not (pass1.ok and pass2.ok) or pass1.corner != pass2.corner or pass1.sensor != 1 or pass2.sensor != 2:
        raise ValueError("measure() needs sensor 1's and sensor 2's passes, both with four edges, one corner")
    e = {ed.name: ed for ed in (*pass1.edges, *pass2.edges)}
    x0, x1 = e["outer_left"].position_mm, e["outer_right"].position_mm
    y0, y1 = e["outer_bottom"].position_mm, e["outer_top"].position_mm
    ix0, ix1 = e["inner_left"].position_mm, e["inner_right"].position_mm
    iy0, iy1 = e["inner_bottom"].position_mm, e["inner_top"].position_mm
    s = {n: ed.sigma_mm for n, ed in e.items()}
    frames = {"left": ix0 - x0, "right": x1 - ix1, "bottom": iy0 - y0, "top": y1 - iy1}
    sig = {
        "width": _hyp(s["outer_left"], s["outer_right"]),
        "height": _hyp(s["outer_bottom"], s["outer_top"]),
        "frame_left": _hyp(s["inner_left"], s["outer_left"]),
        "frame_right": _hyp(s["inner_right"], s["outer_right"]),
        "frame_bottom": _hyp(s["inner_bottom"], s["outer_bottom"]),
        "frame_top": _hyp(s["inner_top"], s["outer_top"]),
        "x0": s["outer_left"], "x1": s["outer_right"], "y0": s["outer_bottom"], "y1": s["outer_top"],
    }
    near_far = {("top-right", 2): ("right", "left"), ("bottom-left", 2): ("left", "right"),
                ("top-right", 1): ("top", "bottom"), ("bottom-left", 1): ("bottom", "top")}
    tops: dict[str, float] = {}
    tsig: dict[str, float] = {}
    for p in (pass1, pass2):
        near, far = near_far[(p.corner, p.sensor)]
        tops[near], tops[far] = p.heights_mm["frame_near"], p.heights_mm["frame_far"]
        tsig[near], tsig[far] = p.height_sigmas_mm["frame_near"], p.height_sigmas_mm["frame_far"]
    frame_top = sum(tops.values()) / 4
    frame_top_s = _hyp(*tsig.values()) / 4
    f2 = 0.5 * (pass2.heights_mm["frame_near"] + pass2.heights_mm["frame_far"])
    f2s = 0.5 * _hyp(pass2.height_sigmas_mm["frame_near"], pass2.height_sigmas_mm["frame_far"])
    screen, screen_s = pass2.heights_mm["screen"], pass2.height_sigmas_mm["screen"]
    sig.update(frame_top_z=frame_top_s, screen_z=screen_s, recess=_hyp(f2s, screen_s))
    return TVGeometry(
        corner=pass2.corner, width_mm=x1 - x0, height_mm=y1 - y0, frame_mm=frames,
        outer_xyxy_mm=(x0, y0, x1, y1), inner_xyxy_mm=(ix0, iy0, ix1, iy1),
        frame_top_z_mm=frame_top, screen_z_mm=screen, recess_mm=f2 - screen, frame_tops_mm=tops,
        sigmas_mm=sig, noise_mm={"1": pass1.noise_mm, "2": pass2.noise_mm})


def check_geometry(geom: TVGeometry, *, config: LcdConfig | None = None) -> list[str]:
    """The safety checks; returns the reasons to refuse (empty when the geometry is fine).

    Checks: the TV lies against the fixation edge (bottom edge at y = 0 within
    ``placement_tolerance_mm``); W and H within the configured TV sizes; every frame width
    within ``[min_frame_width_mm, max_frame_width_mm]`` and opposite frames within
    ``frame_width_tolerance_mm`` of each other; the four frame tops level within
    ``level_tolerance_mm``; the tool and safety margin fit on the narrowest frame.
    """
    cfg = config or LcdConfig()
    out: list[str] = []
    y0 = geom.outer_xyxy_mm[1]
    if abs(y0) > cfg.placement_tolerance_mm:
        out.append(f"TV not against the fixation edge: its bottom edge is at y = {y0:.1f} "
                   f"± {geom.sigmas_mm['y0']:.1f} mm, expected 0 ± {cfg.placement_tolerance_mm:g} mm")
    if not cfg.min_width_mm <= geom.width_mm <= cfg.max_width_mm:
        out.append(f"width W = {geom.width_mm:.1f} mm outside the accepted TV sizes "
                   f"[{cfg.min_width_mm:g}, {cfg.max_width_mm:g}] mm")
    if not cfg.min_height_mm <= geom.height_mm <= cfg.max_height_mm:
        out.append(f"height H = {geom.height_mm:.1f} mm outside the accepted TV sizes "
                   f"[{cfg.min_height_mm:g}, {cfg.max_height_mm:g}] mm")
    for side, f in geom.frame_mm.items():
        if not cfg.min_frame_width_mm <= f <= cfg.max_frame_width_mm:
            out.append(f"inconsistent frame widths: {side} frame {f:.1f} mm outside "
                       f"[{cfg.min_frame_width_mm:g}, {cfg.max_frame_width_mm:g}] mm")
    for a, b in (("left", "right"), ("top", "bottom")):
        diff = abs(geom.frame_mm[a] - geom.frame_mm[b])
        if diff > cfg.frame_width_tolerance_mm:
            out.append(f"inconsistent frame widths: {a} {geom.frame_mm[a]:.1f} mm and {b} "
                       f"{geom.frame_mm[b]:.1f} mm differ by {diff:.1f} mm "
                       f"(> {cfg.frame_width_tolerance_mm:g} mm)")
    tops = geom.frame_tops_mm
    spread = max(tops.values()) - min(tops.values())
    if spread > cfg.level_tolerance_mm:
        out.append("TV does not lie flat: frame tops at " +
                   ", ".join(f"{k} {v:.1f}" for k, v in tops.items()) +
                   f" mm differ by {spread:.1f} mm (> {cfg.level_tolerance_mm:g} mm)")
    need = cfg.safety_margin_mm + 2 * cfg.tool_radius_mm
    narrow = min(geom.frame_mm, key=geom.frame_mm.get)
    if geom.frame_mm[narrow] < need:
        out.append(f"frame too narrow for the cut: the {narrow} frame is {geom.frame_mm[narrow]:.1f} mm, "
                   f"the tool and margin need {need:.1f} mm")
    if geom.recess_mm <= 0:
        out.append(f"no screen recess: the screen lies {-geom.recess_mm:.1f} mm above the frame top")
    return out
