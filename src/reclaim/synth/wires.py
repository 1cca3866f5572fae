"""Wire scenes: flexible cables drawn as height-field tubes into the 2.5-D canvas, with distractors.

Wires are layers of the same z-buffer canvas the drive renderer uses (:class:`~reclaim.synth.scene2d.Canvas`),
so their shading, shadows, occlusion and crossings follow from the heights:

* **Wires**: tubes 1-6 mm thick along smooth random paths (with loops, tangles, bundles of
  parallel cores, paths that enter and leave the image), in any cable colour, sometimes the
  colour of what lies under them; a wire either drapes over what is below it or is tucked low,
  so that higher parts hide it. Connectors (plastic blocks) sit at some of the ends.
* **Distractors** (not wire): flex ribbons (flat polyimide bands with traces), copper or nickel
  heat pipes with flattened ends and aluminium fin stacks, PCB traces, and plain clutter.
* **Bases**: ``"hdd"`` (a rendered hard drive from :mod:`reclaim.synth.hdd`), ``"background"``
  (a table, mat, steel sheet, cloth or paper, with clutter) and ``"gpu"`` (a graphics-card-like
  board with chips, traces, heat pipes and fins, for the heat-pipe false-positive test).

The wire mask is exact: the pixels where a wire layer is the top surface.

Example:
    >>> rgb, wire, distractor, meta = render_wire_scene(np.random.default_rng(0), size=(256, 192))
    >>> rgb.shape, wire.dtype, wire.shape == distractor.shape
    ((192, 256, 3), dtype('bool'), True)
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from .materials import (
    BACKGROUNDS,
    background,
    material_patch,
    random_camera,
    random_lighting,
    room_environment,
    shade,
    value_noise,
)
from .scene2d import NEG, Canvas, Layer, Projector

__all__ = ["render_wire_scene", "WIRE_BASES", "CABLE_COLOURS", "wire_path"]

WIRE_BASES = ("hdd", "background", "gpu")

#: display-space RGB of common cable insulation
CABLE_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.05, 0.05, 0.05), (0.08, 0.08, 0.09), (0.75, 0.10, 0.08), (0.85, 0.85, 0.82), (0.45, 0.46, 0.48),
    (0.10, 0.22, 0.60), (0.90, 0.78, 0.12), (0.15, 0.50, 0.20), (0.90, 0.45, 0.08), (0.40, 0.24, 0.12),
    (0.55, 0.20, 0.55), (0.65, 0.80, 0.55), (0.80, 0.45, 0.45), (0.45, 0.70, 0.60), (0.80, 0.80, 0.45),
)

_SHIFT = 4
_ONE = 1 << _SHIFT


# ------------------------------------------------------------------------------------------
# paths
# ------------------------------------------------------------------------------------------


def _smooth_noise_1d(rng: np.random.Generator, n: int, corr: float) -> np.ndarray:
    """Unit-ish smooth noise of ``n`` samples with correlation length ``corr`` samples."""
    k = max(2, int(n / max(corr, 1.0)) + 3)
    knots = rng.standard_normal(k)
    return np.interp(np.linspace(0, k - 1, n), np.arange(k), knots)


def wire_path(rng: np.random.Generator, *, start_xy: tuple[float, float], heading: float, length_px: float,
              px_per_mm: float, step_px: float = 1.5, curliness: float = 1.0, loops: int = 0,
              bias: float = 1.0) -> np.ndarray:
    """A smooth random centreline: heading integrated from smooth curvature noise, plus loops.

    Args:
        rng: random generator.
        start_xy: first point (x, y) pixels (may lie outside the image).
        heading: initial direction (radians, image axes).
        length_px: arc length in pixels.
        px_per_mm: image scale (curvature has a physical size: bends of 10-80 mm radius).
        step_px: spacing of the points.
        curliness: scales the curvature noise.
        loops: number of full loops (radius 4-15 mm) inserted at random places.
        bias: scales a constant curvature (a wire's set, 0 = none).

    Returns:
        (N, 2) float64 points (x, y) pixels, spaced ``step_px`` apart.
    """
    n = max(2, int(length_px / step_px))
    corr = rng.uniform(15, 60) * px_per_mm / step_px
    kappa = _smooth_noise_1d(rng, n, corr) * curliness / (rng.uniform(12, 60) * px_per_mm)
    kappa += bias * rng.normal(0, 0.3) / (60 * px_per_mm)
    for _ in range(loops):
        r = rng.uniform(4, 15) * px_per_mm
        m = int(2 * math.pi * r / step_px)
        i = int(rng.integers(0, max(1, n - m)))
        kappa[i:i + m] += rng.choice([-1.0, 1.0]) / r
    theta = heading + np.cumsum(kappa * step_px)
    xy = np.empty((n, 2))
    xy[:, 0] = start_xy[0] + np.cumsum(np.cos(theta)) * step_px
    xy[:, 1] = start_xy[1] + np.cumsum(np.sin(theta)) * step_px
    return xy


def _start(rng: np.random.Generator, W: int, H: int) -> tuple[tuple[float, float], float, bool]:
    """A start point and heading: inside the image, or on/beyond its border heading inward."""
    if rng.random() < 0.55:
        side = int(rng.integers(0, 4))
        m = 10.0
        if side == 0:
            p, h = (rng.uniform(0, W), -m), math.pi / 2
        elif side == 1:
            p, h = (W + m, rng.uniform(0, H)), math.pi
        elif side == 2:
            p, h = (rng.uniform(0, W), H + m), -math.pi / 2
        else:
            p, h = (-m, rng.uniform(0, H)), 0.0
        return p, h + rng.normal(0, 0.5), False
    return (rng.uniform(0.1, 0.9) * W, rng.uniform(0.1, 0.9) * H), rng.uniform(-math.pi, math.pi), True


# ------------------------------------------------------------------------------------------
# rasterising
# ------------------------------------------------------------------------------------------


def _patch_box(pts: np.ndarray, pad: float, W: int, H: int) -> tuple[int, int, int, int] | None:
    x0 = max(0, int(math.floor(pts[:, 0].min() - pad)))
    y0 = max(0, int(math.floor(pts[:, 1].min() - pad)))
    x1 = min(W, int(math.ceil(pts[:, 0].max() + pad)) + 1)
    y1 = min(H, int(math.ceil(pts[:, 1].max() + pad)) + 1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return x0, y0, x1, y1


def _centre_distance(pts: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """(h, w) float32 distance (px) of each patch pixel centre to the polyline ``pts``."""
    x0, y0, x1, y1 = box
    line = np.full((y1 - y0, x1 - x0), 255, np.uint8)
    q = np.round((pts - np.array([x0 + 0.5, y0 + 0.5])) * _ONE).astype(np.int32)
    cv2.polylines(line, [q], False, 0, 1, cv2.LINE_8, _SHIFT)
    return cv2.distanceTransform(line, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def _base_height(canvas: Canvas, box: tuple[int, int, int, int], r_px: float, mode: str,
                 low_m: float) -> np.ndarray:
    """Height (m) the tube rests on: draped over what lies below, or tucked low at ``low_m``."""
    x0, y0, x1, y1 = box
    if mode == "tucked":
        return np.full((y1 - y0, x1 - x0), np.float32(low_m))
    k = max(3, int(2 * r_px) | 1)
    under = canvas.height[y0:y1, x0:x1]
    top = cv2.dilate(under, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return cv2.GaussianBlur(top, (0, 0), max(1.0, r_px))


def _tube_layer(canvas: Canvas, rng: np.random.Generator, pts: np.ndarray, *, name: str, label: str, kind: str,
                r_px: float, colour: np.ndarray, gloss: float, mode: str = "drape", low_m: float = 0.0,
                flat: float = 0.0, lift_m: float = 0.0, texture: float = 0.04,
                meta: dict[str, Any] | None = None) -> Layer | None:
    """A round (or, with ``flat`` > 0, flattened) tube of radius ``r_px`` along ``pts``."""
    H, W = canvas.shape
    box = _patch_box(pts, r_px + 2, W, H)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    d = _centre_distance(pts, box)
    inside = d <= r_px
    if not inside.any():
        return None
    ppm = canvas.proj.px_per_mm(0.0)
    r_m = r_px / ppm * 1e-3
    u = np.clip(d / np.float32(r_px), 0.0, 1.0)
    prof = np.sqrt(np.maximum(0.0, 1.0 - u * u)) if flat <= 0 else np.minimum(1.0, (1.0 - u) / max(flat, 1e-3))
    base = _base_height(canvas, box, r_px, mode, low_m) + np.float32(lift_m)
    height = np.where(inside, base + np.float32(r_m) * (0.4 + 0.6 * prof), np.float32(NEG)).astype(np.float32)
    h, w = height.shape
    tone = 1.0 + texture * value_noise(rng, h, w, cell=max(2.0, 1.5 * ppm), octaves=2)
    albedo = np.clip(colour[None, None, :] * tone[..., None], 0, 1).astype(np.float32)
    g = np.full((h, w), np.float32(gloss))
    m = np.full((h, w), np.float32(0.03))
    layer = Layer(name, label, kind, x0, y0, height, albedo, g, m, dict(meta or {}))
    canvas.add(layer)
    return layer


def _poly_layer(canvas: Canvas, rng: np.random.Generator, poly_px: np.ndarray, *, name: str, kind: str,
                material: str, height_m: float | np.ndarray, colour: tuple[float, float, float] | None = None,
                add: bool = True) -> Layer | None:
    """A flat-topped polygon (connector, clutter, chip, fin, board) at ``height_m``."""
    H, W = canvas.shape
    box = _patch_box(poly_px, 1, W, H)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    m = np.zeros((y1 - y0, x1 - x0), np.uint8)
    q = np.round((poly_px - np.array([x0 + 0.5, y0 + 0.5])) * _ONE).astype(np.int32)
    cv2.fillPoly(m, [q], 1, cv2.LINE_8, _SHIFT)
    if not m.any():
        return None
    h, w = m.shape
    hm = np.broadcast_to(np.asarray(height_m, np.float32), (h, w))
    height = np.where(m > 0, hm, np.float32(NEG)).astype(np.float32)
    a, g, mi = material_patch(rng, material, h, w, px_per_mm=canvas.proj.px_per_mm(0.0), color=colour,
                              angle_rad=float(rng.uniform(0, math.pi)))
    layer = Layer(name, "", kind, x0, y0, height, a, g, mi, {})
    if add:
        canvas.add(layer)
    return layer


def _oriented_rect(c: np.ndarray, direction: float, length: float, width: float) -> np.ndarray:
    u = np.array([math.cos(direction), math.sin(direction)])
    v = np.array([-u[1], u[0]])
    hl, hw = length / 2, width / 2
    return np.array([c - u * hl - v * hw, c + u * hl - v * hw, c + u * hl + v * hw, c - u * hl + v * hw])


# ------------------------------------------------------------------------------------------
# wires
# ------------------------------------------------------------------------------------------


def _wire_colour(rng: np.random.Generator, canvas: Canvas, pts: np.ndarray) -> np.ndarray:
    """A cable colour; sometimes (camouflage) the colour of the surface under the wire."""
    H, W = canvas.shape
    if rng.random() < 0.2:
        ij = np.round(pts[:: max(1, len(pts) // 50)]).astype(int)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < W) & (ij[:, 1] >= 0) & (ij[:, 1] < H)
        if ok.any():
            c = canvas.albedo[ij[ok, 1], ij[ok, 0]].mean(axis=0)
            return np.clip(c * rng.uniform(0.85, 1.15, 3), 0, 1).astype(np.float32)
    c = np.asarray(CABLE_COLOURS[int(rng.integers(0, len(CABLE_COLOURS)))], np.float32)
    if rng.random() < 0.4:
        c = rng.uniform(0.03, 0.95, 3).astype(np.float32)
    return np.clip(c * rng.uniform(0.8, 1.15), 0, 1).astype(np.float32)


def _add_wires(canvas: Canvas, rng: np.random.Generator, n: int, *, ppm: float, low_m: float,
               thick_mm: tuple[float, float]) -> tuple[list[int], list[dict[str, Any]]]:
    H, W = canvas.shape
    idx, info = [], []
    diag = math.hypot(W, H)
    k = 0
    for _ in range(n):
        start, heading, inside = _start(rng, W, H)
        length = rng.uniform(0.3, 1.4) * diag
        taut = rng.random() < 0.3  # pulled straight (heat pipes are straight too: the model must not rely on bends)
        loops = 0 if taut else int(rng.choice([0, 0, 1, 1, 2, 3]))
        curl = float(rng.uniform(0.02, 0.15) if taut else rng.uniform(0.3, 2.0))
        path = wire_path(rng, start_xy=start, heading=heading, length_px=length, px_per_mm=ppm, curliness=curl,
                         loops=loops, bias=0.0 if taut else 1.0)
        cores = 1 if rng.random() < 0.75 else int(rng.integers(2, 5))
        r_mm = rng.uniform(*thick_mm) / 2 if cores == 1 else rng.uniform(0.5, 1.2)
        r_px = max(0.7, r_mm * ppm)
        mode = "tucked" if rng.random() < 0.25 else "drape"
        gloss = float(rng.uniform(0.1, 0.7))
        # the normal to the path, for the parallel cores of a bundle
        tang = np.gradient(path, axis=0)
        tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-9)
        nrm = np.stack([-tang[:, 1], tang[:, 0]], axis=1)
        for c in range(cores):
            off = (c - (cores - 1) / 2) * 2.0 * r_px * 1.02
            pts = path + nrm * off
            layer = _tube_layer(canvas, rng, pts, name=f"wire_{k}", label="wire", kind="wire", r_px=r_px,
                                colour=_wire_colour(rng, canvas, pts), gloss=gloss, mode=mode, low_m=low_m,
                                meta={"radius_px": r_px})
            if layer is not None:
                idx.append(len(canvas.layers) - 1)
                info.append({"id": f"wire_{k}", "radius_px": float(r_px), "centreline_xy": pts.tolist(),
                             "cores": cores, "mode": mode})
                k += 1
        # connectors at the ends that lie in the image
        for end, sgn in ((path[0], -1.0), (path[-1], 1.0)):
            if not (0 <= end[0] < W and 0 <= end[1] < H) or rng.random() < 0.4:
                continue
            j = 0 if sgn < 0 else len(path) - 1
            d = math.atan2(tang[j, 1], tang[j, 0])
            ln = rng.uniform(5, 14) * ppm
            wd = max(cores * 2 * r_px * 1.3, rng.uniform(4, 12) * ppm)
            c = end + sgn * np.array([math.cos(d), math.sin(d)]) * (ln / 2 - r_px)
            hgt = float(canvas.height[int(end[1]), int(end[0])]) + (2 * r_mm + rng.uniform(0.5, 3)) * 1e-3
            _poly_layer(canvas, rng, _oriented_rect(c, d, ln, wd), name=f"connector_{k}", kind="connector",
                        material=str(rng.choice(["white_plastic", "black_plastic", "glossy_plastic"])),
                        height_m=hgt)
    return idx, info


# ------------------------------------------------------------------------------------------
# distractors
# ------------------------------------------------------------------------------------------


def _add_ribbon(canvas: Canvas, rng: np.random.Generator, ppm: float, name: str) -> int | None:
    """A flex ribbon: a flat band 5-20 mm wide with traces, sharp edges (not a wire)."""
    H, W = canvas.shape
    start, heading, _ = _start(rng, W, H)
    path = wire_path(rng, start_xy=start, heading=heading, length_px=rng.uniform(0.2, 0.8) * math.hypot(W, H),
                     px_per_mm=ppm, curliness=0.4)
    half = rng.uniform(2.5, 10) * ppm
    box = _patch_box(path, half + 2, W, H)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    d = _centre_distance(path, box)
    inside = d <= half
    if not inside.any():
        return None
    base = _base_height(canvas, box, half, "drape", 0.0)
    height = np.where(inside, base + np.float32(0.25e-3), np.float32(NEG)).astype(np.float32)
    h, w = height.shape
    col = np.asarray([(0.80, 0.45, 0.12), (0.55, 0.30, 0.08), (0.12, 0.12, 0.12), (0.15, 0.35, 0.20),
                      (0.75, 0.75, 0.72)][int(rng.integers(0, 5))], np.float32)
    pitch = rng.uniform(0.5, 1.5) * ppm
    traces = (np.cos(d * np.float32(2 * math.pi / pitch)) > 0.3).astype(np.float32)
    tone = 1.0 + 0.05 * value_noise(rng, h, w, cell=2.0 * ppm, octaves=2)
    albedo = col[None, None] * tone[..., None] * (1.0 + 0.18 * traces[..., None])
    layer = Layer(name, "", "distractor", x0, y0, height, np.clip(albedo, 0, 1).astype(np.float32),
                  np.full((h, w), np.float32(rng.uniform(0.4, 0.8))), np.full((h, w), np.float32(0.1)),
                  {"distractor": "ribbon"})
    canvas.add(layer)
    return len(canvas.layers) - 1


def _bent_polyline(rng: np.random.Generator, W: int, H: int, ppm: float, n_seg: int) -> np.ndarray:
    """Straight runs joined by round bends (radius 8-20 mm): the shape of a heat pipe."""
    p = np.array([rng.uniform(0.1, 0.9) * W, rng.uniform(0.1, 0.9) * H])
    a = rng.uniform(-math.pi, math.pi)
    pts = [p.copy()]
    step = 1.5
    for s in range(n_seg):
        run = rng.uniform(25, 110) * ppm
        for _ in range(int(run / step)):
            p = p + step * np.array([math.cos(a), math.sin(a)])
            pts.append(p.copy())
        if s < n_seg - 1:
            turn = rng.choice([-1, 1]) * rng.uniform(math.pi / 6, math.pi / 2)
            r = rng.uniform(8, 20) * ppm
            m = max(2, int(abs(turn) * r / step))
            for _ in range(m):
                a += turn / m
                p = p + step * np.array([math.cos(a), math.sin(a)])
                pts.append(p.copy())
    return np.asarray(pts)


def _add_heat_pipe(canvas: Canvas, rng: np.random.Generator, ppm: float, name: str, base_m: float) -> list[int]:
    """A copper/nickel heat pipe (6-8 mm) with flattened ends and sometimes a fin stack over it."""
    H, W = canvas.shape
    path = _bent_polyline(rng, W, H, ppm, int(rng.integers(1, 4)))
    r_px = rng.uniform(3.0, 4.0) * ppm
    nickel = rng.random() < 0.3
    col = np.asarray((0.62, 0.60, 0.56) if nickel else (0.80, 0.50, 0.30), np.float32) * rng.uniform(0.8, 1.1)
    out = []
    layer = _tube_layer(canvas, rng, path, name=name, label="", kind="distractor", r_px=r_px,
                        colour=np.clip(col, 0, 1), gloss=float(rng.uniform(0.6, 0.9)), mode="tucked",
                        low_m=base_m, texture=0.03, meta={"distractor": "heat_pipe"})
    if layer is not None:
        out.append(len(canvas.layers) - 1)
    # flattened ends: wider, flat-topped
    for end in (path[: int(rng.uniform(8, 25) * ppm / 1.5)], path[-int(rng.uniform(8, 25) * ppm / 1.5):]):
        if len(end) < 2 or rng.random() < 0.3:
            continue
        fl = _tube_layer(canvas, rng, end, name=name + "_end", label="", kind="distractor", r_px=r_px * 1.5,
                         colour=np.clip(col, 0, 1), gloss=0.7, mode="tucked", low_m=base_m, flat=0.15,
                         lift_m=-0.3e-3, texture=0.03, meta={"distractor": "heat_pipe"})
        if fl is not None:
            out.append(len(canvas.layers) - 1)
    # a fin stack crossing part of the pipe: thin parallel aluminium plates, above the pipe
    if rng.random() < 0.6 and len(path) > 10:
        c = path[int(rng.integers(len(path) // 4, 3 * len(path) // 4 + 1))]
        t = path[min(len(path) - 1, 5)] - path[0]
        a = math.atan2(t[1], t[0]) + rng.choice([0.0, math.pi / 2])
        ln, wd = rng.uniform(25, 70) * ppm, rng.uniform(20, 50) * ppm
        rect = _oriented_rect(c, a, ln, wd)
        lay = _poly_layer(canvas, rng, rect, name=name + "_fins", kind="distractor", material="brushed_aluminium",
                          height_m=base_m + 2 * r_px / ppm * 1e-3 + rng.uniform(1, 6) * 1e-3, add=False)
        if lay is not None:
            hh, ww = lay.height.shape
            xx, yy = canvas.grid(lay.x0, lay.y0, hh, ww)
            along = (xx - c[0]) * math.cos(a) + (yy - c[1]) * math.sin(a)
            pitch = rng.uniform(1.2, 2.5) * ppm
            gapm = (np.mod(along, pitch) > max(1.0, 0.35 * pitch)) & lay.mask
            if rng.random() < 0.5:  # open slots between the plates: the pipe shows through
                lay.height[gapm] = np.float32(NEG)
            else:  # deep, dark slots
                lay.height[gapm] = np.float32(base_m + 0.2e-3)
                lay.albedo[gapm] *= np.float32(0.35)
            canvas.add(lay)
            out.append(len(canvas.layers) - 1)
    return out


def _add_traces(canvas: Canvas, rng: np.random.Generator, ppm: float, n: int) -> None:
    """Copper or light traces printed on the surface (albedo only, flat)."""
    H, W = canvas.shape
    img = np.zeros((H, W), np.uint8)
    for _ in range(n):
        p = np.array([rng.uniform(0, W), rng.uniform(0, H)])
        pts = [p.copy()]
        a = rng.choice([0, 1, 2, 3, 4, 5, 6, 7]) * math.pi / 4
        for _ in range(int(rng.integers(2, 6))):
            p = p + rng.uniform(5, 40) * ppm * np.array([math.cos(a), math.sin(a)])
            pts.append(p.copy())
            a += rng.choice([-1, 1]) * math.pi / 4
        q = np.round(np.asarray(pts) * _ONE).astype(np.int32)
        cv2.polylines(img, [q], False, 255, max(1, int(rng.uniform(0.2, 1.0) * ppm)), cv2.LINE_AA, _SHIFT)
    a = (img.astype(np.float32) / 255.0)[..., None]
    col = np.asarray([(0.78, 0.55, 0.30), (0.30, 0.55, 0.35), (0.85, 0.85, 0.80)][int(rng.integers(0, 3))],
                     np.float32)
    np.copyto(canvas.albedo, canvas.albedo * (1 - 0.6 * a) + col * (0.6 * a))


def _add_clutter(canvas: Canvas, rng: np.random.Generator, ppm: float, n: int, *, above_m: float) -> None:
    """Boxes and plates lying about (some above wires: occlusion)."""
    H, W = canvas.shape
    mats = ["black_plastic", "white_plastic", "cast_aluminium", "brushed_aluminium", "dark_coating", "paper",
            "solder_mask_green", "rubber"]
    for i in range(n):
        c = np.array([rng.uniform(0, W), rng.uniform(0, H)])
        rect = _oriented_rect(c, rng.uniform(0, math.pi), rng.uniform(8, 60) * ppm, rng.uniform(5, 40) * ppm)
        _poly_layer(canvas, rng, rect, name=f"clutter_{i}", kind="other", material=str(rng.choice(mats)),
                    height_m=above_m + rng.uniform(0, 10) * 1e-3)


# ------------------------------------------------------------------------------------------
# bases
# ------------------------------------------------------------------------------------------


def _plain_background(rng: np.random.Generator, H: int, W: int, ppm: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cloth, paper or painted board of one colour (dark cloth most often)."""
    r = rng.random()
    if r < 0.5:
        col = rng.uniform(0.01, 0.08) * np.ones(3)
    elif r < 0.75:
        col = rng.uniform(0.6, 0.95) * np.ones(3)
    else:
        col = rng.uniform(0.05, 0.7, 3)
    tone = 1.0 + 0.05 * value_noise(rng, H, W, cell=4.0 * ppm, octaves=3)
    alb = (np.asarray(col, np.float32)[None, None] * tone[..., None]).astype(np.float32)
    return alb, np.full((H, W), np.float32(rng.uniform(0.02, 0.2))), np.zeros((H, W), np.float32)


def _projector(rng: np.random.Generator, W: int, H: int, ppm: float) -> Projector:
    z = float(rng.uniform(0.45, 0.8))
    return Projector(fx=ppm * 1000.0 * z, fy=ppm * 1000.0 * z, cx=W / 2.0, cy=H / 2.0, camera_z_m=z,
                     width=W, height=H)


def _base_canvas(rng: np.random.Generator, base: str, W: int, H: int) -> tuple[Canvas, dict[str, Any]]:
    if base == "hdd":
        from .hdd import build_hdd
        from .render import camera_and_pose

        ff = "3.5" if rng.random() < 0.8 else "2.5"
        L, Wd = (147.0, 101.6) if ff == "3.5" else (100.0, 69.85)
        fill = float(rng.uniform(0.7, 0.97) if ff == "3.5" else rng.uniform(0.5, 0.8))
        proj = camera_and_pose(rng, W, H, L, Wd, fill)
        bg = str(rng.choice(BACKGROUNDS, p=[0.5, 0.3, 0.2]))
        alb, gl, mr = background(rng, H, W, kind=bg, px_per_mm=proj.px_per_mm(0.0))
        canvas = Canvas(proj, alb, gl, mr)
        build = build_hdd(canvas, rng, stage=None, form_factor=ff, damage=0.05)
        return canvas, {"stage": build.stage, "background": bg, "form_factor": ff}
    ppm = float(rng.uniform(4.5, 10.0) * W / 1382.0)
    proj = _projector(rng, W, H, ppm)
    if base == "background":
        if rng.random() < 0.5:
            alb, gl, mr = _plain_background(rng, H, W, ppm)
            bg = "plain"
        else:
            bg = str(rng.choice(BACKGROUNDS))
            alb, gl, mr = background(rng, H, W, kind=bg, px_per_mm=ppm)
        return Canvas(proj, alb, gl, mr), {"background": bg}
    # gpu: a board with chips, traces and (added later) heat pipes
    bg = str(rng.choice(BACKGROUNDS))
    alb, gl, mr = background(rng, H, W, kind=bg, px_per_mm=ppm)
    canvas = Canvas(proj, alb, gl, mr)
    board = np.array([[-0.05 * W, rng.uniform(0, 0.25) * H], [1.05 * W, rng.uniform(0, 0.25) * H],
                      [1.05 * W, rng.uniform(0.75, 1.0) * H], [-0.05 * W, rng.uniform(0.75, 1.0) * H]])
    _poly_layer(canvas, rng, board, name="pcb", kind="other",
                material=str(rng.choice(["solder_mask_green", "solder_mask_black", "solder_mask_blue"])),
                height_m=1.6e-3)
    _add_traces(canvas, rng, ppm, int(rng.integers(10, 40)))
    for i in range(int(rng.integers(2, 8))):
        c = np.array([rng.uniform(0.1, 0.9) * W, rng.uniform(0.2, 0.8) * H])
        s = rng.uniform(5, 30) * ppm
        _poly_layer(canvas, rng, _oriented_rect(c, 0.0, s, s * rng.uniform(0.6, 1.4)), name=f"chip_{i}",
                    kind="other", material="chip_epoxy", height_m=(1.6 + rng.uniform(0.8, 2.5)) * 1e-3)
    return canvas, {"background": bg}


# ------------------------------------------------------------------------------------------
# the scene
# ------------------------------------------------------------------------------------------


def render_wire_scene(rng: np.random.Generator, *, size: tuple[int, int] = (704, 502), base: str | None = None,
                      n_wires: int | None = None, thickness_mm: tuple[float, float] = (1.0, 6.0),
                      distractors: bool = True, camera_noise: bool = True,
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
    """Render one scene with wires and wire-like distractors, and its exact wire mask.

    Every choice comes from ``rng``: the same seed gives the same bytes.

    Args:
        rng: the random generator, e.g. ``np.random.default_rng(7)``.
        size: image (width, height) in pixels.
        base: ``"hdd"``, ``"background"`` or ``"gpu"`` (see the module docstring); random when None
            (hdd 45%, background 35%, gpu 20%).
        n_wires: number of cables (a bundle counts once), random 1-6 when None (0 is allowed).
        thickness_mm: range of single-core cable diameters (mm).
        distractors: add flex ribbons, heat pipes, traces and clutter.
        camera_noise: sensor noise, blur, vignetting and JPEG.

    Returns:
        (rgb, wire, distractor, meta): (H, W, 3) uint8 RGB; (H, W) bool, True where a wire is the
        top surface; (H, W) bool, True on visible distractors (``meta["heat_pipe"]`` is the heat-pipe
        part of it); ``meta`` with the base, the scale ``px_per_mm`` and each wire's centreline
        (``wires``: id, radius_px, centreline_xy).
    """
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, found {type(rng).__name__}")
    try:
        W, H = (int(v) for v in size)
    except (TypeError, ValueError) as exc:
        raise InputError(f"size: expected (width, height), found {size!r}") from exc
    if W < 32 or H < 32:
        raise InputError(f"size: expected at least 32x32 pixels, found {W}x{H}")
    if base is None:
        base = str(rng.choice(WIRE_BASES, p=[0.45, 0.35, 0.20]))
    if base not in WIRE_BASES:
        raise InputError(f"base: expected one of {', '.join(WIRE_BASES)}, found {base!r}")
    canvas, meta = _base_canvas(rng, base, W, H)
    ppm = canvas.proj.px_per_mm(0.0)
    pipes: list[int] = []
    dis: list[int] = []
    if distractors:
        if base == "gpu":
            for i in range(int(rng.integers(1, 5))):
                pipes += _add_heat_pipe(canvas, rng, ppm, f"heat_pipe_{i}", base_m=float(rng.uniform(2, 6)) * 1e-3)
        elif rng.random() < 0.25:
            pipes += _add_heat_pipe(canvas, rng, ppm, "heat_pipe_0", base_m=float(rng.uniform(0, 6)) * 1e-3)
        for i in range(int(rng.choice([0, 0, 1, 1, 2]))):
            j = _add_ribbon(canvas, rng, ppm, f"ribbon_{i}")
            if j is not None:
                dis.append(j)
        if base != "gpu" and rng.random() < 0.3:
            _add_traces(canvas, rng, ppm, int(rng.integers(3, 15)))
    n = int(rng.integers(1, 7)) if n_wires is None else int(n_wires)
    top = float(np.percentile(canvas.height, 90))
    low = float(rng.uniform(0.0, max(top, 1e-3)))
    wires, info = _add_wires(canvas, rng, n, ppm=ppm, low_m=low, thick_mm=thickness_mm)
    if distractors and base != "hdd" and rng.random() < 0.5:
        _add_clutter(canvas, rng, ppm, int(rng.integers(1, 4)), above_m=float(rng.uniform(1, 8)) * 1e-3)
    canvas.perspective_walls()  # as the scene renderer: the sides of wires and parts facing the lens
    light = random_lighting(rng)
    env = room_environment(rng)
    radiance = shade(canvas.height, canvas.albedo.copy(), canvas.gloss, canvas.mirror, light=light, env=env,
                     px_per_mm=ppm)
    rgb = random_camera(rng, rng, radiance, light=light, noisy=camera_noise, exposure=(0.8, 1.2), blur_px=(0.3, 1.2))
    owner = canvas.owner
    wire = np.isin(owner, np.asarray(wires, np.int32)) if wires else np.zeros(owner.shape, bool)
    pipe = np.isin(owner, np.asarray(pipes, np.int32)) if pipes else np.zeros(owner.shape, bool)
    distractor = pipe | (np.isin(owner, np.asarray(dis, np.int32)) if dis else False)
    meta.update({"base": base, "px_per_mm": float(ppm), "size": [W, H], "wires": info, "heat_pipe": pipe,
                 "n_heat_pipe_px": int(pipe.sum())})
    return rgb, wire, np.asarray(distractor, bool), meta
