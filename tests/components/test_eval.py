"""COCO evaluation: truth against itself scores 1, damaged predictions score less."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from reclaim.components.taxonomy import HDD_CLASSES
from reclaim.errors import InputError
from reclaim.eval.components import evaluate_instances


@pytest.fixture(scope="module")
def scenes():
    from reclaim.synth.render import render_scene

    out = []
    for i in range(3):
        obs, truth = render_scene(np.random.default_rng([555, i]), size=(346, 247), cloud=False, stage="lid_off")
        out.append((obs.rgb.shape[:2], [(c.label, c.mask) for c in truth.components]))
    return out


def test_truth_against_itself_is_perfect(scenes):
    truth = [t for _, t in scenes]
    pred = [[(lab, 0.9, m) for lab, m in t] for t in truth]
    ev = evaluate_instances(truth, pred, HDD_CLASSES, [s for s, _ in scenes])
    assert ev.segm["AP"] == pytest.approx(1.0) and ev.segm["AP50"] == pytest.approx(1.0)
    assert ev.bbox["AP"] == pytest.approx(1.0) and ev.bbox["AP75"] == pytest.approx(1.0)
    assert ev.mean_f == pytest.approx(1.0) and ev.precision == 1.0 and ev.recall == 1.0
    rows = {r["class"]: r for r in ev.per_class}
    assert rows["platter"]["segm_AP"] == pytest.approx(1.0) and rows["platter"]["truth"] == 3
    assert "lid" not in rows  # no lid in lid_off scenes
    text = ev.table()
    assert "segm" in text and "platter" in text
    assert ev.to_dict()["segm"]["AP"] == 1.0


def test_perturbed_predictions_score_less(scenes):
    truth = [t for _, t in scenes]
    pred = []
    for t in truth:
        p = []
        for k, (lab, m) in enumerate(t):
            if k == 0:
                continue  # one missed part per image
            shifted = np.roll(ndimage.binary_erosion(m, iterations=2), 3, axis=1)
            p.append((lab, 0.8, shifted))
        p.append(("magnet", 0.95, np.roll(t[0][1], 40, axis=0)))  # a confident false positive
        pred.append(p)
    ev = evaluate_instances(truth, pred, HDD_CLASSES, [s for s, _ in scenes])
    assert 0.2 < ev.segm["AP"] < 0.9
    assert ev.segm["AP50"] < 1.0
    assert 0.4 < ev.mean_f < 1.0 and ev.mean_f < ev.mean_f_matched < 1.0
    assert ev.recall < 1.0 and ev.precision < 1.0


def test_no_predictions_and_bad_lists(scenes):
    truth = [t for _, t in scenes]
    ev = evaluate_instances(truth, [[] for _ in truth], HDD_CLASSES, [s for s, _ in scenes])
    assert ev.segm["AP"] == 0.0 and ev.mean_f == 0.0 and ev.recall == 0.0
    with pytest.raises(InputError, match="3 truth, 2 prediction"):
        evaluate_instances(truth, [[], []], HDD_CLASSES, [s for s, _ in scenes])
