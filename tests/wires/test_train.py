"""Training data sampling (fast) and a training smoke test with resume (slow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reclaim.synth.wires import render_wire_scene
from reclaim.wires.dataset import list_samples, write_sample


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("wiredata")
    for i in range(3):
        rgb, w, d, _ = render_wire_scene(np.random.default_rng([31, i]), size=(160, 120), n_wires=2)
        write_sample(root, f"s{i}", rgb, w, d)
    return root


def test_crop_sampler_deterministic_and_aligned(data):
    from reclaim.wires.train import CropSampler

    sm = CropSampler(list_samples(data), crop=64)
    a = [sm.sample(np.random.default_rng([5, i])) for i in range(4)]
    b = [sm.sample(np.random.default_rng([5, i])) for i in range(4)]
    for (x, m, d), (y, n, e) in zip(a, b, strict=True):
        assert x.shape == (64, 64, 3) and m.shape == d.shape == (64, 64)
        assert np.array_equal(x, y) and np.array_equal(m, n) and np.array_equal(d, e)
        assert not (m.astype(bool) & d.astype(bool)).any()


@pytest.mark.slow
def test_train_smoke_resume_and_load(data, tmp_path):
    pytest.importorskip("torch")
    from reclaim.config import WireConfig
    from reclaim.wires import WireSegmenter
    from reclaim.wires.train import train_wires

    out = tmp_path / "model"
    r1 = train_wires(data, out, epochs=1, steps_per_epoch=2, batch_size=2, crop=64, val_scenes=0, progress=False)
    assert len(r1["history"]) == 1 and (out / "wires.safetensors").is_file() and (out / "last.ckpt").is_file()
    r2 = train_wires(data, out, epochs=2, steps_per_epoch=2, batch_size=2, crop=64, val_scenes=0, progress=False)
    assert r2["resumed_from"] == "epoch 1 step 0" and len(r2["history"]) == 2
    seg = WireSegmenter(WireConfig(weights=str(out / "wires.safetensors"), work_long_side=64), threads=1)
    assert seg.card["training"]["epochs_done"] == 2
    assert seg.predict_mask(np.zeros((48, 64, 3), np.uint8)).shape == (48, 64)


def test_fine_tune_from_init_starts_from_its_weights(data, tmp_path):
    """``init=`` loads the given wire weights (not ImageNet) and records them in the card."""
    pytest.importorskip("torch")
    from reclaim.nn.weights import load_weights
    from reclaim.wires.train import train_wires

    base = tmp_path / "base"
    train_wires(data, base, epochs=1, steps_per_epoch=1, batch_size=1, crop=64, val_scenes=0, progress=False,
                decoder_channels=(32, 24, 16, 16, 8))
    r = train_wires(data, tmp_path / "ft", epochs=1, steps_per_epoch=1, batch_size=1, crop=64, val_scenes=0,
                    progress=False, lr=0.0, init=base / "wires.safetensors")
    s0, _ = load_weights(base / "wires.safetensors")
    s1, card = load_weights(r["weights"])
    assert card["architecture_params"]["decoder_channels"] == [32, 24, 16, 16, 8]  # taken from the init card
    assert card["training"]["init"].endswith("wires.safetensors") and card["training"]["init_card"]["steps"] == 1
    # lr 0 and one step: the weights are the init's (up to fp16 storage and BN running stats)
    conv = [k for k in s0 if k.endswith(".weight") and s0[k].ndim == 4]
    assert conv and all(float((s0[k] - s1[k]).abs().max()) == 0.0 for k in conv)


def test_fine_tune_rejects_foreign_weights(data, tmp_path):
    pytest.importorskip("torch")
    import reclaim
    from reclaim.errors import InputError, ModelError
    from reclaim.wires.train import train_wires

    foreign = Path(reclaim.__file__).parent / "weights" / "screws.safetensors"

    with pytest.raises((InputError, ModelError), match="screws|not a wire UNet|architecture"):
        train_wires(data, tmp_path / "ft", epochs=1, steps_per_epoch=1, batch_size=1, crop=64, val_scenes=0,
                    progress=False, init=foreign)


def test_working_scale_follows_the_model_card(data, tmp_path):
    """A model trained at another working scale is run at that scale unless the config says otherwise."""
    pytest.importorskip("torch")
    from reclaim.config import WireConfig
    from reclaim.errors import InputError
    from reclaim.wires import WireSegmenter
    from reclaim.wires.train import train_wires

    r = train_wires(data, tmp_path / "m", epochs=1, steps_per_epoch=1, batch_size=1, crop=64, val_scenes=0,
                    progress=False, decoder_channels=(32, 24, 16, 16, 8), work_long_side=96)
    seg = WireSegmenter(WireConfig(weights=r["weights"]), threads=1)
    assert seg.card["input"]["work_long_side"] == 96 and seg.work_long_side == 96
    seen = []
    seg._predict_tile = lambda tile: (seen.append(tile.shape), np.zeros(tile.shape[:2], np.float32))[1]
    seg.predict_mask(np.zeros((300, 400, 3), np.uint8))
    assert max(seen[0][:2]) <= 96 + 32  # the 96 px working image (padded to a multiple of 32)
    assert WireSegmenter(WireConfig(weights=r["weights"], work_long_side=128), threads=1).work_long_side == 128
    # a fine-tune keeps its init's scale unless told otherwise
    ft = train_wires(data, tmp_path / "ft", epochs=1, steps_per_epoch=1, batch_size=1, crop=64, val_scenes=0,
                     progress=False, init=r["weights"])
    assert WireSegmenter(WireConfig(weights=ft["weights"]), threads=1).work_long_side == 96
    with pytest.raises(InputError, match="smaller than the crop"):
        train_wires(data, tmp_path / "bad", epochs=1, steps_per_epoch=1, batch_size=1, crop=128, val_scenes=0,
                    progress=False, work_long_side=96)
    shipped = WireSegmenter(threads=1)
    assert shipped.work_long_side == shipped.card["input"]["work_long_side"]
