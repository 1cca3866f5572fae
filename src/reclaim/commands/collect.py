"""``reclaim collect IMAGES... --out DIR``: the thesis' offline mode.

Every screw candidate of every image is written as a crop to ``DIR/unlabelled/`` with a row in
``DIR/index.csv`` (file, image, x, y, radius, mm_per_px), for a person to sort into class
folders (``DIR/artefact/``, ``DIR/T8/``, ``DIR/PH2/``, ...), which is the layout
``reclaim train screws DIR`` reads. With ``--presort`` the shipped classifier's guess picks the
folder instead (a person then only moves the mistakes).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Annotated

import typer


def collect(
    images: Annotated[list[Path], typer.Argument(help="photos (files or folders of photos)")],
    out: Annotated[Path, typer.Option("--out", help="crop folder")] = Path("out/collect"),
    size: Annotated[int, typer.Option(help="crop size (px)")] = 64,
    margin: Annotated[float, typer.Option(help="margin around the circle, fraction of its radius")] = 0.4,
    mm_per_px: Annotated[float | None, typer.Option("--mm-per-px", help="image scale (for the index)")] = None,
    window_mm: Annotated[float | None, typer.Option(
        "--window-mm", help="crop a fixed window this many mm wide around each centre (the head-type "
                            "classifier's input, `reclaim train screws --types`; needs --mm-per-px)")] = None,
    presort: Annotated[bool, typer.Option(help="sort crops into class folders by the shipped classifier")] = False,
    config: Annotated[Path | None, typer.Option("--config", help="YAML configuration")] = None,
    overrides: Annotated[list[str] | None, typer.Option("--set", help="screws.key=value (repeatable)")] = None,
) -> None:
    """Write every screw candidate's crop for labelling (offline mode)."""
    from ..cli import IMAGE_SUFFIXES
    from ..config import load_config
    from ..errors import InputError
    from ..io._atomic import atomic_path
    from ..io.images import read_image, write_image
    from ..screws.dataset import CLASSES, INDEX_FIELDS
    from ..screws.propose import crop_candidates, crop_fixed_scale, find_candidates

    cfg = load_config(config, overrides or None).screws
    if window_mm is not None and not mm_per_px:
        raise InputError("collect: --window-mm needs the image scale (--mm-per-px)")
    files: list[Path] = []
    for p in images:
        if p.is_dir():
            files += sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
        elif p.is_file():
            files.append(p)
        else:
            raise InputError("no such image or folder", path=p)
    if not files:
        raise InputError("collect: no images found in " + ", ".join(map(str, images)))
    if out.exists() and not out.is_dir():
        raise InputError("expected an output folder, found a file", path=out)
    clf = None
    if presort:
        from ..screws.classify import ScrewClassifier

        clf = ScrewClassifier.load(cfg.weights[0] if cfg.weights else None)
    (out / "unlabelled").mkdir(parents=True, exist_ok=True)
    rows = []
    index = out / "index.csv"
    if index.is_file():  # collecting more into the same folder keeps what is there
        with open(index, newline="") as f:
            rows = list(csv.DictReader(f))
    n_new = 0
    for path in files:
        rgb = read_image(path)
        c = find_candidates(rgb, cfg, mm_per_px=mm_per_px)
        crops = (crop_fixed_scale(rgb, c.center_xy, mm_per_px, window_mm=window_mm, size=size) if window_mm
                 else crop_candidates(rgb, c.center_xy, c.radius, size=size, margin=margin))
        folders = ["unlabelled"] * len(c)
        if clf is not None and len(c):
            small = crops if clf.input_size == size and not window_mm else crop_candidates(rgb, c.center_xy, c.radius,
                                                                         size=clf.input_size, margin=clf.margin)
            pred = clf.predict(small, c.radius * mm_per_px if mm_per_px else None)
            thr = float(clf.card.get("threshold", 0.5))
            folders = [CLASSES[0] if s < thr else CLASSES[1 + int(t.argmax())]
                       for s, t in zip(pred.screw_score, pred.type_probs, strict=True)]
        for i in range(len(c)):
            name = f"{path.stem}_{i:04d}.png"
            (out / folders[i]).mkdir(exist_ok=True)
            write_image(out / folders[i] / name, crops[i])
            rows.append({"file": name, "image": str(path), "x": f"{c.center_xy[i, 0]:.2f}",
                         "y": f"{c.center_xy[i, 1]:.2f}", "radius": f"{c.radius[i]:.2f}",
                         "mm_per_px": "" if mm_per_px is None else f"{mm_per_px:.6f}",
                         "label": "" if folders[i] == "unlabelled" else folders[i]})
        n_new += len(c)
        # the index is rewritten after each image, atomically: an interruption loses nothing written
        with atomic_path(index) as tmp, open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=INDEX_FIELDS, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    typer.echo(f"{n_new} candidate crop(s) from {len(files)} image(s) in {out}/"
               + (" sorted by the classifier: check them" if presort else "unlabelled/: sort them into ")
               + ("" if presort else "artefact/ and the head-type folders (T8/, PH2/, ...)"))


def register(app: typer.Typer) -> None:
    app.command("collect")(collect)
