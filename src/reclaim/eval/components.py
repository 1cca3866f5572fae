"""Evaluation of component instance segmentation: COCO AP through pycocotools, mean-F, per class.

* **COCO** (``segm`` and ``bbox``): AP (IoU 0.50:0.95), AP50, AP75, APs / APm / APl (areas
  below 32², between 32² and 96², above 96² pixels at the evaluated resolution), computed by
  ``pycocotools.cocoeval.COCOeval`` on every prediction (down to the model's 0.05 floor).
* **mean-F** (the thesis' figure): each truth instance is matched to at most one prediction of
  its class (greedy by score, mask IoU >= 0.5) among the predictions the segmenter reports
  (score >= its threshold); its F-measure is ``2 |P ∩ G| / (|P| + |G|)``. ``mean_f`` averages
  over all truth instances (0 for a missed one); ``mean_f_matched`` over the matched ones only
  (the thesis' reading: the quality of the masks found); precision and recall of the matching
  are reported beside them.
* **per class**: number of truth and predicted instances, mask AP / AP50, box AP, mean-F.

    >>> import numpy as np
    >>> m = np.zeros((40, 60), bool); m[5:25, 10:40] = True
    >>> truth = [[("platter", m)]]
    >>> ev = evaluate_instances(truth, [[("platter", 0.9, m)]], ["platter"], [(40, 60)])
    >>> round(ev.segm["AP"], 3), round(ev.mean_f, 3)
    (1.0, 1.0)
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["ComponentEvaluation", "evaluate_instances", "evaluate_samples", "evaluate_segmenter",
           "synthetic_scenes", "COCO_KEYS"]

COCO_KEYS: tuple[str, ...] = ("AP", "AP50", "AP75", "APs", "APm", "APl")


@dataclass
class ComponentEvaluation:
    """What :func:`evaluate_instances` measured.

    Attributes:
        segm: COCO mask metrics ``{"AP", "AP50", "AP75", "APs", "APm", "APl"}`` (-1 = no instance
            of that size, as pycocotools says).
        bbox: the same for boxes.
        mean_f: mean F-measure over truth instances (0 for a missed one).
        mean_f_matched: mean F-measure over matched truth instances.
        precision: matched predictions / reported predictions.
        recall: matched truth instances / truth instances.
        per_class: one dict per class: class, truth, predicted, segm_AP, segm_AP50, bbox_AP, mean_f.
        n_images: images evaluated.
        score_threshold: predictions below it were left out of mean-F, precision and recall.
    """

    segm: dict[str, float]
    bbox: dict[str, float]
    mean_f: float
    mean_f_matched: float
    precision: float
    recall: float
    per_class: list[dict[str, Any]] = field(default_factory=list)
    n_images: int = 0
    score_threshold: float = 0.5

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN -> None)."""
        def clean(v: Any) -> Any:
            if isinstance(v, float):
                return None if math.isnan(v) else round(v, 4)
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list):
                return [clean(x) for x in v]
            return v

        return clean({"images": self.n_images, "segm": self.segm, "bbox": self.bbox, "mean_f": self.mean_f,
                      "mean_f_matched": self.mean_f_matched, "precision": self.precision, "recall": self.recall,
                      "score_threshold": self.score_threshold, "per_class": self.per_class})

    def table(self) -> str:
        """The COCO table and the per-class table as text."""
        def f(v: float) -> str:
            return "  -  " if v is None or (isinstance(v, float) and (math.isnan(v) or v < 0)) else f"{v:.3f}"

        lines = [f"{self.n_images} images",
                 "        " + " ".join(f"{k:>6}" for k in COCO_KEYS),
                 "segm    " + " ".join(f"{f(self.segm[k]):>6}" for k in COCO_KEYS),
                 "bbox    " + " ".join(f"{f(self.bbox[k]):>6}" for k in COCO_KEYS),
                 f"mean-F {f(self.mean_f)} (matched only {f(self.mean_f_matched)}), precision "
                 f"{f(self.precision)}, recall {f(self.recall)} at score >= {self.score_threshold}",
                 "",
                 f"{'class':<16}{'truth':>6}{'pred':>6}{'mAP':>7}{'mAP50':>7}{'bAP':>7}{'meanF':>7}"]
        for r in self.per_class:
            lines.append(f"{r['class']:<16}{r['truth']:>6}{r['predicted']:>6}{f(r['segm_AP']):>7}"
                         f"{f(r['segm_AP50']):>7}{f(r['bbox_AP']):>7}{f(r['mean_f']):>7}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def _rle(mask: np.ndarray) -> dict[str, Any]:
    from pycocotools import mask as cm

    return cm.encode(np.asfortranarray(np.asarray(mask, dtype=np.uint8)))


def _coco(truth_rles, pred, classes, sizes, iou_type):
    from pycocotools import mask as cm
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    images = [{"id": i + 1, "height": int(h), "width": int(w)} for i, (h, w) in enumerate(sizes)]
    anns, dets = [], []
    for i, items in enumerate(truth_rles):
        for label, rle in items:
            area = float(cm.area(rle))
            if area <= 0:
                continue
            anns.append({"id": len(anns) + 1, "image_id": i + 1, "category_id": classes.index(label) + 1,
                         "segmentation": rle, "area": area, "bbox": cm.toBbox(rle).tolist(), "iscrowd": 0})
    for i, items in enumerate(pred):
        for label, score, rle in items:
            dets.append({"image_id": i + 1, "category_id": classes.index(label) + 1, "segmentation": rle,
                         "score": float(score), "bbox": cm.toBbox(rle).tolist(), "area": float(cm.area(rle))})
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink):
        gt = COCO()
        gt.dataset = {"images": images, "annotations": anns,
                      "categories": [{"id": k + 1, "name": c} for k, c in enumerate(classes)]}
        gt.createIndex()
        if dets:
            dt = gt.loadRes(dets)
        else:
            dt = COCO()
            dt.dataset = {"images": images, "annotations": [], "categories": gt.dataset["categories"]}
            dt.createIndex()
        ev = COCOeval(gt, dt, iou_type)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    stats = {k: float(v) for k, v in zip(COCO_KEYS, ev.stats[:6], strict=True)}
    prec = ev.eval["precision"]  # [T, R, K, A, M]
    per = {}
    for k, c in enumerate(classes):
        p = prec[:, :, k, 0, -1]
        p50 = prec[0, :, k, 0, -1]
        per[c] = (float(p[p > -1].mean()) if (p > -1).any() else float("nan"),
                  float(p50[p50 > -1].mean()) if (p50 > -1).any() else float("nan"))
    return stats, per


def _dice_matching(truth_masks, pred, classes, threshold):
    """Greedy matching per image and class; returns per-class lists of F (None = missed) and counts."""
    fs: dict[str, list[float | None]] = {c: [] for c in classes}
    n_pred: dict[str, int] = dict.fromkeys(classes, 0)
    matched_pred = 0
    for tms, pms in zip(truth_masks, pred, strict=True):
        for c in classes:
            g = [m for lab, m in tms if lab == c and m.any()]
            p = sorted([(s, m) for lab, s, m in pms if lab == c and s >= threshold], key=lambda t: -t[0])
            n_pred[c] += len(p)
            taken = [False] * len(g)
            best_f: list[float | None] = [None] * len(g)
            gs = [int(m.sum()) for m in g]
            for _s, pm in p:
                ps = int(pm.sum())
                best, bi, bf = 0.5, -1, 0.0
                for j, gm in enumerate(g):
                    if taken[j]:
                        continue
                    inter = int(np.count_nonzero(pm & gm))
                    iou = inter / max(ps + gs[j] - inter, 1)
                    if iou >= best:
                        best, bi, bf = iou, j, 2 * inter / max(ps + gs[j], 1)
                if bi >= 0:
                    taken[bi] = True
                    best_f[bi] = bf
                    matched_pred += 1
            fs[c].extend(best_f)
    return fs, n_pred, matched_pred


def evaluate_instances(truth: Sequence[Sequence[tuple[str, np.ndarray]]],
                       pred: Sequence[Sequence[tuple[str, float, np.ndarray]]], classes: Sequence[str],
                       sizes: Sequence[tuple[int, int]], *, score_threshold: float = 0.5) -> ComponentEvaluation:
    """Score predicted instance masks against truth.

    Args:
        truth: per image, ``(label, mask)`` pairs; masks (H, W) bool at the image's size.
        pred: per image, ``(label, score, mask)`` triples, every prediction (COCO AP uses all).
        classes: the class names evaluated (labels outside are ignored).
        sizes: per image (H, W).
        score_threshold: predictions counted for mean-F, precision and recall.

    Raises:
        InputError: the three per-image lists differ in length, or no class is given.
    """
    if not (len(truth) == len(pred) == len(sizes)):
        raise InputError(f"evaluation: {len(truth)} truth, {len(pred)} prediction and {len(sizes)} size lists")
    classes = list(classes)
    if not classes:
        raise InputError("evaluation: expected at least one class")
    cset = set(classes)
    truth = [[(lab, m) for lab, m in t if lab in cset] for t in truth]
    pred = [[(lab, s, m) for lab, s, m in p if lab in cset] for p in pred]
    truth_rles = [[(lab, _rle(m)) for lab, m in t] for t in truth]
    pred_rles = [[(lab, s, _rle(m)) for lab, s, m in p] for p in pred]
    present = [c for c in classes if any(lab == c for t in truth for lab, _ in t)]
    if present:
        segm, per_s = _coco(truth_rles, pred_rles, classes, sizes, "segm")
        bbox, per_b = _coco(truth_rles, pred_rles, classes, sizes, "bbox")
    else:
        segm = bbox = dict.fromkeys(COCO_KEYS, float("nan"))
        per_s = per_b = {c: (float("nan"), float("nan")) for c in classes}
    fs, n_pred, matched = _dice_matching(truth, pred, classes, score_threshold)
    all_f = [f if f is not None else 0.0 for c in classes for f in fs[c]]
    got = [f for c in classes for f in fs[c] if f is not None]
    total_pred = sum(n_pred.values())
    per_class = []
    for c in classes:
        n_t = len(fs[c])
        if n_t == 0 and n_pred[c] == 0:
            continue
        per_class.append({"class": c, "truth": n_t, "predicted": n_pred[c], "segm_AP": per_s[c][0],
                          "segm_AP50": per_s[c][1], "bbox_AP": per_b[c][0],
                          "mean_f": float(np.mean([f or 0.0 for f in fs[c]])) if n_t else float("nan")})
    return ComponentEvaluation(
        segm=segm, bbox=bbox, mean_f=float(np.mean(all_f)) if all_f else float("nan"),
        mean_f_matched=float(np.mean(got)) if got else float("nan"),
        precision=matched / total_pred if total_pred else float("nan"),
        recall=len(got) / len(all_f) if all_f else float("nan"), per_class=per_class, n_images=len(truth),
        score_threshold=score_threshold)


def _low_floor_segmenter(model_or_seg: Any, classes: Sequence[str], internal_size: int | None):
    from ..components.segmenter import ComponentSegmenter
    from ..config import ComponentConfig

    if isinstance(model_or_seg, ComponentSegmenter):
        cfg = model_or_seg.config.model_copy(update={"score_threshold": 0.05})
        if internal_size:
            cfg = cfg.model_copy(update={"internal_size": int(internal_size)})
        seg = ComponentSegmenter(cfg, model=(model_or_seg.model, model_or_seg.card))
        return seg, float(model_or_seg.config.score_threshold)
    base = ComponentConfig()
    cfg = base.model_copy(update={"score_threshold": 0.05, "internal_size": int(internal_size or base.internal_size)})
    return ComponentSegmenter(cfg, model=(model_or_seg, {"classes": list(classes)})), float(base.score_threshold)


def _predictions(seg: Any, rgb: np.ndarray) -> list[tuple[str, float, np.ndarray]]:
    det = seg.detect(rgb)
    return [(seg.classes[int(lab)], float(s), m) for lab, s, m in zip(det["labels"], det["scores"], det["masks"],
                                                                   strict=True)]


def evaluate_samples(model: Any, classes: Sequence[str], samples: Sequence[Any], *,
                     internal_size: int | None = None) -> ComponentEvaluation:
    """Score a model (a torch module or a :class:`~reclaim.components.ComponentSegmenter`) on annotated samples.

    Args:
        model: the network (``classes`` names its outputs) or a segmenter (its classes and config).
        classes: class names of the samples' label indices.
        samples: :class:`~reclaim.components.data.InstanceSample` list.
        internal_size: the internal size to run at (the segmenter's / config's by default).
    """
    from ..components.data import decode_masks
    from ..io.images import read_image

    seg, thr = _low_floor_segmenter(model, classes, internal_size)
    truth, pred, sizes = [], [], []
    for s in samples:
        rgb = read_image(s.image)
        if rgb.shape[:2] != tuple(s.size_hw):
            raise InputError(f"image is {rgb.shape[1]}x{rgb.shape[0]}, the annotations say "
                             f"{s.size_hw[1]}x{s.size_hw[0]}", path=s.image)
        masks = decode_masks(s.rles, s.size_hw).astype(bool)
        truth.append([(classes[int(lab)], m) for lab, m in zip(s.labels, masks, strict=True)])
        pred.append(_predictions(seg, rgb))
        sizes.append(tuple(s.size_hw))
    return evaluate_instances(truth, pred, list(seg.classes), sizes, score_threshold=thr)


def synthetic_scenes(n: int, *, seed: int, size: tuple[int, int] = (1382, 986), stage: str | None = None):
    """Yield ``n`` freshly rendered drives ``(rgb, [(label, mask), ...])``; scene i uses ``default_rng([seed, i])``."""
    from ..synth.render import render_scene

    for i in range(n):
        obs, truth = render_scene(np.random.default_rng([seed, i]), size=size, stage=stage, cloud=False)
        yield obs.rgb, [(c.label, c.mask) for c in truth.components if c.mask is not None]


def evaluate_segmenter(segmenter: Any, scenes: Any) -> ComponentEvaluation:
    """Score a :class:`~reclaim.components.ComponentSegmenter` on ``(rgb, [(label, mask), ...])`` pairs.

    The pairs come e.g. from :func:`synthetic_scenes`.
    """
    seg, thr = _low_floor_segmenter(segmenter, segmenter.classes, None)
    truth, pred, sizes = [], [], []
    for rgb, items in scenes:
        truth.append(list(items))
        pred.append(_predictions(seg, rgb))
        sizes.append(rgb.shape[:2])
    return evaluate_instances(truth, pred, list(seg.classes), sizes, score_threshold=thr)
