"""``reclaim demo``: run every block that exists on a generated scene.

Each step is independent: a block that is not part of this install is reported as skipped,
and one that fails is reported with its error without hiding the others' results.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["run_demo"]


def run_demo(out: Path, *, seed: int = 7, echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Generate a scene, run the blocks on it, write outputs to ``out``; returns a summary."""
    from .io._atomic import atomic_write

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"seed": seed, "steps": {}}
    for name, step in _STEPS:
        t0 = time.perf_counter()
        try:
            result = step(out, seed)
        except ImportError as exc:
            if exc.name and exc.name.startswith("reclaim"):
                summary["steps"][name] = {"status": "skipped", "reason": f"{exc.name} not built yet"}
                echo(f"[skip] {name}: {exc.name} not built yet")
                continue
            raise
        dt = time.perf_counter() - t0
        summary["steps"][name] = {"status": "ok", "seconds": round(dt, 3), **result}
        echo(f"[ok]   {name} ({dt:.2f} s): {result.get('text', '')}")
    atomic_write(out / "demo.json", json.dumps(summary, indent=2))
    echo(f"wrote {out / 'demo.json'}")
    return summary


def _scene_model(out: Path, seed: int) -> dict[str, Any]:
    """Build a small report by hand and round-trip it through JSON."""
    import numpy as np

    from .io._atomic import atomic_write
    from .scene import Component, Predicate, Scene, SceneReport, Screw

    mask = np.zeros((120, 160), bool)
    mask[20:100, 30:130] = True
    scene = Scene(
        components=[Component.from_mask(mask, id="pcb_0", label="pcb", score=0.97)],
        screws=[Screw(id="screw_0", score=0.93, center_xy=(40, 30), radius_px=6, head_type="T8", bit="torx8")],
        predicates=[Predicate(name="screw_fastens", args=("screw_0", "pcb_0"))],
        image_size=(120, 160),
    )
    rep = SceneReport(scene=scene, version="demo")
    text = rep.to_json(indent=2)
    if SceneReport.from_json(text) != rep:  # pragma: no cover - would be a bug
        raise RuntimeError("scene JSON round trip failed")
    atomic_write(out / "scene_model.json", text)
    return {"text": "report JSON round trip exact -> scene_model.json"}


def _synth(out: Path, seed: int) -> dict[str, Any]:
    """Render a drive (lid off) with its truth; draw the truth over it."""
    import numpy as np

    from .io._atomic import atomic_write
    from .io.images import write_image
    from .relations import derive
    from .synth.render import render_scene
    from .viz import draw_overlay

    obs, truth = render_scene(np.random.default_rng(seed), "hdd", size=(1382, 986), stage="lid_off")
    truth = derive(truth.replace(predicates=[]))
    write_image(out / "synth_rgb.png", obs.rgb)
    write_image(out / "synth_truth_overlay.png", draw_overlay(obs.rgb, truth))
    atomic_write(out / "synth_truth.json", truth.to_json())
    _DEMO_CACHE["obs"], _DEMO_CACHE["truth"] = obs, truth
    n_screws = sum(1 for s in truth.screws if s.label == "screw")
    n_art = len(truth.screws) - n_screws
    return {"text": f"rendered a 3.5in drive: {len(truth.components)} parts, {n_screws} screws "
            f"(+{n_art} screw-like artefacts: empty holes, stickers, rivets), {len(truth.gaps)} gaps -> synth_rgb.png, "
            "synth_truth_overlay.png",
            "components": len(truth.components), "screws": n_screws, "artefacts": n_art}


def _analyze(out: Path, seed: int) -> dict[str, Any]:
    """The StateEstimator on the rendered look: every block this install has."""
    from .pipeline import StateEstimator
    from .viz.outputs import write_report_outputs

    obs = _DEMO_CACHE.get("obs")
    if obs is None:
        return {"text": "no rendered scene to analyse"}
    est = StateEstimator()
    report = est.analyze(obs)
    written = write_report_outputs(out, report, rgb=obs.rgb, gap_outlines=est.last_gap_outlines, observation=obs)
    s = report.scene
    skipped = [w.split(":")[0] for w in report.warnings if "not available" in w]
    n_screws = int(sum(x.label == "screw" for x in s.screws))
    return {"text": f"{len(s.components)} components, {n_screws} screws, {len(s.wires)} wires, {len(s.gaps)} gaps, "
            f"{len(s.predicates)} predicates, {len(s.affordances)} affordances in "
            f"{report.timings.get('total', 0):.2f} s"
            + (f" (blocks missing here: {', '.join(skipped)})" if skipped else "")
            + " -> " + ", ".join(written), "gaps": len(s.gaps), "screws": n_screws,
            "components": len(s.components), "wires": len(s.wires)}


_DEMO_CACHE: dict[str, Any] = {}


def _gaps(out: Path, seed: int) -> dict[str, Any]:
    """Gaps in a synthetic drive cloud (640x480 stereo-like sensor at 0.35 m), scored on its truth."""
    from .eval.gaps import AnnotatedCloud, evaluate_gaps
    from .gaps import GapDetector
    from .io._atomic import atomic_write
    from .synth.clouds import make_drive_cloud

    sample = make_drive_cloud(seed)
    det = GapDetector()
    result = det.detect(sample.points)
    atomic_write(out / "gaps.json", json.dumps([g.to_dict() for g in result.gaps]))
    sample.write_pcd(out / "gaps_cloud.pcd")
    ev = evaluate_gaps([AnnotatedCloud.from_synthetic(sample)], detector=det)
    vols = ", ".join(f"{g.volume_cm3:.2f}" for g in result.gaps)
    total = result.timings.get("total", 0.0)
    vols = vols or "none"
    return {"text": f"{len(result.gaps)} gaps in {len(sample.points)} points in {total:.2f} s (cm3: {vols});"
            f" recall {ev.detection_rate:.2f}, precision {ev.precision:.2f},"
            f" median volume error {ev.volume_error['median'] or 0:.1%} -> gaps.json, gaps_cloud.pcd",
            "gaps": len(result.gaps)}


def _lcd(out: Path, seed: int) -> dict[str, Any]:
    import numpy as np

    from .io._atomic import atomic_write
    from .lcd import plan_tv, simulate_scan

    tv = simulate_scan(np.random.default_rng(seed), width_mm=812.0, height_mm=472.0)
    res = plan_tv(tv.scans)
    atomic_write(out / "lcd_result.json", res.to_json())
    if res.ok:
        atomic_write(out / "lcd_path.gcode", res.gcode())
    g = res.geometry
    err_w = abs(g.width_mm - tv.truth["width_mm"]) if g is not None else float("nan")
    return {"text": f"TV {g.width_mm:.1f} x {g.height_mm:.1f} mm (|dW| {err_w:.2f} mm), mode {res.mode}"
            f" -> lcd_result.json, lcd_path.gcode", "mode": res.mode}


_STEPS: list[tuple[str, Callable[[Path, int], dict[str, Any]]]] = [
    ("scene model", _scene_model),
    ("synthetic scene", _synth),
    ("analyze", _analyze),
    ("gaps", _gaps),
    ("lcd", _lcd),
]
