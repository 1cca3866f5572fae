"""Overlay pictures: parts, screws with their type, wires with cut points, gaps, and a legend.

Drawing is OpenCV on an RGB copy of the image; sizes (line widths, font) scale with the image so
a 4608x3288 photo and a 460x330 thumbnail both read well.
"""

from __future__ import annotations

import colorsys
import hashlib

import cv2
import numpy as np

from ..scene import Scene

__all__ = ["draw_overlay", "label_color"]

_FIXED = {
    "screw": (255, 215, 0), "artefact": (160, 160, 160), "wire": (255, 64, 200), "gap": (0, 230, 255),
    "platter": (70, 130, 255), "magnet": (230, 60, 60), "bay": (120, 120, 120), "pcb": (40, 180, 80),
    "rw_head": (255, 140, 0), "fpc": (200, 120, 255), "spindle_hub": (255, 255, 90), "platters_clamp": (0, 200, 200),
    "lid": (180, 180, 220), "head_contacts": (255, 90, 160), "top_dumper": (150, 90, 40),
}


def label_color(label: str) -> tuple[int, int, int]:
    """A stable RGB colour per label (fixed for the known classes, hashed otherwise)."""
    if label in _FIXED:
        return _FIXED[label]
    h = int(hashlib.sha1(label.encode()).hexdigest()[:6], 16) / 0xFFFFFF
    r, g, b = colorsys.hsv_to_rgb(h, 0.75, 0.95)
    return int(r * 255), int(g * 255), int(b * 255)


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, color, thick: int) -> None:
    """Text on a dark box, so it reads on any background."""
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
    x, y = org
    cv2.rectangle(img, (x - 1, y - th - 2), (x + tw + 1, y + base), (0, 0, 0), -1)
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, thick, cv2.LINE_AA)


def _label_anchor(mask: np.ndarray) -> tuple[int, int] | None:
    """The point deepest inside a mask (its distance transform's maximum): where its name reads as its own."""
    if not mask.any():
        return None
    m = np.pad(mask.astype(np.uint8), 1)  # the picture's edge counts as the part's edge
    d = cv2.distanceTransform(m, cv2.DIST_L2, 3)
    y, x = np.unravel_index(int(np.argmax(d)), d.shape)
    return int(x) - 1, int(y) - 1


def _place(placed: list[tuple[int, int, int, int]], text: str, at: tuple[int, int], scale: float, thick: int,
           size_wh: tuple[int, int]) -> tuple[int, int]:
    """Text origin for ``text`` centred on ``at``, moved up or down a line at a time (up to four) off the
    labels already ``placed`` (their boxes; the new one is appended) and kept inside the picture.
    """
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
    W, H = size_wh
    x = int(min(max(1, at[0] - tw // 2), max(1, W - tw - 2)))
    step = th + base + 4
    best = None
    for k in (0, 1, -1, 2, -2, 3, -3, 4, -4):
        y = int(min(max(th + 2, at[1] + th // 2 + k * step), H - base - 1))
        box = (x - 1, y - th - 2, x + tw + 1, y + base)
        if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
            best = (x, y, box)
            break
    if best is None:  # crowded: where it was meant to go
        y = int(min(max(th + 2, at[1] + th // 2), H - base - 1))
        best = (x, y, (x - 1, y - th - 2, x + tw + 1, y + base))
    placed.append(best[2])
    return best[0], best[1]


def draw_overlay(rgb: np.ndarray, scene: Scene, *, gap_outlines_px: dict[str, np.ndarray] | None = None,
                 alpha: float = 0.35, legend: bool = True, max_side: int | None = 2000) -> np.ndarray:
    """Draw a scene over its image.

    Args:
        rgb: (H, W, 3) uint8 RGB image the scene's pixel geometry refers to.
        scene: what to draw.
        gap_outlines_px: per gap id, its opening outline in image pixels (K, 2).
        alpha: opacity of the part masks.
        legend: add a legend box with the labels drawn and their counts.
        max_side: downscale the picture so its longest side is at most this (None = full size).

    Returns:
        (h, w + legend width, 3) uint8 RGB picture; the image part keeps its (scaled) size.
    """
    img = np.ascontiguousarray(rgb, dtype=np.uint8).copy()
    h, w = img.shape[:2]
    s = 1.0 if max_side is None else min(1.0, max_side / max(h, w))
    if s < 1.0:
        img = cv2.resize(img, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)
    H, W = img.shape[:2]
    unit = max(1.0, max(H, W) / 1000.0)
    thick = max(1, int(round(2 * unit)))
    font = 0.45 * unit
    counts: dict[str, int] = {}

    color_layer = img.copy()
    masks = []  # each component's mask at the picture's size, scaled once
    for c in scene.components:
        counts[c.label] = counts.get(c.label, 0) + 1
        m = None
        if c.mask is not None:
            m = c.mask if s == 1.0 else cv2.resize(c.mask.astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST) > 0
            color_layer[m] = label_color(c.label)
        masks.append(m)
    img = cv2.addWeighted(color_layer, alpha, img, 1 - alpha, 0)
    # the screws' rings and type names, which part names keep off
    free = np.ones((H, W), np.uint8)
    placed: list[tuple[int, int, int, int]] = []
    for sc in scene.screws:
        cx, cy = sc.center_xy * s
        r = max(2, int(round(sc.radius_px * s)))
        cv2.circle(free, (int(round(cx)), int(round(cy))), r + thick + 2, 0, -1)
        if sc.label != "artefact":
            (tw, th), base = cv2.getTextSize(sc.head_type or "?", cv2.FONT_HERSHEY_SIMPLEX, font, max(1, thick // 2))
            x, y = int(cx + r + 2), int(cy)
            placed.append((x - 1, y - th - 2, x + tw + 1, y + base))
    free_px = free.astype(bool)
    names = []
    for c, m in zip(scene.components, masks, strict=True):
        col = label_color(c.label)
        if m is not None:
            contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(img, contours, -1, col, thick, cv2.LINE_AA)
        # the name where the part is widest (a bbox corner may lie on another part: the head arm's on the clamp),
        # off its screws
        at = None
        if m is not None:
            at = _label_anchor(m & free_px) or _label_anchor(m)
        if at is None:
            x0, y0 = (c.bbox_xyxy[:2] * s).astype(int)
            at = (int(x0) + 2, int(y0) + int(14 * unit))
        names.append((f"{c.id} {c.score:.2f}", at, col))
    for sc in scene.screws:
        key = "artefact" if sc.label == "artefact" else "screw"
        col = label_color(key)
        counts[key] = counts.get(key, 0) + 1
        cx, cy = sc.center_xy * s
        r = max(2, int(round(sc.radius_px * s)))
        cv2.circle(img, (int(round(cx)), int(round(cy))), r, col, thick, cv2.LINE_AA)
        if key == "screw":
            _text(img, sc.head_type or "?", (int(cx + r + 2), int(cy)), font, col, max(1, thick // 2))
    for wi in scene.wires:
        col = label_color("wire")
        counts["wire"] = counts.get("wire", 0) + 1
        for p in wi.polylines:
            if len(p) >= 2:
                cv2.polylines(img, [np.round(p * s * 4).astype(np.int32)], False, col, thick, cv2.LINE_AA, shift=2)
        for x, y in wi.cut_points_xy:
            c = (int(round(x * s)), int(round(y * s)))
            cv2.drawMarker(img, c, (255, 255, 255), cv2.MARKER_TILTED_CROSS, int(14 * unit), thick + 1, cv2.LINE_AA)
            cv2.drawMarker(img, c, col, cv2.MARKER_TILTED_CROSS, int(12 * unit), thick, cv2.LINE_AA)
    for g in scene.gaps:
        poly = (gap_outlines_px or {}).get(g.id)
        if poly is None or len(poly) < 2:
            continue
        col = label_color("gap")
        counts["gap"] = counts.get("gap", 0) + 1
        pts = np.round(np.asarray(poly) * s * 4).astype(np.int32)
        cv2.polylines(img, [pts], True, col, thick, cv2.LINE_AA, shift=2)
        cx, cy = np.asarray(poly).mean(axis=0) * s
        _text(img, f"{g.id} {g.volume_cm3:.1f}cm3", (int(cx), int(cy)), font, col, max(1, thick // 2))
    for text, at, col in names:  # part names last, over everything else, off each other and the screw names
        _text(img, text, _place(placed, text, at, font, max(1, thick // 2), (W, H)), font, col, max(1, thick // 2))
    if legend and counts:  # a panel to the right of the picture, never over it
        rows = sorted(counts.items())
        lh = int(22 * unit)
        panel = np.full((H, int(190 * unit), 3), 24, np.uint8)
        for k, (label, n) in enumerate(rows[: max(1, (H - 8) // lh)]):
            y = 8 + lh * (k + 1)
            cv2.rectangle(panel, (10, y - int(13 * unit)), (10 + int(13 * unit), y), label_color(label), -1)
            cv2.putText(panel, f"{label} x{n}", (18 + int(14 * unit), y), cv2.FONT_HERSHEY_SIMPLEX, font * 1.1,
                        (235, 235, 235), max(1, thick // 2), cv2.LINE_AA)
        img = np.concatenate([img, panel], axis=1)
    return img
