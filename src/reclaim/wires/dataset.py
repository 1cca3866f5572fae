"""The wire-data folder layout, shared by the renderer, the datagen and training.

A wire data folder holds::

    DIR/images/NAME.png|.jpg|...   RGB photo or render
    DIR/masks/NAME.png             8-bit mask, > 127 = wire (same size as the image)
    DIR/distractors/NAME.png       optional: > 127 = wire-like distractor (heat pipe, flex ribbon)

An image without a mask is skipped when read for training (it is an error for ``datagen``, which
needs the annotation). COCO instance JSON (``--ann file.json``) is read too: every annotation
of a category named like ``wire``/``cable`` is drawn into the mask.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["WireSample", "IMAGE_EXTENSIONS", "list_samples", "read_sample", "write_sample", "read_mask",
           "coco_wire_masks"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")


@dataclass(frozen=True)
class WireSample:
    """One annotated image on disk: its image path, mask path and optional distractor-mask path."""

    name: str
    image: Path
    mask: Path | None
    distractors: Path | None = None


def read_mask(path: Path, *, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8-bit (or 16-bit / RGB) mask PNG as (H, W) bool (> half of the type's range = True).

    Raises:
        InputError: the file is missing, unreadable or its size differs from ``shape``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such mask file", path=path)
    m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if m is None:
        raise InputError("cannot decode the mask image (expected an 8-bit PNG, > 127 = wire)", path=path)
    if m.ndim == 3:
        m = m.max(axis=2)
    limit = 127 if m.dtype == np.uint8 else (32767 if m.dtype == np.uint16 else 0.5)
    out = m > limit
    if shape is not None and out.shape != tuple(shape):
        raise InputError(f"mask size {out.shape[1]}x{out.shape[0]} differs from its image's "
                         f"{shape[1]}x{shape[0]}", path=path)
    return out


def list_samples(root: str | Path, *, images: str | Path | None = None, require_masks: bool = True
                 ) -> list[WireSample]:
    """The samples of a wire data folder (sorted by name).

    Args:
        root: the folder with ``masks/`` (and ``images/`` unless ``images`` is given), or a folder
            of mask PNGs itself.
        images: folder of the images, when it is not ``root/images``.
        require_masks: raise when an image has no mask (else such images are left out).

    Raises:
        InputError: the folder is missing, or holds no image with a mask.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError("expected a wire data folder (images/ and masks/), found no folder", path=root)
    mdir = root / "masks" if (root / "masks").is_dir() else root
    idir = Path(images) if images is not None else root / "images"
    if not idir.is_dir():
        raise InputError("expected a folder of images (DIR/images or --images)", path=idir)
    ddir = root / "distractors"
    out = []
    for p in sorted(idir.iterdir()):
        if p.suffix.lower() not in IMAGE_EXTENSIONS:
            continue
        m = mdir / (p.stem + ".png")
        if not m.is_file():
            if require_masks:
                raise InputError(f"image {p.name} has no mask {m.name} in {mdir}", path=p)
            continue
        d = ddir / (p.stem + ".png")
        out.append(WireSample(p.stem, p, m, d if d.is_file() else None))
    if not out:
        raise InputError(f"no image with a mask (expected images/NAME.png|jpg and masks/NAME.png) in {root}",
                         path=root)
    return out


def read_sample(s: WireSample) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(rgb (H, W, 3) uint8, wire (H, W) bool, distractor (H, W) bool or None) of one sample."""
    from ..io.images import read_image

    rgb = read_image(s.image)
    if s.mask is None:
        raise InputError("no mask for this image", path=s.image)
    m = read_mask(s.mask, shape=rgb.shape[:2])
    d = read_mask(s.distractors, shape=rgb.shape[:2]) if s.distractors is not None else None
    return rgb, m, d


def write_sample(root: str | Path, name: str, rgb: np.ndarray, wire: np.ndarray,
                 distractor: np.ndarray | None = None, *, jpeg_quality: int | None = None) -> Path:
    """Write one sample into the layout (atomically per file); returns the image path."""
    from ..io.images import write_image

    root = Path(root)
    for sub in ("images", "masks") + (("distractors",) if distractor is not None else ()):
        (root / sub).mkdir(parents=True, exist_ok=True)
    ext = ".png" if jpeg_quality is None else ".jpg"
    img = write_image(root / "images" / (name + ext), rgb, quality=jpeg_quality or 95)
    write_image(root / "masks" / (name + ".png"), np.asarray(wire, bool))
    if distractor is not None:
        write_image(root / "distractors" / (name + ".png"), np.asarray(distractor, bool))
    return Path(img)


def coco_wire_masks(ann: str | Path, *, categories: tuple[str, ...] = ("wire", "cable")
                    ) -> Iterator[tuple[str, np.ndarray]]:
    """(file_name, (H, W) bool wire mask) per image of a COCO instance JSON (polygons or RLE).

    Raises:
        InputError: the file is not COCO JSON or has no wire-like category.
    """
    ann = Path(ann)
    try:
        data = json.loads(ann.read_text())
        cats = {c["id"]: c["name"] for c in data["categories"]}
        imgs = {im["id"]: im for im in data["images"]}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"expected COCO instance JSON (images, annotations, categories): {exc}", path=ann) from exc
    keep = {i for i, n in cats.items() if any(k in n.lower() for k in categories)}
    if not keep:
        raise InputError(f"no wire category (names containing {', '.join(categories)}) among "
                         f"{sorted(cats.values())}", path=ann)
    from .._codec import rle_to_mask

    masks = {i: np.zeros((im["height"], im["width"]), bool) for i, im in imgs.items()}
    for a in data.get("annotations", []):
        if a.get("category_id") not in keep or a.get("image_id") not in masks:
            continue
        m = masks[a["image_id"]]
        seg = a.get("segmentation")
        if isinstance(seg, list) and seg:
            from pycocotools import mask as cocomask

            rles = cocomask.frPyObjects([list(map(float, p)) for p in seg if len(p) >= 6], *m.shape)
            m |= cocomask.decode(cocomask.merge(rles)).astype(bool)
        elif isinstance(seg, dict):
            m |= np.asarray(rle_to_mask(seg), bool).reshape(m.shape)
    for i, im in imgs.items():
        yield im["file_name"], masks[i]
