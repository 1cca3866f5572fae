from __future__ import annotations

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.synth.clouds import make_drive_cloud

HALF = {"width": 320, "height": 240, "fx": 500.0}


def test_truth_volumes_match_the_shapes():
    sc = make_drive_cloud(7401, **HALF)
    assert len(sc.gaps) >= 3
    for g in sc.gaps:
        assert 0.1 < g.volume_cm3 < 50
        if g.analytic_volume_cm3 is not None:  # the raster reproduces the closed form
            assert g.volume_cm3 == pytest.approx(g.analytic_volume_cm3, rel=0.02)
        pts = sc.points[sc.labels == g.label]
        assert len(pts) == g.n_points > 50
        # gap points lie below the surface, within the gap's depth, around its centre
        depth = pts[:, 2] - sc.surface_level_m
        assert np.median(depth) > 0.001 and np.percentile(depth, 90) < g.depth_m + 0.0015
        assert np.linalg.norm(np.median(pts[:, :2], axis=0) - g.center_xyz[:2]) < 0.015
    assert set(np.unique(sc.labels)) == {0, *[g.label for g in sc.gaps]}


def test_sensor_model_density_noise_and_outliers():
    sc = make_drive_cloud(7402, **HALF)
    H, W = sc.image_shape
    assert (H, W) == (240, 320)
    assert 0.85 * H * W < len(sc.points) < 0.97 * H * W  # dropouts, stereo shadow, reflective holes
    assert len(np.unique(sc.pixel)) == len(sc.pixel)
    # re-projecting gives back the pixel of each point
    p = sc.points
    col = np.floor(sc.K[0, 0] * p[:, 0] / p[:, 2] + sc.K[0, 2]).astype(int)
    row = np.floor(sc.K[1, 1] * p[:, 1] / p[:, 2] + sc.K[1, 2]).astype(int)
    assert np.mean(row * W + col == sc.pixel) > 0.99
    # the table lies 26 mm below the surface
    assert sc.table_level_m - sc.surface_level_m == pytest.approx(0.026)
    assert np.mean(np.abs(p[:, 2] - sc.table_level_m) < 0.0015) > 0.3
    assert sc.meta["n_outliers"] > 0.003 * len(p)


def test_frames_agree_and_seeds_repeat():
    a = make_drive_cloud(7403, **HALF)
    b = make_drive_cloud(7403, frame="table", **HALF)
    T = a.sensor_to_table
    np.testing.assert_allclose(a.points @ T[:3, :3].T + T[:3, 3], b.points, atol=1e-12)
    np.testing.assert_array_equal(a.labels, b.labels)
    for ga, gb in zip(a.gaps, b.gaps, strict=True):
        np.testing.assert_allclose(T[:3, :3] @ ga.center_xyz + T[:3, 3], gb.center_xyz, atol=1e-12)
    assert b.depth_axis == "-z" and b.surface_level_m == pytest.approx(0.026)
    c = make_drive_cloud(7403, **HALF)
    np.testing.assert_array_equal(a.points, c.points)
    assert not np.array_equal(make_drive_cloud(7404, **HALF).points.shape, ()) and \
        make_drive_cloud(7404, **HALF).gaps != a.gaps


@pytest.mark.parametrize("variant", ["closed", "backside"])
def test_variants_without_gaps(variant):
    sc = make_drive_cloud(7405, variant=variant, **HALF)
    assert sc.gaps == () and not sc.labels.any()


def test_emptied_bay_is_one_huge_gap():
    sc = make_drive_cloud(7406, variant="emptied", **HALF)
    (bay,) = sc.gaps
    assert bay.kind == "bay" and bay.volume_cm3 > 100
    assert bay.volume_cm3 <= bay.analytic_volume_cm3 * 1.001  # the hub left inside takes some


def test_bad_arguments():
    with pytest.raises(InputError, match="variant"):
        make_drive_cloud(0, variant="lid")
    with pytest.raises(InputError, match="frame"):
        make_drive_cloud(0, frame="world")
    with pytest.raises(InputError, match="8 x 8"):
        make_drive_cloud(0, width=4)
