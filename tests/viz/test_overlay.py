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


def test_part_names_sit_inside_their_parts_and_off_each_other():
    from reclaim.viz.overlay import _label_anchor, _place

    m = np.zeros((100, 200), bool)
    m[10:30, 10:190] = True  # a long bar: its name goes to its middle, not a corner
    m[30:95, 120:190] = True  # and a wide foot, which is deeper inside
    x, y = _label_anchor(m)
    assert m[y, x] and 120 <= x < 190 and 40 <= y < 95
    assert _label_anchor(np.zeros((5, 5), bool)) is None
    placed: list = []
    a = _place(placed, "platter_0 1.00", (100, 50), 0.45, 1, (200, 100))
    b = _place(placed, "spindle_hub_0 0.71", (100, 50), 0.45, 1, (200, 100))
    assert a != b
    (p, q) = placed
    assert not (p[0] < q[2] and q[0] < p[2] and p[1] < q[3] and q[1] < p[3])  # the two boxes do not overlap
    assert all(0 <= r[0] and r[2] <= 200 and 0 <= r[1] and r[3] <= 100 for r in placed)  # inside the picture
