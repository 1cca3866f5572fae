from __future__ import annotations

import json

import numpy as np
import pytest

from reclaim.config import GapConfig
from reclaim.errors import InputError
from reclaim.eval.gaps import AnnotatedCloud, evaluate_detections
from reclaim.gaps import GapDetector, detect_gaps
from reclaim.scene import Gap, Observation

from .helpers import full_cloud, half_cloud

FRESH = (7301, 7302, 7303)  # seeds not used while tuning


@pytest.mark.parametrize("seed", FRESH)
def test_finds_every_gap_with_its_volume(seed):
    sc = full_cloud(seed)
    res = detect_gaps(sc.points)
    ev = evaluate_detections([(AnnotatedCloud.from_synthetic(sc), res)])
    assert ev.detection_rate == 1.0, str(ev)
    assert ev.precision == 1.0, str(ev)
    assert ev.volume_error["median"] <= 0.10, str(ev)
    assert ev.point_error["median"] <= 0.15, str(ev)
    assert [g.id for g in res.gaps] == [f"gap_{i}" for i in range(len(res.gaps))]
    assert np.all(np.diff(res.gaps.volume_cm3) <= 0)  # by decreasing volume
    # the gap's points are (mostly) the annotated points of the matched gap
    for m in ev.matches:
        g = res.gaps[m.detection]
        assert np.mean(sc.labels[g.point_indices] == m.label) > 0.95


def test_gap_fields_are_consistent():
    sc = half_cloud(7302)
    res = detect_gaps(sc.points)
    for g in res.gaps:
        assert g.n_points == len(g.point_indices)
        assert np.all(np.diff(g.point_indices) > 0)
        pts = sc.points[g.point_indices]
        np.testing.assert_allclose(g.centroid_xyz, pts.mean(axis=0))
        # the centre is the midpoint of the hull's bounding box, the hull reaches the surface
        v = g.hull_vertices
        np.testing.assert_allclose(g.center_xyz, (v.min(0) + v.max(0)) / 2)
        assert abs(v[:, 2].min() - sc.surface_level_m) < 0.0006
        assert g.surface_m == pytest.approx(sc.surface_level_m, abs=3e-4)
        # outward-oriented faces: every face normal points away from the hull's centroid
        f = g.hull_faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        out = v[f].mean(axis=1) - v.mean(axis=0)
        assert np.all(np.einsum("ij,ij->i", n, out) > 0)
        # the opening lies at the surface; the lever starts on it and points down into the gap
        assert len(g.opening) >= 8
        np.testing.assert_allclose(g.opening[:, 2], sc.surface_level_m, atol=5e-4)
        assert np.linalg.norm(g.lever_direction) == pytest.approx(1.0)
        assert g.lever_direction[2] > 0  # +z = deeper in the sensor frame
        assert 0.001 <= g.lever_width_m <= 0.04
        assert 0.0015 <= g.depth_m <= 0.013
        assert 0.0 <= g.score <= 1.0
        # JSON round trip through the scene model
        d = json.loads(json.dumps(g.to_dict(), allow_nan=False))
        assert Gap.from_dict(d) == g


def test_lever_width_of_a_slot_is_its_width():
    from reclaim.synth.clouds import make_drive_cloud

    for seed in (7304, 7305):
        sc = make_drive_cloud(seed)
        res = detect_gaps(sc.points)
        ev = evaluate_detections([(AnnotatedCloud.from_synthetic(sc), res)])
        slots = [g for g in sc.gaps if g.kind == "slot"]
        assert slots
        for t in slots:
            m = next(m for m in ev.matches if m.label == t.label)
            g = res.gaps[m.detection]
            assert 0.003 <= g.lever_width_m <= 0.0085  # slots are 4 to 7 mm wide
            others = [x for x in res.gaps if x.id != g.id]
            assert all(x.lever_width_m > g.lever_width_m for x in others if x.volume_cm3 > 2 * g.volume_cm3)


@pytest.mark.parametrize("variant", ["closed", "backside"])
def test_no_gaps_without_a_gap_mode(variant):
    sc = half_cloud(7310, variant)
    res = detect_gaps(sc.points)
    assert len(res.gaps) == 0
    assert not res.bimodal
    assert any("not bimodal" in w for w in res.warnings)


def test_emptied_bay_is_dropped_by_the_volume_filter():
    sc = half_cloud(7311, "emptied")
    assert sc.gaps[0].volume_cm3 > 100
    res = detect_gaps(sc.points, surface="plane")  # the thesis' surface
    assert len(res.gaps) == 0
    assert res.bimodal
    big = [s for s in res.skipped if s.volume_cm3 is not None and s.volume_cm3 > 50]
    assert big and "outside [0.1, 50]" in big[0].reason
    assert big[0].volume_cm3 == pytest.approx(sc.gaps[0].volume_cm3, rel=0.15)
    # with the filter opened up it is reported
    res2 = detect_gaps(sc.points, max_volume_cm3=1000.0, surface="plane")
    assert len(res2.gaps) == 1
    # by default the interior is measured against the local surface instead: no gap is the whole bay
    res3 = detect_gaps(sc.points)
    assert res3.surface_mode == "local" and all(g.volume_cm3 < 5 for g in res3.gaps)
    assert any(s.volume_cm3 is not None and s.volume_cm3 < 2 for s in res3.skipped)  # corner slivers
    assert any("local surface" in w for w in res3.warnings)


def test_nan_and_inf_points_are_dropped_counted_and_indices_kept():
    sc = half_cloud(7301)
    rng = np.random.default_rng(5)
    n_bad = 500
    pts = sc.points.copy()
    where = np.sort(rng.choice(len(pts), n_bad, replace=False))
    pts[where[: n_bad // 2], 0] = np.nan
    pts[where[n_bad // 2:], 2] = np.inf
    res = detect_gaps(pts)
    clean = detect_gaps(np.delete(sc.points, where, axis=0))
    assert res.n_invalid == n_bad
    assert res.n_input == len(pts)
    assert any("NaN/inf" in w for w in res.warnings)
    assert len(res.gaps) == len(clean.gaps)
    for g in res.gaps:
        assert not np.isin(g.point_indices, where).any()
        assert np.isfinite(pts[g.point_indices]).all()
        assert (res.labels[g.point_indices] == int(g.id.split("_")[1])).all()


def test_observation_input_counts_the_readers_invalid_points():
    sc = half_cloud(7301)
    obs = Observation(cloud=sc.points, meta={"n_invalid": 17})
    res = GapDetector().detect(obs)
    assert res.n_invalid == 17
    assert len(res.gaps) == len(sc.gaps)


def test_table_frame_gives_the_same_gaps():
    sens = half_cloud(7302)
    table = half_cloud(7302, frame="table")
    a = detect_gaps(sens.points)
    b = detect_gaps(table.points, depth_axis="-z")
    assert len(a.gaps) == len(b.gaps) == len(sens.gaps)
    # the same gaps (the grids fall differently on a mirrored frame: half-resolution volumes vary)
    ea = evaluate_detections([(AnnotatedCloud.from_synthetic(sens), a)])
    eb = evaluate_detections([(AnnotatedCloud.from_synthetic(table), b)])
    assert ea.n_matched == eb.n_matched == len(sens.gaps)
    for ma, mb in zip(ea.matches, eb.matches, strict=True):
        assert ma.detected_volume_cm3 == pytest.approx(mb.detected_volume_cm3, rel=0.25)
        assert ma.detected_points == pytest.approx(mb.detected_points, rel=0.1)
    for g in b.gaps:
        assert g.lever_direction[2] < 0  # deeper is down in a z-up frame
        assert g.surface_m == pytest.approx(0.026, abs=3e-4)


def test_a_tilted_cloud_is_levelled():
    sc = half_cloud(7303)
    ang = np.radians(3.0)
    R = np.array([[1, 0, 0], [0, np.cos(ang), -np.sin(ang)], [0, np.sin(ang), np.cos(ang)]])
    res = detect_gaps(sc.points @ R.T)
    assert res.tilt_deg == pytest.approx(3.0, abs=0.3)
    ann = AnnotatedCloud.from_synthetic(sc)
    ann = AnnotatedCloud(sc.points @ R.T, sc.labels,
                         tuple(type(g)(g.label, R @ g.center_xyz, g.volume_cm3, g.n_points) for g in ann.gaps))
    ev = evaluate_detections([(ann, res)])
    assert ev.detection_rate == 1.0 and ev.precision == 1.0, str(ev)
    assert ev.volume_error["median"] <= 0.20  # half resolution
    flat = detect_gaps(sc.points @ R.T, level_surface=False)
    assert flat.tilt_deg == 0.0


@pytest.mark.parametrize("method", ["minimum", "li", "yen"])
def test_other_threshold_methods(method):
    sc = half_cloud(7301)
    res = detect_gaps(sc.points, threshold=method)
    ev = evaluate_detections([(AnnotatedCloud.from_synthetic(sc), res)])
    assert res.threshold_method == method
    assert ev.detection_rate >= 0.75 and ev.precision == 1.0, str(ev)
    closed = detect_gaps(half_cloud(7310, "closed").points, threshold=method)
    assert len(closed.gaps) == 0


def test_fixed_threshold_and_thesis_mode():
    sc = half_cloud(7301)
    res = detect_gaps(sc.points, threshold=sc.surface_level_m + 0.0015)
    assert res.threshold_method == "fixed"
    assert res.threshold == pytest.approx(sc.surface_level_m + 0.0015)
    assert len(res.gaps) == len(sc.gaps)
    thesis = detect_gaps(sc.points, hysteresis=False, median_depth=False, volume_method="hull")
    assert all(g.volume_method == "hull" for g in thesis.gaps)
    assert len(thesis.gaps) >= len(sc.gaps) - 1


@pytest.mark.parametrize("method", ["hdbscan", "kmeans"])
def test_other_clusterings(method):
    sc = half_cloud(7302)
    kw = {"kmeans_k": len(sc.gaps)} if method == "kmeans" else {}
    res = detect_gaps(sc.points, clustering=method, **kw)
    ev = evaluate_detections([(AnnotatedCloud.from_synthetic(sc), res)])
    assert ev.detection_rate >= 0.75, str(ev)


def test_without_voxels_the_full_cloud_is_used():
    sc = half_cloud(7301)
    res = detect_gaps(sc.points, voxel_size_m=None, sor_k=30)
    assert res.n_working == res.n_roi
    assert res.sor_k == 30
    assert len(res.gaps) == len(sc.gaps)


def test_empty_roi_and_tiny_clouds_warn_without_crashing():
    sc = half_cloud(7301)
    res = detect_gaps(sc.points, roi=[5, 6, 5, 6, 5, 6])
    assert len(res.gaps) == 0 and res.n_roi == 0
    assert any("empty" in w for w in res.warnings)
    for n in (0, 1, 3, 9):
        r = detect_gaps(np.random.default_rng(n).normal(size=(n, 3)))
        assert len(r.gaps) == 0 and r.warnings
    flat = np.column_stack([np.random.default_rng(1).uniform(0, 0.1, (5000, 2)), np.full(5000, 0.35)])
    assert len(detect_gaps(flat).gaps) == 0


def test_hand_roi_keeps_only_what_is_inside():
    sc = half_cloud(7301)
    auto = detect_gaps(sc.points)
    x0, x1, y0, y1, z0, z1 = auto.roi
    # the left half of the device only
    xm = (x0 + x1) / 2
    res = detect_gaps(sc.points, roi=[x0, xm, y0, y1, z0, z1])
    assert res.roi == [x0, xm, y0, y1, z0, z1]
    assert all(g.center_xyz[0] < xm for g in res.gaps)
    expected = [g for g in auto.gaps if g.hull_vertices[:, 0].max() < xm - 0.002]
    assert len(res.gaps) >= len(expected)


def test_bad_input_raises():
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        detect_gaps(np.zeros((10, 2)))
    with pytest.raises(InputError, match="no point cloud"):
        detect_gaps(Observation())
    with pytest.raises(InputError, match="roi"):
        detect_gaps(np.zeros((100, 3)), roi=[1, 0, 0, 1, 0, 1])
    with pytest.raises(InputError, match="unknown key"):
        GapDetector(dbscan_epsilon=0.1)
    with pytest.raises(InputError):
        GapDetector(GapConfig(), clustering="spectral")


def test_result_to_dict_is_json():
    sc = half_cloud(7311, "emptied")
    res = detect_gaps(sc.points)
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert d["gaps"] == [] and d["skipped"] and d["bimodal"] is True
    assert set(d["timings"]) >= {"roi", "sor", "threshold", "cluster", "volume", "total"}
    assert d["n_input"] == len(sc.points) >= d["n_roi"] >= d["n_working"] > 0


def test_a_wide_shallow_dent_is_not_a_gap_a_pocket_beside_it_is():
    """A plate 20 mm above a table with a wide dent 2 mm deep at its centre (a Gaussian of 10 mm, like
    the depth noise on a flat reflective part or a board's dent: 1.2 mm deep on average) and a 10 x 10
    x 5 mm pocket: only the pocket is a gap (``min_mean_depth_m``); with the rule off both are."""
    rng = np.random.default_rng(3)
    xs, ys = np.meshgrid(np.arange(-0.08, 0.08, 0.0007), np.arange(-0.06, 0.06, 0.0007))
    x, y = xs.ravel(), ys.ravel()
    dev = (np.abs(x) < 0.06) & (np.abs(y) < 0.04)
    r2 = (x + 0.03) ** 2 + y ** 2
    dent = dev & (r2 < 0.02 ** 2)
    pocket = dev & (np.abs(x - 0.03) < 0.005) & (np.abs(y) < 0.005)
    z = (np.where(dev, 0.53, 0.55) + np.where(dent, 0.002 * np.exp(-r2 / (2 * 0.01 ** 2)), 0.0)
         + np.where(pocket, 0.005, 0.0) + rng.normal(0, 1e-4, len(x)))
    P = np.column_stack([x, y, z])

    def where(res):
        return sorted(("pocket" if np.isin(g.point_indices, np.nonzero(pocket)[0]).mean() > 0.9 else
                       "dent" if np.isin(g.point_indices, np.nonzero(dent)[0]).mean() > 0.9 else "other")
                      for g in res.gaps)

    res = detect_gaps(P)
    assert where(res) == ["pocket"]
    assert any("deep on average" in s.reason for s in res.skipped)
    assert where(detect_gaps(P, min_mean_depth_m=0.0)) == ["dent", "pocket"]
