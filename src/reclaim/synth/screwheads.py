"""Screw heads and the circular things that are not screws, rendered from their geometry.

:data:`HEAD_TYPES` is the table of the 12 head types the screw block classifies (Torx T6-T9,
Allen 2.5/2.75/4, Slotted 4/6.5/10, Phillips PH1/PH2): drive, recess size, typical head
diameter and the bit that unscrews it. :data:`HEAD_TYPE_NAMES` is their canonical order
(class indices), :data:`ARTEFACT_KINDS` the artefacts (empty screw holes, round stickers,
capacitors, transistors, rivets, bearing pivots, printed circles).

:func:`screw_layer` draws one screw as a :class:`~reclaim.synth.scene2d.Layer`: the head's
height profile (pan, cheese, wafer or countersunk) minus the drive recess (hexalobular,
hexagon, slot or cross, at any rotation, anti-aliased through the signed distance to its
outline), in a silver, black or dark-grey finish with optional dirt. :func:`artefact_layer`
draws the raised artefacts; :func:`apply_host_artefact` cuts holes and prints stickers and
circles into the part that carries them (so they keep belonging to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from .materials import value_noise
from .scene2d import NEG, Canvas, Layer

__all__ = [
    "HeadType",
    "HEAD_TYPES",
    "HEAD_TYPE_NAMES",
    "ARTEFACT_KINDS",
    "HOST_ARTEFACTS",
    "RAISED_ARTEFACTS",
    "HEAD_STYLES",
    "FINISHES",
    "recess_sdf",
    "screw_layer",
    "artefact_layer",
    "apply_host_artefact",
]


@dataclass(frozen=True)
class HeadType:
    """One of the 12 screw head types.

    Attributes:
        name: canonical name (``"T8"``, ``"Allen2.5"``, ``"Slotted4"``, ``"PH2"``).
        drive: ``"torx"``, ``"hex"``, ``"slot"`` or ``"phillips"``.
        recess_mm: Torx point-to-point size, hexagon across flats, slot blade width (the slot
            runs across the head) or Phillips cross span.
        head_diameter_mm: (min, max) typical head diameter.
        recess_depth_mm: typical depth of the recess.
        bit: the bit that unscrews it (``"torx8"``, ``"hex2.5"``, ``"slot4"``, ``"ph2"``).
        styles: plausible head styles.
    """

    name: str
    drive: str
    recess_mm: float
    head_diameter_mm: tuple[float, float]
    recess_depth_mm: float
    bit: str
    styles: tuple[str, ...]


HEAD_TYPES: dict[str, HeadType] = {
    "T6": HeadType("T6", "torx", 1.70, (3.4, 4.4), 0.8, "torx6", ("wafer", "pan", "countersunk")),
    "T7": HeadType("T7", "torx", 1.97, (3.8, 4.8), 0.9, "torx7", ("wafer", "pan", "countersunk")),
    "T8": HeadType("T8", "torx", 2.31, (4.2, 5.6), 1.0, "torx8", ("wafer", "pan", "countersunk", "cheese")),
    "T9": HeadType("T9", "torx", 2.50, (4.6, 6.0), 1.1, "torx9", ("wafer", "pan", "cheese")),
    "Allen2.5": HeadType("Allen2.5", "hex", 2.50, (4.8, 5.8), 1.6, "hex2.5", ("cheese", "countersunk", "pan")),
    "Allen2.75": HeadType("Allen2.75", "hex", 2.75, (5.2, 6.4), 1.7, "hex2.75", ("cheese", "countersunk", "pan")),
    "Allen4": HeadType("Allen4", "hex", 4.00, (7.0, 9.0), 2.4, "hex4", ("cheese", "countersunk")),
    "Slotted4": HeadType("Slotted4", "slot", 0.60, (4.0, 6.0), 0.8, "slot4", ("cheese", "pan", "countersunk")),
    "Slotted6.5": HeadType("Slotted6.5", "slot", 1.00, (6.5, 9.0), 1.2, "slot6.5", ("cheese", "pan", "countersunk")),
    "Slotted10": HeadType("Slotted10", "slot", 1.60, (10.0, 14.0), 1.8, "slot10", ("cheese", "pan", "countersunk")),
    "PH1": HeadType("PH1", "phillips", 2.40, (3.8, 5.6), 1.3, "ph1", ("pan", "countersunk", "wafer")),
    "PH2": HeadType("PH2", "phillips", 3.80, (6.0, 8.5), 2.0, "ph2", ("pan", "countersunk", "cheese")),
}
HEAD_TYPE_NAMES: tuple[str, ...] = tuple(HEAD_TYPES)

HOST_ARTEFACTS = ("empty_hole", "sticker", "printed_circle")
RAISED_ARTEFACTS = ("capacitor", "transistor", "rivet", "bearing_pivot")
ARTEFACT_KINDS: tuple[str, ...] = HOST_ARTEFACTS + RAISED_ARTEFACTS

HEAD_STYLES = ("pan", "cheese", "wafer", "countersunk")
FINISHES: dict[str, tuple[tuple[float, float, float], float, float]] = {
    # colour, gloss, mirror
    "silver": ((0.70, 0.70, 0.72), 0.85, 0.35),
    "black": ((0.075, 0.075, 0.08), 0.55, 0.08),
    "dark_grey": ((0.24, 0.24, 0.25), 0.6, 0.15),
}


# ------------------------------------------------------------------------------------------
# recess geometry: signed distance (mm, > 0 inside) in the screw's own frame
# ------------------------------------------------------------------------------------------


def recess_sdf(ht: HeadType, a: np.ndarray, b: np.ndarray, *, head_radius_mm: float) -> np.ndarray:
    """Approximate signed distance (mm, positive inside) to the drive recess outline.

    Args:
        ht: the head type.
        a: (h, w) float32 first coordinate (mm) in the screw's rotated frame, origin at the axis.
        b: (h, w) float32 second coordinate (mm), same frame.
        head_radius_mm: the head radius (a slot runs across the whole head).
    """
    rho = np.sqrt(a * a + b * b)
    if ht.drive == "torx":
        r_out, r_in = ht.recess_mm / 2.0, ht.recess_mm * 0.36
        th = np.arctan2(b, a)
        c = np.cos(6.0 * th)
        c = np.sign(c) * np.abs(c) ** 0.6  # rounder lobes, sharper valleys
        r = (r_out + r_in) / 2.0 + (r_out - r_in) / 2.0 * c
        return (r - rho) * 0.85
    if ht.drive == "hex":
        half = ht.recess_mm / 2.0
        m = np.abs(a)
        for k in (1, 2):
            t = k * math.pi / 3
            np.maximum(m, np.abs(a * math.cos(t) + b * math.sin(t)), out=m)
        return half - m
    if ht.drive == "slot":
        return np.minimum(head_radius_mm * 0.97 - np.abs(a), ht.recess_mm / 2.0 - np.abs(b))
    # phillips: two tapered arms and a central cone
    half = ht.recess_mm / 2.0
    w0 = ht.recess_mm * 0.22
    arms = None
    for u, v in ((a, b), (b, a)):
        width = w0 * (1.0 - 0.45 * np.minimum(np.abs(u) / half, 1.0))
        arm = np.minimum(half - np.abs(u), width / 2.0 - np.abs(v))
        arms = arm if arms is None else np.maximum(arms, arm)
    return np.maximum(arms, half * 0.42 - rho)


def _head_profile(style: str, rho: np.ndarray, R: float) -> tuple[np.ndarray, float]:
    """Height (mm) of the head surface above its seat and the head's top height."""
    t = np.clip(rho / R, 0.0, 1.0)
    if style == "pan":
        H = 0.32 * R * 2
        return H * (0.35 + 0.65 * np.sqrt(np.clip(1.0 - t ** 2.2, 0, 1))), H
    if style == "cheese":
        H = 0.55 * R * 2 if R < 3.2 else 0.4 * R * 2
        fil = 0.15
        edge = np.clip((1.0 - t) / fil, 0, 1)
        return H * (0.75 + 0.25 * np.sqrt(1 - (1 - edge) ** 2)), H
    if style == "wafer":
        H = 0.18 * R * 2
        fil = 0.12
        edge = np.clip((1.0 - t) / fil, 0, 1)
        return H * (0.55 + 0.45 * np.sqrt(1 - (1 - edge) ** 2)), H
    # countersunk: flush with the surface, a thin dark gap at the rim
    H = 0.08
    return np.where(t > 0.94, 0.0, H).astype(np.float32), H


def _disc_patch(canvas: Canvas, center_px: tuple[float, float], r_px: float, pad: float = 2.0):
    x0 = int(math.floor(center_px[0] - r_px - pad))
    y0 = int(math.floor(center_px[1] - r_px - pad))
    n = int(math.ceil(2 * r_px + 2 * pad)) + 1
    xx, yy = canvas.grid(x0, y0, n, n)
    dx = np.broadcast_to(xx - np.float32(center_px[0]), (n, n))
    dy = np.broadcast_to(yy - np.float32(center_px[1]), (n, n))
    return x0, y0, dx, dy


def _dirt(rng: np.random.Generator, albedo: np.ndarray, gloss: np.ndarray, amount: float, ppm: float) -> None:
    h, w = gloss.shape
    n = value_noise(rng, h, w, cell=max(1.5, 0.8 * ppm), octaves=2)
    a = np.clip((n - (1.2 - 1.6 * amount)) * 0.8, 0, 0.85)[..., None]
    col = np.array([0.28, 0.23, 0.17], np.float32) * rng.uniform(0.6, 1.2)
    albedo *= 1 - a
    albedo += a * col
    gloss *= 1 - a[..., 0] * 0.8


def screw_layer(canvas: Canvas, rng: np.random.Generator, *, name: str, center_px: tuple[float, float],
                seat_h_m: float, head_type: str, style: str | None = None, finish: str | None = None,
                head_diameter_mm: float | None = None, angle_rad: float | None = None, dirt: float | None = None,
                joint: dict[str, Any] | None = None) -> Layer:
    """One screw seated on a surface at ``seat_h_m``, as a layer (not yet composited).

    Args:
        canvas: the canvas (camera scale and pixel grid).
        rng: random generator (style, finish, size, rotation and dirt when not given).
        name: instance id.
        center_px: head centre (x, y) in image pixels.
        seat_h_m: height (m) of the surface the screw sits on.
        head_type: a key of :data:`HEAD_TYPES`.
        style: head style (drawn from ``rng`` when None, as the next four).
        finish: finish.
        head_diameter_mm: head diameter (mm).
        angle_rad: rotation of the drive.
        dirt: amount of dirt.
        joint: the screws of one joint are one part from one batch: one style, finish, head
            diameter, tone and plating. An empty dict takes this screw's; a filled one gives them to
            it, over the arguments.

    Returns:
        The layer; its ``meta`` holds head_type, bit, style, finish, radius_px, radius_mm,
        top height and the rotation. Its pixels win over the surface it sits in (``zkey``),
        so countersunk heads and deep recesses stay the screw's.
    """
    ht = HEAD_TYPES[head_type]
    j = joint or {}
    style = j.get("style") or style or str(rng.choice(ht.styles))
    finish = j.get("finish") or finish or str(rng.choice(list(FINISHES), p=[0.5, 0.3, 0.2]))
    D = j.get("D") or head_diameter_mm or float(rng.uniform(*ht.head_diameter_mm))
    ang = float(rng.uniform(0, 2 * math.pi)) if angle_rad is None else angle_rad
    dirt = float(rng.uniform(0, 1) ** 3) if dirt is None else dirt
    R = D / 2.0
    prof_top = _head_profile(style, np.zeros(1, np.float32), R)[1]
    top_h = seat_h_m + prof_top * 1e-3
    ppm = canvas.proj.px_per_mm(top_h)
    r_px = R * ppm
    x0, y0, dx, dy = _disc_patch(canvas, center_px, r_px)
    a = (dx * math.cos(ang) + dy * math.sin(ang)) / ppm
    b = (-dx * math.sin(ang) + dy * math.cos(ang)) / ppm
    rho = np.sqrt(a * a + b * b)
    inside = rho <= R
    prof, _ = _head_profile(style, rho, R)
    sd = recess_sdf(ht, a, b, head_radius_mm=R)
    cov = np.clip(sd * ppm + 0.5, 0.0, 1.0)
    depth = ht.recess_depth_mm * rng.uniform(0.8, 1.1)
    if ht.drive == "phillips":
        rdepth = depth * np.clip(1.0 - rho / (ht.recess_mm / 2.0) * 0.7, 0.2, 1.0)
    elif ht.drive in ("torx", "hex"):
        rdepth = depth * np.clip(1.0 - np.maximum(rho - ht.recess_mm * 0.3, 0) * 0.4, 0.6, 1.0)
    else:
        rdepth = np.full_like(rho, depth)
    h_mm = prof - cov * rdepth
    height = np.where(inside, np.float32(seat_h_m) + h_mm.astype(np.float32) * np.float32(1e-3), NEG)
    col, g, mr = FINISHES[finish]
    tone = j.get("tone") or float(rng.uniform(0.85, 1.12))
    if "plated" in j:
        plated, yellow = j["plated"], j["yellow"]
    else:
        plated = finish == "silver" and rng.random() < 0.35  # yellow / blue zinc passivation
        yellow = plated and rng.random() < 0.6
    if joint is not None and not joint:
        joint.update(style=style, finish=finish, D=D, tone=tone, plated=plated, yellow=yellow)
    base = np.asarray(col, np.float32) * np.float32(tone)
    if plated:
        base = base * np.array([1.05, 1.0, 0.82] if yellow else [0.92, 0.97, 1.08], np.float32)
    n = height.shape[0]
    albedo = np.empty((n, n, 3), np.float32)
    albedo[:] = base
    tex = value_noise(rng, n, n, cell=max(1.5, 0.5 * ppm), octaves=2) * 0.05
    albedo *= (1.0 + tex - 0.55 * cov)[..., None]
    if style == "countersunk":
        rim = np.clip(1.0 - np.abs(rho - R * 0.97) * ppm / 1.5, 0, 1)
        albedo *= (1.0 - 0.7 * rim)[..., None]
    gloss = np.full((n, n), g, np.float32) * (1.0 - 0.6 * cov)
    mirror = np.full((n, n), mr, np.float32) * (1.0 - cov)
    if dirt > 0.05:
        _dirt(rng, albedo, gloss, dirt, ppm)
    meta = {"head_type": head_type, "bit": ht.bit, "style": style, "finish": finish, "radius_px": float(r_px),
            "radius_mm": R, "top_h_m": float(top_h), "angle_rad": ang, "center_px": tuple(map(float, center_px)),
            "seat_h_m": float(seat_h_m), "dirt": dirt}
    zkey = np.where(inside, np.float32(top_h), NEG).astype(np.float32)
    return Layer(name, "screw", "screw", x0, y0, height.astype(np.float32), albedo, gloss, mirror, meta, zkey)


def artefact_layer(canvas: Canvas, rng: np.random.Generator, *, name: str, kind: str,
                   center_px: tuple[float, float], seat_h_m: float, diameter_mm: float | None = None) -> Layer:
    """A raised artefact (capacitor, transistor, rivet, bearing pivot) as a layer.

    Returns:
        The layer with ``meta`` kind, radius_px, radius_mm, top_h_m.
    """
    if kind not in RAISED_ARTEFACTS:
        from ..errors import InputError

        raise InputError(f"artefact_layer: expected one of {RAISED_ARTEFACTS}, found {kind!r}")
    D = diameter_mm or {"capacitor": rng.uniform(4.0, 8.0), "transistor": rng.uniform(3.5, 5.0),
                        "rivet": rng.uniform(2.5, 5.0), "bearing_pivot": rng.uniform(6.0, 11.0)}[kind]
    R = D / 2.0
    H = {"capacitor": rng.uniform(4, 8), "transistor": rng.uniform(3, 4.5), "rivet": rng.uniform(0.4, 1.0),
         "bearing_pivot": rng.uniform(0.8, 2.0)}[kind]
    top_h = seat_h_m + H * 1e-3
    ppm = canvas.proj.px_per_mm(top_h)
    r_px = R * ppm
    pad = (0.25 * r_px + 2) if kind == "capacitor" else 2.0
    x0, y0, dx, dy = _disc_patch(canvas, center_px, r_px, pad)
    ang = rng.uniform(0, 2 * math.pi)
    a = (dx * math.cos(ang) + dy * math.sin(ang)) / ppm
    b = (-dx * math.sin(ang) + dy * math.cos(ang)) / ppm
    rho = np.sqrt(a * a + b * b)
    n = rho.shape[0]
    albedo = np.empty((n, n, 3), np.float32)
    gloss = np.full((n, n), 0.3, np.float32)
    mirror = np.zeros((n, n), np.float32)
    t = np.clip(rho / R, 0, 1)
    if kind == "capacitor":
        base_sq = (np.abs(a) < R * 1.12) & (np.abs(b) < R * 1.12)
        can = rho <= R
        h_mm = np.where(can, H - 0.3 * np.clip((t - 0.85) / 0.15, 0, 1), 0.9)
        height = np.where(can | base_sq, np.float32(seat_h_m) + h_mm.astype(np.float32) * 1e-3, NEG)
        albedo[:] = np.array([0.08, 0.08, 0.085], np.float32)
        albedo[can] = np.array([0.72, 0.73, 0.75], np.float32)
        mark = can & (a > R * 0.45)
        albedo[mark] = np.array([0.05, 0.05, 0.06], np.float32) if rng.random() < 0.6 else \
            np.array([0.1, 0.2, 0.6], np.float32)
        vent = can & ((np.abs(a) < 0.06 * R) | (np.abs(b) < 0.06 * R)) & (rho < 0.55 * R)
        height = np.where(vent, height - np.float32(0.15e-3), height)
        gloss[can] = 0.7
        mirror[can] = 0.25
    elif kind == "transistor":
        body = (rho <= R) & (b < R * 0.55)
        h_mm = H * (0.9 + 0.1 * np.sqrt(np.clip(1 - t ** 2, 0, 1)))
        height = np.where(body, np.float32(seat_h_m) + h_mm.astype(np.float32) * 1e-3, NEG)
        albedo[:] = np.array([0.07, 0.07, 0.075], np.float32)
        gloss[:] = 0.35
    elif kind == "rivet":
        inside = rho <= R
        h_mm = H * np.sqrt(np.clip(1 - t ** 2, 0, 1)) + 0.05
        height = np.where(inside, np.float32(seat_h_m) + h_mm.astype(np.float32) * 1e-3, NEG)
        col = [(0.74, 0.74, 0.75), (0.78, 0.64, 0.36), (0.2, 0.2, 0.21)][int(rng.integers(0, 3))]
        albedo[:] = np.asarray(col, np.float32)
        gloss[:] = 0.7
        mirror[:] = 0.25
    else:  # bearing pivot: outer race, dark seal ring, inner race, centre dimple
        inside = rho <= R
        h_mm = np.select([t > 0.8, t > 0.62, t > 0.25], [H, H * 0.6, H * 0.95], H * 0.7)
        height = np.where(inside, np.float32(seat_h_m) + h_mm.astype(np.float32) * 1e-3, NEG)
        albedo[:] = np.array([0.76, 0.76, 0.78], np.float32)
        seal = (t > 0.62) & (t <= 0.8)
        albedo[seal] = np.array([0.12, 0.12, 0.13], np.float32) if rng.random() < 0.6 else \
            np.array([0.55, 0.2, 0.15], np.float32)
        gloss[:] = 0.8
        mirror[:] = 0.4
    albedo *= (1.0 + 0.05 * value_noise(rng, n, n, cell=max(1.5, 0.6 * ppm), octaves=2))[..., None]
    meta = {"artefact": kind, "radius_px": float(r_px), "radius_mm": R, "top_h_m": float(top_h),
            "center_px": tuple(map(float, center_px)), "seat_h_m": float(seat_h_m)}
    lay = Layer(name, "artefact", "artefact", x0, y0, height.astype(np.float32), albedo, gloss, mirror, meta)
    return lay


def apply_host_artefact(layer: Layer, canvas: Canvas, rng: np.random.Generator, *, kind: str,
                        center_px: tuple[float, float], diameter_mm: float) -> dict:
    """Cut an empty screw hole, or print a sticker or circle, into a part's own layer.

    The artefact keeps belonging to the part (its mask), as a hole or print does.

    Returns:
        The artefact's description (kind, radius_px, radius_mm, seat height), or {} when the
        centre is not on the layer.
    """
    if kind not in HOST_ARTEFACTS:
        from ..errors import InputError

        raise InputError(f"apply_host_artefact: expected one of {HOST_ARTEFACTS}, found {kind!r}")
    cx, cy = center_px[0] - layer.x0, center_px[1] - layer.y0
    h, w = layer.height.shape
    ix, iy = int(cx), int(cy)
    if not (0 <= ix < w and 0 <= iy < h) or not np.isfinite(layer.height[iy, ix]):
        return {}
    surf = float(layer.height[iy, ix])
    ppm = canvas.proj.px_per_mm(surf)
    R = diameter_mm / 2.0
    r_px = R * ppm
    pad = r_px * 0.3 + 2
    x0, y0 = max(0, int(cx - r_px - pad)), max(0, int(cy - r_px - pad))
    x1, y1 = min(w, int(cx + r_px + pad) + 2), min(h, int(cy + r_px + pad) + 2)
    if x1 <= x0 or y1 <= y0:
        return {}
    yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    rho = np.sqrt((xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2) / np.float32(ppm)  # mm
    sub_h = layer.height[y0:y1, x0:x1]
    sub_a = layer.albedo[y0:y1, x0:x1]
    sub_g = layer.gloss[y0:y1, x0:x1]
    on = np.isfinite(sub_h)
    if kind == "empty_hole":
        depth = rng.uniform(2.0, 4.0)
        cham = R * rng.uniform(1.12, 1.3)
        dh = np.where(rho < R, depth, np.clip((cham - rho) / (cham - R), 0, 1) * 0.35 * (cham - R) * 2)
        m = on & (rho < cham)
        sub_h[m] -= (dh[m] * 1e-3).astype(np.float32)
        dark = np.clip((R + 0.5 / ppm - rho) * ppm, 0, 1)
        thread = 0.85 + 0.15 * np.cos(rho * 2 * math.pi / 0.5)
        f = 1.0 - dark * (0.8 - 0.15 * thread)
        sub_a *= np.where(on, f, 1.0)[..., None]
        sub_g *= np.where(on, 1.0 - 0.8 * dark, 1.0)
    elif kind == "sticker":
        cov = np.clip((R - rho) * ppm + 0.5, 0, 1) * on
        col = [(0.92, 0.92, 0.9), (0.95, 0.85, 0.2), (0.75, 0.76, 0.78), (0.2, 0.35, 0.75), (0.85, 0.2, 0.15)][
            int(rng.integers(0, 5))]
        colr = np.asarray(col, np.float32) * np.float32(rng.uniform(0.85, 1.05))
        ring = (np.abs(rho - R * 0.7) < R * 0.06) & (rng.random() < 0.5)
        sub_a[:] = sub_a * (1 - cov[..., None]) + cov[..., None] * colr
        sub_a[ring & (cov > 0)] *= 0.4
        sub_g[:] = sub_g * (1 - cov) + cov * 0.2
        sub_h[cov > 0.5] += np.float32(0.1e-3)
    else:  # printed circle: ring or dot of ink, no height
        width = R * rng.uniform(0.12, 0.3)
        filled = rng.random() < 0.35
        d = (R - rho) if filled else (width / 2 - np.abs(rho - (R - width / 2)))
        cov = np.clip(d * ppm + 0.5, 0, 1) * on
        ink = np.array([0.93, 0.93, 0.9], np.float32) if float(sub_a.mean()) < 0.35 else \
            np.array([0.06, 0.06, 0.07], np.float32)
        sub_a[:] = sub_a * (1 - cov[..., None]) + cov[..., None] * ink
    return {"artefact": kind, "radius_px": float(r_px), "radius_mm": R, "seat_h_m": surf,
            "center_px": (float(center_px[0]), float(center_px[1]))}


def fill_round(img: np.ndarray, center: tuple[float, float], r: float, value) -> None:
    """Anti-aliased filled circle on a uint8/float image (sub-pixel centre)."""
    cv2.circle(img, (int(round(center[0] * 16)), int(round(center[1] * 16))), int(round(r * 16)), value, -1,
               cv2.LINE_AA, 4)
