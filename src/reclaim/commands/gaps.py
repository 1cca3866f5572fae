"""``reclaim gaps``: gap detection in a point cloud, and its evaluation.

    reclaim gaps CLOUD [--roi x0,x1,y0,y1,z0,z1] [--clustering dbscan|hdbscan|kmeans|grid]
                       [--threshold otsu|minimum|li|yen|VALUE] [--depth-axis z|-z|...] [--json]
    reclaim gaps evaluate [PATH ...] [--synthetic N --seed S] [--json]

``gaps`` is a group with the commands ``detect`` (the default: ``reclaim gaps CLOUD`` means
``reclaim gaps detect CLOUD``) and ``evaluate``; a group class sends a first argument that is
not a command name to ``detect``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._common import default_group


def _parse_roi(text: str | None) -> list[float] | None:
    from ..errors import InputError

    if text is None:
        return None
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError as exc:
        raise InputError(f"--roi: expected 6 numbers x0,x1,y0,y1,z0,z1 (m), found {text!r}") from exc
    if len(vals) != 6:
        raise InputError(f"--roi: expected 6 numbers x0,x1,y0,y1,z0,z1 (m), found {len(vals)} in {text!r}")
    return vals


def _parse_threshold(text: str | None):
    from ..errors import InputError

    if text is None:
        return None
    t = text.strip().lower()
    if t in ("otsu", "minimum", "li", "yen"):
        return t
    try:
        return float(t)
    except ValueError as exc:
        raise InputError(f"--threshold: expected otsu, minimum, li, yen or a depth in metres, found {text!r}") from exc


_CLUSTERING_HELP = ("dbscan, hdbscan, kmeans or grid, against either surface (default: DBSCAN against the rim "
                    "plane, grid regions against the local surface)")


def _config(config_file: Path | None, sets: list[str] | None, **fields):
    from ..config import load_config

    cfg = load_config(config_file, [f"gaps.{s}" for s in (sets or [])] or None).gaps
    upd = {k: v for k, v in fields.items() if v is not None}
    if upd.get("clustering"):  # a clustering asked for by name is used against either surface
        upd["local_clustering"] = "same"
    return cfg.with_overrides(upd, where="reclaim gaps") if upd else cfg


def read_points(path: Path):
    """Read a cloud file (PLY, PCD, NPY, NPZ) into an Observation."""
    from ..errors import InputError
    from ..io.clouds import read_cloud

    if not path.is_file():
        raise InputError("no such file", path=path)
    obs = read_cloud(path)
    if obs.cloud is None:
        raise InputError("expected a point cloud, found none", path=path)
    return obs


def _gap_json(g) -> dict:
    d = g.to_dict()
    d["center"] = d["center_xyz"]
    d["hull"] = {"vertices": d["hull_vertices"], "faces": d["hull_faces"]}
    return d


def detect_cmd(
    cloud: Annotated[Path, typer.Argument(help="point cloud: .ply, .pcd, .npy or .npz (metres)", show_default=False)],
    roi: Annotated[str | None, typer.Option("--roi", help="passthrough x0,x1,y0,y1,z0,z1 in metres "
                                            "(default: the device footprint, found automatically)")] = None,
    clustering: Annotated[str | None, typer.Option("--clustering", help=_CLUSTERING_HELP)] = None,
    threshold: Annotated[str | None, typer.Option(
        "--threshold", help="otsu, minimum, li, yen or a fixed depth-axis coordinate (m)")] = None,
    depth_axis: Annotated[str | None, typer.Option(
        "--depth-axis", help="axis along which depth grows: z (camera frame), -z (z up), x, -x, y, -y")] = None,
    volume_method: Annotated[str | None, typer.Option(
        "--volume-method", help="auto, integrated or hull (the thesis' correction)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON array of gaps")] = False,
    diagnostics: Annotated[bool, typer.Option(
        "--diagnostics", help="with --json: print the whole result (stage counts, threshold, skipped)")] = False,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="GapConfig override key=value, e.g. dbscan_eps_m=0.008 (repeatable)")] = None,
) -> None:
    """Find the gaps in a point cloud (centre, volume, points, hull, lever)."""
    import json

    from .._codec import clean_json
    from ..gaps import GapDetector

    cfg = _config(config_file, sets, roi=_parse_roi(roi), clustering=clustering,
                  threshold=_parse_threshold(threshold), depth_axis=depth_axis, volume_method=volume_method)
    obs = read_points(cloud)
    res = GapDetector(cfg).detect(obs)
    if as_json:
        if diagnostics:
            d = res.to_dict()
            d["gaps"] = [_gap_json(g) for g in res.gaps]
            typer.echo(json.dumps(clean_json(d), allow_nan=False))
        else:
            typer.echo(json.dumps(clean_json([_gap_json(g) for g in res.gaps]), allow_nan=False))
        return
    from rich.console import Console
    from rich.table import Table

    con = Console(width=120)
    table = Table(title=f"{len(res.gaps)} gaps in {cloud.name} ({res.n_input} points, "
                        f"{res.timings.get('total', 0.0) * 1e3:.0f} ms)")
    for col in ("id", "center x, y, z (m)", "volume cm3", "points", "depth mm", "lever width mm", "score"):
        table.add_column(col, justify="right" if col != "id" else "left")
    for g in res.gaps:
        c = g.center_xyz
        table.add_row(g.id, f"{c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}", f"{g.volume_cm3:.3f}", str(g.n_points),
                      f"{g.depth_m * 1e3:.1f}",
                      "-" if g.lever_width_m is None else f"{g.lever_width_m * 1e3:.1f}", f"{g.score:.2f}")
    con.print(table)
    thr = "-" if res.threshold is None else f"{res.threshold:.4f} m"
    con.print(f"threshold {res.threshold_method} {thr}, surface "
              f"{'-' if res.surface_m is None else f'{res.surface_m:.4f} m'}, "
              f"{res.n_invalid} invalid points dropped, {len(res.skipped)} clusters skipped")
    for s in res.skipped:
        con.print(f"  skipped cluster {s.cluster} ({s.n_points} points): {s.reason}")
    for w in res.warnings:
        con.print(f"  warning: {w}")


def evaluate_cmd(
    paths: Annotated[list[Path] | None, typer.Argument(
        help="annotated clouds (PCD/PLY/NPZ with a per-point 'label' field) or folders of them",
        show_default=False)] = None,
    synthetic: Annotated[int, typer.Option("--synthetic", help="evaluate on N synthetic drive clouds instead")] = 0,
    seed: Annotated[int, typer.Option("--seed", help="first seed of the synthetic clouds")] = 1000,
    variant: Annotated[str, typer.Option(
        "--variant", help="synthetic variant: open, closed, emptied, backside")] = "open",
    resolution: Annotated[str, typer.Option("--resolution", help="synthetic sensor: full (640x480) or half")] = "full",
    max_distance: Annotated[float | None, typer.Option(
        "--max-distance", help="match distance between centres (m; default 0.025)")] = None,
    clustering: Annotated[str | None, typer.Option("--clustering", help=_CLUSTERING_HELP)] = None,
    threshold: Annotated[str | None, typer.Option("--threshold", help="otsu, minimum, li, yen or a value")] = None,
    depth_axis: Annotated[str | None, typer.Option("--depth-axis", help="depth axis of the files (default z)")] = None,
    volume_method: Annotated[str | None, typer.Option("--volume-method", help="auto, integrated or hull")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the evaluation as JSON")] = False,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", help="GapConfig override key=value (repeatable)")] = None,
) -> None:
    """Score the detector on annotated clouds: detection rate, precision, point/volume errors."""
    import json

    from .._codec import clean_json
    from ..errors import InputError
    from ..eval.gaps import evaluate_gaps, load_annotated, synthetic_clouds

    cfg = _config(config_file, sets, clustering=clustering, threshold=_parse_threshold(threshold),
                  depth_axis=depth_axis, volume_method=volume_method)
    if synthetic > 0 and paths:
        raise InputError("reclaim gaps evaluate: give annotated files or --synthetic N, not both")
    if synthetic > 0:
        if resolution not in ("full", "half"):
            raise InputError(f"--resolution: expected full or half, found {resolution!r}")
        kw = {} if resolution == "full" else {"width": 320, "height": 240, "fx": 500.0}
        clouds = synthetic_clouds(range(seed, seed + synthetic), variant=variant, **kw)
    elif paths:
        clouds = load_annotated(paths, depth_axis=cfg.depth_axis)
    else:
        raise InputError("reclaim gaps evaluate: expected annotated clouds (files or folders) or --synthetic N")
    ev = evaluate_gaps(clouds, config=cfg if (config_file or sets or depth_axis or clustering or threshold
                                              or volume_method) else None, max_distance=max_distance)
    if as_json:
        typer.echo(json.dumps(clean_json(ev.to_dict()), allow_nan=False))
    else:
        typer.echo(str(ev))


def register(app: typer.Typer) -> None:
    """Add the ``gaps`` group (``detect``, the default, and ``evaluate``) to ``app``."""
    gaps = typer.Typer(cls=default_group("detect"), no_args_is_help=True, rich_markup_mode=None,
                       help="Gaps in a point cloud: centre, volume, hull, lever. "
                            "`reclaim gaps CLOUD` = `reclaim gaps detect CLOUD`; "
                            "`reclaim gaps evaluate` scores the detector.")
    gaps.command("detect")(detect_cmd)
    gaps.command("evaluate")(evaluate_cmd)
    app.add_typer(gaps, name="gaps")


#: ``reclaim evaluate gaps`` is ``reclaim gaps evaluate``
evaluate = evaluate_cmd
