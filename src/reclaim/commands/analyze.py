"""``reclaim analyze``: one look (image, cloud or depth, rig) -> scene.json, overlay.png, report.txt."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    app.command("analyze")(analyze)


def analyze(
    image: Annotated[Path | None, typer.Argument(help="top-down RGB photo (PNG/JPEG/TIFF)")] = None,
    cloud: Annotated[Path | None, typer.Option("--cloud", help="point cloud (PLY/PCD/NPY), rig's cloud frame")] = None,
    depth: Annotated[Path | None, typer.Option("--depth", help="depth aligned with IMAGE (mm PNG, TIFF, .npy)")] = None,
    rig: Annotated[Path | None, typer.Option("--rig", help="calibration (OpenCV YAML, ROS camera_info)")] = None,
    session: Annotated[str | None, typer.Option("--session", help="bookkeeping session (history in OUT)")] = None,
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("out/analyze"),
    config: Annotated[Path | None, typer.Option("--config", help="YAML configuration")] = None,
    overrides: Annotated[list[str] | None, typer.Option("--set", help="key=value override (repeatable)")] = None,
    table_angle: Annotated[float, typer.Option(help="table angle of the image (deg)")] = 0.0,
    cloud_angle: Annotated[float | None, typer.Option(help="table angle of the cloud (deg; default: image's)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the report JSON instead of the summary")] = False,
) -> None:
    """Analyse one look and write scene.json, overlay.png and report.txt to OUT."""
    from ..config import load_config
    from ..errors import InputError
    from ..pipeline import StateEstimator
    from ..scene import Observation, Rig
    from ..viz.outputs import write_report_outputs

    if image is None and cloud is None:
        raise InputError("analyze: expected an IMAGE and/or --cloud, found neither")
    if out.exists() and not out.is_dir():
        raise InputError("expected an output folder, found a file", path=out)
    cfg = load_config(config, overrides or None)
    rig_obj = None
    if rig is not None:
        from ..io.calibration import read_calibration

        cal = read_calibration(rig)
        rig_obj = cal if isinstance(cal, Rig) else Rig(cameras={cal.name: cal}, rgb_camera=cal.name,
                                                       cloud_frame=cal.name)
    looks = []
    rgb = None
    if image is not None:
        from ..io.images import read_depth, read_image

        rgb = read_image(image)
        dmap = read_depth(depth) if depth is not None else None
        if dmap is not None and dmap.shape != rgb.shape[:2]:
            raise InputError(f"expected a depth map of the image's size {rgb.shape[:2]}, found {dmap.shape}",
                             path=depth)
        looks.append(Observation(rgb=rgb, depth=dmap, rig=rig_obj, table_angle_deg=table_angle,
                                 source={"image": str(image), **({"depth": str(depth)} if depth else {})}))
    if cloud is not None:
        from ..io.clouds import read_cloud

        c = read_cloud(cloud)
        looks.append(Observation(cloud=c.cloud, cloud_fields=c.cloud_fields, rig=rig_obj, meta=c.meta,
                                 table_angle_deg=table_angle if cloud_angle is None else cloud_angle,
                                 source={"cloud": str(cloud)}))
    out.mkdir(parents=True, exist_ok=True)
    est = StateEstimator(cfg, session_path=(out / f"session_{session}.json") if session else None,
                         session=session or "default")
    report = est.analyze(looks)
    written = write_report_outputs(out, report, rgb=rgb, gap_outlines=est.last_gap_outlines,
                                   observation=looks[0] if len(looks) == 1 else None)
    if as_json:
        typer.echo(report.to_json(indent=1))
        return
    typer.echo(report.to_text())
    t = report.timings
    typer.echo("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()))
    typer.echo(f"wrote {', '.join(str(out / w) for w in written)}")
