"""Affordances: what the robot can do, with the parameters it needs.

``unscrew(screw, bit=...)``
    every screw with a known head type (the bit from :mod:`reclaim.screws.types`); screws
    without a type get ``bit=None`` and ``needs_inspection=True``.
``cut(wire, at=...)``
    one per suggested cut point (world coordinates when known, else pixels).
``lever(gap, at=..., direction=...)``
    every gap with a lever point (rim point and unit direction into the gap, opening width).
``grasp(part, at=..., width=...)``
    parts that nothing blocks: the centre of the mask's minimum-area rectangle, the gripper
    opening across its short side and the angle of that side (degrees, image frame).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..scene import Affordance, Predicate, Scene
from ..screws.types import bit_for

__all__ = ["derive_affordances"]


def _r(v, nd: int = 4):
    return None if v is None else [round(float(x), nd) for x in np.asarray(v).ravel()]


def derive_affordances(scene: Scene, predicates: list[Predicate]) -> list[Affordance]:
    """Affordances of a scene, given its predicates (``blocked_by`` decides what can be grasped)."""
    out: list[Affordance] = []
    n = 0

    def add(name: str, target: str, score: float, **params) -> None:
        nonlocal n
        out.append(Affordance(id=f"{name}_{n}", name=name, target=target, score=score, params=params))
        n += 1

    for s in scene.screws:
        if s.label == "artefact":
            continue
        bit = s.bit or bit_for(s.head_type)
        at = _r(s.world_xyz) if s.world_xyz is not None else _r(s.center_xy, 2)
        add("unscrew", s.id, s.score, bit=bit, at=at, frame="world" if s.world_xyz is not None else "image",
            needs_inspection=bit is None)
    for w in scene.wires:
        pts = w.cut_points_world if w.cut_points_world is not None and len(w.cut_points_world) else None
        for i, p in enumerate(pts if pts is not None else w.cut_points_xy):
            add("cut", w.id, w.score, at=_r(p), frame="world" if pts is not None else "image", index=i)
    for g in scene.gaps:
        if g.lever_at is None or g.lever_direction is None:
            continue
        add("lever", g.id, g.score, at=_r(g.lever_at), direction=_r(g.lever_direction),
            width_m=None if g.lever_width_m is None else round(g.lever_width_m, 4), frame=scene.frame)
    blocked = {p.args[0] for p in predicates if p.name == "blocked_by" and p.value}
    for c in scene.components:
        if c.id in blocked or c.label in ("bay", "background"):
            continue
        if c.mask is not None and c.mask.any():
            ys, xs = np.nonzero(c.mask)
            step = max(1, len(xs) // 20000)
            pts = np.column_stack([xs[::step], ys[::step]]).astype(np.float32)
            (cx, cy), (w, h), ang = cv2.minAreaRect(pts)
        else:
            x0, y0, x1, y1 = c.bbox_xyxy
            (cx, cy), (w, h), ang = ((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0, y1 - y0), 0.0
        width, angle = (w, ang) if w <= h else (h, ang + 90.0)
        at = _r(c.world_xyz) if c.world_xyz is not None else [round(float(cx), 2), round(float(cy), 2)]
        add("grasp", c.id, c.score, at=at, frame="world" if c.world_xyz is not None else "image",
            center_px=[round(float(cx), 2), round(float(cy), 2)], width_px=round(float(width), 2),
            angle_deg=round(float(angle) % 180.0, 2))
    return out
