"""The network builds, runs forward on a tiny input in both modes, and has the intended heads."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")


@pytest.fixture(scope="module")
def model():
    from reclaim.components.model import build_model

    torch.manual_seed(0)
    return build_model(3, pretrained_backbone=False)


def test_eval_forward_tiny_input(model):
    model.eval()
    with torch.no_grad():
        out = model([torch.rand(3, 96, 128)])
    assert set(out[0]) == {"boxes", "labels", "scores", "masks"}
    n = len(out[0]["boxes"])
    assert out[0]["masks"].shape == (n, 1, 96, 128)
    assert torch.isfinite(out[0]["boxes"]).all()
    if n:
        assert int(out[0]["labels"].min()) >= 1 and int(out[0]["labels"].max()) <= 3


def test_train_forward_gives_finite_losses_and_gradients(model):
    model.train()
    masks = torch.zeros(2, 96, 128, dtype=torch.uint8)
    masks[0, 10:50, 20:90] = 1
    masks[1, 60:90, 5:40] = 1
    target = {"boxes": torch.tensor([[20.0, 10, 90, 50], [5, 60, 40, 90]]), "labels": torch.tensor([1, 3]),
              "masks": masks}
    empty = {"boxes": torch.zeros(0, 4), "labels": torch.zeros(0, dtype=torch.int64),
             "masks": torch.zeros(0, 64, 96, dtype=torch.uint8)}
    losses = model([torch.rand(3, 96, 128), torch.rand(3, 64, 96)], [target, empty])
    assert {"loss_classifier", "loss_box_reg", "loss_mask", "loss_objectness", "loss_rpn_box_reg"} == set(losses)
    total = sum(losses.values())
    assert torch.isfinite(total)
    total.backward()
    head = model.roi_heads.mask_predictor.mask_fcn_logits.weight
    assert head.grad is not None and float(head.grad.abs().sum()) > 0
    model.zero_grad(set_to_none=True)


def test_structure(model):
    from reclaim.components.model import FixedTransform

    assert isinstance(model.transform, FixedTransform)
    assert not model.backbone.body.conv_stem.weight.requires_grad
    assert model.backbone.body.blocks[2][0].conv_pw.weight.requires_grad
    assert model.roi_heads.box_head.fc7.out_features == 512
    assert model.roi_heads.box_predictor.cls_score.out_features == 4
    # the transform normalises as the backbone wants, (x - 127) / 128, and does not resize
    x = torch.full((3, 50, 70), 127.0 / 255.0)
    imgs, _ = model.transform([x])
    assert imgs.image_sizes == [(50, 70)]
    np.testing.assert_allclose(imgs.tensors[0, :, :50, :70].numpy(), 0.0, atol=1e-6)


def test_config_rejects_unknown_keys():
    from reclaim.components.model import model_config

    with pytest.raises(ValueError, match="unknown keys"):
        model_config(fpn_chanels=64)
