"""Batch norms folded into convolutions: the same outputs on each of reclaim's networks."""

from __future__ import annotations

import copy

import pytest

torch = pytest.importorskip("torch")

from reclaim.nn.fuse import fold_batchnorm  # noqa: E402


def _is_bn(m):
    return isinstance(m, torch.nn.BatchNorm2d) or type(m).__name__.startswith("FrozenBatchNorm")


def _randomised(model, seed=0):
    """Batch statistics and affine parameters far from the identity, so that a wrong fold shows."""
    g = torch.Generator().manual_seed(seed)
    for m in model.modules():
        if _is_bn(m):
            c = m.running_mean.numel()
            m.running_mean.copy_(torch.randn(c, generator=g) * 0.5)
            m.running_var.copy_(torch.rand(c, generator=g) * 2 + 0.2)
            if getattr(m, "weight", None) is not None:
                m.weight.data.copy_(torch.rand(c, generator=g) + 0.5)
                m.bias.data.copy_(torch.randn(c, generator=g) * 0.3)
    return model.eval()


def _nets():
    from reclaim.screws.classify import build_screwnet
    from reclaim.screws.heatmap import build_heatnet
    from reclaim.wires.model import build_unet

    x = torch.rand(2, 3, 96, 128, generator=torch.Generator().manual_seed(1)) * 2 - 1
    yield "heatmap", build_heatnet(pretrained=False), (x,)
    yield "screw classifier", build_screwnet(pretrained=False), (x[:, :, :64, :64], torch.tensor([1.5, float("nan")]))
    yield "wire unet", build_unet(pretrained=False), (x,)


@pytest.mark.parametrize("name,net,args", list(_nets()), ids=lambda v: v if isinstance(v, str) else "")
def test_folded_network_gives_the_same_outputs(name, net, args):
    net = _randomised(net)
    folded = copy.deepcopy(net)
    n = fold_batchnorm(folded)
    n_bn = sum(_is_bn(m) for m in net.modules())
    assert n == n_bn > 10, (n, n_bn)                      # every batch norm follows its convolution
    assert not any(_is_bn(m) for m in folded.modules())
    with torch.inference_mode():
        a, b = net(*args), folded(*args)
    for u, v in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,), strict=True):
        assert torch.allclose(u, v, rtol=1e-4, atol=1e-4 * float(u.abs().max())), float((u - v).abs().max())


def test_component_model_backbone_folds_to_the_same_outputs():
    from reclaim.components.model import build_model

    net = _randomised(build_model(12, pretrained_backbone=False))
    folded = copy.deepcopy(net)
    n_bn = sum(_is_bn(m) for m in net.modules())
    assert fold_batchnorm(folded) == n_bn > 10
    x = torch.rand(1, 3, 160, 224, generator=torch.Generator().manual_seed(2))
    with torch.inference_mode():
        a, b = net.backbone(x), folded.backbone(x)
    for k in a:
        assert torch.allclose(a[k], b[k], rtol=1e-4, atol=1e-4 * float(a[k].abs().max())), k


def test_a_model_in_training_mode_is_refused():
    from reclaim.screws.heatmap import build_heatnet

    with pytest.raises(ValueError, match="evaluation mode"):
        fold_batchnorm(build_heatnet(pretrained=False).train())
