"""The thesis' stereo camera at 45 deg as a sensor of the 2.5D renderer."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.config import (
    BookkeepingConfig,
    ComponentConfig,
    EstimatorConfig,
    RelationsConfig,
    ScrewConfig,
    WireConfig,
)
from reclaim.errors import InputError
from reclaim.geometry import FrameGraph, Projector
from reclaim.geometry.synthetic import thesis_rig
from reclaim.pipeline import StateEstimator
from reclaim.scene import Rig
from reclaim.synth.render import render
from reclaim.synth.scene2d import NEG, Canvas, Layer
from reclaim.synth.scene2d import Projector as CanvasProjector
from reclaim.synth.stereo import stereo_look, stereo_rig, stereo_truth_gaps, thesis_looks

SMALL = dict(size=(640, 360), fx=500.0)


@pytest.fixture(scope="module")
def drive():
    return render(np.random.default_rng(3), size=(460, 330), stage="lid_off", cloud=False)


def _flat_canvas(*, box_h_m: float | None = None, W: int = 600, H: int = 500, ppm: float = 3.0) -> Canvas:
    """A flat matte table (3 px/mm under a camera 0.5 m up), optionally a 40 mm box at the origin."""
    z = 0.5
    proj = CanvasProjector(fx=ppm * 1000 * z, fy=ppm * 1000 * z, cx=W / 2, cy=H / 2, camera_z_m=z, width=W, height=H)
    canvas = Canvas(proj, np.full((H, W, 3), 0.4, np.float32), np.zeros((H, W), np.float32),
                    np.zeros((H, W), np.float32))
    if box_h_m is not None:
        sq = np.array([[-20.0, -20.0], [20.0, -20.0], [20.0, 20.0], [-20.0, 20.0]])
        x0, y0, m = canvas.raster([sq], box_h_m)
        hgt = np.where(m, np.float32(box_h_m), NEG).astype(np.float32)
        shp = m.shape
        canvas.add(Layer("box_0", "box", "component", x0, y0, hgt, np.full((*shp, 3), 0.7, np.float32),
                         np.zeros(shp, np.float32), np.zeros(shp, np.float32)))
    return canvas


def _table_points(look, frame: str = "table"):
    rp = Projector.from_rig(look.rig)
    M = rp.relate(frame, "stereo", target_angle=0.0 if frame == "world" else look.table_angle_deg,
                  source_angle=look.table_angle_deg)
    return look.cloud @ M[:3, :3].T + M[:3, 3]


def _count(P, x0, x1, y0, y1, zmax=0.002):
    x, y = P[:, 0] * 1000, P[:, 1] * 1000
    return int(np.count_nonzero((x > x0) & (x < x1) & (y > y0) & (y < y1) & (P[:, 2] < zmax)))


def test_look_shape_rig_and_truth_fields(drive):
    look = stereo_look(drive, np.random.default_rng(1), n_points=20_000, **SMALL)
    assert look.cloud.shape == (20_000, 3) and look.rgb is None
    assert look.rig.cloud_frame == "stereo" and look.rig.rgb_camera == "monocular"
    assert set(look.rig.cameras) == {"monocular", "stereo", "stereo_right"}
    assert look.table_angle_deg == 45.0
    pix = look.cloud_fields["pixel"]
    assert pix.dtype == np.int64 and pix.max() < drive.canvas.height.size and (pix >= -1).all()
    assert look.cloud_fields["rgb"].shape == (20_000, 3) and look.cloud_fields["artefact"].max() <= 2
    assert (look.cloud[:, 2] > 0.2).all() and (look.cloud[:, 2] < 0.45).all()
    # the same seed gives the same bytes
    again = stereo_look(drive, np.random.default_rng(1), n_points=20_000, **SMALL)
    assert again.cloud.tobytes() == look.cloud.tobytes()


def test_cloud_lies_on_the_rendered_surface(drive):
    canvas = drive.canvas
    # noise: sigma_z = z^2 sigma_d / (f b) = 0.33^2 * 0.2 / 30 = 0.73 mm (more on glossy metal)
    for noise, tol in ((False, 1e-4), (True, 1e-3)):
        look = stereo_look(drive, np.random.default_rng(2), noise=noise, **SMALL)
        keep = look.cloud_fields["pixel"] >= 0
        keep &= look.cloud_fields["artefact"] == 0
        P = _table_points(look, "world")[keep]  # world at 0 deg = the rendered (table) frame
        px = Projector.from_rig(look.rig).to_pixels(P, "monocular", angle_deg=0.0)
        iu, iv = np.rint(px[:, 0]).astype(int), np.rint(px[:, 1]).astype(int)
        H, W = canvas.shape
        ok = (iu >= 0) & (iu < W) & (iv >= 0) & (iv < H)
        assert ok.mean() > 0.99
        err = np.abs(P[ok, 2] - canvas.height[iv[ok], iu[ok]])
        assert np.median(err) < tol, (noise, np.median(err))
        assert abs(np.median(P[ok, 2] - canvas.height[iv[ok], iu[ok]])) < 1.5e-4  # no bias
        # and the device is there: a quarter of the points lie above the table
        assert (P[:, 2] > 0.005).mean() > 0.1


def test_truth_pixels_round_trip_through_the_rig(drive):
    look = stereo_look(drive, np.random.default_rng(4), noise=False, **SMALL)
    rig = Rig.from_dict(look.rig.to_dict())
    assert rig == look.rig
    rp = Projector.from_rig(rig)
    pix = look.cloud_fields["pixel"]
    on = pix >= 0
    # stereo point -> monocular pixel (table flat): the canvas pixel it came from
    px = rp.to_pixels(look.cloud[on], "monocular", angle_deg=0.0, frame="stereo", frame_angle_deg=45.0)
    W = drive.canvas.shape[1]
    iy, ix = np.divmod(pix[on], W)
    assert np.abs(px[:, 0] - ix).max() < 0.51 and np.abs(px[:, 1] - iy).max() < 0.51
    # stereo point -> stereo pixel through reclaim's own camera model: inside the image
    sp = rp.to_pixels(look.cloud, "stereo", angle_deg=45.0, frame="stereo")
    np.testing.assert_allclose(sp, np.clip(sp, -0.5, [639.5, 359.5]))
    # the transforms are thesis_rig's, and lookups invert
    ref, _ = thesis_rig(mono_height_m=drive.canvas.proj.camera_z_m, stereo_distance_m=0.35, stereo_angle_deg=45.0)
    g, g_ref = FrameGraph.from_rig(rig), FrameGraph.from_rig(ref)
    st = {"table_angle": 45.0}
    for a, b in (("stereo", "table"), ("monocular", "world"), ("stereo_right", "stereo"), ("world", "stereo")):
        np.testing.assert_allclose(g.lookup(a, b, state=st), g_ref.lookup(a, b, state=st), atol=1e-12)
        np.testing.assert_allclose(g.lookup(a, b, state=st) @ g.lookup(b, a, state=st), np.eye(4), atol=1e-12)
    # at 45 deg the stereo camera looks along the table normal, from 0.35 m
    T = g.lookup("table", "stereo", state=st)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.35], atol=1e-12)
    # the right camera is the left camera's +x
    np.testing.assert_allclose(g.lookup("stereo", "stereo_right")[:3, 3], [0.06, 0, 0])


def test_tall_box_hides_a_strip_behind_it_seen_from_45_deg():
    canvas = _flat_canvas(box_h_m=0.03)
    # flat table (0 deg): the camera is at 45 deg on the -y side; the box's top edge at y = 20 mm
    # hides the table from y = 20 to 20 + 30 * 267 / 217 = 56.9 mm
    look = stereo_look(canvas, np.random.default_rng(0), angle_deg=0.0, noise=False, n_points=None, **SMALL)
    P = _table_points(look)
    assert _count(P, -15, 15, 23, 54) == 0
    assert _count(P, -15, 15, 60, 75) > 200  # visible again beyond the shadow
    assert _count(P, -15, 15, -45, -23) > 200  # in front of the box
    assert _count(P, -15, 15, -15, 15, zmax=1.0) > 200 and (P[:, 2] < 0.031).all()  # the top
    front_wall = (np.abs(P[:, 0]) < 15) & (np.abs(P[:, 1] * 1000 + 20.6) < 1.2) & (P[:, 2] > 0.005) & (P[:, 2] < 0.025)
    assert front_wall.sum() > 50  # the wall facing the camera is measured
    # the thesis' look (45 deg, face-on): the right camera (+x) cannot see the table just left of
    # the box, from x = -20 - 20 * 30 / 320 = -21.9 to -20 - 80 * 30 / 320 = -27.5 mm
    look = stereo_look(canvas, np.random.default_rng(0), noise=False, n_points=None, **SMALL)
    P = _table_points(look)
    assert _count(P, -26.8, -22.8, -15, 15) == 0
    assert _count(P, 22.8, 26.8, -15, 15) > 50
    assert _count(P, -40, -29, -15, 15) > 200


def test_noise_grows_with_the_square_of_the_distance():
    canvas = _flat_canvas(W=300, H=240)
    sig = {}
    for d in (0.3, 0.6):
        look = stereo_look(canvas, np.random.default_rng(5), distance_m=d, disparity_noise_px=0.2, n_points=None,
                           size=(320, 240), fx=500.0)
        z = _table_points(look)[look.cloud_fields["artefact"] == 0, 2]
        sig[d] = 1.4826 * np.median(np.abs(z - np.median(z)))
        expected = d * d * 0.2 / (500.0 * 0.06)
        assert abs(sig[d] / expected - 1) < 0.2, (d, sig[d], expected)
    assert 3.4 < sig[0.6] / sig[0.3] < 4.6


def test_reflective_parts_lose_points():
    canvas = _flat_canvas(box_h_m=0.01)
    canvas.mirror[canvas.owner == 1] = 1.0
    look = stereo_look(canvas, np.random.default_rng(6), n_points=None, **SMALL)
    P = _table_points(look)
    on_box = _count(P, -18, 18, -18, 18, zmax=1.0)
    on_table = _count(P, -18, 18, 32, 68)
    assert on_box < 0.8 * on_table  # holes in patches of the mirror
    outliers = look.cloud_fields["artefact"] == 1
    assert 0 < outliers.mean() < 0.005


def test_truth_gaps_in_the_stereo_frame(drive):
    image, look, gaps = thesis_looks(drive, np.random.default_rng(7), **SMALL)
    assert image.cloud is None and image.rig == look.rig and image.table_angle_deg == 0.0
    assert len(gaps) == len(drive.truth.gaps) > 0
    rp = Projector.from_rig(look.rig)
    to_world = rp.relate("world", "stereo", target_angle=0.0, source_angle=45.0)
    lab = np.full(drive.canvas.height.size, -1)
    W = drive.canvas.shape[1]
    for k, g in enumerate(drive.gaps):
        x0, y0, x1, y1 = g.mask_box
        yy, xx = np.nonzero(g.mask)
        lab[(yy + y0) * W + xx + x0] = k
    for k, (g, ref) in enumerate(zip(gaps, drive.truth.gaps, strict=True)):
        assert g.volume_cm3 == ref.volume_cm3
        assert (lab[look.cloud_fields["pixel"][g.point_indices]] == k).all() and g.n_points == len(g.point_indices)
        np.testing.assert_allclose(to_world[:3, :3] @ g.center_xyz + to_world[:3, 3], ref.world_xyz, atol=1e-9)
    assert gaps[0].n_points > 50
    with pytest.raises(InputError, match="stereo_truth_gaps"):
        stereo_truth_gaps(drive, image)


def test_gap_block_on_a_stereo_look_puts_gaps_in_the_world(drive):
    image, look, _ = thesis_looks(drive, np.random.default_rng(8), n_points=None, **SMALL)
    cfg = EstimatorConfig(components=ComponentConfig(enabled=False), screws=ScrewConfig(enabled=False),
                          wires=WireConfig(enabled=False), relations=RelationsConfig(enabled=False),
                          bookkeeping=BookkeepingConfig(enabled=False), concurrent=False)
    rep = StateEstimator(cfg).analyze([image, look])
    assert rep.scene.frame == "stereo" and len(rep.scene.gaps) > 0
    # the gap block's region takes the table from the rig: heights above the flat table, although
    # the look was taken with the table tilted to 45 degrees
    from reclaim.gaps.detector import _table_heights

    pts = look.cloud[np.isfinite(look.cloud).all(axis=1)]
    h = _table_heights(look, pts, [])
    assert look.table_angle_deg == 45.0 and h is not None
    assert -0.003 < np.percentile(h, 2) < 0.003 and 0.01 < np.percentile(h, 99.5) < 0.04
    # the drive's footprint in the world (table flat), from the canvas
    canvas = drive.canvas
    proj = canvas.proj
    ys, xs = np.nonzero(canvas.owner > 0)
    z = proj.camera_z_m - canvas.height[ys, xs]
    x, y = (xs + 0.5 - proj.cx) * z / proj.fx, -(ys + 0.5 - proj.cy) * z / proj.fy
    for g in rep.scene.gaps:
        w = g.world_xyz
        assert w is not None and np.isfinite(w).all()
        assert x.min() < w[0] < x.max() and y.min() < w[1] < y.max() and -0.002 < w[2] < 0.04


@pytest.mark.parametrize("kw, match", [
    ({"size": (4, 4)}, "size"), ({"baseline_m": 0.0}, "baseline_m"), ({"angle_deg": 150.0}, "angle_deg"),
    ({"n_points": -1}, "n_points"), ({"disparity_noise_px": -0.1}, "disparity_noise_px"),
])
def test_bad_arguments(kw, match):
    with pytest.raises(InputError, match=match):
        stereo_look(_flat_canvas(W=100, H=80), np.random.default_rng(0), **kw)


def test_rng_must_be_a_generator():
    with pytest.raises(InputError, match="rng"):
        stereo_look(_flat_canvas(W=100, H=80), 7)


def test_rig_cameras_are_exact():
    proj = CanvasProjector(fx=1500.0, fy=1500.0, cx=200.0, cy=150.0, camera_z_m=0.5, width=400, height=300)
    rig, joints = stereo_rig(proj, size=(320, 180), fx=250.0)
    assert joints[0].parent == "world" and joints[0].child == "table"
    mono = rig.cameras["monocular"]
    assert mono.cx == 199.5 and mono.fx == 1500.0 and not mono.dist.any()
    st = rig.cameras["stereo"]
    assert (st.width, st.height, st.cx, st.cy, st.fx) == (320, 180, 159.5, 89.5, 250.0)


def test_render_scene_thesis_sensor():
    """``render_scene(sensor="thesis")`` gives the two looks the StateEstimator takes."""
    from reclaim.synth.render import render_scene

    looks, truth = render_scene(np.random.default_rng(5), size=(460, 330), stage="lid_off", sensor="thesis",
                                n_points=20_000)
    image_look, cloud_look = looks
    assert image_look.rgb is not None and image_look.cloud is None
    assert cloud_look.cloud is not None and cloud_look.table_angle_deg == pytest.approx(45.0)
    assert truth.frame == "stereo" and cloud_look.rig.cloud_frame == "stereo"
    n = len(cloud_look.cloud)
    for g in truth.gaps:
        assert len(g.point_indices) == 0 or int(np.max(g.point_indices)) < n
    with pytest.raises(InputError, match="sensor"):
        render_scene(np.random.default_rng(5), size=(320, 228), sensor="lidar")
