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
