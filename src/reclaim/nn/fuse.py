"""Inference-time folding of batch normalisation into the convolution before it.

In evaluation mode a BatchNorm2d is a fixed per-channel affine map, ``y = g * (x - mean) + beta`` with
``g = weight / sqrt(running_var + eps)``; applied right after a convolution it can be folded into the
convolution's weights and bias (``W' = g W``, ``b' = g (b - mean) + beta``), which gives the same
outputs (to float rounding) without the normalisation pass. On this project's EfficientNet-Lite0
networks that pass is about a sixth of the CPU time (timm's ``BatchNormAct2d`` keeps its activation
as a module of its own after folding).

Only for models loaded for inference: a folded model has no batch statistics left to train.

    >>> fold_batchnorm(model)        # doctest: +SKIP
    49
"""

from __future__ import annotations

from typing import Any

__all__ = ["fold_batchnorm"]


def _is_bn(m: Any, nn: Any) -> bool:
    """A 2-D batch norm with running statistics: torch's, or a frozen one (timm, torchvision)."""
    if not (isinstance(m, nn.BatchNorm2d) or type(m).__name__.startswith("FrozenBatchNorm")):
        return False
    return getattr(m, "running_mean", None) is not None and getattr(m, "running_var", None) is not None


def fold_batchnorm(model: Any) -> int:
    """Fold every batch norm (``BatchNorm2d``, timm's and torchvision's frozen ones) that directly
    follows a Conv2d in its parent into that convolution.

    "Directly follows" is registration order among a module's children (``conv, bn`` pairs as in
    ``nn.Sequential``, timm's ``conv_stem``/``bn1``, ``conv_pw``/``bn1``, ...), the order these
    networks apply them in; the tests compare outputs before and after on each of reclaim's
    networks. The model must be in evaluation mode. BatchNorms without running statistics, or whose
    channel count does not match, are left as they are.

    Returns:
        The number of batch norms folded.
    """
    import torch
    from torch import nn

    if model.training:
        raise ValueError("fold_batchnorm: the model must be in evaluation mode (model.eval())")
    n = 0
    for parent in list(model.modules()):
        prev = None
        for name in list(parent._modules):
            m = parent._modules[name]
            if _is_bn(m, nn) and isinstance(prev, nn.Conv2d) and prev.out_channels == m.running_mean.numel():
                conv = prev
                w, beta = getattr(m, "weight", None), getattr(m, "bias", None)
                with torch.no_grad():
                    g = torch.rsqrt(m.running_var.float() + m.eps)
                    if w is not None:
                        g = g * w.float()
                    b = conv.bias.float() if conv.bias is not None else torch.zeros_like(g)
                    b = (b - m.running_mean.float()) * g + (beta.float() if beta is not None else 0.0)
                    conv.weight.mul_(g.to(conv.weight.dtype).reshape(-1, *([1] * (conv.weight.dim() - 1))))
                    conv.bias = nn.Parameter(b.to(conv.weight.dtype), requires_grad=False)
                # timm's BatchNormAct2d applies its dropout and activation after the normalisation
                rest = [getattr(m, a) for a in ("drop", "act") if isinstance(getattr(m, a, None), nn.Module)]
                parent._modules[name] = nn.Sequential(*rest) if rest else nn.Identity()
                n += 1
                prev = None
                continue
            prev = m
    return n
