"""``reclaim lcd``: LCD TV frame removal from the two ultrasonic scans.

    reclaim lcd SENSOR1.csv SENSOR2.csv [--corner top-right|bottom-left] [--json] [--gcode OUT]
    reclaim lcd SENSOR1.csv SENSOR2.csv SENSOR1_BL.csv SENSOR2_BL.csv     # both corners
    reclaim lcd simulate --width 800 --height 480 --out DIR

``lcd`` is a group with the commands ``path`` (the default: ``reclaim lcd S1 S2`` means
``reclaim lcd path S1 S2``) and ``simulate``. Exit status: 0 a path is proposed, 1 no path
(refused, rescan or manual mode; the reasons go to stderr), 2 bad input.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from typer.core import TyperGroup

_COMMANDS = ("path", "simulate")


class _DefaultToPath(TyperGroup):
    """A group whose first argument, when it is not a command name, goes to ``path``."""

    def parse_args(self, ctx, args):  # noqa: D102
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
            args = ["path", *args]
        return super().parse_args(ctx, args)


def _config(config_file: Path | None, sets: list[str] | None):
    from ..config import load_config

    return load_config(config_file, [f"lcd.{s}" for s in (sets or [])] or None).lcd


def path_cmd(
    scans: Annotated[list[Path], typer.Argument(
        help="SENSOR1.csv SENSOR2.csv from the start corner, optionally followed by the pair from "
             "the other corner", show_default=False)],
    corner: Annotated[str | None, typer.Option(
        "--corner", help="start corner of the (first) pair: top-right or bottom-left; "
                         "default: the files' header, else top-right")] = None,
    damaged: Annotated[list[str] | None, typer.Option(
        "--damaged", help="a corner the operator found damaged (repeatable)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON")] = False,
    gcode: Annotated[Path | None, typer.Option("--gcode", help="write the G-code proposal here")] = None,
    out_json: Annotated[Path | None, typer.Option("--out", help="write the result JSON here")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="write a PNG of the scans and the path")] = None,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="LcdConfig override key=value, e.g. safety_margin_mm=8 (repeatable)")] = None,
) -> None:
    """Measure the TV from the scans and propose the milling path (nothing is sent to a machine)."""
    from ..errors import InputError
    from ..lcd import other_corner, plan, plan_tv, plot_scan, read_scan

    cfg = _config(config_file, sets)
    if len(scans) not in (2, 4):
        raise InputError(f"expected 2 or 4 scan files (sensor 1, sensor 2 per corner), found {len(scans)}")
    s1, s2 = read_scan(scans[0], sensor=1), read_scan(scans[1], sensor=2)
    first = corner or s2.corner or s1.corner or "top-right"
    pairs = {first: (s1, s2)}
    if len(scans) == 4:
        alt = other_corner(first)
        b1, b2 = read_scan(scans[2], sensor=1), read_scan(scans[3], sensor=2)
        for s in (b1, b2):
            if s.corner not in (None, alt):
                raise InputError(f"expected a scan from the {alt} corner, found its header 'corner: {s.corner}'",
                                 path=s.source)
        pairs[alt] = (b1, b2)
    dmg = list(damaged or [])
    res = plan_tv(pairs, damaged=dmg, config=cfg) if len(pairs) == 2 else \
        plan(s1, s2, corner=first, damaged=dmg, config=cfg)
    if plot is not None:
        plot_scan(res, out=plot)
    if out_json is not None:
        from ..io._atomic import atomic_write

        atomic_write(out_json, res.to_json(config=cfg) + "\n")
    if res.ok and gcode is not None:
        from ..io._atomic import atomic_write

        atomic_write(gcode, res.gcode())
    if as_json:
        typer.echo(res.to_json(config=cfg))
    elif res.ok:
        g, p = res.geometry, res.path
        s = g.sigmas_mm
        typer.echo("PROPOSAL (operator confirms the start point; nothing sent to a machine)")
        typer.echo(f"corner     {res.corner}" + (f"  (damaged: {', '.join(res.damaged_corners)})"
                                                  if res.damaged_corners else ""))
        typer.echo(f"W x H      {g.width_mm:.1f} ± {s['width']:.1f} x {g.height_mm:.1f} ± {s['height']:.1f} mm")
        typer.echo("frames     " + ", ".join(f"{k} {v:.1f}" for k, v in g.frame_mm.items()) + " mm")
        typer.echo(f"screen     z = {g.screen_z_mm:.1f} mm, recess {g.recess_mm:.1f} mm, "
                   f"cut depth {p.cut_depth_mm:.1f} mm (z = {p.z_cut_mm:.1f})")
        typer.echo(f"start      X{p.start_xy_mm[0]:.2f} Y{p.start_xy_mm[1]:.2f}, anticlockwise, "
                   f"back to X{p.initial_xy_mm[0]:.2f} Y{p.initial_xy_mm[1]:.2f}")
        if gcode is not None:
            typer.echo(f"G-code     {gcode}")
    if not res.ok:
        typer.echo(f"no path ({res.mode}): " + "; ".join(res.reasons), err=True)
        raise typer.Exit(1)


def simulate_cmd(
    out: Annotated[Path, typer.Option("--out", help="folder for the CSV files and truth.json")],
    width: Annotated[float, typer.Option("--width", help="TV width W (mm)")] = 800.0,
    height: Annotated[float, typer.Option("--height", help="TV height H (mm)")] = 480.0,
    frame: Annotated[list[float] | None, typer.Option(
        "--frame", help="frame width (mm): once for all sides or four times: left right top bottom")] = None,
    thickness: Annotated[float, typer.Option(help="frame top above the track (mm)")] = 60.0,
    recess: Annotated[float, typer.Option(help="screen below the frame top (mm)")] = 6.0,
    bezel: Annotated[str, typer.Option(help="beyond the 4th edge: plain, round or bumps")] = "bumps",
    noise: Annotated[float, typer.Option(help="reading noise, 1 sigma (mm)")] = 0.5,
    dropouts: Annotated[float, typer.Option(help="share of readings without an echo")] = 0.02,
    outliers: Annotated[float, typer.Option(help="share of outlier echoes")] = 0.01,
    damaged: Annotated[list[str] | None, typer.Option("--damaged", help="damaged corner (repeatable)")] = None,
    offset: Annotated[float, typer.Option(help="gap between fixation edge and TV (mm)")] = 0.0,
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
) -> None:
    """Write simulated scans (sensor{1,2}_{corner}.csv for both corners) and truth.json."""
    import numpy as np

    from ..errors import InputError
    from ..lcd import simulate_scan

    fr = list(frame or [20.0])
    if len(fr) not in (1, 4):
        raise InputError(f"--frame: expected 1 or 4 values, found {len(fr)}")
    tv = simulate_scan(np.random.default_rng(seed), width_mm=width, height_mm=height,
                       frame_widths=fr[0] if len(fr) == 1 else tuple(fr), thickness_mm=thickness,
                       recess_mm=recess, bezel=bezel, noise_mm=noise, dropout_rate=dropouts,
                       outlier_rate=outliers, damaged=tuple(damaged or ()), offset_mm=offset)
    for p in tv.write(out):
        typer.echo(str(p))


def register(app: typer.Typer) -> None:
    """Add the ``lcd`` group (``path``, the default, and ``simulate``) to ``app``."""
    lcd = typer.Typer(cls=_DefaultToPath, no_args_is_help=True, rich_markup_mode=None,
                      help="LCD TV frame removal: scans -> TV geometry -> proposed milling path "
                           "(JSON, G-code). `reclaim lcd S1.csv S2.csv` = `reclaim lcd path S1.csv S2.csv`.")
    lcd.command("path")(path_cmd)
    lcd.command("simulate")(simulate_cmd)
    app.add_typer(lcd, name="lcd")
