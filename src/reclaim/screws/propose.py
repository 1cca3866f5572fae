"""Screw candidates: circles from OpenCV's Hough gradient, and the crops the classifiers see.

The thesis' first stage: the device region is cropped (by hand or automatically), converted to
grey, median-blurred and passed to ``cv2.HoughCircles`` (``HOUGH_GRADIENT`` or
``HOUGH_GRADIENT_ALT``); every circle becomes a candidate whose square crop (the circle plus a
margin) is resized to the classifier's input.

The Hough stage runs at a working scale: the photo is scaled so that it is at most
``work_width_px`` wide, or, when the image scale is known (``mm_per_px``, from the calibration),
so that a pixel covers ``work_mm_per_px``; radii given in millimetres (``min_radius_mm``) go
through the same scale, and radii and distances in pixels (``min_radius_px``, ``max_radius_px``,
``min_dist_px``) are pixels of the working image: the same heads are looked for in a 4608 x 3288 photo
as in a 1382 x 986 one of the same framing. Candidates are reported in the full-resolution pixels of
the photo.

    >>> cands = find_candidates(rgb, ScrewConfig(), mm_per_px=0.11)   # doctest: +SKIP
    >>> crops = crop_candidates(rgb, cands.center_xy, cands.radius, size=96)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..config import ScrewConfig
from ..errors import ConfigError, ShapeError

__all__ = ["Candidates", "find_candidates", "crop_candidates", "crop_fixed_scale", "device_roi", "resolve_roi",
           "box_iou", "circle_iou", "merge_candidates"]


@dataclass
class Candidates:
    """Circular candidates, N-first arrays in full-resolution pixels.

    Attributes:
        center_xy: (N, 2) float64 circle centres (x, y).
        radius: (N,) float64 radii.
        score: (N,) float64 how strongly the source believes in it (Hough: accumulator rank in
            0..1, 1 = strongest; heatmap: peak value).
        source: (N,) str ``"hough"`` or ``"heatmap"`` (or ``"fused"``).
        meta: frame-level facts (working scale, ROI).
    """

    center_xy: np.ndarray
    radius: np.ndarray
    score: np.ndarray
    source: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.center_xy = np.asarray(self.center_xy, np.float64).reshape(-1, 2)
        n = len(self.center_xy)
        self.radius = np.asarray(self.radius, np.float64).reshape(n)
        self.score = np.asarray(self.score, np.float64).reshape(n)
        self.source = np.asarray(self.source, dtype=object).reshape(n)

    def __len__(self) -> int:
        return len(self.center_xy)

    def __getitem__(self, idx) -> Candidates:
        idx = np.asarray(idx)
        if idx.dtype != bool:
            idx = idx.astype(np.int64).reshape(-1)
        return Candidates(self.center_xy[idx], self.radius[idx], self.score[idx], self.source[idx], dict(self.meta))

    @classmethod
    def empty(cls) -> Candidates:
        return cls(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=object))

    @property
    def xyxy(self) -> np.ndarray:
        """(N, 4) boxes of the circles (x0, y0, x1, y1)."""
        c, r = self.center_xy, self.radius[:, None]
        return np.hstack([c - r, c + r])


def _grey(rgb: np.ndarray) -> np.ndarray:
    a = np.asarray(rgb)
    if a.ndim == 2:
        return a if a.dtype == np.uint8 else cv2.normalize(a, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ShapeError(f"expected an (H, W, 3) RGB image, found shape {a.shape}")
    return cv2.cvtColor(np.ascontiguousarray(a[..., :3]), cv2.COLOR_RGB2GRAY)


def device_roi(rgb: np.ndarray, *, pad: float = 0.02) -> tuple[int, int, int, int]:
    """The device's region [x0, y0, x1, y1): the box round everything unlike the image border.

    The border's pixels (Lab, lightly blurred) are the background: their median and the
    covariance of those within 2.5 robust deviations of it. Pixels whose Mahalanobis distance from
    that model lies above an Otsu threshold, opened and closed morphologically, form blobs; the box
    round every blob of 1% of the image or more (padded by ``pad`` of the image size) is the
    device, whose frame, bay and parts often fall apart into several blobs. Falls back to the whole
    image when no blob reaches 5%.
    """
    H, W = rgb.shape[:2]
    s = min(1.0, 512.0 / max(H, W))
    small = cv2.resize(rgb, (max(8, round(W * s)), max(8, round(H * s))), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(np.ascontiguousarray(small[..., :3]), (0, 0), 2.0)
    lab = cv2.cvtColor(small, cv2.COLOR_RGB2LAB).astype(np.float32)
    b = max(2, int(0.02 * min(small.shape[:2])))
    border = np.concatenate([lab[:b].reshape(-1, 3), lab[-b:].reshape(-1, 3),
                             lab[:, :b].reshape(-1, 3), lab[:, -b:].reshape(-1, 3)])
    med = np.median(border, axis=0)
    spread = 1.4826 * np.median(np.abs(border - med), axis=0) + 1.0
    core = border[(np.abs(border - med) <= 2.5 * spread).all(axis=1)]  # the table, not the device on it
    cov = (np.cov(core.T) if len(core) > 3 else np.diag(spread ** 2)) + 4.0 * np.eye(3)
    d = lab.reshape(-1, 3) - med
    dist = np.sqrt(np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)).reshape(lab.shape[:2])
    d8 = np.clip(dist * (255.0 / max(float(np.percentile(dist, 99)), 1e-6)), 0, 255).astype(np.uint8)
    _, fg = cv2.threshold(d8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)))
    fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9)))
    blobs, _ = cv2.findContours(fg, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    areas = [cv2.contourArea(c) for c in blobs]
    if not blobs or max(areas) < 0.05 * fg.size:
        return 0, 0, W, H
    x, y, w, h = cv2.boundingRect(np.concatenate([c for c, a in zip(blobs, areas, strict=True) if a >= 0.01 * fg.size]))
    px, py = pad * W, pad * H
    return (max(0, int((x / s) - px)), max(0, int((y / s) - py)),
            min(W, int(math.ceil((x + w) / s + px))), min(H, int(math.ceil((y + h) / s + py))))


def resolve_roi(rgb: np.ndarray, cfg: ScrewConfig, roi_xyxy: tuple[float, float, float, float] | None = None
                ) -> tuple[int, int, int, int]:
    """The device region the candidates are looked for in, as whole pixels inside the photo:
    ``roi_xyxy``, else ``cfg.roi_xyxy``, else :func:`device_roi` (``cfg.auto_roi``), else the photo.
    """
    H, W = np.asarray(rgb).shape[:2]
    roi = roi_xyxy if roi_xyxy is not None else cfg.roi_xyxy
    if roi is None:
        roi = device_roi(rgb) if cfg.auto_roi and np.asarray(rgb).ndim == 3 else (0, 0, W, H)
    return (max(0, int(roi[0])), max(0, int(roi[1])),
            min(W, int(math.ceil(roi[2]))), min(H, int(math.ceil(roi[3]))))


def _work_scale(W: int, cfg: ScrewConfig, mm_per_px: float | None) -> float:
    if mm_per_px is not None and mm_per_px > 0 and cfg.work_mm_per_px:
        return min(1.0, mm_per_px / cfg.work_mm_per_px)
    return min(1.0, cfg.work_width_px / max(W, 1))


def find_candidates(rgb: np.ndarray, cfg: ScrewConfig | None = None, *, mm_per_px: float | None = None,
                    roi_xyxy: tuple[float, float, float, float] | None = None) -> Candidates:
    """Hough circles in the device region, in full-resolution pixels.

    Args:
        rgb: (H, W, 3) uint8 RGB (or grey) photo.
        cfg: the screw configuration (Hough method and parameters, radius range, ROI).
        mm_per_px: the image scale on the device, from the calibration; sets the working scale and
            converts ``min_radius_mm``/``max_radius_mm``.
        roi_xyxy: device region; overrides ``cfg.roi_xyxy`` and the automatic region.

    Returns:
        The candidates, strongest first (OpenCV returns them by accumulator votes).
    """
    cfg = cfg or ScrewConfig()
    W = np.asarray(rgb).shape[1]
    x0, y0, x1, y1 = resolve_roi(rgb, cfg, roi_xyxy)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return Candidates.empty()
    s = _work_scale(W, cfg, mm_per_px)
    grey = _grey(np.asarray(rgb)[y0:y1, x0:x1])
    if s < 1.0:
        grey = cv2.resize(grey, (max(8, round(grey.shape[1] * s)), max(8, round(grey.shape[0] * s))),
                          interpolation=cv2.INTER_AREA)
    k = int(cfg.blur_ksize) | 1
    if k > 1:
        grey = cv2.medianBlur(grey, k)
    # the radius range and the centre distance in pixels are pixels of the working image (whose scale
    # is the same whatever the photo's resolution), so a 4608 px photo keeps the heads a 1382 px one has
    rmin_w, rmax_w = float(cfg.min_radius_px), float(cfg.max_radius_px)
    if mm_per_px:
        if cfg.min_radius_mm is not None:
            rmin_w = cfg.min_radius_mm / mm_per_px * s
        if cfg.max_radius_mm is not None:
            rmax_w = cfg.max_radius_mm / mm_per_px * s
    rmin_w, rmax_w = max(1, int(round(rmin_w))), max(2, int(round(rmax_w)))
    if cfg.hough_method == "gradient_alt":
        method, p1, p2 = cv2.HOUGH_GRADIENT_ALT, cfg.param1 or 150.0, cfg.param2 or 0.7
        if p2 >= 1:
            raise ConfigError(f"screws.param2: HOUGH_GRADIENT_ALT wants a circle perfectness below 1, found {p2}")
    else:
        method, p1, p2 = cv2.HOUGH_GRADIENT, cfg.param1 or 100.0, cfg.param2 or 30.0
    circles = cv2.HoughCircles(grey, method, dp=cfg.dp, minDist=max(1.0, float(cfg.min_dist_px)),
                               param1=p1, param2=p2, minRadius=rmin_w, maxRadius=rmax_w)
    meta = {"work_scale": s, "roi_xyxy": [x0, y0, x1, y1], "radius_range_px": [rmin_w / s, rmax_w / s]}
    if circles is None or len(circles) == 0:
        out = Candidates.empty()
        out.meta = meta
        return out
    c = circles.reshape(-1, circles.shape[-1])[: cfg.max_candidates]
    # pixel-centre convention: a work pixel i covers full-res [i/s, (i+1)/s)
    centers = (c[:, :2] + 0.5) / s - 0.5 + np.array([x0, y0])
    radii = c[:, 2] / s
    n = len(c)
    score = 1.0 - np.arange(n) / max(n, 1)
    return Candidates(centers, radii, score, np.full(n, "hough", dtype=object), meta)


def crop_candidates(rgb: np.ndarray, center_xy: np.ndarray, radius: np.ndarray, *, size: int = 96,
                    margin: float = 0.25) -> np.ndarray:
    """(N, size, size, 3) uint8 crops: each circle plus ``margin`` of its radius, resized.

    One affine warp per crop straight from the full-resolution photo (area-like filtering through a
    pre-blur when shrinking a lot), borders reflected.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim == 2:
        rgb = np.repeat(rgb[..., None], 3, axis=2)
    rgb = np.ascontiguousarray(rgb[..., :3])
    centers = np.asarray(center_xy, np.float64).reshape(-1, 2)
    radii = np.asarray(radius, np.float64).reshape(-1)
    out = np.empty((len(centers), size, size, 3), np.uint8)
    for i, ((cx, cy), r) in enumerate(zip(centers, radii, strict=True)):
        half = max(1.0, r * (1.0 + margin))
        sc = size / (2.0 * half)  # output px per input px
        src = rgb
        if sc < 0.5:  # shrink a lot: smooth first (on the crop's neighbourhood only) against aliasing
            x0, y0 = int(max(0, cx - half - 2)), int(max(0, cy - half - 2))
            x1, y1 = int(min(rgb.shape[1], cx + half + 3)), int(min(rgb.shape[0], cy + half + 3))
            sig = 0.5 / sc * 0.5
            patch = cv2.GaussianBlur(rgb[y0:y1, x0:x1], (0, 0), sig) if x1 > x0 and y1 > y0 else rgb[:1, :1]
            src, cx, cy = patch, cx - x0, cy - y0
        # the crop spans [cx - half, cx + half] (pixel j covers [j - .5, j + .5]); output pixel u
        # covers [u - .5, u + .5] of [-.5, size - .5]: u = sc * (x - cx + half) - .5
        M = np.array([[sc, 0.0, (half - cx) * sc - 0.5], [0.0, sc, (half - cy) * sc - 0.5]])
        out[i] = cv2.warpAffine(src, M, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return out


def crop_fixed_scale(rgb: np.ndarray, center_xy: np.ndarray, mm_per_px: float | np.ndarray, *, window_mm: float,
                     size: int) -> np.ndarray:
    """(N, size, size, 3) uint8 crops of ``window_mm`` x ``window_mm`` millimetres around each centre.

    Every crop has the same scale (``window_mm / size`` mm per crop pixel) whatever the screw's
    radius, so a recess's absolute size shows in the crop: a T8 and a T9 (2.31 and 2.50 mm point
    to point) look the same shape and differ only there. ``mm_per_px`` is one scale for the whole
    image or one per centre (each head's own scale, from its height above the table).
    """
    n = len(np.asarray(center_xy).reshape(-1, 2))
    mpp = np.asarray(mm_per_px if mm_per_px is not None else np.nan, np.float64)
    if mpp.ndim > 1 or (mpp.ndim == 1 and len(mpp) != n) or not (np.isfinite(mpp) & (mpp > 0)).all():
        raise ValueError(f"crop_fixed_scale: needs the image scale (one positive value, or one per centre), "
                         f"found mm_per_px={mm_per_px!r}")
    half = np.broadcast_to(window_mm / 2.0 / mpp, (n,)).astype(np.float64)
    return crop_candidates(rgb, center_xy, half, size=size, margin=0.0)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) IoU of xyxy boxes."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-12)


def circle_iou(a_xy: np.ndarray, a_r: np.ndarray, b_xy: np.ndarray, b_r: np.ndarray) -> np.ndarray:
    """(N, M) IoU of the circles' bounding boxes (the VOC criterion the thesis' AP uses)."""
    a_xy, b_xy = np.asarray(a_xy, float).reshape(-1, 2), np.asarray(b_xy, float).reshape(-1, 2)
    a_r, b_r = np.asarray(a_r, float).reshape(-1, 1), np.asarray(b_r, float).reshape(-1, 1)
    return box_iou(np.hstack([a_xy - a_r, a_xy + a_r]), np.hstack([b_xy - b_r, b_xy + b_r]))


def merge_candidates(first: Candidates, second: Candidates, *, iou: float = 0.5) -> Candidates:
    """Union of two candidate sets: a circle of ``second`` overlapping one of ``first`` by more than
    ``iou`` is dropped (``first`` wins); the others are appended. Sources are kept per candidate.
    """
    if len(second) == 0:
        return first
    if len(first) == 0:
        return second
    ov = circle_iou(second.center_xy, second.radius, first.center_xy, first.radius).max(axis=1)
    keep = second[ov <= iou]
    return Candidates(np.vstack([first.center_xy, keep.center_xy]), np.concatenate([first.radius, keep.radius]),
                      np.concatenate([first.score, keep.score]), np.concatenate([first.source, keep.source]),
                      dict(first.meta))
