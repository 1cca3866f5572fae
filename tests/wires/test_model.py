"""The UNet: ImageNet encoder weights, output shape, loss."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("segmentation_models_pytorch")

from reclaim.wires.model import bce_dice_loss, build_unet, load_encoder_imagenet  # noqa: E402


def test_encoder_gets_every_imagenet_tensor_and_output_shape():
    m = build_unet(pretrained=False)
    n = load_encoder_imagenet(m)
    own = [k for k in m.encoder.state_dict() if not k.endswith("num_batches_tracked")]
    assert n == len(own) > 200
    from reclaim.nn.backbones import lite0_state_dict

    ref = lite0_state_dict()["conv_stem.weight"]
    assert torch.equal(m.encoder.state_dict()["model.conv_stem.weight"], ref)
    m.eval()
    with torch.no_grad():
        y = m(torch.zeros(1, 3, 64, 96))
    assert y.shape == (1, 1, 64, 96) and torch.isfinite(y).all()


def test_bce_dice_is_low_for_the_truth_and_high_for_the_opposite():
    t = torch.zeros(2, 1, 16, 16)
    t[:, :, 4:8] = 1
    good, _, _ = bce_dice_loss((t * 2 - 1) * 10, t)
    bad, _, _ = bce_dice_loss((1 - 2 * t) * 10, t)
    assert float(good) < 0.01 < 1.0 < float(bad)
    empty, _, dice = bce_dice_loss(torch.full((1, 1, 8, 8), -10.0), torch.zeros(1, 1, 8, 8))
    assert np.isfinite(float(empty)) and float(dice) < 0.01
