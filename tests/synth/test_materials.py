"""Shading and camera: what a lamp, a mirror and a tall edge look like."""

from __future__ import annotations

import math

import numpy as np

from reclaim.synth.materials import Lighting, camera_effects, room_environment, shade

PPM = 6.0  # px per mm of a 1382 x 986 drive render


def _flat(h: int = 300, w: int = 420, z_m: float = 0.005) -> np.ndarray:
    return np.full((h, w), z_m, np.float32)


def _shade(height, *, albedo=0.6, gloss=0.0, mirror=0.0, light=None, seed=0):
    h, w = height.shape
    env = room_environment(np.random.default_rng(seed))
    light = light or Lighting(elevation_rad=math.radians(88.0), intensity=0.8, spot_radius=50.0)
    return shade(height, np.full((h, w, 3), albedo, np.float32), np.full((h, w), gloss, np.float32),
                 np.full((h, w), mirror, np.float32), light=light, env=env, px_per_mm=PPM)


def test_a_mirror_under_a_lamp_straight_above_shows_the_room_not_a_white_sheet():
    rad = _shade(_flat(), gloss=0.9, mirror=0.92)
    lum = rad.mean(axis=2)
    # the room's reflection varies over the mirror (lamps, walls) and stays below white
    assert np.percentile(lum, 50) < 0.8
    assert lum.std() > 0.03
    # a matte plate under the same lamp is the uniform one
    matte = _shade(_flat(), gloss=0.0, mirror=0.0).mean(axis=2)
    assert matte[20:-20, 20:-20].std() < 0.02


def test_a_glossy_plate_shows_the_lamp_where_its_reflection_is():
    rad = _shade(_flat(), gloss=0.9, mirror=0.0).mean(axis=2)
    h, w = rad.shape
    centre = rad[h // 2 - 10: h // 2 + 10, w // 2 - 10: w // 2 + 10].mean()
    corner = rad[:20, :20].mean()
    # the lamp straight above is mirrored at the centre of the picture; the view tilts at the corners
    assert centre > corner + 0.15


def test_a_tall_edge_is_a_thin_line_not_a_dark_band():
    height = _flat(z_m=0.005)
    height[100:200, 150:300] = 0.025  # a 20 mm tall part
    rad = _shade(height, light=Lighting(elevation_rad=math.radians(60.0), azimuth_rad=0.0, intensity=0.8,
                                         spot_radius=50.0)).mean(axis=2)
    top = rad[150, 225]
    # the part's top is flat up to within 2 px of its edge, on every side
    for row, col in [(150, 152), (150, 297), (102, 225), (197, 225)]:
        assert abs(rad[row, col] - top) < 0.05 * top, (row, col)


def test_automatic_exposure_keeps_the_highlights():
    rng = np.random.default_rng(3)
    light = Lighting()
    blown = np.full((200, 300, 3), 1.5, np.float32)
    blown[:, :100] = 0.3
    img = camera_effects(rng, blown.copy(), light=light, noise=0.0, blur_px=0.0, vignette=0.0, jpeg_quality=None)
    assert (img.max(axis=2) >= 250).mean() < 0.03
    assert img[:, 150:].mean() > img[:, :100].mean() + 60  # still the brighter part
    # a normal exposure is left alone: the same picture as with the gain alone
    normal = np.full((200, 300, 3), 0.5, np.float32)
    a = camera_effects(rng, normal.copy(), light=light, noise=0.0, blur_px=0.0, vignette=0.0, jpeg_quality=None)
    assert abs(float(a.mean()) - 0.5 * 255) < 2


def test_a_cavitys_floor_is_darker_near_its_walls_than_in_the_open():
    """The wider ambient occlusion: a floor 20 mm down in a 60 mm wide well is darker next to
    its wall than at the well's centre and than the same floor with no walls."""
    height = _flat(z_m=0.005)
    height[:, :] = 0.025
    height[60:240, 30:390] = 0.005  # a well, 180 x 360 px = 30 x 60 mm
    light = Lighting(elevation_rad=math.radians(88.0), intensity=0.8, spot_radius=50.0, shadow_strength=0.0)
    rad = _shade(height, light=light).mean(axis=2)
    open_floor = _shade(_flat(), light=light).mean(axis=2)
    near_wall, centre = rad[150, 36], rad[150, 210]
    assert near_wall < 0.85 * centre
    assert near_wall < 0.85 * open_floor[150, 36]


def test_side_rng_draws_nothing_from_its_parent_and_follows_its_state():
    from reclaim.synth.materials import side_rng

    a, b = np.random.default_rng(5), np.random.default_rng(5)
    x = side_rng(a, 1).random(4)
    assert np.array_equal(a.random(3), b.random(3))  # the parent's stream is untouched
    assert np.array_equal(x, side_rng(np.random.default_rng(5), 1).random(4))
    assert not np.array_equal(x, side_rng(np.random.default_rng(5), 2).random(4))
    assert not np.array_equal(x, side_rng(a, 1).random(4))  # another state, another stream


def test_wear_marks_a_part_lightly_and_the_same_way_for_the_same_seed():
    from reclaim.synth.materials import material_patch, wear

    def worn(seed, amount=1.0):
        albedo, gloss, mirror = material_patch(np.random.default_rng(0), "milled_aluminium", 300, 400, px_per_mm=PPM)
        before = albedo.copy(), gloss.copy(), mirror.copy()
        wear(np.random.default_rng(seed), albedo, gloss, mirror, name="milled_aluminium", px_per_mm=PPM,
             amount=amount)
        return before, (albedo, gloss, mirror)

    (a0, g0, m0), (albedo, gloss, mirror) = worn(1)
    changed = np.abs(albedo - a0).max(axis=2) > 0.01
    assert 0.01 < changed.mean() < 0.6  # scratches, dust and smudges, not a repaint
    assert np.abs(albedo - a0).mean() < 0.02
    assert (gloss <= g0).all() and (mirror <= m0).all()  # marks only take shine away
    assert (gloss < g0).any() and (mirror < m0).any()
    assert np.array_equal(albedo, worn(1)[1][0])
    assert not np.array_equal(albedo, worn(2)[1][0])
    before, after = worn(1, amount=0.0)
    assert all(np.array_equal(x, y) for x, y in zip(before, after, strict=True))


def test_flycut_marks_are_arcs_of_the_cutter_not_straight_bands():
    """Along a line across the feed, the pass boundaries of a fly-cut face bend: each band's
    edge is an arc of the cutter's circle, so it meets different rows at different columns."""
    from reclaim.synth.materials import flycut

    t = flycut(np.random.default_rng(3), 400, 600, px_per_mm=PPM, angle_rad=0.0)
    assert abs(float(t.mean())) < 0.2
    jumps = np.abs(np.diff(t, axis=1)) > 0.8  # the edges between passes
    cols = [np.nonzero(jumps[r])[0] for r in (150, 200, 250)]
    assert all(len(c) for c in cols)
    assert not (np.array_equal(cols[0], cols[1]) and np.array_equal(cols[1], cols[2]))


def test_deposits_lie_along_the_walls_and_the_rim_edge_only():
    """Residue on the floor within 8 mm of the walls, rubber on the rim within 1.8 mm of the cavity,
    nothing elsewhere, colour only; the same seed gives the same bytes."""
    from reclaim.synth.materials import deposits

    ppm = 6.0  # px per mm
    h, w = 600, 900
    inside = np.zeros((h, w), bool)
    inside[60:540, 60:840] = True  # a box-shaped cavity, 80 x 130 mm, a 10 mm rim around it
    base = np.full((h, w, 3), 0.2, np.float32)

    def run(seed: int, **kw) -> np.ndarray:
        alb = base.copy()
        deposits(np.random.default_rng(seed), alb, inside, px_per_mm=ppm, **kw)
        return np.abs(alb - base).max(axis=2)

    res = run(3, residue=1.0)
    yy, xx = np.mgrid[:h, :w]
    d_wall = np.minimum.reduce([yy - 60, 539 - yy, xx - 60, 839 - xx]) / ppm  # mm to a wall, inside
    assert res[inside & (d_wall > 8.5)].max() == 0 and res[~inside].max() == 0
    near = inside & (d_wall < 3)
    assert (res[near] > 0.05).mean() > 0.15  # a good part of the floor along the walls is covered
    corner = inside & (yy < 120) & (xx < 120)
    side = inside & (d_wall < 8) & (yy > 200) & (yy < 400) & (xx < 120)
    assert res[corner].mean() > res[side].mean()  # thickest where two walls meet
    gas = run(4, gasket=1.0)
    d_cav = np.maximum.reduce([60 - yy, yy - 539, 60 - xx, xx - 839]) / ppm  # mm to the cavity, outside
    assert gas[inside].max() == 0 and gas[~inside & (d_cav > 2.5)].max() == 0
    ring = ~inside & (d_cav > 0.6) & (d_cav < 1.0)
    assert 0.2 < (gas[ring] > 0.05).mean() < 0.9  # in pieces along the edge, not all round
    assert np.array_equal(run(3, residue=1.0), res) and not np.array_equal(run(5, residue=1.0), res)
    assert run(3).max() == 0  # nothing asked, nothing drawn
