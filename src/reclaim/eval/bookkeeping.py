"""The bookkeeping against a rendered disassembly sequence (thesis 5.9).

:func:`evaluate_sequence` analyses each look of a :func:`~reclaim.synth.sequence.render_sequence`
in one session (ids stable across looks), maps what was detected to the truth of each look, and
checks every truth event of every step against the changes the bookkeeping registered:

* a part or screw **removed** (it was detected in the previous look): a ``removed`` change for it;
* a part **moved** (detected in both looks): a ``moved`` change for it;
* a part **added** (revealed, e.g. by taking the lid off; detected in the new look): ``added``;
* an **unchanged** scene: an ``unchanged`` change and nothing else;
* an **action that did nothing** (its target still there, unmoved): ``action_failed``.

A registered removed/added/moved change that matches no truth event is a *false event* (a
detection that flickers between looks, a part taken for moved). Events whose entity was not
detected cannot be registered; they are counted apart (``unobservable``), since they measure
the detectors, not the bookkeeping.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scene import Affordance, Scene, SceneReport

__all__ = ["StepResult", "SequenceEvaluation", "evaluate_sequence", "truth_analyzer"]

_EVENTS = ("removed", "moved", "added", "unchanged", "action_failed")
#: change labels that are not parts or screws (the sequences' truth events are about parts and screws)
_NOT_PARTS = ("gap", "wire")


@dataclass
class StepResult:
    """One look of the sequence.

    Attributes:
        step: the step's name.
        truth: truth events ``{kind: [truth ids]}``.
        registered: the changes the bookkeeping registered, as ``(kind, entity id, label)``.
        hits, misses: truth events registered / not registered, per kind (observable ones only).
        unobservable: truth events whose entity was not detected, per kind.
        false: registered changes that match no truth event, as ``(kind, entity id, label)``.
        parts_unchanged: no part or screw was registered added, removed or moved (gaps and
            wires aside).
    """

    step: str
    truth: dict[str, list[str]]
    registered: list[tuple[str, str, str]]
    hits: dict[str, int] = field(default_factory=dict)
    misses: dict[str, list[str]] = field(default_factory=dict)
    unobservable: dict[str, int] = field(default_factory=dict)
    false: list[tuple[str, str, str]] = field(default_factory=list)
    parts_unchanged: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"step": self.step, "truth": self.truth, "registered": [list(r) for r in self.registered],
                "hits": self.hits, "misses": self.misses, "unobservable": self.unobservable,
                "false": [list(f) for f in self.false], "parts_unchanged": self.parts_unchanged}


@dataclass
class SequenceEvaluation:
    """Every step of one or more sequences, with totals."""

    steps: list[StepResult] = field(default_factory=list)

    def totals(self) -> dict[str, dict[str, float]]:
        """Per event kind: truth events, observable, registered, recall, and false events."""
        out: dict[str, dict[str, float]] = {}
        for kind in _EVENTS:
            n_truth = sum(len(s.truth.get(kind, [])) for s in self.steps)
            hit = sum(s.hits.get(kind, 0) for s in self.steps)
            miss = sum(len(s.misses.get(kind, [])) for s in self.steps)
            unobs = sum(s.unobservable.get(kind, 0) for s in self.steps)
            false = sum(1 for s in self.steps for f in s.false if f[0] == kind)
            false_parts = sum(1 for s in self.steps for f in s.false if f[0] == kind and f[2] not in _NOT_PARTS)
            obs = hit + miss
            out[kind] = {"truth": n_truth, "observable": obs, "registered": hit, "unobservable": unobs,
                         "recall": hit / obs if obs else float("nan"), "false": false,
                         "false_parts_screws": false_parts}
        still = [s for s in self.steps if s.truth.get("unchanged")]
        out["unchanged_parts_screws"] = {
            "truth": len(still), "registered": sum(1 for s in still if s.parts_unchanged),
            "recall": (sum(1 for s in still if s.parts_unchanged) / len(still)) if still else float("nan")}
        return out

    @property
    def all_registered(self) -> bool:
        """Every observable event registered and no false event."""
        return all(not s.misses.get(k) for s in self.steps for k in _EVENTS) and not any(s.false for s in self.steps)

    def to_dict(self) -> dict[str, Any]:
        return {"steps": [s.to_dict() for s in self.steps], "totals": self.totals(),
                "all_registered": self.all_registered}


def truth_analyzer(seed: int = 0) -> Callable[[Any, Affordance | None], SceneReport]:
    """An "analysis" that returns each look's truth (parts, screws and what fastens what; own ids,
    shuffled): the bookkeeping measured on exact detections. Keeps book in its own session.
    """
    from ..bookkeeping import Bookkeeper

    book = Bookkeeper()
    rng = np.random.default_rng(seed)

    def analyze(frame: Any, action: Affordance | None) -> SceneReport:
        t = frame.truth
        own = {c.id: f"c{k}" for k, c in enumerate(t.components)}
        own |= {x.id: f"s{k}" for k, x in enumerate(x for x in t.screws if x.label == "screw")}
        comps = [c.replace(id=own[c.id]) for c in t.components]
        screws = [x.replace(id=own[x.id]) for x in t.screws if x.label == "screw"]
        # what fastens what, as the relations block says it (under the look's own ids)
        fastens = [p.replace(args=tuple(own[a] for a in p.args)) for p in t.predicates
                   if p.name == "screw_fastens" and all(a in own for a in p.args)]
        scene = t.replace(components=[comps[i] for i in rng.permutation(len(comps))],
                          screws=[screws[i] for i in rng.permutation(len(screws))], gaps=[], wires=[],
                          predicates=fastens)
        return book.register(SceneReport(scene=scene), timestamp=frame.observation.timestamp, action=action)

    return analyze


def _action(frame: Any, prev_map_t2p: dict[str, str], prev_truth: Scene | None,
            events: dict[str, list[str]]) -> tuple[Affordance | None, str | None]:
    """The step's action with its target as the session knows it; and the target's truth id."""
    if frame.step.action is None or prev_truth is None:
        return None, None
    name, label = frame.step.action
    cands = [c.id for c in prev_truth.components if c.label == label]
    if label == "screw":
        cands = [s for s in events.get("removed", []) if s.startswith("screw")] or \
            [s.id for s in prev_truth.screws if s.label == "screw"]
    for tid in cands:
        if tid in prev_map_t2p:
            return Affordance(id="", name=name, target=prev_map_t2p[tid]), tid
    return None, None


def evaluate_sequence(frames: Sequence[Any], analyze: Callable[[Any, Affordance | None], SceneReport] | None = None,
                      *, estimator: Any = None, result: SequenceEvaluation | None = None) -> SequenceEvaluation:
    """Analyse every look of a rendered sequence in one session and score the bookkeeping.

    Args:
        frames: the looks (:func:`reclaim.synth.sequence.render_sequence`).
        analyze: ``analyze(frame, action) -> SceneReport`` with the bookkeeping applied (stable
            ids, changes); default: ``estimator.analyze`` on the frame's observation.
        estimator: a :class:`~reclaim.pipeline.StateEstimator` (a fresh session is started).
        result: add the steps to this evaluation (several sequences).

    Returns:
        The per-step results; ``totals()`` gives recall per event kind and the false events.
    """
    from ..synth.sequence import truth_events
    from .predicates import match_entities

    if analyze is None:
        if estimator is None:
            from ..pipeline import StateEstimator

            estimator = StateEstimator()
        from ..bookkeeping import Bookkeeper

        estimator.book = Bookkeeper(estimator.config.bookkeeping)

        def analyze(frame: Any, action: Affordance | None) -> SceneReport:
            return estimator.analyze(frame.observation, action=action, timestamp=frame.observation.timestamp)

    ev = result if result is not None else SequenceEvaluation()
    prev = None
    prev_p2t: dict[str, str] = {}
    for frame in frames:
        events = truth_events(prev.truth, frame.truth, prev_step=prev.step, step=frame.step) if prev else {}
        t2p_prev = {t: p for p, t in prev_p2t.items()}
        action, target_truth = _action(frame, t2p_prev, prev.truth if prev else None, events)
        report = analyze(frame, action)
        m = match_entities(report.scene.replace(gaps=[]), frame.truth.replace(gaps=[]))
        p2t = {**m.components, **m.screws}  # predicted id -> truth id (the events are about these)
        if prev is not None:
            if action is not None and target_truth is not None:
                gone = target_truth in events.get("removed", []) or target_truth in events.get("moved", [])
                events["action_failed"] = [] if gone else [target_truth]
            ev.steps.append(_score(frame.step.name, events, report.scene, prev_p2t, p2t))
        prev, prev_p2t = frame, p2t
    return ev


def _score(name: str, events: dict[str, list[str]], scene: Scene, prev_p2t: dict[str, str],
           p2t: dict[str, str]) -> StepResult:
    reg = [(c.change, c.entity or "", c.label or "") for c in scene.changes]
    res = StepResult(step=name, truth={k: list(v) for k, v in events.items() if v}, registered=reg)
    prev_t2p = {t: p for p, t in prev_p2t.items()}
    cur_t2p = {t: p for p, t in p2t.items()}
    claimed: set[int] = set()

    def find(kind: str, entity: str | None) -> bool:
        for k, r in enumerate(reg):
            if k not in claimed and r[0] == kind and (entity is None or r[1] == entity):
                claimed.add(k)
                return True
        return False

    for kind in _EVENTS:
        for tid in events.get(kind, []):
            if kind == "unchanged":
                ent = None
            elif kind == "added":
                ent = cur_t2p.get(tid)
            elif kind == "action_failed":
                ent = prev_t2p.get(tid)
            else:  # removed, moved: known by its id of the previous look
                ent = prev_t2p.get(tid)
                if kind == "moved" and tid not in cur_t2p:
                    ent = None  # not detected after the move: the bookkeeping cannot tell
            if kind != "unchanged" and ent is None:
                res.unobservable[kind] = res.unobservable.get(kind, 0) + 1
                continue
            if find(kind, ent):
                res.hits[kind] = res.hits.get(kind, 0) + 1
            else:
                res.misses.setdefault(kind, []).append(tid)
    for k, r in enumerate(reg):
        if k not in claimed and r[0] in ("removed", "added", "moved", "unchanged", "action_failed"):
            res.false.append(r)
    res.parts_unchanged = not any(r[0] in ("added", "removed", "moved") and r[2] not in _NOT_PARTS for r in reg)
    return res
