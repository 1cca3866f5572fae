"""Predicate evaluation: precision and recall of the relations of a predicted scene against the truth.

A predicate is only as right as the entities it names, so the evaluation first matches the
predicted entities to the truth's, then compares the predicates through that matching:

* **components**: same label and mask IoU >= 0.5, one to one (Hungarian on IoU, per label);
* **screws** (not artefacts): centre distance <= ``max(0.5 * truth radius, screw_px)``, one to one
  (Hungarian on distance);
* **gaps**: each predicted gap goes to the truth gap holding most of its cloud points (at least
  half of them), or, where point indices are missing, to the nearest truth gap centre within
  ``gap_m``. Several predicted gaps may go to one truth gap (a cavity found in pieces is not a
  wrong relation).

Every predicted predicate's arguments are then renamed to truth ids; an argument without a
partner keeps a name no truth predicate has, so that predicate counts as a false positive.
``next_to`` is compared as an unordered pair and ``gap_between`` with its two parts unordered.

The truth's predicates are those :func:`reclaim.relations.derive` finds on the truth scene (its
exact masks, screws and gap openings), except ``screw_fastens``, which comes from the renderer
(what it built; ``derive`` replaces a scene's predicates, so they are taken before it runs).

Two readings are reported per predicate, and both are named in every output:

* **end to end** (``end_to_end``): all predicates of both sides; a truth predicate whose part was
  not detected is missed, a predicate about a phantom entity is wrong. This mixes the detectors'
  misses with the relation rules' errors.
* **given detection** (``given_detection``): only truth predicates whose arguments were all
  detected and predicted predicates whose arguments all matched: the relation rules' own
  precision and recall on what the detectors found.

    >>> import numpy as np
    >>> from reclaim.scene import Component, Predicate, Scene, Screw
    >>> m = np.zeros((60, 80), bool); m[10:50, 10:70] = True
    >>> comps = [Component.from_mask(m, id="bay_0", label="bay")]
    >>> screws = [Screw(id="screw_0", center_xy=(20, 20), radius_px=4)]
    >>> truth = Scene(components=comps, screws=screws, image_size=(60, 80),
    ...               predicates=[Predicate(name="screw_fastens", args=("screw_0", "bay_0"))])
    >>> ev = evaluate_scene(truth, truth)
    >>> ev.end_to_end["screw_fastens"].precision, ev.end_to_end["screw_fastens"].recall
    (1.0, 1.0)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..relations.predicates import mask_box
from ..scene import Component, Gap, Predicate, Scene, Screw

__all__ = ["SCORED", "RIM", "EntityMatch", "PredicateCounts", "PredicateEvaluation", "match_entities",
           "truth_predicates", "truth_relations", "TRUTH_GAP_BETWEEN_SHARE", "gap_outlines_px", "evaluate_scene",
           "evaluate_synthetic", "tp_text"]

#: the predicates scored by default
SCORED: tuple[str, ...] = ("screw_fastens", "contains", "next_to", "gap_between")
#: the rim reading of ``gap_between`` (see :func:`evaluate_scene`), reported beside the strict one
RIM = "gap_between_rim"
#: the truth names a cavity (``gap_between``) by the two parts that each line at least this share of
#: its rim band, on the exact masks and openings. It is fixed here, apart from the estimator's own
#: ``relations.gap_between_share``: that one is a detector setting (a found opening lies a little off
#: the true one, so a second part's share of its band comes out smaller), and changing it must not
#: change what is scored against
TRUTH_GAP_BETWEEN_SHARE = 0.12


# ------------------------------------------------------------------------------------------
# matching
# ------------------------------------------------------------------------------------------


@dataclass
class EntityMatch:
    """Predicted entity id -> truth entity id, per entity kind, and the entity counts.

    Attributes:
        components: predicted component id -> truth component id (one to one).
        screws: predicted screw id -> truth screw id (one to one).
        gaps: predicted gap id -> truth gap id (several predicted gaps may share one truth gap).
        counts: per kind, ``{"truth", "predicted", "matched"}`` (matched: truth entities found).
    """

    components: dict[str, str] = field(default_factory=dict)
    screws: dict[str, str] = field(default_factory=dict)
    gaps: dict[str, str] = field(default_factory=dict)
    counts: dict[str, dict[str, int]] = field(default_factory=dict)

    def mapping(self) -> dict[str, str]:
        """All kinds in one dict (ids are unique across kinds in a :class:`Scene`)."""
        return {**self.components, **self.screws, **self.gaps}

    def detected(self) -> set[str]:
        """Truth ids that some predicted entity matched."""
        return set(self.components.values()) | set(self.screws.values()) | set(self.gaps.values())


def _mask_of(c: Component, shape: tuple[int, int]) -> np.ndarray:
    if c.mask is not None:
        return c.mask
    m = np.zeros(shape, bool)
    x0, y0, x1, y1 = np.round(c.bbox_xyxy).astype(int)
    m[max(0, y0):max(0, y1), max(0, x0):max(0, x1)] = True
    return m


def _mask_iou(a: np.ndarray, b: np.ndarray, ba: tuple | None, bb: tuple | None, sa: int, sb: int) -> float:
    if ba is None or bb is None or a.shape != b.shape:
        return 0.0
    y0, y1 = max(ba[0], bb[0]), min(ba[1], bb[1])
    x0, x1 = max(ba[2], bb[2]), min(ba[3], bb[3])
    if y1 <= y0 or x1 <= x0:
        return 0.0
    inter = int(np.count_nonzero(a[y0:y1, x0:x1] & b[y0:y1, x0:x1]))
    return inter / max(sa + sb - inter, 1)


def _assign(score: np.ndarray, ok: np.ndarray, *, maximize: bool) -> list[tuple[int, int]]:
    """Hungarian assignment on ``score`` keeping only the pairs allowed by ``ok``."""
    from scipy.optimize import linear_sum_assignment

    if score.size == 0 or not ok.any():
        return []
    big = 1e9
    cost = np.where(ok, -score if maximize else score, big)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if ok[r, c]]


def _match_components(pred: Sequence[Component], truth: Sequence[Component], shape: tuple[int, int],
                      iou_min: float) -> dict[str, str]:
    out: dict[str, str] = {}
    pm = [_mask_of(c, shape) for c in pred]
    tm = [_mask_of(c, shape) for c in truth]
    pb, tb = [mask_box(m) for m in pm], [mask_box(m) for m in tm]
    ps, ts = [int(m.sum()) for m in pm], [int(m.sum()) for m in tm]
    for label in sorted({c.label for c in pred} & {c.label for c in truth}):
        pi = [i for i, c in enumerate(pred) if c.label == label]
        ti = [j for j, c in enumerate(truth) if c.label == label]
        iou = np.array([[_mask_iou(pm[i], tm[j], pb[i], tb[j], ps[i], ts[j]) for j in ti] for i in pi])
        for r, c in _assign(iou, iou >= iou_min, maximize=True):
            out[pred[pi[r]].id] = truth[ti[c]].id
    return out


def _match_screws(pred: Sequence[Screw], truth: Sequence[Screw], screw_px: float) -> dict[str, str]:
    p = [s for s in pred if s.label != "artefact"]
    t = [s for s in truth if s.label != "artefact"]
    if not p or not t:
        return {}
    pc = np.array([s.center_xy for s in p], np.float64)
    tc = np.array([s.center_xy for s in t], np.float64)
    d = np.linalg.norm(pc[:, None, :] - tc[None, :, :], axis=2)
    tol = np.maximum(0.5 * np.array([s.radius_px for s in t], np.float64), screw_px)[None, :]
    return {p[r].id: t[c].id for r, c in _assign(d, d <= tol, maximize=False)}


def _match_gaps(pred: Sequence[Gap], truth: Sequence[Gap], gap_m: float) -> dict[str, str]:
    out: dict[str, str] = {}
    if not pred or not truth:
        return out
    tsets = [np.unique(g.point_indices) for g in truth]
    for g in pred:
        idx = np.unique(g.point_indices)
        if len(idx) and any(len(t) for t in tsets):
            shared = np.array([np.intersect1d(idx, t, assume_unique=True).size for t in tsets])
            k = int(np.argmax(shared))
            if shared[k] >= 0.5 * len(idx):
                out[g.id] = truth[k].id
            continue
        d = np.array([np.linalg.norm(np.asarray(g.center_xyz) - np.asarray(t.center_xyz)) for t in truth])
        k = int(np.argmin(d))
        if d[k] <= gap_m:
            out[g.id] = truth[k].id
    return out


def match_entities(pred: Scene, truth: Scene, *, iou_min: float = 0.5, screw_px: float = 3.0,
                   gap_m: float = 0.01) -> EntityMatch:
    """Match a predicted scene's components, screws and gaps to the truth's (see the module text).

    Args:
        pred: the predicted scene.
        truth: the true scene (same image, same cloud).
        iou_min: least mask IoU of a component pair (same label).
        screw_px: least centre tolerance of a screw pair (px); the tolerance is
            ``max(0.5 * truth radius, screw_px)``.
        gap_m: centre distance of a gap pair when point indices are missing (m, cloud frame).
    """
    shape = pred.image_size or truth.image_size or _shape_of(list(pred.components) + list(truth.components))
    comps = _match_components(list(pred.components), list(truth.components), shape, iou_min)
    screws = _match_screws(list(pred.screws), list(truth.screws), screw_px)
    gaps = _match_gaps(list(pred.gaps), list(truth.gaps), gap_m)

    def real(ents: Iterable[Any]) -> int:
        return sum(1 for e in ents if e.label != "artefact")

    counts = {
        "components": {"truth": len(truth.components), "predicted": len(pred.components),
                       "matched": len(set(comps.values()))},
        "screws": {"truth": real(truth.screws), "predicted": real(pred.screws), "matched": len(set(screws.values()))},
        "gaps": {"truth": len(truth.gaps), "predicted": len(pred.gaps), "matched": len(set(gaps.values()))},
    }
    return EntityMatch(components=comps, screws=screws, gaps=gaps, counts=counts)


def _shape_of(comps: Sequence[Component]) -> tuple[int, int]:
    for c in comps:
        if c.mask is not None:
            return c.mask.shape
    return 1, 1


# ------------------------------------------------------------------------------------------
# scoring
# ------------------------------------------------------------------------------------------


@dataclass
class PredicateCounts:
    """True positives, false positives and false negatives of one predicate."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    #: truth items found, where it differs from ``tp`` (predictions that are true): the rim reading
    #: of ``gap_between``, where several true statements may be made about one cavity
    tp_truth: int | None = None

    @property
    def found(self) -> int:
        """Truth items found (``tp_truth``, else ``tp``)."""
        return self.tp if self.tp_truth is None else self.tp_truth

    @property
    def precision(self) -> float:
        """TP / (TP + FP); NaN when nothing was predicted."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else float("nan")

    @property
    def recall(self) -> float:
        """Found / (found + FN); NaN when the truth has none."""
        return self.found / (self.found + self.fn) if self.found + self.fn else float("nan")

    def add(self, other: PredicateCounts) -> None:
        if self.tp_truth is not None or other.tp_truth is not None:
            self.tp_truth = self.found + other.found
        self.tp += other.tp
        self.fp += other.fp
        self.fn += other.fn

    def to_dict(self) -> dict[str, Any]:
        def r(v: float) -> float | None:
            return None if math.isnan(v) else round(v, 4)

        out = {"tp": self.tp, "fp": self.fp, "fn": self.fn, "precision": r(self.precision), "recall": r(self.recall)}
        if self.tp_truth is not None:
            out["tp_truth"] = self.tp_truth
        return out


@dataclass
class PredicateEvaluation:
    """What :func:`evaluate_scene` / :func:`evaluate_synthetic` measured.

    Attributes:
        end_to_end: per predicate, counts over every predicate of both sides (detection misses
            and phantom entities included).
        given_detection: per predicate, counts over the predicates whose arguments were all
            matched (truth: all detected; predicted: all matched to truth).
        entities: per entity kind, ``{"truth", "predicted", "matched"}`` summed over scenes.
        n_scenes: scenes evaluated.
        errors: a few examples of wrong and missed predicates, in truth ids (``"fp"``/``"fn"``
            lists of strings per predicate and reading), for looking at where errors come from.
        meta: what was evaluated (stage, seeds, size).
    """

    end_to_end: dict[str, PredicateCounts] = field(default_factory=dict)
    given_detection: dict[str, PredicateCounts] = field(default_factory=dict)
    entities: dict[str, dict[str, int]] = field(default_factory=dict)
    n_scenes: int = 0
    errors: list[dict[str, Any]] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def add(self, other: PredicateEvaluation) -> None:
        """Accumulate another evaluation (counts add up)."""
        for mine, theirs in ((self.end_to_end, other.end_to_end), (self.given_detection, other.given_detection)):
            for name, c in theirs.items():
                mine.setdefault(name, PredicateCounts()).add(c)
        for kind, c in other.entities.items():
            d = self.entities.setdefault(kind, {"truth": 0, "predicted": 0, "matched": 0})
            for k, v in c.items():
                d[k] = d.get(k, 0) + v
        self.n_scenes += other.n_scenes
        self.errors.extend(other.errors)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN -> None)."""
        return {"scenes": self.n_scenes, "meta": dict(self.meta),
                "end_to_end": {k: v.to_dict() for k, v in self.end_to_end.items()},
                "given_detection": {k: v.to_dict() for k, v in self.given_detection.items()},
                "entities": {k: dict(v) for k, v in self.entities.items()}}

    def rows(self) -> list[dict[str, Any]]:
        """One row per predicate: both readings side by side."""
        out = []
        for name in self.end_to_end:
            e, g = self.end_to_end[name], self.given_detection.get(name, PredicateCounts())
            out.append({"predicate": name, "e2e_precision": e.precision, "e2e_recall": e.recall, "e2e_tp": e.tp,
                        "e2e_fp": e.fp, "e2e_fn": e.fn, "e2e_found": e.found, "gd_precision": g.precision,
                        "gd_recall": g.recall, "gd_tp": g.tp, "gd_fp": g.fp, "gd_fn": g.fn, "gd_found": g.found})
        return out

    def table(self) -> str:
        """The figures as text (end to end, then given detection)."""
        def f(v: float) -> str:
            return "  -  " if math.isnan(v) else f"{v:.3f}"

        lines = [f"{self.n_scenes} scenes",
                 f"{'':<15}{'end to end':^33}  {'given detection':^33}",
                 f"{'predicate':<15}" + f"{'P':>7}{'R':>7}{'TP':>6}{'FP':>6}{'FN':>6}  " * 2]
        for r in self.rows():
            lines.append(f"{r['predicate']:<15}{f(r['e2e_precision']):>7}{f(r['e2e_recall']):>7}"
                         f"{tp_text(r, 'e2e'):>6}{r['e2e_fp']:>6}{r['e2e_fn']:>6}  {f(r['gd_precision']):>7}"
                         f"{f(r['gd_recall']):>7}{tp_text(r, 'gd'):>6}{r['gd_fp']:>6}{r['gd_fn']:>6}")
        if any(r["e2e_found"] != r["e2e_tp"] or r["gd_found"] != r["gd_tp"] for r in self.rows()):
            lines.append("TP a/b: a true predictions, b truth items found (recall = b / (b + FN))")
        ents = ", ".join(f"{k} {v['matched']}/{v['truth']} found ({v['predicted']} predicted)"
                         for k, v in self.entities.items())
        if ents:
            lines.append(f"entities: {ents}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def tp_text(row: Mapping[str, Any], reading: str) -> str:
    """A row's TP as text: ``"a/b"`` (true predictions / truth items found) where the two differ."""
    tp, found = row[f"{reading}_tp"], row[f"{reading}_found"]
    return str(tp) if tp == found else f"{tp}/{found}"


def _key(name: str, args: Sequence[str]) -> tuple[str, ...]:
    """Canonical form: next_to unordered, gap_between's two parts unordered."""
    if name == "next_to" and len(args) == 2:
        return (name, *sorted(args))
    if name == "gap_between" and len(args) == 3:
        return (name, args[0], *sorted(args[1:]))
    return (name, *args)


def _keys(preds: Iterable[Predicate], names: Sequence[str]) -> set[tuple[str, ...]]:
    return {_key(p.name, p.args) for p in preds if p.value and p.name in names}


def gap_outlines_px(gaps: Iterable[Gap], rig: Any, *, image_angle_deg: float = 0.0,
                    cloud_angle_deg: float | None = None) -> dict[str, np.ndarray]:
    """Each gap's opening outline projected into the rig's RGB image, as the pipeline does it.

    Args:
        gaps: gaps with ``opening`` (K, 3) in the rig's cloud frame (m).
        rig: the :class:`~reclaim.scene.Rig` of the observation.
        image_angle_deg: table angle of the image.
        cloud_angle_deg: table angle of the cloud (default the image's).

    Returns:
        gap id -> (K, 2) x, y pixels (gaps with fewer than 3 outline points, or off the camera, are
        left out).
    """
    from ..geometry import Projector

    out: dict[str, np.ndarray] = {}
    if rig is None or rig.rgb_camera not in rig.cameras:
        return out
    proj = Projector.from_rig(rig)
    ca = image_angle_deg if cloud_angle_deg is None else cloud_angle_deg
    for g in gaps:
        if len(g.opening) >= 3:
            px = proj.to_pixels(g.opening, rig.rgb_camera, angle_deg=image_angle_deg, frame=rig.cloud_frame,
                                frame_angle_deg=ca)
            if np.isfinite(px).all():
                out[g.id] = px
    return out


def truth_relations(config: Any = None) -> Any:
    """The relation thresholds the truth is derived with: ``config`` (default
    :class:`~reclaim.config.RelationsConfig`) with ``gap_between_share`` :data:`TRUTH_GAP_BETWEEN_SHARE`.
    """
    from ..config import RelationsConfig

    return (config if config is not None else RelationsConfig()).model_copy(
        update={"gap_between_share": TRUTH_GAP_BETWEEN_SHARE})


def truth_predicates(truth: Scene, *, outlines: Mapping[str, np.ndarray] | None = None,
                     config: Any = None, names: Sequence[str] = SCORED) -> list[Predicate]:
    """The truth's predicates: ``derive`` on the exact entities, with the renderer's ``screw_fastens``.

    Args:
        truth: the true scene; its own ``screw_fastens`` predicates (when it has any) are kept.
        outlines: gap id -> opening outline in pixels (see :func:`gap_outlines_px`).
        config: :class:`~reclaim.config.RelationsConfig` (defaults, with ``gap_between_share``
            :data:`TRUTH_GAP_BETWEEN_SHARE`, if None); its ``gap_group_px`` is not used (the truth's
            cavities are whole).
        names: the predicates wanted.
    """
    from ..relations import PredicateContext, derive_predicates

    # the truth's cavities are whole: no grouping of nearby openings into one cavity
    config = (config if config is not None else truth_relations()).model_copy(update={"gap_group_px": 0.0})
    built = [p for p in truth.predicates if p.name == "screw_fastens" and p.value]
    plain = truth.replace(predicates=(), affordances=())
    derived = derive_predicates(plain, config=config, context=PredicateContext(gap_outlines_px=dict(outlines or {})))
    keep_derived_fastens = not built and not any(p.name == "screw_fastens" for p in truth.predicates)
    out = [p for p in derived if p.name in names and (p.name != "screw_fastens" or keep_derived_fastens)]
    if "screw_fastens" in names:
        out = built + out
    return out


def evaluate_scene(pred: Scene, truth: Scene, *, truth_preds: Sequence[Predicate] | None = None,
                   outlines: Mapping[str, np.ndarray] | None = None, names: Sequence[str] = SCORED,
                   match: EntityMatch | None = None, config: Any = None, max_examples: int = 20,
                   rim_touch_px: float = 30.0, **match_kw: Any) -> PredicateEvaluation:
    """Score the predicates of one predicted scene against the truth.

    Args:
        pred: the predicted scene with its predicates (e.g. ``report.scene``).
        truth: the true scene (entities; its ``screw_fastens`` predicates are the truth for those).
        truth_preds: the truth's predicates (default :func:`truth_predicates` of ``truth``).
        outlines: truth gap outlines in pixels, for ``gap_between`` (see :func:`gap_outlines_px`).
        names: the predicates scored.
        match: the entity matching (default :func:`match_entities` with ``match_kw``).
        config: relation thresholds for the truth's predicates (default :func:`truth_relations`).
        max_examples: at most this many wrong/missed predicates per name kept in ``errors``.
        rim_touch_px: the rim reading of ``gap_between`` (:data:`RIM`): a part borders a true
            cavity where it runs along the cavity's rim band for at least this length (px of a
            ``reference_px`` image; 30 px, two band widths, is about 4 mm, a lever blade's width,
            on a 3.5" drive filling a 1382-px image).
        **match_kw: passed to :func:`match_entities`.

    With ``gap_between`` scored, a third row :data:`RIM` reads
    ``gap_between`` as a statement about the world: a predicted ``gap_between(g, a, b)`` is true
    when ``g`` matched a true cavity and both ``a`` and ``b`` border that cavity (``rim_touch_px``
    along its rim, :func:`reclaim.relations.gap_rim_contacts` on the true masks); a true cavity
    that the truth names (two parts with ``gap_between_share`` of its band) is found when at least
    one true statement is made about it (``tp_truth``). The strict row asks for the truth's one
    pair, the two largest neighbours of the whole cavity: a moat found in pieces, each named by
    the parts at its own place (bay and magnet at the magnet's end), is wrong there although the
    piece does lie between those parts.
    """
    names = tuple(names)
    m = match or match_entities(pred, truth, **match_kw)
    mapping = m.mapping()
    detected = m.detected()
    if truth_preds is None:
        truth_preds = truth_predicates(truth, outlines=outlines, config=config, names=names)
    t_keys = _keys(truth_preds, names)
    p_keys: set[tuple[str, ...]] = set()
    p_matched: set[tuple[str, ...]] = set()
    for p in pred.predicates:
        if not p.value or p.name not in names:
            continue
        args = [mapping.get(a) for a in p.args]
        ok = all(a is not None for a in args)
        key = _key(p.name, [a if a is not None else f"?{p.args[i]}" for i, a in enumerate(args)])
        p_keys.add(key)
        if ok:
            p_matched.add(key)
    t_given = {k for k in t_keys if all(a in detected for a in k[1:])}
    ev = PredicateEvaluation(n_scenes=1, entities={k: dict(v) for k, v in m.counts.items()})
    examples: dict[str, Any] = {"scene": truth.metadata.get("seed", truth.metadata.get("stage", ""))}
    for name in names:
        tk = {k for k in t_keys if k[0] == name}
        pk = {k for k in p_keys if k[0] == name}
        tg = {k for k in t_given if k[0] == name}
        pg = {k for k in p_matched if k[0] == name}
        ev.end_to_end[name] = PredicateCounts(len(tk & pk), len(pk - tk), len(tk - pk))
        ev.given_detection[name] = PredicateCounts(len(tg & pg), len(pg - tg), len(tg - pg))
        if max_examples:
            examples[name] = {"fp": sorted(str(k[1:]) for k in pg - tg)[:max_examples],
                              "fn": sorted(str(k[1:]) for k in tg - pg)[:max_examples],
                              "fp_unmatched": sorted(str(k[1:]) for k in (pk - tk) - pg)[:max_examples],
                              "fn_undetected": sorted(str(k[1:]) for k in (tk - pk) - tg)[:max_examples]}
    if "gap_between" in names:
        _rim_reading(ev, examples if max_examples else None, truth, outlines or {}, config, rim_touch_px,
                     {k for k in t_keys if k[0] == "gap_between"}, {k for k in p_keys if k[0] == "gap_between"},
                     {k for k in p_matched if k[0] == "gap_between"}, set(m.gaps.values()), max_examples)
    if max_examples:
        ev.errors.append(examples)
    return ev


def _rim_reading(ev: PredicateEvaluation, examples: dict[str, Any] | None, truth: Scene,
                 outlines: Mapping[str, np.ndarray], config: Any, touch_px: float, t_keys: set, p_keys: set,
                 p_matched: set, found_gaps: set[str], max_examples: int) -> None:
    """``gap_between`` read as a statement about the world (:data:`RIM`; see :func:`evaluate_scene`)."""
    from ..config import RelationsConfig
    from ..relations import gap_rim_contacts

    contacts = (gap_rim_contacts(truth, dict(outlines), config=config if config is not None else RelationsConfig())
                if outlines else {})
    borders = {g: {p for p, length in c.items() if length >= touch_px} for g, c in contacts.items()}

    def true(k: tuple[str, ...]) -> bool:
        return k[2] != k[3] and {k[2], k[3]} <= borders.get(k[1], set())

    cavities = {k[1] for k in t_keys}
    good = {k for k in p_keys if true(k)}  # p_matched is a subset of p_keys
    for reading, preds, units in ((ev.end_to_end, p_keys, cavities),
                                  (ev.given_detection, p_matched, cavities & found_gaps)):
        named = {k[1] for k in good & preds}
        reading[RIM] = PredicateCounts(tp=len(good & preds), fp=len(preds - good), fn=len(units - named),
                                       tp_truth=len(units & named))
    if examples is not None:
        examples[RIM] = {"fp": sorted(str(k[1:]) for k in p_keys - good)[:max_examples],
                         "fn": sorted(cavities - {k[1] for k in good})[:max_examples]}


def evaluate_synthetic(n: int, seed0: int = 900_000, *, stage: str | None = "lid_off",
                       size: tuple[int, int] = (1382, 986), estimator: Any = None, names: Sequence[str] = SCORED,
                       progress: bool = False) -> PredicateEvaluation:
    """Render ``n`` fresh drives, analyse each with the estimator and score its predicates.

    Scene ``i`` is rendered from ``default_rng([seed0, i])`` (the shipped models were trained on
    other seeds); the truth's gap outlines are projected through the observation's rig as the
    pipeline projects the detected ones. The truth is derived with the estimator's relation
    thresholds but the truth's own ``gap_between_share`` (:func:`truth_relations`).

    Args:
        n: number of scenes.
        seed0: base seed.
        stage: disassembly stage (see :data:`reclaim.synth.render.STAGES`; None: random per scene).
        size: image (width, height) in pixels.
        estimator: a :class:`~reclaim.pipeline.StateEstimator` (default: the shipped models).
        names: the predicates scored.
        progress: show a progress bar.
    """
    from ..synth import render_scene

    if estimator is None:
        from ..config import EstimatorConfig
        from ..pipeline import StateEstimator

        cfg = EstimatorConfig()
        cfg = cfg.model_copy(update={"bookkeeping": cfg.bookkeeping.model_copy(update={"enabled": False})})
        estimator = StateEstimator(cfg)
    total = PredicateEvaluation(meta={"seed0": seed0, "stage": stage, "size": list(size)})
    items: Iterable[int] = range(n)
    if progress:
        from tqdm import tqdm

        items = tqdm(items, desc="evaluate predicates", dynamic_ncols=True)
    for i in items:
        obs, truth = render_scene(np.random.default_rng([seed0, i]), "hdd", size=size, stage=stage)
        truth = truth.replace(metadata={**truth.metadata, "seed": [seed0, i]})
        report = estimator.analyze(obs)
        outlines = gap_outlines_px(truth.gaps, obs.rig, image_angle_deg=obs.table_angle_deg or 0.0)
        total.add(evaluate_scene(report.scene, truth, outlines=outlines, names=names,
                                 config=truth_relations(estimator.config.relations)))
    return total
