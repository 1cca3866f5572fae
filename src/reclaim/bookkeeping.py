"""Bookkeeping: what changed since the last look (the thesis' section 5.9).

Each report is compared with the previous one of the same session when it was taken within
``window_s`` seconds; otherwise it starts a new *primary frame*. Entities are matched between the
two looks per list (components by label and mask IoU or centre distance, gaps by the overlap of
their openings, wires by the overlap of their masks, or either by centre distance, screws by
centre distance; Hungarian assignment), matched entities keep their previous id (ids are stable
across frames), and the report gets its ``changes``:

* ``added`` / ``removed``: an entity without a partner in the other look (gaps under
  ``gap_change_min_cm3`` excepted: a cavity near the detector's volume cut-off comes and goes
  between two looks at an unchanged device; with ``screw_needs_reveal``, a new screw is added only
  where a part of the previous look that covered it was removed or moved: screws do not appear
  on their own, so one found in view of the previous look was missed there);
* ``moved``: a matched entity whose centre moved more than ``move_margin_m`` (world frame, when
  both looks have world coordinates) or ``move_margin_px`` (image);
* ``unseen``: with ``screw_needs_cause`` and an action given, a screw of the previous look not
  found again where nothing could have removed it (the action was no unscrew, the part under its
  head stayed, no part came over it): the detector missed it. It is no change;
* ``unchanged``: nothing was added, removed or moved (``unseen`` screws aside);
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

from .config import BookkeepingConfig, reference_scale
from .errors import InputError
from .scene import Affordance, Change, Entities, Entity, Scene, SceneReport

__all__ = ["Bookkeeper", "compare_scenes", "mask_shift_px", "stayed", "SessionFrame"]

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


def _iou(a: np.ndarray | None, b: np.ndarray | None) -> tuple[float, float]:
    """(IoU, overlap coefficient |a & b| / min(|a|, |b|)) of two masks."""
    if a is None or b is None or a.shape != b.shape:
        return 0.0, 0.0
    inter = np.logical_and(a, b).sum()
    union = np.logical_or(a, b).sum()
    small = min(a.sum(), b.sum())
    return (float(inter / union) if union else 0.0), (float(inter / small) if small else 0.0)


def _opening_overlap(a: Entity, b: Entity, cell: float = 0.001) -> float:
    """Overlap coefficient of two gaps' openings in the cloud's x-y plane (0 when unknown).

    A cavity's outline, and so its centre, changes between looks (two pieces of it found as one,
    its rim cut differently); whether it is the same cavity is whether the openings overlap.
    """
    import cv2

    oa, ob = getattr(a, "opening", None), getattr(b, "opening", None)
    if oa is None or ob is None or len(oa) < 3 or len(ob) < 3:
        return 0.0
    pa, pb = np.asarray(oa, float)[:, :2], np.asarray(ob, float)[:, :2]
    lo = np.minimum(pa.min(axis=0), pb.min(axis=0))
    hi = np.maximum(pa.max(axis=0), pb.max(axis=0))
    if np.any((hi - lo) / cell > 4000):  # far apart: they cannot overlap usefully
        return 0.0
    shape = (int((hi[1] - lo[1]) / cell) + 2, int((hi[0] - lo[0]) / cell) + 2)
    masks = []
    for poly in (pa, pb):
        m = np.zeros(shape, np.uint8)
        cv2.fillPoly(m, [np.round((poly - lo) / cell).astype(np.int32)], 1)
        masks.append(m.astype(bool))
    return _iou(masks[0], masks[1])[1]


def _over_any(e: Entity, others: Entities, cfg: BookkeepingConfig) -> bool:
    """Whether a gap's opening lies over one of ``others``' openings (a piece of a cavity that the
    other look found whole, or the whole of one it found in pieces).
    """
    return any(_opening_overlap(e, o) >= cfg.same_overlap for o in others)


def _match(prev: Entities, cur: Entities, cfg: BookkeepingConfig,
           prior_px: dict[int, np.ndarray] | None = None) -> list[tuple[int, int, dict[str, float]]]:
    """Pairs (i_prev, i_cur, measurements) of the same entity in two looks.

    Screws are matched tightly (within ``screw_match_radii`` head radii: a screw does not slide;
    one further away is another screw), after shifting each by how the part it fastens moved
    (``prior_px``: prev index -> expected image shift).
    """
    from scipy.optimize import linear_sum_assignment

    if not len(prev) or not len(cur):
        return []
    n, m = len(prev), len(cur)
    big = 1e9
    cost = np.full((n, m), big)
    info: dict[tuple[int, int], dict[str, float]] = {}
    for i, a in enumerate(prev):
        ca, wa = _center_px(a), _center_world(a)
        shift = (prior_px or {}).get(i)
        if ca is not None and shift is not None:
            ca = ca + shift
        for j, b in enumerate(cur):
            if a.kind == "component" and a.label != b.label:
                continue
            cb, wb = _center_px(b), _center_world(b)
            d_px = float(np.linalg.norm(ca - cb)) if ca is not None and cb is not None else np.inf
            d_m = float(np.linalg.norm(wa - wb)) if wa is not None and wb is not None else None
            if a.kind == "screw" and np.isfinite(d_px):
                r = max(float(getattr(a, "radius_px", 0.0) or 0.0), float(getattr(b, "radius_px", 0.0) or 0.0))
                if d_px > max(cfg.screw_match_radii * r, 4.0):
                    continue
                cost[i, j] = d_px / max(cfg.screw_match_radii * r, 4.0)
                info[(i, j)] = {"distance_px": d_px}
                if shift is not None:
                    info[(i, j)]["host_shift_px"] = float(np.linalg.norm(shift))
                if d_m is not None:  # in the table plane (a screw's depth reading is noisy)
                    info[(i, j)]["distance_m"] = float(np.linalg.norm(np.subtract(wa, wb)[:2]))
                continue
            # parts: mask IoU and overlap; wires: mask overlap; gaps: overlap of the openings
            if a.kind == "gap":
                iou, ov = 0.0, _opening_overlap(a, b)
            else:
                iou, ov = _iou(getattr(a, "mask", None), getattr(b, "mask", None))
                if a.kind != "component":
                    iou = 0.0
            near_m = d_m is not None and d_m <= cfg.max_match_m
            # a part half covered in one look (the bay under its lid) lies inside its other view
            if a.kind in ("gap", "wire") and ov >= cfg.same_overlap:
                pass  # the same cavity or wire, however its outline (and so its centre) changed
            elif iou < cfg.match_iou and ov < 0.9 and not (d_px <= cfg.max_match_px or near_m):
                continue
            dist = d_px / max(cfg.max_match_px, 1e-9) if np.isfinite(d_px) else d_m / max(cfg.max_match_m, 1e-9)
            cost[i, j] = (1.0 - max(iou, ov)) + min(dist, 2.0)
            info[(i, j)] = {"distance_px": d_px, "iou": iou, **({"distance_m": d_m} if d_m is not None else {}),
                            **({"overlap": ov} if a.kind in ("gap", "wire") else {})}
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j), info[(i, j)]) for i, j in zip(rows, cols, strict=True) if cost[i, j] < big]


def _overlap(a: np.ndarray, b: np.ndarray, dx: int = 0, dy: int = 0) -> float:
    """|shift(a) & b| / min(|a|, |b|): 1 when the smaller mask lies wholly inside the other."""
    H, W = a.shape
    sa = np.zeros_like(a)
    ys, yd = (slice(0, H - dy), slice(dy, H)) if dy >= 0 else (slice(-dy, H), slice(0, H + dy))
    xs, xd = (slice(0, W - dx), slice(dx, W)) if dx >= 0 else (slice(-dx, W), slice(0, W + dx))
    sa[yd, xd] = a[ys, xs]
    n = min(int(a.sum()), int(b.sum()))
    return float((sa & b).sum()) / n if n else 0.0


def mask_shift_px(a: np.ndarray, b: np.ndarray, *, work_px: int = 256, gain: float = 0.02) -> np.ndarray:
    """The image translation (dx, dy) that carries part mask ``a`` (previous look) onto ``b``.

    Visible masks change when other parts cover or uncover some of a part (the lid taken off the
    bay, the clamp off the hub), which moves their centroids though the part stays. So a shift is
    only accepted when it lays the two masks over each other better than no shift does (the
    overlap ``|a & b| / min(|a|, |b|)`` gains at least ``gain``); the candidates are the phase
    correlation of the masks and the centroid shift. A part whose smaller view lies wholly inside
    the other where it was has not moved.
    """
    import cv2

    ys, xs = np.nonzero(a | b)
    if len(xs) == 0 or not a.any() or not b.any():
        return np.zeros(2)
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    pad = max(8, (max(x1 - x0, y1 - y0)) // 4)
    H, W = a.shape
    x0, y0, x1, y1 = max(0, x0 - pad), max(0, y0 - pad), min(W, x1 + pad), min(H, y1 + pad)
    f = min(1.0, work_px / max(x1 - x0, y1 - y0))
    size = (max(8, int(round((x1 - x0) * f))), max(8, int(round((y1 - y0) * f))))
    pa = cv2.resize(a[y0:y1, x0:x1].astype(np.float32), size, interpolation=cv2.INTER_AREA)
    pb = cv2.resize(b[y0:y1, x0:x1].astype(np.float32), size, interpolation=cv2.INTER_AREA)
    (dx, dy), _ = cv2.phaseCorrelate(pa, pb, cv2.createHanningWindow(size, cv2.CV_32F))
    ca = np.argwhere(pa > 0.5).mean(axis=0) if (pa > 0.5).any() else None
    cb = np.argwhere(pb > 0.5).mean(axis=0) if (pb > 0.5).any() else None
    ma, mb = pa > 0.5, pb > 0.5
    best, best_shift = _overlap(ma, mb), np.zeros(2)
    cands = [np.array([dx, dy])]
    if ca is not None and cb is not None:
        cands.append((cb - ca)[::-1])
    for c in cands:
        ix, iy = int(round(c[0])), int(round(c[1]))
        if abs(ix) >= size[0] or abs(iy) >= size[1]:
            continue
        ov = _overlap(ma, mb, ix, iy)
        if ov > best + gain:
            best, best_shift = ov, c
    return np.asarray(best_shift, float) / f


def stayed(a: np.ndarray, b: np.ndarray, over_a: list[np.ndarray], over_b: list[np.ndarray]) -> float:
    """How well two views of a part agree with it not having moved, given what covered it.

    ``a``/``b``: its visible masks in the previous and the new look; ``over_a``/``over_b``: the
    masks of the parts lying above it in each look. Each pixel it shows now must have shown it
    before or been under a part above it then, and the other way round. Returns the smaller of
    the two shares (1.0: every change of its view is explained by what covers it).
    """
    ys, xs = np.nonzero(a | b)
    if len(xs) == 0:
        return 1.0
    sl = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
    ca, cb = a[sl], b[sl]
    hid_a = np.zeros_like(ca)
    for m in over_a:
        hid_a |= m[sl]
    hid_b = np.zeros_like(cb)
    for m in over_b:
        hid_b |= m[sl]
    na, nb = int(ca.sum()), int(cb.sum())
    if not na or not nb:
        return 0.0
    return min(float((cb & (ca | hid_a)).sum()) / nb, float((ca & (cb | hid_b)).sum()) / na)


def _above(comps: Entities, i: int, *, margin_m: float = 0.001) -> list[np.ndarray]:
    """Masks of the parts higher than part ``i`` (known heights only)."""
    h = getattr(comps[i], "height_m", None)
    if h is None:
        return []
    return [c.mask for k, c in enumerate(comps) if k != i and c.mask is not None and c.height_m is not None
            and c.mask.shape == comps[i].mask.shape and c.height_m > h + margin_m]


def _m_per_px(scene: Scene) -> float | None:
    """The image scale (m per px) from the parts' pixel and world centres (top-down look)."""
    pts = [(np.asarray(c.center_xy, float), np.asarray(c.world_xyz, float)) for c in scene.components
           if c.center_xy is not None and c.world_xyz is not None and np.isfinite(c.world_xyz).all()]
    ratios = []
    for k in range(len(pts)):
        for q in range(k + 1, len(pts)):
            dp = float(np.linalg.norm(pts[k][0] - pts[q][0]))
            if dp >= 20:
                ratios.append(float(np.linalg.norm(pts[k][1][:2] - pts[q][1][:2])) / dp)
    return float(np.median(ratios)) if ratios else None


def _faint(e: Entity, cfg: BookkeepingConfig) -> bool:
    """A gap too small for its coming or going to be told from the detector's noise."""
    return e.kind == "gap" and float(getattr(e, "volume_cm3", 0.0) or 0.0) < cfg.gap_change_min_cm3


def _revealed(screw: Entity, gone: list[np.ndarray]) -> bool:
    """Whether a part of the previous look that was removed or moved since lay over the screw's head."""
    c = _center_px(screw)
    if c is None:
        return True  # nothing to check against: keep the change
    r = max(1, int(round(float(getattr(screw, "radius_px", None) or 1.0))))
    x, y = int(round(float(c[0]))), int(round(float(c[1])))
    for m in gone:
        h, w = m.shape
        x0, x1, y0, y1 = max(0, x - r), min(w, x + r + 1), max(0, y - r), min(h, y + r + 1)
        if x0 < x1 and y0 < y1 and m[y0:y1, x0:x1].any():
            return True
    return False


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
    r = reference_scale(cur.image_size or (prev.image_size if prev is not None else None), cfg.reference_px)
    if r != 1.0:  # pixel margins are pixels of a reference_px image
        cfg = cfg.model_copy(update={"max_match_px": cfg.max_match_px * r, "move_margin_px": cfg.move_margin_px * r})
    used = used_ids if used_ids is not None else set()
    counters = counters if counters is not None else {}
    if prev is not None:
        used |= {e.id for e in prev.entities()}
    changes: list[Change] = []
    idmap: dict[str, str] = {}
    new_lists: dict[str, Entities] = {}
    moved_ids: set[str] = set()
    scale = None
    if prev is not None:
        scales = [v for v in (_m_per_px(prev), _m_per_px(cur)) if v is not None]
        scale = float(np.mean(scales)) if scales else None
    part_shift: dict[str, np.ndarray] = {}  # prev component id -> its image shift, when it moved
    gone: list[np.ndarray] = []  # masks (previous look) of the parts removed or moved since
    came: list[np.ndarray] = []  # masks (this look) of the parts added or moved since
    removed_parts: set[str] = set()  # previous component ids not found again
    for name in _LISTS:
        cur_list = getattr(cur, name)
        prev_list = getattr(prev, name) if prev is not None else Entities()
        prior = None
        host: dict[str, str] = {}  # previous screw id -> the part it fastened
        if name == "screws" and prev is not None:
            host = {p.args[0]: p.args[1] for p in prev.predicates if p.name == "screw_fastens" and len(p.args) == 2}
        if part_shift and host:
            prior = {i: part_shift[host[s.id]] for i, s in enumerate(prev_list) if host.get(s.id) in part_shift}
        pairs = _match(prev_list, cur_list, cfg, prior)
        if removed_parts and host:
            # a screw that fastened a part now gone went with it: a screw found at its place now is
            # another one (the lid's screw over the actuator's pivot, and the pivot's own screw)
            pairs = [(i, j, meas) for i, j, meas in pairs if host.get(prev_list[i].id) not in removed_parts]
        if name == "components":
            for i, j, meas in pairs:
                ma, mb = getattr(prev_list[i], "mask", None), getattr(cur_list[j], "mask", None)
                if ma is not None and mb is not None and ma.shape == mb.shape and ma.any() and mb.any():
                    st = stayed(ma, mb, _above(prev_list, i), _above(cur_list, j))
                    meas["stayed"] = st
                    sh = np.zeros(2) if st >= cfg.stay_share else mask_shift_px(ma, mb)
                    meas["shift_px"] = float(np.linalg.norm(sh))
                    if scale is not None:
                        meas["shift_m"] = meas["shift_px"] * scale
                    moved = (meas["shift_m"] > cfg.move_margin_m) if "shift_m" in meas \
                        else meas["shift_px"] > cfg.move_margin_px
                    if moved:
                        part_shift[prev_list[i].id] = sh
        partner = {j: (i, meas) for i, j, meas in pairs}
        if name == "components" and prev is not None:
            matched = {i for i, _, _ in pairs}
            gone = [pe.mask for i, pe in enumerate(prev_list) if getattr(pe, "mask", None) is not None
                    and (i not in matched or pe.id in part_shift)]
            removed_parts = {pe.id for i, pe in enumerate(prev_list) if i not in matched}
            came = [e.mask for j, e in enumerate(cur_list) if getattr(e, "mask", None) is not None
                    and (j not in partner or prev_list[partner[j][0]].id in part_shift)]
        out = []
        for j, e in enumerate(cur_list):
            if j in partner:
                i, meas = partner[j]
                pe = prev_list[i]
                new_id = pe.id
                if "shift_px" in meas:  # parts with masks: the mask's own shift
                    moved = pe.id in part_shift
                elif "host_shift_px" in meas:  # a screw that went with its part
                    moved = True
                elif name == "gaps":  # a cavity whose opening still lies over its old one, or over
                    # another cavity of the last look (found in other pieces this time), has not moved
                    moved = meas.get("overlap", 0.0) < cfg.same_overlap and \
                        meas.get("distance_m", 0.0) > cfg.gap_move_margin_m and not _over_any(e, prev_list, cfg)
                elif name == "wires" and meas.get("overlap", 0.0) >= cfg.same_overlap:
                    moved = False  # found longer or shorter, not moved
                elif "distance_m" in meas:
                    moved = meas["distance_m"] > cfg.move_margin_m
                else:
                    moved = meas["distance_px"] > cfg.move_margin_px
                if moved:
                    moved_ids.add(new_id)
                    changes.append(Change(id="", change="moved", entity=new_id, previous=pe.id, label=e.label,
                                          details={k: round(v, 6) for k, v in meas.items()}))
            else:
                keep_own = prev is None and e.id and e.id not in idmap.values()
                new_id = e.id if keep_own else _fresh_id(e.label, e.kind, used, counters)
                used.add(new_id)
                if prev is not None and not _faint(e, cfg) and not (
                        name == "screws" and cfg.screw_needs_reveal and len(prev.components)
                        and not _revealed(e, gone)) and not (name == "gaps" and _over_any(e, prev_list, cfg)):
                    changes.append(Change(id="", change="added", entity=new_id, label=e.label))
            if e.id:
                idmap[e.id] = new_id
            out.append(e.replace(id=new_id))
        if prev is not None:
            matched_prev = {i for i, _, _ in pairs}
            went = removed_parts | set(part_shift)  # parts of the last look removed or moved since
            for i, pe in enumerate(prev_list):
                pieces = name == "gaps" and _over_any(pe, cur_list, cfg)  # found in other pieces now
                if i not in matched_prev and not _faint(pe, cfg) and not pieces:
                    unseen = name == "screws" and cfg.screw_needs_cause and action is not None and not (
                        action.name == "unscrew" or host.get(pe.id) in went
                        or _revealed(pe, gone) or _revealed(pe, came))
                    changes.append(Change(id="", change="unseen" if unseen else "removed", previous=pe.id,
                                          entity=pe.id, label=pe.label))
        new_lists[name] = Entities(out)
    if prev is not None and all(c.change == "unseen" for c in changes):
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

    def previous(self, timestamp: float) -> Scene | None:
        """The scene of the last look when a look at ``timestamp`` is compared with it (None: a new primary frame)."""
        if self.last is None or self.last_time is None:
            return None
        t = float(timestamp)
        if t - self.last_time > self.config.window_s or t < self.last_time:
            return None
        return self.last.scene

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
