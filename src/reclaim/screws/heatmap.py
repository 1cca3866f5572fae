"""A learned candidate source: a centre heatmap on the EfficientNet-Lite0 backbone.

Hough circles miss screws with weak rims (dark screws on dark plastic, heads half in shadow)
and place the rest with a mean IoU of about 0.8 (the thesis' ceiling). This head looks for screw
centres directly: EfficientNet-Lite0 features at strides 4, 8 and 16 are merged top-down (an FPN
in miniature) into a stride-4 map with three outputs per cell, CenterNet-style: the probability
that a screw centre lies there (a Gaussian target of sigma ~ r/3), the sub-cell offset of the
centre and the log radius. It runs on the whole photo at a working scale (the model card's
``input.mm_per_px`` when the image scale is known, else ``WORK_WIDTH`` pixels wide). Its peaks are candidates like
Hough's; :func:`reclaim.screws.propose.merge_candidates` fuses both sources and the crop
classifier decides, as for Hough candidates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelError, require
from .propose import Candidates

__all__ = ["build_heatnet", "HeatmapProposer", "heatmap_targets", "static_same_padding", "WORK_MM_PER_PX", "WORK_WIDTH",
           "STRIDE"]

WORK_MM_PER_PX = 0.22
WORK_WIDTH = 768
STRIDE = 4


def build_heatnet(*, pretrained: bool = True, width: int = 48):
    """The heatmap network (a torch module): (N, 3, H, W) -> (N, 4, H/4, W/4) = heat logit, dx, dy, log r."""
    torch = require("torch", "ml")
    nn = torch.nn
    F = torch.nn.functional
    from ..nn.backbones import lite0_features

    class HeatNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.backbone = lite0_features(pretrained=pretrained, out_indices=(1, 2, 3))
            self.lat = nn.ModuleList([nn.Conv2d(c, width, 1) for c in (24, 40, 112)])
            self.fuse = nn.Sequential(nn.Conv2d(width, width, 3, padding=1), nn.BatchNorm2d(width),
                                      nn.ReLU(inplace=True))
            self.out = nn.Conv2d(width, 4, 1)
            nn.init.constant_(self.out.bias, 0.0)
            with torch.no_grad():
                self.out.bias[0] = -4.0  # rare positives: start near p = 0.02

        #: leading rows and columns of each feature level that are not the image's (see
        #: :func:`static_same_padding`): 1 after it, 0 as built
        lead = 0

        def forward(self, x):  # noqa: D102
            c4, c8, c16 = self.backbone(x)
            if self.lead:
                c4, c8, c16 = (c[..., self.lead:, self.lead:] for c in (c4, c8, c16))
            p = self.lat[2](c16)
            p = self.lat[1](c8) + F.interpolate(p, size=c8.shape[-2:], mode="nearest")
            p = self.lat[0](c4) + F.interpolate(p, size=c4.shape[-2:], mode="nearest")
            return self.out(self.fuse(p))

    return HeatNet()


def static_same_padding(model: Any) -> int:
    """Give the heatmap network's stride-2 convolutions their padding inside the convolution.

    TensorFlow's "same" padding, which the Lite0 weights were trained with, pads an even-sized input
    by 0 before and 1 after (k = 3): timm pads a copy of the input for it (``F.pad``), which for the
    expanded 96-channel map at half the photo's scale costs a quarter of the network's time. On an
    odd-sized input the same rule pads (k - 1) / 2 on both sides, which the convolution does itself
    without a copy. So the photo gets one leading row and column (the image is (16 m + 1) cells on
    each side, :meth:`HeatmapProposer.heat`) and every stride-2 layer sees an odd size: each feature
    level is then the even-sized network's level with one leading row and column, which
    ``HeatNet.forward`` drops (``lead``). Away from the top and left edges the outputs are the same
    (tested); within about 30 stride-4 cells of them they differ as the edge padding does.

    Returns:
        The number of convolutions replaced.
    """
    torch = require("torch", "ml")
    from timm.layers import Conv2dSame

    n = 0
    for parent in list(model.modules()):
        for name, c in list(parent.named_children()):
            if isinstance(c, Conv2dSame) and tuple(c.stride) == (2, 2):
                k, d = c.kernel_size, c.dilation
                conv = torch.nn.Conv2d(c.in_channels, c.out_channels, k, 2, padding=((k[0] - 1) * d[0] // 2,
                                       (k[1] - 1) * d[1] // 2), dilation=d, groups=c.groups, bias=c.bias is not None)
                conv.weight, conv.bias = c.weight, c.bias
                setattr(parent, name, conv)
                n += 1
    model.lead = 1
    return n


def heatmap_targets(shape_hw: tuple[int, int], centers: np.ndarray, radii: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets at stride 4 for an image of ``shape_hw`` (working pixels).

    Returns:
        (heat (h, w) float32 in 0..1 with 1 at each centre cell, reg (3, h, w) float32 = sub-cell
        dx, dy and log radius (working px) at centre cells, mask (h, w) bool of those cells).
    """
    h, w = -(-shape_hw[0] // STRIDE), -(-shape_hw[1] // STRIDE)
    heat = np.zeros((h, w), np.float32)
    reg = np.zeros((3, h, w), np.float32)
    mask = np.zeros((h, w), bool)
    yy, xx = np.mgrid[:h, :w]
    for (cx, cy), r in zip(np.asarray(centers, float).reshape(-1, 2), np.asarray(radii, float).reshape(-1),
                           strict=True):
        u, v = (cx + 0.5) / STRIDE - 0.5, (cy + 0.5) / STRIDE - 0.5  # centre in cell coordinates
        iu, iv = int(round(u)), int(round(v))
        if not (0 <= iu < w and 0 <= iv < h):
            continue
        sig = max(0.6, r / STRIDE / 3.0)
        g = np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sig * sig)).astype(np.float32)
        heat = np.maximum(heat, g)
        heat[iv, iu] = 1.0
        reg[:, iv, iu] = (u - iu, v - iv, np.log(max(r, 1.0)))
        mask[iv, iu] = True
    return heat, reg, mask


def work_scale(W: int, mm_per_px: float | None, work_mm_per_px: float = WORK_MM_PER_PX) -> float:
    """Working scale of the heatmap (output px per input px): ``work_mm_per_px`` per pixel when the
    image scale is known, else ``WORK_WIDTH`` pixels wide.
    """
    if mm_per_px:
        return mm_per_px / work_mm_per_px
    return min(1.0, WORK_WIDTH / max(W, 1))


@dataclass
class HeatmapProposer:
    """Loaded heatmap model: :meth:`propose` gives candidates in full-resolution pixels."""

    model: Any
    card: dict = field(default_factory=dict)
    version: str = ""
    threshold: float = 0.3
    #: mm per working pixel when the image scale is known: the scale the model was trained at (its
    #: card's ``input.mm_per_px``)
    work_mm_per_px: float = WORK_MM_PER_PX

    @classmethod
    def load(cls, path: str | Path | None = None, *, threshold: float | None = None) -> HeatmapProposer:
        from ..nn.weights import load_weights, shipped, weights_hash

        torch = require("torch", "ml")
        path = Path(path) if path is not None else shipped("screw_heatmap")
        state, card = load_weights(path)
        model = build_heatnet(pretrained=False, width=int(card.get("input", {}).get("width", 48)))
        try:
            model.load_state_dict(state)
        except RuntimeError as exc:
            raise ModelError(f"{path}: weights do not fit the screw heatmap ({exc})") from exc
        model.eval()
        from ..nn.backbones import trim_unused_blocks
        from ..nn.fuse import fold_batchnorm

        trim_unused_blocks(model.backbone)  # read to stride 16: the stride-32 stages are not run
        static_same_padding(model)  # odd-sized inputs, padding inside the convolutions (heat() pads for it)
        fold_batchnorm(model)  # batch norms folded into their convolutions: same outputs, less CPU time
        # NHWC convolutions: about half the CPU time of NCHW for this network, same outputs
        model = model.to(memory_format=torch.channels_last)
        thr = threshold if threshold is not None else float(card.get("threshold", 0.3))
        work = float(card.get("input", {}).get("mm_per_px", WORK_MM_PER_PX))
        if not work > 0:
            raise ModelError(f"{path}: the card's input.mm_per_px must be positive, found {work}")
        return cls(model=model, card=card, version=weights_hash(path), threshold=thr, work_mm_per_px=work)

    def heat(self, rgb: np.ndarray, *, mm_per_px: float | None = None,
             scale: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """(heat (h, w) probabilities, reg (3, h, w), working scale) for a photo.

        ``scale``: the working scale to use (default: from ``mm_per_px``, else the image width).
        """
        import cv2

        torch = require("torch", "ml")
        from ..nn.backbones import to_tensor

        H, W = rgb.shape[:2]
        s = float(scale) if scale is not None else work_scale(W, mm_per_px, self.work_mm_per_px)
        w, h = max(32, round(W * s)), max(32, round(H * s))
        small = cv2.resize(np.ascontiguousarray(rgb[..., :3]), (w, h),
                           interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
        ph, pw = (-h) % 16, (-w) % 16
        lead = int(getattr(self.model, "lead", 0))  # one leading row and column: see static_same_padding
        if ph or pw or lead:
            small = cv2.copyMakeBorder(small, lead, ph, lead, pw, cv2.BORDER_REFLECT)
        with torch.inference_mode():
            out = self.model(to_tensor(small).contiguous(memory_format=torch.channels_last))[0].numpy()
        hh, ww = -(-h // STRIDE), -(-w // STRIDE)
        heat = 1.0 / (1.0 + np.exp(-out[0, :hh, :ww]))
        return heat, out[1:, :hh, :ww], s

    def propose(self, rgb: np.ndarray, *, mm_per_px: float | None = None, max_peaks: int = 200,
                roi_xyxy: tuple[float, float, float, float] | None = None, margin_work_px: int = 32) -> Candidates:
        """Peaks of the heatmap above the threshold (3 x 3 local maxima), strongest first.

        With ``roi_xyxy`` (the device region) the network sees only that region grown by
        ``margin_work_px`` working pixels, at the scale of the whole photo; the peaks come back in
        the photo's pixels. (The network's cost grows with the area it sees.)
        """
        import cv2

        H, W = rgb.shape[:2]
        s = work_scale(W, mm_per_px, self.work_mm_per_px)
        ox = oy = 0
        if roi_xyxy is not None:
            m = margin_work_px / s
            x0, y0 = max(0, int(np.floor(roi_xyxy[0] - m))), max(0, int(np.floor(roi_xyxy[1] - m)))
            x1, y1 = min(W, int(np.ceil(roi_xyxy[2] + m))), min(H, int(np.ceil(roi_xyxy[3] + m)))
            if x1 - x0 >= 16 and y1 - y0 >= 16:
                rgb, ox, oy = rgb[y0:y1, x0:x1], x0, y0
        heat, reg, s = self.heat(rgb, scale=s)
        peak = (heat >= cv2.dilate(heat, np.ones((3, 3), np.uint8))) & (heat >= self.threshold)
        iv, iu = np.nonzero(peak)
        order = np.argsort(-heat[iv, iu], kind="stable")[:max_peaks]
        iv, iu = iv[order], iu[order]
        u = iu + reg[0, iv, iu]
        v = iv + reg[1, iv, iu]
        r = np.exp(np.clip(reg[2, iv, iu], 0.0, 6.0))
        cx = ((u + 0.5) * STRIDE - 0.5 + 0.5) / s - 0.5
        cy = ((v + 0.5) * STRIDE - 0.5 + 0.5) / s - 0.5
        return Candidates(np.stack([cx + ox, cy + oy], 1), r / s, heat[iv, iu],
                          np.full(len(iv), "heatmap", dtype=object), {"work_scale": s, "offset_xy": (ox, oy)})
