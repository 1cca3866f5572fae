"""The stages on their own, against inputs whose answer is known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.gaps.cluster import cluster_points, grid_components
from reclaim.gaps.denoise import statistical_outlier_mask, voxel_downsample
from reclaim.gaps.roi import auto_roi, axis_spec, passthrough, table_roi
from reclaim.gaps.threshold import depth_threshold, fit_surface
from reclaim.gaps.volume import corrected_hull, integrated_volume, lever_affordance

from .helpers import half_cloud


def test_axis_spec_round_trip():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(50, 3))
    for name in ("x", "y", "z", "-x", "-y", "-z"):
        ax = axis_spec(name)
        np.testing.assert_allclose(ax.from_local(ax.to_local(p)), p)
        assert np.allclose(ax.depth(p), (-1 if name.startswith("-") else 1) * p[:, "xyz".index(name[-1])])
    with pytest.raises(InputError, match="depth_axis"):
        axis_spec("w")


def test_passthrough_limits():
    p = np.array([[0, 0, 0], [1, 1, 1], [0.5, 0.5, 2.0]])
    assert passthrough(p, [0, 1, 0, 1, 0, 1]).tolist() == [True, True, False]
    assert passthrough(p, [-np.inf, np.inf] * 3).all()
    with pytest.raises(InputError, match="6 numbers"):
        passthrough(p, [0, 1])
    with pytest.raises(InputError, match="lower limit"):
        passthrough(p, [1, 0, 0, 1, 0, 1])


def test_auto_roi_finds_the_rotated_device_and_leaves_the_table_out():
    sc = half_cloud(7301)
    roi = auto_roi(sc.points, depth_axis="z")
    assert roi.table_depth == pytest.approx(sc.table_level_m, abs=1e-3)
    inside = sc.points[roi.mask]
    assert inside[:, 2].max() < sc.table_level_m - 0.004  # no table point
    # every gap point is inside, and the device surface fills most of the region
    assert roi.mask[sc.labels > 0].mean() > 0.99
    assert np.mean(np.abs(inside[:, 2] - sc.surface_level_m) < 0.002) > 0.7
    assert 0.14 < roi.limits[1] - roi.limits[0] < 0.17
    # a cloud of the device alone: no table; everything kept but a band along the edge of the view
    alone = auto_roi(inside)
    assert alone.no_table and alone.table_depth is None and alone.warnings
    assert 0.85 < alone.mask.mean() < 1.0
    ab = inside[:, :2]
    edge = ((ab[:, 0] - ab[:, 0].min() < 0.001) | (ab[:, 0].max() - ab[:, 0] < 0.001)
            | (ab[:, 1] - ab[:, 1].min() < 0.001) | (ab[:, 1].max() - ab[:, 1] < 0.001))
    assert edge.any() and not alone.mask[edge].any()


def test_table_roi_with_the_table_known_keeps_a_thin_device_and_drops_the_table():
    sc = half_cloud(7302)
    heights = sc.table_level_m - sc.points[:, 2]  # camera frame, z down to the table
    roi = table_roi(sc.points, heights, depth_axis="z")
    assert not roi.no_table
    assert roi.mask[sc.labels > 0].mean() > 0.99
    assert not roi.mask[heights < 0.0015].any()  # no table point
    inside = sc.points[roi.mask]
    assert 0.14 < roi.limits[1] - roi.limits[0] < 0.17
    # the same device 6 mm high (a thin 2.5" bay): the cloud's own depths cannot tell it from
    # the table, the known table can
    thin = sc.points.copy()
    top = heights > 0.004
    thin[top, 2] += 0.9 * (heights[top] - 0.004)  # squash everything above 4 mm to 10 %: 6 mm high
    h_thin = sc.table_level_m - thin[:, 2]
    assert auto_roi(thin).table_depth is None
    roi_thin = table_roi(thin, h_thin, depth_axis="z")
    assert roi_thin.mask[sc.labels > 0].mean() > 0.99 and not roi_thin.mask[h_thin < 0.0015].any()
    # the device alone (it fills the view): flagged, and the edge of the view left out
    alone = table_roi(inside, heights[roi.mask], depth_axis="z")
    assert alone.no_table and 0.85 < alone.mask.mean() < 1.0
    with pytest.raises(InputError, match="heights"):
        table_roi(sc.points, heights[:-1])


def _open_frame(rng, opening_m: float, floor_m: float = 0.003, rim_m: float = 0.010
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 100 x 70 mm casting on a table (camera frame, z down, table 0.5 m away): a ``rim_m`` high rim
    5 mm wide with an ``opening_m`` wide gap in its right wall, a floor ``floor_m`` up inside; the
    table around it. Points, heights above the table, and which points are inside the casting."""
    ab = rng.uniform([-0.08, -0.06], [0.08, 0.06], (60_000, 2))
    x, y = ab[:, 0], ab[:, 1]
    inside = (np.abs(x) < 0.05) & (np.abs(y) < 0.035)
    rim = inside & ((np.abs(x) > 0.045) | (np.abs(y) > 0.030))
    rim &= ~((x > 0.045) & (np.abs(y) < opening_m / 2))  # the opening: floor level there
    h = np.where(rim, rim_m, np.where(inside, floor_m, 0.0)) + rng.normal(0, 2e-4, len(ab))
    return np.column_stack([x, y, 0.5 - h]), h, inside


def test_table_roi_closes_a_rim_with_an_opening_in_its_wall():
    """The connector end of a 2.5" drive's casting has no wall: its rim is an open frame, which alone
    encloses nothing, so the region once held the rim and none of the floor inside it."""
    rng = np.random.default_rng(11)
    for opening in (0.0, 0.010):  # (openings up to about 10 mm close with bridge_m 8 mm)
        pts, h, inside = _open_frame(rng, opening)
        floor = inside & (h > 0.0015) & (h < 0.006)
        roi = table_roi(pts, h, depth_axis="z")
        assert roi.mask[floor].mean() > 0.9, opening  # the floor inside is in the region
        assert not roi.mask[h < 0.0015].any()  # the table stays out
        assert 0.09 < roi.limits[1] - roi.limits[0] < 0.1
        if opening:
            assert table_roi(pts, h, depth_axis="z", bridge_m=0.0).mask[floor].mean() < 0.1  # the old region


def test_gaps_of_rendered_2_5_inch_drives_lie_in_a_region_holding_the_drive():
    """Fresh lid-off 2.5" drives (seeds drawn at run time; about 5 in 12 have the open connector end):
    the automatic region holds most of the drive's points, so the gap detector sees its floor."""
    from reclaim.gaps import GapDetector
    from reclaim.gaps.detector import _table_heights
    from reclaim.synth import render_scene

    base = int(np.random.SeedSequence().entropy % 1_000_000) + 4_000_000
    for i in range(6):
        obs, truth = render_scene(np.random.default_rng([base, i]), "hdd", size=(691, 493), stage="lid_off",
                                  form_factor="2.5")
        pts = np.asarray(obs.cloud[:, :3], np.float64)
        device = _table_heights(obs, pts, []) > 0.0015
        r = GapDetector().detect(obs)
        assert r.n_roi >= 0.6 * device.sum(), (base, i, r.n_roi, int(device.sum()))


def test_voxel_downsample_centroids_and_inverse():
    rng = np.random.default_rng(1)
    p = rng.uniform(0, 0.01, (5000, 3))
    vg = voxel_downsample(p, 0.002)
    assert vg.counts.sum() == len(p) and len(vg.centroids) <= 125
    for v in rng.choice(len(vg.centroids), 10, replace=False):
        np.testing.assert_allclose(vg.centroids[v], p[vg.inverse == v].mean(axis=0))
    with pytest.raises(InputError, match="positive"):
        voxel_downsample(p, 0.0)


def test_sor_drops_isolated_points_only():
    rng = np.random.default_rng(2)
    plane = np.column_stack([rng.uniform(0, 0.05, (3000, 2)), rng.normal(0, 1e-4, 3000)])
    out = np.column_stack([rng.uniform(0, 0.05, (30, 2)), rng.uniform(0.005, 0.03, 30)])
    res = statistical_outlier_mask(np.vstack([plane, out]), k=20, alpha=2.0)
    assert not res.keep[3000:].any()
    assert res.keep[:3000].mean() > 0.97
    assert res.k == 20


def test_surface_plane_recovers_a_tilt():
    rng = np.random.default_rng(3)
    ab = rng.uniform(-0.07, 0.07, (5000, 2))
    d = 0.35 + 0.02 * ab[:, 0] - 0.01 * ab[:, 1] + rng.normal(0, 3e-4, 5000)
    d[:300] += 0.01  # a pocket in the band
    pl = fit_surface(ab, d)
    assert pl.slope_a == pytest.approx(0.02, abs=1e-3) and pl.slope_b == pytest.approx(-0.01, abs=1e-3)
    assert pl.level + pl.tilt(0.0, 0.0) == pytest.approx(0.35, abs=1e-4)
    assert pl.noise == pytest.approx(3e-4, rel=0.2)
    assert fit_surface(ab, d, level=False).slope_a == 0.0


def test_surface_plane_is_the_rim_when_the_band_lies_mostly_on_the_floor_inside_it():
    """A rim 2-3 mm wide holds a third of the 5 mm rim band; the rest is the floor 16 mm below.
    The median of the band is the floor, and fitting there put nothing below the plane (a rendered
    platter_out drive, seed [900000, 5], got no gaps). The plane is fitted again from the nearer
    level when a fifth of the band or more stands clear above the first fit."""
    rng = np.random.default_rng(int(np.random.SeedSequence().entropy % 2**32))
    ab = rng.uniform(-0.07, 0.07, (6000, 2))
    rim = rng.random(6000) < 0.33
    d = np.where(rim, 0.480, 0.496) + 0.01 * ab[:, 0] + rng.normal(0, 3e-4, 6000)
    pl = fit_surface(ab, d)
    assert pl.level + pl.tilt(0.0, 0.0) == pytest.approx(0.480, abs=3e-4)
    assert pl.slope_a == pytest.approx(0.01, abs=1e-3)
    assert fit_surface(ab, d, near_share=1.5).level + pl.tilt(0.0, 0.0) == pytest.approx(0.496, abs=3e-4)
    # a few points above the rim (screw heads, a connector: under a fifth) do not move it
    d2 = np.where(rng.random(6000) < 0.1, d - 0.006, d)
    d2[~rim] = d[~rim] - 0.016  # the same band without the floor: all rim
    assert fit_surface(ab, d2).level + pl.tilt(0.0, 0.0) == pytest.approx(0.480, abs=3e-4)


def test_threshold_methods_split_two_modes_and_refuse_one():
    rng = np.random.default_rng(4)
    two = np.concatenate([rng.normal(0.35, 3e-4, 20000), rng.normal(0.357, 5e-4, 2000)])
    for m in ("otsu", "minimum", "li", "yen"):
        t = depth_threshold(two, method=m, surface_hint=0.35)
        assert t.bimodal, (m, t.reason)
        assert 0.351 <= t.value < 0.3565, m
        assert t.surface == pytest.approx(0.35, abs=1e-4)
        assert t.gap_depth == pytest.approx(0.007, abs=5e-4)
    one = rng.normal(0.35, 3e-4, 20000)
    for m in ("otsu", "li", "yen", "minimum"):
        assert not depth_threshold(one, method=m, surface_hint=0.35).bimodal, m
    fixed = depth_threshold(two, method=0.353, surface_hint=0.35)
    assert fixed.value == 0.353 and fixed.method == "fixed" and fixed.n_gap == np.sum(two > 0.353)
    with pytest.raises(InputError, match="threshold"):
        depth_threshold(two, method="median")
    assert not depth_threshold(np.zeros(0)).bimodal


def test_clusterings_separate_two_blobs_and_mark_noise():
    rng = np.random.default_rng(5)
    a = rng.normal([0, 0, 0], 0.001, (300, 3))
    b = rng.normal([0.05, 0, 0], 0.001, (300, 3))
    noise = np.array([[0.5, 0.5, 0.5]])
    pts = np.vstack([a, b, noise])
    for method in ("dbscan", "hdbscan", "kmeans"):
        lab = cluster_points(pts[:-1] if method == "kmeans" else pts, method=method, eps=0.005,
                             min_samples=5, min_cluster_size=15, k=2)
        assert len(set(lab[:300])) == 1 and len(set(lab[300:600])) == 1 and lab[0] != lab[300], method
        if method != "kmeans":
            assert lab[-1] == -1
    assert cluster_points(np.zeros((0, 3))).shape == (0,)
    with pytest.raises(InputError, match="clustering"):
        cluster_points(pts, method="spectral")


def _two_pockets(neck_cells: int, per_cell: int, rng: np.random.Generator) -> np.ndarray:
    """Points (m) filling two 8 x 8 mm pockets on a 1 mm grid, joined by a neck 3 cells long."""
    cells = [(i, j) for i in range(8) for j in range(8)] + [(i, j) for i in range(11, 19) for j in range(8)]
    cells += [(i, j) for i in range(8, 11) for j in range(4, 4 + neck_cells)]
    c = np.repeat(np.array(cells, np.float64), per_cell, axis=0)
    return (c + rng.uniform(0.05, 0.95, c.shape)) * 1e-3


def test_grid_regions_split_at_a_one_cell_neck_at_any_density():
    rng = np.random.default_rng(11)
    for per_cell in (1, 7):  # one voxel centroid per cell, or the raw points of a dense cloud
        thin = _two_pockets(1, per_cell, rng)
        lab = grid_components(thin, cell=0.001, min_points=10, origin=np.zeros(2))
        left, right = lab[: 64 * per_cell], lab[64 * per_cell: 128 * per_cell]
        assert len(set(left)) == 1 and len(set(right)) == 1 and left[0] != right[0] and left[0] >= 0, per_cell
        # the neck's cells next to a pocket join it; its middle cell touches no core: noise
        assert set(lab[128 * per_cell:]) == {left[0], right[0], -1}
        # plain 8-connectivity (core_cells=1) and a neck two cells wide keep them one region
        one = grid_components(thin, cell=0.001, min_points=10, core_cells=1, origin=np.zeros(2))
        assert len(set(one)) == 1 and one[0] == 0
        wide = grid_components(_two_pockets(2, per_cell, rng), cell=0.001, min_points=10, origin=np.zeros(2))
        assert len(set(wide)) == 1 and wide[0] == 0
    # DBSCAN with a radius near the cell size depends on the density: one point per cell has no
    # core (8 neighbours within 1.5 mm < min_samples 10) and every point is noise
    sparse = np.column_stack([_two_pockets(1, 1, rng), np.zeros(131)])
    assert (cluster_points(sparse, method="dbscan", eps=0.0015, min_samples=10) == -1).all()
    grid = cluster_points(sparse, method="grid", cell=0.001, min_samples=10, origin=np.zeros(2))
    assert len(set(grid[:128].tolist())) == 2 and (grid[:128] >= 0).all()
    # regions under min_points are dropped, and core_cells must lie in 1..9
    assert (grid_components(thin[:5], cell=0.001, min_points=10) == -1).all()
    assert grid_components(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(InputError, match="core_cells"):
        grid_components(thin, core_cells=10)


def test_corrected_hull_is_exact_on_a_box_and_skips_degenerate_clusters():
    rng = np.random.default_rng(6)
    ab = rng.uniform(0, 0.02, (3000, 2)) * [1.0, 0.5]
    ab[:4] = [[0, 0], [0.02, 0], [0, 0.01], [0.02, 0.01]]  # the corners of a 20 x 10 mm opening
    floor = np.column_stack([ab[:, 0], ab[:, 1], np.full(len(ab), 0.004)])
    h = corrected_hull(floor, surface=0.0)  # a flat cluster: the correction makes it a prism
    assert h.ok and h.volume_m3 == pytest.approx(0.02 * 0.01 * 0.004, rel=1e-9)
    assert len(h.faces) and h.faces.max() < len(h.vertices)
    assert "fewer than 4" in corrected_hull(floor[:3], surface=0.0).reason
    line = np.column_stack([np.linspace(0, 0.01, 20), np.zeros(20), np.full(20, 0.003)])
    assert "collinear" in corrected_hull(line, surface=0.0).reason
    at_surface = floor.copy()
    at_surface[:, 2] = 0.0
    assert "flat" in corrected_hull(at_surface, surface=0.0).reason


def test_integrated_volume_of_a_well_leaves_the_hub_out_and_fills_holes():
    rng = np.random.default_rng(7)
    pts = rng.uniform(-0.02, 0.02, (60000, 2))
    r = np.hypot(pts[:, 0], pts[:, 1])
    well = (r <= 0.012) & (r > 0.005)
    hole = well & (np.hypot(pts[:, 0] - 0.008, pts[:, 1]) < 0.002)  # a dropout patch in the well
    gap_ab = pts[well & ~hole]
    other = pts[~well]
    h = np.full(len(gap_ab), 0.004) + rng.normal(0, 1e-4, len(gap_ab))
    iv = integrated_volume(gap_ab, h, other, cell=0.0005)
    exact = np.pi * (0.012**2 - 0.005**2) * 0.004
    assert iv.volume_m3 == pytest.approx(exact, rel=0.03)
    assert iv.observed_fraction < 1.0  # the hole was filled
    lever = lever_affordance(iv, surface=0.0)
    assert lever.width_m == pytest.approx(0.007, abs=0.0015)  # the ring is 7 mm wide
    assert np.linalg.norm(lever.direction) == pytest.approx(1.0) and lever.direction[2] > 0
    assert 0.004 < np.hypot(*lever.at[:2]) < 0.0135  # on the rim of the ring
