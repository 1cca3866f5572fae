"""A figure of one TV's scan: both passes with their edges, and the top view with the path."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .plan import LcdResult

__all__ = ["plot_scan"]

_EDGE_COLOURS = {"outer": "tab:red", "inner": "tab:blue"}


def plot_scan(result: LcdResult, *, out: str | os.PathLike[str] | None = None,
              corner: str | None = None, title: str | None = None, dpi: int = 120) -> Figure:
    """Plot the passes of ``result`` (readings, filtered signal, the four edges, ignored steps)
    and a top view of the measured TV, the scan lines and the milling path.

    Args:
        result: an :class:`~reclaim.lcd.plan.LcdResult` (with or without a path).
        out: PNG file to write (atomically); ``None`` = only return the figure.
        corner: which corner's passes; defaults to the result's corner, else the last tried.
        title: figure title; defaults to a summary of the result.
        dpi: resolution of the PNG.

    Returns:
        The matplotlib figure (Agg backend).
    """
    from matplotlib.figure import Figure  # a bare Figure renders with Agg; no pyplot state

    corner = corner or result.corner or (list(result.passes)[-1] if result.passes else None)
    passes = result.passes.get(corner, {}) if corner else {}
    fig = Figure(figsize=(15, 12.5), layout="constrained")
    gs = fig.add_gridspec(3, 4, width_ratios=[1.5, 1.5, 1, 1], height_ratios=[1, 1, 1.3])
    for row, sensor in enumerate((2, 1)):
        ax = fig.add_subplot(gs[row, 0:2])
        zooms = (fig.add_subplot(gs[row, 2]), fig.add_subplot(gs[row, 3]))
        p = passes.get(sensor)
        if p is None:
            for a_ in (ax, *zooms):
                a_.set_axis_off()
            continue
        _plot_pass(ax, p, corner, labels=False)
        ax.legend(fontsize=7, loc="lower right")
        for z, (i0, i1), what in zip(zooms, ((0, 1), (2, 3)), ("near frame", "far frame"), strict=True):
            if len(p.edges) <= i0:
                z.set_axis_off()
                continue
            e0 = p.edges[i0].position_mm
            e1 = p.edges[min(i1, len(p.edges) - 1)].position_mm
            lo, hi = min(e0, e1) - 15, max(e0, e1) + 15
            _plot_pass(z, p, corner, labels=True, window=(lo, hi))
            z.set_title(f"sensor {sensor}, {what} (zoom)", fontsize=9)
    # top view
    g = result.geometry
    top = fig.add_subplot(gs[2, 0:3])
    top.set_aspect("equal")
    top.set_title("top view (track frame)", fontsize=9)
    xs, ys = [], []
    if g is not None:
        for xyxy, style, lab in ((g.outer_xyxy_mm, dict(color="tab:red"), "TV outline"),
                                 (g.inner_xyxy_mm, dict(color="tab:blue"), "screen")):
            x0, y0, x1, y1 = xyxy
            top.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], lw=1.2, label=lab, **style)
            xs += [x0, x1]
            ys += [y0, y1]
    if result.path is not None:
        r = result.path.rectangle_xy_mm
        top.plot(r[:, 0], r[:, 1], "-", color="tab:green", lw=1.5, label="tool centre (anticlockwise)")
        for a, b in zip(r[:-1], r[1:], strict=True):  # cutting direction, mid-side
            m = 0.5 * (a + b)
            top.annotate("", xy=m + 0.06 * (b - a), xytext=m - 0.06 * (b - a),
                         arrowprops=dict(arrowstyle="-|>", color="tab:green", lw=1.5))
        top.plot(*result.path.start_xy_mm, "o", color="tab:green", label="start point")
        top.plot(*result.path.initial_xy_mm, "k^", label="initial position")
        xs.append(result.path.initial_xy_mm[0])
        ys.append(result.path.initial_xy_mm[1])
    for sensor, p in passes.items():
        a, b = float(p.position_mm.min()), float(p.position_mm.max())
        seg = ([a, b], [p.line_mm] * 2) if p.axis == "x" else ([p.line_mm] * 2, [a, b])
        top.plot(*seg, "--", lw=0.8, color="tab:orange" if sensor == 2 else "tab:purple",
                 label=f"sensor {sensor} pass")
        xs += seg[0]
        ys += seg[1]
    if xs:
        top.axhspan(-15, 0, color="0.75", label="fixation edge")
        top.set_xlim(min(xs) - 30, max(xs) + 30)
        top.set_ylim(min(min(ys), -15) - 30, max(ys) + 30)
    top.set_xlabel("x (mm)")
    top.set_ylabel("y (mm)")
    top.legend(fontsize=7, loc="upper left")
    info = fig.add_subplot(gs[2, 3])
    info.set_axis_off()
    info.text(0, 1, _summary(result), va="top", ha="left", family="monospace", fontsize=8,
              transform=info.transAxes, wrap=True)
    if title is None:
        if result.ok and g is not None:
            title = (f"{corner}: W = {g.width_mm:.1f} ± {g.sigmas_mm['width']:.2f} mm, "
                     f"H = {g.height_mm:.1f} ± {g.sigmas_mm['height']:.2f} mm, frames "
                     + ", ".join(f"{k} {v:.1f}" for k, v in g.frame_mm.items())
                     + f" mm; cut depth {result.path.cut_depth_mm:.1f} mm")
        else:
            title = f"{result.mode}: " + "; ".join(result.reasons)
    fig.suptitle(title, fontsize=10)
    if out is not None:
        from ..io._atomic import atomic_path

        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    return fig


def _plot_pass(ax, p, corner, *, labels: bool, window: tuple[float, float] | None = None) -> None:
    import numpy as np

    pos, raw, filt = p.position_mm, p.distance_mm, p.filtered_mm
    sel = np.ones(pos.shape, bool) if window is None else (pos >= window[0]) & (pos <= window[1])
    ax.plot(pos[sel], raw[sel], ".", ms=2 if window is None else 4, color="0.55", label="readings")
    ax.plot(pos[sel], filt[sel], "-", lw=1.0, color="k", label="median filtered")
    if sel.any():
        ymin, ymax = float(filt[sel].min()), float(filt[sel].max())
    else:
        ymin, ymax = float(filt.min()), float(filt.max())
    pad = max(3.0, 0.08 * (ymax - ymin))
    shown = [e for e in p.edges if window is None or window[0] <= e.position_mm <= window[1]]
    for i, e in enumerate(shown):
        ax.axvline(e.position_mm, color=_EDGE_COLOURS[e.kind], lw=1.2)
        if labels and window is not None:
            # labels point into the gap between the two edges, one above the other
            frac = (e.position_mm - window[0]) / (window[1] - window[0])
            right_half = (frac > 0.5) != (p.direction < 0)  # on screen, after inverting x
            ax.annotate(f"{e.name}\n{e.position_mm:.2f} ± {e.sigma_mm:.2f}", (e.position_mm, ymax + pad),
                        xytext=(-3 if right_half else 3, 3 + 24 * i), textcoords="offset points",
                        fontsize=7, color=_EDGE_COLOURS[e.kind], va="bottom",
                        ha="right" if right_half else "left")
    for v in p.later_mm:
        if window is None or window[0] <= v <= window[1]:
            ax.axvline(v, color="0.5", lw=0.8, ls=":")
    if p.later_mm and window is None:
        ax.plot([], [], color="0.5", ls=":", label="later steps (ignored)")
    if window is None:
        ax.plot([], [], color=_EDGE_COLOURS["outer"], label="outer edges")
        ax.plot([], [], color=_EDGE_COLOURS["inner"], label="inner edges")
    ax.set_ylim(ymax + pad, ymin - pad)  # distance grows downwards: the picture is the surface
    if window is not None:
        ax.set_xlim(*window)
    if p.direction < 0:
        ax.invert_xaxis()
    ax.set_xlabel(f"{p.axis} (mm, track frame; head travels {'+' if p.direction > 0 else '-'}{p.axis})")
    ax.set_ylabel("distance (mm)")
    if window is None:
        state = "ok" if p.ok else ("DAMAGED" if p.damaged else "problem")
        ax.set_title(f"sensor {p.sensor}: {p.axis}-pass at {'y' if p.axis == 'x' else 'x'} = "
                     f"{p.line_mm:.0f} mm from the {corner} corner: {state}; noise {p.noise_mm:.2f} mm, "
                     f"{p.dropouts} without echo", fontsize=9)
    ax.grid(alpha=0.3)


def _summary(result) -> str:
    lines = [f"mode:   {result.mode}", f"corner: {result.corner}"]
    if result.damaged_corners:
        lines.append("damaged: " + ", ".join(result.damaged_corners))
    g = result.geometry
    if g is not None:
        s = g.sigmas_mm
        lines += [f"W = {g.width_mm:8.2f} ± {s['width']:.2f} mm", f"H = {g.height_mm:8.2f} ± {s['height']:.2f} mm"]
        lines += [f"frame {k:<6} {v:6.2f} ± {s['frame_' + k]:.2f}" for k, v in g.frame_mm.items()]
        lines += [f"frame top z  {g.frame_top_z_mm:6.2f} mm", f"screen z     {g.screen_z_mm:6.2f} mm",
                  f"recess       {g.recess_mm:6.2f} mm"]
    if result.path is not None:
        pth = result.path
        lines += [f"cut depth    {pth.cut_depth_mm:6.2f} mm", f"z cut/safe   {pth.z_cut_mm:.2f} / {pth.z_safe_mm:.2f}",
                  f"start  X{pth.start_xy_mm[0]:.1f} Y{pth.start_xy_mm[1]:.1f}",
                  f"return X{pth.initial_xy_mm[0]:.1f} Y{pth.initial_xy_mm[1]:.1f}",
                  "PROPOSAL: operator confirms", "the start point before cutting"]
    for r in result.reasons:
        import textwrap

        lines += textwrap.wrap("- " + r, 34)
    return "\n".join(lines)
