"""Predicate evaluation: entity matching, the two readings, and the truth-through-derive path."""

import cv2
import numpy as np
import pytest

from reclaim.eval.predicates import (
    PredicateEvaluation,
    evaluate_scene,
    evaluate_synthetic,
    gap_outlines_px,
    match_entities,
    truth_predicates,
)
from reclaim.relations import PredicateContext, derive
from reclaim.scene import Component, Gap, Predicate, Scene, Screw
from reclaim.synth import render_scene

H, W = 300, 400


def _truth() -> tuple[Scene, dict[str, np.ndarray]]:
    """A bay holding a platter and a magnet, a pcb beside it, two screws on the bay, one on the
    magnet, one gap."""
    platter = np.zeros((H, W), np.uint8)
    cv2.circle(platter, (140, 150), 80, 1, -1)
    magnet = np.zeros((H, W), bool)
    magnet[60:140, 260:330] = True
    bay = np.zeros((H, W), bool)
    bay[20:280, 30:370] = True
    bay &= ~platter.astype(bool) & ~magnet
    pcb = np.zeros((H, W), bool)
    pcb[100:200, 374:394] = True  # beside the bay (5 px), outside it
    comps = [Component.from_mask(bay, id="bay_0", label="bay"),
             Component.from_mask(platter.astype(bool), id="platter_0", label="platter"),
             Component.from_mask(magnet, id="magnet_0", label="magnet"),
             Component.from_mask(pcb, id="pcb_0", label="pcb")]
    screws = [Screw(id="screw_0", center_xy=(45, 35), radius_px=6), Screw(id="screw_1", center_xy=(355, 265),
                                                                        radius_px=6),
              Screw(id="screw_2", center_xy=(295, 100), radius_px=6),
              Screw(id="artefact_0", label="artefact", center_xy=(200, 270), radius_px=4)]
    gaps = [Gap(id="gap_0", point_indices=np.arange(100, 200), center_xyz=(0.0, 0.0, 0.5))]
    built = [Predicate(name="screw_fastens", args=("screw_0", "bay_0")),
             Predicate(name="screw_fastens", args=("screw_1", "bay_0")),
             Predicate(name="screw_fastens", args=("screw_2", "magnet_0"))]
    outlines = {"gap_0": np.array([[250, 70], [257, 70], [257, 130], [250, 130]], float)}
    return Scene(components=comps, screws=screws, gaps=gaps, predicates=built, image_size=(H, W)), outlines


def _renamed(scene: Scene, drop: tuple[str, ...] = ()) -> Scene:
    """The truth's entities under other ids (as a detector would name them), some left out."""
    comps = [c.replace(id=f"component_{i}") for i, c in enumerate(scene.components) if c.id not in drop]
    screws = [s.replace(id=f"s{i}") for i, s in enumerate(scene.screws) if s.id not in drop]
    gaps = [g.replace(id=f"g{i}") for i, g in enumerate(scene.gaps) if g.id not in drop]
    return Scene(components=comps, screws=screws, gaps=gaps, image_size=scene.image_size)


def _predicted(scene: Scene, outlines: dict[str, np.ndarray], drop: tuple[str, ...] = ()) -> Scene:
    pred = _renamed(scene, drop)
    ids = {g.id: f"g{i}" for i, g in enumerate(scene.gaps)}
    return derive(pred, context=PredicateContext(gap_outlines_px={ids[k]: v for k, v in outlines.items()}))


def test_truth_has_the_layouts_relations():
    truth, outlines = _truth()
    keys = {(p.name, *p.args) for p in truth_predicates(truth, outlines=outlines)}
    assert ("contains", "bay_0", "platter_0") in keys and ("contains", "bay_0", "magnet_0") in keys
    assert {k for k in keys if k[0] == "screw_fastens"} == {(p.name, *p.args) for p in truth.predicates}
    assert ("next_to", "bay_0", "pcb_0") in keys
    assert any(k[0] == "gap_between" for k in keys)


def test_matching_pairs_by_label_iou_distance_and_points():
    truth, _ = _truth()
    pred = _renamed(truth)
    moved = pred.replace(screws=[pred.screws[0].replace(center_xy=(49.5, 35)), *pred.screws[1:]])
    m = match_entities(moved, truth)
    assert m.components == {"component_0": "bay_0", "component_1": "platter_0", "component_2": "magnet_0",
                            "component_3": "pcb_0"}
    assert m.screws == {"s1": "screw_1", "s2": "screw_2"}  # 4.5 px > max(0.5 * 6, 3): no match; artefact left out
    assert m.gaps == {"g0": "gap_0"}
    assert m.counts["screws"] == {"truth": 3, "predicted": 3, "matched": 2}
    relabelled = pred.replace(components=[pred.components[0].replace(label="pcb"), *pred.components[1:]])
    assert "component_0" not in match_entities(relabelled, truth).components


def test_prediction_equal_to_truth_scores_one():
    truth, outlines = _truth()
    ev = evaluate_scene(_predicted(truth, outlines), truth, outlines=outlines)
    for reading in (ev.end_to_end, ev.given_detection):
        for name, c in reading.items():
            assert c.fp == 0 and c.fn == 0 and c.tp > 0, name
            assert c.precision == 1.0 and c.recall == 1.0


def test_missed_component_lowers_recall_end_to_end_only():
    truth, outlines = _truth()
    ev = evaluate_scene(_predicted(truth, outlines, drop=("magnet_0",)), truth, outlines=outlines)
    e2e, gd = ev.end_to_end, ev.given_detection
    assert e2e["contains"].fn == 1 and e2e["contains"].recall < 1.0 and e2e["contains"].fp == 0
    assert e2e["screw_fastens"].fn == 1  # screw_2 fastens the missed magnet
    assert gd["contains"].recall == 1.0 and gd["contains"].fn == 0
    assert gd["screw_fastens"].recall == 1.0


def test_wrong_screw_part_is_a_false_positive_and_a_miss():
    truth, outlines = _truth()
    pred = _predicted(truth, outlines)
    swapped = [p.replace(args=("s0", "component_1")) if p.name == "screw_fastens" and p.args[0] == "s0" else p
               for p in pred.predicates]
    ev = evaluate_scene(pred.replace(predicates=swapped), truth, outlines=outlines)
    for reading in (ev.end_to_end, ev.given_detection):
        c = reading["screw_fastens"]
        assert (c.tp, c.fp, c.fn) == (2, 1, 1)


def test_phantom_entity_counts_only_end_to_end():
    truth, outlines = _truth()
    pred = _predicted(truth, outlines)
    extra = Screw(id="s9", center_xy=(100, 260), radius_px=6)
    pred = pred.replace(screws=[*pred.screws, extra],
                        predicates=[*pred.predicates, Predicate(name="screw_fastens", args=("s9", "component_0"))])
    ev = evaluate_scene(pred, truth, outlines=outlines)
    assert ev.end_to_end["screw_fastens"].fp == 1
    assert ev.given_detection["screw_fastens"].fp == 0


def test_split_gap_maps_to_one_truth_gap_and_results_add_up():
    truth, outlines = _truth()
    pred = _renamed(truth)
    halves = [Gap(id="g0", point_indices=np.arange(100, 150)), Gap(id="g1", point_indices=np.arange(150, 200)),
              Gap(id="g2", point_indices=np.arange(900, 950))]
    assert match_entities(pred.replace(gaps=halves), truth).gaps == {"g0": "gap_0", "g1": "gap_0"}
    total = PredicateEvaluation()
    ev = evaluate_scene(_predicted(truth, outlines), truth, outlines=outlines)
    total.add(ev)
    total.add(ev)
    assert total.n_scenes == 2
    assert total.end_to_end["contains"].tp == 2 * ev.end_to_end["contains"].tp
    d = total.to_dict()
    assert d["end_to_end"]["contains"]["precision"] == 1.0 and "given_detection" in d
    assert "given detection" in total.table()


def test_empty_prediction_has_nan_precision_and_zero_recall():
    truth, outlines = _truth()
    ev = evaluate_scene(Scene(image_size=(H, W)), truth, outlines=outlines)
    c = ev.end_to_end["contains"]
    assert c.tp == 0 and c.fn > 0 and c.recall == 0.0 and np.isnan(c.precision)
    assert ev.given_detection["contains"].tp + ev.given_detection["contains"].fn == 0
    assert ev.to_dict()["end_to_end"]["contains"]["precision"] is None


@pytest.mark.parametrize("i", [0, 1, 2])
def test_truth_through_derive_scores_one_on_rendered_drives(i):
    """The truth's own entities, renamed and through the relation rules, reproduce the truth."""
    obs, truth = render_scene(np.random.default_rng([910_000, i]), "hdd", size=(691, 493), stage="lid_off",
                              cloud=False)
    outlines = gap_outlines_px(truth.gaps, obs.rig)
    ev = evaluate_scene(_predicted(truth, outlines), truth, outlines=outlines)
    for name in ("screw_fastens", "contains"):
        for reading in (ev.end_to_end, ev.given_detection):
            c = reading[name]
            assert c.fp == 0 and c.fn == 0, (name, ev.errors)
    assert ev.end_to_end["screw_fastens"].tp > 0


@pytest.mark.slow
def test_shipped_models_on_rendered_drives():
    import torch

    torch.set_num_threads(1)
    ev = evaluate_synthetic(2, 900_000, stage="lid_off")
    assert ev.n_scenes == 2
    for name in ("screw_fastens", "contains", "next_to"):
        assert ev.end_to_end[name].tp > 0
        assert ev.given_detection[name].precision >= 0.8


def _slot_scene() -> tuple[Scene, dict[str, np.ndarray]]:
    """A long slot (the cavity) with the platter along its top, the bay along its bottom and left end,
    the magnet at its right end only (a small share of the rim, but a lever's width of it), and a pcb
    far away."""
    shape = (300, 400)
    platter = np.zeros(shape, bool)
    platter[60:97, 90:300] = True
    magnet = np.zeros(shape, bool)
    magnet[90:150, 303:340] = True
    pcb = np.zeros(shape, bool)
    pcb[250:290, 20:120] = True
    slot = np.zeros(shape, bool)
    slot[100:140, 100:300] = True
    bay = ~(platter | magnet | pcb | slot)
    comps = [Component.from_mask(bay, id="bay_0", label="bay"),
             Component.from_mask(platter, id="platter_0", label="platter"),
             Component.from_mask(magnet, id="magnet_0", label="magnet"),
             Component.from_mask(pcb, id="pcb_0", label="pcb")]
    gaps = [Gap(id="gap_0", point_indices=np.arange(100, 200))]
    outlines = {"gap_0": np.array([[100, 100], [299, 100], [299, 139], [100, 139]], float)}
    return Scene(components=comps, gaps=gaps, image_size=shape), outlines


def test_rim_reading_takes_any_two_bordering_parts_as_true():
    from reclaim.config import RelationsConfig
    from reclaim.eval.predicates import RIM
    from reclaim.relations import gap_rim_contacts

    truth, outlines = _slot_scene()
    cfg = RelationsConfig(reference_px=None)  # thresholds in pixels of this small image
    rim = gap_rim_contacts(truth, outlines, config=cfg)["gap_0"]
    assert rim["bay_0"] > rim["platter_0"] > rim["magnet_0"] >= 30 and "pcb_0" not in rim
    keys = {p.args for p in truth_predicates(truth, outlines=outlines, config=cfg, names=("gap_between",))}
    assert keys == {("gap_0", "bay_0", "platter_0")}  # the magnet's share is under 12 %

    pred = _renamed(truth)  # component_0 bay, _1 platter, _2 magnet, _3 pcb; g0 the slot
    said = [Predicate(name="gap_between", args=("g0", "component_0", "component_2")),  # true: both border it
            Predicate(name="gap_between", args=("g0", "component_0", "component_3"))]  # the pcb does not
    ev = evaluate_scene(pred.replace(predicates=said), truth, outlines=outlines, config=cfg,
                        names=("gap_between",))
    strict, rimc = ev.end_to_end["gap_between"], ev.end_to_end[RIM]
    assert (strict.tp, strict.fp, strict.fn) == (0, 2, 1)
    assert (rimc.tp, rimc.fp, rimc.fn, rimc.found) == (1, 1, 0, 1)
    assert rimc.precision == 0.5 and rimc.recall == 1.0
    g = ev.given_detection[RIM]  # every entity matched: the same counts
    assert (g.tp, g.fp, g.fn, g.found) == (1, 1, 0, 1)
    assert ev.errors[0][RIM]["fp"] == ["('gap_0', 'bay_0', 'pcb_0')"] and ev.errors[0][RIM]["fn"] == []
    # a part touching the rim for less than the lever's width does not border it
    tight = evaluate_scene(pred.replace(predicates=said[:1]), truth, outlines=outlines, config=cfg,
                           names=("gap_between",), rim_touch_px=rim["magnet_0"] + 1)
    assert tight.end_to_end[RIM].tp == 0 and tight.end_to_end[RIM].fn == 1
    # the truth's own pair is true in both readings; counts add up across scenes
    total = PredicateEvaluation()
    for _ in range(2):
        total.add(evaluate_scene(pred.replace(predicates=[Predicate(name="gap_between",
                                                                    args=("g0", "component_1", "component_0"))]),
                                 truth, outlines=outlines, config=cfg, names=("gap_between",)))
    assert total.end_to_end["gap_between"].tp == 2 and total.end_to_end[RIM].to_dict()["tp_truth"] == 2
    assert total.end_to_end[RIM].recall == 1.0
