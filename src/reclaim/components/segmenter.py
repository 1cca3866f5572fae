"""Inference: :class:`ComponentSegmenter` turns an RGB image into :class:`~reclaim.scene.Component` entities.

High-resolution photos are handled at a fixed internal size: the image is scaled (OpenCV
``INTER_AREA``) so that its longest side is ``internal_size``, the network predicts boxes and
28x28 mask probabilities there, and each mask is pasted back at the photo's full resolution
(:func:`paste_masks`: the box is scaled to the photo, the 28x28 probabilities are resized to the
box with bilinear interpolation and thresholded), so a 4608x3288 photo gets 4608x3288 masks
without the network ever seeing more than ``internal_size`` pixels a side. Boxes, centres and
areas come from the pasted masks.

With ``tile=True`` the photo is additionally cut into a 2x2 grid of overlapping tiles, each seen
at the internal size; detections whose centre lies in a tile's core are kept, then all are
merged with per-class mask NMS. Small parts gain resolution, at five times the cost.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelError, ShapeError
from ..scene import Component, Entities

__all__ = ["ComponentSegmenter", "Detections", "paste_masks", "round_outline", "load_model", "one_spindle"]


class Detections(dict):
    """Raw detections at full resolution.

    Keys: ``boxes`` (N, 4) float32 xyxy pixels, ``scores`` (N,), ``labels`` (N,) int64 0-based
    class indices, ``masks`` (N, H, W) bool.
    """


def round_outline(mask: np.ndarray, offset: tuple[int, int] = (0, 0), size_hw: tuple[int, int] | None = None, *,
                  max_cut: float = 0.05, tolerance_px: float = 1.0) -> np.ndarray:
    """A round part's mask cut to the ellipse fitted to its outer rim.

    A platter or a clamp is a disc, seen from above as an ellipse. Its pasted mask (28x28
    probabilities resized to a box of several hundred pixels) bleeds a few pixels over the edge
    in places, which puts it next to parts it does not touch. The rim is the mask's outline where
    it runs along its convex hull (what covers the disc, an arm or a clamp, bites into the outline
    away from the hull); the image border is left out. The mask is kept as it is when fewer than 20
    rim points remain, when the rim does not lie on the ellipse (half its points more than 2 px
    and 2 % of its size off: not a disc), or when the ellipse would cut more than ``max_cut`` of it.

    Args:
        mask: (h, w) bool crop of the mask.
        offset: (x0, y0) of the crop in the image.
        size_hw: the image's (H, W), to leave out the outline along the image border.
        max_cut: largest share of the mask the ellipse may cut off.
        tolerance_px: pixels within this of the ellipse stay (the fit's own error).
    """
    import cv2

    if mask.size == 0 or np.count_nonzero(mask) < 50:
        return mask
    m8 = np.pad(mask.astype(np.uint8), 1)
    contours, _ = cv2.findContours(m8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = np.vstack(contours)[:, 0]
    hull = np.zeros_like(m8)
    cv2.fillConvexPoly(hull, cv2.convexHull(pts), 1)
    inside = cv2.distanceTransform(hull, cv2.DIST_L2, 3)
    rim = inside[pts[:, 1], pts[:, 0]] <= 1.5
    if size_hw is not None:  # the outline along the image's border is the border, not the rim
        H, W = size_hw
        x, y = pts[:, 0] - 1 + offset[0], pts[:, 1] - 1 + offset[1]
        rim &= (x > 0) & (y > 0) & (x < W - 1) & (y < H - 1)
    if rim.sum() < 20:
        return mask
    (ex, ey), (ea, eb), angle = cv2.fitEllipse(pts[rim].astype(np.float32))
    disc = np.zeros_like(m8)
    cv2.ellipse(disc, ((ex, ey), (ea, eb), angle), 1, -1)
    # a disc's rim lies on its ellipse: half its points within 2 px and 2 % of its size (a found
    # platter's median is 1.3 % at most; a square's 5-6 %)
    off = np.where(disc > 0, cv2.distanceTransform(disc, cv2.DIST_L2, 3),
                   cv2.distanceTransform(1 - disc, cv2.DIST_L2, 3))[pts[rim, 1], pts[rim, 0]]
    if np.median(off) > 2.0 + 0.02 * min(ea, eb):
        return mask
    grow = 2.0 * tolerance_px
    disc[:] = 0
    cv2.ellipse(disc, ((ex, ey), (ea + grow, eb + grow), angle), 1, -1)
    out = mask & (disc[1:-1, 1:-1] > 0)
    n = np.count_nonzero(mask)
    return out if n - np.count_nonzero(out) <= max_cut * n else mask


def one_spindle(comps: list[Component], classes: tuple[str, ...] | list[str], *, platter: str = "platter"
                ) -> list[Component]:
    """A drive has one spindle: of the detections of ``classes`` (its clamp and hub), keep one of each.

    Every such detection proposes its centre as the spindle's place. A place's support is the
    best score of each class whose detection there (its centre within that detection's radius,
    ``sqrt(area / pi)``, of the place) and, when a ``platter`` is found, the platter's score if the
    place lies inside the platter's convex outline. At the place with the most support the best
    detection of each class is kept; the others (a clamp or hub read on the actuator's pivot
    bearing) are dropped. Parts of other classes pass through in their order.
    """
    import cv2

    cls = set(classes)
    idx = [i for i, c in enumerate(comps) if c.label in cls and c.mask is not None and c.area_px > 0]
    if len(idx) <= len({comps[i].label for i in idx}):
        return comps  # no class found twice
    xy = np.array([comps[i].center_xy for i in idx], np.float64)
    rad = np.sqrt(np.array([comps[i].area_px for i in idx], np.float64) / np.pi)
    plats = [c for c in comps if c.label == platter and c.mask is not None and c.area_px > 0]
    hull = None
    if plats:
        best = max(plats, key=lambda c: c.score)
        ys, xs = np.nonzero(best.mask)
        hull = cv2.convexHull(np.stack([xs, ys], 1).astype(np.int32))
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    near = d <= rad[None, :]  # near[p, j]: detection j lies at place p
    support = np.zeros(len(idx))
    for p in range(len(idx)):
        for lab in cls:
            sc = [comps[idx[j]].score for j in range(len(idx)) if near[p, j] and comps[idx[j]].label == lab]
            support[p] += max(sc, default=0.0)
        if hull is not None and cv2.pointPolygonTest(hull, (float(xy[p, 0]), float(xy[p, 1])), False) >= 0:
            support[p] += best.score
    p = int(np.argmax(support))
    keep = set()
    for lab in cls:
        at = [j for j in range(len(idx)) if near[p, j] and comps[idx[j]].label == lab]
        if at:
            keep.add(idx[max(at, key=lambda j: comps[idx[j]].score)])
    drop = set(idx) - keep
    return [c for i, c in enumerate(comps) if i not in drop]


def paste_masks(probs: np.ndarray, boxes_xyxy: np.ndarray, size_hw: tuple[int, int], *,
                threshold: float | np.ndarray = 0.5) -> list[tuple[np.ndarray, tuple[int, int]]]:
    """Paste (N, M, M) mask probabilities into their boxes of an image of ``size_hw``.

    As torchvision's ``paste_masks_in_image``: the M x M mask is padded by one pixel and its box
    grown by (M + 2) / M, then resized to the box (bilinear, half-pixel centres) and thresholded;
    the part outside the image is cut off. To keep memory low each mask comes back as the crop
    that holds it and its offset.

    Args:
        probs: (N, M, M) float probabilities in 0..1.
        boxes_xyxy: (N, 4) boxes in pixels of the target image.
        size_hw: (H, W) of the target image.
        threshold: probability above which a pixel belongs to the mask: one for all, or (N,) one per mask.

    Returns:
        N pairs ``(crop (h, w) bool, (x0, y0))``; place the crop at column x0, row y0.
    """
    import cv2

    H, W = size_hw
    out = []
    if len(probs) == 0:
        return out
    M = probs.shape[-1]
    scale = (M + 2.0) / M
    padded = np.pad(np.asarray(probs, np.float32), ((0, 0), (1, 1), (1, 1)))
    thr = np.broadcast_to(np.asarray(threshold, np.float64), (len(padded),))
    for p, b, t in zip(padded, np.asarray(boxes_xyxy, np.float64), thr, strict=True):
        cx, cy = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2
        hw_, hh = (b[2] - b[0]) / 2 * scale, (b[3] - b[1]) / 2 * scale
        x0, y0 = int(np.floor(cx - hw_)), int(np.floor(cy - hh))
        w = max(int(np.ceil(cx + hw_)) - x0, 1)
        h = max(int(np.ceil(cy + hh)) - y0, 1)
        m = cv2.resize(p, (w, h), interpolation=cv2.INTER_LINEAR) > t
        cx0, cy0 = max(x0, 0), max(y0, 0)
        cx1, cy1 = min(x0 + w, W), min(y0 + h, H)
        if cx1 <= cx0 or cy1 <= cy0:
            out.append((np.zeros((0, 0), bool), (0, 0)))
            continue
        out.append((np.ascontiguousarray(m[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0]), (cx0, cy0)))
    return out


def load_model(path: str | Path):
    """Build the network of a weights file and load it: (model in eval mode, model card).

    Raises:
        ModelError: the file is missing, is no component model, or does not fit the architecture.
        MissingDependencyError: torch, torchvision or timm is not installed (the ``ml`` extra).
    """
    from ..errors import require

    for mod in ("torch", "torchvision", "timm"):
        require(mod, "ml")
    from ..nn.weights import load_weights
    from .model import ARCHITECTURE, build_model

    state, card = load_weights(path)
    arch = card.get("architecture", {})
    if not isinstance(arch, dict) or arch.get("name") != ARCHITECTURE:
        raise ModelError(f"{path}: expected a {ARCHITECTURE} model card, found architecture {arch!r}")
    classes = list(card.get("classes", []))
    if not classes:
        raise ModelError(f"{path}: the model card lists no classes")
    model = build_model(len(classes), pretrained_backbone=False, **arch.get("config", {}))
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ModelError(f"{path}: the weights do not fit {ARCHITECTURE} with {len(classes)} classes ({exc})") from exc
    model.eval()
    import torch

    from ..nn.fuse import fold_batchnorm

    fold_batchnorm(model)  # batch norms folded into their convolutions: same outputs, less CPU time
    model = model.to(memory_format=torch.channels_last)  # NHWC convolutions: ~30 % less CPU time, same outputs
    return model, card


class ComponentSegmenter:
    """Component instance segmentation (Mask R-CNN, EfficientNet-Lite0 FPN) on RGB images.

    Built once (the weights load here); :meth:`segment` is then a pure function of the image.

    Args:
        config: a :class:`~reclaim.config.ComponentConfig` (defaults when None); its ``weights``
            (None = the shipped ``components`` model), thresholds, internal size and tiling apply.
        weights: a weights file, overriding ``config.weights``.
        model: an already built model and its card ``(model, card)`` (tests, training-time
            evaluation); overrides the weights.

    Attributes:
        classes: the class names the model predicts, in its order.
        version: the weights file's hash (``"untrained"`` for an in-memory model).
        card: the model card.

    Raises:
        ModelError: no weights (none shipped and none given) or unreadable ones.
    """

    def __init__(self, config: Any = None, *, weights: str | Path | None = None,
                 model: tuple[Any, dict[str, Any]] | None = None) -> None:
        from ..config import ComponentConfig

        self.config = config if config is not None else ComponentConfig()
        if model is not None:
            self.model, self.card = model
            self.version = str(self.card.get("sha256_12", "in-memory"))
        else:
            from ..nn.weights import shipped, weights_hash

            path = Path(weights or self.config.weights or shipped("components"))
            self.model, self.card = load_model(path)
            self.version = weights_hash(path)
        self.classes: tuple[str, ...] = tuple(self.card["classes"])
        card_thr = self.card.get("mask_thresholds", {}) or {}
        self._class_mask_threshold = np.array(
            [float(self.config.mask_threshold if self.config.mask_threshold is not None else card_thr.get(c, 0.5))
             for c in self.classes], np.float64)

    def mask_thresholds(self, labels: np.ndarray) -> np.ndarray:
        """The mask probability threshold of each detection (by its 0-based class index)."""
        return self._class_mask_threshold[np.asarray(labels, np.int64)] if len(labels) else np.zeros(0)

    # -- raw predictions --------------------------------------------------------------------------

    def _predict(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """Network on one image at the internal size: boxes (in ``rgb`` pixels), scores, labels, 28x28 probs."""
        import torch

        from .data import image_tensor, resize_longest

        small, s = resize_longest(rgb, int(self.config.internal_size))
        m = self.model
        was_training = m.training
        m.eval()
        try:
            with torch.inference_mode():
                images, _ = m.transform([image_tensor(small)])
                feats = m.backbone(images.tensors.contiguous(memory_format=torch.channels_last))
                proposals, _ = m.rpn(images, feats)
                det, _ = m.roi_heads(feats, proposals, images.image_sizes)
        finally:
            m.train(was_training)
        d = det[0]
        boxes = d["boxes"].numpy().astype(np.float64) / s
        probs = d["masks"][:, 0].numpy() if "masks" in d else np.zeros((0, 28, 28), np.float32)
        return boxes, d["scores"].numpy(), d["labels"].numpy() - 1, probs, s

    def detect(self, rgb: np.ndarray) -> Detections:
        """Raw detections above the score threshold with full-resolution masks (see :class:`Detections`)."""
        rgb = _check_rgb(rgb)
        H, W = rgb.shape[:2]
        cfg = self.config
        if cfg.tile:
            boxes, scores, labels, crops = self._tiled(rgb)
        else:
            boxes, scores, labels, probs, _ = self._predict(rgb)
            keep = np.flatnonzero(scores >= cfg.score_threshold)
            boxes, scores, labels = boxes[keep], scores[keep], labels[keep]
            crops = paste_masks(probs[keep], boxes, (H, W), threshold=self.mask_thresholds(labels))
            # the network's NMS compares boxes: a second, partial view of a long part (a flex
            # cable) can keep a box of its own while its mask lies inside the first one's
            kept = _mask_nms(scores, labels, crops, cfg.score_threshold, cfg.max_detections)
            boxes, scores, labels, crops = boxes[kept], scores[kept], labels[kept], [crops[i] for i in kept]
        round_names = set(cfg.round_parts)
        round_ids = {i for i, c in enumerate(self.classes) if c in round_names}
        crops = [(round_outline(c, xy, (H, W)), xy) if int(lb) in round_ids else (c, xy)
                 for (c, xy), lb in zip(crops, labels, strict=True)]
        masks = np.zeros((len(crops), H, W), bool)
        for i, (c, (x0, y0)) in enumerate(crops):
            masks[i, y0:y0 + c.shape[0], x0:x0 + c.shape[1]] = c
        return Detections(boxes=boxes.astype(np.float32), scores=scores.astype(np.float32),
                          labels=labels.astype(np.int64), masks=masks)

    def _tiled(self, rgb: np.ndarray):
        """Whole image plus a 2x2 grid of tiles (25 % overlap), merged by per-class mask NMS."""
        H, W = rgb.shape[:2]
        cfg = self.config
        parts = []
        b, sc, lb, pr, _ = self._predict(rgb)
        parts.append((b, sc, lb, paste_masks(pr, b, (H, W), threshold=self.mask_thresholds(lb))))
        th, tw = int(np.ceil(H * 0.625)), int(np.ceil(W * 0.625))
        for y0 in (0, H - th):
            for x0 in (0, W - tw):
                b, sc, lb, pr, _ = self._predict(rgb[y0:y0 + th, x0:x0 + tw])
                # keep only parts not cut by the tile border (unless the border is the image's)
                ok = ((b[:, 0] > 2) | (x0 == 0)) & ((b[:, 1] > 2) | (y0 == 0)) \
                    & ((b[:, 2] < tw - 2) | (x0 + tw >= W)) & ((b[:, 3] < th - 2) | (y0 + th >= H))
                b, sc, lb, pr = b[ok], sc[ok], lb[ok], pr[ok]
                b = b + np.array([x0, y0, x0, y0])
                parts.append((b, sc, lb, paste_masks(pr, b, (H, W), threshold=self.mask_thresholds(lb))))
        boxes = np.concatenate([p[0] for p in parts])
        scores = np.concatenate([p[1] for p in parts])
        labels = np.concatenate([p[2] for p in parts])
        crops = [c for p in parts for c in p[3]]
        kept = _mask_nms(scores, labels, crops, cfg.score_threshold, cfg.max_detections)
        return boxes[kept], scores[kept], labels[kept], [crops[i] for i in kept]

    # -- entities ---------------------------------------------------------------------------------

    def segment(self, image: Any) -> Entities:
        """Segment the components of an image.

        Args:
            image: (H, W, 3) uint8 RGB, or an :class:`~reclaim.scene.Observation` (its ``rgb``).

        Returns:
            :class:`~reclaim.scene.Entities` of :class:`~reclaim.scene.Component` sorted by score:
            ``label``, ``score``, ``bbox_xyxy`` (exclusive, of the mask), ``center_xy`` (mask
            centroid), ``mask`` (H, W) bool at full resolution and ``area_px``; ids
            ``<label>_<n>`` (``platter_0``, ``bay_0``). Empty masks are dropped, and so are classes
            outside the configured ``family`` (``"auto"`` keeps every class of the model).
        """
        from .taxonomy import TAXONOMY

        rgb = getattr(image, "rgb", image)
        det = self.detect(rgb)
        family = getattr(self.config, "family", "auto")
        allowed = None if family == "auto" else {c.name for c in TAXONOMY if family in c.families}
        out = []
        for box, score, label, mask in zip(det["boxes"], det["scores"], det["labels"], det["masks"], strict=True):
            if allowed is not None and self.classes[int(label)] not in allowed:
                continue
            x0, y0 = max(int(np.floor(box[0])) - 2, 0), max(int(np.floor(box[1])) - 2, 0)
            crop = mask[y0:int(np.ceil(box[3])) + 2, x0:int(np.ceil(box[2])) + 2]
            ys, xs = np.nonzero(crop)
            if len(xs) == 0:
                continue
            if (ys.min() == 0 and y0 > 0) or (xs.min() == 0 and x0 > 0) or \
                    ys.max() == crop.shape[0] - 1 or xs.max() == crop.shape[1] - 1:
                ys, xs = np.nonzero(mask)  # the mask spilled out of its box (rare): measure it whole
                x0 = y0 = 0
            bbox = np.array([xs.min() + x0, ys.min() + y0, xs.max() + x0 + 1, ys.max() + y0 + 1], np.float64)
            center = np.array([xs.mean() + x0, ys.mean() + y0])
            lab = self.classes[int(label)]
            n = sum(c.label == lab for c in out)
            out.append(Component(id=f"{lab}_{n}", label=lab, score=float(score),
                                 bbox_xyxy=bbox, center_xy=center, mask=mask, area_px=int(len(xs))))
        spindle = list(getattr(self.config, "one_spindle", []) or [])
        if spindle:
            kept = one_spindle(out, spindle)
            if len(kept) < len(out):  # ids stay <label>_<n> in score order
                seen: dict[str, int] = {}
                out = []
                for c in kept:
                    n = seen.get(c.label, 0)
                    seen[c.label] = n + 1
                    out.append(c if c.id == f"{c.label}_{n}" else c.replace(id=f"{c.label}_{n}"))
        return Entities(out)

    __call__ = segment


def _mask_nms(scores: np.ndarray, labels: np.ndarray, crops: list, score_threshold: float, max_detections: int,
              iou: float = 0.5) -> list[int]:
    """Per-class mask NMS: the kept indices (at most ``max_detections``), by decreasing score.

    A detection is kept unless its mask overlaps a kept one of its class by ``iou`` or more.
    """
    order = [i for i in np.argsort(-scores, kind="stable") if scores[i] >= score_threshold]
    kept: list[int] = []
    for i in order:
        if len(kept) >= max_detections:
            break
        if all(labels[j] != labels[i] or _crop_iou(crops[i], crops[j]) < iou for j in kept):
            kept.append(int(i))
    return kept


def _crop_iou(a: tuple[np.ndarray, tuple[int, int]], b: tuple[np.ndarray, tuple[int, int]]) -> float:
    (ma, (ax, ay)), (mb, (bx, by)) = a, b
    x0, y0 = max(ax, bx), max(ay, by)
    x1, y1 = min(ax + ma.shape[1], bx + mb.shape[1]), min(ay + ma.shape[0], by + mb.shape[0])
    inter = 0
    if x1 > x0 and y1 > y0:
        inter = int(np.count_nonzero(ma[y0 - ay:y1 - ay, x0 - ax:x1 - ax] & mb[y0 - by:y1 - by, x0 - bx:x1 - bx]))
    union = int(ma.sum()) + int(mb.sum()) - inter
    return inter / union if union else 0.0


def _check_rgb(rgb: Any) -> np.ndarray:
    a = np.asarray(rgb)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8 or min(a.shape[:2]) < 2:
        raise ShapeError("image", "(H, W, 3) uint8 RGB", f"{a.shape} {a.dtype}")
    return a
