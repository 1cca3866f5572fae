"""Bookkeeping: what changed since the last look (the thesis' section 5.9).

Each report is compared with the previous one of the same session when it was taken within
``window_s`` seconds; otherwise it starts a new *primary frame*. Entities are matched between the
two looks per list (components by label and mask IoU or centre distance, screws, wires and gaps by
centre distance; Hungarian assignment), matched entities keep their previous id (ids are stable
across frames), and the report gets its ``changes``:

* ``added`` / ``removed``: an entity without a partner in the other look;
* ``moved``: a matched entity whose centre moved more than ``move_margin_m`` (world frame, when
  both looks have world coordinates) or ``move_margin_px`` (image);
* ``unchanged``: nothing was added, removed or moved;
* ``action_failed``: the action given with the look (e.g. ``unscrew(screw_3)``) left its target in
  place and unmoved.

The session history is kept in a JSON file (written atomically) so that a restart loses nothing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import BookkeepingConfig
from .errors import InputError
from .scene import Affordance, Change, Entities, Entity, Scene, SceneReport

__all__ = ["Bookkeeper", "compare_scenes", "SessionFrame"]

_LISTS = ("components", "screws", "wires", "gaps")


def _center_px(e: Entity) -> np.ndarray | None:
    for name in ("center_xy",):
        v = getattr(e, name, None)
        if v is not None:
            return np.asarray(v, float)
    if getattr(e, "polylines", None):
        pts = np.concatenate([p for p in e.polylines if len(p)] or [np.zeros((0, 2))])
        if len(pts):
            return pts.mean(axis=0)
    if getattr(e, "mask", None) is not None and e.mask.any():
        ys, xs = np.nonzero(e.mask)
        return np.array([xs.mean(), ys.mean()])
    return None


def _center_world(e: Entity) -> np.ndarray | None:
    v = getattr(e, "world_xyz", None)
    if v is not None and np.isfinite(v).all():
        return np.asarray(v, float)
    v = getattr(e, "center_xyz", None)  # gaps: cloud frame
    return None if v is None else np.asarray(v, float)


def _iou(a: np.ndarray | None, b: np.ndarray | None) -> float:
    if a is None or b is None or a.shape != b.shape:
        return 0.0
    inter = np.logical_and(a, b).sum()
    union = np.logical_or(a, b).sum()
    return float(inter / union) if union else 0.0


def _match(prev: Entities, cur: Entities, cfg: BookkeepingConfig) -> list[tuple[int, int, dict[str, float]]]:
    """Pairs (i_prev, i_cur, measurements) of the same entity in two looks."""
    from scipy.optimize import linear_sum_assignment

    if not len(prev) or not len(cur):
        return []
    n, m = len(prev), len(cur)
    big = 1e9
    cost = np.full((n, m), big)
    info: dict[tuple[int, int], dict[str, float]] = {}
    for i, a in enumerate(prev):
        ca, wa = _center_px(a), _center_world(a)
        for j, b in enumerate(cur):
            if a.kind == "component" and a.label != b.label:
                continue
            cb, wb = _center_px(b), _center_world(b)
            d_px = float(np.linalg.norm(ca - cb)) if ca is not None and cb is not None else np.inf
            d_m = float(np.linalg.norm(wa - wb)) if wa is not None and wb is not None else None
            iou = _iou(getattr(a, "mask", None), getattr(b, "mask", None)) if a.kind == "component" else 0.0
            near_m = d_m is not None and d_m <= cfg.max_match_m
            if iou < cfg.match_iou and not (d_px <= cfg.max_match_px or near_m):
                continue
            dist = d_px / max(cfg.max_match_px, 1e-9) if np.isfinite(d_px) else d_m / max(cfg.max_match_m, 1e-9)
            cost[i, j] = (1.0 - iou) + dist
            info[(i, j)] = {"distance_px": d_px, "iou": iou, **({"distance_m": d_m} if d_m is not None else {})}
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j), info[(i, j)]) for i, j in zip(rows, cols, strict=True) if cost[i, j] < big]


def _fresh_id(label: str, kind: str, used: set[str], counters: dict[str, int]) -> str:
    base = (label or kind).replace(" ", "_")
    k = counters.get(base, 0)
    while f"{base}_{k}" in used:
        k += 1
    counters[base] = k + 1
    used.add(f"{base}_{k}")
    return f"{base}_{k}"


def compare_scenes(prev: Scene | None, cur: Scene, *, config: BookkeepingConfig | None = None,
                   action: Affordance | None = None, used_ids: set[str] | None = None,
                   counters: dict[str, int] | None = None) -> Scene:
    """``cur`` with stable ids (taken over from ``prev``) and its ``changes`` filled in.

    Args:
        prev: the previous look of this session (None: a new primary frame, no changes).
        cur: the new look.
        config: margins and matching thresholds.
        action: the action executed between the two looks, if any.
        used_ids: ids given out so far in the session (updated in place).
        counters: per-label id counters (updated in place).
    """
    cfg = config or BookkeepingConfig()
    used = used_ids if used_ids is not None else set()
    counters = counters if counters is not None else {}
    if prev is not None:
        used |= {e.id for e in prev.entities()}
    changes: list[Change] = []
    idmap: dict[str, str] = {}
    new_lists: dict[str, Entities] = {}
    moved_ids: set[str] = set()
    for name in _LISTS:
        cur_list = getattr(cur, name)
        prev_list = getattr(prev, name) if prev is not None else Entities()
        pairs = _match(prev_list, cur_list, cfg)
        partner = {j: (i, meas) for i, j, meas in pairs}
        out = []
        for j, e in enumerate(cur_list):
            if j in partner:
                i, meas = partner[j]
                pe = prev_list[i]
                new_id = pe.id
                moved = (meas["distance_m"] > cfg.move_margin_m) if "distance_m" in meas \
                    else (meas["distance_px"] > cfg.move_margin_px)
                if moved:
                    moved_ids.add(new_id)
                    changes.append(Change(id="", change="moved", entity=new_id, previous=pe.id, label=e.label,
                                          details={k: round(v, 6) for k, v in meas.items()}))
            else:
                keep_own = prev is None and e.id and e.id not in idmap.values()
                new_id = e.id if keep_own else _fresh_id(e.label, e.kind, used, counters)
                used.add(new_id)
                if prev is not None:
                    changes.append(Change(id="", change="added", entity=new_id, label=e.label))
            if e.id:
                idmap[e.id] = new_id
            out.append(e.replace(id=new_id))
        if prev is not None:
            matched_prev = {i for i, _, _ in pairs}
            for i, pe in enumerate(prev_list):
                if i not in matched_prev:
                    changes.append(Change(id="", change="removed", previous=pe.id, entity=pe.id, label=pe.label))
        new_lists[name] = Entities(out)
    if prev is not None and not changes:
        changes.append(Change(id="", change="unchanged"))
    if prev is not None and action is not None and action.target:
        target = action.target
        still = any(e.id == target for n in _LISTS for e in new_lists[n])
        if still and target not in moved_ids:
            changes.append(Change(id="", change="action_failed", entity=target, label=action.name,
                                  details={"action": str(action)}))
    changes = [c.replace(id=f"change_{k}") for k, c in enumerate(changes)]
    preds = [p.replace(args=tuple(idmap.get(a, a) for a in p.args)) for p in cur.predicates]
    affs = [a.replace(target=idmap.get(a.target, a.target)) for a in cur.affordances]
    return cur.replace(**new_lists, predicates=preds, affordances=affs, changes=changes)


@dataclass
class SessionFrame:
    """One look of a session as the history keeps it."""

    timestamp: float
    primary: bool
    changes: list[dict[str, Any]] = field(default_factory=list)
    action: str | None = None


class Bookkeeper:
    """Keeps book over a session of looks, persisted to ``path`` (JSON) when given.

    Example::

        book = Bookkeeper(path="runs/cell1/session.json")
        report = book.register(report, timestamp=t)             # first look: primary frame
        report = book.register(next_report, action=unscrew_3)   # changes filled in
    """

    def __init__(self, config: BookkeepingConfig | None = None, *, path: str | Path | None = None,
                 session: str = "default") -> None:
        self.config = config or BookkeepingConfig()
        self.path = None if path is None else Path(path)
        self.session = session
        self.frames: list[SessionFrame] = []
        self.last: SceneReport | None = None
        self.last_time: float | None = None
        self.used_ids: set[str] = set()
        self.counters: dict[str, int] = {}
        if self.path is not None and self.path.exists():
            self._load()

    def register(self, report: SceneReport, *, timestamp: float | None = None,
                 action: Affordance | None = None) -> SceneReport:
        """Compare ``report`` with the previous look, return it with stable ids and changes."""
        t = float(timestamp if timestamp is not None else (report.observation.get("timestamp") or report.created))
        prev = self.last.scene if self.last is not None else None
        primary = prev is None or self.last_time is None or (t - self.last_time) > self.config.window_s \
            or t < self.last_time
        scene = compare_scenes(None if primary else prev, report.scene, config=self.config,
                               action=None if primary else action, used_ids=self.used_ids, counters=self.counters)
        meta = dict(scene.metadata)
        meta.update({"session": self.session, "frame": len(self.frames), "primary_frame": primary})
        scene = scene.replace(metadata=meta)
        out = SceneReport(scene=scene, config=report.config, timings=report.timings, models=report.models,
                          observation=report.observation, warnings=report.warnings, version=report.version,
                          created=report.created)
        self.frames.append(SessionFrame(timestamp=t, primary=primary, changes=[c.to_dict() for c in scene.changes],
                                        action=None if action is None else str(action)))
        self.last, self.last_time = out, t
        if self.path is not None:
            self._save()
        return out

    # -- persistence ----------------------------------------------------------------------
    def _save(self) -> None:
        from .io._atomic import atomic_write

        data = {
            "schema": "reclaim.session/1",
            "session": self.session,
            "frames": [f.__dict__ for f in self.frames],
            "used_ids": sorted(self.used_ids),
            "counters": self.counters,
            "last_time": self.last_time,
            "last": None if self.last is None else self.last.to_dict(),
        }
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path, json.dumps(data, allow_nan=False))

    def _load(self) -> None:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"session history is not readable JSON ({exc})", path=self.path) from exc
        if not isinstance(data, dict) or data.get("schema") != "reclaim.session/1":
            raise InputError('expected a session history with "schema": "reclaim.session/1"', path=self.path)
        try:
            self.session = str(data.get("session", self.session))
            self.frames = [SessionFrame(**f) for f in data.get("frames", [])]
            self.used_ids = set(data.get("used_ids", []))
            self.counters = {str(k): int(v) for k, v in data.get("counters", {}).items()}
            self.last_time = data.get("last_time")
            self.last = None if data.get("last") is None else SceneReport.from_dict(data["last"], where=str(self.path))
        except (TypeError, ValueError) as exc:
            raise InputError(f"session history is malformed ({exc})", path=self.path) from exc
