"""The renderer: determinism, consistency of image / depth / masks / cloud, truth, gaps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.scene import Observation, Scene
from reclaim.synth.hdd import HDD_CLASSES, HDD_STAGES
from reclaim.synth.materials import background
from reclaim.synth.render import render, render_scene
from reclaim.synth.scene2d import NEG, Canvas, Layer, Projector, circle_mm, find_gaps, rect_mm
from reclaim.synth.screwheads import HEAD_TYPE_NAMES
from tests.helpers import fastened_pairs

SIZE = (460, 330)


def _render(seed, **kw):
    kw.setdefault("size", SIZE)
    return render(np.random.default_rng(seed), **kw)


@pytest.mark.parametrize("stage", HDD_STAGES)
def test_same_seed_same_bytes(stage):
    a = render_scene(np.random.default_rng(11), size=SIZE, stage=stage)
    b = render_scene(np.random.default_rng(11), size=SIZE, stage=stage)
    assert a[0].rgb.tobytes() == b[0].rgb.tobytes()
    assert a[0].depth.tobytes() == b[0].depth.tobytes()
    assert a[0].cloud.tobytes() == b[0].cloud.tobytes()
    assert a[1].to_json() == b[1].to_json()
    c = render_scene(np.random.default_rng(12), size=SIZE, stage=stage)
    assert c[0].rgb.tobytes() != a[0].rgb.tobytes()


def test_global_rng_untouched():
    np.random.seed(5)  # noqa: NPY002 - the legacy global RNG is what must stay untouched
    before = np.random.random()  # noqa: NPY002
    np.random.seed(5)  # noqa: NPY002
    render_scene(np.random.default_rng(0), size=SIZE)
    assert np.random.random() == before  # noqa: NPY002


def _reference_owner(canvas: Canvas, *, heights: bool = False):
    """Recompute the z-buffer from the layers alone: the highest key wins, ties go first."""
    H, W = canvas.shape
    best = np.zeros((H, W), np.float32)
    owner = np.zeros((H, W), np.int32)
    height = np.zeros((H, W), np.float32)
    for i, lay in enumerate(canvas.layers[1:], start=1):
        key = np.full((H, W), NEG, np.float32)
        h, w = lay.height.shape
        x0, y0 = lay.x0, lay.y0
        xs0, ys0 = max(0, x0), max(0, y0)
        xs1, ys1 = min(W, x0 + w), min(H, y0 + h)
        if xs1 <= xs0 or ys1 <= ys0:
            continue
        key[ys0:ys1, xs0:xs1] = lay.key[ys0 - y0:ys1 - y0, xs0 - x0:xs1 - x0]
        win = key > best
        best[win] = key[win]
        owner[win] = i
        height[ys0:ys1, xs0:xs1][win[ys0:ys1, xs0:xs1]] = lay.height[ys0 - y0:ys1 - y0, xs0 - x0:xs1 - x0][
            win[ys0:ys1, xs0:xs1]]
    return (owner, height) if heights else owner


def _reference_view(canvas: Canvas):
    """What the camera sees of the layers' top faces with their vertical walls, by marching every
    pixel's ray outwards in quarter-pixel steps (not the renderer's doubling): (owner, height, walls)."""
    owner, height = _reference_owner(canvas, heights=True)
    proj = canvas.proj
    H, W = owner.shape
    cx, cy = proj.cx - 0.5, proj.cy - 0.5
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    r = np.maximum(np.hypot(xx - cx, yy - cy), 1.0)
    hc = proj.camera_z_m
    depth = hc - height.astype(np.float64)
    best, src = depth.copy(), owner.copy()
    top = float(height.max())
    reach = (top - float(height.min())) / (hc - top) * float(r.max())
    for k in range(1, int(math.ceil(reach / 0.25)) + 2):
        m = 1.0 + 0.25 * k / r
        qx, qy = np.rint(cx + m * (xx - cx)).astype(int), np.rint(cy + m * (yy - cy)).astype(int)
        inside = (qx >= 0) & (qx < W) & (qy >= 0) & (qy < H)
        qx, qy = np.clip(qx, 0, W - 1), np.clip(qy, 0, H - 1)
        # the scale of the pixel met: its distance along the ray over the ray pixel's own
        along = ((qx - cx) * (xx - cx) + (qy - cy) * (yy - cy)) / np.maximum((xx - cx) ** 2 + (yy - cy) ** 2, 1.0)
        cand = np.where(inside, np.maximum(along, 1.0) * depth[qy, qx], np.inf)
        win = cand < best
        best[win] = cand[win]
        src[win] = owner[qy, qx][win]
    walls = best < depth - 1e-5
    return src, (hc - best).astype(np.float32), walls


def _check_view(r) -> np.ndarray:
    """The canvas agrees with the layers and their walls; returns the pixels off the walls."""
    import cv2

    layer_owner, layer_height = _reference_owner(r.canvas, heights=True)
    owner, height, walls = _reference_view(r.canvas)
    cw = r.canvas.walls
    assert cw is not None
    off = ~cw & ~walls
    # off the walls, the top faces as the layers draw them
    assert np.array_equal(layer_owner[off], r.canvas.owner[off])
    # the walls where the rays meet them, owned by the part whose wall it is, at its height. A wall
    # that moves the seen point by under a pixel is a wall pixel or not as the two ways of taking the
    # minimum round: every wall that moves it 1.5 px (at the table's scale) is one, and each wall
    # pixel lies within a pixel of the reference's
    yy, xx = np.mgrid[0:walls.shape[0], 0:walls.shape[1]]
    rad = np.hypot(xx + 0.5 - r.canvas.proj.cx, yy + 0.5 - r.canvas.proj.cy)
    moved = rad * (height - layer_height) / (r.canvas.proj.camera_z_m - height)
    deep = walls & (moved >= 1.5)
    if deep.sum() > 20:
        assert cw[deep].mean() > 0.9
        near = cv2.dilate(walls.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        assert (cw & ~near).sum() <= max(3, 0.05 * cw.sum())
        both = cw & walls
        assert (owner[both] == r.canvas.owner[both]).mean() > 0.95
        # where on the wall: the world points of the two lie within a pixel of each other (at the
        # scale of the table; a wall pixel near the image centre spans millimetres of height)
        z = r.canvas.proj.camera_z_m - r.canvas.height[both]
        shift_px = rad[both] * np.abs(height[both] - r.canvas.height[both]) / z
        assert (shift_px < 1.0).mean() > 0.9
    return off


@pytest.mark.parametrize("seed,stage", [(1, "lid_off"), (2, "lid_on"), (3, "pcb_up"), (4, "platter_out"),
                                        (5, "arm_out"), (6, "empty_bay")])
def test_masks_are_where_the_part_is_on_top(seed, stage):
    r = _render(seed, stage=stage, sensor_noise=False)
    off = _check_view(r)
    ref = r.canvas.owner
    depth = r.observation.depth
    zc = r.canvas.proj.camera_z_m
    assert np.allclose(depth, zc - r.canvas.height, atol=1e-6)
    seen = np.zeros(depth.shape, bool)
    for c in r.truth.components:
        expect = np.isin(ref, r.groups[c.id])
        assert np.array_equal(c.mask, expect), c.id
        assert not (seen & c.mask).any()  # instance masks never overlap
        seen |= c.mask
        # the depth under a part's mask (off its walls) is that part's own surface
        on = c.mask & off
        heights = np.concatenate([
            np.where(np.isfinite(lay.height), lay.height, np.nan)[
                np.clip(np.nonzero(on)[0] - lay.y0, 0, lay.height.shape[0] - 1),
                np.clip(np.nonzero(on)[1] - lay.x0, 0, lay.height.shape[1] - 1)][None]
            for lay in (r.canvas.layers[i] for i in r.groups[c.id][:1])])
        if len(r.groups[c.id]) == 1:
            assert np.allclose(depth[on], zc - heights[0], atol=1e-6)
    assert {c.label for c in r.truth.components} <= set(HDD_CLASSES)


def test_walls_stand_where_the_camera_sees_them():
    """A pocket 40 mm deep, right of the camera's axis, in a block: its far walls (facing the axis)
    are seen as bands whose points lie on the wall; the near wall (facing away) is not seen."""
    W, H = 400, 300
    proj = Projector(fx=500.0, fy=500.0, cx=W / 2, cy=H / 2, camera_z_m=0.3, width=W, height=H)
    canvas = Canvas(proj, np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.float32),
                    np.zeros((H, W), np.float32))
    rim, floor = 0.040, 0.0
    hgt = np.full((H, W), rim, np.float32)
    # the pocket x 20..60 mm, y -20..20 mm (from the axis), drawn as the block's top face sees it
    u = lambda x_mm, h: W / 2 + 500.0 * x_mm * 1e-3 / (0.3 - h)  # noqa: E731
    cols = (np.arange(W) + 0.5 > u(20, rim)) & (np.arange(W) + 0.5 < u(60, rim))
    rows = (np.arange(H) + 0.5 > H / 2 + u(-20, rim) - W / 2) & (np.arange(H) + 0.5 < H / 2 + u(20, rim) - W / 2)
    hgt[np.ix_(rows, cols)] = floor + 1e-4
    alb = np.ones((H, W, 3), np.float32)
    canvas.add(Layer("block_0", "bay", "component", 0, 0, hgt, alb, np.zeros((H, W), np.float32),
                     np.zeros((H, W), np.float32)))
    walls = canvas.perspective_walls()
    row = H // 2
    seen = np.nonzero(walls[row])[0]
    # the far wall at x = 60 mm: from its foot (u(60, floor)) to its top edge (u(60, rim))
    assert seen.min() >= int(u(60, floor)) - 1 and seen.max() <= int(u(60, rim)) + 1
    assert len(seen) >= int(u(60, rim) - u(60, floor)) - 2
    z = 0.3 - canvas.height[row, seen]
    x_mm = (seen + 0.5 - W / 2) * z / 500.0 * 1e3
    assert np.all(np.abs(x_mm - 60.0) < 0.2), x_mm
    assert np.all(np.diff(canvas.height[row, seen]) >= -1e-4)  # the wall rises towards its top edge
    # the near wall at x = 20 mm faces away from the camera: the floor is seen up to the block's edge
    near = int(u(20, rim)) + 2
    assert not walls[row, near - 3:near + 10].any()
    # the side walls at y = +-20 mm face the axis: both are seen, as narrower bands
    col = int(u(40, rim))
    assert walls[:, col].sum() >= 2 * int(u(20, rim) - u(20, floor)) - 2


def test_stages_show_their_parts():
    labels = {st: {c.label for c in _render(20 + i, stage=st).truth.components}
              for i, st in enumerate(HDD_STAGES)}
    assert "lid" in labels["lid_on"] and "platter" not in labels["lid_on"]
    assert {"platter", "platters_clamp", "rw_head", "magnet", "bay"} <= labels["lid_off"]
    assert "spindle_hub" in labels["platter_out"] and "platter" not in labels["platter_out"]
    assert "rw_head" not in labels["arm_out"] and "magnet" in labels["arm_out"]
    assert "pcb" in labels["pcb_up"] and "magnet" not in labels["pcb_up"]
    assert labels["empty_bay"] == {"bay"}


def test_the_flex_cable_ends_under_its_connector_block():
    """The flex cable runs from the arm into the black connector block in front of the head contacts'
    bracket. Its end is cut slanted, and before session 17 one corner could lie on the bracket beyond
    the block: a sliver a few pixels wide that no photo shows. The truth then had
    ``next_to(fpc, head_contacts)`` that no segmenter could see (5 of 60 lid-off drives)."""
    import cv2

    base = int(np.random.SeedSequence().entropy % 100_000)
    n = 0
    for i in range(30):
        _, truth = render_scene(np.random.default_rng([6_100_000, base, i]), "hdd", size=(691, 493),
                                stage="lid_off", cloud=False)
        parts = {c.label: c for c in truth.components}
        if "fpc" not in parts or "head_contacts" not in parts:
            continue
        n += 1
        far = cv2.distanceTransform((~parts["fpc"].mask).astype(np.uint8), cv2.DIST_L2, 3)
        assert far[parts["head_contacts"].mask].min() > 3, (base, i)
    assert n >= 20, base


@pytest.mark.parametrize("seed", [31, 32, 33, 34])
def test_every_screw_lies_on_the_part_it_fastens(seed):
    r = _render(seed, stage=["lid_on", "lid_off", "pcb_up", "platter_out"][seed % 4], sensor_noise=False)
    pairs = fastened_pairs(r.truth)
    assert pairs, "the scene has fastened screws"
    for s, part, ring in pairs:
        share = part.mask[ring].mean()
        assert share > 0.5, (s.id, part.id, share)
        # the head stands on the part: higher than the part's surface around it
        assert s.world_xyz[2] >= part.height_m - 2e-3
        assert s.head_type in HEAD_TYPE_NAMES


def test_truth_and_observation_validate_and_round_trip():
    obs, truth = render_scene(np.random.default_rng(3), size=SIZE, stage="lid_off")
    assert isinstance(obs, Observation)
    assert obs.rgb.shape == (SIZE[1], SIZE[0], 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (SIZE[1], SIZE[0]) and obs.depth.dtype == np.float32
    assert obs.cloud.ndim == 2 and obs.cloud.shape[1] == 3 and obs.cloud.dtype == np.float64
    assert obs.cloud_fields["rgb"].shape == (len(obs.cloud), 3)
    assert obs.rig.cloud_frame in obs.rig.cameras and truth.frame == obs.rig.cloud_frame
    back = Scene.from_json(truth.to_json())
    assert back == truth
    assert truth.image_size == (SIZE[1], SIZE[0])
    kinds = truth.metadata["artefact_kinds"]
    for s in truth.screws:
        if s.label == "artefact":
            assert s.head_type is None and s.id in kinds
        else:
            assert s.label == "screw" and s.head_type in HEAD_TYPE_NAMES and s.bit


def test_cloud_is_the_depth_map_unprojected():
    r = _render(8, stage="lid_off", sensor_noise=False)
    obs = r.observation
    cam = obs.rig.cameras["monocular"]
    p = obs.cloud
    u = p[:, 0] / p[:, 2] * cam.fx + cam.cx
    v = p[:, 1] / p[:, 2] * cam.fy + cam.cy
    j, i = np.floor(u).astype(int), np.floor(v).astype(int)
    assert np.array_equal(i * obs.depth.shape[1] + j, r.cloud_pixels)
    assert np.allclose(p[:, 2], obs.depth[i, j], atol=1e-9)
    # world frame: z up from the table; the table is at z = 0
    T = obs.rig.transforms[0].matrix
    world = p @ T[:3, :3].T + T[:3, 3]
    table = r.canvas.owner.ravel()[r.cloud_pixels] == 0
    assert np.allclose(world[table, 2], 0.0, atol=1e-6)


def test_sensor_noise_grows_with_distance_and_drops_mirrors():
    clean = _render(9, stage="lid_off", sensor_noise=False)
    noisy = _render(9, stage="lid_off", sensor_noise=True)
    assert np.array_equal(clean.observation.rgb, noisy.observation.rgb)
    dn, dc = noisy.observation.depth, clean.observation.depth
    valid = dn > 0
    mirror = noisy.canvas.mirror > 0.5
    assert (~valid & mirror).sum() > 0 and (~valid & ~mirror).sum() == 0
    err = np.abs(dn - dc)[valid & ~mirror]
    assert 1e-5 < float(np.median(err)) < 2e-3


def test_a_part_of_overlapping_polygons_is_their_union():
    """A magnet's ears and an actuator's coil overlap its body: the part covers both (one
    ``fillPoly`` call with several polygons fills their overlap even-odd, which drew holes)."""

    canvas = _slab_canvas()
    body, ear = rect_mm(-20, -10, 20, 10), circle_mm((20.0, 0.0), 6.0)
    _, _, both = canvas.raster([body, ear], 0.01)
    _, _, alone = canvas.raster([body], 0.01)
    overlap_px = 0.5 * math.pi * 6.0 ** 2 * 12.0 ** 2  # half the ear lies over the body
    assert both.sum() > alone.sum() + 0.4 * overlap_px  # the ear's outer half is added
    x0, y0, m = canvas.raster([body, ear], 0.01)
    u = canvas.proj.to_px(np.array([[19.0, 0.0]]), 0.01)[0]  # inside both
    assert m[int(u[1]) - y0, int(u[0]) - x0]


def _slab_canvas(W=1200, H=900, z=0.6):
    proj = Projector(fx=12.0 * 1000 * z, fy=12.0 * 1000 * z, cx=W / 2, cy=H / 2, camera_z_m=z, angle_rad=0.13,
                     offset_mm=(3.0, -2.0), width=W, height=H)
    alb, gl, mr = background(np.random.default_rng(0), H, W, kind="mat", px_per_mm=12.0)
    return Canvas(proj, alb, gl, mr)


def _slab(canvas, h_mm, pocket_poly, floor_mm):
    r = canvas.raster([rect_mm(-40, -30, 40, 30)], h_mm * 1e-3)
    x0, y0, m = r
    hole = np.zeros(m.shape, np.uint8)
    import cv2

    pts = canvas.proj.to_px(pocket_poly, h_mm * 1e-3) - [x0 + 0.5, y0 + 0.5]
    cv2.fillPoly(hole, [np.round(pts * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
    height = np.where(m, np.float32(h_mm * 1e-3), NEG)
    height[hole.astype(bool) & m] = np.float32(floor_mm * 1e-3)
    n = m.shape
    lay = Layer("slab", "bay", "component", x0, y0, height.astype(np.float32), np.zeros((*n, 3), np.float32),
                np.zeros(n, np.float32), np.zeros(n, np.float32))
    canvas.add(lay)


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_gap_volume_matches_the_analytic_volume(shape):
    canvas = _slab_canvas()
    top, floor = 25.0, 12.0
    if shape == "box":
        poly = rect_mm(-15, -10, 13, 9)
        area_mm2 = 28 * 19
    else:
        poly = circle_mm((2.0, 1.0), 11.0, n=720)
        area_mm2 = math.pi * 11.0 ** 2 * (720 / (2 * math.pi)) * math.sin(2 * math.pi / 720) / 2 * 2 / 1
        area_mm2 = 0.5 * 720 * 11.0 ** 2 * math.sin(2 * math.pi / 720)  # the 720-gon's area
    _slab(canvas, top, poly, floor)
    gaps = find_gaps(canvas.height, canvas.proj, closing_mm=16.0, min_volume_cm3=0.0)
    assert len(gaps) == 1
    # the pocket's outline lies at the rim (depth z1); seen through the pinhole, the cavity is the
    # frustum between z1 and z2 whose cross-section grows with the square of the depth
    z1 = canvas.proj.camera_z_m - top * 1e-3
    z2 = canvas.proj.camera_z_m - floor * 1e-3
    a1 = area_mm2 * 1e-6
    a2 = a1 * (z2 / z1) ** 2
    d = z2 - z1
    analytic = d / 3 * (a1 + a2 + math.sqrt(a1 * a2))
    assert gaps[0].volume_m3 == pytest.approx(analytic, rel=0.01)
    assert gaps[0].max_depth_m == pytest.approx((top - floor) * 1e-3, rel=1e-4)


def test_the_corners_of_an_open_floor_are_not_cavities():
    """A pocket wider than the closing disc is an open floor: the disc leaves (1 - pi/4) R^2 in each
    of its four inside corners, as deep as the walls, and these slivers are not reported."""
    canvas = _slab_canvas()
    top, floor, R = 25.0, 3.0, 8.0
    _slab(canvas, top, rect_mm(-25, -18, 25, 18), floor)
    assert find_gaps(canvas.height, canvas.proj, closing_mm=R, min_volume_cm3=0.0) == []
    corners = find_gaps(canvas.height, canvas.proj, closing_mm=R, min_volume_cm3=0.0, min_area_mm2=0.0)
    assert len(corners) == 4
    ppm = canvas.proj.px_per_mm(floor * 1e-3)
    for g in corners:
        x0, y0, x1, y1 = g.mask_box
        deep = g.mask & (g.surface_m - canvas.height[y0:y1, x0:x1] > 2e-3)
        area = deep.sum() / ppm ** 2  # the sliver, plus the closing grid's half-cell band along its arc
        assert 0.8 < area / ((1 - math.pi / 4) * R ** 2) < 1.8
        assert g.max_depth_m == pytest.approx((top - floor) * 1e-3, rel=0.02)
    # a slot narrower than the disc is a cavity, however small its footprint
    canvas = _slab_canvas()
    _slab(canvas, top, rect_mm(-10, -1.5, 10, 1.5), floor)
    (slot,) = find_gaps(canvas.height, canvas.proj, closing_mm=R)
    assert slot.volume_m3 * 1e6 == pytest.approx(20 * 3 * 22 * 1e-3, rel=0.1)


def test_gaps_in_a_rendered_scene_carry_their_points():
    r = _render(1, stage="lid_off", sensor_noise=False)
    assert len(r.truth.gaps) >= 1
    cloud = r.observation.cloud
    for g in r.truth.gaps:
        assert 0.3 <= g.volume_cm3 <= 50
        assert g.n_points == len(g.point_indices) > 0
        pts = cloud[g.point_indices]
        # gap points lie below the surface that closes over the gap
        assert np.all(pts[:, 2] > g.surface_m - 0.02)
        assert g.opening.shape[1] == 3 and len(g.opening) >= 3


def test_bad_arguments_raise_input_error():
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="family"):
        render_scene(rng, "toaster", size=SIZE)
    with pytest.raises(InputError, match="stage"):
        render_scene(rng, size=SIZE, stage="lid_half_off")
    with pytest.raises(InputError, match="size"):
        render_scene(rng, size=(10, 10))
    with pytest.raises(InputError, match="lighting"):
        render_scene(rng, size=SIZE, lighting="disco")
    with pytest.raises(InputError, match="rng"):
        render_scene(0, size=SIZE)


@pytest.mark.slow
def test_full_resolution_scene():
    obs, truth = render_scene(np.random.default_rng(0), size=(4608, 3288), stage="lid_off")
    assert obs.rgb.shape == (3288, 4608, 3)
    assert len(truth.screws) > 3
