"""Synthetic drive-like point clouds with exact gap truth, for the gap block.

This module is self-contained (NumPy and SciPy only) and separate from the image renderer of
:mod:`reclaim.synth`: it builds a 2.5-D height field of a device standing on a table and samples
it with a stereo-like depth sensor, returning the cloud, a per-point gap label (the annotation
format of the point-cloud annotation tool the thesis used: ``label`` = 0 for "no gap", ``k`` for
gap ``k``) and, per gap, its exact volume and centre.

Geometry (the *table frame*: metres, x and y on the table, z up from the table top):

* The device body (a 3.5" drive: 147 x 101.6 mm) stands on the table, rotated by a few
  degrees and shifted; its top surface is ``surface_height_m`` (26 mm) above the table.
* Gaps are pockets cut into the surface with vertical walls: rectangular pockets, annular wells
  around a spindle hub, narrow slots between a magnet block and the surface, irregular
  star-shaped gaps with an uneven floor. Components (chips, connectors, the magnet, the hub)
  stand above the surface.
* Variants: ``"open"`` (gaps), ``"closed"`` (the lid is on: flat, with screw heads, a label and
  a 0.5 mm recessed panel; no gaps), ``"emptied"`` (the bay is emptied: one pocket of far more
  than 50 cm^3 that the volume filter has to drop), ``"backside"`` (the drive upside down: a
  PCB with chips and connectors on a flat plate; no gaps).

Sensor: a pinhole camera ``distance_m`` (0.35 m) above the device surface looking straight
down, ``width x height`` pixels (640 x 480) with focal length ``fx`` px; each pixel ray is cast
onto the height field (so walls occlude the floor next to them as they would for a real
camera); a second camera ``baseline_m`` to the side must also see the point (stereo occlusion,
dropped otherwise). Then depth noise along the ray (0.3 mm), random dropouts (3 %), outliers
(0.5 %: depth off by 3 to 30 mm) and a reflective patch with holes and tripled noise.

Output frame: ``frame="sensor"`` (default) gives points in the camera's optical frame
(OpenCV: x right, y down, z forward), so depth is ``+z`` and the gap block's default
``depth_axis="z"`` applies; ``frame="table"`` gives the table frame, depth axis ``"-z"``.

Truth volume: the volume between the surface plane and the rendered floor over the gap's
opening, integrated on the 0.1 mm raster the sensor samples (the exact rendered shape; it
agrees with the analytic volume of pockets, wells and slots to the raster's resolution, see
``GapTruth.analytic_volume_cm3``), clipped to what lies inside the camera's field of view.

    >>> sc = make_drive_cloud(3, width=160, height=120, fx=250.0)
    >>> sc.points.shape[1], sc.labels.shape == (len(sc.points),), len(sc.gaps) >= 3
    (3, True, True)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..errors import InputError

__all__ = [
    "GapTruth",
    "SyntheticCloud",
    "make_drive_cloud",
    "VARIANTS",
    "DRIVE_LENGTH_M",
    "DRIVE_WIDTH_M",
]

VARIANTS = ("open", "closed", "emptied", "backside")
DRIVE_LENGTH_M = 0.147
DRIVE_WIDTH_M = 0.1016
_RASTER_M = 1e-4  # height-field raster (0.1 mm)
_MM = 1e-3


@dataclass(frozen=True)
class GapTruth:
    """The truth about one synthetic gap.

    Attributes:
        label: the per-point label of its points (1, 2, ...).
        kind: ``"pocket"``, ``"well"``, ``"slot"``, ``"irregular"`` or ``"bay"``.
        volume_cm3: volume below the surface plane over the opening, from the rendered raster.
        analytic_volume_cm3: the shape's closed-form volume (None for irregular gaps).
        center_xyz: midpoint of the gap solid's bounding box (m, in the cloud's frame).
        depth_m: deepest point of the floor below the surface (m).
        opening_area_m2: area of the opening at the surface (m^2).
        n_points: number of cloud points labelled with ``label``.
    """

    label: int
    kind: str
    volume_cm3: float
    analytic_volume_cm3: float | None
    center_xyz: np.ndarray
    depth_m: float
    opening_area_m2: float
    n_points: int

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "kind": self.kind, "volume_cm3": self.volume_cm3,
                "analytic_volume_cm3": self.analytic_volume_cm3,
                "center_xyz": np.asarray(self.center_xyz).tolist(), "depth_m": self.depth_m,
                "opening_area_m2": self.opening_area_m2, "n_points": self.n_points}


@dataclass(frozen=True, eq=False)
class SyntheticCloud:
    """A synthetic cloud with its truth.

    Attributes:
        points: (N, 3) float64 points in metres, in ``frame``.
        labels: (N,) int32 gap label per point (0 = not a gap).
        gaps: the truth per gap (label order).
        variant: one of :data:`VARIANTS`.
        seed: the seed it was made from (None when a Generator was passed).
        frame: ``"sensor"`` (optical, z forward) or ``"table"`` (z up from the table).
        depth_axis: the gap block's ``depth_axis`` for this frame (``"z"`` or ``"-z"``).
        surface_level_m: coordinate of the device surface along the depth axis's coordinate
            (sensor frame: its z, the distance; table frame: its height).
        table_level_m: the same for the table top.
        pixel: (N,) int64 flat pixel index ``row * width + col`` of each point.
        image_shape: (height, width) of the sensor.
        K: (3, 3) camera matrix of the sensor.
        sensor_to_table: (4, 4) rigid transform mapping sensor-frame points into the table frame.
    """

    points: np.ndarray
    labels: np.ndarray
    gaps: tuple[GapTruth, ...]
    variant: str
    seed: int | None
    frame: str
    depth_axis: str
    surface_level_m: float
    table_level_m: float
    pixel: np.ndarray
    image_shape: tuple[int, int]
    K: np.ndarray
    sensor_to_table: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.points)

    def to_observation(self):
        """The cloud as an :class:`reclaim.scene.Observation` with a ``label`` field."""
        from ..scene import Observation

        return Observation(cloud=self.points, cloud_fields={"label": self.labels},
                           source={"synthetic": f"drive/{self.variant}/seed={self.seed}"},
                           meta={"format": "synthetic", "frame": self.frame,
                                 "depth_axis": self.depth_axis, "n_invalid": 0})

    def truth_dict(self) -> dict[str, Any]:
        """JSON-friendly truth (no points)."""
        return {"variant": self.variant, "seed": self.seed, "frame": self.frame,
                "depth_axis": self.depth_axis, "surface_level_m": self.surface_level_m,
                "table_level_m": self.table_level_m, "n_points": len(self.points),
                "gaps": [g.to_dict() for g in self.gaps]}

    def write_pcd(self, path: str | os.PathLike[str]) -> Path:
        """Write the annotated cloud as PCD with fields ``x y z label``.

        Uses :func:`reclaim.io.clouds.write_pcd` (temp file + rename).
        """
        from ..io.clouds import write_pcd

        out = Path(path)
        write_pcd(out, self.points, {"label": self.labels.astype(np.int32)})
        return out


# ------------------------------------------------------------------------------------------
# height field
# ------------------------------------------------------------------------------------------


class _Raster:
    """Height (m above the table) and gap label on a 0.1 mm grid over the device."""

    def __init__(self, x0: float, y0: float, nx: int, ny: int, cell: float):
        self.x0, self.y0, self.nx, self.ny, self.cell = x0, y0, nx, ny, cell
        self.h = np.zeros((ny, nx), dtype=np.float32)
        self.label = np.zeros((ny, nx), dtype=np.int16)

    def index(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ix = np.floor((x - self.x0) / self.cell).astype(np.int64)
        iy = np.floor((y - self.y0) / self.cell).astype(np.int64)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return np.where(inside, ix, 0), np.where(inside, iy, 0), inside

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        ix, iy, inside = self.index(x, y)
        return np.where(inside, self.h[iy, ix], np.float32(0.0))

    def top_map(self, reach: float, block: int = 20) -> tuple[np.ndarray, float]:
        """Coarse map of the highest field within ``reach`` (m) of each block (m above table)."""
        from scipy.ndimage import maximum_filter

        ny, nx = (self.ny + block - 1) // block, (self.nx + block - 1) // block
        pad = np.zeros((ny * block, nx * block), dtype=np.float32)
        pad[: self.ny, : self.nx] = self.h
        coarse = pad.reshape(ny, block, nx, block).max(axis=(1, 3))
        size = 2 * int(math.ceil(reach / (block * self.cell))) + 1
        return maximum_filter(coarse, size=size, mode="constant", cval=0.0), block * self.cell

    def top_at(self, top: tuple[np.ndarray, float], x: np.ndarray, y: np.ndarray) -> np.ndarray:
        grid, bc = top
        ix = np.floor((x - self.x0) / bc).astype(np.int64)
        iy = np.floor((y - self.y0) / bc).astype(np.int64)
        inside = (ix >= 0) & (ix < grid.shape[1]) & (iy >= 0) & (iy < grid.shape[0])
        return np.where(inside, grid[np.where(inside, iy, 0), np.where(inside, ix, 0)], 0.0)

    def labels_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        ix, iy, inside = self.index(x, y)
        return np.where(inside, self.label[iy, ix], 0).astype(np.int32)


@dataclass
class _Shape:
    """One gap or component in device-local coordinates (metres)."""

    kind: str
    cx: float
    cy: float
    radius: float  # bounding radius for placement
    params: dict[str, Any]


def _rot(u: np.ndarray, v: np.ndarray, ang: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(ang), math.sin(ang)
    return c * u + s * v, -s * u + c * v


def _place(rng: np.random.Generator, placed: list[_Shape], radius: float, *, clearance: float,
           edge: float, half: tuple[float, float], tries: int = 300) -> tuple[float, float] | None:
    hx, hy = half[0] - radius - edge, half[1] - radius - edge
    if hx <= 0 or hy <= 0:
        return None
    for _ in range(tries):
        cx, cy = rng.uniform(-hx, hx), rng.uniform(-hy, hy)
        if all(math.hypot(cx - p.cx, cy - p.cy) > radius + p.radius + clearance for p in placed):
            return cx, cy
    return None


def _smooth_waves(rng: np.random.Generator, n: int, scale: float):
    """A smooth random function of (u, v) with values in [0, 1]: a few plane waves."""
    k = rng.uniform(0.5, 1.5, n) * 2 * math.pi / scale
    th = rng.uniform(0, 2 * math.pi, n)
    ph = rng.uniform(0, 2 * math.pi, n)

    def f(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        acc = np.zeros(np.broadcast(u, v).shape)
        for i in range(n):
            acc += np.cos(k[i] * (np.cos(th[i]) * u + np.sin(th[i]) * v) + ph[i])
        return 0.5 + 0.5 * acc / n

    return f


def _gap_shapes(rng: np.random.Generator, variant: str) -> tuple[list[_Shape], list[_Shape]]:
    """Gaps and components of one variant, placed in device-local coordinates."""
    half = (DRIVE_LENGTH_M / 2, DRIVE_WIDTH_M / 2)
    gaps: list[_Shape] = []
    comps: list[_Shape] = []
    if variant == "open":
        kinds = ["well", "slot"] + [str(k) for k in rng.choice(["pocket", "irregular", "pocket", "slot"],
                                                   size=int(rng.integers(1, 4)))]
        for kind in kinds:
            ang = rng.uniform(0, math.pi)
            if kind == "pocket":
                w, ln, d = rng.uniform(8, 22) * _MM, rng.uniform(10, 30) * _MM, rng.uniform(3, 10) * _MM
                p = {"w": w, "l": ln, "d": d, "ang": ang}
                r = 0.5 * math.hypot(w, ln)
            elif kind == "well":
                big = rng.uniform(9, 15) * _MM
                small = rng.uniform(3.5 * _MM, 0.5 * big)
                p = {"R": big, "r": small, "d": rng.uniform(3, 7) * _MM,
                     "hub": rng.uniform(0, 2.5) * _MM}
                r = big
            elif kind == "slot":
                w, ln, d = rng.uniform(4, 7) * _MM, rng.uniform(18, 36) * _MM, rng.uniform(4, 8) * _MM
                mw, mh = rng.uniform(8, 14) * _MM, rng.uniform(2, 6) * _MM
                p = {"w": w, "l": ln, "d": d, "ang": ang, "mw": mw, "mh": mh,
                     "ml": ln + rng.uniform(0, 6) * _MM, "side": float(rng.choice([-1.0, 1.0]))}
                r = 0.5 * math.hypot(ln + 6 * _MM, 2 * (w / 2 + mw))
            else:  # irregular
                rb = rng.uniform(7, 12) * _MM
                p = {"rb": rb, "d": rng.uniform(3, 9) * _MM, "amp": rng.uniform(0, 0.12, 4),
                     "pha": rng.uniform(0, 2 * math.pi, 4), "floor": _smooth_waves(rng, 3, 2.5 * rb)}
                r = rb * 1.5
            at = _place(rng, gaps, r, clearance=9 * _MM, edge=7 * _MM, half=half)
            if at is not None:
                gaps.append(_Shape(kind, at[0], at[1], r, p))
        for _ in range(int(rng.integers(2, 5))):
            w, ln = rng.uniform(4, 15) * _MM, rng.uniform(6, 25) * _MM
            r = 0.5 * math.hypot(w, ln)
            at = _place(rng, gaps + comps, r, clearance=3 * _MM, edge=3 * _MM, half=half)
            if at is not None:
                comps.append(_Shape("box", at[0], at[1], r, {"w": w, "l": ln, "ang": rng.uniform(0, math.pi),
                                                             "h": rng.uniform(0.8, 6) * _MM}))
    elif variant == "emptied":
        wall = rng.uniform(6, 8) * _MM
        gaps.append(_Shape("bay", 0.0, 0.0, 0.0, {"w": DRIVE_WIDTH_M - 2 * wall, "l": DRIVE_LENGTH_M - 2 * wall,
                                                  "d": rng.uniform(15, 19) * _MM, "ang": 0.0}))
        comps.append(_Shape("disk", rng.uniform(-0.02, 0.02), rng.uniform(-0.01, 0.01), 0.0,
                            {"r": rng.uniform(10, 13) * _MM, "h": -rng.uniform(4, 8) * _MM, "in_bay": True}))
    elif variant == "closed":
        comps.append(_Shape("box", 0.0, 0.0, 0.0, {"w": DRIVE_WIDTH_M - 16 * _MM, "l": DRIVE_LENGTH_M - 40 * _MM,
                                                   "ang": 0.0, "h": -0.5 * _MM}))  # recessed panel
        for sx in (-1, 1):
            for sy in (-1, 1):
                comps.append(_Shape("screw", sx * (DRIVE_LENGTH_M / 2 - 6 * _MM),
                                    sy * (DRIVE_WIDTH_M / 2 - 5 * _MM), 0.0,
                                    {"r": 2.6 * _MM, "h": 0.8 * _MM, "recess": 1.1 * _MM, "depth": 1.2 * _MM}))
        comps.append(_Shape("box", rng.uniform(-0.02, 0.02), rng.uniform(-0.01, 0.01), 0.0,
                            {"w": 40 * _MM, "l": 60 * _MM, "ang": 0.0, "h": -0.4 * _MM}))  # label in recess
    elif variant == "backside":
        comps.append(_Shape("box", 0.0, 0.0, 0.0, {"w": 70 * _MM, "l": 95 * _MM, "ang": 0.0, "h": 1.6 * _MM}))
        for _ in range(int(rng.integers(4, 9))):
            w, ln = rng.uniform(4, 14) * _MM, rng.uniform(4, 16) * _MM
            comps.append(_Shape("box", rng.uniform(-0.04, 0.04), rng.uniform(-0.028, 0.028), 0.0,
                                {"w": w, "l": ln, "ang": 0.0, "h": 1.6 * _MM + rng.uniform(0.8, 3.0) * _MM}))
        comps.append(_Shape("box", -DRIVE_LENGTH_M / 2 + 8 * _MM, 0.0, 0.0,
                            {"w": 50 * _MM, "l": 10 * _MM, "ang": 0.0, "h": 6 * _MM}))  # connector
        for sx in (-1, 1):
            for sy in (-1, 1):
                comps.append(_Shape("screw", sx * 50 * _MM, sy * 38 * _MM, 0.0,
                                    {"r": 2.6 * _MM, "h": 0.8 * _MM, "recess": 1.1 * _MM, "depth": 1.2 * _MM}))
    else:
        raise InputError(f"make_drive_cloud: variant must be one of {VARIANTS}, found {variant!r}")
    return gaps, comps


def _rect(u, v, s: _Shape):
    a, b = _rot(u - s.cx, v - s.cy, s.params["ang"])
    return (np.abs(a) <= s.params["l"] / 2) & (np.abs(b) <= s.params["w"] / 2)


def _bound(s: _Shape) -> float:
    p = s.params
    if "l" in p:
        r = 0.5 * math.hypot(p["l"], p["w"])
        if s.kind == "slot":
            r = 0.5 * math.hypot(p["ml"], 2 * (p["w"] / 2 + p["mw"]))
        return r
    return max(s.radius, p.get("r", 0.0), p.get("R", 0.0), 1.5 * p.get("rb", 0.0)) + 1e-4


def _render(raster: _Raster, u: np.ndarray, v: np.ndarray, inside: np.ndarray, surface: float,
            gaps: list[_Shape], comps: list[_Shape], ang: float, off: np.ndarray) -> list[dict[str, Any]]:
    """Fill the raster (device-local coordinates u, v per cell); returns per-gap info.

    Each shape is evaluated only in the raster window around it.
    """
    H = raster.h
    H[inside] = surface
    c, sn = math.cos(ang), math.sin(ang)

    def window(s: _Shape) -> tuple[slice, slice]:
        r = _bound(s) + 2 * raster.cell
        tx = off[0] + c * s.cx - sn * s.cy
        ty = off[1] + sn * s.cx + c * s.cy
        i0 = max(int((tx - r - raster.x0) / raster.cell), 0)
        i1 = min(int((tx + r - raster.x0) / raster.cell) + 1, raster.nx)
        j0 = max(int((ty - r - raster.y0) / raster.cell), 0)
        j1 = min(int((ty + r - raster.y0) / raster.cell) + 1, raster.ny)
        return slice(j0, j1), slice(i0, i1)

    infos = []
    for k, s in enumerate(gaps, start=1):
        p = s.params
        w = window(s)
        uu, vv, hh, ll, ins = u[w], v[w], H[w], raster.label[w], inside[w]
        du, dv = uu - s.cx, vv - s.cy
        analytic = None
        if s.kind in ("pocket", "bay", "slot"):
            mask = _rect(uu, vv, s) & ins
            depth = np.full(mask.shape, p["d"])
            analytic = p["w"] * p["l"] * p["d"]
        elif s.kind == "well":
            rho = np.hypot(du, dv)
            mask = (rho <= p["R"]) & (rho > p["r"])
            depth = np.full(mask.shape, p["d"])
            analytic = math.pi * (p["R"] ** 2 - p["r"] ** 2) * p["d"]
        else:  # irregular, star-shaped
            rho, th = np.hypot(du, dv), np.arctan2(dv, du)
            rr = np.ones_like(rho)
            for i, (a, ph) in enumerate(zip(p["amp"], p["pha"], strict=True)):
                rr += a * np.cos((i + 2) * th + ph)
            mask = rho <= p["rb"] * rr
            depth = p["d"] * (0.55 + 0.45 * p["floor"](du, dv))
        hh[mask] = (surface - depth[mask]).astype(np.float32)
        ll[mask] = k
        infos.append({"shape": s, "analytic": analytic})
    for s in comps:
        p = s.params
        w = window(s)
        uu, vv, hh, ins = u[w], v[w], H[w], inside[w]
        if s.kind == "box":
            hh[_rect(uu, vv, s) & ins] = np.float32(surface + p["h"])
        elif s.kind == "disk":  # a hub left in an emptied bay stays part of it
            hh[np.hypot(uu - s.cx, vv - s.cy) <= p["r"]] = np.float32(surface + p["h"])
        elif s.kind == "screw":
            rho = np.hypot(uu - s.cx, vv - s.cy)
            hh[rho <= p["r"]] = surface + p["h"]
            hh[rho <= p["recess"]] = surface + p["h"] - p["depth"]
        else:  # pragma: no cover - programming error
            raise AssertionError(s.kind)
    # the spindle hub of each well and the magnet beside each slot
    for s in gaps:
        p = s.params
        w = window(s)
        uu, vv, hh = u[w], v[w], H[w]
        if s.kind == "well":
            hh[np.hypot(uu - s.cx, vv - s.cy) <= p["r"]] = np.float32(surface + p["hub"])
        elif s.kind == "slot":
            a, b = _rot(uu - s.cx, vv - s.cy, p["ang"])
            bb = b * p["side"]
            mag = (np.abs(a) <= p["ml"] / 2) & (bb > p["w"] / 2) & (bb <= p["w"] / 2 + p["mw"])
            hh[mag] = np.float32(surface + p["mh"])
    return infos


# ------------------------------------------------------------------------------------------
# sensor
# ------------------------------------------------------------------------------------------


def _cast(raster: _Raster, ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray,
          h_top: float, cam_h: float, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First hit of rays from (ox, oy, cam_h) through (ox + dx*t, oy + dy*t, cam_h - t).

    Rays are parametrised by the height h of the ray point: x = ox + dx * (cam_h - h).
    Returns hit height, hit x, hit y and the x, y just above the hit (inside the air).
    """
    n = len(dx)
    h_hit = np.zeros(n)
    # rays whose foot lies far from the raster hit the table directly
    margin = 0.02
    fx_, fy_ = ox + dx * cam_h, oy + dy * cam_h
    near = ((fx_ > raster.x0 - margin) & (fx_ < raster.x0 + raster.nx * raster.cell + margin)
            & (fy_ > raster.y0 - margin) & (fy_ < raster.y0 + raster.ny * raster.cell + margin))
    idx = np.nonzero(near)[0]
    lo = np.zeros(n)  # height where the field is at or above the ray
    hi = np.full(n, h_top)  # height where the ray is above the field
    # each ray starts just above the highest field near its path
    reach = float(np.max(np.hypot(dx, dy))) * h_top + 0.002
    top = raster.top_map(reach)
    start = np.minimum(raster.top_at(top, ox[idx] + dx[idx] * cam_h, oy[idx] + dy[idx] * cam_h) + 1e-4, h_top)
    k = np.zeros(len(idx), dtype=np.int64)
    active = np.arange(len(idx))
    while len(active):
        k[active] += 1
        h = np.maximum(start[active] - k[active] * step, 0.0)
        ray = idx[active]
        t = cam_h - h
        f = raster.height(ox[ray] + dx[ray] * t, oy[ray] + dy[ray] * t)
        hit = (f >= h - 1e-9) | (h <= 0.0)
        done = ray[hit]
        lo[done] = h[hit]
        hi[done] = np.minimum(h[hit] + step, h_top)
        active = active[~hit]
    # bisection on the hit rays
    sel = idx
    a, b = lo[sel], hi[sel]
    for _ in range(7):
        m = 0.5 * (a + b)
        t = cam_h - m
        f = raster.height(ox[sel] + dx[sel] * t, oy[sel] + dy[sel] * t)
        below = f >= m - 1e-9
        a = np.where(below, m, a)
        b = np.where(below, b, m)
    h_hit[sel] = 0.5 * (a + b)
    # at a floor the field height is exact; at a wall the ray height is
    t = cam_h - a
    f = raster.height(ox[sel] + dx[sel] * t, oy[sel] + dy[sel] * t)
    h_hit[sel] = np.where(np.abs(f - a) < 2 * (b - a) + 1e-7, f, h_hit[sel])
    x = ox + dx * (cam_h - h_hit)
    y = oy + dy * (cam_h - h_hit)
    xa, ya = x.copy(), y.copy()
    xa[sel] = ox[sel] + dx[sel] * (cam_h - b)
    ya[sel] = oy[sel] + dy[sel] * (cam_h - b)
    return h_hit, x, y, np.stack([xa, ya])


def _occluded(raster: _Raster, x: np.ndarray, y: np.ndarray, h: np.ndarray, cam: tuple[float, float, float],
              h_top: float, step: float) -> np.ndarray:
    """Whether the segment from each point to the camera ``cam`` passes under the field."""
    n = len(x)
    occ = np.zeros(n, dtype=bool)
    margin = 0.015
    near = ((x > raster.x0 - margin) & (x < raster.x0 + raster.nx * raster.cell + margin)
            & (y > raster.y0 - margin) & (y < raster.y0 + raster.ny * raster.cell + margin))
    cx, cy, ch = cam
    far = float(np.max(np.hypot(x[near] - cx, y[near] - cy))) if near.any() else 0.0
    top = raster.top_map(far * h_top / (ch - h_top) + 0.002)
    local_top = np.full(n, h_top)
    local_top[near] = raster.top_at(top, x[near], y[near])
    active = np.nonzero(near & (h < local_top - 1e-9))[0]
    k = 1
    while len(active):
        hh = h[active] + 1e-4 + (k - 1) * step
        keep = hh < local_top[active]
        active, hh = active[keep], hh[keep]
        if not len(active):
            break
        s = (hh - h[active]) / (ch - h[active])
        px = x[active] + (cx - x[active]) * s
        py = y[active] + (cy - y[active]) * s
        blocked = raster.height(px, py) > hh + 1e-9
        occ[active[blocked]] = True
        active = active[~blocked]
        k += 1
    return occ


def make_drive_cloud(
    seed: int | np.random.Generator = 0,
    *,
    variant: Literal["open", "closed", "emptied", "backside"] = "open",
    width: int = 640,
    height: int = 480,
    fx: float = 1000.0,
    distance_m: float = 0.35,
    surface_height_m: float = 0.026,
    baseline_m: float = 0.06,
    noise_m: float = 0.0003,
    dropout: float = 0.03,
    outliers: float = 0.005,
    reflective: bool = True,
    frame: Literal["sensor", "table"] = "sensor",
) -> SyntheticCloud:
    """Render a synthetic drive cloud with per-point gap labels and exact gap volumes.

    Args:
        seed: an int seed or a ``np.random.Generator``.
        variant: ``"open"`` (gaps), ``"closed"`` (lid on), ``"emptied"`` (emptied bay) or
            ``"backside"`` (upside down).
        width: sensor width in pixels (640); e.g. 320 with ``height=240, fx=500`` for the same
            view at half the density.
        height: sensor height in pixels (480).
        fx: focal length in pixels (fx = fy; principal point at the centre).
        distance_m: camera distance above the device surface (m).
        surface_height_m: height of the device surface above the table (m).
        baseline_m: stereo baseline; points the second camera cannot see are dropped (0 = off).
        noise_m: standard deviation of the depth noise along the ray (m).
        dropout: fraction of pixels without a point.
        outliers: fraction of points whose depth is off by 3 to 30 mm.
        reflective: add a reflective patch (holes, tripled noise) on the device.
        frame: ``"sensor"`` (optical frame, z forward) or ``"table"`` (z up from the table).

    Returns:
        The cloud, its labels and the truth per gap.

    Raises:
        InputError: on an unknown variant or frame, or a sensor that sees nothing.
    """
    if frame not in ("sensor", "table"):
        raise InputError(f"make_drive_cloud: frame must be 'sensor' or 'table', found {frame!r}")
    if variant not in VARIANTS:
        raise InputError(f"make_drive_cloud: variant must be one of {VARIANTS}, found {variant!r}")
    if width < 8 or height < 8 or fx <= 0 or distance_m <= 0:
        raise InputError(f"make_drive_cloud: expected a sensor of at least 8 x 8 px, fx > 0 and "
                         f"distance > 0, found {width} x {height}, fx={fx}, distance={distance_m}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    seed_value = None if isinstance(seed, np.random.Generator) else int(seed)
    S = float(surface_height_m)

    # device pose on the table and its shapes
    ang = math.radians(rng.uniform(-6, 6))
    off = rng.uniform(-0.01, 0.01, 2)
    gaps, comps = _gap_shapes(rng, variant)
    half_diag = 0.5 * math.hypot(DRIVE_LENGTH_M, DRIVE_WIDTH_M) + 0.002
    cell = _RASTER_M
    x0, y0 = off[0] - half_diag, off[1] - half_diag
    n = int(math.ceil(2 * half_diag / cell))
    raster = _Raster(x0, y0, n, n, cell)
    xs = x0 + (np.arange(n) + 0.5) * cell
    ys = y0 + (np.arange(n) + 0.5) * cell
    X, Y = np.meshgrid(xs, ys)
    u, v = _rot(X - off[0], Y - off[1], ang)  # table -> device-local
    del X, Y
    inside = (np.abs(u) <= DRIVE_LENGTH_M / 2) & (np.abs(v) <= DRIVE_WIDTH_M / 2)
    infos = _render(raster, u, v, inside, S, gaps, comps, ang, off)
    h_top = float(raster.h.max()) + 0.0005

    # camera above the device centre (plus a small offset), optical axis straight down
    cam_h = S + distance_m
    cam_x, cam_y = off[0] + rng.uniform(-0.005, 0.005), off[1] + rng.uniform(-0.005, 0.005)
    cxp, cyp = width / 2.0, height / 2.0
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    pix = (rows * width + cols).ravel()
    un = ((cols.ravel() + 0.5) - cxp) / fx
    vn = ((rows.ravel() + 0.5) - cyp) / fx
    # optical frame: x right = table +x, y down = table -y, z forward = table -z
    ox = np.full(un.shape, cam_x)
    oy = np.full(un.shape, cam_y)
    h_hit, hx, hy, above = _cast(raster, ox, oy, un, -vn, h_top, cam_h, step=2.5e-4)
    lab = np.where(h_hit < S - 1e-5, raster.labels_at(above[0], above[1]), 0)

    keep = np.ones(len(h_hit), dtype=bool)
    if baseline_m > 0:
        keep &= ~_occluded(raster, hx, hy, h_hit, (cam_x + baseline_m, cam_y, cam_h), h_top, 2.5e-4)
    keep &= rng.random(len(keep)) >= dropout
    z = cam_h - h_hit  # depth along the optical axis
    sigma = np.full(len(z), noise_m)
    if reflective and variant != "emptied":
        pw, pl = rng.uniform(20, 32) * _MM, rng.uniform(25, 40) * _MM
        pc = rng.uniform(-1, 1, 2) * (np.array([DRIVE_LENGTH_M - pl, DRIVE_WIDTH_M - pw]) / 2 - 0.004)
        lu, lv = _rot(hx - off[0], hy - off[1], ang)
        a, b = lu - pc[0], lv - pc[1]
        in_patch = (np.abs(a) <= pl / 2) & (np.abs(b) <= pw / 2)
        sigma[in_patch] *= 3.0
        holes = _smooth_waves(rng, 4, 6 * _MM)(a, b) > 0.62
        keep &= ~(in_patch & (holes | (rng.random(len(keep)) < 0.1)))
    z = z + rng.normal(0.0, 1.0, len(z)) * sigma
    out = rng.random(len(z)) < outliers
    z[out] += rng.choice([-1.0, 1.0], int(out.sum())) * rng.uniform(0.003, 0.03, int(out.sum()))
    lab = np.where(out, 0, lab)
    if not keep.any():
        raise InputError("make_drive_cloud: the sensor saw no point (check width, height, fx)")
    z, lab, pix, un_k, vn_k = z[keep], lab[keep].astype(np.int32), pix[keep], un[keep], vn[keep]
    pts_sensor = np.column_stack([un_k * z, vn_k * z, z])

    # sensor -> table: x_t = cam_x + x_s, y_t = cam_y - y_s, z_t = cam_h - z_s
    T = np.array([[1.0, 0, 0, cam_x], [0, -1.0, 0, cam_y], [0, 0, -1.0, cam_h], [0, 0, 0, 1]])

    def to_frame(p_table: np.ndarray) -> np.ndarray:
        if frame == "table":
            return p_table
        return np.array([p_table[0] - cam_x, cam_y - p_table[1], cam_h - p_table[2]])

    # truth per gap from the raster, clipped to the field of view at the surface
    half_w = (width / 2.0) / fx * distance_m
    half_h = (height / 2.0) / fx * distance_m
    cell_area = cell * cell
    truths = []
    for k, info in enumerate(infos, start=1):
        iy, ix = np.nonzero(raster.label == k)
        gx, gy = xs[ix], ys[iy]
        fov = (np.abs(gx - cam_x) <= half_w) & (np.abs(gy - cam_y) <= half_h)
        deficit = np.clip(S - raster.h[iy, ix].astype(np.float64), 0, None) * fov
        vol = float(deficit.sum() * cell_area)
        depth = float(deficit.max()) if len(deficit) else 0.0
        if len(gx):
            c_table = np.array([(gx.min() + gx.max()) / 2, (gy.min() + gy.max()) / 2, S - depth / 2])
        else:  # pragma: no cover - a gap placed is never empty
            c_table = np.array([off[0], off[1], S])
        an = info["analytic"]
        truths.append(GapTruth(label=k, kind=info["shape"].kind, volume_cm3=vol * 1e6,
                               analytic_volume_cm3=None if an is None else an * 1e6,
                               center_xyz=to_frame(c_table), depth_m=depth,
                               opening_area_m2=float(fov.sum() * cell_area),
                               n_points=int(np.count_nonzero(lab == k))))
    if frame == "table":
        pts = np.column_stack([cam_x + pts_sensor[:, 0], cam_y - pts_sensor[:, 1], cam_h - pts_sensor[:, 2]])
        depth_axis, surface_level, table_level = "-z", S, 0.0
    else:
        pts, depth_axis, surface_level, table_level = pts_sensor, "z", distance_m, cam_h
    K = np.array([[fx, 0, cxp], [0, fx, cyp], [0, 0, 1.0]])
    return SyntheticCloud(points=pts, labels=lab, gaps=tuple(truths), variant=variant, seed=seed_value,
                          frame=frame, depth_axis=depth_axis, surface_level_m=surface_level,
                          table_level_m=table_level, pixel=pix.astype(np.int64),
                          image_shape=(height, width), K=K, sensor_to_table=T,
                          meta={"device_angle_deg": math.degrees(ang), "device_offset_m": off.tolist(),
                                "camera_xy_m": [cam_x, cam_y], "n_outliers": int(out[keep].sum())})
