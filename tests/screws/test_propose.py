import dataclasses

import cv2
import numpy as np
import pytest

from reclaim.config import ScrewConfig
from reclaim.screws.propose import (
    Candidates,
    circle_iou,
    crop_candidates,
    crop_fixed_scale,
    device_roi,
    find_candidates,
    merge_candidates,
)


def _discs(rng, n=8, size=(900, 640)):
    W, H = size
    img = np.full((H, W), 120, np.uint8)
    img = cv2.add(img, rng.integers(0, 12, img.shape, dtype=np.uint8))
    xs = np.linspace(100, W - 100, n // 2)
    circles = []
    for k, x in enumerate(xs):
        for y in (H * 0.3, H * 0.7):
            x1, y1 = x + rng.uniform(-20, 20), y + rng.uniform(-20, 20)
            r = rng.uniform(14, 30)
            cv2.circle(img, (int(round(x1 * 16)), int(round(y1 * 16))), int(round(r * 16)), 230 if k % 2 else 20,
                       -1, cv2.LINE_AA, 4)
            circles.append((x1, y1, r))
    return np.repeat(img[..., None], 3, axis=2), np.array(circles)


@pytest.mark.parametrize("method", ["gradient", "gradient_alt"])
@pytest.mark.parametrize("work_width", [2000, 450])
def test_hough_finds_drawn_discs_in_full_resolution_pixels(method, work_width):
    rng = np.random.default_rng(11)
    rgb, truth = _discs(rng)
    s = min(1.0, work_width / 900)  # the radius range is in pixels of the working image
    cfg = ScrewConfig(hough_method=method, work_width_px=work_width, auto_roi=False,
                      min_radius_px=round(10 * s), max_radius_px=round(40 * s))
    c = find_candidates(rgb, cfg)
    iou = circle_iou(truth[:, :2], truth[:, 2], c.center_xy, c.radius)
    found = iou.max(axis=1) >= 0.8
    assert found.sum() >= (8 if method == "gradient_alt" else 7)
    best = iou.argmax(axis=1)[found]
    tol = 1.5 if work_width > 900 else 2.5  # the working scale halves the resolution
    assert np.abs(c.center_xy[best] - truth[found, :2]).max() < tol
    assert np.abs(c.radius[best] - truth[found, 2]).max() < tol + 0.5
    assert c.meta["work_scale"] == pytest.approx(min(1.0, work_width / 900))


def test_radius_range_in_mm_goes_through_the_scale():
    rng = np.random.default_rng(3)
    rgb, truth = _discs(rng)
    small = ScrewConfig(auto_roi=False, min_radius_mm=0.5, max_radius_mm=1.0, work_mm_per_px=None)
    big = ScrewConfig(auto_roi=False, min_radius_mm=1.0, max_radius_mm=4.0, work_mm_per_px=None)
    # at 0.1 mm/px, the discs (14-30 px) are 1.4-3 mm: only the second range admits them
    assert len(find_candidates(rgb, big, mm_per_px=0.1)) >= len(truth)
    got = find_candidates(rgb, small, mm_per_px=0.1)
    assert (got.radius <= 10.5).all()


def test_the_same_framing_at_a_higher_resolution_gives_the_same_candidates():
    """Radii and distances in pixels are pixels of the working image: at 3.3x (a 4608 px photo of what a
    1382 px one shows) the heads of 47-100 px are looked for, not cut off at the 1x range's 80 px."""
    rng = np.random.default_rng(5)
    rgb, truth = _discs(rng)
    f = 10 / 3
    big = cv2.resize(rgb, None, fx=f, fy=f, interpolation=cv2.INTER_CUBIC)
    cfg = ScrewConfig(auto_roi=False)  # 8-80 px at 0.11 mm/px
    one = find_candidates(rgb, cfg, mm_per_px=0.12)
    three = find_candidates(big, cfg, mm_per_px=0.12 / f)
    assert three.meta["work_scale"] == pytest.approx(0.12 / f / 0.11)
    assert three.meta["radius_range_px"] == pytest.approx([8 / three.meta["work_scale"], 80 / three.meta["work_scale"]])
    for c in (one, three):
        k = 1.0 if c is one else f
        iou = circle_iou(truth[:, :2] * k, truth[:, 2] * k, c.center_xy, c.radius)
        assert (iou.max(axis=1) >= 0.8).all(), iou.max(axis=1)


def test_crops_are_centred_and_scaled():
    img = np.zeros((200, 300, 3), np.uint8)
    cv2.circle(img, (150 * 16, 80 * 16), 20 * 16, (255, 255, 255), -1, cv2.LINE_AA, 4)
    crops = crop_candidates(img, np.array([[150.0, 80.0], [150.0, 80.0]]), np.array([20.0, 8.0]), size=48,
                            margin=0.5)
    a = crops[0, ..., 0].astype(float) / 255
    ys, xs = np.mgrid[:48, :48]
    cy, cx = (a * ys).sum() / a.sum(), (a * xs).sum() / a.sum()
    assert abs(cx - 23.5) < 0.3 and abs(cy - 23.5) < 0.3
    # the disc spans 2/3 of the crop (radius 20 of half-width 30)
    assert abs(np.sqrt(a.sum() / np.pi) - 16.0) < 0.6
    assert crops[1].min() == 255  # a crop inside the disc is all disc
    # at the border: reflected, right shape
    assert crop_candidates(img, np.array([[2.0, 2.0]]), np.array([15.0]), size=32).shape == (1, 32, 32, 3)


def test_device_roi_covers_the_rendered_screws():
    """The automatic device region (off by default) keeps nearly every screw of fresh drives, and
    finds a region smaller than the photo in most of them (else it falls back to the whole photo)."""
    from reclaim.synth import render_scene

    base = int(np.random.SeedSequence().entropy % 10_000) + 70_000
    kept = total = whole = 0
    for seed in range(base, base + 24):  # a region that cuts a drive off loses all its screws: misses come in clumps
        obs, truth = render_scene(np.random.default_rng(seed), size=(691, 493), cloud=False)
        x0, y0, x1, y1 = device_roi(obs.rgb)
        screws = [s for s in truth.screws if s.label == "screw"]
        total += len(screws)
        kept += sum(x0 <= s.center_xy[0] <= x1 and y0 <= s.center_xy[1] <= y1 for s in screws)
        whole += (x1 - x0) * (y1 - y0) >= 0.99 * 691 * 493
    # measured on 204 drives (seeds 70000-59, 72806-29, 76000-59, 78000-59): 11 of 805 screws
    # outside the region, 29 drives whole-photo; the largest blob alone lost 12 of 71 on 72806-29
    assert kept >= 0.85 * total, (base, kept, total)
    assert whole <= 9, (base, whole)


def test_circle_iou_and_merge():
    a = Candidates(np.array([[10.0, 10.0], [100.0, 100.0]]), np.array([5.0, 8.0]), np.ones(2),
                   np.array(["hough", "hough"], dtype=object))
    b = Candidates(np.array([[10.5, 10.0], [50.0, 50.0]]), np.array([5.0, 6.0]), np.ones(2) * 0.5,
                   np.array(["heatmap", "heatmap"], dtype=object))
    iou = circle_iou(a.center_xy, a.radius, a.center_xy, a.radius)
    assert np.allclose(np.diag(iou), 1.0) and iou[0, 1] == 0.0
    m = merge_candidates(a, b)
    assert len(m) == 3 and list(m.source) == ["hough", "hough", "heatmap"]
    assert len(a[a.radius > 6]) == 1 and a.xyxy.shape == (2, 4)


@pytest.mark.parametrize("mm_per_px", [0.19, 0.11, 0.05])
def test_fixed_scale_crops_show_a_head_at_its_size_in_mm(mm_per_px):
    """A 2 mm radius disc fills the same share of a 6.4 mm window at any image scale."""
    rng = np.random.default_rng()
    H = W = int(40 / mm_per_px)
    cx, cy = rng.uniform(0.4, 0.6, 2) * W
    r = 2.0 / mm_per_px
    yy, xx = np.mgrid[:H, :W]  # pixel j covers [j - .5, j + .5]: a disc with linear edge coverage
    img = (40 + 180 * np.clip(r - np.hypot(xx - cx, yy - cy) + 0.5, 0, 1)).round().astype(np.uint8)
    crop = crop_fixed_scale(np.repeat(img[..., None], 3, axis=2), np.array([[cx, cy]]), mm_per_px,
                            window_mm=6.4, size=64)
    assert crop.shape == (1, 64, 64, 3)
    area = float((crop[0, :, :, 0].astype(float) - 40).clip(0).sum() / 180)  # disc pixels, edges fractional
    expect = np.pi * (2.0 / 0.1) ** 2  # 0.1 mm per crop pixel
    assert abs(area - expect) / expect < 0.04
    ys, xs = np.nonzero(crop[0, :, :, 0] > 130)
    assert abs(xs.mean() - 31.5) < 0.6 and abs(ys.mean() - 31.5) < 0.6
    with pytest.raises(ValueError, match="scale"):
        crop_fixed_scale(img, np.array([[cx, cy]]), None, window_mm=6.4, size=64)


@pytest.mark.parametrize("sensor", ["rgbd", "thesis"])
def test_the_scale_comes_from_the_rig(sensor):
    """Without the renderer's metadata the image scale is read from the calibration (both rigs)."""
    from reclaim.screws.detector import rig_mm_per_px
    from reclaim.synth import render_scene

    obs, truth = render_scene(np.random.default_rng(), "hdd", size=(691, 493), sensor=sensor, cloud=False)
    look = next(o for o in (obs if isinstance(obs, list) else [obs]) if o.rgb is not None)
    assert not (look.meta or {}).get("mm_per_px_table")
    assert rig_mm_per_px(look) == pytest.approx(truth.metadata["mm_per_px_table"], rel=1e-3)


def test_fixed_scale_crops_take_one_scale_per_centre():
    """A scale per centre crops each window at its own scale; one scale for all gives the same crops."""
    rng = np.random.default_rng()
    img = rng.integers(0, 255, (300, 400, 3), dtype=np.uint8)
    xy = np.array([[120.0, 150.0], [260.0, 140.0]])
    one = crop_fixed_scale(img, xy, 0.1, window_mm=6.4, size=32)
    both = crop_fixed_scale(img, xy, np.array([0.1, 0.1]), window_mm=6.4, size=32)
    assert np.array_equal(one, both)
    mixed = crop_fixed_scale(img, xy, np.array([0.1, 0.05]), window_mm=6.4, size=32)
    assert np.array_equal(mixed[0], one[0]) and not np.array_equal(mixed[1], one[1])
    with pytest.raises(ValueError, match="scale"):
        crop_fixed_scale(img, xy, np.array([0.1, np.nan]), window_mm=6.4, size=32)
    with pytest.raises(ValueError, match="scale"):
        crop_fixed_scale(img, xy, np.array([0.1, 0.1, 0.1]), window_mm=6.4, size=32)


@pytest.mark.parametrize("sensor", ["rgbd", "thesis"])
def test_head_scales_come_from_each_heads_depth(sensor):
    """Each head's scale, from the noisy depth map (RGB-D) or the stereo cloud (thesis rig), is within
    1 % of the render's (its radius in mm over its radius in px), while the table-plane scale is off
    by the head's height (lid screws stand ~3 cm up)."""
    from reclaim.screws.detector import head_scales
    from reclaim.synth import render_scene

    rng = np.random.default_rng()
    got, true, table, drives = [], [], [], 0
    while drives < 4:  # four drives with screws, pooled: one drive's 2-3 heads are too few for a share
        looks, truth = render_scene(rng, "hdd", size=(691, 493), sensor=sensor, stage="lid_on")
        looks = looks if isinstance(looks, list) else [looks]
        img = next(o for o in looks if o.rgb is not None)
        cloud = next((o for o in looks if o.cloud is not None), None) if sensor == "thesis" else None
        if sensor == "thesis":
            img = dataclasses.replace(img, depth=None)  # the scale from the cloud alone
        ts = [s for s in truth.screws if s.label == "screw"]
        if not ts:
            continue
        drives += 1
        xy = np.array([s.center_xy for s in ts])
        r = np.array([s.radius_px for s in ts])
        got.append(head_scales(img, xy, r, cloud_obs=cloud))
        true.append([s.radius_mm / s.radius_px for s in ts])
        table.append(np.full(len(ts), truth.metadata["mm_per_px_table"]))
    got, true, table = np.concatenate(got), np.concatenate(true), np.concatenate(table)
    # a head whose depth is not seen (a dropout of the stereo cloud on the steel lid) gets NaN, and the
    # detector falls back to the rig's scale for it: 3 of 318 heads on 60 drives (88000-59), at most two
    # on one drive
    ok = np.isfinite(got)
    assert ok.mean() >= 0.8 if sensor == "thesis" else ok.all()
    assert np.abs(np.log(got[ok] / true[ok])).max() < 0.01
    assert np.abs(np.log(table / true)).mean() > 0.008  # 1.3-5.3 % in 80 closed drives (2.5" heads are low)
    # no depth and no cloud: nothing known
    bare = type(img)(rgb=img.rgb, rig=img.rig)
    assert np.isnan(head_scales(bare, xy, r)).all()


def test_head_scale_without_depth_is_the_rigs_on_a_plane_above_the_table():
    """Without depth every head gets the rig's scale ``head_height_mm`` above the table: the table's
    scale shrunk by the camera's distance ratio; with depth each head its own; no rig: NaN."""
    from reclaim.screws.detector import head_scale_fn, head_scales, rig_mm_per_px
    from reclaim.synth import render_scene

    obs, truth = render_scene(np.random.default_rng(), "hdd", size=(691, 493), cloud=False)
    xy, r = np.array([[300.0, 200.0], [400.0, 250.0]]), np.array([8.0, 9.0])
    H = truth.metadata["camera_height_m"]
    bare = dataclasses.replace(obs, depth=None)
    got = head_scale_fn(bare, head_height_mm=25.0)(xy, r)
    assert got == pytest.approx(np.full(2, rig_mm_per_px(bare) * (H - 0.025) / H), rel=2e-3)
    # with depth: each head its own scale; a head in a hole of the depth map (NaN) falls back to the rig's
    own, with_depth = head_scales(obs, xy, r), head_scale_fn(obs, head_height_mm=25.0)(xy, r)
    assert with_depth == pytest.approx(np.where(np.isfinite(own), own, got))
    assert head_scale_fn(obs, head_height_mm=25.0, use_depth=False)(xy, r) == pytest.approx(got)
    assert np.isnan(head_scale_fn(dataclasses.replace(bare, rig=None))(xy, r)).all()


@pytest.mark.parametrize("sensor", ["rgbd", "thesis"])
def test_head_relief_tells_empty_holes_from_heads(sensor):
    """On open drives whose clamp and magnet screws were taken out, the empty holes go down into the
    depth map (RGB-D, 1382 x 986) and the heads do not; the stereo cloud (thesis rig) reads no more heads
    as holes."""
    from reclaim.config import ScrewConfig
    from reclaim.screws.detector import head_relief
    from reclaim.synth.hdd import Edit
    from reclaim.synth.render import render

    rng = np.random.default_rng()
    screws, holes = [], []
    for _ in range(30):
        if len(screws) >= 12 and len(holes) >= 12:
            break
        r = render(rng, "hdd", size=(1382, 986) if sensor == "rgbd" else (691, 493), stage="lid_off", sensor=sensor,
                   cloud=sensor == "thesis", edit=Edit(unscrew=frozenset({"platters_clamp", "magnet"})))
        img, cloud = r.observation, None
        if sensor == "thesis":  # the image look without depth, and the stereo camera's cloud look
            img, cloud = dataclasses.replace(img, depth=None), r.stereo
        for kind, want in (("screw", screws), ("hole_", holes)):
            ts = [s for s in r.truth.screws if (s.label == "screw" if kind == "screw" else s.id.startswith(kind))]
            if ts:
                want.extend(head_relief(img, np.array([s.center_xy for s in ts]), np.array([s.radius_px for s in ts]),
                                        cloud_obs=cloud))
    screws, holes = np.array(screws), np.array(holes)
    deep = ScrewConfig().hole_depth_mm
    assert len(screws) >= 12 and len(holes) >= 12
    assert (screws[np.isfinite(screws)] < -deep).mean() <= 0.03
    if sensor == "rgbd":
        # the sensor sees too little into some holes (dropouts): unknown, the hole stays a candidate
        assert np.isfinite(holes).mean() >= 0.4 and (holes[np.isfinite(holes)] < -deep).mean() >= 0.7
