"""Screw crop datasets: the offline folder layout, and crops labelled from rendered scenes.

The folder layout is the thesis' offline mode, and what ``reclaim collect`` writes and
``reclaim train screws`` reads::

    DIR/index.csv              one row per crop: file, image, x, y, radius, mm_per_px (+ optional
                               label, dx, dy, dr: the offset of the true circle, for training)
    DIR/unlabelled/*.png       crops a person sorts ...
    DIR/<class>/*.png          ... into class folders: ``artefact`` (not a screw) and the 12 head
                               types (``T8``, ``Allen2.5``, ``PH2``, ...; the JSON names such as
                               ``torx8`` are accepted too)

A crop's class is its folder; ``index.csv`` (matched by file name) adds its scale, so the
classifier can tell a T6 from a T9 (same shape, other size) when the calibration is known.

:func:`label_candidates` matches candidates to a truth scene (box IoU >= 0.5 to a screw gives
its head type and the offset to the true circle; an artefact or nothing gives ``artefact``), and
:func:`render_crop_dataset` renders scenes, runs the Hough stage on them and writes the labelled
crops, plus jittered crops of every true screw and artefact, so the classifiers learn from the
candidates they will really see.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ScrewConfig
from ..errors import InputError
from ..scene import Scene
from .propose import Candidates, circle_iou, crop_candidates, crop_fixed_scale, find_candidates
from .types import NAMES, head_type

__all__ = ["CLASSES", "NOT_SCREW", "UNTYPED", "CropSet", "label_candidates", "read_crop_folder",
           "render_crop_dataset", "render_type_dataset", "boxed_photo_crops", "INDEX_FIELDS"]

NOT_SCREW = "artefact"
#: label of a crop known to be a screw whose head type is not known (a ``screw/`` folder, a boxed
#: photo): it trains screw against artefact, not the type
UNTYPED = -1
#: classifier outputs: index 0 is "not a screw", 1..12 the head types in :data:`reclaim.screws.types.NAMES`
CLASSES: tuple[str, ...] = (NOT_SCREW, *NAMES)
INDEX_FIELDS = ("file", "image", "x", "y", "radius", "mm_per_px", "label", "dx", "dy", "dr", "kind")


@dataclass
class CropSet:
    """Crops in memory, N-first.

    Attributes:
        images: (N, S, S, 3) uint8.
        labels: (N,) int64 index into :data:`CLASSES`, or :data:`UNTYPED` (a screw of unknown type).
        radius_mm: (N,) float32 candidate radius in mm, NaN when the scale is unknown.
        offset: (N, 3) float32 true circle relative to the candidate ((dx, dy) / r, log(r_true / r)),
            NaN when unknown or not a screw.
        files: (N,) the crop file names (or ids).
    """

    images: np.ndarray
    labels: np.ndarray
    radius_mm: np.ndarray
    offset: np.ndarray
    files: np.ndarray

    def __len__(self) -> int:
        return len(self.labels)

    def __getitem__(self, idx) -> CropSet:
        return CropSet(self.images[idx], self.labels[idx], self.radius_mm[idx], self.offset[idx], self.files[idx])

    @staticmethod
    def concat(parts: Iterable[CropSet]) -> CropSet:
        parts = list(parts)
        return CropSet(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                         ("images", "labels", "radius_mm", "offset", "files")))

    def counts(self) -> dict[str, int]:
        out = {c: int((self.labels == i).sum()) for i, c in enumerate(CLASSES)}
        if (self.labels == UNTYPED).any():
            out["screw"] = int((self.labels == UNTYPED).sum())
        return out


def _class_index(name: str, where: str) -> int:
    if name.lower() in ("artefact", "artifact", "not_screw", "background", "no_screw"):
        return 0
    if name.lower() in ("screw", "screws", "untyped"):
        return UNTYPED
    try:
        return 1 + NAMES.index(head_type(name).name)
    except InputError as exc:
        raise InputError(f"{where}: folder {name!r} is not a class ({exc})") from exc


def label_candidates(cands: Candidates, truth: Scene, *, iou: float = 0.5) -> tuple[np.ndarray, np.ndarray, list]:
    """Labels of candidates against a truth scene.

    Returns:
        (labels (N,) int64 into :data:`CLASSES`, offsets (N, 3) float32 with NaN where not a screw,
        kinds: per candidate the truth id it matched or None).
    """
    n = len(cands)
    labels = np.zeros(n, np.int64)
    offsets = np.full((n, 3), np.nan, np.float32)
    kinds: list = [None] * n
    if n == 0 or len(truth.screws) == 0:
        return labels, offsets, kinds
    t = truth.screws
    txy = np.array([s.center_xy for s in t], float)
    tr = np.array([s.radius_px for s in t], float)
    ov = circle_iou(cands.center_xy, cands.radius, txy, tr)
    best = ov.argmax(axis=1)
    for i in range(n):
        j = int(best[i])
        if ov[i, j] < iou:
            continue
        s = t[j]
        kinds[i] = s.id
        if s.label == "screw" and s.head_type:
            labels[i] = 1 + NAMES.index(head_type(s.head_type).name)
            r = cands.radius[i]
            offsets[i] = ((txy[j, 0] - cands.center_xy[i, 0]) / r, (txy[j, 1] - cands.center_xy[i, 1]) / r,
                          math.log(tr[j] / r))
    return labels, offsets, kinds


def read_crop_folder(root: str | Path, *, size: int) -> CropSet:
    """Read the class folders under ``root`` (see the module docstring), resized to ``size``.

    Raises:
        InputError: when ``root`` is not a folder or holds no labelled crops.
    """
    import cv2

    from ..io.images import read_image

    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder of crops (expected class folders such as artefact/, T8/, PH2/)")
    index: dict[str, dict[str, str]] = {}
    if (root / "index.csv").is_file():
        with open(root / "index.csv", newline="") as f:
            for row in csv.DictReader(f):
                index[Path(row.get("file", "")).name] = row
    imgs, labels, rmm, offs, files = [], [], [], [], []
    for d in sorted(p for p in root.iterdir() if p.is_dir() and p.name != "unlabelled"):
        k = _class_index(d.name, str(d))
        for f in sorted(d.glob("*.png")) + sorted(d.glob("*.jpg")):
            im = read_image(f)
            if im.shape[:2] != (size, size):
                im = cv2.resize(im, (size, size), interpolation=cv2.INTER_AREA if im.shape[0] > size
                                else cv2.INTER_LINEAR)
            row = index.get(f.name, {})
            r, mpp = _float(row.get("radius")), _float(row.get("mm_per_px"))
            imgs.append(im)
            labels.append(k)
            rmm.append(r * mpp if r == r and mpp == mpp else np.nan)
            offs.append([_float(row.get(c)) for c in ("dx", "dy", "dr")] if k else [np.nan] * 3)
            files.append(f.name)
    if not imgs:
        raise InputError(f"{root}: no crops found in class folders (artefact/, T8/, PH2/, ...)")
    return CropSet(np.stack(imgs), np.array(labels, np.int64), np.array(rmm, np.float32),
                   np.array(offs, np.float32), np.array(files, dtype=object))


def _float(v) -> float:
    try:
        return float(v) if v not in (None, "") else float("nan")
    except (TypeError, ValueError):
        return float("nan")


def _jitter(rng: np.random.Generator, xy: np.ndarray, r: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``k`` perturbed copies of each circle, errors like the Hough stage's (centre ~10% r, radius ~10%)."""
    xy = np.repeat(xy, k, axis=0)
    r = np.repeat(r, k)
    xy = xy + rng.normal(0, 0.10, xy.shape) * r[:, None]
    r = r * np.exp(rng.normal(0, 0.10, r.shape))
    return xy, r


def unscrewed_edit(seed: int):
    """The parts whose screws were taken out in the open drive ``render_crop_dataset`` draws for ``seed``.

    Each of clamp, magnet, bracket and arm with probability 0.6, at least the clamp.
    """
    from ..synth.hdd import Edit

    pick = np.random.default_rng([seed, 8])
    hosts = ("platters_clamp", "magnet", "head_contacts", "rw_head")
    return Edit(unscrew=frozenset(h for h in hosts if pick.random() < 0.6) or frozenset({"platters_clamp"}))


def render_crop_dataset(seeds: Iterable[int], *, cfg: ScrewConfig | None = None, size: int = 64,
                        margin: float = 0.4, image_size: tuple[int, int] = (1382, 986), jitter: int = 2,
                        max_negatives_per_image: int = 25, out: str | Path | None = None,
                        family: str = "hdd", p_unscrewed: float = 0.0, progress: bool = False) -> CropSet:
    """Render one scene per seed, propose candidates and return (and optionally write) labelled crops.

    Args:
        seeds: one rendered scene per seed (random stage, layout, lighting...).
        cfg: Hough settings (default :class:`ScrewConfig`).
        size: crop size (px).
        margin: crop margin as a fraction of the radius.
        image_size: render size (width, height).
        jitter: perturbed crops per true screw and artefact (beside the Hough candidates).
        max_negatives_per_image: at most this many unmatched Hough candidates kept per scene.
        out: when given, write the crops in the folder layout (class folders + index.csv).
        family: ``"hdd"`` (drives) or ``"board"`` (screw boards: every head type).
        p_unscrewed: share of drive scenes rendered open with some parts' screws taken out
            (their empty holes, where a screw was, are the artefacts a detector must not take
            for screws; :class:`~reclaim.synth.hdd.Edit`).
        progress: show a progress bar.
    """
    from ..synth import render_scene

    cfg = cfg or ScrewConfig()
    seeds = list(seeds)
    parts: list[CropSet] = []
    rows: list[dict] = []
    it = seeds
    if progress:
        from tqdm import tqdm

        it = tqdm(seeds, desc="render crops", dynamic_ncols=True)
    for seed in it:
        rng = np.random.default_rng(seed)
        if family == "hdd" and p_unscrewed > 0 and np.random.default_rng([seed, 7]).random() < p_unscrewed:
            from ..synth.render import render

            r = render(rng, family, size=image_size, stage="lid_off", cloud=False, edit=unscrewed_edit(seed))
            obs, truth = r.observation, r.truth
        else:
            obs, truth = render_scene(rng, family, size=image_size, cloud=False)
        mpp = float(truth.metadata.get("mm_per_px_table", np.nan))
        c = find_candidates(obs.rgb, cfg, mm_per_px=mpp)
        lab, off, _ = label_candidates(c, truth)
        neg = np.flatnonzero(lab == 0)
        if len(neg) > max_negatives_per_image:
            drop = rng.choice(neg, len(neg) - max_negatives_per_image, replace=False)
            keep = np.setdiff1d(np.arange(len(c)), drop)
            c, lab, off = c[keep], lab[keep], off[keep]
        src = ["hough"] * len(c)
        if len(truth.screws) and jitter:
            txy = np.array([s.center_xy for s in truth.screws], float)
            tr = np.array([s.radius_px for s in truth.screws], float)
            jxy, jr = _jitter(rng, txy, tr, jitter)
            jc = Candidates(jxy, jr, np.zeros(len(jr)), np.full(len(jr), "jitter", dtype=object))
            jl, jo, _ = label_candidates(jc, truth, iou=0.3)
            c = Candidates(np.vstack([c.center_xy, jc.center_xy]), np.concatenate([c.radius, jc.radius]),
                           np.concatenate([c.score, jc.score]), np.concatenate([c.source, jc.source]))
            lab, off = np.concatenate([lab, jl]), np.vstack([off, jo])
            src += ["jitter"] * len(jc)
        if len(c) == 0:
            continue
        crops = crop_candidates(obs.rgb, c.center_xy, c.radius, size=size, margin=margin)
        names = np.array([f"s{seed}_{i:03d}.png" for i in range(len(c))], dtype=object)
        parts.append(CropSet(crops, lab, (c.radius * mpp).astype(np.float32), off.astype(np.float32), names))
        for i in range(len(c)):
            rows.append({"file": names[i], "image": f"{family}_seed{seed}", "x": round(float(c.center_xy[i, 0]), 2),
                         "y": round(float(c.center_xy[i, 1]), 2), "radius": round(float(c.radius[i]), 2),
                         "mm_per_px": round(mpp, 6), "label": CLASSES[lab[i]],
                         "dx": _fmt(off[i, 0]), "dy": _fmt(off[i, 1]), "dr": _fmt(off[i, 2]), "kind": src[i]})
    data = CropSet.concat(parts) if parts else CropSet(np.zeros((0, size, size, 3), np.uint8), np.zeros(0, np.int64),
                                                       np.zeros(0, np.float32), np.zeros((0, 3), np.float32),
                                                       np.zeros(0, dtype=object))
    if out is not None:
        write_crop_folder(out, data, rows)
    return data


def render_type_dataset(seeds: Iterable[int], *, family: str = "hdd", size: int = 64, window_mm: float = 6.4,
                        image_size: tuple[int, int] = (1382, 986), copies: int = 1, centre_error: float = 0.03,
                        radius_error: float = 0.05, scale: str = "head", scale_error: float = 0.01,
                        progress: bool = False) -> CropSet:
    """Fixed-scale crops of every true screw of rendered scenes, for the head-type classifier.

    The type classifier looks at screws the detector already accepted and refined, so its crops are
    centred on the true circle moved by the refined circles' errors (centre ``centre_error`` x r per
    axis, radius ``radius_error`` in log; measured on held-out drives: 0.03 and 0.045), and span
    ``window_mm`` at ``size`` px whatever the head's size (:func:`~reclaim.screws.propose.crop_fixed_scale`).
    ``radius_mm`` is the perturbed radius; offsets are NaN (no regression to learn).

    The crops' scale is what inference has: with ``scale="head"`` each head's own, measured from
    the render's depth map (:func:`~reclaim.screws.detector.head_scales`, as the pipeline does from
    its depth or cloud), times a log-normal error of ``scale_error`` (a real depth sensor is less
    exact than the render's); with ``"table"`` the table-plane scale of the whole image (what
    ``reclaim screws --mm-per-px`` has without depth).

    Args:
        seeds: one rendered scene per seed.
        family: ``"hdd"`` or ``"board"`` (every head type).
        size: crop size (px).
        window_mm: the crop's side on the device (mm).
        image_size: render size (width, height): larger renders give sharper crops.
        copies: perturbed crops per true screw.
        centre_error: standard deviation of the centre error per axis, in radii.
        radius_error: standard deviation of log(radius error).
        scale: ``"head"`` or ``"table"`` (see above).
        scale_error: standard deviation of log(scale error) with ``scale="head"``.
        progress: show a progress bar.
    """
    from ..synth import render_scene
    from .detector import head_scales

    if scale not in ("head", "table"):
        raise ValueError(f"render_type_dataset: scale must be 'head' or 'table', found {scale!r}")
    parts: list[CropSet] = []
    it = list(seeds)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"render type crops ({family})", dynamic_ncols=True)
    for seed in it:
        rng = np.random.default_rng(seed)
        obs, truth = render_scene(rng, family, size=image_size, cloud=False)
        mpp = float(truth.metadata["mm_per_px_table"])
        screws = [s for s in truth.screws if s.label == "screw" and s.head_type]
        if not screws:
            continue
        xy = np.repeat(np.array([s.center_xy for s in screws], float), copies, axis=0)
        r = np.repeat(np.array([s.radius_px for s in screws], float), copies)
        lab = np.repeat(np.array([1 + NAMES.index(head_type(s.head_type).name) for s in screws], np.int64), copies)
        xy = xy + rng.normal(0, centre_error, xy.shape) * r[:, None]
        r = r * np.exp(rng.normal(0, radius_error, r.shape))
        m = np.full(len(xy), mpp)
        if scale == "head":
            h = head_scales(obs, xy, r)
            m = np.where(np.isfinite(h), h, mpp) * np.exp(rng.normal(0, scale_error, len(xy)))
        crops = crop_fixed_scale(obs.rgb, xy, m, window_mm=window_mm, size=size)
        names = np.array([f"{family}{seed}_{i:03d}.png" for i in range(len(lab))], dtype=object)
        parts.append(CropSet(crops, lab, (r * m).astype(np.float32), np.full((len(lab), 3), np.nan, np.float32),
                             names))
    if not parts:
        return CropSet(np.zeros((0, size, size, 3), np.uint8), np.zeros(0, np.int64), np.zeros(0, np.float32),
                       np.zeros((0, 3), np.float32), np.zeros(0, dtype=object))
    return CropSet.concat(parts)


def boxed_photo_crops(photos: Mapping[str, Any], detector: Any, *, size: int, margin: float = 0.4,
                      iou_pos: float = 0.5, iou_neg: float = 0.1, jitter: int = 2,
                      mm_per_px: float | None = None, seed: int = 0, progress: bool = False) -> CropSet:
    """Labelled candidate crops of real photos with screw boxes (type unknown), for the screw/artefact decision.

    Each photo's candidates (``detector.candidates``, what inference sees) are cut as the candidate
    classifier cuts them; a candidate whose circle overlaps a box by IoU >= ``iou_pos`` is an
    :data:`UNTYPED` screw, one overlapping every box by less than ``iou_neg`` an ``artefact``, the
    rest are left out (box lists are not exhaustive; a half-covering circle is neither). Each box
    also gives ``jitter`` crops of its own circle moved as Hough's are (centre 10 % of r, radius
    10 %). The scale is unknown (``radius_mm`` NaN) unless ``mm_per_px`` is given.

    Args:
        photos: image path -> :class:`~reclaim.eval.screws.Boxes` (e.g. ``read_yolo_folder``).
        detector: a :class:`~reclaim.screws.ScrewDetector` (its candidate stage).
        size: the classifier's input size (px).
        margin: the classifier's crop margin (see :func:`~reclaim.screws.propose.crop_candidates`).
        iou_pos: least circle IoU with a box for a screw.
        iou_neg: an artefact overlaps every box by less.
        jitter: extra jittered crops per box.
        mm_per_px: the photos' scale, None when unknown.
        seed: seed of the jitter.
        progress: show a progress bar.
    """
    from ..io.images import read_image

    rng = np.random.default_rng(seed)
    parts: list[CropSet] = []
    it = list(photos.items())
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="boxed photo crops", dynamic_ncols=True)
    for path, boxes in it:
        rgb = read_image(path)
        xyxy = np.asarray(boxes.xyxy, float).reshape(-1, 4)
        bxy = (xyxy[:, :2] + xyxy[:, 2:]) / 2
        br = (xyxy[:, 2:] - xyxy[:, :2]).mean(axis=1) / 2
        c = detector.candidates(rgb, mm_per_px=mm_per_px)
        xy, r = np.asarray(c.center_xy, float).reshape(-1, 2), np.asarray(c.radius, float).reshape(-1)
        lab = np.full(len(xy), -2, np.int64)
        if len(xy):
            ov = circle_iou(xy, r, bxy, br).max(axis=1) if len(bxy) else np.zeros(len(xy))
            lab[ov >= iou_pos] = UNTYPED
            lab[ov < iou_neg] = 0
        keep = lab > -2
        jx = np.repeat(bxy, jitter, axis=0)
        jr = np.repeat(br, jitter)
        jx = jx + rng.normal(0, 0.1, jx.shape) * jr[:, None]
        jr = jr * np.exp(rng.normal(0, 0.1, jr.shape))
        xy = np.concatenate([xy[keep], jx])
        r = np.concatenate([r[keep], jr])
        lab = np.concatenate([lab[keep], np.full(len(jr), UNTYPED, np.int64)])
        if not len(lab):
            continue
        crops = crop_candidates(rgb, xy, r, size=size, margin=margin)
        stem = Path(path).stem
        parts.append(CropSet(crops, lab, (r * mm_per_px if mm_per_px else np.full(len(r), np.nan)).astype(np.float32),
                             np.full((len(lab), 3), np.nan, np.float32),
                             np.array([f"{stem}_{i:03d}.png" for i in range(len(lab))], dtype=object)))
    if not parts:
        return CropSet(np.zeros((0, size, size, 3), np.uint8), np.zeros(0, np.int64), np.zeros(0, np.float32),
                       np.zeros((0, 3), np.float32), np.zeros(0, dtype=object))
    return CropSet.concat(parts)


def _fmt(v: float) -> str:
    return "" if v != v else f"{float(v):.5f}"


def write_crop_folder(out: str | Path, data: CropSet, rows: list[dict]) -> Path:
    """Write crops into class folders with an ``index.csv`` (rows as :data:`INDEX_FIELDS`)."""
    from ..io._atomic import atomic_path
    from ..io.images import write_image

    out = Path(out)
    for c in CLASSES:
        (out / c).mkdir(parents=True, exist_ok=True)
    for im, k, name in zip(data.images, data.labels, data.files, strict=True):
        write_image(out / CLASSES[k] / name, im)
    with atomic_path(out / "index.csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=INDEX_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return out
