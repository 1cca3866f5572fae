"""Simulated ultrasonic scans of an LCD TV on the milling track, with exact ground truth.

The world (track frame, mm): the track surface z = 0; the fixation edge, a fence of
``fence_height_mm`` over ``-fence_thickness_mm <= y <= 0``; the TV, face up, its outline
``[x0, x0 + W] x [y0, y0 + H]`` with ``y0 = offset_mm`` (0 when it lies against the fixation
edge), its frame top at ``thickness_mm`` and the screen ``recess_mm`` lower. Beyond the TV,
on the far side of each pass, lie round plastic additions and bumps (``bezel``). A damaged
corner has a piece of the frame broken out where the passes of that corner cross it.

A reading is what an ultrasonic sensor reports: the nearest surface within its footprint
(``beam_radius_mm`` along the pass), scaled by a speed-of-sound error, plus Gaussian noise,
rounded to 0.1 mm; some readings are outlier echoes (too short, from side lobes) and some have
no echo (``no_echo_mm``), more of them at the edges.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import LcdConfig
from ..errors import InputError
from .edges import EDGE_NAMES, pass_axis
from .scan import CORNERS, Scan, check_corner, write_scan

__all__ = ["SimulatedTV", "simulate_scan", "BEZELS"]

BEZELS = ("plain", "round", "bumps")
_FINE = 0.05  # mm, grid on which the surface is evaluated


@dataclass(frozen=True, eq=False)
class SimulatedTV:
    """Scans of one simulated TV and its truth.

    Attributes:
        scans: corner -> (sensor 1 scan, sensor 2 scan).
        truth: plain-JSON ground truth: ``width_mm``, ``height_mm``, ``frame_mm`` (per side),
            ``outer_xyxy_mm``, ``inner_xyxy_mm``, ``frame_top_z_mm``, ``screen_z_mm``,
            ``recess_mm``, ``offset_mm``, ``damaged``, ``placement_ok``, and ``edges``:
            corner -> sensor -> edge name -> position (mm).
    """

    scans: dict[str, tuple[Scan, Scan]]
    truth: dict

    def write(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """Write ``sensor{1,2}_{corner}.csv`` per corner and ``truth.json`` into ``out_dir``."""
        from ..io._atomic import atomic_write

        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError("expected a folder, found a file", path=out)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for corner, (s1, s2) in self.scans.items():
            for s in (s1, s2):
                written.append(write_scan(s, out / f"sensor{s.sensor}_{corner}.csv"))
        written.append(atomic_write(out / "truth.json", json.dumps(self.truth, indent=2)))
        return written


def _frames(frame_widths: float | tuple[float, float, float, float] | dict) -> dict[str, float]:
    if isinstance(frame_widths, dict):
        f = {k: float(frame_widths[k]) for k in ("left", "right", "top", "bottom")}
    elif np.ndim(frame_widths) == 0:
        f = dict.fromkeys(("left", "right", "top", "bottom"), float(frame_widths))
    else:
        vals = [float(v) for v in frame_widths]
        if len(vals) != 4:
            raise InputError(f"frame_widths: expected one value or (left, right, top, bottom), found {vals}")
        f = dict(zip(("left", "right", "top", "bottom"), vals, strict=True))
    if min(f.values()) <= 0:
        raise InputError(f"frame_widths: expected positive widths, found {f}")
    return f


def simulate_scan(
    rng: np.random.Generator,
    *,
    width_mm: float = 800.0,
    height_mm: float = 480.0,
    frame_widths: float | tuple[float, float, float, float] | dict = 20.0,
    thickness_mm: float = 60.0,
    recess_mm: float = 6.0,
    bezel: str = "bumps",
    noise_mm: float = 0.5,
    dropout_rate: float = 0.02,
    outlier_rate: float = 0.01,
    damaged: tuple[str, ...] | list[str] = (),
    offset_mm: float = 0.0,
    x_mm: float | None = None,
    corners: tuple[str, ...] = CORNERS,
    step_mm: float = 0.5,
    beam_radius_mm: float = 2.0,
    sound_speed_error: float = 0.002,
    fence_height_mm: float = 12.0,
    fence_thickness_mm: float = 15.0,
    no_echo_mm: float = 1000.0,
    config: LcdConfig | None = None,
) -> SimulatedTV:
    """Scans of a TV of the given size from each start corner, and the truth.

    Args:
        rng: the random generator (``np.random.default_rng(seed)``).
        width_mm: outer width W (mm).
        height_mm: outer height H (mm).
        frame_widths: one width for all sides or ``(left, right, top, bottom)`` (mm).
        thickness_mm: frame top above the track.
        recess_mm: screen surface below the frame top.
        bezel: what lies beyond the fourth edge: ``plain`` (nothing), ``round`` (round plastic
            additions) or ``bumps`` (round additions and bumps). The random draws are the same
            for every choice, so the scans differ only there.
        noise_mm: Gaussian noise of a reading (1 sigma).
        dropout_rate: share of readings without an echo (three times more within 3 mm of an edge).
        outlier_rate: share of outlier echoes (too short readings).
        damaged: corners with a piece of frame broken out.
        offset_mm: gap between the fixation edge and the TV's bottom edge (misplacement).
        x_mm: the TV's left edge along the track; random in [60, 200] when ``None``.
        corners: which corners to scan from.
        step_mm: head travel between readings.
        beam_radius_mm: footprint radius of the sensor along the pass.
        sound_speed_error: 1-sigma relative error of the speed of sound (temperature).
        fence_height_mm: height of the fixation edge above the track.
        fence_thickness_mm: its thickness (it spans -thickness <= y <= 0).
        no_echo_mm: what the sensor reports without an echo.
        config: sensor height and mounting offsets (:class:`~reclaim.config.LcdConfig`).

    Returns:
        The :class:`SimulatedTV`.
    """
    cfg = config or LcdConfig()
    if bezel not in BEZELS:
        raise InputError(f"bezel: expected one of {', '.join(BEZELS)}, found {bezel!r}")
    for c in (*damaged, *corners):
        check_corner(c)
    if width_mm <= 0 or height_mm <= 0:
        raise InputError(f"width_mm, height_mm: expected positive sizes, found {width_mm}, {height_mm}")
    fr = _frames(frame_widths)
    W, H, T, R = float(width_mm), float(height_mm), float(thickness_mm), float(recess_mm)
    if fr["left"] + fr["right"] >= W or fr["top"] + fr["bottom"] >= H:
        raise InputError(f"frame_widths {fr} leave no screen in a {W} x {H} mm TV")
    x0 = float(rng.uniform(60.0, 200.0)) if x_mm is None else float(x_mm)
    y0 = float(offset_mm)
    outer = (x0, y0, x0 + W, y0 + H)
    inner = (x0 + fr["left"], y0 + fr["bottom"], x0 + W - fr["right"], y0 + H - fr["top"])
    h_sensor = float(cfg.sensor_height_mm)
    sos = 1.0 + sound_speed_error * float(rng.standard_normal())

    truth_edges: dict[str, dict[str, dict[str, float]]] = {}
    scans: dict[str, tuple[Scan, Scan]] = {}
    for corner in CORNERS:  # draw for both corners always, so the streams do not depend on `corners`
        made = {}
        for sensor in (2, 1):
            axis, direction = pass_axis(sensor, corner)
            near_lo = direction > 0  # the pass starts at the low coordinate side
            lo_o, hi_o = (outer[0], outer[2]) if axis == "x" else (outer[1], outer[3])
            lo_i, hi_i = (inner[0], inner[2]) if axis == "x" else (inner[1], inner[3])
            # the scan line: through the screen, 15..60 mm inside the near corner's other edge
            c_lo, c_hi = (inner[1], inner[3]) if axis == "x" else (inner[0], inner[2])
            inset = float(rng.uniform(15.0, 60.0))
            inset = min(inset, 0.4 * (c_hi - c_lo))
            line = c_lo + inset if corner == "bottom-left" else c_hi - inset
            # extent of the pass (beam coordinate)
            lead = float(rng.uniform(40.0, 100.0))
            tail = float(rng.uniform(150.0, 220.0))
            if axis == "y" and near_lo:  # bottom-left, sensor 1: starts over the track behind the fence
                start = -fence_thickness_mm - lead
                end = hi_o + tail
            elif axis == "y":  # top-right, sensor 1: ends behind the fence
                start = hi_o + lead
                end = min(lo_o, 0.0) - fence_thickness_mm - tail
            elif near_lo:
                start, end = lo_o - lead, hi_o + tail
            else:
                start, end = hi_o + lead, lo_o - tail
            # things beyond the far outer edge (always drawn)
            far_edge = (hi_o if near_lo else min(lo_o, (-fence_thickness_mm if axis == "y" else lo_o)))
            away = 1.0 if near_lo else -1.0
            n_obj = 4
            kinds = rng.integers(0, 2, n_obj)  # 0 round addition, 1 bump
            gaps = np.cumsum(rng.uniform(12.0, 45.0, n_obj))
            radii = rng.uniform(6.0, 22.0, n_obj)
            heights = rng.uniform(8.0, 45.0, n_obj)
            # damage: a piece broken out of the near frame
            d_len = float(rng.uniform(0.35, 0.7))
            d_at = float(rng.uniform(0.1, 0.25))
            d_depth = float(rng.uniform(25.0, 40.0))
            d_rough = rng.uniform(-3.0, 3.0, 8)

            n = int(np.floor(abs(end - start) / step_mm)) + 1
            beam = start + np.sign(end - start) * step_mm * np.arange(n)
            beam = beam + rng.normal(0.0, 0.03, n)  # the encoder's log vs the true position
            noise = rng.normal(0.0, noise_mm, n)
            u_out = rng.random(n)
            f_out = rng.uniform(0.4, 0.95, n)
            u_drop = rng.random(n)

            # surface along the line on a fine grid
            g0, g1 = min(start, end) - beam_radius_mm - 1, max(start, end) + beam_radius_mm + 1
            g = np.arange(g0, g1, _FINE)
            h = np.zeros_like(g)
            if axis == "y":
                h[(g >= -fence_thickness_mm) & (g <= 0.0)] = fence_height_mm
            on_tv = (g >= lo_o) & (g <= hi_o)
            h[on_tv] = T
            h[(g >= lo_i) & (g <= hi_i)] = T - R
            if corner in damaged:
                fw = (lo_i - lo_o) if near_lo else (hi_o - hi_i)
                # a break narrower than the beam footprint would be invisible to the sensor;
                # a broken corner is wider than that
                length = min(max(d_len * fw, 2 * beam_radius_mm + 3.0), 0.85 * fw)
                a = (lo_o + d_at * fw) if near_lo else (hi_o - d_at * fw - length)
                b = a + length
                sel = (g >= a) & (g <= b)
                idx = np.minimum(((g[sel] - a) / max(b - a, 1e-9) * 8).astype(int), 7)
                h[sel] = T - d_depth + d_rough[idx]
            if bezel != "plain":
                for kind, gap, rad, hgt in zip(kinds, gaps, radii, heights, strict=True):
                    if kind == 1 and bezel != "bumps":
                        continue
                    c = far_edge + away * (gap + rad)
                    if kind == 0:  # a round addition: a half-cylinder
                        prof = np.sqrt(np.clip(rad**2 - (g - c) ** 2, 0.0, None)) * (hgt / rad)
                    else:  # a bump: a raised cosine, nothing outside c +- rad
                        u = np.clip((g - c) / rad, -1.0, 1.0)
                        prof = hgt * 0.2 * (1.0 + np.cos(np.pi * u))
                    h = np.maximum(h, prof)
            # nearest surface within the footprint: a running maximum of the height
            from scipy.ndimage import maximum_filter1d

            size = max(1, int(round(2 * beam_radius_mm / _FINE)) + 1)
            h_fp = maximum_filter1d(h, size=size, mode="nearest")
            true_beam = beam  # the sensor is where the log says, up to the encoder noise
            hi_idx = np.clip(np.round((true_beam - g0) / _FINE).astype(int), 0, g.shape[0] - 1)
            dist_true = (h_sensor - h_fp[hi_idx]) * sos
            dist = np.round(dist_true + noise, 1)
            dist = np.where(u_out < outlier_rate, np.round(dist_true * f_out, 1), dist)
            names = EDGE_NAMES[(sensor, corner)]
            edge_pos = {
                names[0]: lo_o if near_lo else hi_o, names[1]: lo_i if near_lo else hi_i,
                names[2]: hi_i if near_lo else lo_i, names[3]: hi_o if near_lo else lo_o,
            }
            near_edge = np.min(np.abs(true_beam[:, None] - np.array(list(edge_pos.values()))[None, :]), axis=1)
            p_drop = np.where(near_edge < 3.0, 3 * dropout_rate, dropout_rate)
            dist = np.where(u_drop < p_drop, no_echo_mm, dist)
            off = cfg.sensor1_offset_mm if sensor == 1 else cfg.sensor2_offset_mm
            along = beam - (off[0] if axis == "x" else off[1])
            across = np.full(n, line - (off[1] if axis == "x" else off[0]))
            hx, hy = (along, across) if axis == "x" else (across, along)
            made[sensor] = Scan(sensor=sensor, x_mm=hx, y_mm=hy, distance_mm=dist, corner=corner,
                                meta={"simulated": "reclaim.lcd.simulate"})
            truth_edges.setdefault(corner, {})[str(sensor)] = {k: float(v) for k, v in edge_pos.items()}
        if corner in corners:
            scans[corner] = (made[1], made[2])
    truth = {
        "width_mm": W, "height_mm": H, "frame_mm": fr, "outer_xyxy_mm": list(outer),
        "inner_xyxy_mm": list(inner), "frame_top_z_mm": T, "screen_z_mm": T - R, "recess_mm": R,
        "offset_mm": y0, "placement_ok": abs(y0) <= cfg.placement_tolerance_mm,
        "damaged": sorted(set(damaged)), "bezel": bezel, "noise_mm": noise_mm,
        "sound_speed_factor": sos, "beam_radius_mm": beam_radius_mm,
        "edges": {c: v for c, v in truth_edges.items() if c in corners},
    }
    return SimulatedTV(scans=scans, truth=truth)
