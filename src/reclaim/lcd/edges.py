"""Edge detection in one pass of an ultrasonic range sensor over the TV.

A pass crosses the TV from the start corner's side: track (or fixation edge), then the near
frame, the screen, the far frame, and the track again. Its first four edges are

====  ==========================  =========================================
 E1   outer edge, near side       distance drops by the TV's thickness
 E2   inner edge, near side       small rise: the screen lies below the frame
 E3   inner edge, far side        small drop back onto the frame
 E4   outer edge, far side        distance rises back to track level
====  ==========================  =========================================

and everything after E4 (round plastic additions, bumps, the fixation edge) is ignored.

The readings are median filtered (outlier echoes), steps are found by comparing the medians of
``step_window`` samples either side of every sample with hysteresis (``edge_min_step_mm`` and
``edge_hysteresis``), each step is located to a fraction of a sample where the filtered signal
crosses the mean of the plateau levels either side, and corrected for the sensor's footprint
(an ultrasonic sensor reports the nearest surface inside its beam, so a step up is seen
``beam_radius_mm`` early and a step down as late). The noise is the MAD of first differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config import LcdConfig
from ..errors import InputError
from .scan import Scan, check_corner

__all__ = ["Edge", "PassEdges", "EDGE_NAMES", "pass_axis", "detect_pass", "find_steps"]

#: edge names in scan order, by (sensor, corner)
EDGE_NAMES: dict[tuple[int, str], tuple[str, str, str, str]] = {
    (2, "top-right"): ("outer_right", "inner_right", "inner_left", "outer_left"),
    (2, "bottom-left"): ("outer_left", "inner_left", "inner_right", "outer_right"),
    (1, "top-right"): ("outer_top", "inner_top", "inner_bottom", "outer_bottom"),
    (1, "bottom-left"): ("outer_bottom", "inner_bottom", "inner_top", "outer_top"),
}
_MAD = 1.4826  # MAD -> sigma for Gaussian noise


def pass_axis(sensor: int, corner: str) -> tuple[str, int]:
    """The axis a sensor's pass runs along and its direction (+1/-1) from ``corner``.

    Sensor 2 runs along x (it crosses the vertical frame edges), sensor 1 along y; from the
    top-right corner both run towards smaller coordinates, from the bottom-left towards larger.
    """
    check_corner(corner)
    return ("x" if sensor == 2 else "y"), (-1 if corner == "top-right" else 1)


@dataclass(frozen=True)
class Edge:
    """One of the four edges of a pass.

    Attributes:
        name: e.g. ``"outer_right"`` or ``"inner_top"``.
        kind: ``"outer"`` (TV outline) or ``"inner"`` (screen outline).
        axis: ``"x"`` or ``"y"``, the track coordinate ``position_mm`` is on.
        position_mm: where the edge is, in the track frame (mm).
        sigma_mm: its 1-sigma uncertainty (mm).
        step_mm: change of the distance reading across it (mm; negative = drop).
        index: the first sample (in :attr:`PassEdges.position_mm` order) after the edge.
    """

    name: str
    kind: str
    axis: str
    position_mm: float
    sigma_mm: float
    step_mm: float
    index: int

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "axis": self.axis,
                "position_mm": round(self.position_mm, 4), "sigma_mm": round(self.sigma_mm, 4),
                "step_mm": round(self.step_mm, 4)}


@dataclass(frozen=True, eq=False)
class PassEdges:
    """What one pass showed.

    Attributes:
        sensor: 1 or 2.
        corner: start corner of the pass.
        axis: ``"x"`` or ``"y"``; direction: +1 or -1 along it.
        line_mm: the other coordinate of the beam (the scan line), median over the pass.
        position_mm: (M,) beam position along ``axis`` of the valid readings, in travel order.
        distance_mm: (M,) the valid readings; filtered_mm: (M,) after the median filter.
        dropouts: number of readings without an echo.
        edges: the edges found, at most four, in scan order.
        later_mm: positions of further steps after the fourth edge (ignored).
        noise_mm: noise of one reading (robust estimate, from the part up to the fourth edge).
        heights_mm: plateau heights above the track: ``frame_near``, ``screen``, ``frame_far``.
        height_sigmas_mm: their uncertainties.
        problem: why the pass does not show the four expected edges, or ``None``.
        damaged: the near frame (at the start corner) is broken.
        screen_steps: small steps on the screen between the inner edges that were left out.
    """

    sensor: int
    corner: str
    axis: str
    direction: int
    line_mm: float
    position_mm: np.ndarray
    distance_mm: np.ndarray
    filtered_mm: np.ndarray
    dropouts: int
    edges: tuple[Edge, ...]
    later_mm: tuple[float, ...]
    noise_mm: float
    heights_mm: dict[str, float] = field(default_factory=dict)
    height_sigmas_mm: dict[str, float] = field(default_factory=dict)
    problem: str | None = None
    damaged: bool = False
    screen_steps: int = 0

    @property
    def ok(self) -> bool:
        return self.problem is None and len(self.edges) == 4

    def edge(self, name: str) -> Edge:
        for e in self.edges:
            if e.name == name:
                return e
        raise KeyError(name)

    def to_dict(self) -> dict:
        return {"sensor": self.sensor, "corner": self.corner, "axis": self.axis,
                "direction": self.direction, "line_mm": round(self.line_mm, 3),
                "readings": int(self.position_mm.shape[0]), "dropouts": self.dropouts,
                "edges": [e.to_dict() for e in self.edges],
                "ignored_after_fourth_mm": [round(v, 3) for v in self.later_mm],
                "noise_mm": round(self.noise_mm, 4),
                "heights_mm": {k: round(v, 3) for k, v in self.heights_mm.items()},
                "height_sigmas_mm": {k: round(v, 4) for k, v in self.height_sigmas_mm.items()},
                "problem": self.problem, "damaged": self.damaged, "screen_steps": self.screen_steps}


@dataclass(frozen=True)
class _Step:
    lo: int  # first boundary of the step's region (between samples lo-1 and lo)
    hi: int  # one past its last boundary
    sign: int  # +1: distance rises, -1: drops


def find_steps(filtered: np.ndarray, *, window: int = 8, high: float = 2.5,
               low: float = 1.25) -> list[tuple[int, int, int]]:
    """Steps in a (median-filtered) 1-D signal, by hysteresis on a median difference.

    ``D[i] = median(f[i:i+window]) - median(f[i-window:i])`` is the step at the boundary
    between samples ``i-1`` and ``i``. A step is a run of boundaries with ``|D| > low`` and
    one sign that reaches ``|D| >= high`` somewhere.

    Args:
        filtered: (N,) float signal.
        window: samples either side.
        high: threshold a step must reach.
        low: threshold that delimits it.

    Returns:
        ``(lo, hi, sign)`` per step in order: boundaries ``lo .. hi-1``, sign +1 for a rise.

    Example:
        >>> f = np.r_[np.zeros(30), np.full(30, 5.0)]
        >>> find_steps(f, window=4)
        [(28, 33, 1)]
    """
    from scipy import ndimage

    f = np.asarray(filtered, dtype=np.float64)
    n = f.shape[0]
    k = int(window)
    if n < 2 * k + 1:
        return []
    med = np.median(np.lib.stride_tricks.sliding_window_view(f, k), axis=1)  # med[j] = median f[j:j+k]
    d = np.zeros(n + 1)
    i = np.arange(k, n - k + 1)
    d[i] = med[i] - med[i - k]
    out: list[tuple[int, int, int]] = []
    for sign, mask in ((1, d > low), (-1, d < -low)):
        labels, count = ndimage.label(mask)
        if count == 0:
            continue
        peaks = np.asarray(ndimage.maximum(np.abs(d), labels, np.arange(1, count + 1)))
        for lab, sl in enumerate(ndimage.find_objects(labels), start=1):
            if peaks[lab - 1] >= high:
                out.append((sl[0].start, sl[0].stop, sign))
    out.sort()
    return out


def detect_pass(scan: Scan, *, corner: str | None = None, config: LcdConfig | None = None) -> PassEdges:
    """Find the first four edges of one sensor's pass and the plateau heights between them.

    Args:
        scan: the sensor's readings (sensor 2: along x, sensor 1: along y).
        corner: start corner; defaults to the scan's own, then ``"top-right"``.
        config: thresholds; defaults to :class:`~reclaim.config.LcdConfig`.

    Returns:
        The :class:`PassEdges`; its ``problem`` says why it is not usable, ``damaged`` whether
        the frame at the start corner is broken.

    Raises:
        InputError: the scan is not a straight pass in the expected direction, or too short.
    """
    cfg = config or LcdConfig()
    corner = check_corner(corner or scan.corner or "top-right")
    where = scan.source or f"sensor {scan.sensor} scan"
    if scan.corner is not None and scan.corner != corner:
        raise InputError(f"the scan is from the {scan.corner} corner, but {corner} was asked for", path=scan.source)
    axis, direction = pass_axis(scan.sensor, corner)
    off = cfg.sensor1_offset_mm if scan.sensor == 1 else cfg.sensor2_offset_mm
    bx, by = scan.x_mm + off[0], scan.y_mm + off[1]
    along, across = (bx, by) if axis == "x" else (by, bx)
    travel = (along - along[0]) * direction
    if travel[-1] <= 0:
        raise InputError(
            f"sensor {scan.sensor} from the {corner} corner: expected a pass towards "
            f"{'-' if direction < 0 else '+'}{axis}, found the head moving "
            f"{'+' if direction < 0 else '-'}{axis} ({along[0]:.1f} -> {along[-1]:.1f} mm)", path=scan.source)
    spread = float(np.ptp(across))
    if spread > max(5.0, 0.05 * travel[-1]):
        raise InputError(f"sensor {scan.sensor}: expected a straight pass along {axis}, found the other "
                         f"coordinate varying by {spread:.1f} mm", path=scan.source)
    d = scan.distance_mm
    valid = np.isfinite(d) & (d > cfg.min_range_mm) & (d < cfg.max_range_mm)
    order = np.argsort(travel[valid], kind="stable")
    t = travel[valid][order]
    raw = d[valid][order]
    k = int(cfg.step_window)
    if t.shape[0] < 4 * k:
        raise InputError(f"{where}: expected at least {4 * k} readings with an echo, found {t.shape[0]}")
    from scipy import ndimage

    w = int(cfg.smoothing_window) | 1
    filt = ndimage.median_filter(raw, size=w, mode="nearest")
    high = float(cfg.edge_min_step_mm)
    steps = [_Step(lo, hi, s) for lo, hi, s in find_steps(filt, window=k, high=high,
                                                                low=high * cfg.edge_hysteresis)]
    h0 = float(cfg.sensor_height_mm)
    spacing = float(np.median(np.diff(t))) if t.shape[0] > 1 else 1.0
    pos = along[0] + direction * t  # back to track coordinates

    # Plateau levels either side of every step. A step's region of |D| > low is about
    # step_window + 1 boundaries wide with the edge in its middle, so each edge is first put at
    # c = lo + step_window // 2 and the plateau between two edges is read between their c's
    # (a guard of half the median filter off each, at most 2 windows before and 1 after the
    # edge). `lo` depends only on readings up to half a window past the edge, so what comes later
    # in the pass (bumps after the fourth edge) cannot move an earlier edge or its levels.
    n = t.shape[0]
    m = w // 2 + 1
    cs = [min(st.lo + k // 2, n - 1) for st in steps]
    levels = []  # (before, after) distance levels per step
    for j in range(len(steps)):
        prev_c = cs[j - 1] if j else -m
        next_c = cs[j + 1] if j + 1 < len(steps) else n + m
        a0, a1 = max(prev_c + m, cs[j] - m - 2 * k), cs[j] - m + 1
        b0, b1 = cs[j] + m, min(next_c - m, cs[j] + m + k)
        before = filt[max(a0, 0):max(a1, 0)] if a1 > a0 else filt[max((prev_c + cs[j]) // 2, 0):][:1]
        after = filt[b0:b1] if b1 > b0 else filt[min((cs[j] + next_c) // 2, n - 1):][:1]
        levels.append((float(np.median(before)), float(np.median(after))))

    names = EDGE_NAMES[(scan.sensor, corner)]
    axis_name = axis
    r = float(cfg.beam_radius_mm)

    def floor(height: float) -> bool:
        return height < cfg.min_tv_thickness_mm

    def make_edge(j: int, slot: int, noise: float) -> Edge:
        # Locate the step in the raw readings of its region: readings near neither plateau
        # level (beyond 3 sigma) are outlier echoes and left out; the split with the least L1
        # misfit of the others to "level before | level after" is the edge, which lies between
        # the inliers either side of it, where the line between their readings crosses the mid
        # level. Outliers and dropouts next to the edge cannot drag it by a filter's half window.
        before, after = levels[j]
        mid = 0.5 * (before + after)
        step = after - before
        lo = max(cs[j - 1] + 1 if j else 0, cs[j] - 3 * k // 2, 0)
        hi = min(cs[j + 1] if j + 1 < len(steps) else n, cs[j] + 3 * k // 2 + 1, n)
        v = raw[lo:hi]
        dist_b, dist_a = np.abs(v - before), np.abs(v - after)
        inlier = np.minimum(dist_b, dist_a) <= max(3.0 * noise, 0.3) if math.isfinite(noise) \
            else np.ones(v.shape, bool)
        # L1 cost of the edge just before sample lo+s: inliers left of it against the level
        # before, those right of it against the level after
        e_b, e_a = np.where(inlier, dist_b, 0.0), np.where(inlier, dist_a, 0.0)
        cost = np.r_[0.0, np.cumsum(e_b)] + (e_a.sum() - np.r_[0.0, np.cumsum(e_a)])
        split = int(np.argmin(cost))
        left = np.flatnonzero(inlier[:split])
        right = np.flatnonzero(inlier[split:])
        ia = lo + (int(left[-1]) if left.size else max(split - 1, 0))
        ib = lo + split + (int(right[0]) if right.size else 0)
        ib = min(max(ib, ia + 1), n - 1)
        va, vb = raw[ia], raw[ib]
        frac = float(np.clip((mid - va) / (vb - va), 0.0, 1.0)) if vb != va else 0.5
        t_edge = t[ia] + frac * (t[ib] - t[ia])
        t_edge += r if step < 0 else -r
        h = float(t[ib] - t[ia])  # local spacing: dropouts and outliers widen it
        sigma = math.sqrt(h**2 / 12 + 2 * (noise * h / max(abs(step), 1e-9)) ** 2
                          + cfg.position_sigma_mm**2)
        return Edge(name=names[slot], kind="outer" if slot in (0, 3) else "inner", axis=axis_name,
                    position_mm=float(along[0] + direction * t_edge), sigma_mm=sigma,
                    step_mm=float(step), index=ib)

    # the grammar of the first four edges
    hb = [h0 - lv[0] for lv in levels]
    ha = [h0 - lv[1] for lv in levels]
    picked: list[int] = []
    problem: str | None = None
    screen_steps = 0
    damaged = False
    side = "vertical" if axis == "x" else "horizontal"
    j = 0
    while j < len(steps) and floor(hb[j]) and floor(ha[j]):
        j += 1  # track features and the fixation edge before the TV
    min_screen = ((cfg.min_width_mm if axis == "x" else cfg.min_height_mm) - 2 * cfg.max_frame_width_mm)

    def at(i: int) -> str:
        return f"{axis}={_pos(steps[i], t, along[0], direction):.1f} mm"

    if j == len(steps):
        problem = (f"sensor {scan.sensor}: no edge from the track up onto a TV (no step to at least "
                   f"{cfg.min_tv_thickness_mm:g} mm above the track)")
    elif not floor(hb[j]):
        problem = (f"sensor {scan.sensor}: the pass starts over the TV (first reading "
                   f"{hb[j]:.1f} mm above the track); the head must start outside it")
    elif floor(ha[j]):  # pragma: no cover - excluded by the loop above
        problem = f"sensor {scan.sensor}: no TV in the pass"
    else:
        picked.append(j)
        nxt = j + 1
        if nxt >= len(steps):
            problem = f"sensor {scan.sensor}: only 1 of the 4 edges: no inner {side} edge after the outer one"
        else:
            t1 = t[min(steps[j].lo, n - 1)]
            t2 = t[min(steps[nxt].lo, n - 1)]
            in_frame = (t2 - t1) <= cfg.max_frame_width_mm + 2 * k * spacing  # still on the near frame
            inner = ha[nxt] < hb[nxt] and hb[nxt] - ha[nxt] <= cfg.max_recess_mm and not floor(ha[nxt])
            if inner:
                # where the surface comes back up (past half the recess) after the step down:
                # soon after it (a notch in the near frame) or at the far inner edge
                half = ha[nxt] + 0.5 * (hb[nxt] - ha[nxt])
                ups = [i for i in range(nxt + 1, len(steps))
                       if ha[i] > hb[i] and ha[i] >= half and not floor(ha[i]) and not floor(hb[i])]
                down = next((i for i in range(nxt + 1, len(steps)) if floor(ha[i])), None)
                first_up = ups[0] if ups and (down is None or ups[0] < down) else None
                screen_len = (t[min(steps[first_up].lo, n - 1)] - t[min(steps[nxt].hi, n - 1)]
                              if first_up is not None else np.inf)
        if problem is None and not inner:
            what = (f"expected a step down of at most {cfg.max_recess_mm:g} mm onto the screen, found a "
                    f"{ha[nxt] - hb[nxt]:+.1f} mm change in height at {at(nxt)}")
            damaged = bool(in_frame)
            problem = (f"sensor {scan.sensor}: frame at the {corner} corner broken: {what}" if in_frame else
                       f"sensor {scan.sensor}: no inner {side} edge within {cfg.max_frame_width_mm:g} mm "
                       f"of the outer one: {what}")
        elif problem is None and screen_len < min_screen:
            damaged = bool(in_frame)
            problem = (f"sensor {scan.sensor}: {'frame at the ' + corner + ' corner broken: ' if in_frame else ''}"
                       f"the surface after the outer edge is back at frame height after {screen_len:.1f} mm "
                       f"at {at(first_up)}, shorter than any screen ({min_screen:g} mm)")
        elif problem is None:
            picked.append(nxt)
            # E4: the first step from the TV down to the track; E3: the last step up from the
            # screen to frame height before it. Small steps on the screen between E2 and E3
            # (noise, dust) are left out; anything between E3 and E4 is an irregular far frame.
            if down is None:
                problem = (f"sensor {scan.sensor}: only {2 + bool(ups)} of the 4 edges: the pass ends on the "
                           f"{'far frame' if ups else 'screen'}")
            else:
                cands = [i for i in ups if i < down]
                if not cands:
                    problem = (f"sensor {scan.sensor}: no far inner {side} edge: no step up from the screen to "
                               f"the frame before the far outer edge at {at(down)}")
                elif cands[-1] + 1 != down:
                    problem = (f"sensor {scan.sensor}: far frame irregular: {down - cands[-1] - 1} more step(s) "
                               f"between the far inner edge at {at(cands[-1])} and the far outer edge at "
                               f"{at(down)}")
                else:
                    picked += [cands[-1], down]
                    screen_steps = down - nxt - 2

    # noise from the part of the pass up to the last edge used (+ one window)
    stop = min(n, (cs[picked[-1]] + 2 * k) if picked else n)
    dd = np.diff(raw[:stop])
    noise = float(_MAD * np.median(np.abs(dd - np.median(dd))) / math.sqrt(2)) if dd.size > 2 else float("nan")
    edges = tuple(make_edge(jj, slot, noise) for slot, jj in enumerate(picked))
    later = tuple(_pos(steps[jj], t, along[0], direction) for jj in range(picked[-1] + 1, len(steps))) \
        if len(picked) == 4 else ()

    heights: dict[str, float] = {}
    sig: dict[str, float] = {}
    # plateau samples between consecutive edges: [E1.hi, E2.lo), [E2.hi, E3.lo), [E3.hi, E4.lo)
    spans = {"frame_near": (0, 1), "screen": (1, 2), "frame_far": (2, 3)}
    for key, (e0, e1) in spans.items():
        if len(picked) > e1:
            a0, b0 = steps[picked[e0]].hi, steps[picked[e1]].lo
            seg = filt[a0:b0] if b0 > a0 else filt[a0:a0 + 1]
            heights[key] = h0 - float(np.median(seg))
            sig[key] = 1.2533 * noise / math.sqrt(max(seg.size, 1))
    return PassEdges(sensor=scan.sensor, corner=corner, axis=axis, direction=direction,
                     line_mm=float(np.median(across)), position_mm=pos, distance_mm=raw,
                     filtered_mm=filt, dropouts=int((~valid).sum()), edges=edges, later_mm=later,
                     noise_mm=noise, heights_mm=heights, height_sigmas_mm=sig, problem=problem,
                     damaged=damaged, screen_steps=screen_steps)


def _pos(st: _Step, t: np.ndarray, origin: float, direction: int) -> float:
    i = min(max(int(round(0.5 * (st.lo + st.hi))), 0), t.shape[0] - 1)
    return float(origin + direction * t[i])
