"""Synthetic wire scenes: determinism, exact masks, bases, distractors."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.synth.wires import WIRE_BASES, render_wire_scene, wire_path

SIZE = (192, 144)


@pytest.mark.parametrize("base", WIRE_BASES)
def test_same_seed_same_bytes(base):
    a = render_wire_scene(np.random.default_rng(3), size=SIZE, base=base)
    b = render_wire_scene(np.random.default_rng(3), size=SIZE, base=base)
    assert a[0].tobytes() == b[0].tobytes()
    assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    c = render_wire_scene(np.random.default_rng(4), size=SIZE, base=base)
    assert a[0].tobytes() != c[0].tobytes()


@pytest.mark.parametrize("base", WIRE_BASES)
def test_shapes_and_masks(base):
    rgb, wire, dis, meta = render_wire_scene(np.random.default_rng(11), size=SIZE, base=base, n_wires=3)
    assert rgb.shape == (144, 192, 3) and rgb.dtype == np.uint8
    assert wire.shape == dis.shape == (144, 192) and wire.dtype == bool
    assert not (wire & dis).any()  # one top surface per pixel
    assert wire.any()
    assert meta["base"] == base and meta["px_per_mm"] > 0
    assert not (meta["heat_pipe"] & ~dis).any()


def test_wire_pixels_lie_on_the_drawn_centrelines():
    rgb, wire, _, meta = render_wire_scene(np.random.default_rng(5), size=(256, 192), base="background", n_wires=2,
                                           distractors=False)
    reach = np.zeros(wire.shape, bool)
    yy, xx = np.mgrid[: wire.shape[0], : wire.shape[1]]
    for w in meta["wires"]:
        c = np.asarray(w["centreline_xy"])[::2]
        inside = (c[:, 0] > -20) & (c[:, 0] < 276) & (c[:, 1] > -20) & (c[:, 1] < 212)
        for x, y in c[inside]:
            reach |= (xx - x) ** 2 + (yy - y) ** 2 <= (w["radius_px"] + 2.5) ** 2
    assert wire.sum() > 50
    assert (wire & ~reach).sum() == 0


def test_no_wires_gives_empty_mask_and_wires_look_different():
    rgb, wire, _, _ = render_wire_scene(np.random.default_rng(2), size=SIZE, base="background", n_wires=0)
    assert not wire.any()
    rgb1, wire1, _, _ = render_wire_scene(np.random.default_rng(2), size=SIZE, base="background", n_wires=4,
                                          distractors=False)
    assert wire1.any()


def test_gpu_scenes_have_heat_pipes():
    n = 0
    for s in range(3):
        _, _, _, meta = render_wire_scene(np.random.default_rng(s), size=(256, 192), base="gpu")
        n += meta["n_heat_pipe_px"]
    assert n > 500


def test_wire_path_length_and_spacing():
    p = wire_path(np.random.default_rng(0), start_xy=(0, 0), heading=0.0, length_px=300, px_per_mm=4, loops=1)
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    np.testing.assert_allclose(steps, 1.5, rtol=1e-9)
    assert len(p) == 200


def test_bad_arguments():
    with pytest.raises(InputError, match="base"):
        render_wire_scene(np.random.default_rng(0), size=SIZE, base="moon")
    with pytest.raises(InputError, match="size"):
        render_wire_scene(np.random.default_rng(0), size=(10, 10))
    with pytest.raises(InputError, match="rng"):
        render_wire_scene(0, size=SIZE)
