"""Graphics cards at three disassembly stages, built as 2.5D layers.

The component labels are the graphics-card classes of :data:`reclaim.components.taxonomy.GPU_CLASSES`
(``bay`` is the cooler shroud there). The stages :data:`GPU_STAGES` are:

* ``shroud_on``: the card lies on its back, cooler up: the plastic or aluminium shroud with one to
  three axial fans (or a blower's radial fan), the fin stack showing through the fans and along
  the top edge, heat pipes bending out of the fins (some with crimped, flattened ends), the I/O
  bracket, the power connectors in a notch of the shroud, the PCB with its gold PCIe fingers
  below the shroud; small dark Phillips or Torx screws hold the shroud.
* ``cooler_off``: the cooler is off: the board in green, black, blue or red solder mask with
  traces, silkscreen, passives, the GPU package and die (``socket``) with thermal paste, the
  memory chips around it, the VRM (chokes, power stages, polymer capacitors), power connectors,
  display connectors on the bracket, empty mounting holes; sometimes a finned VRM heat sink is
  still screwed on.
* ``pcb_back``: the card upside down, resting on its cooler: the back of the board (solder
  joints, capacitor array behind the die, labels) or a backplate, the spring-loaded screws of
  the die's X bracket, the small screws that hold the cooler, warranty stickers.

:func:`build_gpu` lays a card out in its own millimetre frame (x from the bracket along the
card, y from the top edge to the PCIe fingers), varying what brands vary (length, number of
fans, shroud colour and facets, mask colour, memory layout, VRM size, screw types and
finishes), and damages about 5% of cards (a broken fan blade, a missing screw, a scratched
shroud).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from .hdd import HDDBuild, _brighten_drawn, _Builder
from .materials import value_noise
from .scene2d import NEG, Canvas, Layer, circle_mm, rect_mm
from .wires import _tube_layer

__all__ = ["GPU_STAGES", "GPU_FORMS", "build_gpu", "gpu_footprint"]

GPU_STAGES: tuple[str, ...] = ("shroud_on", "cooler_off", "pcb_back")
_STAGE_P = (0.4, 0.35, 0.25)
#: cooler designs: open-air coolers with one, two or three axial fans, or a blower
GPU_FORMS: tuple[str, ...] = ("1fan", "2fan", "3fan", "blower")
_FORM_P = (0.15, 0.45, 0.3, 0.1)
_LENGTH_MM = {"1fan": (170.0, 205.0), "2fan": (205.0, 270.0), "3fan": (265.0, 300.0), "blower": (240.0, 270.0)}
_MASKS = ("solder_mask_black", "solder_mask_green", "solder_mask_blue", "red")
_RED_MASK = (0.42, 0.06, 0.06)
_DARK_FINISH = ("black", "dark_grey", "silver")
_FINISH_P = (0.55, 0.3, 0.15)


def gpu_footprint(rng: np.random.Generator, form_factor: str | None = None) -> tuple[str, tuple[float, float]]:
    """A card's cooler design and its footprint (length along the card, height incl. the fingers), mm.

    Raises:
        InputError: for an unknown form factor.
    """
    ff = form_factor or str(rng.choice(GPU_FORMS, p=_FORM_P))
    if ff not in GPU_FORMS:
        raise InputError(f"form_factor: expected one of {', '.join(GPU_FORMS)} for gpu, found {ff!r}")
    L = float(rng.uniform(*_LENGTH_MM[ff]))
    Wd = float(rng.uniform(105.0, 112.0) if ff == "blower" else rng.uniform(100.0, 125.0))
    return ff, (L, Wd)


# ------------------------------------------------------------------------------------------
# small drawing helpers (on a layer's own patch)
# ------------------------------------------------------------------------------------------


def _paint(lay: Layer, m: np.ndarray, color=None, *, gloss: float | None = None, mirror: float | None = None,
           dh_mm: float = 0.0, tone: float = 0.0, rng: np.random.Generator | None = None,
           window: tuple[slice, slice] | None = None) -> np.ndarray:
    """Set the appearance (and raise the height) of a layer where ``m`` holds; returns the mask used.

    ``window``: ``m`` covers only this window of the layer's patch (see ``_Builder.local_window``).
    """
    sl = window if window is not None else (slice(None), slice(None))
    height, albedo = lay.height[sl], lay.albedo[sl]
    on = m & np.isfinite(height)
    if not on.any():
        return on
    if color is not None:
        c = np.asarray(color, np.float32)
        if tone and rng is not None:
            n = int(on.sum())
            albedo[on] = c * (1.0 + tone * rng.standard_normal((n, 1))).astype(np.float32)
        else:
            albedo[on] = c
    if gloss is not None:
        lay.gloss[sl][on] = np.float32(gloss)
    if mirror is not None:
        lay.mirror[sl][on] = np.float32(mirror)
    if dh_mm:
        height[on] += np.float32(dh_mm * 1e-3)
    return on


def _axis_px(b: _Builder, h_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image origin of device (0, 0) and unit image vectors of the device x and y axes."""
    o = np.array(b.px((0.0, 0.0), h_mm))
    ex = np.array(b.px((1.0, 0.0), h_mm)) - o
    ey = np.array(b.px((0.0, 1.0), h_mm)) - o
    return o, ex / np.linalg.norm(ex), ey / np.linalg.norm(ey)


def _device_xy(b: _Builder, lay: Layer, h_mm: float, *, window: tuple[slice, slice] | None = None,
               ) -> tuple[np.ndarray, np.ndarray]:
    """Device mm coordinates (x, y) of every pixel of a layer's patch (or of ``window`` of it)."""
    o, ex, ey = _axis_px(b, h_mm)
    ppm = b.c.proj.px_per_mm(h_mm * 1e-3)
    xx, yy = b.grid(lay, window)
    dx, dy = xx - np.float32(o[0]), yy - np.float32(o[1])
    return ((dx * ex[0] + dy * ex[1]) / ppm).astype(np.float32), ((dx * ey[0] + dy * ey[1]) / ppm).astype(np.float32)


def _traces(b: _Builder, lay: Layer, rng: np.random.Generator, n: int, *, strength: float = 0.3,
            width_mm: float = 0.25) -> None:
    """Copper traces under the solder mask: Manhattan polylines a little lighter than the mask, vias."""
    h, w = lay.height.shape
    ppm = b.c.proj.px_per_mm(float(lay.meta.get("h_mm", 0.0)) * 1e-3)
    tr = np.zeros((h, w), np.uint8)
    for _ in range(n):
        p = rng.uniform(0, 1, 2) * [w, h]
        pts = [p.copy()]
        a = rng.integers(0, 8) * math.pi / 4
        for _k in range(int(rng.integers(2, 6))):
            p = p + rng.uniform(4, 30) * ppm * np.array([math.cos(a), math.sin(a)])
            pts.append(p.copy())
            a += rng.choice([-1, 1]) * math.pi / 4
        cv2.polylines(tr, [np.int32(np.array(pts) * 16)], False, 255, max(1, int(width_mm * ppm)), cv2.LINE_AA, 4)
        cv2.circle(tr, tuple(int(v * 16) for v in pts[-1]), int(0.45 * ppm * 16), 255, -1, cv2.LINE_AA, 4)
    _brighten_drawn(lay.albedo, tr, strength, 0.02)


def _bus(b: _Builder, lay: Layer, rng: np.random.Generator, p0, p1, n: int, pitch_mm: float, h_mm: float) -> None:
    """A bundle of parallel traces (the memory bus) from ``p0`` to ``p1`` (device mm), with a jog."""
    h, w = lay.height.shape
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    nrm = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
    mid = p0 + d * rng.uniform(0.3, 0.7)
    ppm = b.c.proj.px_per_mm(h_mm * 1e-3)
    lines = []
    for k in range(n):
        off = (k - (n - 1) / 2) * pitch_mm * nrm
        pts = [p0 + off, mid + off + d * 0.05 * math.sin(k), p1 + off]
        px = np.array([b.px(tuple(q), h_mm) for q in pts]) - [lay.x0, lay.y0]
        lines.append(np.int32(px * 16))
    # drawn in the window that bounds the lines (shifted by whole pixels: the same pixels)
    allp = np.concatenate(lines) // 16
    c0, r0 = max(0, int(allp[:, 0].min()) - 2), max(0, int(allp[:, 1].min()) - 2)
    c1, r1 = min(w, int(allp[:, 0].max()) + 3), min(h, int(allp[:, 1].max()) + 3)
    if c1 <= c0 or r1 <= r0:
        return
    tr = np.zeros((r1 - r0, c1 - c0), np.uint8)
    shift = np.int32([c0 * 16, r0 * 16])
    for q in lines:
        cv2.polylines(tr, [q - shift], False, 255, 1, cv2.LINE_AA, 4)
    _brighten_drawn(lay.albedo, tr, 0.28, weight=max(0.3, min(1.0, 0.25 * ppm)), at=(r0, c0))


def _silk_box(b: _Builder, lay: Layer, box, h_mm: float, color, *, width_mm: float = 0.25) -> None:
    """A silkscreen outline around a device-mm box."""
    x0, y0, x1, y1 = box
    r = b.local_window(lay, [rect_mm(x0, y0, x1, y1)], h_mm)
    if r is None:
        return
    win, outer = r
    inner = b.local_window(lay, [rect_mm(x0 + width_mm, y0 + width_mm, x1 - width_mm, y1 - width_mm)], h_mm,
                           within=win)[1]
    _paint(lay, outer & ~inner, color, window=win)


def _passives(b: _Builder, lay: Layer, rng: np.random.Generator, n: int, box, h_mm: float, *,
              avoid: list[tuple[float, float, float, float]] = ()) -> None:
    """Tiny SMD resistors / capacitors (0402-0805) as raised beige, black and grey blocks."""
    x0, y0, x1, y1 = box
    cols = [(0.55, 0.45, 0.30), (0.08, 0.08, 0.08), (0.50, 0.48, 0.42), (0.62, 0.55, 0.38)]
    for _ in range(n):
        px, py = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if any(a0 - 1 < px < a1 + 1 and b0 - 1 < py < b1 + 1 for a0, b0, a1, b1 in avoid):
            continue
        sz = [(1.0, 0.5), (1.6, 0.8), (2.0, 1.25)][int(rng.choice(3, p=[0.5, 0.35, 0.15]))]
        ww, hh = sz if rng.random() < 0.5 else sz[::-1]
        win = b.local_window(lay, [rect_mm(px, py, px + ww, py + hh)], h_mm)
        c = cols[int(rng.integers(0, len(cols)))]
        if win is None:
            continue
        sl, m = win
        on = _paint(lay, m, c, gloss=0.3, dh_mm=0.45, window=sl)
        # tinned end caps
        if on.any() and ww > hh:
            for ex in (px, px + ww - 0.3):
                cap = b.local_window(lay, [rect_mm(ex, py, ex + 0.3, py + hh)], h_mm, within=sl)[1]
                _paint(lay, cap & on, (0.75, 0.75, 0.72), gloss=0.8, window=sl)


def _chip(b: _Builder, lay: Layer, rng: np.random.Generator, box, h_mm: float, *, dh_mm: float = 1.0,
          pins: str = "none", text: bool = True) -> None:
    """A small IC drawn into a layer (epoxy block, pins, print)."""
    x0, y0, x1, y1 = box
    body = rect_mm(x0, y0, x1, y1, chamfer=0.2)
    rows = [rect_mm(x0 - 0.8, y0 + 0.4, x1 + 0.8, y1 - 0.4), rect_mm(x0 + 0.4, y0 - 0.8, x1 - 0.4, y1 + 0.8)]
    r = b.local_window(lay, [body, *rows], h_mm)  # the window that holds the body and every pin row
    if r is None:  # off the patch: nothing to draw, the same numbers drawn
        rng.uniform(0.8, 1.3)
    else:
        win = r[0]
        m = b.local_window(lay, [body], h_mm, within=win)[1]
        if pins != "none":
            pm = b.local_window(lay, rows[1:] if pins == "two" else rows, h_mm, within=win)[1]
            xs, ys = _device_xy(b, lay, h_mm, window=win)
            comb = (np.mod(xs + ys, 0.65) < 0.35) & pm & ~m
            _paint(lay, comb, (0.74, 0.74, 0.70), gloss=0.85, dh_mm=0.2, window=win)
        _paint(lay, m, np.float32([0.075, 0.075, 0.08]) * np.float32(rng.uniform(0.8, 1.3)), gloss=0.3, dh_mm=dh_mm,
               window=win)
    if text and (x1 - x0) > 3 and (y1 - y0) > 3:
        b.text(lay, (x0 + 0.6, y0 + 0.6, x1 - 0.6, y0 + (y1 - y0) * 0.65), h_mm + dh_mm, lines=2,
               color=(0.5, 0.5, 0.5))


def _fins(b: _Builder, lay: Layer, rng: np.random.Generator, h_mm: float, *, pitch_mm: float, depth_mm: float,
          along_x: bool = True, dark: float = 0.3) -> None:
    """Fin plates across a layer: bright thin edges, deep dark slots between them."""
    xs, ys = _device_xy(b, lay, h_mm)
    u = (xs if along_x else ys) / np.float32(pitch_mm)
    frac = u - np.floor(u)
    t = np.float32(rng.uniform(0.22, 0.35))
    ppm = b.c.proj.px_per_mm(h_mm * 1e-3)
    edge = np.float32(pitch_mm * ppm)
    cov = np.clip((t - frac) * edge + 0.5, 0, 1) * np.clip(frac * edge + 0.5, 0, 1)  # the plate's edge
    on = np.isfinite(lay.height)
    slot = (1.0 - cov) * on
    lay.height = np.where(on, lay.height - np.float32(depth_mm * 1e-3) * slot, NEG).astype(np.float32)
    lay.albedo *= (1.0 - (1.0 - dark) * slot)[..., None]
    lay.gloss *= (1.0 - 0.7 * slot).astype(np.float32)


# ------------------------------------------------------------------------------------------
# the card
# ------------------------------------------------------------------------------------------


class _Card:
    """The card's layout (device corner mm) and heights, drawn once for all stages."""

    def __init__(self, rng: np.random.Generator, ff: str, L: float, Wd: float) -> None:
        self.ff, self.L, self.Wd = ff, L, Wd
        # board outline: the bracket at x = 0, the PCIe fingers on the bottom edge (y = Wd)
        self.px0 = 2.2
        self.overhang = float(rng.uniform(0.05, 0.2) * L) if ff in ("2fan", "3fan") and rng.random() < 0.45 else 0.0
        self.px1 = L - self.overhang - (0.0 if self.overhang else float(rng.uniform(0.0, 1.5)))
        self.py0 = float(rng.uniform(0.5, 4.0))
        self.fing_h = 8.0
        self.py1 = Wd - 0.5 - self.fing_h
        self.fx0 = self.px0 + float(rng.uniform(38.0, 44.0))
        self.fx1 = self.fx0 + 89.0
        # heights (card on its back, cooler up)
        self.sb = float(rng.uniform(2.0, 4.5))
        self.pcb_h = self.sb + 1.6
        self.cooler = float(rng.uniform(20.0, 40.0))
        self.shroud_h = self.pcb_h + self.cooler
        self.fins_h = self.shroud_h - float(rng.uniform(5.0, 8.0))
        self.bracket_h = max(self.pcb_h + 16.0, self.shroud_h + float(rng.uniform(-2.0, 1.5)))
        # GPU package and die
        bw = self.px1 - self.px0
        self.xd = self.px0 + float(np.clip(rng.uniform(0.36, 0.46) * bw, 62.0, 115.0))
        self.yd = self.py0 + (self.py1 - self.py0) * float(rng.uniform(0.44, 0.52))
        self.P = float(rng.uniform(33.0, 45.0))
        dw = float(rng.uniform(13.0, 25.0))
        self.die = (dw, float(np.clip(dw * rng.uniform(0.75, 1.25), 12.0, 27.0)))
        self.gap = float(rng.uniform(4.0, 8.0))
        self.m = self.P / 2 + self.gap + 7.0 + float(rng.uniform(0.0, 3.0))  # die mounting holes (+-m, +-m)
        # memory chips around the package: (x0, y0, x1, y1)
        self.mem: list[tuple[float, float, float, float]] = []
        n_mem = int(rng.choice([4, 6, 8, 8, 10, 12]))
        per = {4: (2, 2, 0, 0), 6: (2, 2, 2, 0), 8: (2, 2, 2, 2), 10: (3, 3, 2, 2), 12: (3, 3, 3, 3)}[n_mem]
        if rng.random() < 0.3 and n_mem == 8:
            per = (3, 3, 2, 0)
        r0 = self.P / 2 + self.gap
        for side, k in zip(("left", "right", "top", "bottom"), per, strict=True):
            offs = [(j - (k - 1) / 2) * 15.5 for j in range(k)]
            for o in offs:
                if side in ("left", "right"):
                    cx = self.xd + (-1 if side == "left" else 1) * (r0 + 6.0)
                    box = (cx - 6.0, self.yd + o - 7.0, cx + 6.0, self.yd + o + 7.0)
                else:
                    cy = self.yd + (-1 if side == "top" else 1) * (r0 + 6.0)
                    box = (self.xd + o - 7.0, cy - 6.0, self.xd + o + 7.0, cy + 6.0)
                if box[1] > self.py0 + 3 and box[3] < self.py1 - 3 and box[0] > self.px0 + 22:
                    self.mem.append(box)
        # power connectors on the top edge, at the far end
        self.power: list[tuple[float, float, float, float, str]] = []
        n_pc = int(rng.choice([1, 2, 2, 3] if L > 230 else [1, 1, 2]))
        kind = str(rng.choice(["8pin", "6pin", "12pin"], p=[0.6, 0.2, 0.2]))
        x = self.px1 - float(rng.uniform(6.0, 25.0))
        for j in range(n_pc if kind != "12pin" else 1):
            k = kind if j == 0 or kind == "12pin" else str(rng.choice(["8pin", "6pin"]))
            w = {"8pin": 21.0, "6pin": 15.5, "12pin": 19.0}[k]
            dpt = 7.5 if k == "12pin" else 9.8
            self.power.append((x - w, self.py0 + 0.3, x, self.py0 + 0.3 + dpt, k))
            x -= w + float(rng.uniform(2.0, 4.0))
        self.power_up = bool(rng.random() < 0.3)  # openings facing up (connectors turned by 90 degrees)
        self.power_x0 = min(p[0] for p in self.power)
        # VRM: columns of chokes beyond the memory, a few on the bracket side
        self.choke = float(rng.uniform(6.5, 10.0))
        xv = self.xd + self.m + 8.0
        n_cols = int(np.clip((self.px1 - 12.0 - xv) // (self.choke + 9.0), 0, 3))
        n_cols = int(rng.integers(max(1, n_cols - 1), n_cols + 1)) if n_cols > 0 else 0
        self.chokes: list[tuple[float, float]] = []
        y_lo, y_hi = self.py0 + 15.0, self.py1 - 8.0 - self.choke
        for c in range(n_cols):
            cx = xv + c * (self.choke + 9.0)
            k = int((y_hi - y_lo) // (self.choke + 1.5))
            k = int(rng.integers(max(2, k - 3), k + 1)) if k >= 2 else k
            for j in range(k):
                self.chokes.append((cx, y_lo + j * (self.choke + 1.5)))
        for j in range(int(rng.integers(0, 4))):
            cx = self.xd - self.m - 10.0 - self.choke
            if cx > self.px0 + 22:
                self.chokes.append((cx, self.py0 + 6.0 + j * (self.choke + 1.5)))
        # display connectors behind the bracket, bracket feet
        self.disp: list[tuple[float, float, float, float]] = []
        y = self.py0 + 12.0
        depth = float(rng.uniform(13.0, 17.0))
        for _ in range(int(rng.integers(3, 6))):
            w = float(rng.choice([16.0, 15.0, 16.0, 20.0]))
            if y + w > self.py1 - 12.0:
                break
            self.disp.append((self.px0, y, self.px0 + depth, y + w))
            y += w + float(rng.uniform(2.5, 5.0))
        self.feet = [(self.px0, self.py0 + 1.0), (self.px0, min(y + 0.5, self.py1 - 11.5))]
        # cooler mounting holes (other than the die's four)
        self.holes = [(self.xd + sx * self.m, self.yd + sy * self.m) for sx in (-1, 1) for sy in (-1, 1)]
        for _ in range(int(rng.integers(3, 8))):
            self.holes.append((float(rng.uniform(self.px0 + 25, self.px1 - 8)),
                               float(rng.choice([self.py0 + 6.0, self.py1 - 6.0]))))
        # the cooler: shroud box, fans, fin stack, heat pipes at the top edge
        self.sx0 = self.px0 + float(rng.uniform(3.0, 8.0))
        self.sx1 = L - float(rng.uniform(0.0, 1.0))
        self.top = self.py0 - float(rng.uniform(0.0, 2.0))
        self.open_top = ff != "blower" and rng.random() < 0.75
        self.sy0 = self.top + (5.0 + float(rng.uniform(3.0, 8.0)) if self.open_top else 0.0)
        self.sy1 = self.py1 - float(rng.uniform(2.0, 6.0))
        self.fans: list[tuple[tuple[float, float], float]] = []
        yc = (self.sy0 + self.sy1) / 2 + float(rng.normal(0, 0.8))
        if ff == "blower":
            ro = float(rng.uniform(28.0, 33.0))
            self.fans.append(((self.sx1 - ro - float(rng.uniform(8.0, 14.0)), yc), ro))
        else:
            n = {"1fan": 1, "2fan": 2, "3fan": 3}[ff]
            zone0, zone1 = self.sx0 + 3.0, self.sx1 - 3.0
            ro = min((self.sy1 - self.sy0) / 2 - 2.5, (zone1 - zone0) / n / 2 - 1.5, 50.0)
            ro = float(ro * rng.uniform(0.92, 1.0))
            if n == 1:
                cx = float(rng.uniform(zone0 + ro, zone1 - ro))
                self.fans.append(((cx, yc), ro))
            else:
                step = (zone1 - zone0 - 2 * ro) / (n - 1)
                for j in range(n):
                    self.fans.append(((zone0 + ro + j * step, yc), ro))
        self.blades = int(rng.integers(30, 40)) if ff == "blower" else int(rng.integers(9, 14))
        self.ring = ff != "blower" and rng.random() < 0.3  # blade tips joined by a ring
        self.fin_pitch = float(rng.uniform(1.6, 2.6))
        blower = ff == "blower"
        self.hub = float(rng.uniform(0.55, 0.65) if blower else rng.uniform(0.3, 0.38))
        self.sweep = float(rng.uniform(0.15, 0.3) if blower else rng.uniform(0.5, 0.95)) * (
            1 if rng.random() < 0.5 else -1)
        self.cover = float(rng.uniform(0.35, 0.5) if blower else rng.uniform(0.72, 0.88))
        self.translucent = bool(rng.random() < 0.15)
        self.sticker = [(0.08, 0.08, 0.08), (0.75, 0.1, 0.1), (0.85, 0.85, 0.82), (0.1, 0.25, 0.6),
                        (0.75, 0.6, 0.2), (0.5, 0.5, 0.52)][int(rng.integers(0, 6))]
        self.sticker_r = float(rng.uniform(0.6, 0.85))


def build_gpu(canvas: Canvas, rng: np.random.Generator, *, stage: str | None = None, form_factor: str | None = None,
              damage: float = 0.05, footprint_mm: tuple[float, float] | None = None, **_: Any) -> HDDBuild:
    """Draw a graphics card into ``canvas`` (centred at the projector's device origin).

    Args:
        canvas: the canvas; the card is centred at the projector's device origin.
        rng: random generator (every layout and appearance choice).
        stage: one of :data:`GPU_STAGES`, random when None.
        form_factor: one of :data:`GPU_FORMS`, random when None.
        damage: probability of a damaged card (broken fan blade, missing screw, scratches).
        footprint_mm: (length, height) of the card (as :func:`gpu_footprint` drew it for the
            camera); drawn here when None.

    Returns:
        What was drawn (layer indices, artefacts, which screw fastens which part).
    """
    if stage is None:
        stage = str(rng.choice(GPU_STAGES, p=_STAGE_P))
    if stage not in GPU_STAGES:
        raise InputError(f"gpu stage: expected one of {', '.join(GPU_STAGES)}, found {stage!r}")
    if footprint_mm is None or form_factor is None:
        ff, (L, Wd) = gpu_footprint(rng, form_factor)
    else:
        if form_factor not in GPU_FORMS:
            raise InputError(f"form_factor: expected one of {', '.join(GPU_FORMS)} for gpu, found {form_factor!r}")
        ff, (L, Wd) = form_factor, (float(footprint_mm[0]), float(footprint_mm[1]))
    b = _Builder(canvas, rng, L, Wd)
    b.flip_y = stage == "pcb_back"  # turned over about its long axis
    build = HDDBuild(stage=stage, form_factor=ff, footprint_mm=(L, Wd))
    b.build = build
    card = _Card(rng, ff, L, Wd)
    damaged = bool(rng.random() < damage)
    mask = str(rng.choice(_MASKS, p=[0.55, 0.2, 0.15, 0.1]))
    types = {
        "shroud": str(rng.choice(["PH1", "PH1", "PH1", "T6", "T7", "PH2"])),
        "spring": str(rng.choice(["PH2", "PH2", "PH1", "T8", "Allen2.5"])),
        "cooler": str(rng.choice(["PH1", "PH1", "T6", "PH2"])),
        "bracket": str(rng.choice(["PH1", "PH2", "PH1"])),
    }
    finish = str(rng.choice(_DARK_FINISH, p=_FINISH_P))
    params: dict[str, Any] = {"form_factor": ff, "length_mm": L, "height_mm": Wd, "mask": mask,
                              "n_fans": len(card.fans), "n_memory": len(card.mem), "n_chokes": len(card.chokes),
                              "overhang_mm": card.overhang, "screw_types": types, "screw_finish": finish,
                              "damaged": damaged}
    if stage == "shroud_on":
        _front(b, rng, card, mask, shroud=True, finish=finish, types=types, params=params, damaged=damaged)
    elif stage == "cooler_off":
        _front(b, rng, card, mask, shroud=False, finish=finish, types=types, params=params, damaged=damaged)
    else:
        _back(b, rng, card, mask, finish=finish, types=types, params=params, damaged=damaged)
    build.params = params
    return build


def _union_part(b: _Builder, label: str, kind: str, polys: list[np.ndarray], h_mm: float, material: str,
                **kw: Any) -> Layer | None:
    """A part whose outline is the union of overlapping polygons (one fillPoly call would XOR them)."""
    hull = cv2.convexHull(np.concatenate(polys).astype(np.float32)).reshape(-1, 2).astype(np.float64)
    lay = b.part(label, kind, [hull], h_mm, material, **kw)
    if lay is None:
        return None
    m = np.zeros(lay.height.shape, bool)
    for p in polys:
        m |= b.local_mask(lay, [p], h_mm)
    lay.height[~m] = NEG
    return lay


def _finish(rng: np.random.Generator, finish: str) -> str:
    return finish if rng.random() < 0.85 else str(rng.choice(_DARK_FINISH, p=_FINISH_P))


def _pcb(b: _Builder, rng: np.random.Generator, card: _Card, mask: str, h_mm: float, *, back: bool) -> Layer:
    """The board: outline with the PCIe tab and its key, mask, traces, fingers, silkscreen."""
    c = card
    main = rect_mm(c.px0, c.py0, c.px1, c.py1, chamfer=float(rng.uniform(0.5, 3.0)))
    tab = np.array([[c.fx1, c.py1], [c.fx1, c.py1 + c.fing_h - 1.0], [c.fx1 - 1.0, c.py1 + c.fing_h],
                    [c.fx0 + 1.0, c.py1 + c.fing_h], [c.fx0, c.py1 + c.fing_h - 1.0], [c.fx0, c.py1]])
    outline = np.concatenate([main[:5], tab, main[5:]])  # one polygon: the fingers' tab in the bottom edge
    key = rect_mm(c.fx0 + 11.65 - 0.8, c.py1 + 1.0, c.fx0 + 11.65 + 0.8, c.py1 + c.fing_h + 1.0)
    mat = mask if mask != "red" else "solder_mask_black"
    color = _RED_MASK if mask == "red" else None
    pcb = b.part("pcb", "component", [outline], h_mm, mat, holes=[key], color=color)
    assert pcb is not None
    dark = mask in ("solder_mask_black",)
    silk = (0.85, 0.86, 0.82) if rng.random() < 0.9 else (0.9, 0.85, 0.3)
    _traces(b, pcb, rng, int(rng.integers(80, 180)), strength=0.45 if dark else 0.3)
    # gold fingers (both sides), with the ground plane ends shorter
    fm = np.zeros(pcb.height.shape, bool)
    x = c.fx0 + 0.6
    k = 0
    while x < c.fx1 - 0.6:
        if abs(x - (c.fx0 + 11.65)) > 1.2:
            y_top = c.py1 + (0.6 if k % 4 == 1 else 1.6)
            r = b.local_window(pcb, [rect_mm(x, y_top, x + 0.7, c.py1 + c.fing_h - 0.6)], h_mm)
            if r is not None:
                fm[r[0]] |= r[1]
        x += 1.0
        k += 1
    _paint(pcb, fm, (0.78, 0.58, 0.22), gloss=0.9, mirror=0.25, dh_mm=0.03)
    # silkscreen: text, outlines, a logo line
    for _ in range(int(rng.integers(4, 10))):
        bx, by = rng.uniform(c.px0 + 20, max(c.px0 + 21, c.px1 - 30)), rng.uniform(c.py0 + 4, c.py1 - 8)
        b.text(pcb, (bx, by, bx + rng.uniform(8, 30), by + rng.uniform(1.6, 3.2)), h_mm, lines=1, color=silk)
    if rng.random() < 0.7:
        bx = rng.uniform(c.px0 + 25, max(c.px0 + 26, c.px1 - 70))
        b.text(pcb, (bx, c.py1 - 9.0, bx + rng.uniform(35, 60), c.py1 - 3.5), h_mm, lines=1, color=silk)
    pcb.mirror[:] = np.minimum(pcb.mirror, 0.08)
    pcb.meta["silk"] = silk
    del back
    return pcb


def _front(b: _Builder, rng: np.random.Generator, c: _Card, mask: str, *, shroud: bool, finish: str,
           types: dict[str, str], params: dict[str, Any], damaged: bool) -> None:
    h = c.pcb_h
    pcb = _pcb(b, rng, c, mask, h, back=False)
    silk = pcb.meta["silk"]
    # small parts into the board: passives, ICs, fan header, BIOS chip
    avoid = [(c.xd - c.P / 2 - 1, c.yd - c.P / 2 - 1, c.xd + c.P / 2 + 1, c.yd + c.P / 2 + 1)]
    avoid += list(c.mem) + [(x, y, x + c.choke, y + c.choke) for x, y in c.chokes]
    avoid += [p[:4] for p in c.power] + list(c.disp)
    _passives(b, pcb, rng, int(rng.integers(250, 500)), (c.px0 + 18, c.py0 + 2, c.px1 - 3, c.py1 - 2), h,
              avoid=avoid)
    # dense decoupling around the package and clusters around the board
    r_in = c.P / 2 + 1.0
    _passives(b, pcb, rng, int(rng.integers(120, 260)), (c.xd - r_in - 5, c.yd - r_in - 5, c.xd + r_in + 5,
                                                         c.yd + r_in + 5), h, avoid=avoid)
    for _ in range(int(rng.integers(6, 14))):
        q = (rng.uniform(c.px0 + 22, c.px1 - 10), rng.uniform(c.py0 + 5, c.py1 - 5))
        _passives(b, pcb, rng, int(rng.integers(10, 40)), (q[0] - 5, q[1] - 4, q[0] + 5, q[1] + 4), h, avoid=avoid)
    for x0, y0, x1, y1 in c.mem:  # silkscreen outlines and the bus to the die
        _silk_box(b, pcb, (x0 - 0.8, y0 - 0.8, x1 + 0.8, y1 + 0.8), h, silk)
        mc = ((x0 + x1) / 2, (y0 + y1) / 2)
        _bus(b, pcb, rng, (c.xd + (mc[0] - c.xd) * 0.45, c.yd + (mc[1] - c.yd) * 0.45), mc, int(rng.integers(8, 16)),
             0.35, h)
    for x, y in c.chokes:  # power stages next to each choke
        _chip(b, pcb, rng, (x + c.choke + 1.0, y + 0.5, x + c.choke + 6.0, y + 6.0), h, dh_mm=0.8, text=False)
    for _ in range(int(rng.integers(3, 8))):
        x0, y0 = rng.uniform(c.px0 + 20, c.px1 - 15), rng.uniform(c.py0 + 4, c.py1 - 10)
        if any(a0 - 3 < x0 < a1 + 3 and b0 - 3 < y0 < b1 + 3 for a0, b0, a1, b1 in avoid):
            continue
        w_, h_ = rng.uniform(3, 8), rng.uniform(3, 7)
        _chip(b, pcb, rng, (x0, y0, x0 + w_, y0 + h_), h, dh_mm=0.9, pins=str(rng.choice(["none", "two", "four"])))
    # the die's mounting holes and the cooler's, with copper rings; silkscreen circles, fiducials
    for p in c.holes:
        if not any(a0 - 3 < p[0] < a1 + 3 and b0 - 3 < p[1] < b1 + 3 for a0, b0, a1, b1 in avoid):
            r = b.disc(pcb, p, 3.2, h)
            if r is not None:
                _paint(pcb, r[1], (0.66, 0.62, 0.5), gloss=0.7, window=r[0])
            b.host_artefact(pcb, p, "empty_hole", float(rng.uniform(2.4, 3.0)), h)
    for _ in range(int(rng.integers(1, 5))):
        b.host_artefact(pcb, (rng.uniform(c.px0 + 20, c.px1 - 6), rng.uniform(c.py0 + 4, c.py1 - 4)),
                        "printed_circle", float(rng.uniform(2.0, 4.5)), h)
    i_pcb = b.add(pcb)
    # GPU package (substrate) and die, merged into one 'socket'
    sub_col = [(0.13, 0.22, 0.14), (0.28, 0.20, 0.12), (0.10, 0.10, 0.10)][int(rng.integers(0, 3))]
    P, (dw, dh) = c.P, c.die
    pk_h = h + 1.1
    pkg = b.part("socket", "component", [rect_mm(c.xd - P / 2, c.yd - P / 2, c.xd + P / 2, c.yd + P / 2,
                                                 chamfer=0.6)], pk_h, "chip_epoxy", color=sub_col)
    assert pkg is not None
    pkg.gloss[:] = 0.45
    _passives(b, pkg, rng, int(rng.integers(20, 60)), (c.xd - P / 2 + 1, c.yd - P / 2 + 1, c.xd + P / 2 - 2,
                                                        c.yd + P / 2 - 2), pk_h,
              avoid=[(c.xd - dw / 2 - 1.5, c.yd - dh / 2 - 1.5, c.xd + dw / 2 + 1.5, c.yd + dh / 2 + 1.5)])
    stiff = rng.random() < 0.5
    if stiff:  # a metal stiffener frame around the die
        fw = float(rng.uniform(1.8, 3.0))
        e0, e1 = P / 2 - 0.4, P / 2 - fw
        fr = b.local_mask(pkg, [rect_mm(c.xd - e0, c.yd - e0, c.xd + e0, c.yd + e0)], pk_h) & ~b.local_mask(
            pkg, [rect_mm(c.xd - e1, c.yd - e1, c.xd + e1, c.yd + e1)], pk_h)
        _paint(pkg, fr, (0.5, 0.5, 0.5), gloss=0.6, mirror=0.15, dh_mm=0.5, tone=0.02, rng=rng)
    i_pk = b.add(pkg)
    die = b.part("socket", "component", [rect_mm(c.xd - dw / 2, c.yd - dh / 2, c.xd + dw / 2, c.yd + dh / 2)],
                 pk_h + 0.75, "chip_epoxy", color=(0.20, 0.22, 0.27))
    if die is not None:
        die.gloss[:] = 0.85
        die.mirror[:] = 0.35
        if not shroud:  # thermal paste residue
            n = value_noise(rng, *die.height.shape, cell=max(2.0, 3.0 * b.c.proj.px_per_mm(pk_h * 1e-3)), octaves=3)
            t = rng.uniform(-0.6, 0.9)
            paste = n > t
            bare = die.albedo.copy()
            _paint(die, paste, (0.58, 0.58, 0.57), gloss=0.35, mirror=0.02, tone=0.03, rng=rng)
            # a smeared layer: thin (the die shows through) towards its edge, thicker and lighter inside
            a = np.clip((n - np.float32(t)) / np.float32(0.5) + 0.5, 0, 1)[..., None]
            shade_ = (0.94 + 0.08 * np.clip(n - t, 0, 1))[..., None]
            thick = np.where(paste[..., None], die.albedo, np.float32(0.58)) * shade_
            die.albedo = (bare * (1 - a) + thick * a).astype(np.float32)
        b.merge(b.add(die), i_pk)
    # memory chips
    pad = rng.random() < 0.5 and not shroud
    pad_col = [(0.55, 0.56, 0.58), (0.75, 0.45, 0.5), (0.35, 0.5, 0.75)][int(rng.integers(0, 3))]
    for x0, y0, x1, y1 in c.mem:
        mh = h + 1.2
        mem = b.part("memory_chip", "component", [rect_mm(x0, y0, x1, y1, chamfer=0.3)], mh, "chip_epoxy")
        if mem is None:
            continue
        mem.gloss[:] = 0.3
        tw = 0.4 * min(x1 - x0, y1 - y0)
        b.text(mem, (x0 + 1.2, y0 + 1.2, x1 - 1.2, y0 + 1.2 + tw), mh, lines=3, color=(0.6, 0.6, 0.6))
        dot = b.local_rho(mem, (x0 + 1.6, y1 - 1.6), mh) < 0.5  # pin-1 mark
        _paint(mem, dot, (0.2, 0.2, 0.2), dh_mm=-0.05)
        if pad and rng.random() < 0.7:  # a torn thermal pad left on the chip
            n = value_noise(rng, *mem.height.shape, cell=max(2.0, 4.0 * b.c.proj.px_per_mm(mh * 1e-3)), octaves=2)
            _paint(mem, n > rng.uniform(-0.5, 0.5), pad_col, gloss=0.1, dh_mm=0.5, tone=0.03, rng=rng)
        b.add(mem)
    # VRM chokes ('capacitor' class), polymer capacitors (artefacts), power connectors, bracket
    ch_col = [(0.22, 0.22, 0.23), (0.10, 0.10, 0.11), (0.45, 0.45, 0.47)][int(rng.integers(0, 3))]
    ch_hgt = float(rng.uniform(4.0, 6.5))
    for x, y in c.chokes:
        ch = b.part("capacitor", "component", [rect_mm(x, y, x + c.choke, y + c.choke, chamfer=0.5)], h + ch_hgt,
                    "dark_coating", color=ch_col)
        if ch is None:
            continue
        rho = b.local_rho(ch, (x + c.choke / 2, y + c.choke / 2), h + ch_hgt)
        ch.height = np.where(np.isfinite(ch.height), ch.height - np.float32(0.3e-3) * (rho > c.choke * 0.42),
                             NEG).astype(np.float32)
        b.text(ch, (x + 1.5, y + c.choke * 0.38, x + c.choke - 1.5, y + c.choke * 0.62), h + ch_hgt, lines=1,
               color=(0.8, 0.8, 0.78))
        b.add(ch)
    # polymer capacitors at the ends of each choke column
    cap_d = float(rng.uniform(5.0, 6.5))
    for x in sorted({x for x, _ in c.chokes}):
        ys = [y for xx, y in c.chokes if xx == x]
        for p in ((x + c.choke / 2, max(ys) + c.choke + 1.5 + cap_d / 2 + 0.8),
                  (x + c.choke / 2, min(ys) - cap_d / 2 - 2.0)):
            clear = not any(x0 - 3 < p[0] < x1 + 3 and p[1] < y1 + 4 for x0, _, x1, y1, _k in c.power)
            if c.py0 + 6 < p[1] < c.py1 - 5 and clear and rng.random() < 0.8:
                b.raised_artefact(pcb, p, "capacitor", h, d_mm=cap_d)
    _power(b, rng, c, h)
    _bracket(b, rng, c, h, c.bracket_h, finish=finish, types=types, back=False)
    # a finned VRM heat sink still screwed on (no cooler)
    main_vrm = [(x, y) for x, y in c.chokes if x > c.xd]
    if not shroud and main_vrm and rng.random() < 0.35:
        xs = [x for x, _ in main_vrm]
        ys = [y for _, y in main_vrm]
        box = (min(xs) - 1.5, min(ys) - 1.5, max(xs) + c.choke + 7.5, max(ys) + c.choke + 1.5)
        hs_h = h + ch_hgt + float(rng.uniform(5.0, 9.0))
        hs = b.part("heat_sink", "component", [rect_mm(*box, chamfer=1.0)], hs_h,
                    "brushed_aluminium" if rng.random() < 0.6 else "dark_coating")
        if hs is not None:
            _fins(b, hs, rng, hs_h, pitch_mm=float(rng.uniform(2.0, 3.0)), depth_mm=hs_h - h - ch_hgt - 1.0,
                  along_x=False)
            tabs = [((box[0] + box[2]) / 2, box[1] + 3.5), ((box[0] + box[2]) / 2, box[3] - 3.5)]
            for p in tabs:  # flat screw tabs
                m = b.local_rho(hs, p, hs_h) < 4.2
                hs.height[m & np.isfinite(hs.height)] = np.float32(hs_h * 1e-3)
                hs.albedo[m] = hs.albedo[m] * 0 + np.float32(hs.albedo[np.isfinite(hs.height)].mean(0))
            i_hs = b.add(hs)
            for p in tabs:
                b.screw(i_hs, hs, p, types["cooler"], h_guess_mm=hs_h, finish=_finish(rng, finish))
            params["vrm_heat_sink"] = True
    if shroud:
        _cooler(b, rng, c, finish=finish, types=types, params=params, damaged=damaged)
    del i_pcb


def _power(b: _Builder, rng: np.random.Generator, c: _Card, h: float) -> None:
    for x0, y0, x1, y1, kind in c.power:
        ph = h + 13.0
        pc = b.part("power_connector", "component", [rect_mm(x0, y0, x1, y1, chamfer=0.4)], ph, "black_plastic")
        if pc is None:
            continue
        pc.gloss[:] = 0.35
        n = {"8pin": 4, "6pin": 3, "12pin": 6}[kind]
        pitch = (x1 - x0 - 2.0) / n
        if c.power_up:  # openings: 2 rows of square holes
            for j in range(n):
                for r in range(2):
                    xa = x0 + 1.0 + j * pitch + 0.5
                    ya = y0 + 1.2 + r * (y1 - y0 - 2.4) / 2 + 0.3
                    m = b.local_mask(pc, [rect_mm(xa, ya, xa + pitch - 1.0, ya + (y1 - y0 - 2.4) / 2 - 0.6,
                                                  chamfer=0.3)], ph)
                    _paint(pc, m, (0.02, 0.02, 0.02), gloss=0.05, dh_mm=-4.0)
        else:  # side view: the latch and ribs
            m = b.local_mask(pc, [rect_mm((x0 + x1) / 2 - 2.0, y0 - 1.6, (x0 + x1) / 2 + 2.0, y0 + 2.0)], ph)
            _paint(pc, m, (0.1, 0.1, 0.105), dh_mm=0.6)
            for j in range(n + 1):
                xr = x0 + 1.0 + j * pitch
                rib = b.local_mask(pc, [rect_mm(xr - 0.25, y0 + 0.5, xr + 0.25, y1 - 0.5)], ph)
                _paint(pc, rib, (0.04, 0.04, 0.04), dh_mm=-0.4)
        b.add(pc)


def _bracket(b: _Builder, rng: np.random.Generator, c: _Card, h: float, top_h: float, *, finish: str,
             types: dict[str, str], back: bool) -> None:
    """The I/O bracket (seen from above: its top edge and feet) and the display connectors."""
    mat = str(rng.choice(["nickel", "lid_steel", "steel_dark"], p=[0.5, 0.3, 0.2]))
    strip = rect_mm(0.0, max(c.py0 - 6.0, -4.0), 1.4 if rng.random() < 0.5 else 2.0, c.Wd - 1.0)
    br = b.part("bracket", "component", [strip], top_h, mat, brush_local=math.pi / 2)
    i_br = b.add(br)  # None when it lies outside the image: the feet and connectors are the bracket then
    # feet screwed to the board
    for x, y in c.feet:
        ft = b.part("bracket", "component", [rect_mm(x - 2.2, y, x + 11.0, y + 10.8, chamfer=1.0)], h + 0.6, mat)
        if ft is None:
            continue
        j = b.add(ft)
        if i_br is None:
            i_br = j
        else:
            b.merge(j, i_br)
        b.screw(j, ft, (x + 5.0, y + 5.4), types["bracket"], h_guess_mm=h + 0.6, finish=_finish(rng, finish),
                head_diameter_mm=float(rng.uniform(4.5, 5.8)))
    if back:
        return
    for x0, y0, x1, y1 in c.disp:
        dh = h + float(rng.uniform(6.0, 9.0))
        dc = b.part("bracket", "component", [rect_mm(x0, y0, x1, y1, chamfer=0.8)], dh, "nickel")
        if dc is None:
            continue
        xs, _ = _device_xy(b, dc, dh)
        dc.albedo *= (1.0 - 0.12 * (np.mod(xs, 3.0) < 0.4))[..., None]  # stamped ribs of the shell
        m = b.local_mask(dc, [rect_mm(x1 - 3.0, y0 + 2.0, x1 - 1.0, y1 - 2.0)], dh)
        _paint(dc, m, (0.5, 0.5, 0.5), dh_mm=-0.3)
        j = b.add(dc)
        if i_br is None:
            i_br = j
        elif j is not None:
            b.merge(j, i_br)


def _fan(b: _Builder, rng: np.random.Generator, c: _Card, center, R: float, top_h: float, *,
         broken: bool) -> int | None:
    """A fan: hub with a sticker, blades (pitched, with a gradient), dark depth between them."""
    fan = b.part("fan", "component", [circle_mm(center, R)], top_h, "black_plastic")
    if fan is None:
        return None
    u = b.px(center, top_h)
    xx, yy = b.c.grid(fan.x0, fan.y0, *fan.height.shape)
    ppm = b.c.proj.px_per_mm(top_h * 1e-3)
    dx, dy = xx - np.float32(u[0]), yy - np.float32(u[1])
    rho = np.sqrt(dx * dx + dy * dy) / np.float32(ppm)
    th = np.arctan2(dy, dx)
    blower = c.ff == "blower"
    rh = R * c.hub
    n = c.blades
    sweep, cover = c.sweep, c.cover
    t = np.clip((rho - rh) / (R - rh), 0, 1)
    phase = (th - sweep * t * 2.0 + float(rng.uniform(0, 2 * math.pi))) * (n / (2 * math.pi))
    frac = phase - np.floor(phase)
    k = np.floor(phase).astype(np.int32) % n
    arc = (2 * math.pi * np.maximum(rho, 1.0) / n * ppm).astype(np.float32)
    cov = np.clip((cover - frac) * arc + 0.5, 0, 1) * np.clip(frac * arc + 0.5, 0, 1)
    if broken:  # one blade snapped off half way
        cov = np.where((k == 0) & (t > 0.45), 0.0, cov)
    gap_h = c.fins_h + 0.3 if not blower else c.pcb_h + 3.0
    tilt = min(float(rng.uniform(1.5, 3.0)), top_h - 0.5 - gap_h - 0.7)  # the blades stay above the fins
    blade_h = top_h - 0.5 - tilt * np.clip(frac / cover, 0, 1)
    hgt = gap_h + cov * (blade_h - gap_h)
    hub = rho < rh
    dome = top_h + 0.3 - 0.6 * (rho / rh) ** 2
    hgt = np.where(hub, dome, hgt)
    if c.ring:
        ring = rho > R - 1.8
        hgt = np.where(ring, top_h - 0.8, hgt)
        cov = np.where(ring, 1.0, cov)
    on = np.isfinite(fan.height)
    fan.height = np.where(on, (hgt * 1e-3).astype(np.float32), NEG).astype(np.float32)
    base = fan.albedo.copy()
    translucent = c.translucent
    deep = np.float32(0.05 if not translucent else 0.2)
    # what shows between the blades: the fin stack far below (dark stripes)
    xs, _ = _device_xy(b, fan, c.fins_h)
    fin = np.clip(np.cos(xs * np.float32(2 * math.pi / c.fin_pitch)) * 2.0, -1, 1) * 0.2 + 0.8
    between = (deep * fin)[..., None] * np.ones(3, np.float32)
    shade_b = (1.0 + 0.25 * (t - 0.5) - 0.15 * (frac / cover))[..., None]
    bl = base * shade_b * (np.float32(2.2) if translucent else np.float32(1.0))
    w = np.where(hub, 1.0, cov)[..., None]
    fan.albedo = (bl * w + between * (1 - w)).astype(np.float32)
    # no highlight on the blade walls and in the dark between them
    fan.gloss = (fan.gloss * np.where(hub, 1.0, 0.05 + 0.95 * cov ** 4)).astype(np.float32)
    fan.mirror = (fan.mirror * np.where(hub, 1.0, cov ** 4)).astype(np.float32)
    # hub sticker: a disc of colour with a printed logo
    sr = rh * c.sticker_r
    stick = rho < sr
    col = c.sticker
    _paint(fan, stick, col, gloss=0.5, mirror=0.05)
    if sr > 8:
        b.text(fan, (center[0] - sr * 0.6, center[1] - sr * 0.25, center[0] + sr * 0.6, center[1] + sr * 0.25),
               top_h, lines=1, color=(0.9, 0.9, 0.88) if float(np.mean(col)) < 0.5 else (0.1, 0.1, 0.1))
    return b.add(fan)


def _resample(pts: np.ndarray, step: float) -> np.ndarray:
    """A polyline resampled at ``step`` (pixels) along its length."""
    d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    t = np.arange(0.0, d[-1] + 1e-9, step)
    if len(t) < 2:
        return pts
    return np.stack([np.interp(t, d, pts[:, 0]), np.interp(t, d, pts[:, 1])], 1)


def _pipe(b: _Builder, rng: np.random.Generator, path_mm: np.ndarray, top_h: float, r_mm: float, colour,
          *, flat_end: bool) -> None:
    """A heat pipe along a device-mm path (drawn by the wire renderer's tube), flattened at its end."""
    pts = _resample(np.array([b.px(tuple(p), top_h) for p in path_mm]), 1.0)
    ppm = b.c.proj.px_per_mm(top_h * 1e-3)
    r_px = r_mm * ppm
    base = (top_h - r_mm) * 1e-3
    n0 = len(b.c.layers)
    lay = _tube_layer(b.c, rng, pts, name=b.name("heat_pipe"), label="heat_pipe", kind="component", r_px=r_px,
                      colour=np.clip(np.asarray(colour, np.float32), 0, 1), gloss=float(rng.uniform(0.6, 0.9)),
                      mode="tucked", low_m=base, texture=0.03, meta={"h_mm": top_h})
    if lay is None or len(b.c.layers) == n0:
        return
    i = len(b.c.layers) - 1
    lay.mirror[:] = np.float32(0.2)
    lay.meta["added"] = True
    assert b.build is not None
    b.build.layers.append(i)
    if flat_end:
        seg = pts[-max(3, int(float(rng.uniform(4.0, 7.0)) * ppm)):]
        fl = _tube_layer(b.c, rng, seg, name=b.name("heat_pipe"), label="heat_pipe", kind="component",
                         r_px=r_px * 1.35, colour=np.clip(np.asarray(colour, np.float32) * 0.95, 0, 1), gloss=0.7,
                         mode="tucked", low_m=base, flat=0.2, lift_m=-0.6 * r_mm * 1e-3, texture=0.03,
                         meta={"h_mm": top_h})
        if fl is not None:
            j = len(b.c.layers) - 1
            fl.meta["merged_into"] = i
            b.build.layers.append(j)


def _cooler(b: _Builder, rng: np.random.Generator, c: _Card, *, finish: str, types: dict[str, str],
            params: dict[str, Any], damaged: bool) -> None:
    """Fin stack, heat pipes, shroud and fans over the front of the board."""
    notch = rect_mm(c.power_x0 - 2.0, c.top - 5.0, c.px1 + 3.0, c.py0 + 12.0)
    # fin stack
    r = float(rng.uniform(3.0, 4.0))  # heat pipe radius
    fy0 = c.top + 2 * r + float(rng.uniform(1.0, 3.0)) if c.open_top else c.sy0 + 1.0
    fins = b.part("heat_sink", "component", [rect_mm(c.sx0 + 1.0, fy0, c.sx1 - 1.0, c.sy1 - 1.0)], c.fins_h,
                  "brushed_aluminium" if rng.random() < 0.8 else "copper", holes=[notch], brush_local=math.pi / 2)
    if fins is not None:
        _fins(b, fins, rng, c.fins_h, pitch_mm=c.fin_pitch, depth_mm=float(rng.uniform(6.0, 12.0)), along_x=True)
        b.add(fins)
    # heat pipes: U bends and crimped stubs leaving the fins at the top edge
    if c.open_top:
        copper = rng.random() < 0.75
        col = (0.80, 0.50, 0.30) if copper else (0.62, 0.60, 0.56)
        n = int(rng.integers(2, 7))
        xa, xb = c.sx0 + 6.0, c.power_x0 - 4.0 - 2 * r
        top_h = c.fins_h - float(rng.uniform(0.5, 2.0))
        ypipe = c.top + r + 0.5
        xs = np.sort(rng.uniform(xa, xb, 2 * n))
        for j in range(n):
            x0, x1 = xs[2 * j], xs[2 * j + 1]
            if rng.random() < 0.7 and x1 - x0 > 4 * r:  # a U-bend: down into the fins, along, back in
                rb = min(r * float(rng.uniform(1.5, 2.5)), (x1 - x0) / 2 - 0.5)
                a = np.linspace(math.pi, 1.5 * math.pi, 24)
                left = np.stack([x0 + rb + rb * np.cos(a), ypipe + rb + rb * np.sin(a)], 1)
                a2 = np.linspace(1.5 * math.pi, 2 * math.pi, 24)
                right = np.stack([x1 - rb + rb * np.cos(a2), ypipe + rb + rb * np.sin(a2)], 1)
                path = np.concatenate([[[x0, fy0 + 8.0]], left, right, [[x1, fy0 + 8.0]]])
                path[:, 1] = np.minimum(path[:, 1], fy0 + 8.0)
                _pipe(b, rng, path, top_h, r, col, flat_end=False)
            else:  # a straight stub out of the fins, crimped
                path = np.array([[x0, fy0 + 8.0], [x0, c.top + 1.0]])
                _pipe(b, rng, path, top_h, r, col, flat_end=True)
        params["heat_pipes"] = {"copper": copper, "diameter_mm": 2 * r, "n": n}
    # shroud ('bay')
    mat = str(rng.choice(["black_plastic", "glossy_plastic", "dark_coating", "brushed_aluminium", "white_plastic"],
                         p=[0.4, 0.15, 0.2, 0.15, 0.1]))
    opens = [circle_mm(fc, ro) for fc, ro in c.fans]
    outline = rect_mm(c.sx0, c.sy0, c.sx1, c.sy1, chamfer=float(rng.uniform(2.0, 10.0)))
    sh = b.part("bay", "component", [outline], c.shroud_h, mat, holes=opens + [notch], brush_local=0.0)
    assert sh is not None
    xs, ys = _device_xy(b, sh, c.shroud_h)
    on = np.isfinite(sh.height)
    # facets: slanted bands with their own relief and tone, sometimes a metal insert or light strip
    k = int(rng.integers(2, 6))
    cuts = np.sort(rng.uniform(c.sx0 + 10, c.sx1 - 10, k))
    slope = float(rng.uniform(-0.6, 0.6))
    band = np.searchsorted(cuts, xs + slope * (ys - (c.sy0 + c.sy1) / 2))
    relief = rng.uniform(-0.8, 0.8, k + 1).astype(np.float32)
    tone = rng.uniform(0.8, 1.25, k + 1).astype(np.float32)
    sh.height = np.where(on, sh.height + relief[band] * np.float32(1e-3), NEG).astype(np.float32)
    sh.albedo *= tone[band][..., None]
    edge = np.zeros(xs.shape, bool)
    ppm = b.c.proj.px_per_mm(c.shroud_h * 1e-3)
    if rng.random() < 0.5:  # an accent stripe along one cut
        j = int(rng.integers(0, k))
        d = np.abs(xs + slope * (ys - (c.sy0 + c.sy1) / 2) - cuts[j])
        edge = d < rng.uniform(1.0, 2.5)
        acc = [(0.75, 0.1, 0.1), (0.8, 0.8, 0.8), (0.9, 0.9, 0.92), (0.2, 0.2, 0.22), (0.8, 0.55, 0.1)][
            int(rng.integers(0, 5))]
        _paint(sh, edge, acc, gloss=0.6)
    if mat != "brushed_aluminium" and rng.random() < 0.4:  # a brushed metal insert
        j = int(rng.integers(0, k + 1))
        _paint(sh, (band == j) & ~edge, (0.62, 0.63, 0.64), gloss=0.5, mirror=0.12, tone=0.015, rng=rng)
    # raised rings around the fan openings, a border lip
    for fc, ro in c.fans:
        d = b.disc(sh, fc, ro + float(rng.uniform(1.5, 3.0)), c.shroud_h)
        k_alb = np.float32(rng.uniform(0.7, 1.3))
        if d is not None:
            win, ring = d
            _paint(sh, ring, None, dh_mm=0.7, window=win)
            sh.albedo[win][ring & on[win]] *= k_alb
    lip = ~b.local_mask(sh, [rect_mm(c.sx0 + 1.5, c.sy0 + 1.5, c.sx1 - 1.5, c.sy1 - 1.5, chamfer=8.0)], c.shroud_h)
    _paint(sh, lip, None, dh_mm=-0.6)
    del ppm
    # logo print
    lx = float(rng.uniform(c.sx0 + 8, max(c.sx0 + 9, c.sx1 - 60)))
    b.text(sh, (lx, c.sy1 - 8.0, lx + float(rng.uniform(30, 55)), c.sy1 - 3.0), c.shroud_h, lines=1,
           color=(0.85, 0.85, 0.85) if mat != "white_plastic" else (0.1, 0.1, 0.1))
    if damaged and rng.random() < 0.5:
        b.scratches(sh, int(rng.integers(10, 40)), strength=0.3, length_px=30 * b.c.proj.px_per_mm(c.shroud_h * 1e-3))
        params["damage"] = "scratched_shroud"
    else:
        b.scratches(sh, int(rng.integers(0, 12)), strength=0.1, length_px=15 * b.c.proj.px_per_mm(c.shroud_h * 1e-3))
    # screws along the edges and between the fans; some positions empty
    pts = [(c.sx0 + 5.0, c.sy0 + 5.0), (c.sx0 + 5.0, c.sy1 - 5.0), (c.sx1 - 5.0, c.sy0 + 5.0),
           (c.sx1 - 5.0, c.sy1 - 5.0)]
    for (f0, _), (f1, _) in zip(c.fans[:-1], c.fans[1:], strict=True):
        xm = (f0[0] + f1[0]) / 2
        pts += [(xm, c.sy0 + 5.0), (xm, c.sy1 - 5.0)]
    for fx in rng.uniform(c.sx0 + 20, c.sx1 - 20, 2):
        pts.append((float(fx), float(rng.choice([c.sy0 + 5.0, c.sy1 - 5.0]))))
    pts = [p for p in pts if all(np.hypot(p[0] - fc[0], p[1] - fc[1]) > ro + 6.0 for fc, ro in c.fans)
           and not (p[0] > c.power_x0 - 8 and p[1] < c.py0 + 18)]
    rng.shuffle(pts)
    keep = [rng.random() < 0.75 for _ in pts]
    if damaged and "damage" not in params and keep:
        keep[0] = False
        params["damage"] = "missing_screw"
    for p, kp in zip(pts, keep, strict=True):
        if not kp and rng.random() < 0.7:
            b.host_artefact(sh, p, "empty_hole", float(rng.uniform(2.4, 3.2)), c.shroud_h)
    i_sh = b.add(sh)
    for p, kp in zip(pts, keep, strict=True):
        if kp:
            b.screw(i_sh, sh, p, types["shroud"], h_guess_mm=c.shroud_h, finish=_finish(rng, finish),
                    style="pan" if rng.random() < 0.6 else None)
    # fans
    broken = damaged and "damage" not in params
    for j, (fc, ro) in enumerate(c.fans):
        R = ro - float(rng.uniform(0.8, 1.6))
        _fan(b, rng, c, fc, R, c.shroud_h - float(rng.uniform(0.8, 2.0)), broken=broken and j == 0)
    if broken:
        params["damage"] = "broken_fan_blade"


def _back(b: _Builder, rng: np.random.Generator, c: _Card, mask: str, *, finish: str, types: dict[str, str],
          params: dict[str, Any], damaged: bool) -> None:
    """The card upside down on its cooler: board back or backplate, X bracket, screws."""
    h = c.cooler + 1.6 + float(rng.uniform(0.0, 1.0))  # the board's back above the table
    # the cooler's overhang beyond the board (flow-through fins) and the shroud's rim
    if c.overhang > 8.0:
        sh = b.part("bay", "component", [rect_mm(c.px1 - 2.0, c.sy0, c.sx1, c.sy1, chamfer=4.0)], h - 2.5,
                    "black_plastic" if rng.random() < 0.7 else "dark_coating")
        if sh is not None:
            b.add(sh)
        fins = b.part("heat_sink", "component", [rect_mm(c.px1 + 2.0, c.sy0 + 4.0, c.sx1 - 4.0, c.sy1 - 4.0)],
                      h - 2.0, "brushed_aluminium")
        if fins is not None:
            _fins(b, fins, rng, h - 2.0, pitch_mm=c.fin_pitch, depth_mm=8.0, along_x=True)
            b.add(fins)
    pcb = _pcb(b, rng, c, mask, h, back=True)
    silk = pcb.meta["silk"]
    # the back of the die: a grid of tiny capacitors; solder joints of the through-hole parts
    P = c.P
    pitch = float(rng.uniform(1.6, 2.4))
    # in the window around the die only (1 mm wider than the grid): the same pixels as over the board
    die = b.local_window(pcb, [rect_mm(c.xd - P / 2 + 2, c.yd - P / 2 + 2, c.xd + P / 2 - 2, c.yd + P / 2 - 2)], h)
    if die is not None:
        xs, ys = _device_xy(b, pcb, h, window=die[0])
        inpk = (np.abs(xs - c.xd) < P / 2 - 3) & (np.abs(ys - c.yd) < P / 2 - 3)
        grid = (np.mod(xs - c.xd, pitch) < 0.55 * pitch) & (np.mod(ys - c.yd, pitch * 0.6) < 0.45 * pitch * 0.6)
        _paint(pcb, inpk & grid, (0.55, 0.47, 0.33), gloss=0.35, dh_mm=0.4, window=die[0])
    _silk_box(b, pcb, (c.xd - P / 2, c.yd - P / 2, c.xd + P / 2, c.yd + P / 2), h, silk)
    joints = []
    for x0, y0, x1, _y1, kind in c.power:
        n = {"8pin": 4, "6pin": 3, "12pin": 6}[kind]
        for j in range(n):
            for r in range(2):
                joints.append((x0 + 1.5 + j * (x1 - x0 - 3) / max(1, n - 1), y0 + 2.5 + r * 4.2, 1.0))
    for x0, y0, x1, y1 in c.disp:
        for j in range(int((y1 - y0) // 2.2)):
            joints.append((x0 + 4.0, y0 + 1.0 + j * 2.2, 0.45))
            joints.append((x1 - 3.0, y0 + 1.0 + j * 2.2, 0.45))
    for x, y, r in joints:
        d = b.disc(pcb, (x, y), r, h)
        if d is not None:
            _paint(pcb, d[1], (0.78, 0.78, 0.76), gloss=0.9, mirror=0.2, dh_mm=0.5, window=d[0])
    _passives(b, pcb, rng, int(rng.integers(120, 260)), (c.px0 + 18, c.py0 + 2, c.px1 - 3, c.py1 - 2), h,
              avoid=[(c.xd - P / 2, c.yd - P / 2, c.xd + P / 2, c.yd + P / 2)])
    for _ in range(int(rng.integers(8, 16))):
        q = (rng.uniform(c.px0 + 22, c.px1 - 10), rng.uniform(c.py0 + 5, c.py1 - 5))
        _passives(b, pcb, rng, int(rng.integers(10, 40)), (q[0] - 5, q[1] - 4, q[0] + 5, q[1] + 4), h,
                  avoid=[(c.xd - P / 2, c.yd - P / 2, c.xd + P / 2, c.yd + P / 2)])
    for _ in range(int(rng.integers(1, 4))):
        x0, y0 = rng.uniform(c.px0 + 20, c.px1 - 15), rng.uniform(c.py0 + 4, c.py1 - 10)
        _chip(b, pcb, rng, (x0, y0, x0 + rng.uniform(3, 6), y0 + rng.uniform(3, 5)), h, dh_mm=0.8, pins="two")
    backplate = rng.random() < 0.5
    params["backplate"] = backplate
    # labels (serial number, barcode)
    if not backplate or rng.random() < 0.3:
        for _ in range(int(rng.integers(1, 3))):
            lw, lh = rng.uniform(25, 45), rng.uniform(8, 16)
            lx, ly = rng.uniform(c.px0 + 20, max(c.px0 + 21, c.px1 - lw - 5)), rng.uniform(c.py0 + 3,
                                                                                             c.py1 - lh - 3)
            if abs(lx + lw / 2 - c.xd) < lw / 2 + c.m + 8 and abs(ly + lh / 2 - c.yd) < lh / 2 + c.m + 8:
                continue
            lm = b.local_mask(pcb, [rect_mm(lx, ly, lx + lw, ly + lh)], h)
            _paint(pcb, lm, (0.93, 0.93, 0.91), gloss=0.1, dh_mm=0.1)
            b.text(pcb, (lx + 1, ly + 1, lx + lw - 1, ly + lh - 1), h + 0.1, lines=2, barcode=True)
    # cooler screws through the board (or the backplate), empty holes, warranty stickers
    cooler_pts = [p for p in c.holes[4:]]
    r_mem = c.P / 2 + c.gap + 17.0  # just outside the memory chips
    for sx, sy in ((-1, -0.5), (-1, 0.5), (1, -0.5), (1, 0.5), (0.0, -1), (0.0, 1)):
        p = (c.xd + sx * r_mem, c.yd + sy * (r_mem if sx == 0 else c.P / 2))
        if c.py0 + 8 < p[1] < c.py1 - 8 and c.px0 + 25 < p[0] < c.px1 - 8 and rng.random() < 0.6:
            cooler_pts.append(p)
    fates = [str(rng.choice(["screw", "screw", "screw", "hole", "sticker"])) for _ in cooler_pts]
    if damaged and fates:
        fates[0] = "hole"
        params["damage"] = "missing_screw"
    for _ in range(int(rng.integers(1, 4))):
        b.host_artefact(pcb, (rng.uniform(c.px0 + 20, c.px1 - 6), rng.uniform(c.py0 + 4, c.py1 - 4)),
                        "printed_circle", float(rng.uniform(2.0, 4.5)), h)
    bp = None
    bp_h = h + float(rng.uniform(2.0, 4.0))
    if backplate:
        bmat = str(rng.choice(["dark_coating", "brushed_aluminium", "black_plastic", "steel_dark"],
                              p=[0.45, 0.25, 0.15, 0.15]))
        x1 = c.sx1 - 1.0 if c.overhang > 8.0 else c.px1 - 0.5
        win = rng.random() < 0.5
        holes = [rect_mm(c.xd - c.m - 6, c.yd - c.m - 6, c.xd + c.m + 6, c.yd + c.m + 6, chamfer=6.0)] if win else []
        if c.overhang > 8.0:
            holes.append(rect_mm(c.px1 + 6.0, c.sy0 + 8.0, c.sx1 - 8.0, c.sy1 - 8.0, chamfer=4.0))
        bp = b.part("backplate", "component", [rect_mm(c.px0 + 4.0, c.py0 + 0.5, x1, c.py1 - 1.0, chamfer=3.0)],
                    bp_h, bmat, holes=holes, brush_local=0.0)
        assert bp is not None
        bxs, bys = _device_xy(b, bp, bp_h)
        if rng.random() < 0.6:  # vent slots
            vx0 = float(rng.uniform(c.px0 + 15, c.px1 - 60))
            slots = (bxs > vx0) & (bxs < vx0 + 40) & (np.mod(bys, 4.0) < 1.6) & (bys > c.py0 + 10) & (bys < c.py1 - 10)
            _paint(bp, slots, (0.03, 0.03, 0.03), gloss=0.05, dh_mm=-1.5)
        if rng.random() < 0.5:  # a pressed relief / design line
            cut = float(rng.uniform(c.px0 + 30, c.px1 - 30))
            _paint(bp, bxs + 0.4 * (bys - c.yd) > cut, None, dh_mm=0.6)
        lx = float(rng.uniform(c.px0 + 15, max(c.px0 + 16, c.px1 - 70)))
        b.text(bp, (lx, c.py0 + 6.0, lx + float(rng.uniform(35, 60)), c.py0 + 13.0), bp_h, lines=1,
               color=(0.8, 0.8, 0.8) if bmat != "brushed_aluminium" else (0.1, 0.1, 0.1))
        b.scratches(bp, int(rng.integers(3, 25)), strength=0.12, length_px=20 * b.c.proj.px_per_mm(bp_h * 1e-3))
        for p, f in zip(cooler_pts, fates, strict=True):
            if f == "hole":
                b.host_artefact(bp, p, "empty_hole", float(rng.uniform(2.4, 3.0)), bp_h)
            elif f == "sticker":
                b.host_artefact(bp, p, "sticker", float(rng.uniform(6.0, 10.0)), bp_h)
        params["backplate_material"] = bmat
    else:
        for p, f in zip(cooler_pts, fates, strict=True):
            if f == "hole":
                b.host_artefact(pcb, p, "empty_hole", float(rng.uniform(2.4, 3.0)), h)
            elif f == "sticker":
                b.host_artefact(pcb, p, "sticker", float(rng.uniform(6.0, 10.0)), h)
    i_pcb = b.add(pcb)
    i_bp = b.add(bp) if bp is not None else None
    host, i_host, host_h = (bp, i_bp, bp_h) if bp is not None else (pcb, i_pcb, h)
    for p, f in zip(cooler_pts, fates, strict=True):
        if f == "screw":
            b.screw(i_host, host, p, types["cooler"], h_guess_mm=host_h, finish=_finish(rng, finish))
    # the die's X bracket with four spring-loaded screws (they hold the cooler: no visible part they fasten)
    xb_h = (bp_h if bp is not None else h) + float(rng.uniform(1.0, 2.0))
    m = c.m
    polys = []
    wa = float(rng.uniform(6.0, 9.0))
    for sx in (-1, 1):
        for sy in (-1, 1):
            e = np.array([c.xd + sx * m, c.yd + sy * m])
            o = np.array([c.xd, c.yd])
            d = (e - o) / np.linalg.norm(e - o)
            nrm = np.array([-d[1], d[0]]) * wa / 2
            polys.append(np.array([o + nrm, e + nrm, e - nrm, o - nrm]))
            polys.append(circle_mm(tuple(e), max(wa * 0.75, 7.5)))
    polys.append(circle_mm((c.xd, c.yd), float(rng.uniform(9.0, 14.0))))
    xb = _union_part(b, "", "other", polys, xb_h, "steel_dark" if rng.random() < 0.6 else "nickel")
    if xb is not None:
        if rng.random() < 0.5:  # an insulating pad under the centre
            _paint(xb, b.local_rho(xb, (c.xd, c.yd), xb_h) < 6.0, (0.05, 0.05, 0.05), gloss=0.1)
        spring_h = float(rng.uniform(3.0, 5.0))
        sd = float(rng.uniform(5.6, 7.0))
        for sx in (-1, 1):
            for sy in (-1, 1):
                e = (c.xd + sx * m, c.yd + sy * m)
                rr = b.local_rho(xb, e, xb_h)
                coil = rr < 4.8
                # the coil seen from above: a ring with the wire's turns as light and dark
                _paint(xb, coil, (0.55, 0.55, 0.57), gloss=0.8, mirror=0.2, dh_mm=spring_h)
                turns = coil & (np.mod(rr * 2.2, 1.0) < 0.45)
                _paint(xb, turns, (0.25, 0.25, 0.26), dh_mm=-0.3)
        b.add(xb)
        for sx in (-1, 1):
            for sy in (-1, 1):
                b.screw(None, xb, (c.xd + sx * m, c.yd + sy * m), types["spring"], h_guess_mm=xb_h + spring_h,
                        finish=_finish(rng, finish), style="pan" if rng.random() < 0.5 else "cheese",
                        head_diameter_mm=sd)
    _bracket(b, rng, c, h, h + float(rng.uniform(2.0, 5.0)), finish=finish, types=types, back=True)
