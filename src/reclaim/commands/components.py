"""``reclaim components``: component instance segmentation, its training and its evaluation.

    reclaim components IMAGE [--json] [--overlay PNG] [--weights W] [--score-threshold T] [--tile]
    reclaim components classes [--family hdd|gpu] [--json]
    reclaim components evaluate [ANN --images DIR | --synthetic N --seed S] [--json]
    reclaim train components ANN --images DIR --out MODEL [--init MODEL] [--epochs N] ...
    reclaim evaluate components ...   (= reclaim components evaluate)

``components`` is a group whose default command is ``segment``: ``reclaim components IMAGE``
means ``reclaim components segment IMAGE``. Torch is imported only inside the commands.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._common import default_group

__all__ = ["register", "segment_cmd", "classes_cmd", "evaluate", "train"]


def _config(config_file: Path | None, sets: list[str] | None, **fields):
    from ..config import load_config

    cfg = load_config(config_file, [f"components.{s}" for s in (sets or [])] or None).components
    upd = {k: v for k, v in fields.items() if v is not None}
    return cfg.with_overrides(upd, where="reclaim components") if upd else cfg


def _threads(n: int | None) -> None:
    if n:
        import torch

        torch.set_num_threads(int(n))


def component_json(c) -> dict:
    """One component as the CLI prints it: label, score, bbox, center, area, mask (COCO RLE), id."""
    from .._codec import mask_to_rle

    return {"id": c.id, "label": c.label, "score": round(float(c.score), 4),
            "bbox": [float(v) for v in c.bbox_xyxy], "center": [round(float(v), 2) for v in c.center_xy],
            "area_px": int(c.area_px), "mask": mask_to_rle(c.mask)}


def draw_components(rgb, comps):
    """RGB image with each component's mask tinted in its class colour, its outline and label."""
    import cv2
    import numpy as np

    from ..components.taxonomy import color_of

    out = rgb.astype(np.float32).copy()
    for c in sorted(comps, key=lambda c: -c.area_px):
        col = np.array(color_of(c.label), np.float32)
        out[c.mask] = 0.55 * out[c.mask] + 0.45 * col
    out = out.clip(0, 255).astype(np.uint8)
    t = max(1, round(max(rgb.shape[:2]) / 700))
    for c in comps:
        col = tuple(int(v) for v in color_of(c.label))
        cs, _ = cv2.findContours(c.mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, cs, -1, col, t)
        x, y = int(c.bbox_xyxy[0]), max(int(c.bbox_xyxy[1]) - 4 * t, 10 * t)
        cv2.putText(out, f"{c.label} {c.score:.2f}", (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * t, (0, 0, 0), 3 * t)
        cv2.putText(out, f"{c.label} {c.score:.2f}", (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * t, col, t)
    return out


def segment_cmd(
    image: Annotated[Path, typer.Argument(help="RGB image (PNG, JPEG, TIFF...)", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON array of components")] = False,
    overlay: Annotated[Path | None, typer.Option("--overlay", help="write the masks drawn on the image here")] = None,
    weights: Annotated[Path | None, typer.Option("--weights", help="weights file (default: the shipped model)")] = None,
    score_threshold: Annotated[float | None, typer.Option("--score-threshold", help="minimum score")] = None,
    internal_size: Annotated[int | None, typer.Option("--internal-size", help="longest side the network sees")] = None,
    tile: Annotated[bool | None, typer.Option("--tile/--no-tile", help="also look at 2x2 tiles (small parts)")] = None,
    threads: Annotated[int | None, typer.Option("--threads", help="torch CPU threads (default: torch's)")] = None,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="ComponentConfig override key=value, e.g. mask_threshold=0.4 (repeatable)")] = None,
) -> None:
    """Segment the components (platter, magnet, pcb...) of an image: label, score, box, mask."""
    import json
    import time

    from .._codec import clean_json
    from ..components import ComponentSegmenter
    from ..errors import InputError
    from ..io.images import read_image

    if not image.is_file():
        raise InputError("no such image file", path=image)
    cfg = _config(config_file, sets, weights=str(weights) if weights else None, score_threshold=score_threshold,
                  internal_size=internal_size, tile=tile)
    rgb = read_image(image)
    _threads(threads)
    seg = ComponentSegmenter(cfg)
    t0 = time.perf_counter()
    comps = seg.segment(rgb)
    dt = time.perf_counter() - t0
    if overlay is not None:
        from ..io.images import write_image

        write_image(overlay, draw_components(rgb, comps))
    if as_json:
        typer.echo(json.dumps(clean_json([component_json(c) for c in comps]), allow_nan=False))
        return
    typer.echo(f"{len(comps)} components in {image.name} ({rgb.shape[1]}x{rgb.shape[0]}, {dt * 1e3:.0f} ms, "
               f"model {seg.version})")
    for c in comps:
        b = c.bbox_xyxy
        typer.echo(f"  {c.id:<14} {c.label:<15} {c.score:.2f}  box {b[0]:.0f},{b[1]:.0f},{b[2]:.0f},{b[3]:.0f}"
                   f"  area {c.area_px} px")


def classes_cmd(
    family: Annotated[str | None, typer.Option("--family", help="hdd or gpu (default: all)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """List the component classes (name, families, colour, description)."""
    import json

    from ..components.taxonomy import classes

    cs = classes(family)
    if as_json:
        typer.echo(json.dumps([{"name": c.name, "families": list(c.families), "color": list(c.color),
                                "description": c.description} for c in cs]))
        return
    for c in cs:
        typer.echo(f"{c.name:<16} {','.join(c.families):<8} #{c.color[0]:02x}{c.color[1]:02x}{c.color[2]:02x}  "
                   f"{c.description}")


def evaluate(
    annotations: Annotated[Path | None, typer.Argument(
        help="COCO or VIA annotations of the test images", show_default=False)] = None,
    images: Annotated[Path | None, typer.Option("--images", help="folder of the annotated images")] = None,
    synthetic: Annotated[int, typer.Option("--synthetic", help="evaluate on N freshly rendered drives instead")] = 0,
    seed: Annotated[int, typer.Option("--seed", help="seed of the synthetic drives (scene i: [seed, i])")] = 424242,
    size: Annotated[str, typer.Option("--size", help="synthetic image size WIDTHxHEIGHT")] = "1382x986",
    weights: Annotated[Path | None, typer.Option("--weights", help="weights file (default: the shipped model)")] = None,
    score_threshold: Annotated[float | None, typer.Option(
        "--score-threshold", help="score for mean-F, precision, recall")] = None,
    internal_size: Annotated[int | None, typer.Option("--internal-size", help="longest side the network sees")] = None,
    tile: Annotated[bool | None, typer.Option("--tile/--no-tile", help="also look at 2x2 tiles")] = None,
    threads: Annotated[int | None, typer.Option("--threads", help="torch CPU threads")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the evaluation as JSON")] = False,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", help="ComponentConfig override (repeatable)")] = None,
) -> None:
    """Score the component segmenter: COCO mask/box AP, AP50, AP75, APs/m/l, mean-F, per class."""
    import json

    from .._codec import clean_json
    from ..components import ComponentSegmenter
    from ..components.data import load_dataset
    from ..errors import InputError
    from ..eval.components import evaluate_samples, evaluate_segmenter, synthetic_scenes

    if synthetic > 0 and annotations is not None:
        raise InputError("reclaim evaluate components: give annotations or --synthetic N, not both")
    if synthetic <= 0 and annotations is None:
        raise InputError("reclaim evaluate components: expected annotations (ANN --images DIR) or --synthetic N")
    if annotations is not None and images is None:
        raise InputError("reclaim evaluate components: --images DIR is needed with annotations")
    wh = None
    if synthetic > 0:
        try:
            w, h = (int(v) for v in size.lower().split("x"))
        except ValueError as exc:
            raise InputError(f"--size: expected WIDTHxHEIGHT, found {size!r}") from exc
        wh = (w, h)
    cfg = _config(config_file, sets, weights=str(weights) if weights else None, score_threshold=score_threshold,
                  internal_size=internal_size, tile=tile)
    _threads(threads)
    seg = ComponentSegmenter(cfg)
    if wh is not None:
        ev = evaluate_segmenter(seg, synthetic_scenes(synthetic, seed=seed, size=wh))
    else:
        samples, _ = load_dataset(annotations, images, classes=seg.classes)
        ev = evaluate_samples(seg, seg.classes, samples)
    if as_json:
        d = ev.to_dict()
        d["model"] = seg.version
        typer.echo(json.dumps(clean_json(d), allow_nan=False))
    else:
        typer.echo(f"model {seg.version}, internal size {cfg.internal_size}")
        typer.echo(ev.table())


def train(
    annotations: Annotated[Path, typer.Argument(help="COCO instances JSON or VIA project", show_default=False)],
    images: Annotated[Path, typer.Option("--images", help="folder of the images", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="weights file to write (.safetensors)", show_default=False)],
    init: Annotated[Path | None, typer.Option("--init", help="fine-tune this component model")] = None,
    epochs: Annotated[int, typer.Option("--epochs", min=1, help="epochs")] = 3,
    batch_size: Annotated[int, typer.Option("--batch-size", min=1, help="images per step")] = 2,
    lr: Annotated[float, typer.Option("--lr", help="peak learning rate (AdamW)")] = 3e-4,
    size: Annotated[int, typer.Option("--size", min=64, help="internal size while training (longest side)")] = 512,
    seed: Annotated[int, typer.Option("--seed", help="seed of the batch order and augmentations")] = 0,
    threads: Annotated[int, typer.Option("--threads", min=1, help="torch CPU threads")] = 1,
    val: Annotated[Path | None, typer.Option("--val", help="held-out annotations scored after each epoch")] = None,
    val_images: Annotated[Path | None, typer.Option("--val-images", help="their images (default --images)")] = None,
    classes: Annotated[str | None, typer.Option(
        "--classes", help="comma list of classes to learn, or hdd / gpu (default: those in the data)")] = None,
    run_dir: Annotated[Path | None, typer.Option("--run-dir", help="checkpoints (default OUT_STEM.run/)")] = None,
    resume: Annotated[bool, typer.Option("--resume/--no-resume", help="go on from the last checkpoint")] = True,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="progress bar")] = True,
) -> None:
    """Train (or fine-tune with --init) the component Mask R-CNN on COCO/VIA annotations."""
    from ..components.taxonomy import FAMILIES, canonical_label, class_names
    from ..components.training import train_components

    cls = None
    if classes:
        cls = class_names(classes) if classes in FAMILIES else tuple(canonical_label(c) for c in classes.split(","))
    res = train_components(annotations, images, out, run_dir=run_dir, init=init, val_annotations=val,
                           val_image_dir=val_images, classes=cls, resume=resume, progress=progress,
                           log=lambda m: typer.echo(m, err=True), epochs=epochs, batch_size=batch_size, lr=lr,
                           size=size, seed=seed, threads=threads)
    last = res["history"][-1] if res["history"] else {}
    typer.echo(f"wrote {res['out']} ({res['samples']} images, {len(res['classes'])} classes, "
               f"{res['seconds']:.0f} s; last epoch: " + ", ".join(f"{k} {v:.3f}" for k, v in last.items()
                                                                   if isinstance(v, float)) + ")")


def register(app: typer.Typer) -> None:
    """Add the ``components`` group (``segment``, the default, ``classes`` and ``evaluate``) to ``app``."""
    grp = typer.Typer(cls=default_group("segment"), no_args_is_help=True, rich_markup_mode=None,
                      help="Component instance segmentation (Mask R-CNN). `reclaim components IMAGE` = "
                           "`reclaim components segment IMAGE`; `classes` lists the taxonomy; `evaluate` scores.")
    grp.command("segment")(segment_cmd)
    grp.command("classes")(classes_cmd)
    grp.command("evaluate")(evaluate)
    app.add_typer(grp, name="components")
