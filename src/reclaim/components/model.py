"""The network: torchvision Mask R-CNN on an FPN over the ImageNet EfficientNet-Lite0 features.

Architecture (``ARCHITECTURE``):

* backbone: timm ``tf_efficientnet_lite0`` ``features_only`` (strides 4/8/16/32, channels
  24/40/112/320), ImageNet weights from :mod:`reclaim.nn.backbones`, batch norm frozen (batches
  of two images cannot estimate it) and the stem plus the first stage frozen;
* neck: :class:`torchvision.ops.FeaturePyramidNetwork` with ``fpn_channels`` channels and a
  max-pool level (P2..P6);
* RPN: one anchor size per level, 24/48/96/192/384 px at the internal size, aspect ratios
  0.33..3 (the parts run from 20-pixel spindle hubs to the lid filling the frame, and the arm,
  fpc and magnets are elongated);
* heads: a two-layer MLP box head of ``representation_size`` (512, half of torchvision's), and a
  mask head of two 3x3 convolutions of ``mask_channels`` (128) instead of four of 256.

The image transform is :class:`FixedTransform`: it normalises with the backbone's convention
(``(x - 127) / 128`` on 0..255, i.e. mean 127/255 and std 128/255 on 0..1 inputs) and does *not*
resize; callers hand the network images already at the internal size (see
:mod:`reclaim.components.segmenter`), and the training data pipeline does its own scale jitter.

Torch is imported at the top of this module: import it only where a network is needed.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import torch
from torch import nn

__all__ = ["ARCHITECTURE", "ANCHOR_SIZES", "ASPECT_RATIOS", "LiteFPN", "FixedTransform", "build_model",
           "model_config"]

ARCHITECTURE = "maskrcnn_lite0_fpn"
ANCHOR_SIZES: tuple[tuple[int, ...], ...] = ((20, 32), (48, 72), (112, 168), (256, 400))
ASPECT_RATIOS: tuple[float, ...] = (0.33, 0.5, 1.0, 2.0, 3.0)
_DEFAULTS: dict[str, Any] = {
    "fpn_channels": 96, "representation_size": 512, "mask_channels": 128, "mask_layers": 2,
    "rpn_pre_nms_top_n_train": 1000, "rpn_post_nms_top_n_train": 500,
    "rpn_pre_nms_top_n_test": 500, "rpn_post_nms_top_n_test": 200,
    "box_batch_size_per_image": 128, "box_detections_per_img": 100, "box_score_thresh": 0.05,
    "anchor_sizes": [list(a) for a in ANCHOR_SIZES], "aspect_ratios": list(ASPECT_RATIOS), "freeze_stages": 2,
}


def model_config(**overrides: Any) -> dict[str, Any]:
    """The architecture hyper-parameters (the defaults above, updated by ``overrides``).

    Raises:
        ValueError: for an unknown key.
    """
    bad = sorted(set(overrides) - set(_DEFAULTS))
    if bad:
        raise ValueError(f"model config: unknown keys {bad}; known: {sorted(_DEFAULTS)}")
    return {**_DEFAULTS, **overrides}


class LiteFPN(nn.Module):
    """EfficientNet-Lite0 features (strides 8-32) + FPN (P3..P5) + max-pool P6.

    The stride-4 level is left out: at the internal size the smallest parts still span
    several stride-8 cells, and on a CPU a stride-4 FPN and RPN would cost as much as the rest.

    Args:
        pretrained: load the offline ImageNet weights into the backbone.
        fpn_channels: channels of every pyramid level (``out_channels``, as torchvision expects).
        freeze_stages: leave the stem (``conv_stem``, ``bn1``) and this many - 1 block stages
            untrained (0 trains everything).
    """

    def __init__(self, *, pretrained: bool = True, fpn_channels: int = 96, freeze_stages: int = 2) -> None:
        super().__init__()
        from timm.layers import freeze_batch_norm_2d
        from torchvision.ops import FeaturePyramidNetwork
        from torchvision.ops.feature_pyramid_network import LastLevelMaxPool

        from ..nn.backbones import lite0_features

        body = lite0_features(pretrained=pretrained, out_indices=(2, 3, 4))
        self.body = freeze_batch_norm_2d(body)
        if freeze_stages > 0:
            frozen = ["conv_stem", "bn1"] + [f"blocks.{i}." for i in range(freeze_stages - 1)]
            for name, p in self.body.named_parameters():
                if any(name.startswith(f) for f in frozen):
                    p.requires_grad_(False)
        chans = list(self.body.feature_info.channels())
        self.fpn = FeaturePyramidNetwork(chans, fpn_channels, extra_blocks=LastLevelMaxPool())
        self.out_channels = fpn_channels

    def forward(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        """(N, 3, H, W) normalised images -> pyramid ``{"0": P3, "1": P4, "2": P5, "pool": P6}``."""
        feats = self.body(x)
        return self.fpn(OrderedDict((str(i), f) for i, f in enumerate(feats)))


def _fixed_transform_class():
    from torchvision.models.detection.transform import GeneralizedRCNNTransform

    class FixedTransform(GeneralizedRCNNTransform):
        """GeneralizedRCNNTransform that normalises and batches but never resizes."""

        def resize(self, image, target=None):  # noqa: D102 - identity: inputs come at the internal size
            return image, target

    return FixedTransform


FixedTransform = _fixed_transform_class()


def build_model(num_classes: int, *, pretrained_backbone: bool = True, internal_size: int = 640,
                **config: Any) -> nn.Module:
    """Build the Mask R-CNN.

    Args:
        num_classes: number of component classes (the background is added here).
        pretrained_backbone: start the backbone from the offline ImageNet weights (False for
            tests and for loading a trained model, whose weights replace them anyway).
        internal_size: longest image side the network is meant for (sets the padding budget).
        **config: architecture overrides, see :func:`model_config`.

    Returns:
        A ``torchvision.models.detection.MaskRCNN`` whose ``transform`` does not resize.
    """
    from torchvision.models.detection import MaskRCNN
    from torchvision.models.detection.anchor_utils import AnchorGenerator
    from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
    from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
    from torchvision.ops import MultiScaleRoIAlign

    if num_classes < 1:
        raise ValueError(f"num_classes: expected >= 1, found {num_classes}")
    cfg = model_config(**config)
    backbone = LiteFPN(pretrained=pretrained_backbone, fpn_channels=cfg["fpn_channels"],
                       freeze_stages=cfg["freeze_stages"])
    c = backbone.out_channels
    sizes = tuple(tuple(int(v) for v in s) for s in cfg["anchor_sizes"])
    if len(sizes) != 4:
        raise ValueError(f"anchor_sizes: expected 4 levels (P3..P6), found {len(sizes)}")
    ratios = (tuple(float(r) for r in cfg["aspect_ratios"]),) * len(sizes)
    anchors = AnchorGenerator(sizes, ratios)
    box_pool = MultiScaleRoIAlign(["0", "1", "2"], output_size=7, sampling_ratio=2)
    mask_pool = MultiScaleRoIAlign(["0", "1", "2"], output_size=14, sampling_ratio=2)
    rep = cfg["representation_size"]
    mc = cfg["mask_channels"]
    model = MaskRCNN(
        backbone, num_classes=None, rpn_anchor_generator=anchors,
        box_roi_pool=box_pool, box_head=TwoMLPHead(c * 7 * 7, rep),
        box_predictor=FastRCNNPredictor(rep, num_classes + 1),
        mask_roi_pool=mask_pool, mask_head=MaskRCNNHeads(c, [mc] * cfg["mask_layers"], 1),
        mask_predictor=MaskRCNNPredictor(mc, mc, num_classes + 1),
        min_size=internal_size, max_size=internal_size,
        image_mean=[127.0 / 255.0] * 3, image_std=[128.0 / 255.0] * 3,
        rpn_pre_nms_top_n_train=cfg["rpn_pre_nms_top_n_train"],
        rpn_post_nms_top_n_train=cfg["rpn_post_nms_top_n_train"],
        rpn_pre_nms_top_n_test=cfg["rpn_pre_nms_top_n_test"],
        rpn_post_nms_top_n_test=cfg["rpn_post_nms_top_n_test"],
        box_batch_size_per_image=cfg["box_batch_size_per_image"],
        box_detections_per_img=cfg["box_detections_per_img"], box_score_thresh=cfg["box_score_thresh"],
    )
    t = model.transform
    model.transform = FixedTransform(t.min_size, t.max_size, t.image_mean, t.image_std, size_divisible=32)
    return model
