"""The wire block: :class:`WireSegmenter` (UNet probability map -> mask -> wire segments).

The network sees the image at a fixed **working scale**: resized so that its longer side is
``WireConfig.work_long_side`` pixels (by default the scale written in the model's card,
``input.work_long_side``), or by ``WireConfig.work_scale`` when that is set. The training
renders are drawn at that scale. The working image is cut into overlapping tiles of
``tile_size`` (blended without seams, :mod:`reclaim.wires.tiling`), the probability map is
resized back to the input size, thresholded, and :func:`reclaim.wires.segments.wire_segments`
turns the mask into :class:`~reclaim.scene.Wire` entities.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..config import reference_scale
from ..errors import InputError, ModelError, ShapeError

__all__ = ["WireSegmenter", "working_scale", "check_rgb"]


def check_rgb(rgb: Any, name: str = "rgb") -> np.ndarray:
    """Validate an (H, W, 3) uint8 RGB image (grey (H, W) is expanded); returns it."""
    a = np.asarray(rgb)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.dtype != np.uint8 or a.shape[0] < 8 or a.shape[1] < 8:
        raise ShapeError(name, "an (H, W, 3) uint8 RGB image of at least 8x8", f"{a.shape} {a.dtype}")
    return a[..., :3]


def working_scale(shape: tuple[int, int], *, long_side: int, scale: float | None = None) -> float:
    """Factor from the input image to the working scale (``scale`` if given, else by the long side)."""
    if scale is not None:
        return float(scale)
    return float(long_side) / float(max(shape[0], shape[1]))


class WireSegmenter:
    """Wire segmentation and wire segments for one image.

    Args:
        config: a :class:`reclaim.config.WireConfig` (None = defaults). ``config.weights`` names a
            weights file; None loads the shipped ``wires`` weights.
        model: an already built torch module to use instead of loading weights (training,
            tests); ``version`` is then ``"unsaved"``.
        threads: torch CPU threads (None = leave torch's setting).

    Raises:
        ModelError: the weights are missing or do not fit the architecture.

    Example:
        >>> seg = WireSegmenter()                                     # doctest: +SKIP
        >>> wires = seg.segment(rgb)                                  # doctest: +SKIP
    """

    def __init__(self, config: Any = None, *, model: Any = None, threads: int | None = None) -> None:
        from ..config import WireConfig
        from ..errors import require

        self.config = config if config is not None else WireConfig()
        self._torch = require("torch", "ml")
        if threads is not None:
            self._torch.set_num_threads(int(threads))
        self.card: dict[str, Any] = {}
        if model is not None:
            self.model = model
            self.version = "unsaved"
        else:
            from ..nn.weights import load_weights, shipped, weights_hash
            from .model import build_unet

            path = Path(self.config.weights) if self.config.weights else shipped("wires")
            if not path.is_file():
                raise ModelError(f"{path}: no such wire weights file")
            state, self.card = load_weights(path)
            dec = tuple(self.card.get("architecture_params", {}).get("decoder_channels", ())) or None
            self.model = build_unet(pretrained=False, **({"decoder_channels": dec} if dec else {}))
            try:
                self.model.load_state_dict(state)
            except RuntimeError as exc:
                raise ModelError(f"{path}: the weights do not fit {self.card.get('architecture', 'the UNet')}: "
                                 f"{str(exc).splitlines()[0]}") from exc
            self.version = weights_hash(path)
            from ..nn.fuse import fold_batchnorm

            self.model.eval()
            fold_batchnorm(self.model)  # batch norms folded into their convolutions: same outputs, less CPU time
            # NHWC convolutions: ~20 % less CPU time for the UNet, same outputs
            self.model = self.model.to(memory_format=self._torch.channels_last)
        self.model.eval()

    @property
    def work_long_side(self) -> int:
        """The working scale's long side: the config's, else the model card's, else 640."""
        if self.config.work_long_side is not None:
            return int(self.config.work_long_side)
        return int(self.card.get("input", {}).get("work_long_side", 640))

    # -- probability --------------------------------------------------------------------------
    def _predict_tile(self, tile: np.ndarray) -> np.ndarray:
        torch = self._torch
        from ..nn.backbones import normalize

        x = torch.from_numpy(np.ascontiguousarray(normalize(tile)[None])).permute(0, 3, 1, 2)  # NCHW view, NHWC memory
        with torch.inference_mode():
            p = torch.sigmoid(self.model(x))[0, 0].numpy()
        return p

    def predict_mask(self, rgb: np.ndarray) -> np.ndarray:
        """Wire probability per pixel: (H, W) float32 in [0, 1] at the input's size.

        Args:
            rgb: (H, W, 3) uint8 RGB.
        """
        from .tiling import predict_tiled

        rgb = check_rgb(rgb)
        H, W = rgb.shape[:2]
        cfg = self.config
        s = working_scale((H, W), long_side=self.work_long_side, scale=cfg.work_scale)
        ww, wh = max(8, int(round(W * s))), max(8, int(round(H * s)))
        work = rgb if (ww, wh) == (W, H) else cv2.resize(rgb, (ww, wh), interpolation=cv2.INTER_AREA if s < 1
                                                          else cv2.INTER_LINEAR)
        prob = predict_tiled(self._predict_tile, work, tile=cfg.tile_size, overlap=cfg.tile_overlap, multiple=32)
        if (ww, wh) != (W, H):
            prob = cv2.resize(prob, (W, H), interpolation=cv2.INTER_LINEAR)
        return np.clip(prob, 0.0, 1.0).astype(np.float32)

    @staticmethod
    def kept_prob(prob: np.ndarray, wires) -> np.ndarray:
        """The probability map of what is reported: ``prob`` on the pixels of the kept segments, 0 elsewhere.

        :meth:`segment` drops components under ``min_segment_px`` and under ``min_segment_score``;
        this is the map whose threshold gives exactly the union of the segments' masks.
        """
        keep = np.zeros(np.shape(prob), bool)
        for w in wires:
            if w.mask is not None:
                keep |= np.asarray(w.mask, bool)
        return np.where(keep, prob, 0.0).astype(np.float32)

    # -- entities -------------------------------------------------------------------------------
    def segment(self, rgb: np.ndarray, *, part_edges: np.ndarray | None = None, prob: np.ndarray | None = None):
        """Wire segments of one image: :class:`~reclaim.scene.Entities` of :class:`~reclaim.scene.Wire`.

        Args:
            rgb: (H, W, 3) uint8 RGB.
            part_edges: optional (H, W) bool map of part outlines (e.g. component mask borders);
                cut points keep ``cut_clearance_px`` away from them.
            prob: a probability map from :meth:`predict_mask` to reuse (skips the network).
        """
        from .segments import wire_segments

        rgb = check_rgb(rgb)
        if prob is None:
            prob = self.predict_mask(rgb)
        elif prob.shape != rgb.shape[:2]:
            raise InputError(f"prob: expected shape {rgb.shape[:2]}, found {prob.shape}")
        cfg = self.config
        # thresholds are pixels of a reference_px image: the same framing at 4608 px keeps the same segments
        f = reference_scale(rgb.shape[:2], cfg.reference_px)
        return wire_segments(prob >= cfg.threshold, prob=prob, min_area_px=int(round(cfg.min_segment_px * f * f)),
                             cut_clearance_px=cfg.cut_clearance_px * f, part_edges=part_edges,
                             min_score=cfg.min_segment_score,
                             max_cut_points=cfg.max_cut_points)
