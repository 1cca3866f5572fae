import numpy as np
import pytest

from reclaim.errors import CalibrationError, ShapeError
from reclaim.geometry import PinholeCamera, Projector, make_transform, project_scene
from reclaim.geometry.synthetic import thesis_rig
from reclaim.scene import Camera, Component, Gap, Scene, Screw, Wire


@pytest.fixture(scope="module")
def rig():
    # the thesis' layout, mono photo at half the 4608x3288 resolution to keep memory low
    return thesis_rig(mono_size=(2304, 1644), mono_fx=2000.0)


@pytest.fixture(scope="module")
def proj(rig):
    return Projector.from_rig(*rig[:1], joints=rig[1])


def _screws_on_table(rng, n):
    xy = rng.uniform(-0.08, 0.08, (n, 2))
    h = rng.uniform(0.0, 0.03, n)  # screw heads up to 3 cm above the table
    return np.column_stack([xy, h])


def test_pixel_world_pixel_round_trip(proj):
    rng = np.random.default_rng(0)
    for cam, ang in (("monocular", 0.0), ("stereo", 45.0), ("stereo_right", 45.0)):
        c = proj.camera(cam)
        px = rng.uniform([0, 0], [c.width - 1, c.height - 1], (2000, 2))
        L = proj.lift(px, cam, angle_deg=ang)
        assert (L.source == "plane").all()
        back = proj.to_pixels(L.points, cam, angle_deg=ang)
        assert np.abs(back - px).max() <= 0.01
        # with a depth per pixel instead of the plane
        z = rng.uniform(0.2, 0.5, len(px))
        L = proj.lift(px, cam, angle_deg=ang, depth=z)
        assert (L.source == "depth").all()
        assert np.abs(proj.to_pixels(L.points, cam, angle_deg=ang) - px).max() <= 0.01


def test_screw_centres_within_a_millimetre_through_the_depth_map(rig, proj):
    rng = np.random.default_rng(1)
    W = _screws_on_table(rng, 40)
    mono = proj.camera("monocular")
    px = proj.to_pixels(W, "monocular", angle_deg=0.0) + rng.normal(0, 0.3, (40, 2))  # detector noise
    # depth map: the table at 0.35 m, screw heads as 12-pixel discs at their height
    depth = np.full((mono.height, mono.width), 0.35, np.float32)
    yy, xx = np.mgrid[0:mono.height, 0:mono.width]
    for (u, v), w in zip(np.rint(px).astype(int), W, strict=True):
        r = slice(max(v - 12, 0), v + 13), slice(max(u - 12, 0), u + 13)
        depth[r] = 0.35 - w[2]
    depth[:5] = 0  # holes fall back to the table plane
    scene = Scene(screws=[Screw(id=f"screw_{i}", center_xy=p, radius_px=8) for i, p in enumerate(px)])
    out = project_scene(scene, rig[0], joints=rig[1], depth_map=depth, image_angle_deg=0.0)
    got = np.stack([s.world_xyz for s in out.screws])
    err_mm = np.linalg.norm(got - W, axis=1) * 1000
    assert err_mm.max() < 1.0
    assert [s.id for s in out.screws] == [s.id for s in scene.screws]
    assert scene.screws[0].world_xyz is None  # the input is unchanged


def test_screw_centres_through_the_stereo_cloud_at_45_degrees(rig, proj):
    rng = np.random.default_rng(2)
    W = _screws_on_table(rng, 25)
    # the stereo cloud is taken with the table at 45 deg: table surface (1 mm grid) + heads
    g = np.arange(-0.12, 0.12, 0.001)
    tx, ty = np.meshgrid(g, g)
    table = np.column_stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)])
    heads = np.concatenate([w + np.column_stack([rng.uniform(-0.003, 0.003, (300, 2)), np.zeros(300)])
                            for w in W])
    in_table = np.concatenate([table, heads])  # table frame == world at 0 deg
    M = proj.graph.lookup("stereo", "table", state={"table_angle": 45.0})
    cloud = in_table @ M[:3, :3].T + M[:3, 3]
    assert len(cloud) > 50_000
    px = proj.to_pixels(W, "monocular", angle_deg=0.0)
    L = proj.lift(px, "monocular", angle_deg=0.0, cloud=cloud, cloud_frame="stereo",
                  cloud_angle_deg=45.0, max_px=3.0)
    assert (L.source == "cloud").all()
    assert (np.linalg.norm(L.points - W, axis=1) * 1000).max() < 1.0
    # and on into the stereo image at 45 deg and back
    ps = proj.pixel_to_pixel(px, "monocular", "stereo", source_angle_deg=0.0, target_angle_deg=45.0,
                             cloud=cloud, cloud_frame="stereo", cloud_angle_deg=45.0, max_px=3.0)
    truth = proj.to_pixels(W, "stereo", angle_deg=45.0, frame_angle_deg=0.0)
    assert np.abs(ps - truth).max() < 0.5


def test_project_scene_through_the_cloud_equals_lifting_each_entity(rig, proj):
    """project_scene projects the cloud once for all its lifts; the points are those of separate lifts,
    and a lift outside it sees a changed cloud."""
    rng = np.random.default_rng(4)
    W = _screws_on_table(rng, 30)
    g = np.arange(-0.1, 0.1, 0.002)
    tx, ty = np.meshgrid(g, g)
    table = np.column_stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)])
    heads = np.concatenate([w + np.column_stack([rng.uniform(-0.003, 0.003, (200, 2)), np.zeros(200)]) for w in W])
    M = proj.graph.lookup("stereo", "table", state={"table_angle": 45.0})
    cloud = np.concatenate([table, heads]) @ M[:3, :3].T + M[:3, 3]
    px = proj.to_pixels(W, "monocular", angle_deg=0.0)
    scene = Scene(screws=[Screw(id=f"screw_{i}", center_xy=p, radius_px=8) for i, p in enumerate(px[:20])],
                  components=[Component(id=f"part_{i}", center_xy=p) for i, p in enumerate(px[20:])])
    p2 = Projector.from_rig(rig[0], joints=rig[1])
    out = project_scene(scene, p2, cloud=cloud, image_angle_deg=0.0, cloud_angle_deg=45.0, max_px=3.0,
                        camera="monocular", cloud_frame="stereo")
    kw = {"angle_deg": 0.0, "cloud": cloud, "cloud_frame": "stereo", "cloud_angle_deg": 45.0, "max_px": 3.0}
    want = proj.lift(px, "monocular", **kw).points
    got = np.stack([s.world_xyz for s in out.screws] + [c.world_xyz for c in out.components])
    np.testing.assert_array_equal(got, want)
    assert np.median(np.linalg.norm(got - W, axis=1) * 1000) < 1.0
    # the projector keeps nothing after project_scene: the same array, changed in place, is seen anew
    cloud[:, :3] += M[:3, :3] @ np.array([0.0, 0.0, 0.01])  # everything 1 cm higher
    up = p2.lift(px, "monocular", **kw).points
    assert (np.abs(up[:, 2] - want[:, 2] - 0.01) < 1e-4).mean() > 0.9


def test_without_depth_things_land_on_the_table_plane(rig):
    rng = np.random.default_rng(3)
    W = _screws_on_table(rng, 10)
    W[:, 2] = 0.0
    proj = Projector.from_rig(rig[0], joints=rig[1])
    px = proj.to_pixels(W, "monocular", angle_deg=0.0)
    comp = Component(id="pcb_0", center_xy=px[0], height_m=0.02)
    wire = Wire(id="wire_0", cut_points_xy=px[1:4])
    gap_c = np.array([0.01, -0.02, 0.33])
    gap = Gap(id="gap_0", center_xyz=gap_c)
    scene = Scene(components=[comp], wires=[wire, Wire(id="wire_1")], gaps=[gap],
                  screws=[Screw(id="s", center_xy=px[4])])
    out = project_scene(scene, rig[0], joints=rig[1], image_angle_deg=0.0, cloud_angle_deg=45.0)
    np.testing.assert_allclose(out.screws[0].world_xyz, W[4], atol=1e-6)
    np.testing.assert_allclose(out.wires[0].cut_points_world, W[1:4], atol=1e-6)
    assert out.wires[1].cut_points_world is None
    # a component with a known height is placed on the plane raised by that height
    c = out.components[0].world_xyz
    assert c[2] == pytest.approx(0.02, abs=1e-9)
    ray = proj.graph.lookup("world", "monocular", state={"table_angle": 0})[:3, 3] - c
    assert np.abs(proj.to_pixels(c, "monocular", angle_deg=0) - px[0]).max() < 0.01
    assert np.linalg.norm(ray) > 0
    # the gap (cloud frame, table at 45 deg) is carried back to the flat table
    G = proj.relate("world", "stereo", target_angle=0.0, source_angle=45.0)
    np.testing.assert_allclose(out.gaps[0].world_xyz, G[:3, :3] @ gap_c + G[:3, 3], atol=1e-12)
    assert out.metadata["world"]["cloud_table_angle_deg"] == 45.0


def test_rgbd_sensor_matches_the_cloud_reader():
    from reclaim.io.clouds import depth_to_cloud

    rng = np.random.default_rng(4)
    cam = Camera(name="d435", K=np.array([[615.0, 0, 321.5], [0, 615.5, 242.0], [0, 0, 1]]),
                 dist=[0.02, -0.01, 0, 0, 0], width=640, height=480)
    depth = rng.uniform(0.3, 0.6, (480, 640)).astype(np.float32)
    depth[rng.random((480, 640)) < 0.1] = 0
    world_T_cam = make_transform(np.radians([180.0, 0, 0]), (0, 0, 0.5))
    proj = Projector.rgbd(cam, world_T_cam)
    obs = depth_to_cloud(depth, cam)
    idx = obs.cloud_fields["index"]
    pick = rng.choice(len(idx), 500, replace=False)
    v, u = np.divmod(idx[pick], 640)
    L = proj.lift(np.column_stack([u, v]).astype(float), "d435", depth_map=depth, frame="d435")
    assert (L.source == "depth").all()
    np.testing.assert_allclose(L.points, obs.cloud[pick], atol=1e-6)
    with pytest.raises(ShapeError, match="480x640"):
        proj.lift([[1.0, 2.0]], "d435", depth_map=depth[:10])


def test_missing_state_and_unknown_camera(proj):
    with pytest.raises(CalibrationError, match="table_angle"):
        proj.lift([[100.0, 100.0]], "monocular")  # the table plane needs the table angle
    with pytest.raises(CalibrationError, match="unknown camera 'thermal'"):
        proj.lift([[100.0, 100.0]], "thermal", angle_deg=0)
    p = PinholeCamera.from_params(500, 500, 320, 240, width=640, height=480, name="x")
    assert Projector.rgbd(p, np.eye(4)).camera("x") is p
