import numpy as np
import pytest

from reclaim.screws.heatmap import STRIDE, heatmap_targets


def test_targets_put_each_centre_in_its_cell_with_the_sub_cell_offset():
    centers = np.array([[10.0, 21.0], [40.3, 7.9]])
    radii = np.array([8.0, 12.0])
    heat, reg, mask = heatmap_targets((64, 64), centers, radii)
    assert heat.shape == (16, 16) and mask.sum() == 2
    for (cx, cy), r in zip(centers, radii, strict=True):
        u, v = (cx + 0.5) / STRIDE - 0.5, (cy + 0.5) / STRIDE - 0.5
        iu, iv = round(u), round(v)
        assert mask[iv, iu] and heat[iv, iu] == 1.0
        # decoding the targets gives the centre back in pixels
        x = (iu + reg[0, iv, iu] + 0.5) * STRIDE - 0.5
        y = (iv + reg[1, iv, iu] + 0.5) * STRIDE - 0.5
        assert (x, y) == pytest.approx((cx, cy), abs=1e-5)
        assert np.exp(reg[2, iv, iu]) == pytest.approx(r)
    assert 0 < heat[4, 4] < 1 and heat.min() >= 0


@pytest.mark.slow
def test_heatmap_training_smoke(tmp_path):
    pytest.importorskip("torch")
    from reclaim.screws.heatmap import HeatmapProposer
    from reclaim.screws.heatmap_train import render_heatmap_scenes, train_heatmap

    scenes = render_heatmap_scenes([5, 6], family="board")
    train_heatmap(scenes, out=tmp_path, epochs=1, steps_per_epoch=2, batch=2, size=128, progress=False)
    hp = HeatmapProposer.load(tmp_path / "model.safetensors", threshold=0.0)
    c = hp.propose(np.zeros((300, 400, 3), np.uint8))
    assert c.center_xy.shape[1] == 2 and (c.radius > 0).all()


def test_boxed_photos_become_training_scenes_at_the_no_scale_width(tmp_path):
    from reclaim.eval.screws import Boxes
    from reclaim.io.images import write_image
    from reclaim.screws.heatmap import WORK_WIDTH
    from reclaim.screws.heatmap_train import box_heatmap_scenes

    img = np.zeros((360, 640, 3), np.uint8)
    write_image(tmp_path / "a.png", img)
    b = Boxes(np.array([[100.0, 50.0, 140.0, 90.0], [300.0, 200.0, 320.0, 230.0]]), np.array(["hex", "phillips"]))
    (rgb, c, r), = box_heatmap_scenes({str(tmp_path / "a.png"): b})
    s = WORK_WIDTH / 640
    assert rgb.shape == (round(360 * s), WORK_WIDTH, 3)
    assert c == pytest.approx(np.array([[120.5, 70.5], [310.5, 215.5]]) * s - 0.5)
    assert r == pytest.approx(np.array([20.0, 12.5]) * s)


@pytest.mark.slow
def test_heatmap_fine_tunes_from_earlier_weights(tmp_path):
    pytest.importorskip("torch")
    from reclaim.nn.weights import load_weights
    from reclaim.screws.heatmap_train import render_heatmap_scenes, train_heatmap

    scenes = render_heatmap_scenes([5], family="board")
    train_heatmap(scenes, out=tmp_path / "a", epochs=1, steps_per_epoch=1, batch=2, size=128, progress=False)
    train_heatmap(scenes, out=tmp_path / "b", epochs=1, steps_per_epoch=1, batch=2, size=128, progress=False, lr=0.0,
                  init=tmp_path / "a" / "model.safetensors", card_extra={"note": "x"})
    a, _ = load_weights(tmp_path / "a" / "model.safetensors")
    b, card = load_weights(tmp_path / "b" / "model.safetensors")
    assert card["note"] == "x" and "then model.safetensors" in card["training"]["initialisation"]
    k = "out.weight"
    assert np.allclose(a[k].numpy(), b[k].numpy(), atol=1e-3)  # lr 0: the earlier weights, unchanged


def test_region_of_interest_gives_the_same_peaks_in_photo_pixels():
    """The heatmap run on the device region finds the screws it finds on the whole photo, in place."""
    pytest.importorskip("torch")
    from reclaim.errors import ModelError
    from reclaim.screws.heatmap import HeatmapProposer
    from reclaim.synth import render_scene

    try:
        hp = HeatmapProposer.load()
    except ModelError:
        pytest.skip("no shipped heatmap")
    base = int(np.random.SeedSequence().entropy % 100_000) + 3_100_000
    for seed in range(base, base + 5):  # a drive with at least 3 confident peaks (1 in 7 has fewer)
        obs, truth = render_scene(np.random.default_rng(seed), size=(1382, 986), cloud=False, stage="lid_off")
        xy = np.array([s.center_xy for s in truth.screws])
        lo, hi = xy.min(axis=0) - 40, xy.max(axis=0) + 40
        roi = (float(max(lo[0], 0)), float(max(lo[1], 0)), float(min(hi[0], 1382)), float(min(hi[1], 986)))
        mpp = float(truth.metadata["mm_per_px_table"])
        full, part = hp.propose(obs.rgb, mm_per_px=mpp), hp.propose(obs.rgb, mm_per_px=mpp, roi_xyxy=roi)
        inside = ((full.center_xy[:, 0] >= roi[0] + 20) & (full.center_xy[:, 0] < roi[2] - 20)
                  & (full.center_xy[:, 1] >= roi[1] + 20) & (full.center_xy[:, 1] < roi[3] - 20))
        # the screws: a peak on an artefact (an empty hole, a printed circle) scoring near the threshold
        # can come and go with the grid's alignment (seed 3173240: 0.55 on the photo, none in its region)
        true = [(s.center_xy, s.radius_px) for s in truth.screws if s.label == "screw"]
        on_screw = np.array([any(np.hypot(*(c - t)) < max(0.5 * r, 3.0) for t, r in true)
                             for c in full.center_xy], bool).reshape(-1)
        a = full.center_xy[inside & on_screw & (full.score > 0.5)]
        if len(a) >= 3:
            break
    assert len(a) >= 3, base
    d = np.linalg.norm(a[:, None] - part.center_xy[None], axis=2).min(axis=1)
    cell = STRIDE / full.meta["work_scale"]  # one heatmap cell in photo pixels: the crop resamples the grid
    assert np.all(d < cell), (seed, d, cell)


@pytest.mark.slow
def test_the_proposer_works_at_the_scale_its_card_names(tmp_path):
    """A heatmap trained at 0.3 mm per pixel records it in its card and looks at a photo of known scale at
    that scale (the map's cells are 4 working pixels), and at the no-scale width without one."""
    pytest.importorskip("torch")
    from reclaim.screws.heatmap import STRIDE, WORK_WIDTH, HeatmapProposer
    from reclaim.screws.heatmap_train import render_heatmap_scenes, train_heatmap

    scenes = render_heatmap_scenes([5], family="board", mm_per_px=0.3)
    train_heatmap(scenes, out=tmp_path, epochs=1, steps_per_epoch=1, batch=2, size=128, progress=False,
                  mm_per_px=0.3)
    hp = HeatmapProposer.load(tmp_path / "model.safetensors")
    assert hp.card["input"]["mm_per_px"] == 0.3 and hp.work_mm_per_px == 0.3
    rgb = np.zeros((400, 600, 3), np.uint8)
    heat, _, s = hp.heat(rgb, mm_per_px=0.15)
    assert s == pytest.approx(0.5) and heat.shape == (-(-200 // STRIDE), -(-300 // STRIDE))
    assert hp.heat(rgb)[2] == pytest.approx(min(1.0, WORK_WIDTH / 600))


def test_padding_inside_the_convolutions_changes_only_the_top_and_left_edges():
    """``static_same_padding`` (what loading does): with one leading row and column every stride-2
    layer sees an odd size, and TF "same" padding becomes the convolution's own. The outputs are
    the even-sized network's, except near the top and left edges (the leading row's reach)."""
    torch = pytest.importorskip("torch")
    import copy

    from reclaim.screws.heatmap import build_heatnet, static_same_padding

    net = build_heatnet(pretrained=True).eval()
    fast = copy.deepcopy(net)
    assert static_same_padding(fast) == 5 and fast.lead == 1 and net.lead == 0
    rng = np.random.default_rng()
    x = torch.from_numpy(rng.normal(0, 0.5, (1, 3, 16 * int(rng.integers(20, 30)), 16 * int(rng.integers(30, 40))))
                         .astype(np.float32))
    with torch.no_grad():
        want = net(x)
        got = fast(torch.nn.functional.pad(x, (1, 0, 1, 0), mode="reflect"))
    assert got.shape == want.shape
    d = (got - want).abs()[0].amax(0).numpy()
    edge = 48  # stride-4 cells: the leading row reaches 30-40 of them (measured); misaligned, all would differ by ~1
    assert d[edge:, edge:].max() < 1e-3
    assert d[:edge].max() > 1e-3  # the edge does differ: the test would see a change that reaches further
