"""Appearance: textures, materials, backgrounds, lighting, shading and the camera.

Everything here works on float32 arrays in display space (0..1, roughly sRGB), is vectorised
(numpy / OpenCV) and draws its randomness only from the ``np.random.Generator`` it is given.

* Noise: :func:`value_noise` (smooth multi-octave noise from upsampled random grids),
  :func:`streaks` (brushed-metal streaks along a direction), :func:`rings` (concentric
  machining marks).
* Materials: :data:`MATERIALS` names the base albedo, gloss and mirror-ness of each surface
  (cast and brushed aluminium, platter, nickel, matte and glossy plastic, solder mask, copper,
  polyimide flex, paper labels, ...); :func:`material_patch` turns one into per-pixel albedo,
  gloss and mirror maps.
* Backgrounds: :func:`background` (wooden table, rubber/ESD mat, steel sheet).
* Lighting: :class:`Lighting` (key light direction, intensity, colour temperature, ambient,
  fill), :func:`room_environment` (what mirror-like parts reflect), :func:`shade` (normals from
  the height map, Lambert + Blinn-Phong, soft shadows from the height map, ambient occlusion,
  environment reflection).
* Camera: :func:`camera_effects` (exposure, white balance, vignetting, noise, defocus blur,
  JPEG).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "MATERIALS",
    "Material",
    "Lighting",
    "value_noise",
    "streaks",
    "rings",
    "material_patch",
    "wear",
    "side_rng",
    "flycut",
    "background",
    "room_environment",
    "deposits",
    "kelvin_to_rgb",
    "random_lighting",
    "shade",
    "camera_effects",
    "random_camera",
]


# ------------------------------------------------------------------------------------------
# noise
# ------------------------------------------------------------------------------------------


def _tint(plane: np.ndarray, color: np.ndarray, *, dst: np.ndarray | None = None) -> np.ndarray:
    """``plane[..., None] * color`` as an (h, w, 3) image, computed plane by plane and merged
    (into ``dst`` when given).

    The same numbers; a broadcast over a trailing axis of 3 is several times slower.
    """
    return cv2.merge([np.ascontiguousarray(plane * color[c]) for c in range(3)], dst=dst)


def value_noise(rng: np.random.Generator, h: int, w: int, *, cell: float, octaves: int = 3,
                persistence: float = 0.5) -> np.ndarray:
    """Smooth noise of roughly unit standard deviation.

    The octaves are summed on a grid reduced to the finest octave's scale and upsampled once,
    so coarse noise over a large patch costs little.

    Args:
        rng: the random generator.
        h: output height in pixels.
        w: output width in pixels.
        cell: size in pixels of the coarsest feature.
        octaves: number of octaves, each half the cell size of the previous one.
        persistence: amplitude ratio between successive octaves.

    Returns:
        (h, w) float32 noise, mean about 0.
    """
    octaves = max(1, octaves)
    c = max(float(cell), 1.0)
    finest = max(c / 2 ** (octaves - 1), 1.0)
    f = max(1, int(finest // 3))
    hh, ww = max(1, -(-h // f)), max(1, -(-w // f))
    out = np.zeros((hh, ww), np.float32)
    amp, total = 1.0, 0.0
    c /= f
    for _ in range(octaves):
        gh, gw = max(2, int(math.ceil(hh / c)) + 2), max(2, int(math.ceil(ww / c)) + 2)
        grid = rng.standard_normal((gh, gw), dtype=np.float32)
        sh, sw = int(round(gh * c)), int(round(gw * c))
        up = cv2.resize(grid, (max(sw, ww), max(sh, hh)), interpolation=cv2.INTER_CUBIC)
        out += np.float32(amp) * up[:hh, :ww]
        total += amp * amp
        amp *= persistence
        c = max(c / 2.0, 1.0)
    out *= np.float32(1.0 / math.sqrt(total))
    if f > 1:
        out = cv2.resize(out, (ww * f, hh * f), interpolation=cv2.INTER_LINEAR)[:h, :w]
    return np.ascontiguousarray(out)


def side_rng(rng: np.random.Generator, tag: int) -> np.random.Generator:
    """A generator seeded from ``rng``'s state and ``tag`` without drawing from ``rng``.

    For appearance details added after a scene's layout was fixed: they vary with the seed, and a
    seed still gives the same parts, screws and gaps as before they were added.
    """
    st = rng.bit_generator.state["state"]
    words = st["state"] if isinstance(st, dict) else st
    return np.random.default_rng(np.random.SeedSequence([int(words) & (2 ** 64 - 1), int(words) >> 64, tag]))


def flycut(rng: np.random.Generator, h: int, w: int, *, px_per_mm: float, angle_rad: float = 0.0) -> np.ndarray:
    """Fly-cut (face-milled) aluminium: overlapping arcs of the cutter's sweep and fine tool marks.

    The cutter (radius 15-35 mm) sweeps circles while the part feeds along ``angle_rad``, in rows
    1.8 radii apart; each point shows the last pass that swept it, whose arc-shaped marks reflect
    the light by their direction (a band per pass, its edge an arc), and fine concentric tool marks.

    Returns:
        (h, w) float32, mean about 0, standard deviation about 1.
    """
    R = rng.uniform(15.0, 35.0) * px_per_mm
    step = rng.uniform(0.5, 0.9) * R  # the passes seen as bands (the real feed is finer)
    ca, sa = math.cos(angle_rad), math.sin(angle_rad)
    q = 2 if px_per_mm >= 6.0 else 1  # the bands are smooth: computed on every other pixel, then scaled up
    H0, W0, h, w = h, w, -(-h // q), -(-w // q)
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    xx *= q
    yy *= q
    u = xx * ca + yy * sa  # along the feed
    v = -xx * sa + yy * ca
    u0, v0 = rng.uniform(0, step), rng.uniform(0, 1.8 * R) + float(v.min())
    row = np.round((v - v0) / np.float32(1.8 * R))
    dv = v - v0 - row * np.float32(1.8 * R)  # |dv| <= 0.9 R: every point lies under some pass
    reach = np.sqrt(np.maximum(np.float32(R * R) - dv * dv, 0.0))
    k = np.floor((u - u0 + reach) / np.float32(step))  # the last pass whose circle holds the point
    du = u - u0 - k * np.float32(step)
    r = np.sqrt(du * du + dv * dv)
    th = np.arctan2(dv, du)
    ph = rng.uniform(0, 2 * math.pi, 4096).astype(np.float32)
    idx = (k.astype(np.int64) * 7 + row.astype(np.int64) * 131) % 4096
    out = np.cos(2.0 * th + ph[idx]) * np.float32(0.8)
    out += np.cos(r * np.float32(2 * math.pi / max(3.0, 0.35 * px_per_mm)) + ph[(idx + 7) % 4096]) * np.float32(0.08)
    out += value_noise(rng, h, w, cell=max(2.0, 6.0 * px_per_mm / q), octaves=2) * np.float32(0.25)
    if q > 1:
        out = cv2.resize(out, (w * q, h * q), interpolation=cv2.INTER_LINEAR)[:H0, :W0]
    return np.ascontiguousarray(out / (float(out.std()) or 1.0))


def streaks(rng: np.random.Generator, h: int, w: int, *, angle_rad: float, length_px: float,
            width_px: float = 1.0) -> np.ndarray:
    """Brushed-metal streaks: noise stretched along ``angle_rad`` (image x axis = 0).

    Returns:
        (h, w) float32, mean about 0, standard deviation about 1.
    """
    d = int(math.ceil(math.hypot(h, w))) + 2
    gw = max(2, int(d / max(length_px, 1.0)) + 2)
    gh = max(2, int(d / max(width_px, 1.0)) + 2)
    grid = rng.standard_normal((gh, gw), dtype=np.float32)
    big = cv2.resize(grid, (d, d), interpolation=cv2.INTER_LINEAR)
    c = d / 2.0
    M = cv2.getRotationMatrix2D((c, c), -math.degrees(angle_rad), 1.0)
    M[0, 2] -= c - w / 2.0
    M[1, 2] -= c - h / 2.0
    out = cv2.warpAffine(big, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    s = float(out.std()) or 1.0
    return out / s


def rings(rng: np.random.Generator, radius_px: np.ndarray, *, period_px: float, n: int = 4096) -> np.ndarray:
    """Concentric machining marks as a function of the radius (a 1-D noise looked up by radius).

    Args:
        rng: the random generator.
        radius_px: (h, w) distance of each pixel from the centre, in pixels.
        period_px: typical ring spacing in pixels.
        n: largest number of rings in the lookup table.

    Returns:
        (h, w) float32, mean about 0.
    """
    rmax = float(radius_px.max()) + 2.0
    k = max(8, min(n, int(rmax / max(period_px, 0.5)) + 2))
    lut = rng.standard_normal(k).astype(np.float32)
    lut = np.interp(np.linspace(0, k - 1, int(rmax) + 2), np.arange(k), lut).astype(np.float32)
    fine = rng.standard_normal(len(lut)).astype(np.float32) * 0.5
    lut = lut + fine
    idx = np.minimum(radius_px, len(lut) - 1).astype(np.int32)
    return lut[idx]


# ------------------------------------------------------------------------------------------
# materials
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """A surface: base colour (display RGB 0..1), its spread, gloss, mirror-ness and texture."""

    color: tuple[float, float, float]
    color_jitter: float = 0.04
    gloss: float = 0.2
    mirror: float = 0.0
    texture: str = "mottle"  # mottle | brushed | flycut | rings | mirror | grain | none
    texture_strength: float = 0.04


MATERIALS: dict[str, Material] = {
    "cast_aluminium": Material((0.66, 0.67, 0.68), 0.05, 0.35, 0.12, "mottle", 0.06),
    "milled_aluminium": Material((0.64, 0.65, 0.66), 0.04, 0.5, 0.22, "flycut", 0.07),
    "machined_aluminium": Material((0.74, 0.75, 0.76), 0.04, 0.55, 0.25, "brushed", 0.07),
    "brushed_aluminium": Material((0.72, 0.73, 0.74), 0.05, 0.45, 0.15, "brushed", 0.08),
    "lid_steel": Material((0.70, 0.71, 0.72), 0.05, 0.35, 0.10, "brushed", 0.05),
    "platter": Material((0.62, 0.63, 0.65), 0.03, 0.9, 0.92, "mirror", 0.01),
    "clamp": Material((0.80, 0.80, 0.81), 0.03, 0.9, 0.6, "rings", 0.06),
    "nickel": Material((0.66, 0.66, 0.64), 0.05, 0.55, 0.3, "mottle", 0.04),
    "dark_coating": Material((0.17, 0.17, 0.18), 0.03, 0.35, 0.06, "mottle", 0.08),
    "black_plastic": Material((0.08, 0.08, 0.085), 0.02, 0.25, 0.02, "mottle", 0.05),
    "glossy_plastic": Material((0.10, 0.10, 0.11), 0.03, 0.7, 0.2, "none", 0.0),
    "white_plastic": Material((0.86, 0.86, 0.84), 0.03, 0.15, 0.0, "mottle", 0.03),
    "solder_mask_green": Material((0.10, 0.36, 0.20), 0.05, 0.55, 0.08, "mottle", 0.04),
    "solder_mask_blue": Material((0.08, 0.18, 0.40), 0.05, 0.55, 0.08, "mottle", 0.04),
    "solder_mask_black": Material((0.07, 0.08, 0.08), 0.02, 0.55, 0.08, "mottle", 0.04),
    "copper": Material((0.78, 0.50, 0.30), 0.05, 0.7, 0.2, "mottle", 0.05),
    "gold": Material((0.85, 0.68, 0.30), 0.04, 0.8, 0.3, "none", 0.0),
    "polyimide": Material((0.80, 0.45, 0.12), 0.06, 0.6, 0.1, "mottle", 0.04),
    "paper": Material((0.90, 0.90, 0.88), 0.03, 0.08, 0.0, "mottle", 0.02),
    "silver_label": Material((0.78, 0.79, 0.80), 0.03, 0.5, 0.1, "brushed", 0.04),
    "chip_epoxy": Material((0.09, 0.09, 0.10), 0.02, 0.2, 0.0, "mottle", 0.03),
    "steel_dark": Material((0.30, 0.30, 0.31), 0.03, 0.6, 0.2, "mottle", 0.04),
    "rubber": Material((0.12, 0.12, 0.12), 0.03, 0.05, 0.0, "mottle", 0.05),
}


def _grain(rng: np.random.Generator, h: int, w: int, amount: float) -> np.ndarray:
    """Fine per-pixel grain (a tiled random tile, cheap at any size)."""
    t = 256
    tile = rng.standard_normal((t, t), dtype=np.float32) * np.float32(amount)
    return np.tile(tile, (-(-h // t), -(-w // t)))[:h, :w]


def _jittered(rng: np.random.Generator, mat: Material) -> np.ndarray:
    base = np.asarray(mat.color, np.float32)
    bright = 1.0 + rng.normal(0, mat.color_jitter)
    tint = 1.0 + rng.normal(0, mat.color_jitter * 0.3, 3)
    return np.clip(base * bright * tint, 0.0, 1.0).astype(np.float32)


def material_patch(rng: np.random.Generator, name: str, h: int, w: int, *, px_per_mm: float,
                   angle_rad: float = 0.0, center_xy: tuple[float, float] | None = None,
                   color: tuple[float, float, float] | None = None,
                   wear_from: np.random.Generator | int | None = None,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel albedo, gloss and mirror maps of one material over an (h, w) patch.

    Args:
        rng: random generator (texture and colour jitter).
        name: a key of :data:`MATERIALS`.
        h: patch height in pixels.
        w: patch width in pixels.
        px_per_mm: image scale, so that textures have a physical size.
        angle_rad: brushing direction in the image.
        center_xy: centre of concentric textures (patch pixels), default the patch centre.
        color: overrides the material's base colour.
        wear_from: handling marks (:func:`wear`) drawn from this generator, or, given an int, from
            ``side_rng(rng, wear_from)`` after the patch's own draws; None: none. They are drawn at the
            texture's resolution, before a large patch is scaled up.

    Returns:
        albedo (h, w, 3) float32, gloss (h, w) float32, mirror (h, w) float32.
    """
    mat = MATERIALS[name]
    cap = 8.0  # textures need no finer than 1/8 mm
    if px_per_mm > cap * 1.5:
        f = int(math.ceil(px_per_mm / cap))
        hh, ww = max(1, -(-h // f)), max(1, -(-w // f))
        cxy = None if center_xy is None else (center_xy[0] / f, center_xy[1] / f)
        a, g, m = material_patch(rng, name, hh, ww, px_per_mm=px_per_mm / f, angle_rad=angle_rad,
                                 center_xy=cxy, color=color)
        if wear_from is None:
            a = cv2.resize(a, (ww * f, hh * f), interpolation=cv2.INTER_LINEAR)[:h, :w]
            return np.ascontiguousarray(a), np.full((h, w), mat.gloss, np.float32), np.full((h, w), mat.mirror,
                                                                                              np.float32)
        wrng = side_rng(rng, wear_from) if isinstance(wear_from, int) else wear_from
        wear(wrng, a, g, m, name=name, px_per_mm=px_per_mm / f)
        a, g, m = (np.ascontiguousarray(cv2.resize(x, (ww * f, hh * f), interpolation=cv2.INTER_LINEAR)[:h, :w])
                   for x in (a, g, m))
        return a, g, m
    base = _jittered(rng, mat) if color is None else np.asarray(color, np.float32)
    s = mat.texture_strength
    tex = None
    if mat.texture == "mottle" and s > 0:
        tex = value_noise(rng, h, w, cell=max(2.0, 2.5 * px_per_mm), octaves=3, persistence=0.7)
        tex *= 0.5 * s
        tex += value_noise(rng, h, w, cell=max(2.0, 25.0 * px_per_mm), octaves=1) * (0.35 * s)
        tex += _grain(rng, h, w, 0.6 * s)
    elif mat.texture == "brushed" and s > 0:
        tex = streaks(rng, h, w, angle_rad=angle_rad, length_px=max(8.0, 12.0 * px_per_mm),
                      width_px=max(0.7, 0.08 * px_per_mm)) * (0.6 * s)
        tex += value_noise(rng, h, w, cell=max(2.0, 10.0 * px_per_mm), octaves=2) * (0.6 * s)
    elif mat.texture == "flycut" and s > 0:
        tex = flycut(rng, h, w, px_per_mm=px_per_mm, angle_rad=angle_rad) * s
        tex += _grain(rng, h, w, 0.4 * s)
    elif mat.texture == "rings" and s > 0:
        cx, cy = center_xy if center_xy is not None else (w / 2.0, h / 2.0)
        yy, xx = np.ogrid[:h, :w]
        rr = np.sqrt((xx - cx + 0.5) ** 2 + (yy - cy + 0.5) ** 2).astype(np.float32)
        tex = rings(rng, rr, period_px=max(1.0, 0.4 * px_per_mm)) * s
    elif mat.texture == "mirror" and s > 0:
        tex = value_noise(rng, h, w, cell=max(2.0, 20.0 * px_per_mm), octaves=2) * s
    if tex is None:
        albedo = np.empty((h, w, 3), np.float32)
        albedo[:] = base
    else:
        albedo = _tint(1.0 + tex, base)
    gloss = np.full((h, w), mat.gloss, np.float32)
    mirror = np.full((h, w), mat.mirror, np.float32)
    if wear_from is not None:
        wear(side_rng(rng, wear_from) if isinstance(wear_from, int) else wear_from, albedo, gloss, mirror, name=name,
             px_per_mm=px_per_mm)
    return albedo, gloss, mirror


# how much each material shows of handling: (scratches, dust, smudges); unlisted materials 0.5 each
_WEAR: dict[str, tuple[float, float, float]] = {
    "cast_aluminium": (0.6, 1.0, 0.6), "milled_aluminium": (1.0, 0.8, 0.8), "machined_aluminium": (1.0, 0.8, 0.8),
    "brushed_aluminium": (0.8, 0.6, 0.8), "lid_steel": (0.8, 0.6, 1.0), "platter": (0.05, 0.3, 0.3),
    "clamp": (0.6, 0.6, 0.8), "nickel": (0.8, 0.8, 1.0),
    "dark_coating": (0.5, 0.8, 0.6), "black_plastic": (0.4, 0.8, 0.6), "glossy_plastic": (0.6, 1.2, 1.0),
    "paper": (0.2, 0.6, 0.3), "white_plastic": (0.3, 0.6, 0.4), "gold": (0.3, 0.3, 0.5),
}


def wear(rng: np.random.Generator, albedo: np.ndarray, gloss: np.ndarray, mirror: np.ndarray, *, name: str,
         px_per_mm: float, amount: float = 1.0) -> None:
    """Handling marks on a part's patch, in place: fine scratches, dust and smudges.

    Real parts of an opened device are never clean: hairline scratches (0.5-8 mm long, a pixel
    wide, a few percent lighter or darker and less mirror-like), dust specks (0.05-0.3 mm, light
    on dark surfaces) and smudges (fingerprints and residue: soft patches of lower gloss). They are
    drawn at up to 12 px per mm and scaled up, so a 4608-px photo costs little more.
    """
    h, w = albedo.shape[:2]
    if h < 4 or w < 4 or amount <= 0:
        return
    if not (albedo.flags.c_contiguous and gloss.flags.c_contiguous and mirror.flags.c_contiguous):
        raise ValueError("wear: the albedo, gloss and mirror maps must be C-contiguous (they are changed in place)")
    ks, kd, km = (v * amount for v in _WEAR.get(name, (0.5, 0.5, 0.5)))
    f = max(1, int(math.ceil(px_per_mm / 12.0)))
    hh, ww, ppm = max(2, -(-h // f)), max(2, -(-w // f)), px_per_mm / f
    area_mm2 = hh * ww / (ppm * ppm)
    lines = np.zeros((hh, ww), np.uint8)
    n = int(rng.poisson(ks * area_mm2 / 25.0))
    if n:
        main = rng.uniform(0, math.pi)  # scratches share a direction or two (wiping, sliding)
        ang = np.where(rng.random(n) < 0.3, main + rng.normal(0, 0.15, n), rng.uniform(0, math.pi, n))
        ln = rng.lognormal(math.log(2.0), 0.6, n) * ppm
        pts = rng.uniform(0, 1, (n, 2)) * [ww, hh]
        d = np.stack([np.cos(ang), np.sin(ang)], 1) * (ln / 2)[:, None]
        segs = np.round(np.stack([pts - d, pts + d], 1) * 16).astype(np.int32)
        vals = rng.integers(40, 160, n)
        for (p1, p2), v in zip(segs, vals, strict=True):
            cv2.line(lines, (int(p1[0]), int(p1[1])), (int(p2[0]), int(p2[1])), int(v), 1, cv2.LINE_AA, 4)
    dust = np.zeros((hh, ww), np.uint8)
    n = int(rng.poisson(kd * area_mm2 / 60.0))
    if n:
        pts = np.round(rng.uniform(0, 1, (n, 2)) * [ww, hh] * 16).astype(np.int32)
        rr = np.maximum(8, np.round(rng.uniform(0.04, 0.16, n) * ppm * 16)).astype(np.int32)
        vals = rng.integers(60, 200, n)
        for (x, y), r, v in zip(pts, rr, vals, strict=True):
            cv2.circle(dust, (int(x), int(y)), int(r), int(v), -1, cv2.LINE_AA, 4)
    sm = value_noise(rng, hh, ww, cell=max(2.0, 6.0 * ppm), octaves=2)
    sm = np.clip(sm - 0.7, 0, 1.0) * np.float32(0.5 * km)  # soft patches over about a fifth of the part
    sign = np.float32(1.0 if rng.random() < 0.5 else -1.0)
    la = lines.astype(np.float32) * np.float32(1 / 255)
    du = dust.astype(np.float32) * np.float32(1 / 255)
    if f > 1:
        la, du, sm = (cv2.resize(a, (ww * f, hh * f), interpolation=cv2.INTER_LINEAR)[:h, :w] for a in (la, du, sm))
    # only the marked pixels change (elsewhere every factor below is exactly 1): a quarter of the patch
    idx = np.flatnonzero((la > 0) | (du > 0) | (sm > 0))
    if not len(idx):
        return
    la, du, sm = la.reshape(-1)[idx], du.reshape(-1)[idx], sm.reshape(-1)[idx]
    alb = albedo.reshape(-1, 3)
    sub = alb[idx]
    grey = sub.mean(axis=1)
    sub *= (1.0 + sign * np.float32(0.25) * la - np.float32(0.04) * sm)[:, None]
    # dust is light grey-brown: it shows on dark parts and greys the mirror
    a = (du * np.clip(1.2 - grey, 0.3, 1.0))[:, None]
    sub *= 1.0 - a
    sub += a * np.float32([0.62, 0.60, 0.56])
    alb[idx] = sub
    g, m = gloss.reshape(-1), mirror.reshape(-1)
    g[idx] *= np.clip(1.0 - 0.5 * sm - 0.6 * du, 0.2, 1.0)
    m[idx] *= np.clip(1.0 - 0.5 * la - 0.8 * du - 0.4 * sm, 0.0, 1.0)


def deposits(rng: np.random.Generator, albedo: np.ndarray, inside: np.ndarray, *, px_per_mm: float,
             residue: float = 0.0, gasket: float = 0.0) -> None:
    """What an opened casting collects along its walls, in place: colour only (the heights, and the
    gloss and mirror maps the stereo cloud's noise depends on, stay as they were).

    * ``residue`` (0-1): dried lubricant and dust, whitish powdery patches on the floor within
      about 8 mm of the walls, thickest in the corners (where a wall is near on two sides);
    * ``gasket`` (0-1): black rubber left by the lid's seal, smears along the rim's inner edge
      (0.3-1.8 mm from it), broken into pieces along the edge (at 1, a little over half of it).

    Args:
        rng: the random generator (a side generator: the layout's draws stay as they were).
        albedo: (H, W, 3) float32 albedo of the casting's patch (changed in place; C-contiguous).
        inside: (H, W) bool, True on the cavity (floor), False on the rim.
        px_per_mm: patch scale.
        residue: strength of the floor's deposits (0 = none).
        gasket: strength of the seal's rubber left on the rim (0 = none).
    """
    h, w = inside.shape
    if h < 8 or w < 8 or (residue <= 0 and gasket <= 0):
        return
    # distances worked out at up to 4 px per mm: the deposits are mm-sized and soft
    f = max(1, int(math.ceil(px_per_mm / 4.0)))
    hh, ww, ppm = max(2, -(-h // f)), max(2, -(-w // f)), px_per_mm / f
    ins = cv2.resize(inside.astype(np.uint8), (ww, hh), interpolation=cv2.INTER_NEAREST)
    # distances (mm) each measured only for what needs it; the patch's border is neither a wall nor a cavity
    a_res = np.zeros((hh, ww), np.float32)
    if residue > 0:
        # to the rim, inside the cavity
        d_in = cv2.distanceTransform(np.pad(ins, 1, constant_values=1), cv2.DIST_L2, 3)[1:-1, 1:-1] / np.float32(ppm)
        n = value_noise(rng, hh, ww, cell=max(2.0, 5.0 * ppm), octaves=3)
        # a corner (two walls within reach) collects more than a straight wall: the mean closeness
        # to a wall over a 12 mm box is larger there
        near = np.clip(1.0 - d_in / 8.0, 0, 1) * (ins > 0)
        corner = cv2.blur(near, (max(3, int(12 * ppm)) | 1,) * 2)
        a_res = np.clip((n - 0.6 + 2.0 * corner) * 0.9, 0, 1) * np.sqrt(near) * np.float32(residue)
        grain = rng.random((hh, ww)).astype(np.float32)  # powdery
        a_res *= (0.45 + 0.55 * grain) * np.float32(0.8)
    a_gas = np.zeros((hh, ww), np.float32)
    if gasket > 0:
        # to the cavity, on the rim
        d_out = cv2.distanceTransform(1 - np.pad(ins, 1), cv2.DIST_L2, 3)[1:-1, 1:-1] / np.float32(ppm)
        n = value_noise(rng, hh, ww, cell=max(2.0, 10.0 * ppm), octaves=2)
        width = 0.5 + 1.3 * np.clip(0.5 + 0.5 * n, 0, 1)  # 0.5-1.8 mm
        a_gas = ((d_out > 0.3) & (d_out < width) & (n > 0.8 - np.float32(gasket))).astype(np.float32)
        a_gas = cv2.GaussianBlur(a_gas, (0, 0), 0.6)
    if f > 1:
        a_res, a_gas = (cv2.resize(a, (ww * f, hh * f), interpolation=cv2.INTER_LINEAR)[:h, :w] for a in (a_res, a_gas))
    alb = albedo.reshape(-1, 3)
    # the residue stays on the floor and the rubber on the rim (the coarse grid's blend crosses the edge)
    for a, col, where in ((a_res, (0.64, 0.63, 0.60), inside), (a_gas, (0.05, 0.05, 0.055), ~inside)):
        idx = np.flatnonzero((a > 0.01) & where)
        if len(idx):
            av = a.reshape(-1)[idx, None]
            alb[idx] = alb[idx] * (1.0 - av) + av * np.float32(col)


# ------------------------------------------------------------------------------------------
# backgrounds
# ------------------------------------------------------------------------------------------

BACKGROUNDS = ("wood", "mat", "steel")


def background(rng: np.random.Generator, h: int, w: int, *, kind: str, px_per_mm: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A table surface: albedo (h, w, 3), gloss (h, w), mirror (h, w), all float32.

    Args:
        rng: the random generator.
        h: height in pixels.
        w: width in pixels.
        kind: ``"wood"`` (planks with grain), ``"mat"`` (rubber / ESD mat, optional grid) or
            ``"steel"`` (brushed steel sheet).
        px_per_mm: image scale at the table, so that the grain has a physical size.
    """
    f = max(1, int(px_per_mm // 4))  # textures need no more than ~4 px/mm
    if f == 1:
        return _background(rng, h, w, kind=kind, px_per_mm=px_per_mm)
    hh, ww = -(-h // f), -(-w // f)
    a, g, m = _background(rng, hh, ww, kind=kind, px_per_mm=px_per_mm / f)
    a = cv2.resize(a, (ww * f, hh * f), interpolation=cv2.INTER_LINEAR)[:h, :w]
    return np.ascontiguousarray(a), np.full((h, w), float(g.flat[0]), np.float32), np.zeros((h, w), np.float32)


def _background(rng: np.random.Generator, h: int, w: int, *, kind: str, px_per_mm: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if kind == "wood":
        hue = rng.uniform(0, 1)
        base = np.array([0.78, 0.62, 0.40], np.float32) * (1 - 0.35 * hue) + \
            np.array([0.55, 0.36, 0.22], np.float32) * (0.35 * hue)
        base *= rng.uniform(0.8, 1.1)
        ang = rng.choice([0.0, math.pi / 2]) + rng.normal(0, 0.03)
        grain = streaks(rng, h, w, angle_rad=ang, length_px=60.0 * px_per_mm, width_px=0.6 * px_per_mm)
        warp = value_noise(rng, h, w, cell=40.0 * px_per_mm, octaves=2)
        if abs(math.cos(ang)) > 0.5:
            across = np.arange(h, dtype=np.float32)[:, None] / np.float32(px_per_mm)
        else:
            across = np.arange(w, dtype=np.float32)[None, :] / np.float32(px_per_mm)
        lines = np.sin((across + 6.0 * warp) * np.float32(rng.uniform(0.8, 1.6)))
        lines *= lines
        lines *= lines
        lines *= lines
        plank = rng.uniform(70, 140)
        edge = (np.abs(((across + rng.uniform(0, plank)) % plank) - plank / 2) > plank / 2 - 0.4)
        tone = 1.0 + 0.06 * grain - 0.10 * lines - 0.25 * edge + 0.05 * value_noise(
            rng, h, w, cell=30.0 * px_per_mm)
        albedo = _tint(tone, base)
        gloss = np.full((h, w), 0.15, np.float32)
    elif kind == "mat":
        base = [np.array([0.12, 0.30, 0.22]), np.array([0.12, 0.20, 0.35]), np.array([0.20, 0.20, 0.21]),
                np.array([0.55, 0.55, 0.52])][int(rng.integers(0, 4))].astype(np.float32)
        base *= rng.uniform(0.85, 1.15)
        tone = 1.0 + 0.04 * value_noise(rng, h, w, cell=3.0 * px_per_mm, octaves=3) + \
            0.03 * value_noise(rng, h, w, cell=60.0 * px_per_mm, octaves=1)
        albedo = _tint(tone, base)
        if rng.random() < 0.5:
            step = 10.0 * px_per_mm
            img = np.zeros((h, w), np.uint8)
            off = rng.uniform(0, step, 2)
            for x in np.arange(off[0], w, step):
                cv2.line(img, (int(x * 16), 0), (int(x * 16), h * 16), 255, max(1, int(0.3 * px_per_mm)),
                         cv2.LINE_AA, shift=4)
            for y in np.arange(off[1], h, step):
                cv2.line(img, (0, int(y * 16)), (w * 16, int(y * 16)), 255, max(1, int(0.3 * px_per_mm)),
                         cv2.LINE_AA, shift=4)
            line_col = np.array([0.8, 0.85, 0.8], np.float32)
            a = (img.astype(np.float32) * (0.35 / 255.0))[..., None]
            albedo = albedo * (1 - a) + line_col * a
        gloss = np.full((h, w), 0.05, np.float32)
    elif kind == "steel":
        base = np.array([0.55, 0.56, 0.57], np.float32) * rng.uniform(0.8, 1.1)
        tex = 0.05 * streaks(rng, h, w, angle_rad=rng.uniform(0, math.pi), length_px=40 * px_per_mm,
                             width_px=0.2 * px_per_mm)
        tex += 0.05 * value_noise(rng, h, w, cell=50 * px_per_mm, octaves=2)
        albedo = _tint(1.0 + tex, base)
        gloss = np.full((h, w), 0.45, np.float32)
    else:
        from ..errors import InputError

        raise InputError(f"background: expected one of {BACKGROUNDS}, found {kind!r}")
    mirror = np.zeros((h, w), np.float32)
    return albedo.astype(np.float32, copy=False), gloss, mirror


# ------------------------------------------------------------------------------------------
# lighting
# ------------------------------------------------------------------------------------------


def kelvin_to_rgb(kelvin: float) -> np.ndarray:
    """RGB (max 1) of a black body at ``kelvin`` (Tanner Helland's fit), float32 (3,)."""
    t = kelvin / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * math.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307)
    c = np.clip(np.array([r, g, b], np.float32), 0, 255) / 255.0
    return c / c.max()


@dataclass(frozen=True)
class Lighting:
    """The light in the room.

    Attributes:
        azimuth_rad: direction the key light comes from, in the image plane (0 = from +x).
        elevation_rad: key light elevation above the table (pi/2 = straight above).
        intensity: key light strength.
        kelvin: colour temperature of the key light.
        ambient: strength of the diffuse room light (sky).
        ambient_kelvin: its colour temperature.
        shadow_softness_mm: penumbra width of the shadows.
        shadow_strength: 0 = no shadows, 1 = black shadows.
        white_balance_error: residual colour cast after the camera's white balance.
    """

    azimuth_rad: float = 0.8
    elevation_rad: float = 0.9
    intensity: float = 0.75
    kelvin: float = 5000.0
    ambient: float = 0.45
    ambient_kelvin: float = 6500.0
    shadow_softness_mm: float = 2.0
    shadow_strength: float = 0.6
    white_balance_error: tuple[float, float, float] = (1.0, 1.0, 1.0)
    spot_xy: tuple[float, float] = (0.5, 0.5)
    spot_radius: float = 1.5


def random_lighting(rng: np.random.Generator, *, preset: str | None = None) -> Lighting:
    """A random room light; ``preset`` picks ``"soft"``, ``"lamp"`` (hard, warm, low) or ``"bright"``."""
    preset = preset or str(rng.choice(["soft", "lamp", "bright"], p=[0.45, 0.3, 0.25]))
    wb = tuple(float(v) for v in np.clip(rng.normal(1.0, 0.035, 3), 0.9, 1.1))
    spot = (float(rng.uniform(-0.3, 1.3)), float(rng.uniform(-0.3, 1.3)))
    from dataclasses import replace

    return replace(_preset(rng, preset, wb), spot_xy=spot,
                   spot_radius=float(rng.uniform(0.5, 1.0) if preset == "lamp" else rng.uniform(0.9, 2.5)))


def _preset(rng: np.random.Generator, preset: str, wb: tuple[float, ...]) -> Lighting:
    if preset == "soft":
        return Lighting(rng.uniform(0, 2 * math.pi), rng.uniform(0.9, 1.35), rng.uniform(0.35, 0.55),
                        rng.uniform(4500, 6500), rng.uniform(0.55, 0.75), rng.uniform(5500, 7500),
                        rng.uniform(4.0, 10.0), rng.uniform(0.25, 0.45), wb)
    if preset == "lamp":
        return Lighting(rng.uniform(0, 2 * math.pi), rng.uniform(0.6, 1.0), rng.uniform(0.6, 0.85),
                        rng.uniform(2900, 4200), rng.uniform(0.25, 0.4), rng.uniform(4500, 6500),
                        rng.uniform(0.8, 2.5), rng.uniform(0.55, 0.8), wb)
    return Lighting(rng.uniform(0, 2 * math.pi), rng.uniform(1.0, 1.45), rng.uniform(0.5, 0.7),
                    rng.uniform(5000, 6500), rng.uniform(0.5, 0.65), rng.uniform(6000, 8000),
                    rng.uniform(2.0, 5.0), rng.uniform(0.35, 0.55), wb)


def room_environment(rng: np.random.Generator, *, h: int = 192, w: int = 256) -> np.ndarray:
    """What a mirror-like part reflects: walls, ceiling lights, windows, the camera above.

    Returns:
        (h, w, 3) float32 radiance, roughly 0..1.5, indexed by normalised image position.
    """
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    grad = rng.uniform(0.3, 0.55) + 0.25 * np.cos(xx / w * rng.uniform(0.5, 2.0) + rng.uniform(0, 6.28)) * \
        np.cos(yy / h * rng.uniform(0.5, 2.0) + rng.uniform(0, 6.28))
    env = np.repeat(grad[..., None], 3, axis=2) * kelvin_to_rgb(rng.uniform(5000, 8000))
    env += 0.04 * value_noise(rng, h, w, cell=48, octaves=2)[..., None]
    for _ in range(int(rng.integers(1, 4))):  # lamps and windows
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        ax, ay = rng.uniform(4, 30), rng.uniform(3, 20)
        col = kelvin_to_rgb(rng.uniform(3000, 8000)) * rng.uniform(0.5, 1.3)
        m = np.zeros((h, w), np.float32)
        cv2.ellipse(m, (int(cx), int(cy)), (int(ax), int(ay)), rng.uniform(0, 180), 0, 360, 1.0, -1)
        env += cv2.GaussianBlur(m, (0, 0), rng.uniform(1.5, 6))[..., None] * col
    for _ in range(int(rng.integers(0, 3))):  # ceiling panels and windows: hard-edged and bright
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        box = cv2.boxPoints(((cx, cy), (rng.uniform(0.1, 0.6) * w, rng.uniform(0.05, 0.3) * h),
                             rng.uniform(0, 180)))
        m = np.zeros((h, w), np.float32)
        cv2.fillPoly(m, [np.int32(box * 16)], 1.0, cv2.LINE_AA, 4)
        env += cv2.GaussianBlur(m, (0, 0), rng.uniform(0.5, 2.0))[..., None] * \
            (kelvin_to_rgb(rng.uniform(4000, 9000)) * rng.uniform(0.3, 0.8))
    for _ in range(int(rng.integers(1, 4))):  # dark things: camera, stand, a person, a shelf
        cx, cy = rng.uniform(0.2, 0.8) * w, rng.uniform(0.2, 0.8) * h
        m = np.zeros((h, w), np.float32)
        cv2.ellipse(m, (int(cx), int(cy)), (int(rng.uniform(4, 25)), int(rng.uniform(4, 25))),
                    rng.uniform(0, 180), 0, 360, 1.0, -1)
        warm = np.array([0.5, 0.32, 0.18], np.float32) if rng.random() < 0.4 else np.array([0.1, 0.1, 0.1], np.float32)
        a = cv2.GaussianBlur(m, (0, 0), rng.uniform(2, 8))[..., None] * rng.uniform(0.4, 0.9)
        env = env * (1 - a) + warm * a
    return np.clip(env, 0, 2).astype(np.float32)


def _lowres(a: np.ndarray, factor: int) -> np.ndarray:
    if factor <= 1:
        return a
    return cv2.resize(a, (max(1, a.shape[1] // factor), max(1, a.shape[0] // factor)),
                      interpolation=cv2.INTER_AREA)


def _up(a: np.ndarray, w: int, h: int) -> np.ndarray:
    if a.shape[0] == h and a.shape[1] == w:
        return a
    return cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR)


_ROUND_MM = 3.0  # edge rounding: height differences (mm) well above this are steps between surfaces
_VIEW_TAN = 0.45  # tan of half the camera's horizontal field of view (~48 degrees across)


def _light_rows(rs: slice, gx: np.ndarray, gy: np.ndarray, gl: np.ndarray, mr: np.ndarray, shadow_l: np.ndarray,
                fall: np.ndarray, ao: np.ndarray, mult: np.ndarray, add: np.ndarray, l_dir: tuple[float, float, float],
                key: np.ndarray, amb: np.ndarray, env: np.ndarray, box: tuple[int, int, int, int] | None,
                h: int, w: int) -> None:
    """The per-pixel part of :func:`shade` for the rows ``rs``: writes ``mult`` and ``add``."""
    inv = 1.0 / np.sqrt(gx * gx + gy * gy + 1.0)
    nx, ny, nz = -gx * inv, -gy * inv, inv  # (image x, image y, up)
    lx, ly, lz = l_dir
    ndl = np.maximum(nx * lx + ny * ly + nz * lz, 0.0)
    # the half vector between the light and the direction to the camera above the image centre:
    # the view tilts towards the edges, so a flat glossy part shows its highlight where the lamp's
    # reflection is, not over its whole face
    vx = ((0.5 - (np.arange(w, dtype=np.float32) + 0.5) / w) * np.float32(2 * _VIEW_TAN))[None, :]
    vy = ((0.5 - (np.arange(rs.start, rs.stop, dtype=np.float32) + 0.5) / h)
          * np.float32(2 * _VIEW_TAN * h / w))[:, None]
    hx, hy = lx + vx, ly + vy
    hz = lz + 1.0  # (vx, vy, 1) is not normalised: the tilt is small, its length is nearly 1
    ndh = (nx * hx + ny * hy + nz * np.float32(hz)) / np.sqrt(hx * hx + hy * hy + np.float32(hz * hz))
    np.maximum(ndh, 0.0, out=ndh)
    shadow = shadow_l * fall
    sky = ao * (0.6 + 0.4 * nz)
    dw = ndl * shadow
    # specular: two Blinn-Phong lobes without pow: (n.h)^8 and (n.h)^64
    d2 = ndh * ndh
    d4 = d2 * d2
    d8 = d4 * d4
    d64 = d8 * d8
    d64 *= d64
    spec = gl * (0.25 * d8 + 1.2 * d64) * shadow
    # per colour plane, then merged: a (h, w, 1) * (3,) broadcast is several times slower
    cv2.merge([sky * amb[c] + dw * key[c] for c in range(3)], dst=mult)
    y0 = y1 = x0 = x1 = 0
    if box is not None:
        y0, y1 = max(box[0], rs.start), min(box[1], rs.stop)
        x0, x1 = box[2], box[3]
        if y1 > y0:
            # a mirror shows the room (the lamps are in ``env``), not the key light's broad lobe: with
            # the camera straight above, that lobe lit a whole flat platter white under a high light
            spec[y0 - rs.start: y1 - rs.start, x0:x1] *= 1.0 - mr[y0:y1, x0:x1]
    _tint(spec, key, dst=add)
    # room reflection: out = (1 - m) * albedo * lum + m * refl * (0.55 + 0.45 albedo) * s + spec
    if box is None or y1 <= y0:
        return
    eh, ew = env.shape[:2]
    b0, b1 = y0 - rs.start, y1 - rs.start  # the box's rows in this band
    yy = (np.arange(y0, y1, dtype=np.float32)[:, None] + 0.5) / h
    xx = (np.arange(x0, x1, dtype=np.float32)[None, :] + 0.5) / w
    mx = (xx * 0.8 + 0.1 + 0.9 * nx[b0:b1, x0:x1]) * (ew - 1)
    my = (yy * 0.8 + 0.1 + 0.9 * ny[b0:b1, x0:x1]) * (eh - 1)
    refl = cv2.remap(env, mx.astype(np.float32), my.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)
    m = mr[y0:y1, x0:x1]
    wr = m * (0.35 + 0.65 * shadow_l[b0:b1, x0:x1])
    refl *= cv2.merge([wr, wr, wr])
    sub = mult[b0:b1, x0:x1]
    keep = 1.0 - m
    sub *= cv2.merge([keep, keep, keep])
    sub += 0.45 * refl
    add[b0:b1, x0:x1] += 0.55 * refl


def shade(height: np.ndarray, albedo: np.ndarray, gloss: np.ndarray, mirror: np.ndarray, *,
          light: Lighting, env: np.ndarray, px_per_mm: float, bevel_mm: float = 0.25,
          max_px_per_mm: float = 8.0) -> np.ndarray:
    """Light the scene: the colour each pixel sends to the camera.

    The light is computed as ``albedo * mult + add`` where ``mult`` (diffuse light, the share
    kept by mirror-like parts) and ``add`` (specular highlights, room reflection) come from
    the height map's normals; both are computed at up to ``max_px_per_mm`` and upsampled, so
    very large images cost little more than the albedo itself.

    Args:
        height: (H, W) float32 height above the table (m).
        albedo: (H, W, 3) float32 base colour, display space 0..1.
        gloss: (H, W) float32 specular strength.
        mirror: (H, W) float32 share of the colour that is the room's reflection.
        light: the room light.
        env: (h, w, 3) room radiance from :func:`room_environment`.
        px_per_mm: image scale.
        bevel_mm: edges are rounded over this width (normals come from the height map smoothed by a
            bilateral filter of this sigma: surfaces ``_ROUND_MM`` apart and more do not mix).
        max_px_per_mm: resolution of the lighting computation.

    Returns:
        (H, W, 3) float32 radiance, display space (not clipped). ``albedo`` is overwritten.
    """
    H, W = height.shape
    fs = max(1, int(round(px_per_mm / max_px_per_mm)))
    if fs > 1:
        hw_, hh_ = -(-W // fs), -(-H // fs)
        hgt = cv2.resize(height, (hw_, hh_), interpolation=cv2.INTER_AREA)
        alb = cv2.resize(albedo, (hw_, hh_), interpolation=cv2.INTER_AREA)
        gl = cv2.resize(gloss, (hw_, hh_), interpolation=cv2.INTER_AREA)
        mr = cv2.resize(mirror, (hw_, hh_), interpolation=cv2.INTER_AREA)
        ppm = px_per_mm / fs
    else:
        hgt, alb, gl, mr, ppm = height, albedo, gloss, mirror, px_per_mm
    h, w = hgt.shape
    hmm = hgt * np.float32(1000.0 * ppm)  # height in pixel units
    # edges are rounded by smoothing each surface with its own level only (a bilateral filter):
    # a Gaussian over a tall step slopes across +-2.5 sigma whatever the step's height, which
    # drew a dark band along every part's edge; this way a part's top stays flat up to its rim
    # and the wall below it (unseen from above) is a one-pixel step
    sig = max(0.5, bevel_mm * ppm)
    hs = cv2.bilateralFilter(hmm, 2 * int(math.ceil(3 * sig)) + 1, float(_ROUND_MM * ppm), sig)
    gx = cv2.Sobel(hs, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(hs, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    np.clip(gx, -1.3, 1.3, out=gx)
    np.clip(gy, -1.3, 1.3, out=gy)

    # shadows and ambient occlusion at low resolution (they are soft anyway)
    f = max(1, int(round(min(h, w) / 400)))
    hl = _lowres(hmm, f) / f  # height in low-res pixel units
    occ = np.zeros_like(hl)
    dirx, diry = math.cos(light.azimuth_rad), math.sin(light.azimuth_rad)
    tan_e = max(math.tan(light.elevation_rad), 0.05)
    reach = min(float(hl.max()) / tan_e + 1.0, 0.25 * max(hl.shape))
    steps = 10
    for k in range(1, steps + 1):
        t = reach * k / steps
        M = np.float32([[1, 0, t * dirx], [0, 1, t * diry]])
        sh = cv2.warpAffine(hl, M, (hl.shape[1], hl.shape[0]), flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        np.maximum(occ, sh - hl - t * tan_e, out=occ)
    soft = max(0.5, light.shadow_softness_mm * ppm / f)
    shadow = 1.0 - light.shadow_strength * np.clip(occ / (0.6 * soft + 1.0), 0, 1)
    hard = shadow
    shadow = cv2.GaussianBlur(shadow, (0, 0), soft)
    # the penumbra lies on the floor: the blur must not darken the top of the part that casts it
    # (a dark band along the edge facing its shadow)
    top = hl > cv2.GaussianBlur(hl, (0, 0), soft) + np.float32(0.5)
    shadow = np.where(top, np.maximum(shadow, hard), shadow)
    ao_sig = max(1.0, 3.0 * ppm / f)
    ao = cv2.GaussianBlur(hl, (0, 0), ao_sig) - hl
    ao = 1.0 - 0.5 * np.clip(ao / (3.0 * ppm / f), 0, 1)
    # and the walls of a deep cavity hide part of the room from its floor near them
    # (the surroundings' mean height, blurred over 8 mm, at a quarter of this resolution: it is smooth)
    q = 4 if min(hl.shape) >= 64 else 1
    hq = cv2.resize(hl, (max(1, hl.shape[1] // q), max(1, hl.shape[0] // q)), interpolation=cv2.INTER_AREA)
    around = cv2.resize(cv2.GaussianBlur(hq, (0, 0), max(1.0, 8.0 * ppm / f / q)), (hl.shape[1], hl.shape[0]),
                        interpolation=cv2.INTER_LINEAR)
    ao *= 1.0 - 0.3 * np.clip((around - hl) / (8.0 * ppm / f), 0, 1)
    # the key light falls off away from the lamp's spot
    lh_, lw_ = hl.shape
    yy_, xx_ = np.mgrid[:lh_, :lw_].astype(np.float32)
    d2 = ((xx_ / lw_ - light.spot_xy[0]) ** 2 + (yy_ / lh_ - light.spot_xy[1]) ** 2) / light.spot_radius ** 2
    fall = (1.25 / (1.0 + d2)).astype(np.float32)
    shadow_l = _up(shadow.astype(np.float32), w, h)
    fall = _up(fall, w, h)
    ao = _up(ao.astype(np.float32), w, h)

    key = kelvin_to_rgb(light.kelvin) * np.float32(light.intensity)
    amb = kelvin_to_rgb(light.ambient_kelvin) * np.float32(light.ambient)
    # the camera's automatic white balance takes out most of the illuminant's colour
    illum = key + amb
    awb = (illum.mean() / illum) ** np.float32(0.85)
    key, amb = key * awb, amb * awb
    ce, se = math.cos(light.elevation_rad), math.sin(light.elevation_rad)
    lx, ly, lz = ce * math.cos(light.azimuth_rad), ce * math.sin(light.azimuth_rad), se
    box = None  # the rows and columns with mirror-like pixels
    if float(mr.max()) > 0.0:
        rows = np.nonzero(mr.max(axis=1) > 0)[0]
        cols = np.nonzero(mr.max(axis=0) > 0)[0]
        box = (rows[0], rows[-1] + 1, cols[0], cols[-1] + 1)
    mult = np.empty((h, w, 3), np.float32)
    add = np.empty((h, w, 3), np.float32)
    # the rest is per pixel: done in bands of rows that stay in the cache (the same numbers)
    band = max(8, (1 << 16) // max(1, w))
    for r0 in range(0, h, band):
        r1 = min(h, r0 + band)
        rs = slice(r0, r1)
        _light_rows(rs, gx[rs], gy[rs], gl[rs], mr, shadow_l[rs], fall[rs], ao[rs], mult[rs], add[rs],
                    (lx, ly, lz), key, amb, env, box, h, w)
    del alb
    if fs > 1:
        mult = cv2.resize(mult, (W, H), interpolation=cv2.INTER_LINEAR)
        add = cv2.resize(add, (W, H), interpolation=cv2.INTER_LINEAR)
    out = albedo
    out *= mult
    out += add
    return out


# ------------------------------------------------------------------------------------------
# camera
# ------------------------------------------------------------------------------------------

_NOISE_TILE = 512
_LUT_N = 4096
_LUT_MAX = 1.6
_AE_LIMIT = 1.1  # radiance the automatic exposure keeps the 98th percentile under (245 on the tone curve)


def _tone_lut() -> np.ndarray:
    x = np.arange(_LUT_N, dtype=np.float64) * (_LUT_MAX / (_LUT_N - 1))
    knee = 0.8
    y = np.where(x < knee, x, knee + (1 - knee) * (1 - np.exp(-(x - knee) / (1 - knee) * 1.1)))
    return np.clip(y * 255.0 + 0.5, 0, 255).astype(np.uint8)


_TONE_LUT = _tone_lut()


def camera_effects(rng: np.random.Generator, radiance: np.ndarray, *, light: Lighting,
                   exposure: float = 1.0, noise: float = 0.012, blur_px: float = 0.6,
                   vignette: float = 0.25, jpeg_quality: int | None = 90) -> np.ndarray:
    """Turn radiance into the camera's 8-bit RGB image.

    Args:
        rng: the random generator (noise, JPEG).
        radiance: (H, W, 3) float32 from :func:`shade` (overwritten).
        light: for the residual white-balance cast.
        exposure: gain before clipping.
        noise: standard deviation of the sensor noise (0..1 scale), brighter pixels get more.
        blur_px: defocus blur sigma in pixels (0 = none).
        vignette: darkening of the corners (0 = none).
        jpeg_quality: JPEG round trip at this quality, None = none.

    Returns:
        (H, W, 3) uint8 RGB.
    """
    H, W = radiance.shape[:2]
    gain = np.asarray(light.white_balance_error, np.float32) * np.float32(exposure)
    # vignetting as a small map, upsampled, with the white-balance gain folded in
    vh, vw = 33, 45
    yy, xx = np.mgrid[:vh, :vw].astype(np.float32)
    r2 = ((xx / (vw - 1) - 0.5) ** 2 + (yy / (vh - 1) - 0.5) ** 2) * 2.0
    vig = (1.0 - vignette * r2 ** 1.2).astype(np.float32)[..., None] * gain * np.float32(_LUT_N / _LUT_MAX)
    vig = cv2.resize(vig, (W, H), interpolation=cv2.INTER_LINEAR)
    np.multiply(radiance, vig, out=radiance)
    # automatic exposure protects the highlights: where more than 2 % of the picture would
    # reach the top of the tone curve, the gain comes down until 2 % does (a bright lamp over
    # bright metal read as a line drawing, with up to 40 % of the pixels at 255)
    sample = radiance[::8, ::8].max(axis=2)
    q = float(np.percentile(sample, 98.0))
    limit = _AE_LIMIT * (_LUT_N - 1) / _LUT_MAX
    if q > limit:
        radiance *= np.float32(limit / q)
    np.clip(radiance, 0, _LUT_N - 1, out=radiance)
    img = np.take(_TONE_LUT, radiance.astype(np.uint16))  # soft shoulder: highlights roll off
    if noise > 0:
        t = _NOISE_TILE
        tile = (rng.standard_normal((t, t, 3), dtype=np.float32) * np.float32(noise * 255.0)).astype(np.int16)
        ny, nx = -(-H // t), -(-W // t)
        oy, ox = (int(v) for v in rng.integers(0, t, 2))
        big = np.tile(np.roll(tile, (oy, ox), axis=(0, 1)), (ny, nx, 1))[:H, :W]
        img = cv2.add(img, big, dtype=cv2.CV_8U)  # saturating: clip(img + noise, 0, 255)
    if blur_px > 0.05:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    if jpeg_quality is not None:
        bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        if ok:
            img = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(img)


def random_camera(rng: np.random.Generator, noise_rng: np.random.Generator, radiance: np.ndarray, *,
                  light: Lighting, noisy: bool = True, exposure: tuple[float, float] = (0.85, 1.15),
                  blur_px: tuple[float, float] = (0.4, 1.2)) -> np.ndarray:
    """:func:`camera_effects` with settings drawn from ``rng`` (exposure, noise, blur, vignetting,
    JPEG quality), the noise itself from ``noise_rng``; ``noisy=False``: a clean camera (slight
    blur only, no noise, vignetting or JPEG).
    """
    if not noisy:
        return camera_effects(noise_rng, radiance, light=light, noise=0.0, blur_px=0.5, vignette=0.0,
                              jpeg_quality=None)
    return camera_effects(noise_rng, radiance, light=light, exposure=float(rng.uniform(*exposure)),
                          noise=float(rng.uniform(0.004, 0.02)), blur_px=float(rng.uniform(*blur_px)),
                          vignette=float(rng.uniform(0.05, 0.35)), jpeg_quality=int(rng.integers(70, 96)))
