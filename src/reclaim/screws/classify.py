"""Screw crop classifiers on the ImageNet EfficientNet-Lite0 backbone, and their ensembles.

:func:`build_screwnet` (a torch module) sees a candidate's crop (the circle plus a margin, resized to the input
size) and, when the image scale is known, the candidate's radius in millimetres: Torx T6 and T9
have the same shape and differ only in size, so a scale-free crop cannot tell them apart. It has
one 13-way head (``artefact`` = not a screw, then the 12 head types) and a 3-number regression
of the true circle relative to the candidate ((dx, dy) / r, log(r_true / r)), which moves
candidates past the accuracy of the Hough circles.

Both of the thesis' calls come out of the one head: :meth:`ScrewClassifier.detect` is the
probability of "a screw" (1 - p(artefact)) and :meth:`ScrewClassifier.classify` the distribution
over the 12 head types given a screw. :class:`Ensemble` combines any number of classifiers with
weights (the thesis' rule 1.2 x InceptionV3 + 0.8 x Xception is one configuration); its score is
the weighted mean, so thresholds live in 0..1.

Torch is imported only when a model is built or loaded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelError, ShapeError, require
from .dataset import CLASSES

__all__ = ["ScrewClassifier", "Ensemble", "TypeEnsemble", "Prediction", "build_screwnet", "sweep_threshold"]

N_CLASSES = len(CLASSES)
_REF_MM = 2.5


def build_screwnet(*, pretrained: bool = True, hidden: int = 256, dropout: float = 0.2):
    """A :class:`ScrewNet` (a torch module); ImageNet-initialised backbone when ``pretrained``."""
    torch = require("torch", "ml")
    nn = torch.nn
    from ..nn.backbones import lite0_features

    class ScrewNet(nn.Module):
        """EfficientNet-Lite0 features (stride 32) -> mean pool, + log radius (mm) -> MLP -> 13 + 3."""

        def __init__(self) -> None:
            super().__init__()
            self.backbone = lite0_features(pretrained=pretrained, out_indices=(4,))
            self.head = nn.Sequential(nn.Linear(320 + 2, hidden), nn.ReLU(inplace=True), nn.Dropout(dropout),
                                      nn.Linear(hidden, N_CLASSES + 3))

        def forward(self, x, radius_mm):  # noqa: D102
            f = self.backbone(x)[-1].mean(dim=(2, 3))
            known = torch.isfinite(radius_mm)
            s = torch.where(known, torch.log(radius_mm.nan_to_num(_REF_MM).clamp(min=1e-3) / _REF_MM),
                            torch.zeros_like(radius_mm))
            out = self.head(torch.cat([f, s[:, None], known.to(f.dtype)[:, None]], dim=1))
            return out[:, :N_CLASSES], out[:, N_CLASSES:]

    return ScrewNet()



@dataclass
class Prediction:
    """Classifier outputs for N crops.

    Attributes:
        probs: (N, 13) class probabilities (``artefact`` first, then the 12 head types).
        offset: (N, 3) predicted true circle relative to the candidate ((dx, dy) / r, log(r_true / r)).
    """

    probs: np.ndarray
    offset: np.ndarray

    @property
    def screw_score(self) -> np.ndarray:
        """(N,) probability that the crop is a screw."""
        return 1.0 - self.probs[:, 0]

    @property
    def type_probs(self) -> np.ndarray:
        """(N, 12) head-type distribution given a screw."""
        p = self.probs[:, 1:]
        return p / np.maximum(p.sum(axis=1, keepdims=True), 1e-12)


@dataclass
class ScrewClassifier:
    """One trained crop classifier (loaded from fp16 safetensors with its model card).

    Attributes:
        model: the torch module (eval mode).
        card: the model card (input size, margin, classes, threshold, metrics...).
        path: where it was loaded from.
        version: the weights' hash.
    """

    model: Any
    card: dict = field(default_factory=dict)
    path: str = ""
    version: str = ""

    @classmethod
    def load(cls, path: str | Path | None = None, *, name: str = "screws") -> ScrewClassifier:
        """Load weights (None: the shipped model ``name``: ``screws``, or ``screw_types`` for the
        fixed-scale head-type classifier).
        """
        from ..nn.weights import load_weights, shipped, weights_hash

        path = Path(path) if path is not None else shipped(name)
        state, card = load_weights(path)
        if tuple(card.get("classes", CLASSES)) != CLASSES:
            raise ModelError(f"{path}: classes {card.get('classes')} differ from reclaim's {list(CLASSES)}")
        model = build_screwnet(pretrained=False)
        try:
            model.load_state_dict(state)
        except RuntimeError as exc:
            raise ModelError(f"{path}: weights do not fit the screw classifier ({exc})") from exc
        model.eval()
        from ..nn.fuse import fold_batchnorm

        fold_batchnorm(model)  # batch norms folded into their convolutions: same outputs, less CPU time
        return cls(model=model, card=card, path=str(path), version=weights_hash(path))

    @property
    def input_size(self) -> int:
        return int(self.card.get("input", {}).get("size", 64))

    @property
    def margin(self) -> float:
        return float(self.card.get("input", {}).get("margin", 0.4))

    @property
    def window_mm(self) -> float | None:
        """The crop side in mm for a fixed-scale model (the head-type classifier), None for candidate crops."""
        w = self.card.get("input", {}).get("window_mm")
        return float(w) if w else None

    def crops(self, rgb: np.ndarray, center_xy: np.ndarray, radius: np.ndarray,
              mm_per_px: float | np.ndarray | None = None) -> np.ndarray:
        """The input crops of circles in ``rgb`` for this model: circle plus margin, or a fixed window in mm
        (``mm_per_px``: the image's scale, or one per circle).
        """
        from .propose import crop_candidates, crop_fixed_scale

        if self.window_mm is not None:
            if mm_per_px is None or not np.all(np.asarray(mm_per_px) > 0):
                raise ModelError(f"{self.path or 'screw classifier'}: a fixed-scale model needs the image scale")
            return crop_fixed_scale(rgb, center_xy, mm_per_px, window_mm=self.window_mm, size=self.input_size)
        return crop_candidates(rgb, center_xy, radius, size=self.input_size, margin=self.margin)

    def predict(self, crops: np.ndarray, radius_mm: np.ndarray | None = None, *, batch: int = 256) -> Prediction:
        """Class probabilities and circle offsets for (N, S, S, 3) uint8 crops (S = input size)."""
        torch = require("torch", "ml")
        from ..nn.backbones import to_tensor

        crops = np.asarray(crops)
        if crops.ndim != 4 or crops.shape[1:] != (self.input_size, self.input_size, 3):
            raise ShapeError(f"screw classifier: expected (N, {self.input_size}, {self.input_size}, 3) crops, "
                             f"found {crops.shape}")
        n = len(crops)
        rmm = np.full(n, np.nan, np.float32) if radius_mm is None else np.asarray(radius_mm, np.float32).reshape(n)
        probs, offs = np.zeros((n, N_CLASSES), np.float32), np.zeros((n, 3), np.float32)
        with torch.inference_mode():
            for i in range(0, n, batch):
                x = to_tensor(crops[i:i + batch]).contiguous(memory_format=torch.channels_last)
                logits, off = self.model(x, torch.from_numpy(rmm[i:i + batch]))
                probs[i:i + batch] = torch.softmax(logits, dim=1).numpy()
                offs[i:i + batch] = off.numpy()
        return Prediction(probs, offs)

    def detect(self, crops: np.ndarray, radius_mm: np.ndarray | None = None) -> np.ndarray:
        """(N,) probability that each crop shows a screw (the thesis' screw/artefact detector)."""
        return self.predict(crops, radius_mm).screw_score

    def classify(self, crops: np.ndarray, radius_mm: np.ndarray | None = None) -> np.ndarray:
        """(N, 12) head-type probabilities (the thesis' 12-type classifier)."""
        return self.predict(crops, radius_mm).type_probs


@dataclass
class Ensemble:
    """Weighted classifiers. ``score = sum(w_i * p_i) / sum(w_i)``; a screw when ``score >= threshold``.

    The members share the crop geometry of the first (input size and margin); each member gets
    crops at its own input size when they differ.
    """

    members: Sequence[ScrewClassifier]
    weights: Sequence[float] | None = None
    threshold: float = 0.5
    _what = "screw ensemble"

    def __post_init__(self) -> None:
        if not self.members:
            raise ModelError(f"{self._what}: no classifiers")
        w = [1.0] * len(self.members) if self.weights is None else [float(x) for x in self.weights]
        if len(w) != len(self.members):
            raise ModelError(f"{self._what}: {len(self.members)} classifiers but {len(w)} weights")
        if min(w) < 0 or sum(w) <= 0:
            raise ModelError(f"{self._what}: weights must be >= 0 and not all 0, found {w}")
        self.weights = w

    @property
    def version(self) -> str:
        return "+".join(m.version for m in self.members)

    def predict(self, crops_by_size: dict[int, np.ndarray], radius_mm: np.ndarray | None = None) -> Prediction:
        """Weighted mean of the members' probabilities and offsets (crops keyed by input size)."""
        tot = sum(self.weights)
        probs, offs = None, None
        for m, w in zip(self.members, self.weights, strict=True):
            if w == 0:
                continue
            p = m.predict(crops_by_size[m.input_size], radius_mm)
            probs = p.probs * (w / tot) if probs is None else probs + p.probs * (w / tot)
            offs = p.offset * (w / tot) if offs is None else offs + p.offset * (w / tot)
        return Prediction(probs, offs)


@dataclass
class TypeEnsemble(Ensemble):
    """Fixed-scale head-type classifiers read together: the weighted mean of their probabilities.

    An :class:`Ensemble` whose members crop alike (the same ``input.window_mm`` and input size), so
    one crop per head serves them all. It answers the calls the detector makes of one head-type
    classifier (:meth:`crops`, :meth:`predict`, ``window_mm``, ``path``, ``version``).
    """

    _what = "head-type ensemble"

    def __post_init__(self) -> None:
        super().__post_init__()
        first = self.members[0]
        for m in self.members[1:]:
            if (m.window_mm, m.input_size) != (first.window_mm, first.input_size):
                raise ModelError(f"{m.path}: crops {m.window_mm} mm at {m.input_size} px, but {first.path} crops "
                                 f"{first.window_mm} mm at {first.input_size} px; a head-type ensemble's members "
                                 "must crop alike")

    @property
    def path(self) -> str:
        return "+".join(m.path for m in self.members)

    @property
    def window_mm(self) -> float | None:
        return self.members[0].window_mm

    @property
    def input_size(self) -> int:
        return self.members[0].input_size

    def crops(self, rgb: np.ndarray, center_xy: np.ndarray, radius: np.ndarray,
              mm_per_px: float | np.ndarray | None = None) -> np.ndarray:
        """The members' (common) input crops: see :meth:`ScrewClassifier.crops`."""
        return self.members[0].crops(rgb, center_xy, radius, mm_per_px)

    def predict(self, crops: np.ndarray, radius_mm: np.ndarray | None = None) -> Prediction:  # type: ignore[override]
        """Weighted mean of the members' probabilities and offsets, all from ``crops``."""
        return super().predict({self.input_size: crops}, radius_mm)


def sweep_threshold(scores: np.ndarray, is_screw: np.ndarray, *, lo: float = 0.05, hi: float = 0.95,
                    step: float = 0.01) -> tuple[float, dict[str, float]]:
    """The thesis' threshold sweep: the threshold in [lo, hi] (step ``step``) with the best F1.

    The thesis slid 0.5..1.5 in steps of 0.01 over a sum of weights 2.0; on reclaim's weighted mean
    that range is 0.25..0.75. Ties go to the higher threshold (fewer false screws).

    Returns:
        (threshold, {"f1", "precision", "recall", "accuracy"} at it).
    """
    scores = np.asarray(scores, float)
    y = np.asarray(is_screw, bool)
    best_t, best = lo, {"f1": -1.0}
    for t in np.arange(lo, hi + step / 2, step):
        pred = scores >= t
        tp, fp, fn = int((pred & y).sum()), int((pred & ~y).sum()), int((~pred & y).sum())
        p = tp / max(tp + fp, 1)
        r = tp / max(tp + fn, 1)
        f1 = 2 * p * r / max(p + r, 1e-12)
        if f1 >= best["f1"]:
            best_t, best = float(round(t, 4)), {"f1": f1, "precision": p, "recall": r,
                                                "accuracy": float((pred == y).mean()) if len(y) else 0.0}
    return best_t, best
