"""Wire segments on drawn masks of known geometry."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from reclaim.errors import ShapeError
from reclaim.wires.segments import skeleton_graph, smooth_polyline, wire_segments


def _draw(shape, fn):
    img = np.zeros(shape, np.uint8)
    fn(img)
    return img > 0


@pytest.mark.parametrize("width", [5, 8, 11])
def test_straight_band_length_width(width):
    m = np.zeros((120, 400), bool)
    m[60 - width // 2:60 - width // 2 + width, 30:370] = True
    (w,) = wire_segments(m, min_area_px=10)
    assert w.length_px == pytest.approx(340, rel=0.02)
    assert w.width_px == pytest.approx(width, rel=0.06)
    assert len(w.endpoints_xy) == 2
    assert sorted(w.endpoints_xy[:, 0].round()) == pytest.approx([30 + width / 2, 370 - width / 2], abs=3)
    assert len(w.polylines) == 1


@pytest.mark.parametrize("angle", [0, 17, 30, 45, 63])
def test_oblique_line_length(angle):
    a = math.radians(angle)
    L = 300
    p0 = np.array([200 - L / 2 * math.cos(a), 200 - L / 2 * math.sin(a)])
    p1 = np.array([200 + L / 2 * math.cos(a), 200 + L / 2 * math.sin(a)])
    m = _draw((400, 400), lambda im: cv2.line(im, tuple(np.round(p0).astype(int)), tuple(np.round(p1).astype(int)),
                                              255, 7, cv2.LINE_8))
    (w,) = wire_segments(m, min_area_px=10)
    assert w.length_px == pytest.approx(L + 7, rel=0.03)  # cv2.line's caps add about half a width each end


def test_arc_length_and_polyline_order():
    r, t = 150, 9
    m = _draw((400, 400), lambda im: cv2.ellipse(im, (200, 200), (r, r), 0, 200, 340, 255, t))
    (w,) = wire_segments(m, min_area_px=10)
    assert w.length_px == pytest.approx(r * math.radians(140) + t, rel=0.03)
    drawn_width = m.sum() / (r * math.radians(140))  # OpenCV draws thick arcs wider than asked
    assert w.width_px == pytest.approx(drawn_width, rel=0.05)
    (pl,) = w.polylines
    steps = np.linalg.norm(np.diff(pl, axis=0), axis=1)
    assert steps.max() < 2.0  # ordered: consecutive points are neighbours
    assert np.all(np.abs(np.hypot(pl[:, 0] - 200, pl[:, 1] - 200) - r) < 3)


def test_closed_loop():
    m = _draw((400, 400), lambda im: cv2.circle(im, (200, 200), 100, 255, 7))
    (w,) = wire_segments(m, min_area_px=10)
    assert w.length_px == pytest.approx(2 * math.pi * 100, rel=0.02)
    assert len(w.endpoints_xy) == 0
    assert len(w.cut_points_xy) == 1


def test_crossing_ends_and_cut_clearance():
    def draw(im):
        cv2.line(im, (20, 200), (380, 200), 255, 7)
        cv2.line(im, (200, 20), (200, 380), 255, 7)

    m = _draw((400, 400), draw)
    (w,) = wire_segments(m, min_area_px=10, cut_clearance_px=40, max_cut_points=4)
    assert len(w.endpoints_xy) == 4
    assert w.length_px == pytest.approx(720 + 14, rel=0.03)
    assert len(w.cut_points_xy) == 4
    avoid = np.vstack([w.endpoints_xy, [[200, 200]]])
    d = np.linalg.norm(w.cut_points_xy[:, None] - avoid[None], axis=2).min(axis=1)
    assert np.all(d >= 40 - 1e-6)
    # every cut point lies on the wire
    ij = np.round(w.cut_points_xy).astype(int)
    assert m[ij[:, 1], ij[:, 0]].all()


def test_part_edges_keep_cut_points_away():
    m = np.zeros((100, 400), bool)
    m[46:54, 10:390] = True
    edges = np.zeros_like(m)
    edges[:, 195:197] = True  # a part edge across the middle of the wire
    (free,) = wire_segments(m, min_area_px=10, cut_clearance_px=30)
    (w,) = wire_segments(m, min_area_px=10, cut_clearance_px=30, part_edges=edges)
    assert abs(free.cut_points_xy[0, 0] - 195.5) < 20
    assert abs(w.cut_points_xy[0, 0] - 195.5) >= 30


def test_short_wire_gets_no_cut_point_and_small_parts_drop():
    m = np.zeros((200, 200), bool)
    m[100:106, 50:110] = True  # 60 px long, clearance 40 from both ends impossible
    m[10:13, 10:14] = True  # 12 px speck
    ws = wire_segments(m, min_area_px=50, cut_clearance_px=40)
    assert len(ws) == 1
    assert len(ws[0].cut_points_xy) == 0


def test_segments_are_components_longest_first_and_serialise():
    m = np.zeros((200, 400), bool)
    m[20:26, 10:100] = True
    m[120:126, 10:390] = True
    ws = wire_segments(m, min_area_px=10, prob=np.where(m, 0.8, 0.1).astype(np.float32))
    assert ws.ids() == ["wire_0", "wire_1"]
    assert ws[0].length_px > ws[1].length_px
    assert ws[0].score == pytest.approx(0.8)
    assert ws[0].mask.sum() + ws[1].mask.sum() == m.sum()
    d = ws[0].to_dict()
    back = type(ws[0]).from_dict(d)
    assert np.array_equal(back.mask, ws[0].mask)


def test_segments_below_the_score_are_dropped_and_ids_stay_dense():
    m = np.zeros((200, 400), bool)
    m[20:26, 10:300] = True      # a faint segment (mean probability 0.6), the longest
    m[120:126, 10:200] = True    # a confident one
    prob = np.where(m, 0.95, 0.05).astype(np.float32)
    prob[:60] = np.where(m[:60], 0.6, 0.05)
    assert len(wire_segments(m, min_area_px=10, prob=prob)) == 2
    ws = wire_segments(m, min_area_px=10, prob=prob, min_score=0.75)
    assert ws.ids() == ["wire_0"] and ws[0].score == pytest.approx(0.95)
    assert ws[0].mask[120:126, 10:200].all() and not ws[0].mask[20:26].any()
    from reclaim.wires import WireSegmenter

    kept = WireSegmenter.kept_prob(prob, ws)
    assert np.array_equal(kept >= 0.5, ws[0].mask) and kept.max() == pytest.approx(0.95)


def test_empty_and_bad_input():
    assert len(wire_segments(np.zeros((50, 50), bool))) == 0
    with pytest.raises(ShapeError, match="mask"):
        wire_segments(np.zeros((5, 5, 3), bool))
    with pytest.raises(ShapeError, match="prob"):
        wire_segments(np.zeros((5, 5), bool), prob=np.zeros((4, 4)))


def test_skeleton_graph_T_junction():
    sk = np.zeros((50, 50), bool)
    sk[25, 5:45] = True
    sk[5:25, 25] = True
    g = skeleton_graph(sk)
    assert len(g.ends) == 3
    assert len(g.junctions) == 1
    covered = np.zeros_like(sk)
    for c in g.chains:
        covered[c[:, 0], c[:, 1]] = True
    assert covered.sum() >= sk.sum() - 1  # every pixel but the junction's centre lies on a chain
    assert (covered & ~sk).sum() == 0


def test_smooth_polyline_keeps_ends_and_straight_lines():
    xy = np.stack([np.arange(20.0), np.zeros(20)], axis=1)
    sm = smooth_polyline(xy, 7)
    np.testing.assert_allclose(sm, xy)
    zig = xy.copy()
    zig[1::2, 1] = 1.0
    s2 = smooth_polyline(zig, 7)
    assert np.array_equal(s2[0], zig[0]) and np.array_equal(s2[-1], zig[-1])
    assert np.ptp(s2[3:-3, 1]) < 0.3
