import re

import numpy as np
import pytest

from reclaim.config import LcdConfig
from reclaim.lcd import CORNERS, plan, simulate_scan


@pytest.mark.parametrize("corner", CORNERS)
def test_path_is_an_anticlockwise_rectangle_on_the_frame(corner):
    cfg = LcdConfig(safety_margin_mm=4.0, tool_radius_mm=2.5, cut_depth_extra_mm=1.5)
    tv = simulate_scan(np.random.default_rng(21), frame_widths=25.0, recess_mm=7.0, sound_speed_error=0.0)
    res = plan(*tv.scans[corner], config=cfg)
    assert res.ok
    p, g = res.path, res.geometry
    r = p.rectangle_xy_mm
    assert r.shape == (5, 2) and np.array_equal(r[0], r[-1])
    assert p.signed_area_mm2 > 0  # anticlockwise
    off = 4.0 + 2.5
    ix0, iy0, ix1, iy1 = g.inner_xyxy_mm
    np.testing.assert_allclose([r[:, 0].min(), r[:, 1].min(), r[:, 0].max(), r[:, 1].max()],
                               [ix0 - off, iy0 - off, ix1 + off, iy1 + off])
    # the cut (tool centre +- radius) stays on the frame, off the true screen by the margin
    t_in, t_out = tv.truth["inner_xyxy_mm"], tv.truth["outer_xyxy_mm"]
    assert r[:, 0].min() + 2.5 <= t_in[0] - 4.0 + 1.0 and r[:, 0].min() - 2.5 >= t_out[0]
    assert r[:, 1].max() - 2.5 >= t_in[3] + 4.0 - 1.0 and r[:, 1].max() + 2.5 <= t_out[3]
    # the start point is the rectangle's corner at the start corner
    sx = r[:, 0].max() if corner == "top-right" else r[:, 0].min()
    sy = r[:, 1].max() if corner == "top-right" else r[:, 1].min()
    assert p.start_xy_mm == (sx, sy)
    assert p.cut_depth_mm == pytest.approx(7.0 + 1.5, abs=0.5)
    assert p.z_cut_mm == pytest.approx(tv.truth["screen_z_mm"] - 1.5, abs=0.5)
    # it returns to where the head started the scan
    s2 = tv.scans[corner][1]
    assert p.initial_xy_mm == (s2.x_mm[0], s2.y_mm[0])


def test_gcode_program():
    tv = simulate_scan(np.random.default_rng(22))
    res = plan(*tv.scans["top-right"])
    text = res.gcode()
    lines = text.splitlines()
    assert lines[0] == lines[-1] == "%"
    assert "PROPOSAL" in lines[1] and "NOT SENT" in lines[1]
    body = [ln.split("(")[0].strip() for ln in lines]
    i21, i90 = body.index("G21"), body.index("G90")
    i_m0 = next(i for i, b in enumerate(body) if b == "M0")
    i_m3 = next(i for i, b in enumerate(body) if b.startswith("M3"))
    i_m5 = body.index("M5")
    g1 = [i for i, b in enumerate(body) if b.startswith("G1 ")]
    assert i21 < i90 < i_m0 < i_m3 < g1[0] and g1[-1] < i_m5
    assert len(g1) == 5 and all("F" in body[i] for i in g1)  # plunge + 4 sides, each with feed
    # the G1 corners are the path's
    xy = [tuple(float(v) for v in re.findall(r"[XY](-?[\d.]+)", body[i])) for i in g1[1:]]
    np.testing.assert_allclose(xy, res.path.rectangle_xy_mm[1:], atol=1e-3)
    # measured geometry in the comments
    assert f"W = {res.geometry.width_mm:.2f}" in text
    # returns to the initial position at the end
    last_g0 = [b for b in body if b.startswith("G0 X")][-1]
    assert f"X{res.path.initial_xy_mm[0]:.3f}".rstrip("0") in last_g0
    # no unbalanced parentheses (comments must not nest)
    for ln in lines:
        assert ln.count("(") == ln.count(")") <= 1


def test_no_pause_when_disabled():
    tv = simulate_scan(np.random.default_rng(23))
    text = plan(*tv.scans["top-right"], config=LcdConfig(confirm_pause=False)).gcode()
    assert "\nM0" not in text


def test_plot_scan_returns_a_figure_and_writes(tmp_path):
    from reclaim.lcd import plot_scan

    tv = simulate_scan(np.random.default_rng(24), damaged=("top-right",))
    res = plan(*tv.scans["top-right"])  # refused: plots what there is
    fig = plot_scan(res, out=tmp_path / "x.png")
    assert len(fig.axes) >= 5 and (tmp_path / "x.png").stat().st_size > 10_000
