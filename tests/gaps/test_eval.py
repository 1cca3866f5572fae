from __future__ import annotations

import json

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.eval.gaps import (
    AnnotatedCloud,
    AnnotatedGap,
    evaluate_detections,
    evaluate_gaps,
    load_annotated,
    match_centers,
)
from reclaim.gaps import detect_gaps
from reclaim.scene import Gap

from .helpers import half_cloud


def test_hungarian_matching_prefers_the_global_optimum_and_respects_the_distance():
    ann = np.array([[0.0, 0, 0], [0.02, 0, 0]])
    # detection 0 is nearest to both; greedy would give it annotation 0 and leave 1 unmatched
    det = np.array([[0.011, 0, 0], [-0.012, 0, 0], [0.5, 0.5, 0]])
    pairs = match_centers(det, ann, max_distance=0.025)
    assert sorted((d, a) for d, a, _ in pairs) == [(0, 1), (1, 0)]
    assert match_centers(det, ann, max_distance=0.005) == []
    assert match_centers(np.zeros((0, 3)), ann) == []


def _gap(i, c, vol, n):
    return Gap(id=f"gap_{i}", center_xyz=c, volume_cm3=vol, n_points=n)


def test_evaluation_numbers_from_a_hand_made_case():
    ac = AnnotatedCloud(np.zeros((0, 3)), np.zeros(0, np.int32),
                        (AnnotatedGap(1, np.array([0.0, 0, 0.35]), 2.0, 100),
                         AnnotatedGap(2, np.array([0.05, 0, 0.35]), 1.0, 50),
                         AnnotatedGap(3, np.array([0.1, 0, 0.35]), 4.0, 10)), source="hand")
    dets = [_gap(0, [0.001, 0, 0.35], 1.8, 90), _gap(1, [0.05, 0.002, 0.35], 1.2, 60),
            _gap(2, [0.0, 0.2, 0.35], 3.0, 30)]
    ev = evaluate_detections([(ac, dets)])
    assert ev.n_annotated == 3 and ev.n_detected == 3 and ev.n_matched == 2
    assert ev.detection_rate == pytest.approx(2 / 3) and ev.precision == pytest.approx(2 / 3)
    assert ev.false_positive_ids == ("hand:gap_2",)
    errs = np.array([0.1, 0.2])
    assert ev.volume_error["mean"] == pytest.approx(errs.mean())
    assert ev.volume_error["std"] == pytest.approx(errs.std())
    assert ev.volume_error["var"] == pytest.approx(errs.var())
    assert ev.point_error["median"] == pytest.approx(0.15)
    missed = [m for m in ev.matches if m.detection is None]
    assert [m.label for m in missed] == [3]
    text = str(ev)
    assert "detection rate 0.667" in text and "precision 0.667" in text and "volume" in text
    d = json.loads(json.dumps(ev.to_dict(), allow_nan=False))
    assert d["false_positives"] == 1 and len(d["matches"]) == 3
    empty = evaluate_detections([])
    assert empty.precision == 1.0 and empty.detection_rate == 1.0 and empty.volume_error["mean"] is None


def test_annotations_from_labels_measure_the_synthetic_truth():
    sc = half_cloud(7302)
    ac = AnnotatedCloud.from_labels(sc.points, sc.labels, depth_axis="z", source="labels")
    assert [g.label for g in ac.gaps] == [g.label for g in sc.gaps]
    for a, t in zip(ac.gaps, sc.gaps, strict=True):
        assert a.n_points == t.n_points
        assert np.linalg.norm(a.center_xyz - t.center_xyz) < 0.003
        assert a.volume_cm3 == pytest.approx(t.volume_cm3, rel=0.3)
    with pytest.raises(InputError, match="labels"):
        AnnotatedCloud.from_labels(sc.points, sc.labels[:-1])


def test_pcd_with_labels_round_trip(tmp_path):
    sc = half_cloud(7301)
    path = sc.write_pcd(tmp_path / "drive.pcd")
    (ac,) = load_annotated(tmp_path)
    assert ac.source == str(path)
    np.testing.assert_array_equal(ac.labels, sc.labels)
    np.testing.assert_allclose(ac.points, sc.points)
    ev = evaluate_gaps([ac])
    assert ev.detection_rate == 1.0 and ev.precision == 1.0
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="none"):
        load_annotated(tmp_path / "empty")
    with pytest.raises(InputError, match="no such"):
        load_annotated(tmp_path / "missing.pcd")


def test_evaluate_gaps_uses_the_clouds_depth_axis():
    sc = half_cloud(7303, frame="table")
    ev = evaluate_gaps([AnnotatedCloud.from_synthetic(sc)])
    assert ev.detection_rate == 1.0 and ev.precision == 1.0
    # with the wrong axis the table looks like the device top: the true gaps (labels >= 1) are not
    # found, and what is found (small dips of the inverted top, if anything) is not them
    wrong = detect_gaps(sc.points).gaps
    hit = np.zeros(len(sc.labels), bool)
    for g in wrong:
        hit[g.point_indices] = True
        assert (sc.labels[g.point_indices] > 0).mean() < 0.5
    for k in set(sc.labels[sc.labels > 0].tolist()):
        assert hit[sc.labels == k].mean() < 0.5
