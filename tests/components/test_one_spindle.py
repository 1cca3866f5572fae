"""A drive has one spindle (`reclaim.components.segmenter.one_spindle`)."""

from __future__ import annotations

import numpy as np

from reclaim.components.segmenter import one_spindle
from reclaim.scene import Component

SPINDLE = ["platters_clamp", "spindle_hub"]


def _disc(cx: float, cy: float, r: float, shape=(400, 600)) -> np.ndarray:
    yy, xx = np.mgrid[:shape[0], :shape[1]]
    return (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r


def _comp(label: str, score: float, cx: float, cy: float, r: float) -> Component:
    return Component.from_mask(_disc(cx, cy, r), id=f"{label}_{int(cx)}", label=label, score=score)


def test_the_spindle_is_where_clamp_hub_and_platter_agree():
    platter = _comp("platter", 1.0, 200, 200, 150)
    comps = [_comp("platters_clamp", 0.95, 480, 300, 30),  # on the pivot bearing, outside the platter
             platter,
             _comp("platters_clamp", 0.9, 202, 199, 30),
             _comp("spindle_hub", 0.6, 200, 201, 12),
             _comp("spindle_hub", 0.7, 481, 301, 12),
             _comp("magnet", 0.99, 500, 100, 40)]
    kept = one_spindle(comps, SPINDLE)
    ids = [c.id for c in kept]
    # the pivot's clamp scores higher, but the place with a clamp, a hub and the platter is the spindle
    assert ids == ["platter_200", "platters_clamp_202", "spindle_hub_200", "magnet_500"]


def test_one_of_each_class_passes_untouched_and_without_a_platter_the_best_place_wins():
    single = [_comp("spindle_hub", 0.5, 480, 300, 12), _comp("platters_clamp", 0.9, 100, 100, 30)]
    assert one_spindle(single, SPINDLE) == single  # nothing is found twice: nothing to decide
    hubs = [_comp("spindle_hub", 0.6, 200, 200, 12), _comp("spindle_hub", 0.8, 480, 300, 12)]
    assert [c.id for c in one_spindle(hubs, SPINDLE)] == ["spindle_hub_480"]  # platter out: the best hub
    assert one_spindle(hubs, []) == hubs  # off
