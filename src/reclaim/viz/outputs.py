"""The files of one analysis: scene.json, report.txt, overlay.png, report.html (and scene.rrd).

Each file is written atomically (a reader never sees half a file; an interrupted run leaves the
previous file in place).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..scene import Observation, SceneReport

__all__ = ["write_report_outputs"]


def write_report_outputs(out: str | Path, report: SceneReport, *, rgb: np.ndarray | None = None,
                         gap_outlines: dict[str, np.ndarray] | None = None,
                         observation: Observation | None = None, rerun: bool = True) -> list[str]:
    """Write the analysis' files into ``out``; returns their names.

    ``scene.rrd`` (for the Rerun viewer) is written when ``rerun`` and the ``rerun-sdk`` package
    is installed (the ``viz`` extra).
    """
    from ..io._atomic import atomic_write
    from ..io.images import write_image
    from .html import report_html
    from .overlay import draw_overlay

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "scene.json", report.to_json(indent=1))
    atomic_write(out / "report.txt", report.to_text() + "\n")
    written = ["scene.json", "report.txt"]
    ov = None
    if rgb is not None:
        ov = draw_overlay(rgb, report.scene, gap_outlines_px=gap_outlines or {})
        write_image(out / "overlay.png", ov)
        written.append("overlay.png")
    atomic_write(out / "report.html", report_html(report, overlay=ov))
    written.append("report.html")
    if rerun:
        try:
            from .rerun import write_rrd
        except ImportError:
            pass
        else:
            if write_rrd(out / "scene.rrd", report, observation=observation, rgb=rgb):
                written.append("scene.rrd")
    return written
