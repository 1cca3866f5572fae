"""Training data for the component segmenter: annotations in, augmented batches out.

:func:`load_dataset` reads a COCO instances file (its own streaming parser: masks stay COCO RLE
until a sample is used, so thousands of images fit in memory) or a VIA / Label Studio project
(through :func:`reclaim.io.annotations.read_annotations`), keeps the annotations whose label
is a component class of :mod:`reclaim.components.taxonomy` (screws and artefacts are dropped)
and checks that every image exists.

:func:`prepare` turns one sample into network input: the image scaled so that its longest side
is the internal size (in training a random size in ``scale_range``, the scale jitter), random
horizontal and vertical flips (the Mask R-CNN authors' augmentation; a drive seen from above
has no preferred orientation), and colour jitter (albumentations: brightness, contrast,
saturation, hue, gamma). Everything random comes from the ``rng`` given, so an epoch's batches
are the same when training resumes.

    >>> import numpy as np
    >>> s = InstanceSample(image=None, size_hw=(40, 60), labels=np.array([0]),
    ...                    rles=(encode_mask(np.pad(np.ones((10, 20), bool), ((5, 25), (5, 35)))),))
    >>> img, masks, labels = prepare(s, np.random.default_rng(0), size=30, train=False,
    ...                              image=np.zeros((40, 60, 3), np.uint8))
    >>> img.shape, masks.shape, labels.tolist()
    ((20, 30, 3), (1, 20, 30), [0])
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from .taxonomy import TAXONOMY, canonical_label

__all__ = ["InstanceSample", "load_dataset", "encode_mask", "decode_masks", "prepare", "resize_longest",
           "to_target", "image_tensor", "epoch_batches"]

_KNOWN = {c.name for c in TAXONOMY}


@dataclass(frozen=True, eq=False)
class InstanceSample:
    """One annotated image.

    Attributes:
        image: the image file (None for in-memory samples).
        size_hw: (height, width) of the image the masks belong to.
        labels: (N,) int64 class indices into the data set's class list.
        rles: N compressed COCO RLE masks at ``size_hw``.
    """

    image: Path | None
    size_hw: tuple[int, int]
    labels: np.ndarray
    rles: tuple[dict[str, Any], ...]

    def __len__(self) -> int:
        return len(self.rles)


def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """(H, W) bool mask -> compressed COCO RLE (``counts`` as bytes, as pycocotools keeps it)."""
    from pycocotools import mask as cm

    return cm.encode(np.asfortranarray(np.asarray(mask, dtype=np.uint8)))


def decode_masks(rles: Sequence[dict[str, Any]], size_hw: tuple[int, int]) -> np.ndarray:
    """N RLEs -> (N, H, W) uint8 0/1 masks (an empty (0, H, W) array for no RLE)."""
    from pycocotools import mask as cm

    if not rles:
        return np.zeros((0, *size_hw), np.uint8)
    return np.ascontiguousarray(cm.decode(list(rles)).transpose(2, 0, 1))


def _resolve_image(image_dir: Path, fname: str, ann: Path) -> Path:
    for cand in (image_dir / fname, image_dir / Path(fname).name, image_dir / "images" / Path(fname).name):
        if cand.is_file():
            return cand
    raise InputError(f"image {fname!r} of the annotations is not in {image_dir} (nor images/ below it)", path=ann)


def _coco_rle(seg: Any, hw: tuple[int, int], where: str, ann: Path) -> dict[str, Any] | None:
    from pycocotools import mask as cm

    h, w = hw
    if isinstance(seg, list):
        polys = [p for p in seg if isinstance(p, list) and len(p) >= 6]
        if not polys:
            return None
        return cm.merge(cm.frPyObjects(polys, h, w))
    if isinstance(seg, dict) and "counts" in seg:
        if list(seg.get("size", [])) != [h, w]:
            raise InputError(f"{where}.segmentation.size: expected [{h}, {w}], found {seg.get('size')}", path=ann)
        counts = seg["counts"]
        if isinstance(counts, list):
            return cm.frPyObjects(seg, h, w)
        return {"size": [h, w], "counts": counts.encode() if isinstance(counts, str) else counts}
    return None


def _read_coco(doc: dict[str, Any], ann: Path, image_dir: Path) -> list[tuple[Path, tuple[int, int], list, list]]:
    if not isinstance(doc.get("images"), list):
        raise InputError("COCO: expected a list 'images'", path=ann)
    cats = {}
    for i, c in enumerate(doc.get("categories", [])):
        if not isinstance(c, dict) or "id" not in c or "name" not in c:
            raise InputError(f"categories[{i}]: expected an object with id and name", path=ann)
        cats[c["id"]] = canonical_label(c["name"])
    images: dict[Any, tuple[Path, tuple[int, int], list, list]] = {}
    for i, im in enumerate(doc["images"]):
        try:
            iid, fname = im["id"], str(im["file_name"])
            hw = (int(im["height"]), int(im["width"]))
        except (TypeError, KeyError, ValueError) as exc:
            raise InputError(f"images[{i}]: expected id, file_name, width and height ({exc})", path=ann) from exc
        images[iid] = (_resolve_image(image_dir, fname, ann), hw, [], [])
    for i, a in enumerate(doc.get("annotations", [])):
        where = f"annotations[{i}]"
        if not isinstance(a, dict) or a.get("image_id") not in images:
            raise InputError(f"{where}.image_id: not the id of any entry in images", path=ann)
        if a.get("category_id") not in cats:
            raise InputError(f"{where}.category_id: not the id of any entry in categories", path=ann)
        extra = a.get("reclaim")
        if a.get("iscrowd") or (isinstance(extra, dict) and extra.get("kind") not in (None, "component")):
            continue
        label = cats[a["category_id"]]
        if label not in _KNOWN:
            continue
        entry = images[a["image_id"]]
        rle = _coco_rle(a.get("segmentation"), entry[1], where, ann)
        if rle is None:
            continue
        entry[2].append(label)
        entry[3].append(rle)
    return list(images.values())


def _read_other(ann: Path, image_dir: Path) -> list[tuple[Path, tuple[int, int], list, list]]:
    from ..io.annotations import read_annotations

    out = []
    for fname, scene in read_annotations(ann, image_dir=image_dir).items():
        path = _resolve_image(image_dir, fname, ann)
        hw = tuple(scene.image_size) if scene.image_size is not None else None
        labels, rles = [], []
        for c in scene.components:
            label = canonical_label(c.label)
            if label not in _KNOWN or c.mask is None or not c.mask.any():
                continue
            hw = hw or c.mask.shape
            labels.append(label)
            rles.append(encode_mask(c.mask))
        if hw is None:
            from ..io.images import read_image_size

            hw = read_image_size(path)
        out.append((path, (int(hw[0]), int(hw[1])), labels, rles))
    return out


def load_dataset(annotations: str | Path, image_dir: str | Path, *, classes: Sequence[str] | None = None,
                 ) -> tuple[list[InstanceSample], tuple[str, ...]]:
    """Read a component data set.

    Args:
        annotations: COCO instances JSON, VIA project or Label Studio export.
        image_dir: folder of the images (``file_name`` is looked up there, then by its base name
            there and in its ``images/`` subfolder).
        classes: the class list to index labels by; instances of other classes are dropped.
            None = the taxonomy classes present in the data, in taxonomy order.

    Returns:
        (samples, classes). Images without any kept instance stay in (they teach the background).

    Raises:
        InputError: a missing or malformed file, a missing image, or no instance of any class.
    """
    ann, image_dir = Path(annotations), Path(image_dir)
    if not ann.is_file():
        raise InputError("annotation file not found", path=ann)
    if not image_dir.is_dir():
        raise InputError("expected a folder of images", path=image_dir)
    try:
        doc = json.loads(ann.read_bytes())
    except (OSError, ValueError) as exc:
        raise InputError(f"not a readable JSON file ({exc})", path=ann) from exc
    is_coco = isinstance(doc, dict) and "images" in doc and "annotations" in doc
    rows = _read_coco(doc, ann, image_dir) if is_coco else _read_other(ann, image_dir)
    if classes is None:
        present = {lab for r in rows for lab in r[2]}
        classes = tuple(c.name for c in TAXONOMY if c.name in present)
    classes = tuple(classes)
    index = {c: i for i, c in enumerate(classes)}
    samples = []
    for path, hw, labels, rles in rows:
        keep = [i for i, lab in enumerate(labels) if lab in index]
        samples.append(InstanceSample(path, hw, np.array([index[labels[i]] for i in keep], np.int64),
                                      tuple(rles[i] for i in keep)))
    if not any(len(s) for s in samples):
        raise InputError(f"no instance of a component class ({', '.join(classes) or 'none known'}) found", path=ann)
    return samples, classes


def resize_longest(rgb: np.ndarray, size: int) -> tuple[np.ndarray, float]:
    """Scale an (H, W, 3) image so that its longest side is ``size``; returns (image, scale)."""
    h, w = rgb.shape[:2]
    s = size / max(h, w)
    nw, nh = max(1, round(w * s)), max(1, round(h * s))
    if (nw, nh) == (w, h):
        return rgb, 1.0
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    return cv2.resize(rgb, (nw, nh), interpolation=interp), s


_COLOR = None


def _color_jitter():
    global _COLOR
    if _COLOR is None:
        import albumentations as A

        _COLOR = A.Compose([
            A.ColorJitter(brightness=0.3, contrast=0.3, saturation=0.3, hue=0.03, p=0.8),
            A.RandomGamma(gamma_limit=(80, 125), p=0.3),
            A.GaussianBlur(blur_limit=(3, 5), p=0.15),
        ], seed=0)
    return _COLOR


def prepare(sample: InstanceSample, rng: np.random.Generator, *, size: int, train: bool,
            scale_range: tuple[float, float] = (0.8, 1.15), flips: bool = True, color: bool = True,
            image: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One sample as network input.

    Args:
        sample: the sample.
        rng: source of every random choice.
        size: the internal size (longest side, pixels).
        train: apply the augmentations (scale jitter, flips, colour); False only resizes.
        scale_range: scale jitter, as factors of ``size``.
        flips: random horizontal and vertical flips (train only).
        color: colour jitter (train only).
        image: the decoded image, instead of reading ``sample.image``.

    Returns:
        (image (h, w, 3) uint8, masks (N, h, w) uint8, labels (N,) int64); instances that
        shrank to nothing are dropped.

    Raises:
        InputError: the image cannot be read or its size is not the annotations'.
    """
    if image is None:
        from ..io.images import read_image

        image = read_image(sample.image)
    if image.shape[:2] != tuple(sample.size_hw):
        raise InputError(f"image is {image.shape[1]}x{image.shape[0]}, the annotations say "
                         f"{sample.size_hw[1]}x{sample.size_hw[0]}", path=sample.image)
    target = size
    if train:
        target = int(round(size * rng.uniform(*scale_range)))
    img, _ = resize_longest(image, target)
    h, w = img.shape[:2]
    masks = decode_masks(sample.rles, sample.size_hw)
    if len(masks):
        if masks.shape[1:] != (h, w):
            masks = np.stack([cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST) for m in masks])
    else:
        masks = np.zeros((0, h, w), np.uint8)
    labels = sample.labels.copy()
    if train:
        if flips and rng.random() < 0.5:
            img, masks = img[:, ::-1], masks[:, :, ::-1]
        if flips and rng.random() < 0.5:
            img, masks = img[::-1], masks[:, ::-1]
        img = np.ascontiguousarray(img)
        masks = np.ascontiguousarray(masks)
        if color:
            t = _color_jitter()
            t.set_random_seed(int(rng.integers(2**31)))
            img = t(image=img)["image"]
    keep = masks.reshape(len(masks), -1).sum(1) >= 4 if len(masks) else np.zeros(0, bool)
    return img, masks[keep], labels[keep]


def to_target(masks: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    """(N, h, w) uint8 masks and (N,) 0-based labels -> a torchvision Mask R-CNN target."""
    import torch

    boxes = np.zeros((len(masks), 4), np.float32)
    for i, m in enumerate(masks):
        ys = np.flatnonzero(m.any(1))
        xs = np.flatnonzero(m.any(0))
        boxes[i] = (xs[0], ys[0], xs[-1] + 1, ys[-1] + 1)
    return {"boxes": torch.from_numpy(boxes), "labels": torch.from_numpy(labels.astype(np.int64) + 1),
            "masks": torch.from_numpy(masks)}


def image_tensor(rgb: np.ndarray):
    """(h, w, 3) uint8 -> (3, h, w) float32 in 0..1 (the model's transform normalises)."""
    import torch

    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float().div_(255.0)


def epoch_batches(samples: Sequence[InstanceSample], epoch: int, *, seed: int, batch_size: int, size: int,
                  **aug: Any) -> Iterator[tuple[int, int, list, list]]:
    """The batches of one epoch: ``(epoch, index, images, targets)``, the same for the same seed and epoch."""
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(len(samples))
    n = len(order) // batch_size
    for b in range(n):
        imgs, tgts = [], []
        for j in order[b * batch_size:(b + 1) * batch_size]:
            img, masks, labels = prepare(samples[j], np.random.default_rng([seed, epoch, int(j)]), size=size,
                                         train=True, **aug)
            imgs.append(image_tensor(img))
            tgts.append(to_target(masks, labels))
        yield epoch, b, imgs, tgts
