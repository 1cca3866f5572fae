"""Wire-segmentation scores: SSIM (the thesis' eq. 5.7), IoU and F1, and false positives on distractors.

:func:`mask_scores` scores one prediction against one truth mask; :class:`WireScores`
accumulates them over a test set and reports min / mean / max per metric (the thesis' tables
5.4 and 5.5).

SSIM is the standard structural similarity (Wang et al. 2004, the thesis' eq. 5.7):
``SSIM(x, y) = ((2 mu_x mu_y + c1)(2 sigma_xy + c2)) / ((mu_x^2 + mu_y^2 + c1)(sigma_x^2 + sigma_y^2 + c2))``
averaged over 7x7 windows (skimage's ``structural_similarity`` with ``data_range=1``). ``ssim`` is
computed between the predicted *mask* (probability >= threshold) and the 0/1 truth mask, as the
thesis compares predicted and annotated mask images; ``ssim_prob`` is the same on the raw
probability map (stricter: a faint 0.02 haze over the background already costs a lot, because
the constants c1 = 1e-4 and c2 = 9e-4 are small next to it).

Example:
    >>> import numpy as np
    >>> t = np.zeros((64, 64), bool); t[20:30, :] = True
    >>> s = mask_scores(t.astype(np.float32), t)
    >>> round(s["iou"], 3), round(s["f1"], 3), round(s["ssim"], 3)
    (1.0, 1.0, 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ShapeError

__all__ = ["mask_scores", "WireScores", "ssim"]


def ssim(prob: np.ndarray, truth: np.ndarray) -> float:
    """SSIM between a probability map and a 0/1 mask (both (H, W), values in [0, 1])."""
    from skimage.metrics import structural_similarity

    a = np.asarray(prob, np.float64)
    b = np.asarray(truth, np.float64)
    if min(a.shape) < 7:
        return float(1.0 - np.abs(a - b).mean())
    return float(structural_similarity(a, b, data_range=1.0))


def mask_scores(prob: np.ndarray, truth: np.ndarray, *, threshold: float = 0.5,
                distractor: np.ndarray | None = None) -> dict[str, float]:
    """Scores of one prediction.

    Args:
        prob: (H, W) float wire probability (or a bool mask).
        truth: (H, W) bool truth mask.
        threshold: probability at which a pixel counts as wire.
        distractor: (H, W) bool distractor pixels (heat pipes ...), or None.

    Returns:
        ``iou``, ``f1``, ``precision``, ``recall``, ``ssim`` (predicted mask vs truth), ``ssim_prob``
        (probability map vs truth) and, with ``distractor``,
        ``distractor_fp`` (share of distractor pixels predicted wire; 0 when there are none)
        and ``distractor_px``. Empty truth and empty prediction score IoU = F1 = 1.
    """
    p = np.asarray(prob, np.float32)
    t = np.asarray(truth, bool)
    if p.shape != t.shape or p.ndim != 2:
        raise ShapeError("prob", f"an (H, W) map like the truth {t.shape}", p.shape)
    pred = p >= threshold
    tp = float(np.count_nonzero(pred & t))
    fp = float(np.count_nonzero(pred & ~t))
    fn = float(np.count_nonzero(~pred & t))
    union = tp + fp + fn
    iou = 1.0 if union == 0 else tp / union
    f1 = 1.0 if union == 0 else 2 * tp / (2 * tp + fp + fn)
    prec = 1.0 if tp + fp == 0 else tp / (tp + fp)
    rec = 1.0 if tp + fn == 0 else tp / (tp + fn)
    out = {"iou": iou, "f1": f1, "precision": prec, "recall": rec, "ssim": ssim(pred, t),
           "ssim_prob": ssim(np.clip(p, 0, 1), t)}
    if distractor is not None:
        d = np.asarray(distractor, bool)
        if d.shape != t.shape:
            raise ShapeError("distractor", f"an (H, W) mask like the truth {t.shape}", d.shape)
        n = int(d.sum())
        out["distractor_px"] = float(n)
        out["distractor_fp"] = float(np.count_nonzero(pred & d)) / n if n else 0.0
    return out


@dataclass
class WireScores:
    """Accumulates :func:`mask_scores` over a test set: ``update() / compute() / reset()``."""

    rows: list[dict[str, Any]] = field(default_factory=list)

    def update(self, prob: np.ndarray, truth: np.ndarray, *, name: str = "", threshold: float = 0.5,
               distractor: np.ndarray | None = None, **extra: Any) -> dict[str, Any]:
        """Score one image and keep the row; returns it."""
        row = {"name": name, **mask_scores(prob, truth, threshold=threshold, distractor=distractor), **extra}
        self.rows.append(row)
        return row

    def reset(self) -> None:
        self.rows.clear()

    def compute(self) -> dict[str, Any]:
        """Min / mean / max per metric over the rows.

        Returns:
            ``{"n": N, "iou": {"min", "mean", "max"}, "f1", "ssim", "precision", "recall"}`` and
            ``distractor_fp`` (with ``pooled`` and ``n``) over the images with distractor pixels.
        """
        out: dict[str, Any] = {"n": len(self.rows)}
        for k in ("iou", "f1", "ssim", "ssim_prob", "precision", "recall"):
            v = np.array([r[k] for r in self.rows], np.float64)
            out[k] = ({"min": float(v.min()), "mean": float(v.mean()), "max": float(v.max())} if v.size
                      else {"min": None, "mean": None, "max": None})
        dr = [r for r in self.rows if r.get("distractor_px", 0) > 0]
        if dr:
            v = np.array([r["distractor_fp"] for r in dr])
            px = np.array([r["distractor_px"] for r in dr])
            out["distractor_fp"] = {"min": float(v.min()), "mean": float(v.mean()), "max": float(v.max()),
                                    "pooled": float((v * px).sum() / px.sum()), "n": len(dr)}
        return out

    def table(self) -> str:
        """A small text table (metric, min, mean, max)."""
        c = self.compute()
        lines = [f"{'metric':<14}{'min':>8}{'mean':>8}{'max':>8}   (n = {c['n']})"]
        for k in ("ssim", "ssim_prob", "iou", "f1", "precision", "recall", "distractor_fp"):
            if k in c and c[k]["mean"] is not None:
                lines.append(f"{k:<14}{c[k]['min']:>8.3f}{c[k]['mean']:>8.3f}{c[k]['max']:>8.3f}")
        return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# test sets
# ------------------------------------------------------------------------------------------


def synthetic_wire_scenes(n: int, *, seed: int = 1000, size: tuple[int, int] = (1382, 986),
                          base: str | None = None):
    """Yield ``n`` fresh scenes ``(name, rgb, wire, distractor, heat_pipe, meta)`` from seeds ``[seed, i]``.

    ``base`` None cycles through ``hdd``, ``background`` and ``gpu`` so each kind is represented.
    """
    from ..synth.wires import WIRE_BASES, render_wire_scene

    for i in range(n):
        b = base or WIRE_BASES[i % len(WIRE_BASES)]
        rgb, w, d, meta = render_wire_scene(np.random.default_rng([seed, i]), size=size, base=b)
        yield f"synth_{seed}_{i}_{b}", rgb, w, d, meta["heat_pipe"], meta


def mbest_scenes(root: Any):
    """Yield ``(name, rgb, wire)`` from a wires-mbest style folder: ``*/images/imgN.jpg`` + ``*/gt_labels/imgN.npy``
    (instance label maps, > 0 = wire). Also accepts a reclaim wire data folder (images/ + masks/).

    Raises:
        InputError: the folder holds neither layout.
    """
    from pathlib import Path

    from ..errors import InputError
    from ..io.images import read_image

    root = Path(root)
    if not root.is_dir():
        raise InputError("expected a folder of annotated wire images", path=root)
    labels = sorted(root.glob("**/gt_labels/*.npy"))
    if labels:
        for lp in labels:
            stem = lp.stem
            imgs = [p for p in (lp.parent.parent / "images").glob(stem + ".*")]
            if not imgs:
                raise InputError(f"label {lp.name} has no image {stem}.* in {lp.parent.parent / 'images'}", path=lp)
            rgb = read_image(imgs[0])
            lab = np.load(lp)
            if lab.shape != rgb.shape[:2]:
                raise InputError(f"label map {lab.shape} differs from its image {rgb.shape[:2]}", path=lp)
            yield f"{lp.parent.parent.name}/{stem}", rgb, lab > 0
        return
    from ..wires.dataset import list_samples, read_sample

    for s in list_samples(root, require_masks=True):
        rgb, m, _ = read_sample(s)
        yield s.name, rgb, m


def evaluate_segmenter(segmenter: Any, scenes, *, threshold: float | None = None, raw: bool = False) -> WireScores:
    """Score a wire segmenter over ``scenes`` (tuples ``(name, rgb, wire[, distractor[, heat_pipe]])``).

    By default what it reports is scored: the probability map on the pixels of the segments
    :meth:`~reclaim.wires.WireSegmenter.segment` keeps (components under ``min_segment_px`` or
    ``min_segment_score`` dropped), 0 elsewhere; ``raw`` scores the network's map
    (``predict_mask``) alone. The distractor false-positive figure uses the heat-pipe mask when
    the scene has one (the thesis' failure case), else the distractor mask.
    """
    import time

    acc = WireScores()
    thr = segmenter.config.threshold if threshold is None else threshold
    for sc in scenes:
        name, rgb, truth = sc[0], sc[1], sc[2]
        dis = sc[4] if len(sc) > 4 else (sc[3] if len(sc) > 3 else None)
        t0 = time.perf_counter()
        prob = segmenter.predict_mask(rgb)
        if not raw:
            prob = segmenter.kept_prob(prob, segmenter.segment(rgb, prob=prob))
        acc.update(prob, truth, name=name, threshold=thr, distractor=dis,
                   seconds=round(time.perf_counter() - t0, 3), size=[int(rgb.shape[1]), int(rgb.shape[0])])
    return acc
