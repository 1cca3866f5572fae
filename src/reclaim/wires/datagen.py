"""The heavy-augmentation data generator: many training samples from a few annotated images.

The thesis' three steps, each producing one output sample at the working scale:

* ``"transform"``: one image through albumentations (affine shift-scale-rotate, blur, elastic
  transform, optical distortion, flips) with its mask;
* ``"cropmix"``: one image cut into four crops at a random split point, each rotated/flipped,
  recombined in a shuffled 2x2 arrangement;
* ``"mosaic"``: four images (random picks) placed in a 2x2 mosaic at a random split point, each
  rotated, mirrored or flipped.

Sample ``i`` of seed ``s`` depends only on ``(s, i)`` and the source images (every random choice
comes from ``np.random.default_rng([s, i])``), so a run is reproducible byte for byte and can be
split or resumed anywhere. :func:`datagen` yields samples (to stream into training);
:func:`write_datagen` writes them in the :mod:`reclaim.wires.dataset` layout.

Example:
    >>> import numpy as np
    >>> rgb = np.zeros((80, 120, 3), np.uint8); m = np.zeros((80, 120), bool); m[30:40] = True
    >>> out = list(datagen([(rgb, m, None)], count=3, seed=1, size=(96, 64)))
    >>> [o[0].shape for o in out], out[0][1].dtype
    ([(64, 96, 3), (64, 96, 3), (64, 96, 3)], dtype('bool'))
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import InputError, require

__all__ = ["MODES", "augment_sample", "datagen", "write_datagen", "load_sources"]

MODES = ("transform", "cropmix", "mosaic")

Source = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]


def _transform(seed: int) -> Any:
    A = require("albumentations", "ml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # parameter-range notes on construction
        return A.Compose([
            A.Affine(scale=(0.75, 1.3), translate_percent=(-0.1, 0.1), rotate=(-180, 180), shear=(-8, 8),
                     border_mode=cv2.BORDER_REFLECT_101, p=0.9),
            A.OneOf([A.Blur(blur_limit=(3, 5)), A.GaussianBlur(blur_limit=(3, 5)), A.MotionBlur(blur_limit=(3, 7))],
                    p=0.4),
            A.ElasticTransform(alpha=40, sigma=8, border_mode=cv2.BORDER_REFLECT_101, p=0.35),
            A.OpticalDistortion(distort_limit=(-0.3, 0.3), border_mode=cv2.BORDER_REFLECT_101, p=0.35),
            A.HorizontalFlip(p=0.5),
            A.VerticalFlip(p=0.5),
        ], seed=int(seed), additional_targets={"distractor": "mask"})


def _orient(rng: np.random.Generator, *arrs: np.ndarray) -> list[np.ndarray]:
    """The same random quarter turn, mirror and flip applied to every array."""
    k = int(rng.integers(0, 4))
    fx, fy = rng.random() < 0.5, rng.random() < 0.5
    out = []
    for a in arrs:
        a = np.rot90(a, k)
        if fx:
            a = a[:, ::-1]
        if fy:
            a = a[::-1]
        out.append(np.ascontiguousarray(a))
    return out


def _fit(a: np.ndarray, w: int, h: int, *, nearest: bool) -> np.ndarray:
    if a.shape[1] == w and a.shape[0] == h:
        return a
    if nearest:
        return cv2.resize(a.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    shrink = a.shape[1] > w and a.shape[0] > h
    return cv2.resize(a, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def _grid(rng: np.random.Generator, W: int, H: int) -> list[tuple[int, int, int, int]]:
    """The four cells (x0, y0, x1, y1) of a 2x2 grid split at a random point (30-70%)."""
    sx, sy = int(W * rng.uniform(0.3, 0.7)), int(H * rng.uniform(0.3, 0.7))
    return [(0, 0, sx, sy), (sx, 0, W, sy), (0, sy, sx, H), (sx, sy, W, H)]


def augment_sample(rng: np.random.Generator, sources: Sequence[Source], *, size: tuple[int, int],
                   mode: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """One generated sample.

    Args:
        rng: random generator (every choice comes from it).
        sources: the annotated images: (rgb (H, W, 3) uint8, wire (H, W) bool, distractor (H, W) bool
            or None), already at the working scale.
        size: output (width, height).
        mode: one of :data:`MODES`; random (40/30/30%) when None.

    Returns:
        (rgb (h, w, 3) uint8, wire (h, w) bool, distractor (h, w) bool, mode).
    """
    if not sources:
        raise InputError("datagen: expected at least one annotated image, found none")
    W, H = (int(v) for v in size)
    mode = mode or str(rng.choice(MODES, p=[0.4, 0.3, 0.3]))
    if mode not in MODES:
        raise InputError(f"datagen mode: expected one of {', '.join(MODES)}, found {mode!r}")

    def pick() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rgb, m, d = sources[int(rng.integers(0, len(sources)))]
        return rgb, m.astype(np.uint8), (np.zeros(m.shape, np.uint8) if d is None else d.astype(np.uint8))

    if mode == "transform":
        rgb, m, d = pick()
        aug = _transform(int(rng.integers(0, 2**31 - 1)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = aug(image=rgb, mask=m, distractor=d)
        return (_fit(r["image"], W, H, nearest=False), _fit(r["mask"], W, H, nearest=True) > 0,
                _fit(r["distractor"], W, H, nearest=True) > 0, mode)
    out = np.zeros((H, W, 3), np.uint8)
    om = np.zeros((H, W), np.uint8)
    od = np.zeros((H, W), np.uint8)
    cells = _grid(rng, W, H)
    if mode == "cropmix":
        rgb, m, d = pick()
        h, w = m.shape
        cs = _grid(rng, w, h)
        order = rng.permutation(4)
        pieces = [(rgb[y0:y1, x0:x1], m[y0:y1, x0:x1], d[y0:y1, x0:x1]) for x0, y0, x1, y1 in cs]
        pieces = [pieces[int(i)] for i in order]
    else:
        pieces = []
        for _ in range(4):
            rgb, m, d = pick()
            h, w = m.shape
            # a random window of the image, about the cell's aspect, 50-100% of the image
            f = rng.uniform(0.5, 1.0)
            cw, ch = max(8, int(w * f)), max(8, int(h * f))
            x0, y0 = int(rng.integers(0, w - cw + 1)), int(rng.integers(0, h - ch + 1))
            pieces.append((rgb[y0:y0 + ch, x0:x0 + cw], m[y0:y0 + ch, x0:x0 + cw], d[y0:y0 + ch, x0:x0 + cw]))
    for (x0, y0, x1, y1), (a, b, c) in zip(cells, pieces, strict=True):
        a, b, c = _orient(rng, a, b, c)
        cw, ch = x1 - x0, y1 - y0
        out[y0:y1, x0:x1] = _fit(a, cw, ch, nearest=False)
        om[y0:y1, x0:x1] = _fit(b, cw, ch, nearest=True)
        od[y0:y1, x0:x1] = _fit(c, cw, ch, nearest=True)
    return out, om > 0, od > 0, mode


def datagen(sources: Sequence[Source], *, count: int, seed: int = 0, size: tuple[int, int] = (640, 456),
            start: int = 0, mode: str | None = None) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, str]]:
    """Yield ``count`` generated samples (rgb, wire, distractor, mode), sample ``i`` from ``rng([seed, i])``.

    Args:
        sources: annotated images at the working scale (see :func:`augment_sample`).
        count: number of samples.
        seed: the run's seed.
        size: output (width, height).
        start: index of the first sample (to resume or split a run).
        mode: force one of :data:`MODES`.
    """
    if count < 0:
        raise InputError(f"count: expected >= 0, found {count}")
    for i in range(start, start + count):
        yield augment_sample(np.random.default_rng([int(seed), i]), sources, size=size, mode=mode)


def load_sources(ann: str | Path, *, images: str | Path | None = None, long_side: int = 640
                 ) -> tuple[list[Source], list[str]]:
    """Read the annotated images, resized to the working scale (longer side ``long_side``).

    Args:
        ann: a wire data folder (``masks/`` beside ``images/``), a folder of mask PNGs (with
            ``images``), or a COCO instance JSON (with ``images``, the folder of its files).
        images: folder of the images when not ``ann/images``.
        long_side: working scale.

    Returns:
        (sources, names).
    """
    from ..io.images import read_image
    from .dataset import coco_wire_masks, list_samples, read_sample

    ann = Path(ann)
    out: list[Source] = []
    names: list[str] = []

    def scaled(rgb: np.ndarray, m: np.ndarray, d: np.ndarray | None) -> Source:
        s = long_side / max(rgb.shape[:2])
        if abs(s - 1) < 1e-6:
            return rgb, m, d
        w, h = max(8, int(round(rgb.shape[1] * s))), max(8, int(round(rgb.shape[0] * s)))
        return (_fit(rgb, w, h, nearest=False), _fit(m, w, h, nearest=True) > 0,
                None if d is None else _fit(d, w, h, nearest=True) > 0)

    if ann.is_file() and ann.suffix.lower() == ".json":
        if images is None:
            raise InputError("a COCO annotation file needs --images (the folder of its image files)", path=ann)
        for fname, mask in coco_wire_masks(ann):
            p = Path(images) / fname
            rgb = read_image(p)
            if rgb.shape[:2] != mask.shape:
                raise InputError(f"image is {rgb.shape[1]}x{rgb.shape[0]}, its COCO entry says "
                                 f"{mask.shape[1]}x{mask.shape[0]}", path=p)
            out.append(scaled(rgb, mask, None))
            names.append(Path(fname).stem)
    else:
        for s in list_samples(ann, images=images, require_masks=True):
            out.append(scaled(*read_sample(s)))
            names.append(s.name)
    if not out:
        raise InputError("no annotated image found", path=ann)
    return out, names


def write_datagen(ann: str | Path, out: str | Path, *, images: str | Path | None = None, count: int,
                  seed: int = 0, size: tuple[int, int] = (640, 456), long_side: int = 640, start: int = 0,
                  progress: bool = True, jpeg_quality: int | None = None) -> int:
    """Generate ``count`` samples from the annotated set ``ann`` and write them to ``out`` (streaming).

    Samples are named ``g{index:07d}``; one that exists already is skipped (a stopped run resumes).

    Returns:
        The number of samples written.
    """
    from .dataset import write_sample

    sources, _ = load_sources(ann, images=images, long_side=long_side)
    tqdm = require("tqdm", "ml").tqdm
    out = Path(out)
    n = 0
    ext = ".png" if jpeg_quality is None else ".jpg"
    for i in tqdm(range(start, start + count), desc="datagen", disable=not progress, leave=False):
        name = f"g{i:07d}"
        if (out / "images" / (name + ext)).is_file() and (out / "masks" / (name + ".png")).is_file():
            continue
        rgb, m, d, _ = augment_sample(np.random.default_rng([int(seed), i]), sources, size=size)
        write_sample(out, name, rgb, m, d, jpeg_quality=jpeg_quality)
        n += 1
    return n
