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

#: the shipped weights (session 4) score IoU 0.85 / 0.85 / 0.70 (mean 0.80) on these three scenes (measured
#: 2026-12-15); the floors leave room for other CPUs' float results, not for a worse model
SHIPPED_MIN_MEAN_IOU = 0.70
SHIPPED_MIN_IOU = 0.55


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
