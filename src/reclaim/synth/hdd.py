"""Hard drives (3.5" and 2.5") at each disassembly stage, built as 2.5D layers.

The 11 component classes of the thesis' taxonomy are :data:`HDD_CLASSES`; the stages
:data:`HDD_STAGES` are ``lid_on``, ``lid_off``, ``platter_out``, ``arm_out``, ``pcb_up`` and
``empty_bay``. :func:`build_hdd` lays a drive out in its own millimetre frame, varying what
brands vary (arm side, magnet outline, number of clamp screws, lid screw pattern, labels,
screw head types, colours), damages or displaces about 5% of drives (scratched platter, moved
magnet), and draws the parts into a :class:`~reclaim.synth.scene2d.Canvas`.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np

from .materials import _tint, deposits, material_patch, side_rng, value_noise, wear
from .scene2d import NEG, Canvas, Layer, circle_mm, copy_where, rect_mm
from .screwheads import HEAD_TYPE_NAMES, HEAD_TYPES, apply_host_artefact, artefact_layer, screw_layer

__all__ = ["HDD_CLASSES", "HDD_STAGES", "HDDBuild", "Edit", "build_hdd"]

HDD_CLASSES: tuple[str, ...] = ("magnet", "fpc", "rw_head", "spindle_hub", "platters_clamp", "platter", "bay",
                                "lid", "pcb", "head_contacts", "top_dumper")
HDD_STAGES: tuple[str, ...] = ("lid_on", "lid_off", "platter_out", "arm_out", "pcb_up", "empty_bay")
_STAGE_P = (0.16, 0.34, 0.14, 0.12, 0.16, 0.08)


@dataclass
class HDDBuild:
    """What :func:`build_hdd` drew.

    Attributes:
        stage, form_factor: what was drawn.
        layers: indices (into ``canvas.layers``) of every layer of the drive.
        artefacts: host artefacts (holes, stickers, printed circles) as dicts with name, kind,
            center_px, radius_px, radius_mm, host (layer index).
        fastens: screw layer index -> index of the part it fastens.
        footprint_mm: (length, width) of the drive.
        params: the layout choices (JSON-able), for the truth's metadata.
    """

    stage: str
    form_factor: str
    layers: list[int] = field(default_factory=list)
    artefacts: list[dict[str, Any]] = field(default_factory=list)
    fastens: dict[int, int] = field(default_factory=dict)
    footprint_mm: tuple[float, float] = (147.0, 101.6)
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Edit:
    """What disassembly steps changed in a drive (same seed: same drive, same layout).

    The drive is laid out exactly as without the edit (every random choice is drawn); the edit only
    decides which layers are composited and where. Parts keep their ids across edits.

    Attributes:
        remove: labels of the parts taken out; their screws and the artefacts on them go too.
        unscrew: labels of the parts whose screws were taken out.
        move: ``(label, dx_mm, dy_mm)`` displacements in the drive's own frame (x along its
            length, from the connector end; the platter lies towards -x from the magnet). The
            part's screws and artefacts move with it.
    """

    remove: frozenset[str] = frozenset()
    unscrew: frozenset[str] = frozenset()
    move: tuple[tuple[str, float, float], ...] = ()

    def moved(self, label: str) -> tuple[float, float] | None:
        for lab, dx, dy in self.move:
            if lab == label:
                return float(dx), float(dy)
        return None


# ------------------------------------------------------------------------------------------
# layer helpers
# ------------------------------------------------------------------------------------------


class _Builder:
    def __init__(self, canvas: Canvas, rng: np.random.Generator, L: float, Wd: float) -> None:
        self.c = canvas
        self.rng = rng
        self.L, self.Wd = L, Wd
        self.flip_y = False
        self.flip_x = False
        self.build: HDDBuild | None = None
        self.counts: dict[str, int] = {}
        self.edit = Edit()
        #: the screws of one joint (one part, one head type) are one part from one batch (None: each
        #: screw its own, as on the test boards)
        self.joints: dict[tuple[str, str], dict[str, Any]] | None = {}

    # device corner coords (0..L, 0..Wd) -> centred device coords, with the brand's mirroring
    def dev(self, p: np.ndarray) -> np.ndarray:
        q = np.asarray(p, np.float64).reshape(-1, 2).copy()
        if self.flip_x:
            q[:, 0] = self.L - q[:, 0]
        if self.flip_y:
            q[:, 1] = self.Wd - q[:, 1]
        q[:, 0] -= self.L / 2
        q[:, 1] -= self.Wd / 2
        return q

    def px(self, p_mm: tuple[float, float], h_mm: float) -> tuple[float, float]:
        u = self.c.proj.to_px(self.dev(np.asarray(p_mm)), h_mm * 1e-3)[0]
        return float(u[0]), float(u[1])

    def name(self, label: str) -> str:
        n = self.counts.get(label, 0)
        self.counts[label] = n + 1
        return f"{label}_{n}"

    def angle(self, local: float = 0.0) -> float:
        a = local
        if self.flip_x:
            a = math.pi - a
        if self.flip_y:
            a = -a
        return self.c.proj.angle_rad + a

    def part(self, label: str, kind: str, polys: list[np.ndarray], h_mm: float, material: str, *,
             holes: list[np.ndarray] = (), color=None, brush_local: float = 0.0, center_mm=None,
             wear: bool = True) -> Layer | None:
        """A flat-topped part (heights can be edited on the returned layer before adding).

        ``wear``: mark it as handled (:func:`~reclaim.synth.materials.wear`); False leaves that to the
        caller (who may paint the part over).
        """
        h_m = h_mm * 1e-3
        r = self.c.raster([self.dev(p) for p in polys], h_m, holes_mm=[self.dev(p) for p in holes])
        if r is None:
            return None
        x0, y0, m = r
        hh, ww = m.shape
        ppm = self.c.proj.px_per_mm(h_m)
        cxy = None
        if center_mm is not None:
            u = self.px(center_mm, h_mm)
            cxy = (u[0] - x0, u[1] - y0)
        albedo, gloss, mirror = material_patch(self.rng, material, hh, ww, px_per_mm=ppm,
                                               angle_rad=self.angle(brush_local), center_xy=cxy, color=color,
                                               wear_from=2 if wear else None)
        height = np.where(m, np.float32(h_m), NEG)  # float32
        return Layer(self.name(label) if label else self.name(kind), label, kind, x0, y0, height, albedo, gloss,
                     mirror, {"h_mm": h_mm, "material": material})

    def local_mask(self, lay: Layer, polys: list[np.ndarray], h_mm: float) -> np.ndarray:
        """Rasterise polygons into a layer's own patch (bool, same shape)."""
        H, W = lay.height.shape
        return self.local_window(lay, polys, h_mm, within=(slice(0, H), slice(0, W)))[1]

    def local_window(self, lay: Layer, polys: list[np.ndarray], h_mm: float, *,
                     within: tuple[slice, slice] | None = None) -> tuple[tuple[slice, slice], np.ndarray] | None:
        """Rasterise small polygons into the window of a layer's patch that bounds them.

        The vertices are in fixed point and shifted by whole pixels, so the window holds the
        pixels the whole patch would (:meth:`local_mask` is this over the whole patch), and a
        1 mm part on a 300 mm board costs a few pixels instead of the board's patch.

        Args:
            lay: the layer whose patch is drawn in.
            polys: polygons in device mm.
            h_mm: their height above the table (mm).
            within: draw in this window of the patch instead of the polygons' own bounds.

        Returns:
            ((row slice, column slice) of the patch, bool mask of that window), or None when the
            polygons miss the patch.
        """
        off = np.array([lay.x0 + 0.5, lay.y0 + 0.5])
        pts = [np.round((self.c.proj.to_px(self.dev(p), h_mm * 1e-3) - off) * 16).astype(np.int32) for p in polys]
        if within is None:
            allp = np.concatenate(pts, axis=0)
            H, W = lay.height.shape
            c0, r0 = max(0, int(allp[:, 0].min()) // 16 - 1), max(0, int(allp[:, 1].min()) // 16 - 1)
            c1, r1 = min(W, int(allp[:, 0].max()) // 16 + 2), min(H, int(allp[:, 1].max()) // 16 + 2)
            if c1 <= c0 or r1 <= r0:
                return None
            within = (slice(r0, r1), slice(c0, c1))
        r0, c0 = within[0].start, within[1].start
        m = np.zeros((within[0].stop - r0, within[1].stop - c0), np.uint8)
        shift = np.array([c0 * 16, r0 * 16], np.int32)
        cv2.fillPoly(m, [q - shift for q in pts], 1, cv2.LINE_8, 4)
        return within, m.astype(bool)

    def grid(self, lay: Layer, window: tuple[slice, slice] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Image pixel-centre coordinates of a layer's patch, or of ``window`` of it: xx (1, w), yy (h, 1)."""
        if window is None:
            return self.c.grid(lay.x0, lay.y0, *lay.height.shape)
        r0, c0 = window[0].start, window[1].start
        return self.c.grid(lay.x0 + c0, lay.y0 + r0, window[0].stop - r0, window[1].stop - c0)

    def local_rho(self, lay: Layer, center_mm: tuple[float, float], h_mm: float, *,
                  window: tuple[slice, slice] | None = None) -> np.ndarray:
        """Distance (mm) of each patch pixel (or each pixel of ``window``) from a device point."""
        u = self.px(center_mm, h_mm)
        xx, yy = self.grid(lay, window)
        ppm = self.c.proj.px_per_mm(h_mm * 1e-3)
        r = (xx - np.float32(u[0])) ** 2 + (yy - np.float32(u[1])) ** 2  # (h, w) float32
        np.sqrt(r, out=r)
        r /= np.float32(ppm)
        return r

    def disc(self, lay: Layer, center_mm: tuple[float, float], r_mm: float, h_mm: float,
             ) -> tuple[tuple[slice, slice], np.ndarray] | None:
        """``local_rho(...) < r_mm`` over the window of the patch that bounds the disc.

        Returns:
            ((row slice, column slice), bool mask of that window), or None when the disc misses
            the patch. The pixels are those of ``local_rho(lay, center_mm, h_mm) < r_mm``.
        """
        u = self.px(center_mm, h_mm)
        rp = r_mm * self.c.proj.px_per_mm(h_mm * 1e-3)
        H, W = lay.height.shape
        c0, r0 = max(0, int(math.floor(u[0] - lay.x0 - rp)) - 2), max(0, int(math.floor(u[1] - lay.y0 - rp)) - 2)
        c1, r1 = min(W, int(math.ceil(u[0] - lay.x0 + rp)) + 3), min(H, int(math.ceil(u[1] - lay.y0 + rp)) + 3)
        if c1 <= c0 or r1 <= r0:
            return None
        win = (slice(r0, r1), slice(c0, c1))
        return win, self.local_rho(lay, center_mm, h_mm, window=win) < r_mm

    def shift_px(self, label: str, h_mm: float) -> tuple[int, int]:
        """The image shift (px) of a part moved by the edit (0, 0 when it stays)."""
        d = self.edit.moved(label)
        if d is None:
            return 0, 0
        p0 = np.array([self.L / 2, self.Wd / 2])
        a = self.c.proj.to_px(self.dev(p0), h_mm * 1e-3)[0]
        b = self.c.proj.to_px(self.dev(p0 + np.asarray(d)), h_mm * 1e-3)[0]
        return int(round(b[0] - a[0])), int(round(b[1] - a[1]))

    def add(self, lay: Layer | None, *, host: Layer | None = None) -> int | None:
        """Composite a layer (or drop or shift it, as the edit says); its canvas index or None.

        ``host``: the part a screw or raised artefact sits on (it goes and moves with it).
        """
        if lay is None:
            return None
        owner = host if host is not None else lay
        if owner.label and owner.label in self.edit.remove:
            lay.meta["added"] = True
            return None
        dx, dy = self.shift_px(owner.label, float(owner.meta.get("h_mm", 0.0))) if owner.label else (0, 0)
        drawn = lay
        if dx or dy:
            meta = dict(lay.meta)
            if "center_px" in meta:
                cx, cy = meta["center_px"]
                meta["center_px"] = (cx + dx, cy + dy)
            drawn = replace(lay, x0=lay.x0 + dx, y0=lay.y0 + dy, meta=meta)
            assert self.build is not None
            for a in self.build.artefacts:  # the host's own artefacts are cut into it
                if a.get("host_name") == lay.name:
                    a["center_px"] = (a["center_px"][0] + dx, a["center_px"][1] + dy)
        i = self.c.add(drawn)
        lay.meta["added"] = drawn.meta["added"] = True
        assert self.build is not None
        self.build.layers.append(i)
        return i

    def merge(self, child: int | None, parent: int) -> None:
        """Layer ``child`` is drawn separately but is the same part as ``parent``."""
        if child is not None:
            self.c.layers[child].meta["merged_into"] = parent

    def surface_h_mm(self, lay: Layer, p_mm: tuple[float, float], h_guess_mm: float) -> float | None:
        u = self.px(p_mm, h_guess_mm)
        ix, iy = int(u[0]) - lay.x0, int(u[1]) - lay.y0
        h, w = lay.height.shape
        if not (0 <= ix < w and 0 <= iy < h) or not np.isfinite(lay.height[iy, ix]):
            return None
        return float(lay.height[iy, ix]) * 1e3

    def screw(self, host_idx: int | None, host: Layer, p_mm: tuple[float, float], head_type: str, *,
              h_guess_mm: float, **kw: Any) -> int | None:
        seat = self.surface_h_mm(host, p_mm, h_guess_mm)
        if seat is None:
            return None
        joint = self.joints.setdefault((host.name, head_type), {}) if self.joints is not None else None
        lay = screw_layer(self.c, self.rng, name=self.name("screw"), center_px=self.px(p_mm, seat),
                          seat_h_m=seat * 1e-3, head_type=head_type, joint=joint, **kw)
        if not self._seated(host, lay):
            return None  # no room for the head on this part
        if host.label and host.label in self.edit.unscrew:
            # taken out (its layer was drawn all the same: the layout stays); its hole shows
            if host_idx is not None:
                self.unscrewed_hole(host_idx, host, lay)
            return None
        i = self.add(lay, host=host)
        if i is not None and host_idx is not None:
            assert self.build is not None
            self.build.fastens[i] = host_idx
            lay.meta["fastens"] = host.name
        return i

    def unscrewed_hole(self, host_idx: int, host: Layer, screw: Layer) -> None:
        """Cut the empty hole a taken-out screw leaves into its part, already composited.

        Its own generator (from the screw's id) draws the hole, so the drive's layout stream
        stays as it is; the hole is an ``empty_hole`` artefact of the truth.
        """
        dx, dy = self.shift_px(host.label, float(host.meta.get("h_mm", 0.0)))
        cx, cy = screw.meta["center_px"]
        cx, cy = cx + dx, cy + dy
        r = float(screw.meta["radius_px"])
        H, W = self.c.shape
        pad = 1.6 * r + 4
        x0, y0 = max(0, int(cx - pad)), max(0, int(cy - pad))
        x1, y1 = min(W, int(cx + pad) + 2), min(H, int(cy + pad) + 2)
        if x1 <= x0 or y1 <= y0:
            return
        sl = (slice(y0, y1), slice(x0, x1))
        own = self.c.owner[sl] == host_idx
        tmp = Layer(host.name, host.label, host.kind, x0, y0, np.where(own, self.c.height[sl], NEG).astype(np.float32),
                    self.c.albedo[sl].copy(), self.c.gloss[sl].copy(), self.c.mirror[sl].copy())
        rng = np.random.default_rng(zlib.crc32(f"hole/{screw.name}".encode()))
        info = apply_host_artefact(tmp, self.c, rng, kind="empty_hole", center_px=(cx, cy),
                                   diameter_mm=1.1 * float(screw.meta["radius_mm"]))
        if not info:
            return
        np.copyto(self.c.height[sl], tmp.height, where=own)
        np.copyto(self.c.zbuf[sl], tmp.height, where=own)
        np.copyto(self.c.albedo[sl], tmp.albedo, where=own[..., None])
        np.copyto(self.c.gloss[sl], tmp.gloss, where=own)
        info["name"] = f"hole_{screw.name}"
        info["host_name"] = host.name
        assert self.build is not None
        self.build.artefacts.append(info)

    def _seated(self, host: Layer, lay: Layer) -> bool:
        """Whether the host part carries most of a ring just outside the screw head."""
        cx, cy = lay.meta["center_px"]
        r = lay.meta["radius_px"]
        t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        rr = 1.35 * r + 1.5
        xs = (cx + rr * np.cos(t) - host.x0).astype(int)
        ys = (cy + rr * np.sin(t) - host.y0).astype(int)
        h, w = host.height.shape
        ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
        on = np.zeros(len(t), bool)
        on[ok] = np.isfinite(host.height[ys[ok], xs[ok]])
        return bool(on.mean() >= 0.8)

    def host_artefact(self, host: Layer, p_mm: tuple[float, float], kind: str, d_mm: float, h_guess_mm: float
                      ) -> None:
        if host.meta.get("added"):
            raise RuntimeError(f"{host.name} is already composited: cut its artefacts before adding it")
        seat = self.surface_h_mm(host, p_mm, h_guess_mm)
        if seat is None:
            return
        info = apply_host_artefact(host, self.c, self.rng, kind=kind, center_px=self.px(p_mm, seat),
                                   diameter_mm=d_mm)
        if info:
            info["name"] = self.name("artefact")
            info["host_name"] = host.name
            assert self.build is not None
            self.build.artefacts.append(info)

    def raised_artefact(self, host: Layer, p_mm: tuple[float, float], kind: str, h_guess_mm: float,
                        d_mm: float | None = None) -> int | None:
        seat = self.surface_h_mm(host, p_mm, h_guess_mm)
        if seat is None:
            return None
        lay = artefact_layer(self.c, self.rng, name=self.name("artefact"), kind=kind,
                             center_px=self.px(p_mm, seat), seat_h_m=seat * 1e-3, diameter_mm=d_mm)
        lay.meta["host_name"] = host.name
        return self.add(lay, host=host)

    # -- surface details -------------------------------------------------------------------
    def scratches(self, lay: Layer, n: int, *, strength: float = 0.12, length_px: float = 80.0,
                  mirror_drop: float = 0.0) -> None:
        h, w = lay.height.shape
        if n <= 0 or h < 4 or w < 4:
            return
        m = np.zeros((h, w), np.uint8)
        pts = self.rng.uniform(0, 1, (n, 2)) * [w, h]
        ang = self.rng.uniform(0, math.pi, n)
        ln = self.rng.uniform(0.2, 1.0, n) * length_px
        for (x, y), a, l_ in zip(pts, ang, ln, strict=True):
            p1 = (int((x - math.cos(a) * l_ / 2) * 16), int((y - math.sin(a) * l_ / 2) * 16))
            p2 = (int((x + math.cos(a) * l_ / 2) * 16), int((y + math.sin(a) * l_ / 2) * 16))
            cv2.line(m, p1, p2, int(self.rng.integers(90, 255)), 1, cv2.LINE_AA, 4)
        sign = 1.0 if self.rng.random() < 0.6 else -1.0
        # only the drawn pixels change (elsewhere the factor is exactly 1)
        ys, xs = np.nonzero(m)
        a = (m[ys, xs].astype(np.float32) / 255.0) * np.isfinite(lay.height[ys, xs])
        lay.albedo[ys, xs] *= (1.0 + sign * strength * a)[..., None]
        if mirror_drop:
            lay.mirror[ys, xs] *= 1.0 - mirror_drop * a

    def specks(self, lay: Layer, n: int, *, r_px: float = 1.2, bright: bool = True) -> None:
        h, w = lay.height.shape
        if n <= 0:
            return
        m = np.zeros((h, w), np.uint8)
        pts = self.rng.uniform(0, 1, (n, 2)) * [w, h]
        rr = self.rng.uniform(0.5, 1.5, n) * r_px
        for (x, y), r in zip(pts, rr, strict=True):
            cv2.circle(m, (int(x * 16), int(y * 16)), max(8, int(r * 16)), 255, -1, cv2.LINE_AA, 4)
        ys, xs = np.nonzero(m)
        a = (m[ys, xs].astype(np.float32) / 255.0 * np.isfinite(lay.height[ys, xs]))[..., None]
        col = np.float32(0.95 if bright else 0.15)
        alb = lay.albedo[ys, xs]
        alb *= 1 - a
        alb += a * col
        lay.albedo[ys, xs] = alb
        lay.mirror[ys, xs] *= 1 - a[..., 0]

    def text(self, lay: Layer, box_mm: tuple[float, float, float, float], h_mm: float, *, lines: int,
             color=(0.1, 0.1, 0.1), barcode: bool = False) -> None:
        """Print text lines (and a barcode) inside a device-mm box of a layer."""
        x0, y0, x1, y1 = box_mm
        c0 = self.px((x0, y0), h_mm)
        c1 = self.px((x1, y1), h_mm)
        ppm = self.c.proj.px_per_mm(h_mm * 1e-3)
        h, w = lay.height.shape
        bw, bh = int(abs(c1[0] - c0[0])) + 1, int(abs(c1[1] - c0[1])) + 1
        # draw upright in a box-sized image, then rotate into the layer
        side = max(bw, bh)
        W_, H_ = int((x1 - x0) * ppm) + 1, int((y1 - y0) * ppm) + 1
        if W_ < 8 or H_ < 8:
            return
        img = np.zeros((H_, W_), np.uint8)
        lh = H_ / (lines + (2 if barcode else 0) + 0.5)
        scale = max(0.15, lh / 32.0)
        th = max(1, int(round(scale * 1.1)))
        chars = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789 -:/"
        y = lh
        for i in range(lines):
            n = int(self.rng.integers(6, 24))
            s = "".join(self.rng.choice(list(chars), n))
            sc = scale * (1.3 if i == 0 else 0.9)
            cv2.putText(img, s, (int(0.04 * W_), int(y)), cv2.FONT_HERSHEY_SIMPLEX, sc, 255, th, cv2.LINE_AA)
            y += lh
        if barcode:
            bx = int(0.05 * W_)
            top, bot = int(y), int(min(H_ - 2, y + 1.6 * lh))
            while bx < 0.9 * W_:
                wbar = int(self.rng.integers(1, 4) * max(1, ppm * 0.25))
                if self.rng.random() < 0.55:
                    img[top:bot, bx:bx + wbar] = 255
                bx += wbar
        del side, bw, bh
        # place: map the upright image's corners to the layer patch through the device transform
        src = np.float32([[0, 0], [W_, 0], [0, H_]])
        xa, xb = (x1, x0) if self.flip_x else (x0, x1)  # keep the print readable on mirrored layouts
        ya, yb = (y1, y0) if self.flip_y else (y0, y1)
        dst = np.float32([self.px((xa, ya), h_mm), self.px((xb, ya), h_mm), self.px((xa, yb), h_mm)])
        dst -= np.float32([lay.x0, lay.y0])
        M = cv2.getAffineTransform(src, dst)
        # warp into the window of the patch that the print covers, not the whole patch
        corners = np.vstack([dst, dst[1] + dst[2] - dst[0]])
        c0, r0 = (max(0, int(v) - 2) for v in corners.min(axis=0))
        c1, r1 = min(w, int(corners[:, 0].max()) + 3), min(h, int(corners[:, 1].max()) + 3)
        if c1 <= c0 or r1 <= r0:
            return
        M[:, 2] -= (c0, r0)
        warped = cv2.warpAffine(img, M, (c1 - c0, r1 - r0), flags=cv2.INTER_LINEAR)
        win = (slice(r0, r1), slice(c0, c1))
        a = (warped.astype(np.float32) / 255.0 * np.isfinite(lay.height[win]))[..., None]
        alb = lay.albedo[win]
        alb *= 1 - a
        alb += a * np.asarray(color, np.float32)


# ------------------------------------------------------------------------------------------
# the drive
# ------------------------------------------------------------------------------------------


def _brighten_drawn(albedo: np.ndarray, drawn: np.ndarray, gain: float, offset: float = 0.0, *,
                   weight: float = 1.0, at: tuple[int, int] = (0, 0)) -> None:
    """``albedo * (1 + gain * a) + offset * a`` with ``a = drawn / 255 * weight``, in place.

    Only the pixels ``drawn`` (uint8 strokes: traces, buses) covers change; elsewhere the factor is
    exactly 1. ``at``: (row, column) of ``drawn``'s origin in ``albedo``.
    """
    ys, xs = np.nonzero(drawn)
    a = (drawn[ys, xs].astype(np.float32) / 255.0 * weight)[..., None]
    ys += at[0]
    xs += at[1]
    albedo[ys, xs] = albedo[ys, xs] * (1 + gain * a) + offset * a


def _sector(center, r0, r1, a0, a1, n=40) -> np.ndarray:
    t = np.linspace(a0, a1, n)
    outer = np.stack([center[0] + r1 * np.cos(t), center[1] + r1 * np.sin(t)], 1)
    inner = np.stack([center[0] + r0 * np.cos(t[::-1]), center[1] + r0 * np.sin(t[::-1])], 1)
    return np.concatenate([outer, inner])


def _strip(a, b, w0, w1) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
    return np.array([a + n * w0 / 2, b + n * w1 / 2, b - n * w1 / 2, a - n * w0 / 2])


_SMALL_TYPES = tuple(n for n in HEAD_TYPE_NAMES if HEAD_TYPES[n].head_diameter_mm[0] <= 6.0)


def _pick_types(rng: np.random.Generator, usual: list[str], p_any: float = 0.25) -> str:
    """A brand's head type: usually one of ``usual``, sometimes any type that fits a drive."""
    if rng.random() < p_any:
        return str(rng.choice(_SMALL_TYPES))
    return str(rng.choice(usual))


def build_hdd(canvas: Canvas, rng: np.random.Generator, *, stage: str | None = None,
              form_factor: str | None = None, damage: float = 0.05, edit: Edit | None = None) -> HDDBuild:
    """Draw a hard drive into ``canvas`` (whose projector holds the device pose).

    Args:
        canvas: the canvas; the drive is centred at the projector's device origin.
        rng: random generator (every layout and appearance choice).
        stage: one of :data:`HDD_STAGES`, random when None.
        form_factor: ``"3.5"`` or ``"2.5"``, random (mostly 3.5) when None.
        damage: probability of a damaged or displaced part.
        edit: parts removed, unscrewed or moved by disassembly steps (:class:`Edit`); the
            layout is the same as without it.

    Returns:
        What was drawn (layer indices, artefacts, which screw fastens which part).
    """
    if stage is None:
        stage = str(rng.choice(HDD_STAGES, p=_STAGE_P))
    if stage not in HDD_STAGES:
        from ..errors import InputError

        raise InputError(f"hdd stage: expected one of {', '.join(HDD_STAGES)}, found {stage!r}")
    ff = form_factor or ("3.5" if rng.random() < 0.8 else "2.5")
    s = 1.0 if ff == "3.5" else 0.684  # plan scale
    hs = 1.0 if ff == "3.5" else 0.364  # height scale
    L, Wd = (147.0, 101.6) if ff == "3.5" else (100.0, 69.85)
    b = _Builder(canvas, rng, L, Wd)
    b.edit = edit or Edit()
    b.flip_y = bool(rng.random() < 0.5)
    b.flip_x = bool(rng.random() < 0.15)
    build = HDDBuild(stage=stage, form_factor=ff, footprint_mm=(L, Wd))
    b.build = build
    damaged = bool(rng.random() < damage)
    params: dict[str, Any] = {"flip_x": b.flip_x, "flip_y": b.flip_y, "damaged": damaged}

    # layout (device corner coords, mm)
    pc = (51.0 * s + rng.normal(0, 0.5) * s, 50.8 * s)
    rp = 47.5 * s
    pivot = (108.5 * s + rng.normal(0, 1.0) * s, 41.5 * s + rng.normal(0, 1.5) * s)
    rim_h = 26.1 * hs
    floor_h = rng.uniform(5.0, 7.0) * hs
    n_platters = int(rng.integers(1, 5))
    platter_h = (floor_h + 4.0 * hs + n_platters * 3.2 * hs) if ff == "3.5" else floor_h + 2.5 * hs
    platter_h = min(platter_h, rim_h - 4.5 * hs)
    rim_w = rng.uniform(3.5, 5.5) * s
    lid_screw_type = _pick_types(rng, ["T8", "T8", "T9", "T7"] if ff == "3.5" else ["T6", "T6", "PH1", "T7"])
    small_type = _pick_types(rng, ["T6", "T7", "T8"] if ff == "3.5" else ["T6", "T6", "T7"])
    n_clamp = int(rng.choice([0, 3, 4, 5, 6, 6, 8]))
    params.update(pivot_mm=pivot, platter_center_mm=pc, n_platters=n_platters, n_clamp_screws=n_clamp,
                  lid_screw_type=lid_screw_type)
    # lid screw positions: corners and a few along the long sides
    inset = rim_w * 0.55 + 1.2 * s
    lid_pts = [(inset + 2 * s, inset), (L - inset - 2 * s, inset), (inset + 2 * s, Wd - inset),
               (L - inset - 2 * s, Wd - inset)]
    for _ in range(int(rng.integers(0, 4))):
        x = float(rng.uniform(0.25, 0.8) * L)
        lid_pts.append((x, inset if rng.random() < 0.5 else Wd - inset))
    if rng.random() < 0.5:
        lid_pts.append((L - inset, Wd / 2 + rng.uniform(-10, 10) * s))

    flipped = stage == "pcb_up"
    if flipped:
        b.flip_x = not b.flip_x  # the drive lies upside down: its left-right swaps

    # --- bay ------------------------------------------------------------------------------
    outer = rect_mm(0, 0, L, Wd, chamfer=rng.uniform(1.0, 4.0) * s)
    cav_circle = circle_mm(pc, rp + rng.uniform(1.0, 2.5) * s)
    act = np.array([[pc[0] + 20 * s, rim_w], [L - rim_w, rim_w], [L - rim_w, Wd - rim_w],
                    [pc[0] + 25 * s, Wd - rim_w]])
    bay = b.part("bay", "component", [outer], rim_h, "cast_aluminium" if not flipped else "machined_aluminium",
                 brush_local=0.0, wear=flipped)
    assert bay is not None
    if not flipped:
        # the rim's top is face-milled (a generator of its own: the seed's layout stays as it was)
        srng = side_rng(rng, 1)
        ppm = canvas.proj.px_per_mm(rim_h * 1e-3)
        if srng.random() < 0.9:
            bay.albedo, bay.gloss, bay.mirror = material_patch(
                srng, "milled_aluminium", *bay.height.shape, px_per_mm=ppm,
                angle_rad=b.angle(float(srng.choice([0.0, math.pi / 2]))), wear_from=srng)
        else:  # the cast top as the part drew it, marked now (not before the milled one replaced it)
            wear(side_rng(rng, 2), bay.albedo, bay.gloss, bay.mirror, name="cast_aluminium", px_per_mm=ppm)
        cav = b.local_mask(bay, [cav_circle], rim_h) | b.local_mask(bay, [act], rim_h)
        rho = b.local_rho(bay, pc, rim_h)
        floor = np.full(rho.shape, floor_h, np.float32)
        floor = np.where((rho > 14 * s) & (rho < rp - 1.0 * s), floor_h - 1.2 * hs, floor)  # motor recess ring
        floor = np.where(rho < 14 * s, floor_h + 1.5 * hs, floor)
        bay.height = np.where(cav & np.isfinite(bay.height), floor * 1e-3, bay.height).astype(np.float32)
        # dark coating on the floor and the inside of the casting
        fl_name = "dark_coating" if rng.random() < 0.75 else "cast_aluminium"
        fl_ppm = canvas.proj.px_per_mm(floor_h * 1e-3)
        # an unmachined casting is duller than the milled rim
        dull = srng.uniform(0.72, 0.9) if fl_name == "cast_aluminium" else 1.0
        fl_alb, fl_g, fl_m = material_patch(rng, fl_name, *bay.height.shape, px_per_mm=fl_ppm, wear_from=srng)
        if dull != 1.0:
            fl_alb *= np.float32(dull)
        drng = side_rng(rng, 3)  # the deposits' own generator: the layout stays as it was
        if fl_name == "dark_coating" and drng.random() < 0.5:  # a glossy black e-coat
            fl_g *= np.float32(drng.uniform(1.4, 2.0))
            fl_m += np.float32(drng.uniform(0.03, 0.1))
        for have, new in ((bay.albedo, fl_alb), (bay.gloss, fl_g), (bay.mirror, fl_m)):
            copy_where(have, new, cav)
        res_amt = drng.uniform(0.4, 1.0) if drng.random() < 0.6 else 0.0
        gas_amt = drng.uniform(0.3, 1.0) if drng.random() < 0.35 else 0.0
        deposits(drng, bay.albedo, cav & np.isfinite(bay.height), px_per_mm=ppm,
                 residue=res_amt, gasket=gas_amt)
        b.scratches(bay, int(rng.integers(10, 60)), strength=0.15,
                    length_px=30 * canvas.proj.px_per_mm(rim_h * 1e-3))
        if stage != "lid_on":
            for p in lid_pts:
                b.host_artefact(bay, p, "empty_hole", rng.uniform(2.2, 3.0) * (s ** 0.5), rim_h)
            for _ in range(int(rng.integers(0, 4))):
                b.host_artefact(bay, (rng.uniform(0.1, 0.9) * L, rng.choice([inset, Wd - inset])),
                                "printed_circle" if rng.random() < 0.5 else "empty_hole",
                                rng.uniform(1.5, 3.5), rim_h)
    else:
        b.scratches(bay, int(rng.integers(10, 40)), strength=0.1, length_px=30 * canvas.proj.px_per_mm(rim_h * 1e-3))
    i_bay = b.add(bay)

    # --- stages ---------------------------------------------------------------------------
    if stage == "lid_on":
        # the lid's screws are other screws than the internals' (ids stay unique across stages)
        b.counts["screw"] = b.counts["artefact"] = 100
        _lid(b, rng, L, Wd, s, hs, rim_h, rim_w, pc, pivot, lid_pts, lid_screw_type, i_bay, params)
    elif flipped:
        _pcb_side(b, rng, L, Wd, s, hs, rim_h, pc, small_type, params)
    elif stage != "empty_bay":
        _internals(b, rng, stage, L, Wd, s, hs, rim_h, rim_w, floor_h, platter_h, pc, rp, pivot, n_clamp,
                   small_type, damaged, params)
    build.params = params
    return build


def _lid(b, rng, L, Wd, s, hs, rim_h, rim_w, pc, pivot, lid_pts, lid_type, i_bay, params) -> None:
    lid_h = rim_h + 0.6 * hs
    mat = "lid_steel" if rng.random() < 0.6 else "brushed_aluminium"
    lid = b.part("lid", "component", [rect_mm(0.4, 0.4, L - 0.4, Wd - 0.4, chamfer=3.0 * s)], lid_h, mat,
                 brush_local=float(rng.choice([0.0, math.pi / 2])))
    assert lid is not None
    # stamped relief: a raised dome over the platter and a pocket over the actuator
    rho = b.local_rho(lid, pc, lid_h)
    act = b.local_mask(lid, [circle_mm(pivot, 20 * s)], lid_h)
    # the four relief levels (mm), indexed by (over the platter) + 2 (over the actuator)
    levels = np.array([0.0, 0.5 * hs, -0.4 * hs, 0.5 * hs - 0.4 * hs]).astype(np.float32)
    relief = levels[(rho < 46.5 * s).view(np.uint8) + 2 * act.view(np.uint8)]
    lid.height += relief * 1e-3  # -inf off the lid stays -inf
    # the label
    lw, lhh = rng.uniform(55, 80) * s, rng.uniform(38, 60) * s
    lx, ly = rng.uniform(8, L - lw - 8) if L - lw - 16 > 0 else 8.0, rng.uniform(6, max(6.5, Wd - lhh - 6))
    label_poly = rect_mm(lx, ly, lx + lw, ly + lhh, chamfer=1.0)
    col = np.asarray([(0.93, 0.93, 0.91), (0.78, 0.79, 0.80), (0.95, 0.92, 0.80), (0.9, 0.9, 0.93)][
        int(rng.integers(0, 4))], np.float32)
    grain = value_noise(rng, *lid.height.shape, cell=20)  # drawn over the patch: the same numbers
    r = b.local_window(lid, [label_poly], lid_h)
    lab = np.zeros(lid.height.shape, bool)
    if r is not None:
        win, m = r
        lab[win] = m
        tint = 1.0 + 0.02 * grain[win]
        copy_where(lid.albedo[win], _tint(tint, col), m)
        lid.gloss[win][m] = 0.12
        lid.mirror[win][m] = 0.0
        hw = lid.height[win]
        hw[m & np.isfinite(hw)] += np.float32(0.1e-3)
    b.text(lid, (lx + 2, ly + 2, lx + lw - 2, ly + lhh * 0.75), lid_h, lines=int(rng.integers(3, 7)),
           barcode=True)
    if rng.random() < 0.7:  # a band of colour / logo block
        r = b.local_window(lid, [rect_mm(lx, ly + lhh * 0.8, lx + lw, ly + lhh)], lid_h)
        bc = np.asarray([(0.1, 0.2, 0.55), (0.1, 0.45, 0.25), (0.7, 0.1, 0.1), (0.1, 0.1, 0.1)][
            int(rng.integers(0, 4))], np.float32)
        if r is not None:
            lid.albedo[r[0]][r[1] & lab[r[0]]] = bc
    b.scratches(lid, int(rng.integers(5, 30)), strength=0.12, length_px=20 * b.c.proj.px_per_mm(lid_h * 1e-3))
    if rng.random() < 0.5:
        b.host_artefact(lid, (rng.uniform(0.1, 0.9) * L, rng.uniform(0.1, 0.9) * Wd), "sticker",
                        rng.uniform(6, 12) * s, lid_h)
    for _ in range(int(rng.integers(0, 3))):
        b.host_artefact(lid, (rng.uniform(0.05, 0.95) * L, rng.uniform(0.05, 0.95) * Wd), "printed_circle",
                        rng.uniform(2, 6), lid_h)
    # one screw position may be empty (the screw already out)
    empty = int(rng.integers(0, len(lid_pts))) if rng.random() < 0.3 else -1
    if empty >= 0:
        b.host_artefact(lid, lid_pts[empty], "empty_hole", 2.6, lid_h)
    i_lid = b.add(lid)
    for k, p in enumerate(lid_pts):
        if k != empty:
            b.screw(i_lid, lid, p, lid_type, h_guess_mm=lid_h)
    b.screw(i_lid, lid, pc, lid_type if rng.random() < 0.7 else "T6", h_guess_mm=lid_h)
    b.screw(i_lid, lid, pivot, lid_type if rng.random() < 0.7 else "T6", h_guess_mm=lid_h)
    del i_bay


def _internals(b, rng, stage, L, Wd, s, hs, rim_h, rim_w, floor_h, platter_h, pc, rp, pivot, n_clamp,
               small_type, damaged, params) -> None:
    platter_in = stage == "lid_off"
    arm_in = stage in ("lid_off", "platter_out")
    hub_h = platter_h + 2.2 * hs
    # spindle hub (motor): under the clamp while the platters are in
    hub = b.part("spindle_hub", "component", [circle_mm(pc, 12.5 * s)], hub_h, "machined_aluminium",
                 center_mm=pc)
    if hub is not None:
        rho = b.local_rho(hub, pc, hub_h)
        if not platter_in:  # the seat ring of the platters shows
            seat = b.part("spindle_hub", "component", [circle_mm(pc, 16.0 * s)], hub_h - 2.0 * hs, "clamp",
                          center_mm=pc)
        else:
            seat = None
        hub.height = np.where(rho < 3.0 * s, hub.height - np.float32(0.8e-3 * hs), hub.height).astype(np.float32)
        if not platter_in:
            k = int(rng.choice([3, 4, 6, 8]))
            for j in range(k):
                t = 2 * math.pi * j / k + rng.uniform(0, 1)
                b.host_artefact(hub, (pc[0] + 8.5 * s * math.cos(t), pc[1] + 8.5 * s * math.sin(t)),
                                "empty_hole", 2.0 * s ** 0.5, hub_h)
        i_hub = b.add(hub)
        if seat is not None:  # same part: merge the seat ring into the hub layer
            b.merge(b.add(seat), i_hub)
    if platter_in:
        plat = b.part("platter", "component", [circle_mm(pc, rp)], platter_h, "platter", holes=[], center_mm=pc)
        if plat is not None:
            if damaged and rng.random() < 0.6:
                b.scratches(plat, int(rng.integers(5, 25)), strength=0.5, length_px=200, mirror_drop=0.9)
                params["damage"] = "scratched_platter"
            b.specks(plat, int(rng.integers(0, 40)), r_px=max(0.7, 0.15 * b.c.proj.px_per_mm(platter_h * 1e-3)))
            smudge = np.clip(value_noise(rng, *plat.height.shape, cell=30 * b.c.proj.px_per_mm(0.0)), -1, 1)
            plat.mirror *= (0.9 + 0.1 * smudge).astype(np.float32)
            b.add(plat)
        # clamp
        cl_h = hub_h + 0.8 * hs
        r_out = rng.uniform(13.0, 16.0) * s
        clamp = b.part("platters_clamp", "component", [circle_mm(pc, r_out)], cl_h, "clamp",
                       holes=[circle_mm(pc, rng.uniform(3.5, 5.5) * s)], center_mm=pc)
        if clamp is not None:
            rho = b.local_rho(clamp, pc, cl_h)
            # machined steps: a raised inner ring and a chamfered outer edge
            prof = np.where(rho < r_out * 0.72, 0.5, 0.0) + np.where(rho > r_out * 0.93, -0.4, 0.0)
            clamp.height = np.where(np.isfinite(clamp.height), clamp.height + prof.astype(np.float32) * 1e-3 * hs,
                                    NEG).astype(np.float32)
            ct = small_type if rng.random() < 0.7 else str(rng.choice(["T6", "T7", "T8", "T9", "PH1", "Allen2.5"]))
            rs = r_out * 0.62
            a0 = rng.uniform(0, 2 * math.pi)
            for j in range(n_clamp):
                if rng.random() < 0.5:
                    t2 = a0 + 2 * math.pi * j / n_clamp + math.pi / n_clamp
                    b.host_artefact(clamp, (pc[0] + rs * math.cos(t2), pc[1] + rs * math.sin(t2)), "empty_hole",
                                    1.6 * s ** 0.5, cl_h)
            i_cl = b.add(clamp)
            if n_clamp == 0:  # one centre screw
                b.screw(i_cl, clamp, pc, "T9" if rng.random() < 0.5 else ct, h_guess_mm=cl_h)
            for j in range(n_clamp):
                t = a0 + 2 * math.pi * j / n_clamp
                b.screw(i_cl, clamp, (pc[0] + rs * math.cos(t), pc[1] + rs * math.sin(t)), ct, h_guess_mm=cl_h,
                        style="wafer" if rng.random() < 0.7 else None)
    # magnet (the voice-coil motor's top plate): a sector around the pivot, away from the platter
    mag_h = rim_h - rng.uniform(2.0, 4.0) * hs
    a_back = 0.0 + rng.normal(0, 0.15)  # points to +x (away from the platter)
    half = rng.uniform(0.8, 1.35)
    r0, r1 = rng.uniform(10, 14) * s, rng.uniform(30, 42) * s
    mag_poly = _sector(pivot, r0, r1, a_back - half, a_back + half)
    if rng.random() < 0.6:  # mounting ears
        ear1 = circle_mm((pivot[0] + r1 * math.cos(a_back - half) * 0.9, pivot[1] + r1 * math.sin(a_back - half) * 0.9),
                         5.5 * s)
        ear2 = circle_mm((pivot[0] + r1 * math.cos(a_back + half) * 0.9, pivot[1] + r1 * math.sin(a_back + half) * 0.9),
                         5.5 * s)
        polys = [mag_poly, ear1, ear2]
    else:
        polys = [mag_poly]
    clip = np.array([[rim_w, rim_w], [L - rim_w, rim_w], [L - rim_w, Wd - rim_w], [rim_w, Wd - rim_w]])
    polys = [np.clip(p, clip.min(0), clip.max(0)) for p in polys]
    if damaged and "damage" not in params:
        d = rng.normal(0, 4.0, 2) * s
        polys = [p + d for p in polys]
        params["damage"] = "moved_magnet"
    mag = b.part("magnet", "component", polys, mag_h, "nickel" if rng.random() < 0.8 else "steel_dark",
                 brush_local=a_back)
    if mag is not None:
        b.scratches(mag, int(rng.integers(3, 20)), strength=0.1, length_px=15 * b.c.proj.px_per_mm(mag_h * 1e-3))
        for _ in range(int(rng.integers(0, 4))):
            t = a_back + rng.uniform(-half, half) * 0.8
            rr = rng.uniform(r0 + 3, r1 - 3)
            b.host_artefact(mag, (pivot[0] + rr * math.cos(t), pivot[1] + rr * math.sin(t)),
                            str(rng.choice(["empty_hole", "printed_circle", "empty_hole"])),
                            rng.uniform(1.8, 3.5) * s ** 0.5, mag_h)
        i_mag = b.add(mag)
        for p in polys[1:]:
            c = p.mean(axis=0)
            b.screw(i_mag, mag, (float(c[0]), float(c[1])), small_type if rng.random() < 0.7 else "T8",
                    h_guess_mm=mag_h)
        if len(polys) == 1:
            t = a_back + half * 0.6
            b.screw(i_mag, mag, (pivot[0] + (r0 + r1) / 2 * math.cos(t), pivot[1] + (r0 + r1) / 2 * math.sin(t)),
                    small_type, h_guess_mm=mag_h)
    # top damper / air filter on the right wall
    td_h = platter_h + 1.0 * hs
    tx0 = L - rim_w - rng.uniform(9, 13) * s
    ty0 = rng.uniform(0.55, 0.62) * Wd
    td = b.part("top_dumper", "component", [rect_mm(tx0, ty0, L - rim_w - 0.5, ty0 + rng.uniform(18, 24) * s,
                                                    chamfer=1.5 * s)], td_h, "black_plastic")
    if td is not None:
        inner = b.local_mask(td, [rect_mm(tx0 + 1.5 * s, ty0 + 1.5 * s, L - rim_w - 2.0 * s,
                                          ty0 + 17 * s, chamfer=1.0 * s)], td_h)
        fcol = np.asarray((0.9, 0.9, 0.88) if rng.random() < 0.7 else (0.5, 0.5, 0.52), np.float32)
        td.albedo[inner] = fcol * (1 + 0.04 * rng.standard_normal((int(inner.sum()), 1))).astype(np.float32)
        td.height[inner] -= np.float32(0.5e-3)
        b.add(td)
    # head contacts: the connector bracket near the bottom wall
    hc_h = floor_h + rng.uniform(3.0, 5.0) * hs
    hx0, hy0 = 90 * s + rng.normal(0, 2) * s, Wd - rim_w - rng.uniform(12, 16) * s
    hx1, hy1 = L - rim_w - rng.uniform(12, 16) * s, Wd - rim_w - 1.0 * s
    hc = b.part("head_contacts", "component", [rect_mm(hx0, hy0, hx1, hy1, chamfer=0.8 * s)], hc_h,
                "polyimide" if rng.random() < 0.6 else "solder_mask_green")
    if hc is not None:
        lab = b.local_mask(hc, [rect_mm(hx0 + 6 * s, hy0 + 1.5 * s, hx1 - 6 * s, hy0 + 6.5 * s)], hc_h)
        hc.albedo[lab] = np.float32([0.92, 0.92, 0.9])
        hc.gloss[lab] = 0.1
        b.text(hc, (hx0 + 6.5 * s, hy0 + 1.8 * s, hx1 - 6.5 * s, hy0 + 6.3 * s), hc_h, lines=1, barcode=True)
        conn = b.local_mask(hc, [rect_mm(hx0 + 3 * s, hy0 - 3.5 * s, hx1 - 3 * s, hy0 + 0.5 * s)], hc_h)
        del conn
        second = rng.random() < 0.6
        if not second:
            b.host_artefact(hc, (hx1 - 3.0 * s, (hy0 + hy1) / 2), "empty_hole", 2.4, hc_h)
        i_hc = b.add(hc)
        ct = "T6" if rng.random() < 0.7 else small_type
        b.screw(i_hc, hc, (hx0 + 3.0 * s, (hy0 + hy1) / 2), ct, h_guess_mm=hc_h)
        if second:
            b.screw(i_hc, hc, (hx1 - 3.0 * s, (hy0 + hy1) / 2), ct, h_guess_mm=hc_h)
        # the connector block on the floor behind it
        cb = b.part("", "other", [rect_mm(hx0 + 2 * s, hy0 - 4.0 * s, hx1 - 2 * s, hy0 + 0.2 * s)], hc_h + 1.0 * hs,
                    "black_plastic")
        b.add(cb)
    # arm: actuator with E-block, arm, suspension, slider; plus its flex cable
    if arm_in:
        arm_h = platter_h + 1.2 * hs
        phi = math.radians(rng.uniform(140, 200))
        arm_len = rng.uniform(52, 60) * s
        tip = (pivot[0] + arm_len * math.cos(phi), pivot[1] + arm_len * math.sin(phi))
        mid = (pivot[0] + arm_len * 0.62 * math.cos(phi), pivot[1] + arm_len * 0.62 * math.sin(phi))
        eblock = circle_mm(pivot, rng.uniform(8.5, 10.5) * s)
        arm_poly = _strip(pivot, mid, 15 * s, 6 * s)
        coil = _strip(pivot, (pivot[0] - 18 * s * math.cos(phi), pivot[1] - 18 * s * math.sin(phi)), 12 * s, 20 * s)
        rw = b.part("rw_head", "component", [eblock, arm_poly, coil], arm_h, "brushed_aluminium",
                    brush_local=phi)
        if rw is not None:
            # the triangular cut-out in the arm and the pivot's raised hub
            cut = _strip((pivot[0] + 14 * s * math.cos(phi), pivot[1] + 14 * s * math.sin(phi)),
                         (pivot[0] + arm_len * 0.52 * math.cos(phi), pivot[1] + arm_len * 0.52 * math.sin(phi)),
                         6 * s, 1.5 * s)
            cm = b.local_mask(rw, [cut], arm_h)
            rw.height[cm] = NEG
            rho = b.local_rho(rw, pivot, arm_h)
            rw.height = np.where(np.isfinite(rw.height) & (rho < 8.5 * s), rw.height + np.float32(2.0e-3 * hs),
                                 rw.height).astype(np.float32)
            cmask = b.local_mask(rw, [coil], arm_h)
            rw.albedo[cmask & (rho > 10 * s)] *= np.float32([1.0, 0.75, 0.45])  # copper coil
            i_rw = b.add(rw)
            # suspension (thin steel) and slider: same part
            sus = b.part("rw_head", "component", [_strip(mid, tip, 5 * s, 1.6 * s)], arm_h - 0.4 * hs, "lid_steel",
                         brush_local=phi)
            if sus is not None:
                b.merge(b.add(sus), i_rw)
            slider = b.part("rw_head", "component", [circle_mm(tip, 1.3 * s, n=6)], arm_h - 0.2 * hs, "gold")
            if slider is not None:
                b.merge(b.add(slider), i_rw)
            if rng.random() < 0.6:
                b.screw(i_rw, rw, pivot, "T8" if rng.random() < 0.6 else small_type, h_guess_mm=arm_h + 2.0 * hs)
            else:
                b.raised_artefact(rw, pivot, "bearing_pivot", arm_h + 2.0 * hs, d_mm=rng.uniform(6, 9) * s)
            # flex cable from the E-block to the bracket
            fpc_h = floor_h + rng.uniform(2.5, 4.0) * hs
            a = (pivot[0] + 6 * s, pivot[1] + 10 * s)
            z = (hx0 + (hx1 - hx0) * rng.uniform(0.3, 0.6), hy0 - 1.0 * s)
            fpc = b.part("fpc", "component", [_strip(a, z, rng.uniform(8, 13) * s, rng.uniform(10, 16) * s)], fpc_h,
                         "polyimide")
            if fpc is not None:
                # the flex ends under the connector block: a slanted end's corner must not lie on the
                # bracket beyond it (a sliver of flex on the head contacts, which no photo shows)
                fpc.height[b.local_mask(fpc, [rect_mm(hx0 - 20 * s, hy0 - 0.5 * s, hx1 + 20 * s, hy1 + 20 * s)],
                                        fpc_h)] = NEG
                # copper traces along the flex
                tr = np.zeros(fpc.height.shape, np.uint8)
                pa, pz = np.array(b.px(a, fpc_h)), np.array(b.px(z, fpc_h))
                d = pz - pa
                nrm = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
                wpx = 9 * s * b.c.proj.px_per_mm(fpc_h * 1e-3)
                for t in np.linspace(-0.4, 0.4, int(rng.integers(8, 20))):
                    p1 = pa + nrm * t * wpx - [fpc.x0, fpc.y0]
                    p2 = pz + nrm * t * wpx * 1.2 - [fpc.x0, fpc.y0]
                    cv2.line(tr, tuple(int(v * 16) for v in p1), tuple(int(v * 16) for v in p2), 255,
                             max(1, int(wpx * 0.02)), cv2.LINE_AA, 4)
                al = (tr.astype(np.float32) / 255.0)[..., None] * 0.35
                fpc.albedo = (fpc.albedo * (1 - al) + al * np.float32([0.85, 0.55, 0.3])).astype(np.float32)
                b.add(fpc)
    # parking ramp / latch near the platter edge (unlabelled plastic)
    if stage in ("lid_off", "platter_out"):
        ang = math.radians(rng.uniform(-30, 30))
        rp_c = (pc[0] + (rp + 2 * s) * math.cos(ang), pc[1] + (rp + 2 * s) * math.sin(ang))
        ramp = b.part("", "other", [_strip((rp_c[0] - 5 * s, rp_c[1]), (rp_c[0] + 4 * s, rp_c[1]), 7 * s, 5 * s)],
                      platter_h + 1.5 * hs, "black_plastic")
        b.add(ramp)
    del small_type


def _pcb_side(b, rng, L, Wd, s, hs, rim_h, pc, small_type, params) -> None:
    """The drive upside down: the casting's bottom with the PCB and its screws."""
    pcb_h = rim_h + rng.uniform(1.2, 2.5) * hs
    mat = str(rng.choice(["solder_mask_green", "solder_mask_blue", "solder_mask_black"], p=[0.6, 0.2, 0.2]))
    x0 = rng.uniform(8, 40) * s
    poly = rect_mm(x0, 3.0 * s, L - 2.5 * s, Wd - 3.0 * s, chamfer=rng.uniform(1, 6) * s)
    motor = circle_mm(pc, rng.uniform(13, 16) * s)
    pcb = b.part("pcb", "component", [poly], pcb_h, mat, holes=[motor] if pc[0] > x0 + 10 else [])
    # the motor's bottom
    mot = b.part("spindle_hub", "component", [circle_mm(pc, 12 * s)], rim_h + 0.5 * hs, "machined_aluminium",
                 center_mm=pc)
    b.add(mot)
    if pcb is None:
        return
    ppm = b.c.proj.px_per_mm(pcb_h * 1e-3)
    h, w = pcb.height.shape
    on = np.isfinite(pcb.height)
    # traces: random Manhattan polylines slightly lighter than the mask, vias as dots
    tr = np.zeros((h, w), np.uint8)
    for _ in range(int(rng.integers(60, 160))):
        p = rng.uniform(0, 1, 2) * [w, h]
        pts = [p.copy()]
        for _k in range(int(rng.integers(2, 6))):
            d = rng.choice([[1, 0], [0, 1], [1, 1], [-1, 1], [-1, 0], [0, -1]]) * rng.uniform(5, 25) * ppm
            p = p + d
            pts.append(p.copy())
        cv2.polylines(tr, [np.int32(np.array(pts) * 16)], False, 255, max(1, int(0.25 * ppm)), cv2.LINE_AA, 4)
        cv2.circle(tr, tuple(int(v * 16) for v in pts[-1]), int(0.4 * ppm * 16), 255, -1, cv2.LINE_AA, 4)
    _brighten_drawn(pcb.albedo, tr, 0.35, 0.03)
    # silkscreen text and outlines
    for _ in range(int(rng.integers(2, 6))):
        bx, by = rng.uniform(x0 + 5, L - 30) if L - 30 > x0 + 5 else x0 + 5, rng.uniform(6, Wd - 14)
        b.text(pcb, (bx, by, bx + rng.uniform(12, 30), by + rng.uniform(1.8, 3.5)), pcb_h, lines=1,
               color=(0.85, 0.86, 0.82))
    # chips (part of the pcb): epoxy blocks with text, gold-ish pins
    for _ in range(int(rng.integers(3, 7))):
        cw, ch = rng.uniform(5, 16) * s, rng.uniform(5, 16) * s
        cx, cy = rng.uniform(x0 + 4, L - cw - 4), rng.uniform(5, Wd - ch - 5)
        pin_poly = rect_mm(cx - 0.9, cy + 0.5, cx + cw + 0.9, cy + ch - 0.5)
        chip_poly = rect_mm(cx, cy, cx + cw, cy + ch, chamfer=0.3)
        r = b.local_window(pcb, [pin_poly, chip_poly], pcb_h)  # the window bounding both
        if r is None:  # off the patch: draw nothing, draw the numbers all the same
            rng.uniform(0.8, 1.6), rng.uniform(0.8, 1.3)
        else:
            win = r[0]
            m = b.local_window(pcb, [chip_poly], pcb_h, within=win)[1] & on[win]
            pins = b.local_window(pcb, [pin_poly], pcb_h, within=win)[1] & on[win] & ~m
            pcb.height[win][m] += np.float32(rng.uniform(0.8, 1.6) * 1e-3)
            pcb.albedo[win][m] = np.float32([0.08, 0.08, 0.09]) * np.float32(rng.uniform(0.8, 1.3))
            pcb.gloss[win][m] = 0.25
            pcb.albedo[win][pins] = np.float32([0.75, 0.74, 0.7])
            pcb.gloss[win][pins] = 0.8
        b.text(pcb, (cx + 0.8, cy + 0.8, cx + cw - 0.8, cy + ch * 0.6), pcb_h + 1.0, lines=2,
               color=(0.55, 0.55, 0.55))
    # passives: tiny beige / black blocks
    n_pass = int(rng.integers(40, 120))
    for _ in range(n_pass):
        px, py = rng.uniform(x0 + 2, L - 4), rng.uniform(4, Wd - 4)
        ww, hh = (1.6, 0.8) if rng.random() < 0.5 else (0.8, 1.6)
        r = b.local_window(pcb, [rect_mm(px, py, px + ww * s, py + hh * s)], pcb_h)
        col = np.float32([0.55, 0.45, 0.3]) if rng.random() < 0.5 else np.float32([0.1, 0.1, 0.1])
        if r is not None:
            win, m = r[0], r[1] & on[r[0]]
            pcb.height[win][m] += np.float32(0.5e-3)
            pcb.albedo[win][m] = col
    # the interface connector at the short edge
    con = rect_mm(L - 2.5 * s - 8 * s, 12 * s, L - 2.5 * s, Wd - 12 * s)
    r = b.local_window(pcb, [con], pcb_h)
    if r is not None:
        win, cm = r[0], r[1] & on[r[0]]
        pcb.height[win][cm] += np.float32(5e-3 * hs)
        pcb.albedo[win][cm] = np.float32([0.06, 0.06, 0.065])
        pcb.gloss[win][cm] = 0.3
    pcb.mirror[:] = np.minimum(pcb.mirror, 0.08)
    # a label on the casting or the board
    if rng.random() < 0.6:
        lx, ly = x0 + rng.uniform(5, 20), rng.uniform(10, 30) * s
        lw_, lh_ = rng.uniform(25, 45) * s, rng.uniform(15, 25) * s
        r = b.local_window(pcb, [rect_mm(lx, ly, lx + lw_, ly + lh_)], pcb_h)
        if r is not None:
            win, lm = r[0], r[1] & on[r[0]]
            pcb.albedo[win][lm] = np.float32([0.93, 0.93, 0.91])
            pcb.gloss[win][lm] = 0.1
        b.text(pcb, (lx + 1, ly + 1, lx + lw_ - 1, ly + lh_ - 1), pcb_h, lines=3, barcode=True)
    # artefacts printed on / cut into the board
    for _ in range(int(rng.integers(1, 5))):
        b.host_artefact(pcb, (rng.uniform(x0 + 5, L - 10), rng.uniform(6, Wd - 6)),
                        str(rng.choice(["printed_circle", "empty_hole", "sticker"])), rng.uniform(2.0, 5.0), pcb_h)
    st = small_type if rng.random() < 0.7 else _pick_types(rng, ["T6", "T8", "PH1"])
    pts = [(x0 + 3.5 * s, 6.5 * s), (x0 + 3.5 * s, Wd - 6.5 * s), (L - 14 * s, 6.5 * s), (L - 14 * s, Wd - 6.5 * s)]
    for _ in range(int(rng.integers(0, 3))):
        pts.append((rng.uniform(x0 + 10, L - 20), rng.choice([6.5 * s, Wd - 6.5 * s])))
    filled = [rng.random() < 0.85 for _ in pts]
    for p, f in zip(pts, filled, strict=True):
        if not f:
            b.host_artefact(pcb, p, "empty_hole", 2.6, pcb_h)
    i_pcb = b.add(pcb)
    for _ in range(int(rng.integers(1, 5))):
        b.raised_artefact(pcb, (rng.uniform(x0 + 6, L - 14), rng.uniform(8, Wd - 8)),
                          str(rng.choice(["capacitor", "transistor", "capacitor"])), pcb_h)
    # pcb screws at the board's corners and edges
    for p, f in zip(pts, filled, strict=True):
        if f:
            b.screw(i_pcb, pcb, p, st, h_guess_mm=pcb_h, style="wafer" if rng.random() < 0.5 else None)
    # rivets / screws on the casting outside the board
    bay = b.c.layers[b.build.layers[0]]
    for _ in range(int(rng.integers(0, 3))):
        b.raised_artefact(bay, (rng.uniform(3, max(3.5, x0 - 3)), rng.uniform(8, Wd - 8)), "rivet", rim_h)
    params["pcb_material"] = mat
