"""``reclaim wires``: wire segmentation, its data generator, synthetic wire data, training and evaluation.

    reclaim wires IMAGE [--json] [--mask-out mask.png] [--threshold T] [--weights FILE]
    reclaim wires datagen ANN [--images DIR] --count N --out DIR [--seed S] [--size 640x456]
    reclaim wires render --count N --out DIR [--seed S] [--size 640x456] [--base hdd|background|gpu]
    reclaim wires evaluate [--synthetic N --seed S] [--real DIR] [--json]
    reclaim train wires DATA... --out MODEL_DIR [--epochs E] [--steps K] ...
    reclaim evaluate wires ...            (= reclaim wires evaluate)

``wires`` is a group whose default command is ``segment`` (``reclaim wires IMAGE`` means
``reclaim wires segment IMAGE``). Nothing heavy (torch, albumentations) is imported until a
command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._common import default_group

__all__ = ["register", "train", "evaluate", "segment_cmd", "datagen_cmd", "render_cmd", "evaluate_cmd"]


def _size(text: str, what: str = "--size") -> tuple[int, int]:
    from ..errors import InputError

    try:
        w, h = (int(v) for v in text.lower().replace(" ", "").split("x"))
    except ValueError as exc:
        raise InputError(f"{what}: expected WIDTHxHEIGHT such as 640x456, found {text!r}") from exc
    if w < 32 or h < 32:
        raise InputError(f"{what}: expected at least 32x32, found {text!r}")
    return w, h


def _config(config_file: Path | None, sets: list[str] | None, **fields):
    from ..config import load_config

    cfg = load_config(config_file, [f"wires.{s}" for s in (sets or [])] or None).wires
    upd = {k: v for k, v in fields.items() if v is not None}
    return cfg.with_overrides(upd, where="reclaim wires") if upd else cfg


def wire_json(w) -> dict:
    """The CLI's JSON for one :class:`~reclaim.scene.Wire`."""
    from .._codec import mask_to_rle

    return {
        "id": w.id, "label": w.label, "score": float(w.score),
        "polylines": [[[round(float(x), 2), round(float(y), 2)] for x, y in pl] for pl in w.polylines],
        "length_px": round(float(w.length_px), 2), "width_px": round(float(w.width_px), 2),
        "endpoints": [[round(float(x), 2), round(float(y), 2)] for x, y in w.endpoints_xy],
        "cut_points": [[round(float(x), 2), round(float(y), 2)] for x, y in w.cut_points_xy],
        "mask": mask_to_rle(w.mask) if w.mask is not None else None,
    }


def segment_cmd(
    image: Annotated[Path, typer.Argument(help="RGB image (PNG, JPEG, TIFF, ...)", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON array of wire segments")] = False,
    mask_out: Annotated[Path | None, typer.Option(
        "--mask-out", help="write the wire mask of the reported segments here (PNG, 0/255)")] = None,
    prob_out: Annotated[Path | None, typer.Option("--prob-out", help="write the probability map (8-bit PNG)")] = None,
    threshold: Annotated[float | None, typer.Option("--threshold", help="wire probability threshold")] = None,
    weights: Annotated[Path | None, typer.Option("--weights", help="weights file (default: shipped)")] = None,
    threads: Annotated[int | None, typer.Option("--threads", help="torch CPU threads")] = None,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="WireConfig override key=value, e.g. cut_clearance_px=60 (repeatable)")] = None,
) -> None:
    """Segment the wires of an image: polylines, length, width, end and cut points, mask."""
    import json

    import numpy as np

    from .._codec import clean_json
    from ..errors import InputError
    from ..io.images import read_image, write_image
    from ..wires import WireSegmenter

    if not image.is_file():
        raise InputError("no such image file", path=image)
    cfg = _config(config_file, sets, threshold=threshold, weights=str(weights) if weights else None)
    rgb = read_image(image)
    seg = WireSegmenter(cfg, threads=threads)
    prob = seg.predict_mask(rgb)
    wires = seg.segment(rgb, prob=prob)
    kept = seg.kept_prob(prob, wires) >= cfg.threshold  # the reported segments' pixels
    if mask_out is not None:
        write_image(mask_out, kept)
    if prob_out is not None:
        write_image(prob_out, np.round(prob * 255).astype(np.uint8))
    if as_json:
        typer.echo(json.dumps(clean_json([wire_json(w) for w in wires]), allow_nan=False))
        return
    typer.echo(f"{len(wires)} wire segments in {image.name} (model {seg.version}, "
               f"{float(kept.mean()) * 100:.2f}% wire pixels)")
    for w in wires:
        cuts = "; ".join(f"({x:.0f}, {y:.0f})" for x, y in w.cut_points_xy) or "-"
        typer.echo(f"  {w.id}: length {w.length_px:.0f} px, width {w.width_px:.1f} px, "
                   f"{len(w.endpoints_xy)} ends, score {w.score:.2f}, cut at {cuts}")


def datagen_cmd(
    ann: Annotated[Path, typer.Argument(
        help="annotations: a folder with masks/ (and images/), a folder of mask PNGs, or a COCO JSON",
        show_default=False)],
    count: Annotated[int, typer.Option("--count", help="number of samples to generate")],
    out: Annotated[Path, typer.Option("--out", help="output folder (images/, masks/)")],
    images: Annotated[Path | None, typer.Option("--images", help="folder of the images (default ANN/images)")] = None,
    seed: Annotated[int, typer.Option("--seed", help="seed: the same seed gives the same bytes")] = 0,
    size: Annotated[str, typer.Option("--size", help="output WIDTHxHEIGHT at the working scale")] = "640x456",
    long_side: Annotated[int, typer.Option("--long-side", help="working scale of the sources (longer side)")] = 640,
    start: Annotated[int, typer.Option("--start", help="index of the first sample (split or resume a run)")] = 0,
    jpeg: Annotated[int | None, typer.Option("--jpeg", help="write images as JPEG of this quality")] = None,
) -> None:
    """Multiply a small annotated set: transform, crop-mix and mosaic (the thesis' datagen)."""
    from ..errors import InputError
    from ..wires.datagen import write_datagen

    if count < 1:
        raise InputError(f"--count: expected >= 1, found {count}")
    n = write_datagen(ann, out, images=images, count=count, seed=seed, size=_size(size), long_side=long_side,
                      start=start, jpeg_quality=jpeg)
    typer.echo(f"wrote {n} samples to {out} ({count - n} already there)")


def render_cmd(
    count: Annotated[int, typer.Option("--count", help="number of scenes")],
    out: Annotated[Path, typer.Option("--out", help="output folder (images/, masks/, distractors/)")],
    seed: Annotated[int, typer.Option("--seed", help="seed: scene i comes from rng([seed, i])")] = 0,
    size: Annotated[str, typer.Option("--size", help="WIDTHxHEIGHT (default: the working scale)")] = "640x456",
    base: Annotated[str | None, typer.Option("--base", help="hdd, background or gpu (default: mixed)")] = None,
    start: Annotated[int, typer.Option("--start", help="index of the first scene")] = 0,
) -> None:
    """Render synthetic wire scenes with exact wire and distractor masks (training data)."""
    import numpy as np

    from ..errors import require
    from ..synth.wires import render_wire_scene
    from ..wires.dataset import write_sample

    tqdm = require("tqdm", "ml").tqdm
    wh = _size(size)
    for i in tqdm(range(start, start + count), desc="render", leave=False):
        rgb, w, d, _ = render_wire_scene(np.random.default_rng([seed, i]), size=wh, base=base)
        write_sample(out, f"r{i:07d}", rgb, w, d)
    typer.echo(f"wrote {count} scenes to {out}")


def evaluate_cmd(
    synthetic: Annotated[int, typer.Option("--synthetic", help="number of fresh synthetic scenes")] = 0,
    seed: Annotated[int, typer.Option("--seed", help="seed of the synthetic scenes (held out: not 0 or 8)")] = 1000,
    size: Annotated[str, typer.Option("--size", help="synthetic image WIDTHxHEIGHT")] = "1382x986",
    base: Annotated[str | None, typer.Option("--base", help="hdd, background or gpu (default: cycle)")] = None,
    real: Annotated[Path | None, typer.Option(
        "--real", help="annotated photos: a wires-mbest folder (*/images + */gt_labels/*.npy) or images/ + masks/")
    ] = None,
    weights: Annotated[Path | None, typer.Option("--weights", help="weights file (default: shipped)")] = None,
    threads: Annotated[int | None, typer.Option("--threads", help="torch CPU threads")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the scores as JSON (with per-image rows)")] = False,
    config_file: Annotated[Path | None, typer.Option("--config", help="YAML configuration file")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", help="WireConfig override key=value")] = None,
    raw: Annotated[bool, typer.Option(
        "--raw", help="score the network's probability map alone, not the reported segments")] = False,
) -> None:
    """Score the wire segmenter: SSIM, IoU, F1 (min/mean/max) and false positives on heat pipes."""
    import json

    from .._codec import clean_json
    from ..errors import InputError
    from ..eval.wires import evaluate_segmenter, mbest_scenes, synthetic_wire_scenes
    from ..wires import WireSegmenter

    if synthetic <= 0 and real is None:
        raise InputError("reclaim wires evaluate: expected --synthetic N and/or --real DIR")
    cfg = _config(config_file, sets, weights=str(weights) if weights else None)
    seg = WireSegmenter(cfg, threads=threads)
    report: dict = {"model": seg.version, "scored": "network" if raw else "segments"}
    if synthetic > 0:
        acc = evaluate_segmenter(seg, synthetic_wire_scenes(synthetic, seed=seed, size=_size(size), base=base),
                                 raw=raw)
        report["synthetic"] = {**acc.compute(), "rows": acc.rows}
        if not as_json:
            typer.echo(f"synthetic ({synthetic} scenes, seed {seed}, {size}):\n{acc.table()}")
    if real is not None:
        acc = evaluate_segmenter(seg, mbest_scenes(real), raw=raw)
        report["real"] = {**acc.compute(), "rows": acc.rows, "folder": str(real)}
        if not as_json:
            typer.echo(f"real ({real}):\n{acc.table()}")
    if as_json:
        typer.echo(json.dumps(clean_json(report), allow_nan=False))


def train(
    data: Annotated[list[Path], typer.Argument(
        help="wire data folders (images/, masks/, optional distractors/), e.g. from `reclaim wires render` "
             "or `reclaim wires datagen`", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="model folder: last.ckpt, train.jsonl, wires.safetensors")],
    epochs: Annotated[int, typer.Option("--epochs", help="epochs (a resumed run goes on up to this)")] = 8,
    steps: Annotated[int, typer.Option("--steps", help="optimizer steps per epoch")] = 140,
    batch_size: Annotated[int, typer.Option("--batch-size", help="crops per step")] = 8,
    crop: Annotated[int, typer.Option("--crop", help="crop side (pixels at the working scale)")] = 224,
    lr: Annotated[float, typer.Option("--lr", help="peak learning rate (decoder; encoder 0.3x)")] = 1e-3,
    seed: Annotated[int, typer.Option("--seed", help="seed of crops and augmentation")] = 0,
    threads: Annotated[int, typer.Option("--threads", help="torch CPU threads")] = 1,
    limit: Annotated[int | None, typer.Option("--limit", help="use only the first N samples")] = None,
    val_scenes: Annotated[int, typer.Option("--val-scenes", help="fresh synthetic validation scenes")] = 4,
    no_pretrained: Annotated[bool, typer.Option("--no-pretrained", help="random encoder init")] = False,
    no_resume: Annotated[bool, typer.Option("--no-resume", help="start over even if OUT/last.ckpt exists")] = False,
    init: Annotated[Path | None, typer.Option("--init", help="fine-tune from these wire weights instead of "
                                                             "ImageNet (e.g. the shipped wires.safetensors)")] = None,
    work_long_side: Annotated[int | None, typer.Option(
        "--work-long-side", help="working scale (long side, pixels) the data is stored at; written to the model "
        "card, used for validation and by inference (default: the --init model's, else 640)")] = None,
) -> None:
    """Train the wire UNet (progress bar, checkpoints, resume); writes OUT/wires.safetensors + wires.json."""
    from ..errors import InputError
    from ..wires.train import train_wires

    if epochs < 1 or steps < 1 or batch_size < 1:
        raise InputError("--epochs, --steps and --batch-size must be >= 1")
    res = train_wires(data, out, epochs=epochs, steps_per_epoch=steps, batch_size=batch_size, crop=crop, lr=lr,
                      seed=seed, threads=threads, limit=limit, val_scenes=val_scenes, pretrained=not no_pretrained,
                      resume=not no_resume, init=init, work_long_side=work_long_side)
    last = res["history"][-1] if res["history"] else {}
    typer.echo(f"trained {len(res['history'])} epochs; weights {res['weights']}; last epoch: "
               + ", ".join(f"{k} {v:.4f}" for k, v in last.items() if isinstance(v, float)))


def register(app: typer.Typer) -> None:
    """Add the ``wires`` group (``segment``, the default, ``datagen``, ``render``, ``evaluate``) to ``app``."""
    wires = typer.Typer(cls=default_group("segment"), no_args_is_help=True, rich_markup_mode=None,
                        help="Wire segmentation: mask, polylines, cut points. `reclaim wires IMAGE` = "
                             "`reclaim wires segment IMAGE`; `datagen`, `render` and `evaluate` make data and "
                             "score the model.")
    wires.command("segment")(segment_cmd)
    wires.command("datagen")(datagen_cmd)
    wires.command("render")(render_cmd)
    wires.command("evaluate")(evaluate_cmd)
    app.add_typer(wires, name="wires")


#: ``reclaim evaluate wires`` is ``reclaim wires evaluate``
evaluate = evaluate_cmd
