import json

import numpy as np
import pytest

from reclaim.config import LcdConfig
from reclaim.errors import InputError
from reclaim.lcd import CORNERS, plan, plan_tv, simulate_scan

from .test_edges import _rand_tv

SEEDS = [11, 22, 33, 44, 55]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("corner", CORNERS)
def test_width_height_frames_within_targets(seed, corner):
    rng = np.random.default_rng(seed)
    tv = _rand_tv(rng)
    res = plan(*tv.scans[corner])
    assert res.ok and res.mode == "automatic" and bool(res)
    g, t = res.geometry, tv.truth
    assert abs(g.width_mm - t["width_mm"]) <= 2.0
    assert abs(g.height_mm - t["height_mm"]) <= 2.0
    for side in ("left", "right", "top", "bottom"):
        assert abs(g.frame_mm[side] - t["frame_mm"][side]) <= 1.5
    np.testing.assert_allclose(g.outer_xyxy_mm, t["outer_xyxy_mm"], atol=1.0)
    np.testing.assert_allclose(g.inner_xyxy_mm, t["inner_xyxy_mm"], atol=1.0)
    assert abs(g.recess_mm - t["recess_mm"]) <= 0.6
    # heights carry the speed-of-sound error: 3 sigma of 0.2 % of ~200 mm
    assert abs(g.screen_z_mm - t["screen_z_mm"]) <= 1.5
    assert g.corner == corner == res.corner
    assert 0 < g.sigmas_mm["width"] < 1.0


@pytest.mark.parametrize("seed", SEEDS)
def test_misplaced_tv_never_gets_a_path(seed):
    rng = np.random.default_rng(seed)
    tv = _rand_tv(rng, offset_mm=rng.uniform(4, 40))
    for corner in CORNERS:
        res = plan(*tv.scans[corner])
        assert not res.ok and res.path is None and res.mode == "refused"
        assert any("not against the fixation edge" in r for r in res.reasons)
    res = plan_tv(tv.scans)
    assert not res.ok and res.path is None


def test_small_offset_within_tolerance_is_accepted():
    tv = simulate_scan(np.random.default_rng(3), offset_mm=0.8)
    assert plan(*tv.scans["top-right"]).ok


@pytest.mark.parametrize("seed", SEEDS)
def test_damaged_default_corner_uses_the_alternative(seed):
    rng = np.random.default_rng(seed)
    tv = _rand_tv(rng, damaged=("top-right",))
    one = plan(*tv.scans["top-right"])
    assert not one.ok and one.mode == "rescan" and one.next_corner == "bottom-left"
    assert one.damaged_corners == ("top-right",) and one.path is None
    assert any("broken" in r for r in one.reasons)
    both = plan_tv(tv.scans)
    assert both.ok and both.corner == "bottom-left" and both.damaged_corners == ("top-right",)
    assert both.path.corner == "bottom-left"
    assert abs(both.geometry.width_mm - tv.truth["width_mm"]) <= 2.0
    # the path starts at the bottom-left corner of the rectangle
    r = both.path.rectangle_xy_mm
    assert tuple(r[0]) == (r[:, 0].min(), r[:, 1].min())


@pytest.mark.parametrize("seed", SEEDS)
def test_doubly_damaged_tv_is_manual_mode(seed):
    rng = np.random.default_rng(seed)
    tv = _rand_tv(rng, damaged=CORNERS)
    res = plan_tv(tv.scans)
    assert not res.ok and res.mode == "manual" and res.path is None
    assert set(res.damaged_corners) == set(CORNERS)
    assert "manual mode" in res.reasons[-1]
    alone = plan(*tv.scans["bottom-left"], damaged=["top-right"])
    assert alone.mode == "manual"


def test_only_the_alternative_corner_damaged_is_fine():
    tv = simulate_scan(np.random.default_rng(8), damaged=("bottom-left",))
    assert plan_tv(tv.scans).corner == "top-right"


def test_operator_declared_damage():
    tv = simulate_scan(np.random.default_rng(9))
    res = plan_tv(tv.scans, damaged=["top-right"])
    assert res.ok and res.corner == "bottom-left"
    res = plan_tv({"top-right": tv.scans["top-right"]}, damaged=["top-right"])
    assert res.mode == "rescan" and res.next_corner == "bottom-left"
    assert plan_tv(tv.scans, damaged=CORNERS).mode == "manual"


@pytest.mark.parametrize(
    ("kw", "cfg", "match"),
    [
        ({"width_mm": 1650, "height_mm": 700}, {}, "mm outside the accepted TV sizes [300, 1500]"),
        ({"width_mm": 700, "height_mm": 210}, {"min_height_mm": 250}, "mm outside the accepted TV sizes [250, 1000]"),
        ({"frame_widths": (14, 30, 20, 20)}, {}, "inconsistent frame widths: left 1"),
        ({"frame_widths": (20, 20, 20, 70)}, {}, "bottom frame 70"),
        ({"frame_widths": 9}, {}, "frame too narrow for the cut"),
    ],
)
def test_geometry_checks_refuse_with_the_reason(kw, cfg, match):
    tv = simulate_scan(np.random.default_rng(4), **kw)
    res = plan(*tv.scans["top-right"], config=LcdConfig(**cfg))
    assert not res.ok and res.mode == "refused" and res.path is None
    assert any(match in r for r in res.reasons), res.reasons
    assert res.geometry is not None  # measured, but refused


def test_scan_without_four_edges_is_refused():
    tv = simulate_scan(np.random.default_rng(12))
    s1, s2 = tv.scans["top-right"]
    # the head stopped over the screen: sensor 2 shows only two edges
    from reclaim.lcd import Scan

    keep = s2.x_mm > tv.truth["inner_xyxy_mm"][0] + 100
    short = Scan(sensor=2, x_mm=s2.x_mm[keep], y_mm=s2.y_mm[keep], distance_mm=s2.distance_mm[keep])
    res = plan(s1, short, corner="top-right")
    assert not res.ok and res.mode == "refused"
    assert "four edges" in res.reasons[0] and "only 2 of the 4" in res.reasons[0]


def test_tilted_tv_is_refused():
    cfg = LcdConfig(level_tolerance_mm=0.5)
    tv = simulate_scan(np.random.default_rng(13), sound_speed_error=0.0)
    s1, s2 = tv.scans["top-right"]
    from reclaim.lcd import Scan

    # sensor 1 sees the TV 3 mm higher than sensor 2 does (it is not lying flat)
    tilted = Scan(sensor=1, x_mm=s1.x_mm, y_mm=s1.y_mm, distance_mm=s1.distance_mm - 3.0 * (s1.distance_mm < 220))
    res = plan(tilted, s2, config=cfg)
    assert not res.ok and any("does not lie flat" in r for r in res.reasons)


def test_result_json_has_no_nan_and_names_the_schema():
    tv = simulate_scan(np.random.default_rng(14))
    res = plan(*tv.scans["top-right"])
    d = json.loads(res.to_json(config=LcdConfig()))
    assert d["schema"] == "reclaim.lcd/1" and d["ok"] is True and d["config"]["tool_radius_mm"] == 3.0
    assert len(d["passes"]["top-right"]["2"]["edges"]) == 4
    refused = plan(*simulate_scan(np.random.default_rng(14), offset_mm=10).scans["top-right"])
    d = json.loads(refused.to_json())
    assert d["ok"] is False and d["path"] is None and d["reasons"]
    with pytest.raises(InputError, match="no milling path"):
        refused.gcode()


def test_sensor_mounting_offsets():
    cfg = LcdConfig(sensor1_offset_mm=(40.0, -25.0), sensor2_offset_mm=(-30.0, 10.0))
    tv = simulate_scan(np.random.default_rng(15), config=cfg)
    res = plan(*tv.scans["top-right"], config=cfg)
    assert res.ok
    np.testing.assert_allclose(res.geometry.outer_xyxy_mm, tv.truth["outer_xyxy_mm"], atol=1.0)
    # without the offsets the TV appears shifted
    wrong = plan(*tv.scans["top-right"])
    assert abs(wrong.geometry.outer_xyxy_mm[0] - tv.truth["outer_xyxy_mm"][0]) > 20


def test_wrong_sensor_order_raises():
    s1, s2 = simulate_scan(np.random.default_rng(16)).scans["top-right"]
    with pytest.raises(InputError, match="expected sensor 1's scan first"):
        plan(s2, s1)
