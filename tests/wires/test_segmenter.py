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

#: the shipped weights score IoU 0.87 / 0.81 / 0.68 (mean 0.78) on these three scenes (measured
#: 2026-12-14); the floors leave room for other CPUs' float results, not for a worse model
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
