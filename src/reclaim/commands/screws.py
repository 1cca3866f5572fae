"""``reclaim screws``: screws and their head types in a photo; training and evaluation of the block.

    reclaim screws IMAGE [--json] [--mm-per-px F | --rig RIG.yaml [--depth D]] [--roi x0,y0,x1,y1] [--overlay PNG]
    reclaim screws candidates IMAGE [--json]          the Hough stage alone
    reclaim train screws DATA_DIR --out MODEL_DIR     (DATA_DIR: class folders; --synthetic N renders them)
    reclaim evaluate screws [--synthetic N --seed S] [--boxes LIST | --yolo IMAGES_DIR] [--out DIR]
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ._common import default_group


def _roi(text: str | None):
    from ..errors import InputError

    if text is None:
        return None
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise InputError(f"--roi: expected x0,y0,x1,y1 in pixels, found {text!r}") from exc
    if len(v) != 4 or v[2] <= v[0] or v[3] <= v[1]:
        raise InputError(f"--roi: expected x0,y0,x1,y1 with x1 > x0 and y1 > y0, found {text!r}")
    return tuple(v)


def _rig(rig: Path | None):
    if rig is None:
        return None
    from ..io.calibration import read_calibration
    from ..scene import Rig

    cal = read_calibration(rig)
    return cal if isinstance(cal, Rig) else Rig(cameras={cal.name: cal}, rgb_camera=cal.name, cloud_frame=cal.name)


def _scale(mm_per_px: float | None, rig_obj, image_path: Path) -> float | None:
    if mm_per_px is not None:
        return mm_per_px
    if rig_obj is None:
        return None
    from ..scene import Observation
    from ..screws.detector import rig_mm_per_px

    return rig_mm_per_px(Observation(rgb=None, rig=rig_obj, source={"image": str(image_path)}))


def _head_scale(rgb, depth: Path | None, rig_obj, image_path: Path, head_height_mm: float):
    """Each head's scale (see :func:`~reclaim.screws.detector.head_scale_fn`): from a depth map aligned
    with the image, else on a plane ``head_height_mm`` above the table; None without a rig.
    """
    from ..errors import InputError
    from ..io.images import read_depth
    from ..scene import Observation
    from ..screws.detector import head_scale_fn

    if rig_obj is None:
        if depth is not None:
            raise InputError("--depth needs --rig (the camera that turns depth into a scale)", path=depth)
        return None
    dmap = None
    if depth is not None:
        dmap = read_depth(depth)
        if dmap.shape != rgb.shape[:2]:
            raise InputError(f"expected a depth map of the image's size {rgb.shape[:2]}, found {dmap.shape}",
                             path=depth)
    obs = Observation(rgb=rgb, depth=dmap, rig=rig_obj, source={"image": str(image_path)})
    return head_scale_fn(obs, head_height_mm=head_height_mm)


def screw_json(screw) -> dict:
    """The CLI's JSON for one screw (issue 6's fields, plus mm and the canonical type name)."""
    from ..screws.types import slug

    return {"center": [round(float(screw.center_xy[0]), 2), round(float(screw.center_xy[1]), 2)],
            "radius": round(float(screw.radius_px), 2), "score": round(float(screw.score), 4),
            "type": slug(screw.head_type), "head_type": screw.head_type,
            "type_score": None if screw.type_score is None else round(float(screw.type_score), 4),
            "bit": screw.bit, "radius_mm": None if screw.radius_mm is None else round(float(screw.radius_mm), 3),
            "label": screw.label}


def detect_cmd(
    image: Annotated[Path, typer.Argument(help="photo (PNG/JPEG/TIFF)")],
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON array of screws")] = False,
    mm_per_px: Annotated[float | None, typer.Option("--mm-per-px", help="image scale on the device")] = None,
    rig: Annotated[Path | None, typer.Option("--rig", help="calibration (the scale comes from it)")] = None,
    depth: Annotated[Path | None, typer.Option("--depth", help="depth aligned with IMAGE (mm PNG, TIFF, .npy; "
                                               "with --rig): head types read at each head's own scale")] = None,
    roi: Annotated[str | None, typer.Option("--roi", help="device region x0,y0,x1,y1 (px)")] = None,
    overlay: Annotated[Path | None, typer.Option("--overlay", help="write a picture of the screws here")] = None,
    weights: Annotated[list[Path] | None, typer.Option("--weights", help="ensemble member (repeatable)")] = None,
    ensemble_weights: Annotated[str | None, typer.Option(help="member weights, e.g. 1.2,0.8")] = None,
    threshold: Annotated[float | None, typer.Option(help="screw score threshold (default: model card)")] = None,
    show_all: Annotated[bool, typer.Option("--all", help="also list rejected candidates (label artefact)")] = False,
    config: Annotated[Path | None, typer.Option("--config", help="YAML configuration")] = None,
    overrides: Annotated[list[str] | None, typer.Option("--set", help="screws.key=value (repeatable)")] = None,
) -> None:
    """Find the screws in IMAGE: centre, radius, score, head type and the bit to use."""
    from ..config import load_config
    from ..io.images import read_image
    from ..screws import ScrewDetector

    cfg = load_config(config, overrides or None).screws
    upd = {}
    if weights:
        upd["weights"] = [str(w) for w in weights]
    if ensemble_weights:
        upd["ensemble_weights"] = [float(x) for x in ensemble_weights.split(",")]
    if threshold is not None:
        upd["detector_threshold"] = threshold
    if upd:
        cfg = cfg.model_copy(update=upd)
    rgb = read_image(image)
    det = ScrewDetector(cfg)
    rig_obj = _rig(rig)
    scale = _scale(mm_per_px, rig_obj, image)
    # a scale given by hand is the heads' own, unless a depth map measures each head
    head = None if mm_per_px is not None and depth is None else _head_scale(rgb, depth, rig_obj, image,
                                                                             cfg.head_height_mm)
    if scale is None:
        typer.echo(f"{image}: no image scale (give --mm-per-px or --rig): head sizes are read from the crop "
                   "alone and are often one size off", err=True)
    screws = det.detect(rgb, mm_per_px=scale, roi_xyxy=_roi(roi), keep_all=show_all, head_scale=head)
    if overlay is not None:
        from ..io.images import write_image
        from ..scene import Scene
        from ..viz import draw_overlay

        write_image(overlay, draw_overlay(rgb, Scene(screws=screws[screws.label == "screw"] if len(screws)
                                                     else screws).with_ids()))
    if as_json:
        typer.echo(json.dumps([screw_json(s) for s in screws], indent=1))
        return
    n = int(sum(s.label == "screw" for s in screws))
    typer.echo(f"{image}: {n} screw(s) from {int(det.timings.get('n_candidates', 0))} candidates "
               f"({det.timings.get('candidates', 0) + det.timings.get('classify', 0):.2f} s)")
    for s in screws:
        if s.label != "screw" and not show_all:
            continue
        typer.echo(f"  ({s.center_xy[0]:7.1f}, {s.center_xy[1]:7.1f})  r {s.radius_px:5.1f} px  "
                   f"score {s.score:.2f}  {s.head_type or s.label:<10} bit {s.bit or '-'}")


def candidates_cmd(
    image: Annotated[Path, typer.Argument(help="photo")],
    as_json: Annotated[bool, typer.Option("--json")] = False,
    mm_per_px: Annotated[float | None, typer.Option("--mm-per-px")] = None,
    roi: Annotated[str | None, typer.Option("--roi", help="x0,y0,x1,y1 (px)")] = None,
    config: Annotated[Path | None, typer.Option("--config")] = None,
    overrides: Annotated[list[str] | None, typer.Option("--set", help="screws.key=value")] = None,
) -> None:
    """The Hough candidates alone (centre and radius in pixels)."""
    from ..config import load_config
    from ..io.images import read_image
    from ..screws import find_candidates

    cfg = load_config(config, overrides or None).screws
    c = find_candidates(read_image(image), cfg, mm_per_px=mm_per_px, roi_xyxy=_roi(roi))
    rows = [{"center": [round(float(x), 2), round(float(y), 2)], "radius": round(float(r), 2)}
            for (x, y), r in zip(c.center_xy, c.radius, strict=True)]
    if as_json:
        typer.echo(json.dumps(rows, indent=1))
    else:
        typer.echo(f"{image}: {len(rows)} candidate circle(s), ROI {c.meta.get('roi_xyxy')}")


def train(
    data: Annotated[Path | None, typer.Argument(help="crop folder (class folders + index.csv)")] = None,
    out: Annotated[Path, typer.Option("--out", help="model folder (checkpoints, model.safetensors)")] = Path(
        "out/train_screws"),
    val: Annotated[Path | None, typer.Option("--val", help="validation crop folder (default: 15% of DATA)")] = None,
    synthetic: Annotated[int, typer.Option(help="render this many drive scenes as training data")] = 0,
    boards: Annotated[int, typer.Option(help="render this many screw boards (all 12 types) as training data")] = 0,
    seed: Annotated[int, typer.Option(help="seed of the rendered data and the training")] = 0,
    epochs: Annotated[int, typer.Option(help="total epochs")] = 5,
    frozen_epochs: Annotated[int, typer.Option(help="epochs with the backbone frozen")] = 1,
    batch: Annotated[int, typer.Option(help="batch size")] = 64,
    lr: Annotated[float, typer.Option(help="base learning rate (Adam)")] = 3e-4,
    size: Annotated[int | None, typer.Option(help="input size (px); default 48, or 64 with --types")] = None,
    types: Annotated[bool, typer.Option(
        "--types", help="train the fixed-scale head-type classifier instead: crops WINDOW_MM wide around the "
                        "true screws (DATA's crops must be made that way: `reclaim collect --window-mm`)")] = False,
    window_mm: Annotated[float, typer.Option(help="with --types: the crop's side on the device (mm)")] = 6.4,
    init: Annotated[Path | None, typer.Option(help="start from these weights instead of ImageNet")] = None,
    threads: Annotated[int | None, typer.Option(help="torch threads")] = None,
    resume: Annotated[bool, typer.Option(help="resume from OUT/last.ckpt")] = True,
    frozen_blocks: Annotated[int, typer.Option(
        min=0, max=7, help="after the frozen epochs the backbone trains from this block on (0-6; the stem always "
                           "keeps its weights)")] = 3,
    keep_best: Annotated[str | None, typer.Option(help="save the epoch with the highest value of this validation "
                                                       "metric (e.g. type_accuracy), not the last")] = None,
) -> None:
    """Train the screw classifier (screw/artefact + 12 head types) with the thesis' recipe, or with
    --types the fixed-scale head-type classifier.
    """
    import numpy as np

    from ..errors import InputError
    from ..screws.dataset import CropSet, read_crop_folder, render_crop_dataset, render_type_dataset
    from ..screws.train import train_classifier

    size = size or (64 if types else 48)
    parts = []
    if data is not None:
        parts.append(read_crop_folder(data, size=size))
    drive_seeds = range(seed * 100_000, seed * 100_000 + synthetic)
    board_seeds = range(seed * 100_000 + 50_000, seed * 100_000 + 50_000 + boards)
    if types:
        if synthetic:
            parts.append(render_type_dataset(drive_seeds, size=size, window_mm=window_mm, copies=2, progress=True))
        if boards:
            parts.append(render_type_dataset(board_seeds, family="board", size=size, window_mm=window_mm,
                                             progress=True))
    else:
        if synthetic:
            parts.append(render_crop_dataset(drive_seeds, size=size, progress=True))
        if boards:
            parts.append(render_crop_dataset(board_seeds, size=size, family="board", jitter=1, progress=True))
    if not parts:
        raise InputError("train screws: give a DATA folder, --synthetic N or --boards N")
    allset = CropSet.concat(parts)
    if val is not None:
        tr, va = allset, read_crop_folder(val, size=size)
    else:
        idx = np.random.default_rng(seed).permutation(len(allset))
        k = max(1, int(0.15 * len(idx)))
        tr, va = allset[idx[k:]], allset[idx[:k]]
    m = train_classifier(tr, va, out=out, size=size, epochs=epochs, frozen_epochs=frozen_epochs, batch=batch,
                         lr=lr, seed=seed, threads=threads, resume=resume, init=init,
                         window_mm=window_mm if types else None, scale_dropout=0.0 if types else 0.15,
                         frozen_blocks=frozen_blocks, keep_best=keep_best)
    typer.echo(f"validation: accuracy {m['accuracy']:.3f}, detector F1 {m['detector_f1']:.3f} at threshold "
               f"{m['threshold']:.2f}, type accuracy {m['type_accuracy']:.3f}, min class accuracy "
               f"{m['min_class_accuracy']:.3f}, macro F1 {m['macro_f1']:.3f}")
    typer.echo(f"model: {out / 'model.safetensors'} (card {out / 'model.json'}); confusion matrix "
               f"{out / 'confusion.png'}")


def evaluate(
    synthetic: Annotated[int, typer.Option(help="render this many fresh drive scenes")] = 0,
    seed: Annotated[int, typer.Option(help="first seed of the rendered scenes")] = 900_000,
    family: Annotated[str, typer.Option(help="rendered family: hdd (drives) or board (every head type)")] = "hdd",
    unscrewed: Annotated[int, typer.Option(help="render this many open drives whose clamp, magnet and bracket "
                                                "screws were taken out: how many of their empty holes are "
                                                "taken for screws")] = 0,
    boxes: Annotated[Path | None, typer.Option(help="box list: 'path x0,y0,x1,y1,class ...' per line")] = None,
    coco: Annotated[Path | None, typer.Option(help="COCO JSON with screw boxes")] = None,
    images: Annotated[Path | None, typer.Option(help="image folder for --boxes/--coco")] = None,
    yolo: Annotated[Path | None, typer.Option(help="YOLO images folder (labels in ../labels)")] = None,
    out: Annotated[Path, typer.Option("--out", help="folder of the figures")] = Path("out/eval_screws"),
    weights: Annotated[list[Path] | None, typer.Option("--weights", help="ensemble member (repeatable)")] = None,
    no_scale: Annotated[bool, typer.Option("--no-scale", help="hide the image scale from the classifier")] = False,
    no_depth: Annotated[bool, typer.Option("--no-depth", help="the photo and its scale alone: head types at the "
                                           "scale head_height_mm above the table, not at each head's scale "
                                           "from the rendered depth, and no hole test on the depth")] = False,
    size: Annotated[str, typer.Option(help="render size WIDTHxHEIGHT")] = "1382x986",
    as_json: Annotated[bool, typer.Option("--json")] = False,
    config: Annotated[Path | None, typer.Option("--config", help="YAML configuration")] = None,
    overrides: Annotated[list[str] | None, typer.Option(
        "--set", help="screws.key=value (repeatable), e.g. screws.candidates=hough to score Hough alone")] = None,
) -> None:
    """Screw detection AP (VOC, IoU 0.5), type accuracy, candidate recall and a precision-recall picture."""
    from ..config import load_config
    from ..errors import InputError
    from ..eval import screws as ev
    from ..screws import ScrewDetector

    cfg = load_config(config, overrides or None).screws
    if weights:
        cfg = cfg.model_copy(update={"weights": [str(w) for w in weights]})
    det = ScrewDetector(cfg)
    results, curves = {}, {}
    if synthetic:
        from .wires import _size

        r = ev.evaluate_synthetic(det, range(seed, seed + synthetic), use_scale=not no_scale, family=family,
                                  use_depth=not no_depth, size=_size(size), progress=True)
        curves[f"synthetic {family}"] = r.pop("curve")
        results["synthetic"] = r
    if unscrewed:
        results["unscrewed"] = ev.evaluate_unscrewed(det, range(seed, seed + unscrewed), use_depth=not no_depth)
    sets = {}
    if boxes is not None:
        sets["boxes"] = ev.read_box_lines(boxes, root=images)
    if coco is not None:
        sets["coco"] = ev.read_coco_boxes(coco, images=images)
    if yolo is not None:
        sets["yolo"] = ev.read_yolo_folder(yolo, names=("hex", "phillips"))
    for name, gt in sets.items():
        r = ev.evaluate_real(det, gt)
        curves[name] = r.pop("curve")
        results[name] = r
    if not results:
        raise InputError("evaluate screws: give --synthetic N, --unscrewed N, --boxes, --coco or --yolo")
    out.mkdir(parents=True, exist_ok=True)
    if curves:
        ev.pr_picture(curves, out / "pr.png")
    (out / "metrics.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    if as_json:
        typer.echo(json.dumps(results, indent=1, default=float))
        return
    for name, r in results.items():
        if name == "unscrewed":
            typer.echo(f"unscrewed: {r['holes_taken_for_screws']} of {r['holes']} empty holes left by screws taken "
                       f"out were taken for screws ({r['hole_false_positive_rate']:.1%}) in {r['images']} drives")
            continue
        typer.echo(f"{name}: AP50 {r['ap50']:.3f} over {r['screws']} screws in {r['images']} images; "
                   f"candidate recall {r['candidate_recall']:.3f} (mean IoU {r['candidate_mean_iou']:.3f})"
                   + (f"; type accuracy {r['type_accuracy']:.3f} (drive {r['drive_accuracy']:.3f}); "
                      f"Acc_P {r['pipeline_accuracy']:.3f}"
                      if "type_accuracy" in r else ""))
    typer.echo((f"precision-recall picture: {out / 'pr.png'}; " if curves else "") + f"figures: {out / 'metrics.json'}")


def register(app: typer.Typer) -> None:
    """Add the ``screws`` group (``detect``, the default, and ``candidates``)."""
    grp = typer.Typer(cls=default_group("detect"), no_args_is_help=True, rich_markup_mode=None,
                      help="Screws in a photo: centre, radius, score, head type, bit. "
                           "`reclaim screws IMAGE` = `reclaim screws detect IMAGE`.")
    grp.command("detect")(detect_cmd)
    grp.command("candidates")(candidates_cmd)
    app.add_typer(grp, name="screws")
