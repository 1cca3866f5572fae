import numpy as np

from reclaim.viz import draw_overlay, label_color
from tests.relations.test_predicates import drive_scene


def test_overlay_draws_every_entity():
    scene, _, outlines = drive_scene(2)
    rgb = np.full((*scene.image_size, 3), 90, np.uint8)
    out = draw_overlay(rgb, scene, gap_outlines_px=outlines, max_side=None)
    assert out.shape[0] == rgb.shape[0] and out.shape[1] > rgb.shape[1] and out.dtype == np.uint8
    out = out[:, : rgb.shape[1]]
    assert draw_overlay(rgb, scene, legend=False, max_side=None).shape == rgb.shape
    # each screw ring is drawn in the screw colour
    col = np.array(label_color("screw"))
    for s in scene.screws:
        x, y = np.round(s.center_xy).astype(int)
        r = int(round(s.radius_px))
        ring = out[y - r - 2:y + r + 3, x - r - 2:x + r + 3].reshape(-1, 3)
        assert (np.abs(ring.astype(int) - col).sum(axis=1) < 60).any()
    # the platter is tinted with its colour
    plat = scene.components["platter_0"].mask
    mean = out[plat].mean(axis=0)
    assert mean[2] > mean[0]  # blue-ish
    assert not np.array_equal(out, rgb)


def test_overlay_downscales_big_images():
    scene, _, _ = drive_scene(2)
    rgb = np.zeros((*scene.image_size, 3), np.uint8)
    out = draw_overlay(rgb, scene, max_side=400, legend=False)
    assert max(out.shape[:2]) == 400
