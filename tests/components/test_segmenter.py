"""Inference: masks pasted back at full resolution, entities consistent with their masks."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.components.segmenter import paste_masks, round_outline

from .helpers import untrained_model_file


def test_paste_full_box_fills_the_box_at_high_resolution():
    probs = np.ones((1, 28, 28), np.float32)
    box = np.array([[1000.0, 500.0, 3000.0, 1700.0]])
    (crop, (x0, y0)), = paste_masks(probs, box, (3288, 4608))
    full = np.zeros((3288, 4608), bool)
    full[y0:y0 + crop.shape[0], x0:x0 + crop.shape[1]] = crop
    ys, xs = np.nonzero(full)
    # the padded border spreads the edge over about one 28th of the box
    assert abs(xs.min() - 1000) <= 2000 / 28 and abs(xs.max() + 1 - 3000) <= 2000 / 28
    assert abs(ys.min() - 500) <= 1200 / 28 and abs(ys.max() + 1 - 1700) <= 1200 / 28
    assert full[550:1650, 1050:2950].all()
    assert not full[:400].any() and not full[:, 3100:].any()


def test_paste_half_mask_and_clipping():
    probs = np.zeros((2, 28, 28), np.float32)
    probs[0, :, :14] = 1.0  # left half
    probs[1] = 1.0
    boxes = np.array([[100.0, 100.0, 200.0, 200.0], [-50.0, -40.0, 30.0, 20.0]])
    (a, (ax, ay)), (b, (bx, by)) = paste_masks(probs, boxes, (300, 400))
    left = np.zeros((300, 400), bool)
    left[ay:ay + a.shape[0], ax:ax + a.shape[1]] = a
    assert left[110:190, 105:145].all() and not left[110:190, 155:200].any()
    assert (bx, by) == (0, 0) and b.shape[0] <= 25 and b.shape[1] <= 36 and b.any()
    assert paste_masks(np.zeros((0, 28, 28)), np.zeros((0, 4)), (10, 10)) == []


def test_paste_with_one_threshold_per_mask():
    ramp = np.tile(np.linspace(0.0, 1.0, 28, dtype=np.float32), (28, 1))  # probability rises left to right
    probs = np.stack([ramp, ramp])
    boxes = np.array([[0.0, 0.0, 280.0, 280.0]] * 2)
    (lo, _), (hi, _) = paste_masks(probs, boxes, (300, 300), threshold=np.array([0.3, 0.7]))
    assert lo.sum() > hi.sum() > 0
    assert np.array_equal(lo, paste_masks(probs[:1], boxes[:1], (300, 300), threshold=0.3)[0][0])
    assert np.array_equal(hi, paste_masks(probs[1:], boxes[1:], (300, 300), threshold=0.7)[0][0])


def test_round_outline_cuts_the_bleed_of_a_disc_and_keeps_what_covers_it():
    """A platter's pasted mask bleeds over its rim in places; it is a disc, so the pixels outside the
    ellipse fitted to its outer rim go. Parts lying on it (an arm's bite) and the image border do not
    bend the fit."""
    import cv2

    rng = np.random.default_rng(int(np.random.SeedSequence().entropy % 2**32))
    H, W = 400, 500
    cx, cy, r = 250 + rng.uniform(-5, 5), 200 + rng.uniform(-5, 5), 150 + rng.uniform(-5, 5)
    yy, xx = np.mgrid[:H, :W]
    disc = (xx - cx) ** 2 + ((yy - cy) / 0.95) ** 2 <= r ** 2  # a slightly oblique view: an ellipse
    m = disc.copy()
    m[190:205, int(cx + r) - 2:int(cx + r) + 9] = True  # bleed over the rim, next to another part
    arm = np.zeros((H, W), np.uint8)
    cv2.line(arm, (int(cx), int(cy)), (int(cx - r - 30), int(cy + 60)), 1, 24)
    m &= ~arm.astype(bool)  # an arm lying across it, over its rim
    out = round_outline(m, (0, 0), (H, W))
    assert not out[190:205, int(cx + r) + 4:int(cx + r) + 9].any()  # the bleed is gone (1 px tolerance)
    assert not (out & arm.astype(bool)).any()  # the arm's bite is not filled
    assert np.count_nonzero(out ^ (disc & ~arm.astype(bool))) < 0.01 * disc.sum()  # the rest is the part
    # cut by the image border: the border is not the rim, and the mask keeps its straight edge
    crop = m[:, 150:]
    out2 = round_outline(crop, (0, 0), (H, W - 150))
    assert np.count_nonzero(crop & ~out2) < 0.02 * crop.sum()
    # a mask the ellipse would cut by more than 5 % is left as it is (not a disc)
    sq = np.zeros((100, 100), bool)
    sq[10:90, 10:90] = True
    assert np.array_equal(round_outline(sq, (0, 0), (100, 100)), sq)


def test_mask_thresholds_come_from_the_card_unless_the_config_says(untrained):
    from reclaim.components import ComponentSegmenter

    classes = untrained.classes
    card = {**untrained.card, "mask_thresholds": {classes[1]: 0.35}}
    seg = ComponentSegmenter(untrained.config, model=(untrained.model, card))
    got = seg.mask_thresholds(np.array([0, 1, 1]))
    assert np.allclose(got, [0.5, 0.35, 0.35])
    forced = ComponentSegmenter(untrained.config.model_copy(update={"mask_threshold": 0.6}),
                                model=(untrained.model, card))
    assert np.allclose(forced.mask_thresholds(np.array([0, 1])), [0.6, 0.6])
    assert seg.mask_thresholds(np.zeros(0, np.int64)).shape == (0,)


def test_shipped_card_lists_valid_mask_thresholds():
    import json

    from reclaim.components.taxonomy import HDD_CLASSES
    from reclaim.nn.weights import shipped

    card = json.loads(shipped("components").with_suffix(".json").read_text())
    thr = card.get("mask_thresholds", {})
    assert set(thr) <= set(HDD_CLASSES) and all(0.0 < v < 1.0 for v in thr.values())


@pytest.fixture(scope="module")
def untrained(tmp_path_factory):
    pytest.importorskip("torch")
    from reclaim.components import ComponentSegmenter
    from reclaim.config import ComponentConfig

    path = untrained_model_file(tmp_path_factory.mktemp("m") / "untrained.safetensors")
    cfg = ComponentConfig().model_copy(update={"score_threshold": 0.0, "internal_size": 256})
    return ComponentSegmenter(cfg, weights=path)


def test_segment_gives_full_resolution_components(untrained):
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 255, (410, 600, 3), dtype=np.uint8)
    det = untrained.detect(rgb)
    assert det["masks"].shape[1:] == (410, 600)
    assert len(det["boxes"]) == len(det["scores"]) == len(det["labels"]) == len(det["masks"])
    comps = untrained.segment(rgb)
    assert len(comps) > 0  # an untrained head still proposes boxes above score 0.05
    assert len(untrained.version) == 12
    for c in comps:
        assert c.mask.shape == (410, 600) and c.mask.dtype == bool
        ys, xs = np.nonzero(c.mask)
        assert c.area_px == len(xs)
        np.testing.assert_array_equal(c.bbox_xyxy, [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        np.testing.assert_allclose(c.center_xy, [xs.mean(), ys.mean()])
        assert c.label in untrained.classes and 0 <= c.score <= 1


def test_bad_input_and_missing_weights(untrained, tmp_path):
    from reclaim.components import ComponentSegmenter
    from reclaim.errors import ModelError, ShapeError

    with pytest.raises(ShapeError, match=r"image: expected \(H, W, 3\) uint8 RGB"):
        untrained.segment(np.zeros((20, 30), np.uint8))
    with pytest.raises(ShapeError):
        untrained.segment(np.zeros((20, 30, 3), np.float32))
    with pytest.raises(ModelError, match="weights file not found"):
        ComponentSegmenter(weights=tmp_path / "none.safetensors")


def test_tiled_detection_merges_into_full_resolution(untrained):
    from reclaim.components import ComponentSegmenter

    cfg = untrained.config.model_copy(update={"tile": True, "max_detections": 20, "internal_size": 128,
                                              "score_threshold": 0.06})
    tiled = ComponentSegmenter(cfg, model=(untrained.model, untrained.card))
    rgb = np.random.default_rng(4).integers(0, 255, (150, 210, 3), dtype=np.uint8)
    comps = tiled.segment(rgb)
    assert 0 < len(comps) <= 20
    assert all(c.mask.shape == (150, 210) for c in comps)
    scores = [c.score for c in comps]
    assert scores == sorted(scores, reverse=True)


def test_mask_nms_drops_a_second_view_of_a_part_of_its_class_only():
    from reclaim.components.segmenter import _mask_nms

    full = np.ones((40, 200), bool)                 # a long flex cable at (10, 10)
    part = np.ones((40, 150), bool)                 # a second detection of most of it
    other = np.ones((40, 40), bool)
    crops = [(full, (10, 10)), (part, (10, 10)), (part, (10, 10)), (other, (300, 300)), (full, (10, 100))]
    scores = np.array([0.99, 0.9, 0.8, 0.7, 0.6])
    labels = np.array([0, 0, 1, 0, 0])
    # 1: IoU 0.75 with 0, same class: dropped; 2: same mask, other class: kept; 3: apart: kept;
    # 4: shifted by 90 of 200 px, IoU 110 / 290 < 0.5: kept
    assert _mask_nms(scores, labels, crops, 0.5, 100) == [0, 2, 3, 4]
    assert _mask_nms(scores, labels, crops, 0.75, 100) == [0, 2]
    assert _mask_nms(scores, labels, crops, 0.5, 2) == [0, 2]
    # by score the other way round: 0 is now the second view of 1
    assert _mask_nms(scores[::-1].copy(), labels, crops, 0.5, 100) == [4, 3, 2, 1]


def test_whole_image_detect_drops_a_second_view_of_a_part(untrained, monkeypatch):
    """A long part and a partial view of it, both from the network, whose masks overlap by half or
    more: the lower-scored one of the same class goes; another class or a part apart stays."""
    from reclaim.components import ComponentSegmenter

    seg = ComponentSegmenter(untrained.config, model=(untrained.model, untrained.card))
    boxes = np.array([[10.0, 10.0, 210.0, 50.0], [10.0, 10.0, 150.0, 50.0], [10.0, 10.0, 150.0, 50.0],
                      [300.0, 200.0, 340.0, 240.0]])
    probs = np.ones((4, 28, 28), np.float32)
    fake = (boxes, np.array([0.99, 0.9, 0.8, 0.7], np.float32), np.array([0, 0, 1, 0]), probs, 1.0)
    monkeypatch.setattr(seg, "_predict", lambda rgb: fake)
    det = seg.detect(np.zeros((300, 400, 3), np.uint8))
    assert det["scores"].tolist() == pytest.approx([0.99, 0.8, 0.7])
    assert det["labels"].tolist() == [0, 1, 0]
    assert det["masks"][0, 30, 200] and not det["masks"][0, 100, 100]
