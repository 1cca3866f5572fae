"""The wire network: a UNet decoder on the ImageNet EfficientNet-Lite0 encoder (one logit channel).

Built with segmentation_models_pytorch (``Unet(encoder_name="tu-tf_efficientnet_lite0")``); the
encoder takes reclaim's offline ImageNet weights (:func:`reclaim.nn.backbones.lite0_state_dict`,
timm names behind smp's ``model.`` prefix). The decoder is light (:data:`DECODER_CHANNELS`) so a
1382x986 photo, seen at the working scale, takes well under a second on two CPU cores.
"""

from __future__ import annotations

from typing import Any

from ..errors import ModelError, require

__all__ = ["ARCHITECTURE", "DECODER_CHANNELS", "build_unet", "load_encoder_imagenet", "bce_dice_loss"]

ARCHITECTURE = "smp.Unet(tu-tf_efficientnet_lite0)"
#: decoder widths from the deepest to the finest stage (smp's default is 256/128/64/32/16)
DECODER_CHANNELS: tuple[int, ...] = (96, 64, 32, 24, 16)


def build_unet(*, pretrained: bool = True, decoder_channels: tuple[int, ...] = DECODER_CHANNELS) -> Any:
    """The UNet (1 output channel, logits), with ImageNet encoder weights when ``pretrained``.

    Args:
        pretrained: copy reclaim's offline ImageNet EfficientNet-Lite0 weights into the encoder
            (nothing is downloaded).
        decoder_channels: decoder widths, five of them.

    Raises:
        ModelError: when the ImageNet weights do not cover the whole encoder.
    """
    smp = require("segmentation_models_pytorch", "ml")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # timm/smp deprecation notes at construction
        model = smp.Unet(encoder_name="tu-tf_efficientnet_lite0", encoder_weights=None, in_channels=3, classes=1,
                         decoder_channels=tuple(decoder_channels))
    if pretrained:
        load_encoder_imagenet(model)
    return model


def load_encoder_imagenet(model: Any) -> int:
    """Copy the ImageNet Lite0 tensors into ``model.encoder``; returns how many were copied.

    Raises:
        ModelError: when an encoder tensor gets no weights or a shape differs.
    """
    from ..nn.backbones import lite0_state_dict

    own = model.encoder.state_dict()
    take = {}
    for name, t in lite0_state_dict().items():
        key = "model." + name
        if key in own:
            if tuple(own[key].shape) != tuple(t.shape):
                raise ModelError(f"wire UNet encoder: {key} has shape {tuple(own[key].shape)}, "
                                 f"ImageNet weights {tuple(t.shape)}")
            take[key] = t
    left = [k for k in own if k not in take and not k.endswith("num_batches_tracked")]
    if left:
        raise ModelError(f"wire UNet encoder: {len(left)} tensors without ImageNet weights, e.g. {left[:3]}")
    model.encoder.load_state_dict(take, strict=False)
    return len(take)


def bce_dice_loss(logits: Any, target: Any, *, dice_weight: float = 1.0, eps: float = 1.0) -> tuple[Any, Any, Any]:
    """Binary cross-entropy plus soft Dice (per image, averaged), the thesis' loss.

    Args:
        logits: (N, 1, H, W) float tensor.
        target: (N, 1, H, W) float tensor of 0/1.
        dice_weight: weight of the Dice term.
        eps: Dice smoothing (pixels), so that empty masks give a finite loss.

    Returns:
        (loss, bce, dice_loss) tensors.
    """
    torch = require("torch", "ml")
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
    p = torch.sigmoid(logits)
    inter = (p * target).sum(dim=(1, 2, 3))
    den = p.sum(dim=(1, 2, 3)) + target.sum(dim=(1, 2, 3))
    dice = 1.0 - ((2 * inter + eps) / (den + eps)).mean()
    return bce + dice_weight * dice, bce, dice
