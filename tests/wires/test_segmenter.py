"""WireSegmenter: weights, working scale, and the shipped model on freshly rendered scenes."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from reclaim.config import WireConfig  # noqa: E402
from reclaim.errors import ModelError, ShapeError  # noqa: E402
from reclaim.eval.wires import mask_scores  # noqa: E402
from reclaim.nn.weights import shipped  # noqa: E402
from reclaim.synth.wires import render_wire_scene  # noqa: E402
from reclaim.wires import WireSegmenter, working_scale  # noqa: E402

#: the shipped weights score IoU 0.78 / 0.86 / 0.53 (mean 0.73) on these three small scenes (480 x 342, a
#: third of the 1382-px renders the model is trained on); the session-9 model read 0.80 / 0.85 / 0.58 on
#: today's renders (the session-4 one 0.85 / 0.85 / 0.70 on its own). Over 12 such scenes the session-26
#: model reads 0.794, the session-9 one 0.807: it gained on full-size scenes (0.841 -> 0.855 over 96,
#: docs/wires.md) and lost a little here. The floors catch a broken model, not a drift of a few hundredths
SHIPPED_MIN_MEAN_IOU = 0.70
SHIPPED_MIN_IOU = 0.45


def _has_shipped() -> bool:
    try:
        shipped("wires")
    except ModelError:
        return False
    return True


needs_weights = pytest.mark.skipif(not _has_shipped(), reason="no shipped wire weights")


def test_working_scale():
    assert working_scale((986, 1382), long_side=640) == pytest.approx(640 / 1382)
    assert working_scale((3288, 4608), long_side=640, scale=0.2) == 0.2


def test_missing_weights_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="no such wire weights"):
        WireSegmenter(WireConfig(weights=str(tmp_path / "none.safetensors")))


@pytest.fixture(scope="module")
def seg():
    return WireSegmenter(threads=1)


@needs_weights
def test_predict_mask_shape_range_and_bad_input():
    seg = WireSegmenter(WireConfig(work_long_side=96), threads=1)  # a small working scale: fast
    rgb = np.zeros((100, 150, 3), np.uint8)
    p = seg.predict_mask(rgb)
    assert p.shape == (100, 150) and p.dtype == np.float32
    assert 0.0 <= p.min() and p.max() <= 1.0
    with pytest.raises(ShapeError, match="rgb"):
        seg.predict_mask(np.zeros((100, 150, 3), np.float32))
    assert isinstance(seg.version, str) and len(seg.version) == 12


@needs_weights
def test_shipped_model_on_fresh_scenes(seg):
    ious, ents = [], 0
    for i, base in enumerate(("hdd", "background", "gpu")):
        rgb, wire, _, meta = render_wire_scene(np.random.default_rng([90210, i]), size=(480, 342), base=base,
                                               n_wires=3)
        prob = seg.predict_mask(rgb)
        ious.append(mask_scores(prob, wire)["iou"])
        wires = seg.segment(rgb, prob=prob)
        ents += len(wires)
        for w in wires:
            assert w.mask.shape == wire.shape and w.length_px > 0 and w.width_px > 0
    assert np.mean(ious) >= SHIPPED_MIN_MEAN_IOU, ious
    assert min(ious) >= SHIPPED_MIN_IOU, ious
    assert ents >= 3


@pytest.mark.slow
@needs_weights
def test_shipped_model_on_fresh_full_size_scenes(seg):
    """12 scenes at 1382 x 986 from a seed drawn now: mean IoU and SSIM, heat pipes left alone.

    Measured on 24 held-out scenes (seed 1000): IoU 0.78 mean (0.49 min), SSIM 0.975, heat-pipe pixels
    predicted wire 1.4 % pooled. The floors allow for a harder draw of 12 scenes, not a worse model.
    """
    from reclaim.eval.wires import synthetic_wire_scenes

    seed = int(np.random.SeedSequence().entropy % 1_000_000) + 2_000_000
    ious, ssims, hp_px, hp_fp = [], [], 0, 0.0
    for _, rgb, wire, _, pipe, _ in synthetic_wire_scenes(12, seed=seed, size=(1382, 986)):
        sc = mask_scores(seg.predict_mask(rgb), wire, distractor=pipe)
        ious.append(sc["iou"])
        ssims.append(sc["ssim"])
        if pipe.any():
            hp_px += int(pipe.sum())
            hp_fp += sc["distractor_fp"] * int(pipe.sum())
    assert np.mean(ious) >= 0.70, (seed, ious)
    assert np.mean(ssims) >= 0.95, (seed, ssims)
    assert hp_px == 0 or hp_fp / hp_px <= 0.05, seed


@needs_weights
def test_segment_thresholds_follow_the_resolution(seg):
    """The same drawn wires at 1382 and at 3x: the same segments, cut points 3x as far out.

    With ``reference_px: None`` the 3x image keeps a speck the 1x one drops (its area counts in the
    large image's pixels) and places cut points within 40 px of the crossing, a third of the distance.
    """
    import cv2

    H, W = 460, 1382
    prob = np.zeros((H, W), np.float32)
    cv2.line(prob, (60, 230), (1320, 230), 0.9, 9)          # a long wire
    cv2.line(prob, (700, 20), (700, 440), 0.9, 9)           # crossing it
    cv2.circle(prob, (200, 60), 6, 0.9, -1)                 # a speck of 113 px, under min_segment_px
    big = cv2.resize(prob, (3 * W, 3 * H), interpolation=cv2.INTER_LINEAR)
    rgb, rgb3 = np.zeros((H, W, 3), np.uint8), np.zeros((3 * H, 3 * W, 3), np.uint8)
    small, large = seg.segment(rgb, prob=prob), seg.segment(rgb3, prob=big)
    assert len(small) == len(large) == 1
    c1 = np.asarray(small[0].cut_points_xy, float)
    c3 = np.asarray(large[0].cut_points_xy, float) / 3
    assert len(c1) == len(c3) >= 2
    d = np.hypot(*(c1[:, None] - c3[None]).transpose(2, 0, 1)).min(axis=1)
    assert d.max() < 15, (c1, c3)
    # every cut point keeps 40 px of a 1382 px image (120 px at 3x) from the crossing
    assert (np.hypot(*(c3 - [700, 230]).T) >= 40 - 1).all()
    plain = WireSegmenter(WireConfig(reference_px=None), threads=1)
    assert len(plain.segment(rgb3, prob=big)) == 2
