"""Graphics cards: determinism, stages, masks against depth, screws on their parts, labels, writer."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.components.taxonomy import GPU_CLASSES
from reclaim.errors import InputError
from reclaim.io import read_coco
from reclaim.synth.gpu import GPU_FORMS, GPU_STAGES
from reclaim.synth.hdd import HDD_CLASSES
from reclaim.synth.render import FAMILIES, STAGES, render, render_scene
from reclaim.synth.screwheads import HEAD_TYPE_NAMES
from reclaim.synth.writer import CATEGORIES, SampleWriter
from tests.helpers import fastened_pairs

from .test_render import _check_view

SIZE = (460, 330)


def _render(seed, **kw):
    kw.setdefault("size", SIZE)
    kw.setdefault("cloud", False)
    return render(np.random.default_rng(seed), "gpu", **kw)


def test_registered():
    assert "gpu" in FAMILIES and STAGES["gpu"] == GPU_STAGES
    # the graphics-card classes come after the drive classes and head types: old ids unchanged
    assert set(GPU_CLASSES) <= set(CATEGORIES)
    assert CATEGORIES[:len(HDD_CLASSES) + len(HEAD_TYPE_NAMES) + 1] == HDD_CLASSES + HEAD_TYPE_NAMES + ("artefact",)
    assert len(set(CATEGORIES)) == len(CATEGORIES)


def test_same_seed_same_bytes():
    a = render_scene(np.random.default_rng(11), "gpu", size=SIZE, stage="shroud_on")
    b = render_scene(np.random.default_rng(11), "gpu", size=SIZE, stage="shroud_on")
    assert a[0].rgb.tobytes() == b[0].rgb.tobytes()
    assert a[0].depth.tobytes() == b[0].depth.tobytes()
    assert a[0].cloud.tobytes() == b[0].cloud.tobytes()
    assert a[1].to_json() == b[1].to_json()
    c = render_scene(np.random.default_rng(12), "gpu", size=SIZE, stage="shroud_on")
    assert c[0].rgb.tobytes() != a[0].rgb.tobytes()


@pytest.mark.parametrize("seed,stage,ff", [(1, "shroud_on", "3fan"), (2, "shroud_on", "blower"),
                                           (3, "cooler_off", "2fan"), (4, "pcb_back", "1fan"),
                                           (5, "pcb_back", "3fan")])
def test_stage_renders_with_masks_that_agree_with_depth(seed, stage, ff):
    r = _render(seed, stage=stage, form_factor=ff, sensor_noise=False)
    assert r.truth.metadata["family"] == "gpu" and r.truth.metadata["stage"] == stage
    assert r.build.form_factor == ff
    off = _check_view(r)
    ref = r.canvas.owner
    depth, zc = r.observation.depth, r.canvas.proj.camera_z_m
    assert np.allclose(depth, zc - r.canvas.height, atol=1e-6)
    seen = np.zeros(depth.shape, bool)
    for c in r.truth.components:
        assert np.array_equal(c.mask, np.isin(ref, r.groups[c.id])), c.id
        assert not (seen & c.mask).any()
        seen |= c.mask
        if len(r.groups[c.id]) == 1:  # the depth under a single-layer part is its own surface (off its walls)
            lay = r.canvas.layers[r.groups[c.id][0]]
            ys, xs = np.nonzero(c.mask & off)
            assert np.allclose(depth[ys, xs], zc - lay.height[ys - lay.y0, xs - lay.x0], atol=1e-6)
    labels = {c.label for c in r.truth.components}
    assert labels <= set(GPU_CLASSES)
    assert "pcb" in labels or stage == "shroud_on"
    if stage == "shroud_on":
        assert {"bay", "fan"} <= labels
    elif stage == "cooler_off":
        assert {"socket", "memory_chip"} <= labels and "fan" not in labels and "bay" not in labels
    else:
        assert "fan" not in labels and "socket" not in labels
    assert any(s.label == "screw" for s in r.truth.screws)


@pytest.mark.parametrize("seed,stage", [(31, "shroud_on"), (32, "cooler_off"), (33, "pcb_back"), (34, "pcb_back")])
def test_every_screw_lies_on_the_part_it_fastens(seed, stage):
    r = _render(seed, stage=stage, sensor_noise=False)
    pairs = fastened_pairs(r.truth)
    assert pairs, "the scene has fastened screws"
    zc = r.canvas.proj.camera_z_m
    for s, part, ring in pairs:
        assert part.mask[ring].mean() > 0.5, (s.id, part.id)
        # the head stands on the part: above the part's surface around it
        around = zc - r.clean_depth[ring & part.mask]
        assert s.world_xyz[2] >= float(np.median(around)) - 1e-3
        assert s.head_type in HEAD_TYPE_NAMES
    for s in r.truth.screws:
        if s.label == "screw":
            assert s.head_type in HEAD_TYPE_NAMES and s.bit
        else:
            assert s.head_type is None and s.id in r.truth.metadata["artefact_kinds"]


def test_bad_gpu_arguments():
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="stage"):
        render_scene(rng, "gpu", size=SIZE, stage="lid_off")
    with pytest.raises(InputError, match="form_factor"):
        render_scene(rng, "gpu", size=SIZE, form_factor="4fan")
    with pytest.raises(InputError, match="edit"):
        from reclaim.synth.hdd import Edit

        render(rng, "gpu", size=SIZE, edit=Edit(remove=frozenset({"lid"})))
    assert "1fan" in GPU_FORMS


def test_writer_round_trips_a_gpu_scene(tmp_path):
    obs, truth = render_scene(np.random.default_rng(7), "gpu", size=SIZE, stage="cooler_off", cloud=False)
    with SampleWriter(tmp_path, formats={"images", "truth", "coco", "via", "masks"}) as w:
        name = w.write(obs, truth)
    assert name.startswith("gpu_")
    coco = read_coco(tmp_path / "annotations" / "coco.json")
    sc = coco.scenes[f"images/{name}.jpg"]
    assert sorted(c.id for c in sc.components) == sorted(c.id for c in truth.components)
    for c in truth.components:
        assert sc.components[c.id].label == c.label
        assert np.array_equal(sc.components[c.id].mask, c.mask)
    assert sorted((s.id, s.head_type) for s in sc.screws) == sorted((s.id, s.head_type) for s in truth.screws)


def test_local_window_draws_the_pixels_of_local_mask():
    """The windowed rasteriser behind the small parts (SMD passives) gives local_mask's pixels."""
    from reclaim.synth.hdd import _Builder
    from reclaim.synth.scene2d import rect_mm

    r = _render(23, size=(1382, 986))
    rng = np.random.default_rng(5)
    L, Wd = 250.0, 110.0  # the device frame's extent only places its origin
    b = _Builder(r.canvas, rng, L, Wd)
    lay = max(r.canvas.layers, key=lambda la: la.height.size)  # the largest patch (board or shroud)
    hits = misses = 0
    for _ in range(200):
        x, y = rng.uniform(-20, L + 20), rng.uniform(-20, Wd + 20)
        w, h = rng.uniform(0.3, 3.0), rng.uniform(0.3, 3.0)
        poly = [rect_mm(x, y, x + w, y + h)]
        full = b.local_mask(lay, poly, 2.0)
        win = b.local_window(lay, poly, 2.0)
        if win is None:
            assert not full.any()
            misses += 1
            continue
        sl, m = win
        got = np.zeros_like(full)
        got[sl] = m
        assert np.array_equal(got, full)
        side = (w + h) * r.canvas.proj.px_per_mm(0.002) + 4  # a turned rectangle's bounds
        assert max(m.shape) <= side < 0.2 * min(lay.height.shape)  # a window, not the patch
        # a second polygon drawn in the same window
        cap = b.local_window(lay, [rect_mm(x, y, x + 0.3, y + h)], 2.0, within=sl)[1]
        assert np.array_equal(b.local_mask(lay, [rect_mm(x, y, x + 0.3, y + h)], 2.0)[sl], cap)
        hits += int(m.any())
    assert hits > 50


def test_disc_and_windowed_device_xy_match_the_whole_patch():
    """``disc`` is ``local_rho < r`` cut to the disc's window; ``_device_xy`` gives the same numbers in a window."""
    from reclaim.synth.gpu import _device_xy
    from reclaim.synth.hdd import _Builder

    r = _render(29, size=(1382, 986))
    rng = np.random.default_rng(6)
    L, Wd = 250.0, 110.0
    b = _Builder(r.canvas, rng, L, Wd)
    lay = max(r.canvas.layers, key=lambda la: la.height.size)
    xs, ys = _device_xy(b, lay, 2.0)
    inside = 0
    for _ in range(60):
        c = (float(rng.uniform(-10, L + 10)), float(rng.uniform(-10, Wd + 10)))
        rad = float(rng.uniform(0.3, 8.0))
        full = b.local_rho(lay, c, 2.0) < rad
        d = b.disc(lay, c, rad, 2.0)
        if d is None:
            assert not full.any()
            continue
        win, m = d
        got = np.zeros_like(full)
        got[win] = m
        assert np.array_equal(got, full)
        inside += int(m.any())
        wx, wy = _device_xy(b, lay, 2.0, window=win)
        assert np.array_equal(wx, xs[win]) and np.array_equal(wy, ys[win])
    assert inside > 20


def test_copy_where_is_numpys_masked_copy():
    from reclaim.synth.scene2d import copy_where

    rng = np.random.default_rng(3)
    for shape, dtype in (((40, 50, 3), np.float32), ((40, 50), np.float32), ((40, 50), np.uint8),
                         ((40, 50), np.float64), ((40, 50), np.int32)):
        big = (rng.random((60, 70) + shape[2:]) * 100).astype(dtype)
        src = (rng.random(shape) * 100).astype(dtype)
        win = rng.random(shape[:2]) < 0.4
        want = big.copy()
        np.copyto(want[10:50, 5:55], src, where=win if src.ndim == 2 else win[..., None])
        copy_where(big[10:50, 5:55], src, win)  # into a view of a larger array, in place
        assert np.array_equal(big, want), (shape, dtype)
