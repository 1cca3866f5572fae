"""SSIM / IoU / F1 and distractor false positives."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.errors import ShapeError
from reclaim.eval.wires import WireScores, mask_scores


def test_perfect_and_known_overlap():
    t = np.zeros((64, 64), bool)
    t[10:20, :] = True
    s = mask_scores(t.astype(np.float32), t)
    assert s["iou"] == s["f1"] == pytest.approx(1.0)
    assert s["ssim"] == pytest.approx(1.0)
    p = np.zeros((64, 64), np.float32)
    p[15:25, :] = 1.0  # half overlap: IoU 5/15, F1 10/20
    s = mask_scores(p, t)
    assert s["iou"] == pytest.approx(1 / 3)
    assert s["f1"] == pytest.approx(0.5)
    assert s["ssim"] < 0.8


def test_empty_truth_and_prediction_score_one():
    z = np.zeros((32, 32), bool)
    assert mask_scores(z.astype(np.float32), z)["iou"] == 1.0


def test_distractor_false_positives():
    t = np.zeros((50, 50), bool)
    d = np.zeros((50, 50), bool)
    d[:, 40:50] = True
    p = np.zeros((50, 50), np.float32)
    p[:, 45:50] = 0.9
    s = mask_scores(p, t, distractor=d)
    assert s["distractor_fp"] == pytest.approx(0.5)
    with pytest.raises(ShapeError):
        mask_scores(p, t, distractor=d[:10])


def test_scores_min_mean_max():
    acc = WireScores()
    t = np.zeros((40, 40), bool)
    t[10:20] = True
    acc.update(t.astype(np.float32), t, name="a")
    p = np.zeros((40, 40), np.float32)
    acc.update(p, t, name="b")
    c = acc.compute()
    assert c["n"] == 2
    assert c["iou"] == {"min": 0.0, "mean": 0.5, "max": 1.0}
    assert "iou" in acc.table()
