import numpy as np
import pytest

from reclaim.bookkeeping import Bookkeeper, compare_scenes
from reclaim.config import BookkeepingConfig
from reclaim.errors import InputError
from reclaim.scene import Affordance, Component, Predicate, SceneReport
from tests.relations.test_predicates import drive_scene


def kinds(scene):
    return sorted((c.change, c.entity or "") for c in scene.changes)


def shuffled_ids(scene, rng):
    """What a detector returns: same entities, its own ids and order, small jitter."""
    comps = [c.replace(id=f"x{k}") for k, c in enumerate(scene.components)]
    screws = [s.replace(id=f"s{k}", center_xy=s.center_xy + rng.normal(0, 1.0, 2)) for k, s in enumerate(scene.screws)]
    order = rng.permutation(len(screws))
    return scene.replace(components=[comps[i] for i in rng.permutation(len(comps))],
                         screws=[screws[i] for i in order], wires=[], gaps=[], predicates=[])


def test_disassembly_sequence(tmp_path):
    rng = np.random.default_rng(77)
    base, _, _ = drive_scene(77)
    base = base.replace(wires=[], gaps=[])
    book = Bookkeeper(path=tmp_path / "session.json")
    r0 = book.register(SceneReport(scene=base), timestamp=0.0)
    assert r0.scene.metadata["primary_frame"] and not r0.scene.changes
    ids0 = {s.id for s in r0.scene.screws}
    screw_pos = {s.id: s.center_xy for s in r0.scene.screws}

    # 1. screw_0 unscrewed
    s1 = shuffled_ids(base.replace(screws=[s for s in base.screws if s.id != "screw_0"]), rng)
    r1 = book.register(SceneReport(scene=s1), timestamp=20.0,
                       action=Affordance(name="unscrew", target="screw_0"))
    assert kinds(r1.scene) == [("removed", "screw_0")]
    assert {s.id for s in r1.scene.screws} == ids0 - {"screw_0"}  # stable ids, not the detector's
    for s in r1.scene.screws:
        assert np.linalg.norm(s.center_xy - screw_pos[s.id]) < 5

    # 2. magnet moved by 40 px
    comps = []
    for c in s1.components:
        if c.label == "magnet":
            c = Component.from_mask(np.roll(c.mask, 40, axis=1), id=c.id, label="magnet")
        comps.append(c)
    s2 = shuffled_ids(s1.replace(components=comps), rng)
    r2 = book.register(SceneReport(scene=s2), timestamp=40.0)
    assert kinds(r2.scene) == [("moved", "magnet_0")]
    assert r2.scene.changes[0].details["distance_px"] == pytest.approx(40, abs=1)

    # 3. platter removed
    s3 = shuffled_ids(s2.replace(components=[c for c in s2.components if c.label != "platter"]), rng)
    r3 = book.register(SceneReport(scene=s3), timestamp=60.0, action=Affordance(name="grasp", target="platter_0"))
    assert kinds(r3.scene) == [("removed", "platter_0")]

    # 4. a failed action: unscrew screw_1, nothing changes
    s4 = shuffled_ids(s3, rng)
    r4 = book.register(SceneReport(scene=s4), timestamp=80.0, action=Affordance(name="unscrew", target="screw_1"))
    assert kinds(r4.scene) == [("action_failed", "screw_1"), ("unchanged", "")]

    # 5. a restart loses nothing
    again = Bookkeeper(path=tmp_path / "session.json")
    assert len(again.frames) == 5 and again.last == book.last
    s5 = shuffled_ids(s4.replace(screws=[s for s in s4.screws][1:]), rng)
    r5 = again.register(SceneReport(scene=s5), timestamp=100.0)
    assert [c.change for c in r5.scene.changes] == ["removed"]

    # 6. a look after the time window starts a new primary frame
    r6 = again.register(SceneReport(scene=s5), timestamp=100.0 + 301)
    assert r6.scene.metadata["primary_frame"] and not r6.scene.changes


def test_added_and_world_margin():
    base, _, _ = drive_scene(3)
    base = base.replace(wires=[], gaps=[])
    prev = base.replace(screws=[s.replace(world_xyz=(0.01 * i, 0, 0)) for i, s in enumerate(base.screws)])
    cur = prev.replace(screws=[*(s.replace(id=f"d{i}", world_xyz=s.world_xyz + [0, 0.003, 0]) for i, s in enumerate(prev.screws)),
                               prev.screws[0].replace(id="new", center_xy=(5, 5), world_xyz=(0.5, 0.5, 0))])
    out = compare_scenes(prev, cur, config=BookkeepingConfig(move_margin_m=0.005, screw_needs_reveal=False))
    assert kinds(out) == [("added", "screw_4")]
    out = compare_scenes(prev, cur, config=BookkeepingConfig(move_margin_m=0.002))
    assert sorted(c.change for c in out.changes).count("moved") == len(prev.screws)



def test_the_default_margin_sees_a_lever_move_and_not_the_masks_noise():
    """The magnet's lever moves it 6 mm and the found masks measure that within ~1 mm; a part that
    stayed measures under 0.5 mm (docs/relations.md, session 21): the default margin lies between."""
    base, _, _ = drive_scene(5)
    prev = base.replace(wires=[], gaps=[])
    prev = prev.replace(screws=[s.replace(world_xyz=(0.02 * i, 0, 0)) for i, s in enumerate(prev.screws)])
    for shift, moved in ((0.0049, True), (0.0005, False)):
        cur = prev.replace(screws=[s.replace(world_xyz=s.world_xyz + np.array([0, shift, 0])) for s in prev.screws])
        out = compare_scenes(prev, cur, config=BookkeepingConfig(screw_needs_reveal=False))
        assert [c.change for c in out.changes].count("moved") == (len(prev.screws) if moved else 0), shift

def drive_with_cover(seed, rows, cols, cid, label):
    """A drive scene without wires and gaps, and a part covering its top-left rows x cols pixels."""
    base, _, _ = drive_scene(seed)
    base = base.replace(wires=[], gaps=[])
    cover = np.zeros(base.components[0].mask.shape, bool)
    cover[:rows, :cols] = True
    return base, Component.from_mask(cover, id=cid, label=label)


def test_a_screw_is_added_only_where_a_part_that_covered_it_went():
    """Screws do not appear on their own: one found where the previous look saw the place and no part
    changed was missed there (a detection that comes and goes), not added; one under a part that was
    taken away is added."""
    base, lid = drive_with_cover(3, 40, 40, "cover_0", "top_dumper")
    found = base.screws[0].replace(id="new", center_xy=(20.0, 20.0))
    # in view before, nothing changed: the look before missed it
    out = compare_scenes(base, base.replace(screws=[*base.screws, found]))
    assert kinds(out) == [("unchanged", "")]
    assert len(out.screws) == len(base.screws) + 1          # it is in the scene all the same, with an id
    # under a part that is gone now: revealed, added
    prev = base.replace(components=[*base.components, lid])
    out = compare_scenes(prev, base.replace(screws=[*base.screws, found]))
    assert sorted(kinds(out)) == [("added", out.screws[-1].id), ("removed", "cover_0")]


def test_a_screw_at_the_place_of_one_that_went_with_its_part_is_another_screw():
    """The lid's screw over the actuator's pivot goes with the lid; the pivot's own screw found at
    the same place in the next look is added, not the lid's screw unchanged."""
    base, lid = drive_with_cover(4, 200, 300, "lid_0", "lid")
    on_lid = base.screws[0].replace(id="lid_screw", center_xy=(100.0, 100.0))
    prev = base.replace(components=[*base.components, lid], screws=[*base.screws, on_lid],
                        predicates=[Predicate(name="screw_fastens", args=("lid_screw", "lid_0"))])
    below = on_lid.replace(id="pivot_screw", center_xy=(100.5, 99.5))
    cur = base.replace(screws=[*base.screws, below],
                       predicates=[Predicate(name="screw_fastens", args=("pivot_screw", "bay_0"))])
    out = compare_scenes(prev, cur)
    new_id = next(s.id for s in out.screws if tuple(np.round(s.center_xy, 1)) == (100.5, 99.5))
    assert new_id != "lid_screw"
    assert sorted(kinds(out)) == sorted([("added", new_id), ("removed", "lid_0"), ("removed", "lid_screw")])
    # without the fastening, the two are one screw that stayed
    out = compare_scenes(prev.replace(predicates=[]), cur)
    assert ("removed", "lid_screw") not in kinds(out)


def test_predicates_follow_the_stable_ids():
    base, _, _ = drive_scene(8)
    prev = base.replace(wires=[], gaps=[])
    cur = prev.replace(screws=[s.replace(id=f"det_{i}") for i, s in enumerate(prev.screws)],
                       predicates=[Predicate(name="screw_fastens", args=("det_0", "bay_0"))])
    out = compare_scenes(prev, cur)
    assert out.predicates[0].args == ("screw_0", "bay_0")


def test_bad_history_file(tmp_path):
    p = tmp_path / "s.json"
    p.write_text("{broken")
    with pytest.raises(InputError, match="s.json: session history is not readable"):
        Bookkeeper(path=p)
    p.write_text('{"schema": "other"}')
    with pytest.raises(InputError, match="reclaim.session/1"):
        Bookkeeper(path=p)


def _gap(gid, x0, y0, w, h, volume):
    from reclaim.scene import Gap

    opening = np.array([[x0, y0, 0.7], [x0 + w, y0, 0.7], [x0 + w, y0 + h, 0.7], [x0, y0 + h, 0.7]])
    return Gap(id=gid, label="gap", center_xyz=np.array([x0 + w / 2, y0 + h / 2, 0.71]), volume_cm3=volume,
               opening=opening)


def test_gap_outline_changes_and_faint_gaps_are_not_changes():
    base, _, _ = drive_scene(78)
    base = base.replace(wires=[])
    prev = base.replace(gaps=[_gap("gap_0", 0.00, 0.00, 0.040, 0.010, 12.0),   # a long slot
                              _gap("gap_1", 0.00, 0.03, 0.010, 0.010, 2.6)])  # just over the cut-off
    # the next look finds only the slot's left half (its centre 10 mm away) and misses the faint gap
    cur = prev.replace(gaps=[_gap("g", 0.00, 0.00, 0.020, 0.010, 6.0)])
    out = compare_scenes(prev, cur)
    assert kinds(out) == [("unchanged", "")]
    assert [g.id for g in out.gaps] == ["gap_0"]
    # a real new cavity elsewhere, big enough, is registered; so is the slot gone
    cur2 = prev.replace(gaps=[_gap("g", 0.05, 0.05, 0.02, 0.02, 9.0)])
    out2 = compare_scenes(prev, cur2)
    assert ("added", "gap_2") in kinds(out2) and ("removed", "gap_0") in kinds(out2)
    assert ("removed", "gap_1") not in kinds(out2)
    # with the hysteresis off the faint gap's loss is a change again
    out3 = compare_scenes(prev, cur, config=BookkeepingConfig(gap_change_min_cm3=0.0))
    assert kinds(out3) == [("removed", "gap_1")]


def test_a_cavity_found_in_other_pieces_is_not_a_change():
    """Sequence 7004's failed grasp: the same cloud's noise splits the bay's 13.5 cm3 floor cavity
    into three pieces, 6.6, 5.1 and 2.2 cm3 (one matched, one new, one a small gap's partner
    17 mm away). Pieces lying over the last look's cavities are neither added nor moved, and a
    cavity now found as part of a bigger one is not removed."""
    base, _, _ = drive_scene(80)
    base = base.replace(wires=[])
    whole = _gap("gap_0", 0.00, 0.00, 0.060, 0.020, 13.5)
    small = _gap("gap_1", 0.07, 0.00, 0.010, 0.010, 0.6)  # beside it, under the faint limit
    prev = base.replace(gaps=[whole, small])
    pieces = [_gap("a", 0.000, 0.000, 0.025, 0.020, 6.6), _gap("b", 0.030, 0.000, 0.030, 0.020, 5.1),
              _gap("c", 0.050, 0.005, 0.012, 0.010, 2.2)]
    out = compare_scenes(prev, prev.replace(gaps=pieces))
    assert kinds(out) == [("unchanged", "")]
    # found whole again: not a removal of the pieces either
    back = compare_scenes(prev.replace(gaps=pieces), prev.replace(gaps=[whole]))
    assert kinds(back) == [("unchanged", "")]
    # a cavity elsewhere is still new, and a cavity whose opening left every old one still moved
    far = compare_scenes(prev, prev.replace(gaps=[whole, _gap("d", 0.00, 0.05, 0.03, 0.02, 8.0)]))
    assert ("added", "gap_2") in kinds(far)
    shifted = compare_scenes(prev, prev.replace(gaps=[_gap("e", 0.00, 0.025, 0.060, 0.020, 13.5)]))
    assert ("moved", "gap_0") in kinds(shifted)


def test_wire_found_shorter_is_the_same_wire():
    from reclaim.scene import Wire

    base, _, _ = drive_scene(79)
    H, W = base.image_size[1], base.image_size[0]
    full = np.zeros((H, W), bool)
    full[100:108, 50:450] = True
    part = np.zeros((H, W), bool)
    part[100:108, 50:250] = True  # the next look sees only its left half: centre 100 px away
    w0 = Wire(id="wire_0", label="wire", mask=full, polylines=[np.array([[50.0, 104.0], [449.0, 104.0]])])
    w1 = Wire(id="w", label="wire", mask=part, polylines=[np.array([[50.0, 104.0], [249.0, 104.0]])])
    prev = base.replace(wires=[w0], gaps=[])
    out = compare_scenes(prev, prev.replace(wires=[w1]))
    assert kinds(out) == [("unchanged", "")] and out.wires[0].id == "wire_0"
    elsewhere = np.roll(full, 300, axis=0)  # the same shape 300 px lower: another wire
    w2 = Wire(id="w", label="wire", mask=elsewhere, polylines=[np.array([[50.0, 404.0], [449.0, 404.0]])])
    assert ("added", "wire_1") in kinds(compare_scenes(prev, prev.replace(wires=[w2])))


def test_previous_look_is_offered_within_the_window_only():
    """What the screw block's hysteresis compares with: the last look, unless a new primary frame starts."""
    base, _, _ = drive_scene(78)
    book = Bookkeeper(BookkeepingConfig(window_s=300.0))
    assert book.previous(0.0) is None
    book.register(SceneReport(scene=base.replace(wires=[], gaps=[])), timestamp=100.0)
    prev = book.previous(150.0)
    assert prev is not None and len(prev.screws) == len(base.screws)
    assert book.previous(100.0 + 301.0) is None  # too late: a new primary frame
    assert book.previous(50.0) is None  # earlier than the last look


def test_the_same_move_at_another_resolution_is_the_same_change():
    """A magnet moved by 12 px of an 800x600 photo (9 px is the margin there: 15 px of a 1382-px
    image) and the same move photographed at 3x: both register one move; in pixels of each image
    (reference_px None) only the 3x photo would."""
    from tests.relations.test_predicates import _upscaled

    base, _, _ = drive_scene(11)
    base = base.replace(wires=[], gaps=[])
    moved = base.replace(components=[Component.from_mask(np.roll(c.mask, 12, axis=1), id=c.id, label=c.label)
                                     if c.label == "magnet" else c for c in base.components],
                         screws=[s.replace(center_xy=np.asarray(s.center_xy) + [12, 0]) if s.id == "screw_m" else s
                                 for s in base.screws])
    big_base, big_moved = _upscaled(base, {}, 3)[0], _upscaled(moved, {}, 3)[0]
    for cfg in (BookkeepingConfig(), BookkeepingConfig(move_margin_px=25)):
        small = kinds(compare_scenes(base, moved, config=cfg))
        assert kinds(compare_scenes(big_base, big_moved, config=cfg)) == small
    assert ("moved", "magnet_0") in kinds(compare_scenes(base, moved))
    plain = BookkeepingConfig(reference_px=None)
    assert ("moved", "magnet_0") not in kinds(compare_scenes(base, moved, config=plain))
    assert ("moved", "magnet_0") in kinds(compare_scenes(big_base, big_moved, config=plain))


def test_a_screw_nothing_could_have_removed_is_unseen_not_removed():
    """Screws do not go by themselves: with an action given, a screw of the last look that is not found
    again is removed only if the action was an unscrew, the part under it went or moved, or a part came
    over it; after a failed grasp of the magnet, a bay screw the detector missed is 'unseen', and the
    look is still unchanged."""
    base, _, _ = drive_scene(12)
    base = base.replace(wires=[], gaps=[])
    lost = base.screws[1].id
    assert lost != "screw_m"
    cur = base.replace(screws=[s for s in base.screws if s.id != lost])
    grasp = Affordance(name="grasp", target="magnet_0")
    out = compare_scenes(base, cur, action=grasp)
    assert kinds(out) == sorted([("unseen", lost), ("unchanged", ""), ("action_failed", "magnet_0")])
    assert lost not in {s.id for s in out.screws}
    # no action told, an unscrew (a cell may take out several per look), or the rule off: removed
    for action, cfg in ((None, None), (Affordance(name="unscrew", target=base.screws[0].id), None),
                        (grasp, BookkeepingConfig(screw_needs_cause=False))):
        out = compare_scenes(base, cur, action=action, config=cfg)
        assert ("removed", lost) in kinds(out) and ("unchanged", "") not in kinds(out)
    # the magnet taken away with the screw on it: the screw went with its part
    on_magnet = base.replace(predicates=[Predicate(name="screw_fastens", args=("screw_m", "magnet_0"))])
    gone = base.replace(components=[c for c in base.components if c.id != "magnet_0"],
                        screws=[s for s in base.screws if s.id != "screw_m"])
    out = compare_scenes(on_magnet, gone, action=Affordance(name="remove", target="magnet_0"))
    assert sorted(kinds(out)) == sorted([("removed", "magnet_0"), ("removed", "screw_m")])
