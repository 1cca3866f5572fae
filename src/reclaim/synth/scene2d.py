"""The 2.5D scene model: parts as shapes with height profiles and materials, z-buffered.

A scene is built in the device's own frame (millimetres, x right, y down as the device lies
with rotation 0, origin at the device centre) and drawn straight into the image grid of a
top-down pinhole camera:

* :class:`Projector` maps device millimetres at a height above the table to image pixels
  (device pose: rotation and offset on the table; camera height and focal length). Each
  part's top face is projected at its own height, so top faces have their true size in the
  world; the vertical side walls of parts (a few pixels wide from a top-down camera) are not
  modelled.
* :class:`Layer` is one part: a patch of per-pixel heights (``-inf`` where the part is
  absent), albedo, gloss and mirror-ness, with its class label and kind.
* :class:`Canvas` composites layers by height: a pixel belongs to the part whose surface is
  highest there. The result (height map, owner map, albedo, gloss, mirror) is what every
  output comes from: the RGB image, the depth map (camera height minus height), the instance
  masks (``owner == k``) and the point cloud (the depth map unprojected), so they agree.
* :func:`find_gaps` finds the cavities of the height map (where a morphological closing of the
  surface lies above it), with their exact volume: every pixel contributes the frustum volume
  between the surface it lies under and its floor.

Pixel coordinates follow reclaim's convention (origin at the top-left pixel's corner); OpenCV's
integer coordinates are pixel centres, so rasterisers subtract 0.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

__all__ = [
    "Projector",
    "Layer",
    "Canvas",
    "GapRegion",
    "circle_mm",
    "copy_where",
    "rect_mm",
    "find_gaps",
    "frustum_volume_m3",
]

_SHIFT = 4
_ONE = 1 << _SHIFT
NEG = np.float32(-np.inf)


def circle_mm(center: tuple[float, float], r: float, *, n: int | None = None) -> np.ndarray:
    """A circle as an (n, 2) polygon in millimetres (n from the radius unless given)."""
    n = n or int(np.clip(r * 12, 24, 720))
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.stack([center[0] + r * np.cos(t), center[1] + r * np.sin(t)], axis=1)


def rect_mm(x0: float, y0: float, x1: float, y1: float, *, chamfer: float = 0.0) -> np.ndarray:
    """An axis-aligned rectangle (optionally chamfered corners) as an (n, 2) polygon in mm."""
    if chamfer <= 0:
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], np.float64)
    c = chamfer
    return np.array([[x0 + c, y0], [x1 - c, y0], [x1, y0 + c], [x1, y1 - c], [x1 - c, y1],
                     [x0 + c, y1], [x0, y1 - c], [x0, y0 + c]], np.float64)


@dataclass(frozen=True)
class Projector:
    """Device millimetres -> image pixels for a top-down pinhole camera.

    Attributes:
        fx, fy, cx, cy: intrinsics (pixels); ``(cx, cy)`` in reclaim's corner convention.
        camera_z_m: height of the camera centre above the table (m).
        angle_rad: device rotation in the image (counter-clockwise on screen is negative).
        offset_mm: where the device centre lies on the table, relative to the point straight
            below the camera, in image-aligned millimetres (x right, y down).
        width, height: image size in pixels.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    camera_z_m: float
    angle_rad: float = 0.0
    offset_mm: tuple[float, float] = (0.0, 0.0)
    width: int = 0
    height: int = 0

    def table_mm(self, pts_mm: np.ndarray) -> np.ndarray:
        """Device mm -> image-aligned table mm relative to the point below the camera."""
        p = np.asarray(pts_mm, np.float64).reshape(-1, 2)
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        x = c * p[:, 0] - s * p[:, 1] + self.offset_mm[0]
        y = s * p[:, 0] + c * p[:, 1] + self.offset_mm[1]
        return np.stack([x, y], axis=1)

    def to_px(self, pts_mm: np.ndarray, h_m: float) -> np.ndarray:
        """(N, 2) device mm at height ``h_m`` -> (N, 2) image pixels (x, y)."""
        t = self.table_mm(pts_mm)
        z = self.camera_z_m - h_m
        return np.stack([self.cx + self.fx * t[:, 0] * 1e-3 / z, self.cy + self.fy * t[:, 1] * 1e-3 / z], axis=1)

    def px_per_mm(self, h_m: float = 0.0) -> float:
        """Image scale (pixels per millimetre) of a surface at height ``h_m``."""
        return self.fx * 1e-3 / (self.camera_z_m - h_m)

    def unproject(self, u: np.ndarray, v: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Pixels (corner convention) at optical depth ``z`` (m) -> (N, 3) camera-frame points."""
        u, v, z = (np.asarray(a, np.float64).ravel() for a in (u, v, z))
        return np.stack([(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z], axis=1)

    def camera_matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], np.float64)


@dataclass
class Layer:
    """One part as drawn: a patch of heights and appearance at image position (x0, y0).

    Attributes:
        name: instance id (``"platter_0"``).
        label: class label (``"platter"``, ``"screw"``, ...); ``""`` for unlabelled parts.
        kind: ``"component"``, ``"screw"``, ``"artefact"``, ``"other"`` or ``"table"``.
        x0, y0: image position of the patch's top-left pixel.
        height: (h, w) float32 height above the table (m), ``-inf`` where the part is absent.
        albedo: (h, w, 3) float32 base colour (display space 0..1).
        gloss, mirror: (h, w) float32 specular strength and share of room reflection.
        meta: what the truth needs (screw head type, radius, the part it fastens, ...).
        zkey: (h, w) float32 height the z-buffer compares instead of ``height`` (a screw's
            whole head, recess included, lies above the surface it is sunk into), or None.
    """

    name: str
    label: str
    kind: str
    x0: int
    y0: int
    height: np.ndarray
    albedo: np.ndarray
    gloss: np.ndarray
    mirror: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    zkey: np.ndarray | None = None

    @property
    def key(self) -> np.ndarray:
        """The height the z-buffer compares."""
        return self.height if self.zkey is None else self.zkey

    @property
    def mask(self) -> np.ndarray:
        return self.height > NEG

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape  # type: ignore[return-value]


class Canvas:
    """The z-buffer all parts are drawn into.

    Args:
        proj: the camera and device pose.
        albedo, gloss, mirror: the table's appearance (full image), height 0.

    Attributes:
        height: (H, W) float32 height of the top surface above the table (m).
        zbuf: (H, W) float32 the compared height of the winning layer (its ``key``); the result
            does not depend on the order layers are added in (ties go to the first).
        owner: (H, W) int32 index into :attr:`layers` of the part on top (0 = table).
        albedo, gloss, mirror: appearance of the top surface.
        layers: every layer added, the table first.
    """

    def __init__(self, proj: Projector, albedo: np.ndarray, gloss: np.ndarray, mirror: np.ndarray) -> None:
        H, W = proj.height, proj.width
        self.proj = proj
        self.height = np.zeros((H, W), np.float32)
        self.zbuf = np.zeros((H, W), np.float32)
        self.owner = np.zeros((H, W), np.int32)
        self.albedo = albedo
        self.gloss = gloss
        self.mirror = mirror
        table = Layer("table", "", "table", 0, 0, self.height.copy(), albedo, gloss, mirror)
        self.layers: list[Layer] = [table]
        #: (H, W) bool: the pixels :meth:`perspective_walls` drew as walls (None before it ran)
        self.walls: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape  # type: ignore[return-value]

    # -- rasterising -----------------------------------------------------------------------
    def raster(self, polys_mm: list[np.ndarray], h_m: float, *, holes_mm: list[np.ndarray] = (),
               pad: int = 1) -> tuple[int, int, np.ndarray] | None:
        """Rasterise the union of polygons (device mm, projected at height ``h_m``) minus holes.

        Returns:
            (x0, y0, mask) with mask an (h, w) bool patch at image position (x0, y0), or None
            when the shape misses the image.
        """
        pts = [self.proj.to_px(p, h_m) for p in polys_mm]
        allp = np.concatenate(pts, axis=0)
        H, W = self.shape
        x0 = max(0, int(math.floor(allp[:, 0].min())) - pad)
        y0 = max(0, int(math.floor(allp[:, 1].min())) - pad)
        x1 = min(W, int(math.ceil(allp[:, 0].max())) + pad)
        y1 = min(H, int(math.ceil(allp[:, 1].max())) + pad)
        if x1 <= x0 or y1 <= y0:
            return None
        m = np.zeros((y1 - y0, x1 - x0), np.uint8)
        off = np.array([x0 + 0.5, y0 + 0.5])
        for p in pts:  # one call per polygon: the union (one call fills overlaps even-odd, as holes)
            cv2.fillPoly(m, [np.round((p - off) * _ONE).astype(np.int32)], 1, cv2.LINE_8, _SHIFT)
        if len(holes_mm):
            hp = [np.round((self.proj.to_px(p, h_m) - off) * _ONE).astype(np.int32) for p in holes_mm]
            cv2.fillPoly(m, hp, 0, cv2.LINE_8, _SHIFT)
        if not m.any():
            return None
        return x0, y0, m.astype(bool)

    def grid(self, x0: int, y0: int, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre coordinates (corner convention) of a patch: xx (1, w), yy (h, 1)."""
        xx = (np.arange(x0, x0 + w, dtype=np.float32) + 0.5)[None, :]
        yy = (np.arange(y0, y0 + h, dtype=np.float32) + 0.5)[:, None]
        return xx, yy

    # -- compositing -----------------------------------------------------------------------
    def add(self, layer: Layer) -> int:
        """Composite a layer: it takes the pixels where its surface is the highest.

        Returns:
            Its index in :attr:`layers` (the value of :attr:`owner` on its pixels).
        """
        H, W = self.shape
        h, w = layer.height.shape
        x0, y0 = layer.x0, layer.y0
        # clip the patch to the image
        cx0, cy0 = max(0, -x0), max(0, -y0)
        cx1, cy1 = min(w, W - x0), min(h, H - y0)
        idx = len(self.layers)
        self.layers.append(layer)
        if cx1 <= cx0 or cy1 <= cy0:
            return idx
        sl = (slice(y0 + cy0, y0 + cy1), slice(x0 + cx0, x0 + cx1))
        ps = (slice(cy0, cy1), slice(cx0, cx1))
        win = layer.key[ps] > self.zbuf[sl]
        copy_where(self.zbuf[sl], layer.key[ps], win)
        copy_where(self.height[sl], layer.height[ps], win)
        np.copyto(self.owner[sl], np.int32(idx), where=win)
        copy_where(self.albedo[sl], layer.albedo[ps], win)
        copy_where(self.gloss[sl], layer.gloss[ps], win)
        copy_where(self.mirror[sl], layer.mirror[ps], win)
        return idx

    def visible_mask(self, index: int) -> np.ndarray:
        """(H, W) bool: where layer ``index`` is the top surface."""
        return self.owner == index

    def depth(self) -> np.ndarray:
        """(H, W) float32 optical depth (m) of the top surface: camera height minus height."""
        return (np.float32(self.proj.camera_z_m) - self.height).astype(np.float32)

    def perspective_walls(self, *, shade: float = 0.7) -> np.ndarray:
        """Draw the vertical side walls the camera sees; returns the (H, W) bool wall pixels.

        Top faces are drawn at their own height, so between a high part and a lower surface
        nearer the image centre (a casting's inner wall beyond the floor, the near side of a
        platter stack) the canvas shows the lower surface where the camera sees the wall:
        floor that lies under the high part. A pixel ``p`` sees, along its ray, the first
        surface it meets; a column of depth ``D`` drawn at ``q = c + m (p - c)`` (``m >= 1``,
        outwards from the principal point ``c``) stands in the way at depth ``m D(q)``, so the
        depth seen is ``min over m >= 1 of m D(c + m (p - c))``. The minimum over ``m`` in
        steps of one pixel at the image corner is taken by doubling (``log2`` of the steps
        warps): ``F_{k+1}(p) = min(F_k(p), s_k F_k(c + s_k (p - c)))`` with ``s_k`` the
        ``2^k``-th step. Where the wall wins, the pixel takes the wall's depth (measured again from
        the pixel it came from), the part the wall belongs to and the colour of that part's top a
        few pixels in from its edge, darkened by ``shade`` and without gloss or mirror (a wall
        seen at a grazing angle). The walls' world points (the depth
        unprojected) lie on the vertical wall, so the cloud, the masks and the image agree.
        """
        H, W = self.shape
        hc = np.float32(self.proj.camera_z_m)
        top = float(self.height.max())
        if top <= 0.0:
            self.walls = np.zeros((H, W), bool)
            return self.walls
        cx, cy = self.proj.cx - 0.5, self.proj.cy - 0.5  # OpenCV's pixel-centre coordinates
        r_max = max(math.hypot(x - cx, y - cy) for x in (0.0, W - 1.0) for y in (0.0, H - 1.0))
        step = 1.0 + 1.0 / max(r_max, 1.0)
        m_max = 1.0 + (top - float(self.height.min())) / max(float(hc) - top, 1e-3)
        levels = max(0, math.ceil(math.log2(math.log(m_max) / math.log(step) + 1.0)))
        depth = hc - self.height
        # per pixel: the depth seen so far (fd) and the flat index of the pixel it came from (fi;
        # exact in float32 below 2^24 pixels, 4608 x 3288 included; float64 above)
        fd = depth.copy()
        fi = np.arange(H * W, dtype=np.float32 if H * W < 2 ** 24 else np.float64).reshape(H, W)

        def take(far_d: np.ndarray, far_i: np.ndarray) -> None:
            win = far_d < fd
            copy_where(fd, far_d, win)
            copy_where(fi, far_i, win)

        # first the pixel one step outwards along each ray: the doubling's smallest scales move the
        # pixels near the centre by under half a pixel, so a wall one pixel wide is found here
        xs = np.arange(W, dtype=np.float32)[None, :] - np.float32(cx)
        ys = np.arange(H, dtype=np.float32)[:, None] - np.float32(cy)
        one = np.float32(1.0) + np.float32(1.0) / np.maximum(np.sqrt(xs * xs + ys * ys), np.float32(1.0))
        mx, my = xs * one + np.float32(cx), ys * one + np.float32(cy)
        mx, my = np.broadcast_to(mx, (H, W)).copy(), np.broadcast_to(my, (H, W)).copy()
        far = cv2.remap(fd, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=float(hc))
        far *= one
        take(far, cv2.remap(fi, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=-1.0))
        del xs, ys, one, mx, my, far
        for k in range(levels):
            sc = step ** (2 ** k)
            a = np.float32([[sc, 0.0, (1.0 - sc) * cx], [0.0, sc, (1.0 - sc) * cy]])
            flags = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
            far = cv2.warpAffine(fd, a, (W, H), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=float(hc))
            far *= np.float32(sc)
            take(far, cv2.warpAffine(fi, a, (W, H), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=-1.0))
        wall = fd < depth - np.float32(1e-5)
        yy, xx = np.nonzero(wall)
        # beyond the image (index -1) lies the table at depth hc, scaled by >= 1: it never wins
        src = fi[yy, xx].astype(np.intp)
        sy, sx = np.divmod(src, W)
        # the depth seen at the wall, again from the pixel it came from: the warps' scales are those of
        # the pixels they meant to sample, the nearest pixel lies a little off them (near the centre by
        # a large share of its radius), so the scale is that pixel's distance along the ray over the
        # ray pixel's own
        px, py = xx - cx, yy - cy
        along = ((sx - cx) * px + (sy - cy) * py) / np.maximum(px * px + py * py, 1.0)
        seen = (np.maximum(along, 1.0) * depth.ravel()[src]).astype(np.float32)
        keep = seen < depth[yy, xx] - np.float32(1e-5)
        wall[yy[~keep], xx[~keep]] = False
        yy, xx, sy, sx, seen = yy[keep], xx[keep], sy[keep], sx[keep], seen[keep]
        self.walls = wall
        if not len(yy):
            return wall
        # the wall's colour: the top's a few pixels in from its edge (the edge pixel itself may
        # be the lower surface's, a warp's rounding away), blurred
        rr = np.maximum(np.hypot(sx - cx, sy - cy), 1.0)
        ax = np.clip(np.rint(sx + 3.0 * (sx - cx) / rr), 0, W - 1).astype(np.intp)
        ay = np.clip(np.rint(sy + 3.0 * (sy - cy) / rr), 0, H - 1).astype(np.intp)
        ax0, ay0 = int(ax.min()), int(ay.min())
        src_alb = cv2.GaussianBlur(self.albedo[ay0:int(ay.max()) + 1, ax0:int(ax.max()) + 1], (0, 0), 1.5)
        self.height[yy, xx] = hc - seen
        self.zbuf[yy, xx] = np.maximum(self.zbuf[yy, xx], self.height[yy, xx])
        self.owner[yy, xx] = self.owner[sy, sx]
        self.albedo[yy, xx] = src_alb[ay - ay0, ax - ax0] * np.float32(shade)
        self.gloss[yy, xx] = 0.0
        self.mirror[yy, xx] = 0.0
        return wall


def copy_where(dst: np.ndarray, src: np.ndarray, win: np.ndarray) -> None:
    """``np.copyto(dst, src, where=win)`` (win (h, w) bool, dst (h, w) or (h, w, c)).

    OpenCV's masked copy writes into the canvas view in place with the same values, several
    times faster for the (h, w, 3) albedo; numpy does what OpenCV cannot (another dtype).
    """
    if src.dtype == dst.dtype and src.shape == dst.shape and dst.dtype in (np.float32, np.uint8):
        out = cv2.copyTo(src, win.view(np.uint8), dst)
        if np.may_share_memory(out, dst):
            return
    np.copyto(dst, src, where=win if dst.ndim == win.ndim else win[..., None])


# ------------------------------------------------------------------------------------------
# gaps
# ------------------------------------------------------------------------------------------


def frustum_volume_m3(z_top: np.ndarray, z_bottom: np.ndarray, fx: float, fy: float) -> np.ndarray:
    """Volume (m^3) of each pixel's viewing frustum between optical depths z_top and z_bottom.

    A pixel sees a square of side z/f at depth z, so its frustum between the two depths holds
    (z_bottom^3 - z_top^3) / (3 fx fy).
    """
    zt = np.asarray(z_top, np.float64)
    zb = np.asarray(z_bottom, np.float64)
    return (zb ** 3 - zt ** 3) / (3.0 * fx * fy)


@dataclass
class GapRegion:
    """A cavity found in the height map.

    Attributes:
        mask_box: (x0, y0, x1, y1) image box of :attr:`mask`.
        mask: bool patch of the cavity's pixels inside ``mask_box``.
        surface_m: (h, w) float32 surface height over the patch (m above the table).
        volume_m3: exact volume between the surface and the floor.
        max_depth_m: deepest point below the surface.
    """

    mask_box: tuple[int, int, int, int]
    mask: np.ndarray
    surface_m: np.ndarray
    volume_m3: float
    max_depth_m: float


def find_gaps(height: np.ndarray, proj: Projector, *, closing_mm: float = 8.0, min_depth_mm: float = 2.0,
              min_volume_cm3: float = 0.3, max_volume_cm3: float = 50.0, grid_mm: float = 0.5,
              min_area_mm2: float | None = None) -> list[GapRegion]:
    """The cavities of a height map: narrow enough that the surface closes over them.

    The surface over a cavity is the morphological closing of the height map with a disc of
    radius ``closing_mm`` (computed on a ``grid_mm`` grid); pixels more than ``min_depth_mm``
    below it form the cavities. Each cavity's volume is the sum over its pixels of the frustum
    volume between the surface and the floor (:func:`frustum_volume_m3`), at full resolution.

    The disc cannot reach into the inside corners of a floor wider than itself: a right-angled
    corner keeps (1 - pi/4) R^2 of floor under the closed surface (13.7 mm2 at R = 8 mm), a sliver
    as deep as the walls around it, which is not a cavity but the corner of an open floor (a bay's
    empty corner 22 mm deep holds 0.3 cm3 of it). Regions whose footprint (the pixels
    ``min_depth_mm`` deep) covers less than ``min_area_mm2`` (None: twice that corner's area) are
    dropped.

    Args:
        height: (H, W) float32 height above the table (m).
        proj: the camera (intrinsics and height).
        closing_mm: radius of the closing disc: cavities up to about twice as wide are found.
        min_depth_mm: shallower dips are not cavities.
        min_volume_cm3: smallest cavity kept (cm3).
        max_volume_cm3: largest cavity kept (cm3).
        grid_mm: grid spacing of the closing.
        min_area_mm2: smallest footprint kept (mm2); None: 2 (1 - pi/4) closing_mm^2.

    Returns:
        The cavities, largest first.
    """
    H, W = height.shape
    min_area = 2.0 * (1.0 - math.pi / 4.0) * closing_mm ** 2 if min_area_mm2 is None else float(min_area_mm2)
    ppm = proj.px_per_mm(float(np.median(height)))
    f = max(1, int(round(grid_mm * ppm)))
    lw, lh = max(1, W // f), max(1, H // f)
    hl = cv2.resize(height[: lh * f, : lw * f], (lw, lh), interpolation=cv2.INTER_AREA) if f > 1 else height
    r = max(1, int(round(closing_mm * ppm / f)))
    se = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    # beyond the image nothing is known: pad with the lowest level so no cavity closes there
    padded = cv2.copyMakeBorder(hl, r, r, r, r, cv2.BORDER_CONSTANT, value=float(hl.min()))
    closed = cv2.morphologyEx(padded, cv2.MORPH_CLOSE, se)[r:-r, r:-r]
    low = (closed - hl) > np.float32(min_depth_mm * 1e-3 * 0.5)
    n, lab = cv2.connectedComponents(low.astype(np.uint8), connectivity=8)
    out: list[GapRegion] = []
    if n <= 1:
        return out
    closed_full = cv2.resize(closed, (lw * f, lh * f), interpolation=cv2.INTER_LINEAR) if f > 1 else closed
    if closed_full.shape != (H, W):
        closed_full = cv2.copyMakeBorder(closed_full, 0, H - closed_full.shape[0], 0, W - closed_full.shape[1],
                                         cv2.BORDER_REPLICATE)
    zc = proj.camera_z_m
    for k in range(1, n):
        ys, xs = np.nonzero(lab == k)
        x0, x1 = max(0, (xs.min() - 1) * f), min(W, (xs.max() + 2) * f)
        y0, y1 = max(0, (ys.min() - 1) * f), min(H, (ys.max() + 2) * f)
        region_low = (lab[max(0, ys.min() - 1): ys.max() + 2, max(0, xs.min() - 1): xs.max() + 2] == k)
        region_low = cv2.dilate(region_low.astype(np.uint8), np.ones((3, 3), np.uint8))
        region = cv2.resize(region_low, (region_low.shape[1] * f, region_low.shape[0] * f),
                            interpolation=cv2.INTER_NEAREST)[: y1 - y0, : x1 - x0].astype(bool)
        surf = closed_full[y0:y1, x0:x1]
        hp = height[y0:y1, x0:x1]
        if region.shape != hp.shape:
            full = np.zeros(hp.shape, bool)
            full[: region.shape[0], : region.shape[1]] = region[: hp.shape[0], : hp.shape[1]]
            region = full
        d = surf - hp
        m = region & (d > np.float32(min_depth_mm * 1e-3))
        if not m.any():
            continue
        if float(m.sum()) / proj.px_per_mm(float(np.median(hp[m]))) ** 2 < min_area:
            continue  # the corner of an open floor that the disc does not reach
        # the cavity is the connected dip around the deep part: include its shallow rim pixels
        m = region & (d > 1e-6)
        vol = float(frustum_volume_m3(zc - surf[m], zc - hp[m], proj.fx, proj.fy).sum())
        if not (min_volume_cm3 <= vol * 1e6 <= max_volume_cm3):
            continue
        out.append(GapRegion((x0, y0, x0 + m.shape[1], y0 + m.shape[0]), m, surf, vol, float(d[m].max())))
    out.sort(key=lambda g: -g.volume_m3)
    return out
