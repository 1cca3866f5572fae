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


def test_without_parts_to_check_the_pipeline_keeps_the_detectors_own_rule():
    """A cloud-only look (no image, so no components): no pocket the detector alone would not report."""
    import dataclasses

    from reclaim.config import EstimatorConfig
    from reclaim.gaps import GapDetector
    from reclaim.pipeline import StateEstimator
    from reclaim.synth import render_scene

    cfg = EstimatorConfig()
    cfg = cfg.model_copy(update={name: getattr(cfg, name).model_copy(update={"enabled": False})
                                 for name in ("screws", "wires", "bookkeeping")})
    est = StateEstimator(cfg)
    lowered = GapDetector(cfg.gaps.model_copy(update={"local_small_opening_cm2": cfg.gaps.pocket_opening_cm2}))
    seed = int(np.random.SeedSequence().entropy % 100_000) + 7_300_000
    tested = 0
    for s in range(seed, seed + 12):
        obs, _ = render_scene(np.random.default_rng(s), size=(691, 493), stage="lid_off")
        cloud_only = dataclasses.replace(obs, rgb=None, depth=None)
        plain = sorted(round(g.volume_cm3, 6) for g in GapDetector(cfg.gaps).detect(cloud_only).gaps)
        if len(lowered.detect(cloud_only).gaps) == len(plain):
            continue  # no pocket here to tell the rules apart
        got = sorted(round(g.volume_cm3, 6) for g in est.analyze(cloud_only).scene.gaps)
        assert got == plain, s
        tested += 1
        if tested == 2:
            break
    assert tested, seed  # about one drive in two has such a pocket
