"""Predicates: the geometric relations a planner reasons with.

Each rule is written in its docstring and in docs/relations.md. Masks are the *visible* instance
masks (a part covered by another has a hole there), so rules that need the part's full outline
use the mask with its holes filled. All rules run on a working copy of the masks scaled so the
longest image side is ``work_px`` pixels. Thresholds in pixels (``next_to_px``, ``gap_between_px``,
``fastens_margin_px``) are pixels of an image whose longest side is ``RelationsConfig.reference_px``
(1382): a photo of the same framing at another resolution (the thesis' 4608x3288 camera) scales
them, so it gives the same relations.

Vocabulary (arguments are entity ids):

``screw_fastens(screw, part)``
    of the parts covering at least ``fastens_share`` (25 %) of the ring around the screw head (radius
    1.1 r .. 1.1 r + ``fastens_margin_px``), the one with the smallest convex outline: the part lying
    on the others (a magnet's ear around its screw, on the bay; a board's corner, inside the bay's
    frame). Where no part covers that share, the part covering most of it, from
    ``fastens_fallback_share`` (10 %) on (``params["fallback"]``; a found lid mask rounds off the
    corners the lid screws sit in).
``wire_on(wire, part)``
    at least 30 % of the wire's skeleton points lie on ``part`` (its filled outline grown by the
    wire width).
``wire_connects(wire, part_a, part_b)``
    the wire's two end points lie on two different parts (grown by ``next_to_px``).
``gap_between(gap, part_a, part_b)``
    the two parts that cover the largest shares (>= ``gap_between_share``, 5 %, each) of a band
    of ``gap_between_px`` around the gap's opening outline in the image; with ``gap_group_px`` > 0
    (off by default), gaps whose openings come closer than that are pieces of one cavity and share
    the band of all their outlines.
``next_to(a, b)``
    the masks come closer than ``next_to_px`` and neither contains the other (symmetric).
``contains(a, b)``
    at least ``contains_ratio`` of b's mask lies inside a's filled outline, and a's filled outline is
    larger than b's; or, where a's visible outline is cut open (an arm lying across a platter, a
    ragged found mask), at least ``contains_ratio`` of b lies inside a's convex hull, that hull is
    larger than b's, and rays from b's centre meet a in more than half of 32 directions (a part
    beside a convex one meets it in fewer than half).
``above(a, b)``
    a and b touch (closer than ``next_to_px``) and a's top surface is higher than b's by more
    than ``above_m`` (from ``height_m`` or a depth map).
``occludes(a, b)``
    a is above b and more than 5 % of a lies inside b's convex outline (a lies on b).
``blocked_by(part, other)``
    ``part`` cannot be removed before ``other``: a screw that fastens it, or a part that
    occludes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..config import RelationsConfig, reference_scale
from ..scene import Component, Gap, Predicate, Scene, Screw, Wire

__all__ = ["derive_predicates", "PredicateContext", "gap_rim_contacts"]


@dataclass
class PredicateContext:
    """Extra inputs some rules use.

    Attributes:
        gap_outlines_px: per gap id, its opening outline projected into the image, (K, 2) x,y px.
        depth: (H, W) depth of the image in metres from the camera (smaller = higher), or None.
        above_m: height difference that counts as "above" (m).
        work_px: longest side of the working masks.
    """

    gap_outlines_px: dict[str, np.ndarray] | None = None
    depth: np.ndarray | None = None
    above_m: float = 0.002
    work_px: int = 640


class _Masks:
    """Component masks at working scale, with filled outlines and distance maps on demand."""

    def __init__(self, comps: list[Component], image_size: tuple[int, int] | None, work_px: int,
                 reference_px: int | None = None):
        h, w = image_size or _size_from(comps)
        self.scale = min(1.0, work_px / max(h, w, 1))
        #: image pixels per threshold pixel (thresholds are pixels of a ``reference_px`` image)
        self.ref = reference_scale((h, w), reference_px)
        #: working pixels per threshold pixel
        self.px = self.scale * self.ref
        self.shape = (max(1, round(h * self.scale)), max(1, round(w * self.scale)))
        self.comps = comps
        self.masks: list[np.ndarray] = []
        for c in comps:
            if c.mask is not None:
                m = c.mask
                if self.scale < 1.0:  # area-average, then keep pixels at least half covered
                    m = cv2.resize(m.astype(np.uint8) * 255, self.shape[::-1], interpolation=cv2.INTER_AREA) >= 128
                self.masks.append(np.asarray(m, bool))
            else:  # box only
                m = np.zeros(self.shape, bool)
                x0, y0, x1, y1 = np.round(c.bbox_xyxy * self.scale).astype(int)
                m[max(0, y0):max(0, y1), max(0, x0):max(0, x1)] = True
                self.masks.append(m)
        self._filled: dict[int, np.ndarray] = {}
        self._filled_area: dict[int, int] = {}
        self._dist: dict[int, np.ndarray] = {}
        self._hull: dict[int, np.ndarray] = {}
        self._hull_area: dict[int, int] = {}
        self.area = np.array([m.sum() for m in self.masks], dtype=np.int64)
        self.box = [_bounds(m) for m in self.masks]  # (rows, cols) slices of each mask's pixels, or None

    def overlap(self, m: np.ndarray, b: int) -> int:
        """Pixels of part b's visible mask where the working-scale mask ``m`` holds."""
        bb = self.box[b]
        return 0 if bb is None else int(np.count_nonzero(m[bb] & self.masks[b][bb]))

    def filled_area(self, i: int) -> int:
        if i not in self._filled_area:
            self._filled_area[i] = int(np.count_nonzero(self.filled(i)))
        return self._filled_area[i]

    def hull_area(self, i: int) -> int:
        if i not in self._hull_area:
            self._hull_area[i] = int(np.count_nonzero(self.hull(i)))
        return self._hull_area[i]

    def filled(self, i: int) -> np.ndarray:
        if i not in self._filled:
            from scipy.ndimage import binary_fill_holes

            m = self.masks[i]
            out = np.zeros(self.shape, bool)
            bb = self.box[i]
            if bb is not None:
                # also close the outline where another part cuts into it from the border
                k = max(3, int(round(15 * self.px)) | 1)
                # in the window of the mask widened by the kernel: the closing stays within k // 2
                # of the mask, and the image border (where the erosion counts as set) stays where it is
                win = tuple(slice(max(0, s.start - k - 1), min(n, s.stop + k + 1))
                            for s, n in zip(bb, self.shape, strict=True))
                mw = m[win]
                closed = cv2.morphologyEx(mw.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((k, k), np.uint8)) > 0
                out[win] = binary_fill_holes(closed | mw)
            self._filled[i] = out
        return self._filled[i]

    def hull(self, i: int) -> np.ndarray:
        """Convex hull of part i's visible mask (its outline where others bite into its edge)."""
        if i not in self._hull:
            m = self.masks[i]
            out = np.zeros(self.shape, np.uint8)
            if m.any():
                contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
                cv2.fillPoly(out, [cv2.convexHull(np.concatenate(contours))], 1)
            self._hull[i] = out > 0
        return self._hull[i]

    def surround(self, a: int, b: int, n_rays: int = 32) -> float:
        """Share of ``n_rays`` directions in which a ray from b's centroid meets part a's mask."""
        ys, xs = np.nonzero(self.masks[b])
        if not len(xs):
            return 0.0
        t = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
        steps = np.arange(0.0, float(np.hypot(*self.shape)), 1.0)
        px = xs.mean() + np.cos(t)[:, None] * steps[None, :]
        py = ys.mean() + np.sin(t)[:, None] * steps[None, :]
        inside = (px >= 0) & (py >= 0) & (px <= self.shape[1] - 1) & (py <= self.shape[0] - 1)
        xi = np.clip(np.round(px).astype(int), 0, self.shape[1] - 1)
        yi = np.clip(np.round(py).astype(int), 0, self.shape[0] - 1)
        hit = self.masks[a][yi, xi] & inside
        return float(hit.any(axis=1).mean())

    def dist(self, i: int) -> np.ndarray:
        """Distance (working px) of every pixel to part i's visible mask."""
        if i not in self._dist:
            m = self.masks[i]
            self._dist[i] = cv2.distanceTransform((~m).astype(np.uint8), cv2.DIST_L2, 3) if m.any() \
                else np.full(self.shape, np.inf, np.float32)
        return self._dist[i]

    def sample(self, arr: np.ndarray, xy_px: np.ndarray) -> np.ndarray:
        """Values of a working-scale map at full-resolution (x, y) pixel positions."""
        xy = np.asarray(xy_px, dtype=np.float64).reshape(-1, 2) * self.scale
        x = np.clip(np.floor(xy[:, 0]).astype(int), 0, self.shape[1] - 1)
        y = np.clip(np.floor(xy[:, 1]).astype(int), 0, self.shape[0] - 1)
        return arr[y, x]


#: contains by the hull: a must lie around b in more than this share of the directions (a part
#: beside a convex one meets it in less than half of them, whatever is missing of its rim)
_SURROUND = 0.5


def mask_box(m: np.ndarray) -> tuple[int, int, int, int] | None:
    """(row0, row1, col0, col1), end exclusive, of the box that holds a mask's pixels; None when empty."""
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if not len(rows):
        return None
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _bounds(m: np.ndarray) -> tuple[slice, slice] | None:
    """:func:`mask_box` as (rows, cols) slices."""
    b = mask_box(m)
    return None if b is None else (slice(b[0], b[1]), slice(b[2], b[3]))


def _size_from(comps: list[Component]) -> tuple[int, int]:
    for c in comps:
        if c.mask is not None:
            return c.mask.shape
    if comps:
        b = np.max([c.bbox_xyxy for c in comps], axis=0)
        return int(b[3]) + 1, int(b[2]) + 1
    return 1, 1


def _heights(scene: Scene, ctx: PredicateContext, masks: _Masks) -> np.ndarray:
    """Top-surface height of each component (m, larger = higher), NaN where unknown."""
    out = np.full(len(masks.comps), np.nan)
    for i, c in enumerate(masks.comps):
        if c.height_m is not None and np.isfinite(c.height_m):
            out[i] = c.height_m
    if ctx.depth is not None and np.isnan(out).any():
        d = ctx.depth
        small = cv2.resize(d, masks.shape[::-1], interpolation=cv2.INTER_NEAREST) if d.shape != masks.shape else d
        for i in np.flatnonzero(np.isnan(out)):
            vals = small[masks.masks[i] & np.isfinite(small) & (small > 0)]
            if vals.size:
                out[i] = -float(np.median(vals))  # closer to the camera = higher
    return out


def _ring(center: np.ndarray, r0: float, r1: float, n: int = 48) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rr = np.repeat([r0, (r0 + r1) / 2, r1], n)
    tt = np.tile(t, 3)
    return np.column_stack([center[0] + rr * np.cos(tt), center[1] + rr * np.sin(tt)])


def _screw_fastens(screws: list[Screw], masks: _Masks, cfg: RelationsConfig) -> list[Predicate]:
    out = []
    for s in screws:
        if s.label == "artefact":
            continue
        r = max(float(s.radius_px), 1.0)
        # the ring starts 10 % outside the found radius: refined radii are ~5 % off (sd), and a ring on
        # the head's own edge falls into the hole the head leaves in the part's mask
        pts = _ring(s.center_xy, r * 1.1, r * 1.1 + max(cfg.fastens_margin_px * masks.ref, 2.0 / masks.scale))
        # the part the screw holds down lies on the others around it, and found masks cut it short where
        # it is narrow (a magnet's ear the head nearly fills, a board's corner the bay's mask takes): of
        # the parts with a quarter of the ring, the one with the smallest convex outline (the platter,
        # magnet or board inside the bay's frame; by visible pixels, a bay that shows only its frame
        # around a board would be the smaller)
        best, share = -1, 0.0
        most, most_share = -1, 0.0
        for i, m in enumerate(masks.masks):
            cover = float(masks.sample(m, pts).mean())
            if cover >= cfg.fastens_share and (best < 0 or masks.hull_area(i) < masks.hull_area(best)):
                best, share = i, cover
            if cover > most_share:
                most, most_share = i, cover
        # a screw holds something down: where no found mask covers that share (a lid's mask that
        # rounds off the corners the lid screws sit in), the part covering most of it
        fallback = best < 0 and most >= 0 and most_share >= cfg.fastens_fallback_share
        if fallback:
            best, share = most, most_share
        if best >= 0:
            params: dict[str, Any] = {"ring_share": round(share, 3)}
            if fallback:
                params["fallback"] = True
            out.append(Predicate(name="screw_fastens", args=(s.id, masks.comps[best].id),
                                 score=min(1.0, s.score * share) if s.score == s.score else share,
                                 params=params))
    return out


def _pairs(masks: _Masks, cfg: RelationsConfig, heights: np.ndarray, above_m: float) -> list[Predicate]:
    out: list[Predicate] = []
    n = len(masks.comps)
    near_px = cfg.next_to_px * masks.px
    contains = np.zeros((n, n), bool)
    for a in range(n):
        for b in range(n):
            if a == b or masks.area[b] == 0 or masks.area[a] == 0:
                continue
            # "a is larger": its filled outline, not its visible pixels (a bay shows little of itself
            # around the platter it holds)
            larger = masks.filled_area(a) > masks.filled_area(b)
            inside = masks.overlap(masks.filled(a), b) / masks.area[b] if larger else 0.0
            how = "outline"
            if inside < cfg.contains_ratio:
                # a's visible outline can be cut open (an arm across a platter, a ragged bay mask):
                # then its convex hull bounds it, where a lies around b in most directions
                in_hull = masks.overlap(masks.hull(a), b) / masks.area[b]
                if in_hull >= cfg.contains_ratio and masks.hull_area(a) > masks.hull_area(b) \
                        and masks.surround(a, b) > _SURROUND:
                    inside, how = in_hull, "hull"
            if inside >= cfg.contains_ratio:
                contains[a, b] = True
                out.append(Predicate(name="contains", args=(masks.comps[a].id, masks.comps[b].id),
                                     params={"inside_share": round(float(inside), 3), "by": how}))
    for a in range(n):
        if masks.area[a] == 0:
            continue
        da = masks.dist(a)
        for b in range(a + 1, n):
            if masks.area[b] == 0:
                continue
            gap_px = float(da[masks.masks[b]].min()) if masks.masks[b].any() else np.inf
            if gap_px > near_px:
                continue
            ia, ib = masks.comps[a].id, masks.comps[b].id
            if not (contains[a, b] or contains[b, a]):
                dist = {"distance_px": round(gap_px / masks.scale, 2)}
                out.append(Predicate(name="next_to", args=(ia, ib), params=dist))
                out.append(Predicate(name="next_to", args=(ib, ia), params=dict(dist)))
            ha, hb = heights[a], heights[b]
            if np.isfinite(ha) and np.isfinite(hb) and abs(ha - hb) > above_m:
                hi, lo = (a, b) if ha > hb else (b, a)
                dh = round(float(abs(ha - hb)), 4)
                out.append(Predicate(name="above", args=(masks.comps[hi].id, masks.comps[lo].id), params={"dh_m": dh}))
                overlap = (masks.masks[hi] & masks.hull(lo)).sum() / max(1, masks.area[hi])
                if overlap > 0.05 and not contains[hi, lo]:
                    out.append(Predicate(name="occludes", args=(masks.comps[hi].id, masks.comps[lo].id),
                                         params={"dh_m": dh, "overlap_share": round(float(overlap), 3)}))
    return out


def _wires(wires: list[Wire], masks: _Masks, cfg: RelationsConfig) -> list[Predicate]:
    out = []
    grow = cfg.next_to_px * masks.px
    for w in wires:
        pts = np.concatenate([p for p in w.polylines if len(p)], axis=0) if w.polylines else np.zeros((0, 2))
        if len(pts) == 0 and w.mask is not None:
            ys, xs = np.nonzero(w.mask[:: max(1, int(1 / masks.scale)), :: max(1, int(1 / masks.scale))])
            pts = np.column_stack([xs, ys]) * max(1, int(1 / masks.scale))
        if len(pts) == 0:
            continue
        on_share = []
        for i in range(len(masks.comps)):
            d = masks.sample(masks.dist(i), pts)
            inside = masks.sample(masks.filled(i), pts)
            on_share.append(float(np.mean(inside | (d <= w.width_px * masks.scale + 1))))
        for i, share in enumerate(on_share):
            if share >= 0.3:
                out.append(Predicate(name="wire_on", args=(w.id, masks.comps[i].id), params={"share": round(share, 3)}))
        ends = w.endpoints_xy if len(w.endpoints_xy) >= 2 else (pts[[0, -1]] if len(pts) >= 2 else None)
        if ends is None:
            continue
        hits = []
        for e in ends[[0, -1]]:
            dists = [float(masks.sample(masks.dist(i), e[None])[0]) for i in range(len(masks.comps))]
            # the smallest part the end touches (a connector on a board, not the whole bay)
            cands = [i for i, d in enumerate(dists) if d <= grow]
            hits.append(min(cands, key=lambda i: masks.area[i]) if cands else None)
        if hits[0] is not None and hits[1] is not None and hits[0] != hits[1]:
            out.append(Predicate(name="wire_connects",
                                 args=(w.id, masks.comps[hits[0]].id, masks.comps[hits[1]].id)))
    return out


def _gap_groups(fills: list[np.ndarray], reach: float) -> np.ndarray:
    """Group label per opening: openings closer than ``reach`` (working px) share one, transitively."""
    from scipy.sparse.csgraph import connected_components

    n = len(fills)
    near = np.eye(n, dtype=bool)
    if reach > 0:
        for i, fi in enumerate(fills):
            if not fi.any():
                continue
            dist = cv2.distanceTransform((~fi).astype(np.uint8), cv2.DIST_L2, 3)
            for j in range(i + 1, n):
                near[i, j] = fills[j].any() and float(dist[fills[j]].min()) <= reach
    return connected_components(near, directed=False)[1]


def _gap_bands(gaps: list[Gap], masks: _Masks, cfg: RelationsConfig, outlines: dict[str, np.ndarray]
               ) -> list[tuple[Gap, np.ndarray, np.ndarray]]:
    """(gap, band of ``gap_between_px`` around its opening outline, filled opening) at working scale."""
    band = max(cfg.gap_between_px * masks.px, 1.0)
    items = []
    for g in gaps:
        poly = outlines.get(g.id)
        if poly is None or len(poly) < 3:
            continue
        ring = np.zeros(masks.shape, np.uint8)
        fill = np.zeros(masks.shape, np.uint8)
        pts = np.round(np.asarray(poly, np.float64) * masks.scale * 4).astype(np.int32)
        cv2.polylines(ring, [pts], True, 1, thickness=max(1, int(round(2 * band))), shift=2)
        cv2.fillPoly(fill, [pts], 1, shift=2)
        items.append((g, ring > 0, fill > 0))
    return items


def gap_rim_contacts(scene: Scene, outlines: dict[str, np.ndarray], *, config: RelationsConfig | None = None,
                     work_px: int = PredicateContext().work_px) -> dict[str, dict[str, float]]:
    """How far each part runs along each gap's rim: gap id -> {part id: length in threshold px}.

    The length is the part's area inside the band of ``gap_between_px`` on either side of the gap's
    opening outline divided by ``gap_between_px`` (a part lying along the outline fills the band's
    outer half; inside lies the cavity), in pixels of a ``reference_px`` image (like every
    threshold). ``gap_between`` names the two parts with the largest shares of that band; this
    gives every part that borders the gap, for scoring a named pair as true where a cavity
    borders more than two parts (``reclaim.eval.predicates``).
    """
    cfg = config or RelationsConfig()
    comps = list(scene.components)
    if not comps:
        return {}
    masks = _Masks(comps, scene.image_size, work_px, cfg.reference_px)
    width = max(cfg.gap_between_px * masks.px, 1.0)
    out: dict[str, dict[str, float]] = {}
    for g, ring, _ in _gap_bands(list(scene.gaps), masks, cfg, outlines):
        out[g.id] = {masks.comps[i].id: round(n / width / masks.px, 2)
                     for i in range(len(masks.masks)) if (n := masks.overlap(ring, i))}
    return out


def _gaps(gaps: list[Gap], masks: _Masks, cfg: RelationsConfig, outlines: dict[str, np.ndarray]) -> list[Predicate]:
    items = _gap_bands(gaps, masks, cfg, outlines)
    # pieces of one cavity (openings closer than gap_group_px: a slit or neck the cloud does not
    # resolve) are named by the parts around all of them, as the cavity is
    if not items:
        return []
    groups = _gap_groups([f for _, _, f in items], cfg.gap_group_px * masks.px)
    named: dict[int, tuple[int, int, np.ndarray] | None] = {}
    for k in set(groups.tolist()):
        region = np.logical_or.reduce([ring for (_, ring, _), gk in zip(items, groups, strict=True) if gk == k])
        total = region.sum()
        shares = np.array([(m & region).sum() / total for m in masks.masks]) if total else np.zeros(0)
        order = [i for i in np.argsort(-shares) if shares[i] >= cfg.gap_between_share][:2]
        named[k] = (order[0], order[1], shares) if len(order) == 2 else None
    out = []
    for (g, _, _), k in zip(items, groups, strict=True):
        if named[k] is not None:
            a, b, shares = named[k]
            out.append(Predicate(name="gap_between", args=(g.id, masks.comps[a].id, masks.comps[b].id),
                                 params={"shares": [round(float(shares[a]), 3), round(float(shares[b]), 3)],
                                         "pieces": int(np.count_nonzero(groups == k))}))
    return out


def _blocked(preds: list[Predicate]) -> list[Predicate]:
    out = []
    for p in preds:
        if p.name == "screw_fastens":
            out.append(Predicate(name="blocked_by", args=(p.args[1], p.args[0]), params={"reason": "screw_fastens"}))
        elif p.name == "occludes":
            out.append(Predicate(name="blocked_by", args=(p.args[1], p.args[0]), params={"reason": "occludes"}))
    return out


def derive_predicates(scene: Scene, *, config: RelationsConfig | None = None,
                      context: PredicateContext | None = None) -> list[Predicate]:
    """Every predicate that holds in ``scene`` (see the module docstring for the rules).

    Args:
        scene: components (with masks or boxes), screws, wires and gaps, pixel geometry.
        config: thresholds (``RelationsConfig``).
        context: gap outlines in pixels, depth map, working size.

    Returns:
        Predicates in a fixed order: screw_fastens, contains, next_to, above, occludes,
        wire_on, wire_connects, gap_between, blocked_by.
    """
    cfg = config or RelationsConfig()
    ctx = context or PredicateContext()
    comps = list(scene.components)
    if not comps:
        return []
    masks = _Masks(comps, scene.image_size, ctx.work_px, cfg.reference_px)
    heights = _heights(scene, ctx, masks)
    preds = _screw_fastens(list(scene.screws), masks, cfg)
    preds += _pairs(masks, cfg, heights, ctx.above_m)
    preds += _wires(list(scene.wires), masks, cfg)
    preds += _gaps(list(scene.gaps), masks, cfg, ctx.gap_outlines_px or {})
    preds += _blocked(preds)
    order = {n: i for i, n in enumerate(["screw_fastens", "contains", "next_to", "above", "occludes", "wire_on",
                                         "wire_connects", "gap_between", "blocked_by"])}
    preds.sort(key=lambda p: order[p.name])
    return preds


def predicate_set(preds: list[Predicate] | Any, names: tuple[str, ...] | None = None) -> set[tuple[str, ...]]:
    """Predicates as a set of (name, *args) tuples, optionally only some names (for scoring)."""
    return {(p.name, *p.args) for p in preds if p.value and (names is None or p.name in names)}
