"""Small pockets are kept only between two parts (`StateEstimator`, `gaps.pocket_opening_cm2`)."""

from __future__ import annotations

import numpy as np

from reclaim.config import GapConfig
from reclaim.gaps import GapResult, small_openings
from reclaim.pipeline import _drop_lone_pockets
from reclaim.scene import Affordance, Entities, Gap, Predicate, Scene


def _gap(gid: str, vol: float, side_mm: float) -> Gap:
    s = side_mm / 1000
    opening = np.array([[0, 0, 0.4], [s, 0, 0.4], [s, s, 0.4], [0, s, 0.4]], float)
    return Gap(id=gid, volume_cm3=vol, opening=opening)


def test_small_openings_are_the_gaps_only_the_lowered_rule_lets_through():
    gaps = [_gap("gap_0", 5.0, 6.0), _gap("gap_1", 0.6, 8.0), _gap("gap_2", 0.6, 12.0)]
    res = GapResult(gaps=Entities(gaps), labels=np.zeros(0, np.int32), surface_mode="local")
    # gap_0 is large, gap_2's opening is 1.44 cm2 (the usual rule keeps it), gap_1 opens 0.64 cm2
    assert small_openings(res, GapConfig()) == {"gap_1"}
    plane = GapResult(gaps=Entities(gaps), labels=np.zeros(0, np.int32), surface_mode="plane")
    assert small_openings(plane, GapConfig()) == set()  # the rim plane's gaps have their own volume filter


def test_a_pocket_between_no_two_parts_goes_with_what_names_it():
    scene = Scene(gaps=Entities([_gap("gap_0", 0.6, 8.0), _gap("gap_1", 0.5, 8.0), _gap("gap_2", 9.0, 30.0)]),
                  predicates=(Predicate(name="gap_between", args=("gap_0", "bay_0", "magnet_0")),
                              Predicate(name="next_to", args=("bay_0", "magnet_0"))),
                  affordances=(Affordance(name="lever", target="gap_0"), Affordance(name="lever", target="gap_1"),
                               Affordance(name="lever", target="gap_2")))
    out = _drop_lone_pockets(scene, {"gap_0", "gap_1"})
    assert [g.id for g in out.gaps] == ["gap_0", "gap_2"]  # gap_1 lies between no two parts
    assert [a.target for a in out.affordances] == ["gap_0", "gap_2"]
    assert len(out.predicates) == 2
    assert _drop_lone_pockets(scene, set()) is scene
