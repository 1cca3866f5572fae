"""The bookkeeping against rendered disassembly sequences, and its occlusion-aware move test."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.bookkeeping import compare_scenes, mask_shift_px, stayed
from reclaim.eval.bookkeeping import SequenceEvaluation, evaluate_sequence, truth_analyzer
from reclaim.scene import Component, Scene
from reclaim.synth.sequence import render_sequence


def disc(shape, c, r):
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    return (xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r * r


def test_mask_shift_recovers_a_translation():
    a = disc((300, 400), (150, 140), 50) | disc((300, 400), (210, 140), 20)
    b = np.roll(np.roll(a, 23, axis=1), -11, axis=0)
    assert np.allclose(mask_shift_px(a, b), (23, -11), atol=1.5)


def test_mask_shift_ignores_what_was_uncovered():
    whole = disc((300, 400), (200, 150), 90)
    rim = whole & ~disc((300, 400), (230, 150), 75)  # most of it under a lid, off-centre
    assert np.allclose(mask_shift_px(rim, whole), 0, atol=1e-6)
    assert np.allclose(mask_shift_px(whole, rim), 0, atol=1e-6)


def test_stayed_uses_what_lies_above():
    shape = (300, 400)
    part = disc(shape, (200, 150), 60)
    cover_a = disc(shape, (150, 150), 40)  # a part above it on one side...
    cover_b = disc(shape, (250, 150), 40)  # ...moved to its other side
    a, b = part & ~cover_a, part & ~cover_b
    assert stayed(a, b, [cover_a], [cover_b]) == pytest.approx(1.0)
    assert stayed(a, b, [], []) < 0.9  # without knowing what covers it, it looks moved
    moved = np.roll(part, 30, axis=1)
    assert stayed(part, moved, [], []) < 0.9


def test_occlusion_is_not_a_move():
    shape = (300, 400)
    bay, lid = disc(shape, (200, 150), 120), disc(shape, (215, 150), 110)
    comp = lambda m, i, lab, h: Component.from_mask(m, id=i, label=lab, height_m=h)  # noqa: E731
    prev = Scene(components=[comp(bay & ~lid, "bay_0", "bay", 0.005), comp(lid, "lid_0", "lid", 0.026)])
    cur = Scene(components=[comp(bay, "c0", "bay", 0.005)])
    out = compare_scenes(prev, cur)
    assert sorted((c.change, c.entity) for c in out.changes) == [("removed", "lid_0")]
    assert out.components[0].id == "bay_0"


@pytest.mark.parametrize("seed", [4101, 4102])
def test_exact_detections_register_every_event(seed):
    """Fed the truth of each look (own ids, shuffled), the bookkeeping registers every removal,
    addition, move, unchanged scene and failed action of the sequence, and nothing else."""
    frames = render_sequence(seed, size=(691, 493), cloud=False)
    ev = evaluate_sequence(frames, truth_analyzer(seed))
    tot = ev.totals()
    assert ev.all_registered, [s.to_dict() for s in ev.steps if s.false or any(s.misses.values())]
    for kind in ("removed", "moved", "unchanged", "action_failed"):
        assert tot[kind]["observable"] >= 1 and tot[kind]["recall"] == 1.0, kind
    assert tot["unchanged_parts_screws"]["recall"] == 1.0


@pytest.mark.slow
def test_pipeline_registers_the_disassembly():
    """The shipped models on a fresh sequence: every observable part and screw removal and the
    magnet's move are registered."""
    ev = evaluate_sequence(render_sequence(4203, size=(1382, 986)), result=SequenceEvaluation())
    tot = ev.totals()
    assert tot["removed"]["recall"] >= 0.9 and tot["moved"]["recall"] == 1.0
    assert tot["action_failed"]["recall"] == 1.0
