"""Builders shared by tests: random entities and scenes from a seed."""

from __future__ import annotations

import numpy as np

from reclaim.scene import (
    Affordance,
    Change,
    Component,
    Gap,
    Predicate,
    Scene,
    SceneReport,
    Screw,
    Wire,
)


def random_mask(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    m = np.zeros((h, w), bool)
    for _ in range(int(rng.integers(0, 4))):
        y0, x0 = rng.integers(0, h), rng.integers(0, w)
        m[y0 : y0 + rng.integers(1, h), x0 : x0 + rng.integers(1, w)] = True
    m ^= rng.random((h, w)) < 0.02
    return m


def random_scene(rng: np.random.Generator, *, h: int = 48, w: int = 64) -> Scene:
    """A scene with every entity kind, random values, masks and NaN-free floats."""
    comps = [Component.from_mask(random_mask(rng, h, w), id=f"c_{i}", label=str(rng.choice(["pcb", "platter", "magnet"])),
                                 score=float(rng.random()), height_m=None if rng.random() < 0.5 else float(rng.random()),
                                 world_xyz=None if rng.random() < 0.5 else rng.normal(size=3))
             for i in range(int(rng.integers(0, 4)))]
    screws = [Screw(id=f"screw_{i}", label="screw", score=float(rng.random()), center_xy=rng.random(2) * [w, h],
                    radius_px=float(rng.random() * 10), head_type=str(rng.choice(["T8", "PH2", "Allen2.5"])),
                    type_score=float(rng.random()), world_xyz=rng.normal(size=3) if rng.random() < 0.5 else None)
              for i in range(int(rng.integers(0, 5)))]
    wires = [Wire(id=f"wire_{i}", score=float(rng.random()), mask=random_mask(rng, h, w),
                  polylines=[rng.random((int(rng.integers(2, 6)), 2)) * w for _ in range(int(rng.integers(0, 3)))],
                  length_px=float(rng.random() * 100), width_px=float(rng.random() * 5),
                  endpoints_xy=rng.random((2, 2)), cut_points_xy=rng.random((int(rng.integers(0, 3)), 2)),
                  cut_points_world=rng.random((1, 3)) if rng.random() < 0.5 else None)
             for i in range(int(rng.integers(0, 3)))]
    gaps = [Gap(id=f"gap_{i}", score=float(rng.random()), center_xyz=rng.normal(size=3), centroid_xyz=rng.normal(size=3),
                volume_cm3=float(rng.random() * 50), volume_method="integrated", n_points=int(rng.integers(0, 999)),
                depth_m=float(rng.random()), surface_m=float(rng.random()), hull_vertices=rng.normal(size=(6, 3)),
                hull_faces=rng.integers(0, 6, size=(8, 3)), point_indices=rng.integers(0, 10**6, size=int(rng.integers(0, 9))),
                opening=rng.normal(size=(4, 3)), lever_at=rng.normal(size=3), lever_direction=rng.normal(size=3),
                lever_width_m=float(rng.random()))
            for i in range(int(rng.integers(0, 3)))]
    preds = [Predicate(name="screw_fastens", args=(s.id, "c_0"), value=bool(rng.random() < 0.8),
                       params={"distance_px": float(rng.random())}) for s in screws]
    affs = [Affordance(id=f"a_{i}", name="unscrew", target=s.id, params={"bit": "torx8", "at": [1.0, 2.0, 3.0]})
            for i, s in enumerate(screws)]
    changes = [Change(id="ch_0", change=str(rng.choice(Change.KINDS)), entity="c_0", details={"moved_m": 0.01})]
    return Scene(components=comps, screws=screws, wires=wires, gaps=gaps, predicates=preds, affordances=affs,
                 changes=changes, image_size=(h, w), frame="stereo", metadata={"seed": int(rng.integers(0, 99))})


def random_report(rng: np.random.Generator) -> SceneReport:
    return SceneReport(scene=random_scene(rng), config={"gaps": {"sor_k": 150}}, timings={"gaps": float(rng.random())},
                       models={"screws": "sha256:00"}, warnings=("w",), version="0.1.0", created=float(rng.random() * 1e9))


def fastened_pairs(truth: Scene) -> list[tuple]:
    """(screw, part, ring) for each ``screw_fastens`` of a rendered truth; ``ring`` is the band of
    pixels just outside the screw's head (where the part must carry it)."""
    comps = {c.id: c for c in truth.components}
    screws = {s.id: s for s in truth.screws}
    H, W = truth.image_size
    yy, xx = np.mgrid[:H, :W] + 0.5
    out = []
    for p in truth.predicates:
        if p.name != "screw_fastens":
            continue
        s, part = screws[p.args[0]], comps[p.args[1]]
        d = np.hypot(xx - s.center_xy[0], yy - s.center_xy[1])
        out.append((s, part, (d > 1.15 * s.radius_px + 1) & (d < 1.6 * s.radius_px + 2)))
    return out
