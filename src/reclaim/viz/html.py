"""``report.html``: one self-contained page per analysis (pictures embedded, no scripts, no network).

The page shows the overlay, then one table per entity list (components, screws, wires, gaps),
the predicates, affordances and changes, the per-block timings, the models and the warnings.
Every value comes from the :class:`~reclaim.scene.SceneReport`; text is escaped.
"""

from __future__ import annotations

import base64
import html
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..scene import SceneReport

__all__ = ["report_html"]

_CSS = """
body{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:1200px;color:#222}
h1{font-size:20px;margin:0 0 4px} h2{font-size:16px;margin:22px 0 6px;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:4px 0 8px;font-size:13px} td,th{padding:3px 8px;border-bottom:1px solid #eee;
text-align:left;vertical-align:top} th{background:#f6f6f6} td.n{text-align:right;font-variant-numeric:tabular-nums}
img{max-width:100%;border:1px solid #ccc} .muted{color:#777} .warn{color:#a40}
"""


def _png_data_uri(rgb: np.ndarray) -> str:
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb[..., :3]), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV failure
        return ""
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _fmt(v: Any) -> str:
    if v is None:
        return "<span class=muted>-</span>"
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}"
    if isinstance(v, np.ndarray):
        return html.escape(np.array2string(np.round(v, 4), separator=", ", max_line_width=200))
    if isinstance(v, list | tuple):
        return html.escape(", ".join(str(x) for x in v))
    return html.escape(str(v))


def _table(head: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    rows = list(rows)
    if not rows:
        return "<p class=muted>none</p>"
    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(
            f"<td class=n>{_fmt(v)}</td>" if isinstance(v, int | float | np.number) else f"<td>{_fmt(v)}</td>"
            for v in r) + "</tr>")
    return "".join(out) + "</table>"


def _world(e: Any) -> Any:
    w = getattr(e, "world_xyz", None)
    return None if w is None else np.round(np.asarray(w), 4)


def report_html(report: SceneReport, *, overlay: np.ndarray | None = None, title: str = "reclaim analysis") -> str:
    """The report as one HTML page (the overlay, when given, embedded as PNG)."""
    s = report.scene
    parts = [f"<!doctype html><html><head><meta charset=utf-8><title>{html.escape(title)}</title>"
             f"<style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1><p class=muted>reclaim {html.escape(str(report.version))}, "
             f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(report.created or time.time()))}; "
             f"{len(s.components)} components, {len(s.screws)} screws, {len(s.wires)} wires, {len(s.gaps)} gaps; "
             f"frame {html.escape(str(s.frame))}</p>"]
    if overlay is not None:
        parts.append(f"<img alt=overlay src='{_png_data_uri(overlay)}'>")
    parts.append("<h2>Components</h2>" + _table(
        ["id", "label", "score", "box (px)", "centre (px)", "area (px)", "world (m)"],
        [(c.id, c.label, c.score, np.round(c.bbox_xyxy).astype(int).tolist(), np.round(c.center_xy, 1),
          c.area_px, _world(c)) for c in s.components]))
    parts.append("<h2>Screws</h2>" + _table(
        ["id", "label", "score", "head type", "type score", "bit", "centre (px)", "radius (px)", "radius (mm)",
         "world (m)"],
        [(x.id, x.label, x.score, x.head_type, x.type_score, x.bit, np.round(x.center_xy, 1), x.radius_px,
          x.radius_mm, _world(x)) for x in s.screws]))
    parts.append("<h2>Wires</h2>" + _table(
        ["id", "score", "length (px)", "width (px)", "end points (px)", "cut points (px)"],
        [(w.id, w.score, w.length_px, w.width_px, np.round(w.endpoints_xy, 1), np.round(w.cut_points_xy, 1))
         for w in s.wires]))
    parts.append("<h2>Gaps</h2>" + _table(
        ["id", "score", "volume (cm3)", "method", "points", "depth (m)", "centre (m)", "lever at (m)"],
        [(g.id, g.score, g.volume_cm3, g.volume_method, g.n_points, g.depth_m, np.round(g.center_xyz, 4),
          None if g.lever_at is None else np.round(g.lever_at, 4)) for g in s.gaps]))
    parts.append("<h2>Predicates</h2>" + _table(
        ["name", "arguments", "value", "parameters"],
        [(p.name, list(p.args), p.value, p.params or None) for p in s.predicates]))
    parts.append("<h2>Affordances</h2>" + _table(
        ["name", "target", "parameters"], [(a.name, a.target, a.params or None) for a in s.affordances]))
    parts.append("<h2>Changes since the last look</h2>" + _table(
        ["change", "entity", "previous", "details"],
        [(c.change, c.entity, c.previous, c.details or None) for c in s.changes]))
    parts.append("<h2>Timings (s)</h2>" + _table(["block", "seconds"], sorted(report.timings.items())))
    if report.models:
        parts.append("<h2>Models</h2>" + _table(["block", "version"], sorted(report.models.items())))
    if report.warnings:
        parts.append("<h2>Warnings</h2><ul>" + "".join(f"<li class=warn>{html.escape(w)}</li>"
                                                       for w in report.warnings) + "</ul>")
    parts.append("<h2>Plain text</h2><pre>" + html.escape(report.to_text()) + "</pre></body></html>")
    return "\n".join(parts)
