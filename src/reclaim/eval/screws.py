"""Screw evaluation: VOC AP against boxes, precision-recall pictures, the thesis' pipeline accuracy.

Ground truth comes as boxes per image, read from the thesis authors' format (one line per image:
``path x0,y0,x1,y1,class x0,y0,x1,y1,class ...``), from COCO JSON, from YOLO label folders (the
Roboflow export in ``../shared/data/screws-reconcycle-train``), or rendered fresh
(:func:`evaluate_synthetic`).

AP is the VOC all-points interpolated area under the precision-recall curve at box IoU >= 0.5
(``iou``), with greedy matching of detections in descending score; class-agnostic for the screw
detector (``screw`` vs the rest) and per class for head types. The thesis' pipeline accuracy is
``Acc_P = Acc_CD x Acc_SD x Acc_SC``: the candidates' recall, the detector's accuracy and the
type classifier's accuracy.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, require
from ..screws.propose import box_iou

__all__ = ["Boxes", "voc_ap", "match_detections", "average_precision", "read_box_lines", "read_yolo_folder",
           "read_coco_boxes", "pipeline_accuracy", "pr_picture", "evaluate_synthetic", "evaluate_real", "box_iou"]


@dataclass
class Boxes:
    """Boxes of one image: ``xyxy`` (N, 4), ``labels`` (N,) str, ``scores`` (N,) (1 for ground truth)."""

    xyxy: np.ndarray
    labels: np.ndarray
    scores: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.xyxy = np.asarray(self.xyxy, np.float64).reshape(-1, 4)
        self.labels = np.asarray(self.labels, dtype=object).reshape(len(self.xyxy))
        self.scores = (np.ones(len(self.xyxy)) if self.scores is None
                       else np.asarray(self.scores, np.float64).reshape(len(self.xyxy)))

    def __len__(self) -> int:
        return len(self.xyxy)

    @classmethod
    def from_screws(cls, screws: Iterable[Any], *, only_screws: bool = True) -> Boxes:
        s = [x for x in screws if not only_screws or x.label == "screw"]
        return cls(np.array([x.bbox_xyxy for x in s]).reshape(-1, 4),
                   np.array([x.head_type or x.label for x in s], dtype=object),
                   np.array([x.score for x in s], float))


def voc_ap(recall: np.ndarray, precision: np.ndarray) -> float:
    """VOC (2010+) all-points interpolated AP: the area under the precision envelope."""
    r = np.concatenate([[0.0], np.asarray(recall, float), [1.0]])
    p = np.concatenate([[0.0], np.asarray(precision, float), [0.0]])
    p = np.maximum.accumulate(p[::-1])[::-1]
    i = np.flatnonzero(r[1:] != r[:-1])
    return float(np.sum((r[i + 1] - r[i]) * p[i + 1]))


def match_detections(preds: Sequence[Boxes], truths: Sequence[Boxes], *, iou: float = 0.5,
                     label: str | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """Greedy VOC matching over images.

    Returns:
        (scores (D,), true-positive flags (D,), number of ground-truth boxes); only boxes of
        ``label`` when given (class-agnostic otherwise).
    """
    if len(preds) != len(truths):
        raise InputError(f"evaluation: {len(preds)} predicted images but {len(truths)} ground-truth images")
    scores, tps, n_gt = [], [], 0
    for p, t in zip(preds, truths, strict=True):
        pm = np.ones(len(p), bool) if label is None else (p.labels == label)
        tm = np.ones(len(t), bool) if label is None else (t.labels == label)
        pb, ps, tb = p.xyxy[pm], p.scores[pm], t.xyxy[tm]
        n_gt += len(tb)
        order = np.argsort(-ps, kind="stable")
        used = np.zeros(len(tb), bool)
        ov = box_iou(pb, tb) if len(tb) and len(pb) else np.zeros((len(pb), len(tb)))
        for i in order:
            ok = False
            if len(tb):
                cand = np.where(used, -1.0, ov[i])
                j = int(cand.argmax())
                if cand[j] >= iou:
                    used[j] = ok = True
            scores.append(ps[i])
            tps.append(ok)
    return np.array(scores, float), np.array(tps, bool), n_gt


def average_precision(preds: Sequence[Boxes], truths: Sequence[Boxes], *, iou: float = 0.5,
                      label: str | None = None) -> dict[str, Any]:
    """VOC AP with its precision-recall curve (``recall``, ``precision`` arrays) and counts."""
    s, tp, n_gt = match_detections(preds, truths, iou=iou, label=label)
    order = np.argsort(-s, kind="stable")
    tp = tp[order]
    ctp, cfp = np.cumsum(tp), np.cumsum(~tp)
    rec = ctp / max(n_gt, 1)
    prec = ctp / np.maximum(ctp + cfp, 1)
    ap = voc_ap(rec, prec) if n_gt else 0.0
    return {"ap": ap, "recall": rec, "precision": prec, "scores": s[order], "n_gt": n_gt, "n_det": int(len(s)),
            "tp": int(tp.sum())}


def pipeline_accuracy(acc_cd: float, acc_sd: float, acc_sc: float) -> float:
    """The thesis' pipeline accuracy ``Acc_P = Acc_CD x Acc_SD x Acc_SC``."""
    return float(acc_cd) * float(acc_sd) * float(acc_sc)


def read_box_lines(path: str | Path, *, root: str | Path | None = None) -> dict[str, Boxes]:
    """The thesis authors' format: ``path x0,y0,x1,y1,class ...`` per line (classes as names or indices).

    Raises:
        InputError: naming the file and line of a malformed entry.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: box list not found")
    out: dict[str, Boxes] = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        parts = line.strip().split()
        if not parts:
            continue
        boxes, labels = [], []
        for tok in parts[1:]:
            f = tok.split(",")
            if len(f) != 5:
                raise InputError(f"{path}:{n}: expected x0,y0,x1,y1,class, found {tok!r}")
            try:
                boxes.append([float(v) for v in f[:4]])
            except ValueError as exc:
                raise InputError(f"{path}:{n}: box coordinates must be numbers, found {tok!r}") from exc
            labels.append(f[4])
        key = str(Path(root) / parts[0]) if root is not None else parts[0]
        out[key] = Boxes(np.array(boxes).reshape(-1, 4), np.array(labels, dtype=object))
    return out


def read_yolo_folder(images: str | Path, *, names: Sequence[str] = ("screw",)) -> dict[str, Boxes]:
    """YOLO labels (``cls cx cy w h`` normalised) beside an images folder (``../labels/NAME.txt``).

    Images without a label file are left out (unlabelled, not "no screws").
    """
    from ..io.images import read_image_size

    images = Path(images)
    if not images.is_dir():
        raise InputError(f"{images}: not a folder of images")
    lab_dir = images.parent / "labels"
    out: dict[str, Boxes] = {}
    for im in sorted(images.iterdir()):
        if im.suffix.lower() not in (".jpg", ".jpeg", ".png"):
            continue
        lf = lab_dir / (im.stem + ".txt")
        if not lf.is_file():
            continue
        rows = [r.split() for r in lf.read_text().splitlines() if r.strip()]
        if not rows:
            continue
        W, H = read_image_size(im)
        try:
            a = np.array([[float(v) for v in r[:5]] for r in rows])
        except ValueError as exc:
            raise InputError(f"{lf}: expected 'cls cx cy w h' rows") from exc
        cx, cy, w, h = a[:, 1] * W, a[:, 2] * H, a[:, 3] * W, a[:, 4] * H
        labels = [names[int(c)] if int(c) < len(names) else str(int(c)) for c in a[:, 0]]
        out[str(im)] = Boxes(np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1),
                             np.array(labels, dtype=object))
    return out


def read_coco_boxes(path: str | Path, *, images: str | Path | None = None) -> dict[str, Boxes]:
    """COCO instance JSON -> boxes per image file (bbox xywh -> xyxy, category names as labels)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        cats = {c["id"]: c["name"] for c in doc["categories"]}
        files = {im["id"]: im["file_name"] for im in doc["images"]}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a COCO instance file ({exc})") from exc
    per: dict[int, list] = {i: [] for i in files}
    for a in doc.get("annotations", []):
        per.setdefault(a["image_id"], []).append(a)
    out = {}
    for iid, anns in per.items():
        xyxy = np.array([[a["bbox"][0], a["bbox"][1], a["bbox"][0] + a["bbox"][2], a["bbox"][1] + a["bbox"][3]]
                         for a in anns]).reshape(-1, 4)
        name = files.get(iid, str(iid))
        out[str(Path(images) / name) if images is not None else name] = Boxes(
            xyxy, np.array([cats.get(a["category_id"], "?") for a in anns], dtype=object))
    return out


def pr_picture(curves: dict[str, dict[str, Any]], path: str | Path, *, title: str = "screws") -> Path:
    """Precision-recall curves (one per entry, labelled with its AP) as a PNG."""
    plt = require("matplotlib.pyplot", "viz")
    fig, ax = plt.subplots(figsize=(5.5, 4.5), dpi=110)
    for name, c in curves.items():
        ax.plot(c["recall"], c["precision"], label=f"{name} (AP {c['ap']:.3f})")
    ax.set_xlim(0, 1.01)
    ax.set_ylim(0, 1.01)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def candidate_recall(cands: Any, truth: Boxes, *, iou: float = 0.5) -> tuple[int, int, float]:
    """(hits, ground truth, mean IoU of the hits): ground-truth boxes covered by a candidate circle."""
    if len(truth) == 0:
        return 0, 0, 0.0
    if len(cands) == 0:
        return 0, len(truth), 0.0
    ov = box_iou(truth.xyxy, cands.xyxy).max(axis=1)
    hit = ov >= iou
    return int(hit.sum()), len(truth), float(ov[hit].mean()) if hit.any() else 0.0


def evaluate_synthetic(detector: Any, seeds: Iterable[int], *, size: tuple[int, int] = (1382, 986),
                       use_scale: bool = True, family: str = "hdd", use_depth: bool = True,
                       progress: bool = False) -> dict[str, Any]:
    """Render fresh scenes and score a :class:`~reclaim.screws.ScrewDetector` on them.

    With ``use_scale`` the detector has the table-plane scale, as from a calibration; with
    ``use_depth`` as well, head types are read at each head's own scale from the render's (noisy)
    depth map, as the pipeline does with a depth map or cloud (:func:`~reclaim.screws.detector.head_scales`),
    and a circle going down into the depth map is an empty hole (:func:`~reclaim.screws.detector.head_relief`);
    without it, at the scale ``head_height_mm`` above the table (the detector's config).

    Returns AP50 of screw detection (class-agnostic), mean IoU of the matched detections, type
    accuracy on the detected screws, the candidates' recall and mean IoU, the thesis' pipeline
    accuracy, the per-type AP, and the precision-recall curves.
    """
    from ..screws.detector import head_relief_fn, head_scale_fn
    from ..screws.types import head_type
    from ..synth import render_scene

    preds, truths = [], []
    hits = n_gt = 0
    c_iou: list[float] = []
    type_ok = type_n = drive_ok = 0
    det_ious: list[float] = []
    seeds = list(seeds)
    it = seeds
    if progress:
        from tqdm import tqdm

        it = tqdm(seeds, desc="evaluate screws", dynamic_ncols=True)
    for seed in it:
        obs, truth = render_scene(np.random.default_rng(seed), family, size=size, cloud=False)
        mpp = float(truth.metadata["mm_per_px_table"]) if use_scale else None
        t = Boxes.from_screws(truth.screws)
        cands = detector.candidates(obs.rgb, mm_per_px=mpp)
        h, n, mi = candidate_recall(cands, t)
        hits, n_gt = hits + h, n_gt + n
        if h:
            c_iou.append(mi * h)
        head = head_scale_fn(obs, head_height_mm=float(getattr(detector.cfg, "head_height_mm", 0.0)),
                             use_depth=use_depth) if use_scale else None
        relief = head_relief_fn(obs) if use_scale and use_depth else None
        screws = detector.detect(obs.rgb, mm_per_px=mpp, head_scale=head, head_relief=relief)
        p = Boxes.from_screws(screws)
        p.labels = np.array([head_type(x).name if x != "screw" else x for x in p.labels], dtype=object)
        preds.append(p)
        truths.append(t)
        if len(p) and len(t):
            ov = box_iou(t.xyxy, p.xyxy)
            j = ov.argmax(axis=1)
            for i in range(len(t)):
                if ov[i, j[i]] >= 0.5:
                    det_ious.append(ov[i, j[i]])
                    type_n += 1
                    type_ok += int(p.labels[j[i]] == head_type(t.labels[i]).name)
                    drive_ok += int(p.labels[j[i]] != "screw"
                                    and head_type(p.labels[j[i]]).drive == head_type(t.labels[i]).drive)
    agn = average_precision(preds, truths)
    types = sorted({x for t in truths for x in t.labels})
    per_type = {k: average_precision(preds, truths, label=k)["ap"] for k in types}
    rec = hits / max(n_gt, 1)
    prec_at = agn["tp"] / max(agn["n_det"], 1)
    type_acc = type_ok / max(type_n, 1)
    return {"images": len(seeds), "screws": n_gt, "ap50": agn["ap"], "detections": agn["n_det"],
            "precision": prec_at, "recall": agn["tp"] / max(n_gt, 1),
            "mean_iou_detections": float(np.mean(det_ious)) if det_ious else 0.0,
            "type_accuracy": type_acc, "drive_accuracy": drive_ok / max(type_n, 1), "candidate_recall": rec,
            "candidate_mean_iou": float(sum(c_iou) / max(hits, 1)),
            "pipeline_accuracy": pipeline_accuracy(rec, agn["tp"] / max(hits, 1) if hits else 0.0, type_acc),
            "type_map50": float(np.mean(list(per_type.values()))) if per_type else 0.0,
            "per_type_ap50": per_type, "curve": agn}


def evaluate_unscrewed(detector: Any, seeds: Iterable[int], *, size: tuple[int, int] = (1382, 986),
                       unscrew: tuple[str, ...] = ("platters_clamp", "magnet", "head_contacts"),
                       use_depth: bool = False) -> dict[str, Any]:
    """Open drives whose screws on ``unscrew`` parts were taken out: the empty holes left where
    they were (the artefacts above all not to take for screws) and the screws still in. With
    ``use_depth`` the detector also has the render's depth map (heads at their own scale, and
    circles that go down are holes, as in the pipeline); without it, the photo and its scale alone.

    Returns the holes, how many a detection claims as a screw (its centre within 0.6 hole radii,
    at least 3 px), the remaining screws and their recall, and the AP50 on the remaining screws.
    """
    from ..synth.hdd import Edit
    from ..synth.render import render

    holes = taken = 0
    preds, truths = [], []
    for seed in seeds:
        r = render(np.random.default_rng(seed), "hdd", size=size, stage="lid_off", cloud=False,
                   edit=Edit(unscrew=frozenset(unscrew)))
        truth = r.truth
        mpp = float(truth.metadata["mm_per_px_table"])
        if use_depth:
            det = detector.run(r.observation)
        else:
            det = detector.detect(r.observation.rgb, mm_per_px=mpp)
        hole = [a for a in truth.screws if a.id.startswith("hole_")]
        holes += len(hole)
        if len(det):
            dxy = np.array([d.center_xy for d in det], float)
            for h in hole:
                d = np.linalg.norm(dxy - np.asarray(h.center_xy), axis=1)
                taken += int((d <= max(0.6 * h.radius_px, 3.0)).any())
        preds.append(Boxes.from_screws(det))
        truths.append(Boxes.from_screws(truth.screws))
    agn = average_precision(preds, truths)
    n_gt = sum(len(t) for t in truths)
    return {"images": len(list(truths)), "holes": holes, "holes_taken_for_screws": taken,
            "hole_false_positive_rate": taken / holes if holes else float("nan"), "screws": n_gt,
            "recall": agn["tp"] / max(n_gt, 1), "ap50": agn["ap"], "detections": agn["n_det"]}


def evaluate_real(detector: Any, truth: dict[str, Boxes], *, mm_per_px: float | None = None,
                  progress: bool = False) -> dict[str, Any]:
    """Score a detector on real photos with screw boxes (class-agnostic: screw or not).

    Returns AP50, precision and recall at the detector's threshold, the candidates' recall and mean
    IoU, and the precision-recall curve. Types are not scored (real sets label drives such as
    Phillips/hex, not the 12 sizes).
    """
    from ..io.images import read_image

    preds, truths = [], []
    hits = n_gt = 0
    c_iou = 0.0
    items = list(truth.items())
    if progress:
        from tqdm import tqdm

        items = tqdm(items, desc="evaluate screws", dynamic_ncols=True)
    for path, t in items:
        rgb = read_image(path)
        cands = detector.candidates(rgb, mm_per_px=mm_per_px)
        h, n, mi = candidate_recall(cands, t)
        hits, n_gt, c_iou = hits + h, n_gt + n, c_iou + mi * h
        p = Boxes.from_screws(detector.detect(rgb, mm_per_px=mm_per_px))
        preds.append(p)
        truths.append(Boxes(t.xyxy, np.full(len(t), "screw", dtype=object)))
    agn = average_precision(preds, truths)
    return {"images": len(items), "screws": n_gt, "ap50": agn["ap"], "detections": agn["n_det"],
            "precision": agn["tp"] / max(agn["n_det"], 1), "recall": agn["tp"] / max(n_gt, 1),
            "candidate_recall": hits / max(n_gt, 1), "candidate_mean_iou": c_iou / max(hits, 1), "curve": agn}
