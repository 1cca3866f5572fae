"""The ``reclaim`` command.

Verbs live here (info, schema, config, demo, version) and in :mod:`reclaim.commands`, one module
per task, each with ``register(app)``. Library errors (:class:`~reclaim.errors.ReclaimError`)
are printed as one line on stderr and exit with status 2. Heavy libraries are imported inside
the commands, so ``reclaim --help`` starts fast.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from . import __version__
from .errors import InputError, ReclaimError

app = typer.Typer(
    name="reclaim",
    help="State estimation for robotic e-waste disassembly: components, screws, wires, gaps, "
    "world frame, predicates and bookkeeping from a photo and a point cloud.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,
)

#: command modules in reclaim/commands/, registered in this order
COMMANDS = ("synth", "gaps", "calibrate", "lcd", "screws", "components", "wires", "analyze",
            "train", "collect", "evaluate", "serve")

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp"}
CLOUD_SUFFIXES = {".ply", ".pcd", ".npy", ".npz"}
CALIB_SUFFIXES = {".yaml", ".yml", ".xml"}


def _echo_json(data: Any) -> None:
    from ._codec import clean_json

    typer.echo(json.dumps(clean_json(data), indent=2, allow_nan=False))


@app.command()
def version() -> None:
    """Print reclaim's version."""
    typer.echo(__version__)


@app.command()
def schema() -> None:
    """Print the JSON Schema of a report (reclaim.scene/1)."""
    from .scene import report_json_schema

    _echo_json(report_json_schema())


@app.command("config")
def config_cmd(
    file: Annotated[Path | None, typer.Option("--file", "-f", help="YAML file to load over the defaults")] = None,
    overrides: Annotated[list[str] | None, typer.Argument(help="key=value overrides, e.g. gaps.sor_k=50")] = None,
    describe: Annotated[bool, typer.Option("--describe", help="list every key with its description")] = False,
) -> None:
    """Print the configuration (defaults, or a file plus overrides) as YAML."""
    from .config import EstimatorConfig, load_config

    cfg = load_config(file, overrides or None)
    if describe:
        for key, default, text in EstimatorConfig.describe():
            value = getattr(_walk(cfg, key), key.rsplit(".", 1)[-1])
            typer.echo(f"{key} = {value!r}{'' if value == default else f'  (default {default!r})'}  # {text}")
        return
    typer.echo(cfg.to_yaml(), nl=False)


def _walk(cfg: Any, key: str) -> Any:
    for part in key.split(".")[:-1]:
        cfg = getattr(cfg, part)
    return cfg


def _kind_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in IMAGE_SUFFIXES:
        return "image"
    if suffix in CLOUD_SUFFIXES:
        return "cloud"
    if suffix in CALIB_SUFFIXES:
        return "calibration"
    if suffix == ".json":
        return "json"
    raise InputError(
        f"unknown file type {suffix or '(no suffix)'}; expected an image "
        f"({', '.join(sorted(IMAGE_SUFFIXES))}), a cloud ({', '.join(sorted(CLOUD_SUFFIXES))}), "
        f"a calibration ({', '.join(sorted(CALIB_SUFFIXES))}) or annotations/report (.json)",
        path=path,
    )


def describe_file(path: Path) -> dict[str, Any]:
    """Summary of any file reclaim reads (image, cloud, calibration, annotations, report)."""
    if not path.exists():
        raise InputError("file not found", path=path)
    if path.is_dir():
        raise InputError("expected a file, found a folder", path=path)
    kind = _kind_of(path)
    if kind == "image":
        from .io.images import describe_image

        return {"kind": "image", **describe_image(path)}
    if kind == "cloud":
        from .io.clouds import describe_cloud, read_cloud

        return {"kind": "cloud", **describe_cloud(read_cloud(path))}
    if kind == "calibration":
        from .io.calibration import describe_calibration

        return {"kind": "calibration", **describe_calibration(path)}
    # .json: a reclaim report/scene, or annotations
    text = path.read_bytes()
    if not text.strip():
        raise InputError("empty file; expected JSON", path=path)
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"not valid JSON ({exc})", path=path) from exc
    if isinstance(data, dict) and str(data.get("schema", "")).startswith("reclaim.scene"):
        from .scene import SceneReport

        rep = SceneReport.from_dict(data, where=str(path))
        s = rep.scene
        return {"kind": "report", "schema": data["schema"], "image_size": s.image_size,
                **{k: len(getattr(s, k)) for k in ("components", "screws", "wires", "gaps",
                                                     "predicates", "affordances", "changes")}}
    from .io.annotations import describe_annotations

    return {"kind": "annotations", **describe_annotations(path)}


@app.command()
def info(
    files: Annotated[list[Path], typer.Argument(help="images, clouds, calibration or annotation files")],
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Summarise images, point clouds, calibration and annotation files."""
    out = [{"file": str(f), **describe_file(f)} for f in files]
    if as_json:
        _echo_json(out if len(out) > 1 else out[0])
        return
    for item in out:
        typer.echo(item["file"])
        for k, v in item.items():
            if k == "file":
                continue
            typer.echo(f"  {k}: {_fmt(v)}")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={_fmt(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="folder for the demo's outputs")] = Path("out/demo"),
    seed: Annotated[int, typer.Option(help="seed of the generated scene")] = 7,
) -> None:
    """Run every block that exists on a generated scene and write what it found to OUT."""
    from .demo import run_demo

    run_demo(out, seed=seed, echo=typer.echo)


def _register_commands() -> None:
    from .commands._common import optional_module

    for name in COMMANDS:
        mod = optional_module(f"reclaim.commands.{name}")
        if mod is not None:  # None: that block has no command in this install
            mod.register(app)


_register_commands()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``reclaim`` command; returns the exit status.

    Usage errors are handled by click (message, exit status 2); reclaim's own errors are
    printed as ``error: <file>: <what was expected and found>`` with exit status 2.
    """
    try:
        app(args=argv, prog_name="reclaim")
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except ReclaimError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
