"""Rendered disassembly sequences: one drive, consistent across looks, changes exactly as the steps say."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.synth.hdd import Edit
from reclaim.synth.render import render
from reclaim.synth.sequence import DISASSEMBLY, Step, render_sequence, truth_events

SIZE = (691, 493)


@pytest.fixture(scope="module", params=[303, 304])  # drives with clamp and magnet screws
def frames(request):
    return render_sequence(request.param, size=SIZE, cloud=False, form_factor="3.5")


def by_id(scene):
    return {e.id: e for e in [*scene.components, *scene.screws]}


def test_same_seed_same_bytes():
    a = render_sequence(5, size=(320, 228), cloud=False, steps=DISASSEMBLY[1:3])
    b = render_sequence(5, size=(320, 228), cloud=False, steps=DISASSEMBLY[1:3])
    for fa, fb in zip(a, b, strict=True):
        assert fa.observation.rgb.tobytes() == fb.observation.rgb.tobytes()
        assert fa.observation.timestamp == fb.observation.timestamp


def test_edit_leaves_the_layout_as_it_is():
    """An edit draws every random choice: the parts it does not touch are the same pixels."""
    kw = dict(size=SIZE, stage="lid_off", cloud=False, camera_noise=False, sensor_noise=False, damage=0.0)
    a = render(np.random.default_rng(9), **kw)
    b = render(np.random.default_rng(9), edit=Edit(unscrew=frozenset({"magnet"})), **kw)
    ca = {c.id: c for c in a.truth.components}
    for c in b.truth.components:
        if c.label not in ("magnet",):
            assert np.array_equal(c.mask, ca[c.id].mask), c.id
    assert a.light.azimuth_rad == b.light.azimuth_rad


def test_frames_follow_the_steps(frames):
    names = [f.step.name for f in frames]
    assert names == [s.name for s in DISASSEMBLY]
    t = [f.truth for f in frames]
    labels = [{c.label for c in s.components} for s in t]
    assert "lid" in labels[0] and "lid" not in labels[1] and "platter" in labels[1]
    assert {"platter", "platters_clamp"} & labels[4] == set()
    # screws out: no screw fastens the clamp or the magnet any more, the others stay where they were
    fastened = {p.args[0]: p.args[1].rsplit("_", 1)[0] for p in t[1].predicates if p.name == "screw_fastens"}
    gone = {s for s, host in fastened.items() if host in ("platters_clamp", "magnet")}
    after = by_id(t[2])
    assert gone and not gone & set(after)
    for sid, s in by_id(t[1]).items():
        if sid in after and s.label == "screw":
            assert np.allclose(after[sid].center_xy, s.center_xy)
    # each leaves its empty hole, an artefact of the truth, where it was
    kinds = t[2].metadata["artefact_kinds"]
    holes = {a.id: a for a in t[2].screws if a.label == "artefact"}
    before = by_id(t[1])
    for sid in gone:
        h = holes.get(f"hole_{sid}")
        assert h is not None and kinds[h.id] == "empty_hole", sid
        assert np.linalg.norm(np.subtract(h.center_xy, before[sid].center_xy)) < 1.0
    # the magnet moved by the edit's 6 mm (about 6 mm / (mm per px) pixels), the top damper did not
    m2, m3 = [next(c for c in s.components if c.label == "magnet") for s in (t[2], t[3])]
    mm_per_px = frames[0].truth.metadata["mm_per_px_table"]
    shift_mm = np.linalg.norm(np.subtract(m3.center_xy, m2.center_xy)) * mm_per_px
    assert 4.5 < shift_mm < 7.5
    # the other parts are the same pixels, but where the magnet was or now is
    away = ~(m2.mask | m3.mask)
    c3 = {c.id: c for c in t[3].components}
    for c in t[2].components:
        assert np.array_equal(c.mask & away, c3[c.id].mask & away), c.id
    # the platter's place shows the bay's floor: deeper than the platter was
    plat = next(c for c in t[3].components if c.label == "platter")
    dep3, dep4 = frames[3].observation.depth, frames[4].observation.depth
    ring = plat.mask & ~next(c for c in t[3].components if c.label == "spindle_hub").mask
    assert np.nanmedian(dep4[ring]) > np.nanmedian(dep3[ring]) + 0.002
    # the failed action: the same scene, a new photo
    assert {e.id for e in t[5].entities()} == {e.id for e in t[4].entities()}
    a, b = frames[4].observation.rgb, frames[5].observation.rgb
    assert a.tobytes() != b.tobytes() and np.abs(a.astype(int) - b).mean() < 6
    assert frames[5].observation.timestamp - frames[4].observation.timestamp == pytest.approx(60.0)


def test_truth_events(frames):
    ev = [truth_events(a.truth, b.truth, prev_step=a.step, step=b.step) for a, b in zip(frames, frames[1:], strict=False)]
    lid_off, screws_out, moved, platter, failed = ev
    assert "lid_0" in lid_off["removed"] and any(i.startswith("platter") for i in lid_off["added"])
    assert all(i.startswith("screw") for i in screws_out["removed"]) and not screws_out["added"]
    assert [i.rsplit("_", 1)[0] for i in moved["moved"]] == ["magnet"] and not moved["removed"]
    assert sorted(i.rsplit("_", 1)[0] for i in platter["removed"]) == ["platter", "platters_clamp"]
    assert failed == {"removed": [], "added": [], "moved": [], "unchanged": ["scene"]}


def test_bad_steps():
    with pytest.raises(InputError, match="stage must be"):
        render_sequence(1, steps=(Step("x", "platter_out"),), size=(320, 228), cloud=False)
    with pytest.raises(InputError, match="at least one step"):
        render_sequence(1, steps=(), size=(320, 228), cloud=False)
    with pytest.raises(InputError, match="hard drives"):
        render(np.random.default_rng(0), "board", size=(320, 228), edit=Edit(), cloud=False)
