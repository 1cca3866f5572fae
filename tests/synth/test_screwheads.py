"""Screw head table and recess geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reclaim.synth.materials import background
from reclaim.synth.scene2d import Canvas, Projector
from reclaim.synth.screwheads import (
    ARTEFACT_KINDS,
    HEAD_TYPE_NAMES,
    HEAD_TYPES,
    artefact_layer,
    recess_sdf,
    screw_layer,
)


def test_twelve_head_types():
    assert HEAD_TYPE_NAMES == ("T6", "T7", "T8", "T9", "Allen2.5", "Allen2.75", "Allen4", "Slotted4",
                               "Slotted6.5", "Slotted10", "PH1", "PH2")
    for ht in HEAD_TYPES.values():
        lo, hi = ht.head_diameter_mm
        assert 0 < lo < hi and ht.recess_mm < hi and ht.bit
    assert len(set(ARTEFACT_KINDS)) == 7


@pytest.mark.parametrize("name", ["Allen2.5", "Allen4"])
def test_hex_recess_is_its_size_across_flats(name):
    ht = HEAD_TYPES[name]
    half = ht.recess_mm / 2
    a = np.array([[0.0, half - 0.01, half + 0.01]], np.float32)
    b = np.zeros_like(a)
    sd = recess_sdf(ht, a, b, head_radius_mm=4.0)
    assert sd[0, 0] > 0 and sd[0, 1] > 0 and sd[0, 2] < 0
    # across corners is 2/sqrt(3) larger
    c = half * 2 / math.sqrt(3)
    t = math.pi / 6
    sd2 = recess_sdf(ht, np.float32([[(c - 0.02) * math.cos(t), (c + 0.02) * math.cos(t)]]),
                     np.float32([[(c - 0.02) * math.sin(t), (c + 0.02) * math.sin(t)]]), head_radius_mm=4.0)
    assert sd2[0, 0] > 0 > sd2[0, 1]


def test_torx_has_six_lobes_of_its_size():
    ht = HEAD_TYPES["T8"]
    th = np.linspace(0, 2 * np.pi, 720, endpoint=False).astype(np.float32)
    r = np.float32(ht.recess_mm / 2 - 0.02)
    inside = recess_sdf(ht, r * np.cos(th)[None], r * np.sin(th)[None], head_radius_mm=3.0)[0] > 0
    # at the outer radius only the six lobe tips are inside
    runs = np.count_nonzero(np.diff(inside.astype(int)) == 1) + int(inside[0] and not inside[-1])
    assert runs == 6
    outside = recess_sdf(ht, np.float32([[ht.recess_mm / 2 + 0.05]]), np.float32([[0.0]]), head_radius_mm=3.0)
    assert outside[0, 0] < 0


def _canvas(W=300, H=200):
    z = 0.5
    proj = Projector(fx=20.0 * 1000 * z, fy=20.0 * 1000 * z, cx=W / 2, cy=H / 2, camera_z_m=z, width=W, height=H)
    a, g, m = background(np.random.default_rng(0), H, W, kind="steel", px_per_mm=20.0)
    return Canvas(proj, a, g, m)


@pytest.mark.parametrize("name", HEAD_TYPE_NAMES)
def test_screw_layer_geometry(name):
    c = _canvas()
    rng = np.random.default_rng(4)
    lay = screw_layer(c, rng, name="screw_0", center_px=(150.3, 100.7), seat_h_m=0.01, head_type=name,
                      style="cheese", angle_rad=0.4)
    ht = HEAD_TYPES[name]
    lo, hi = ht.head_diameter_mm
    assert lo / 2 <= lay.meta["radius_mm"] <= hi / 2
    ppm = c.proj.px_per_mm(lay.meta["top_h_m"])
    area = lay.mask.sum()
    assert area == pytest.approx(math.pi * (lay.meta["radius_mm"] * ppm) ** 2, rel=0.05)
    # the recess is cut below the head top, never below the seat by more than its depth
    h = lay.height[lay.mask]
    assert h.max() <= lay.meta["top_h_m"] + 1e-7
    assert h.min() < lay.meta["top_h_m"] - 0.4e-3
    assert h.min() > 0.01 - 3e-3
    assert lay.meta["bit"] == ht.bit


@pytest.mark.parametrize("kind", ["capacitor", "transistor", "rivet", "bearing_pivot"])
def test_raised_artefacts(kind):
    c = _canvas()
    lay = artefact_layer(c, np.random.default_rng(1), name="a", kind=kind, center_px=(150, 100), seat_h_m=0.002)
    assert lay.mask.any() and float(lay.height[lay.mask].min()) >= 0.002
    assert lay.meta["artefact"] == kind and lay.meta["radius_px"] > 0


def test_unknown_artefact_raises():
    from reclaim.errors import InputError

    with pytest.raises(InputError, match="expected one of"):
        artefact_layer(_canvas(), np.random.default_rng(1), name="a", kind="coin", center_px=(1, 1), seat_h_m=0)


def test_the_screws_of_one_joint_are_one_part():
    """Drives: the screws of one part and head type share their head diameter (and style and finish);
    test boards: each screw draws its own."""
    import collections

    from reclaim.synth import render_scene

    rng = np.random.default_rng()
    sizes = collections.defaultdict(list)
    drive = 0
    while sum(len(v) >= 2 for v in sizes.values()) < 4:  # four joints of two screws or more
        _, truth = render_scene(rng, "hdd", size=(691, 493), stage="lid_off", cloud=False)
        drive += 1
        fastens = {p.args[0]: p.args[1] for p in truth.predicates if p.name == "screw_fastens"}
        for s in truth.screws:
            if s.label == "screw" and s.id in fastens:
                sizes[(drive, fastens[s.id], s.head_type)].append(s.radius_mm)
    assert all(len(set(v)) == 1 for v in sizes.values())
    _, board = render_scene(rng, "board", size=(691, 493), cloud=False)
    by_type = collections.defaultdict(set)
    for s in board.screws:
        if s.label == "screw":
            by_type[s.head_type].add(s.radius_mm)
    assert any(len(v) > 1 for v in by_type.values())
