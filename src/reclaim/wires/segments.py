"""Wire segments from a wire mask: skeleton graph, ordered polylines, length, width, ends, cut points.

Wire pixels are grouped into 8-connected components (segments, not instances: crossing wires
form one segment, as in the thesis). For each component:

1. the skeleton (``skimage.morphology.skeletonize``) is turned into a graph whose nodes are end
   pixels (one neighbour) and junction clusters (three or more), and whose edges are the pixel
   chains between them (closed loops without nodes become one closed chain);
2. spurs (end edges shorter than the local wire width, skeleton noise at blunt ends) are pruned;
3. each chain becomes an ordered (x, y) polyline, lightly smoothed (a moving average that
   keeps its end points), so its length follows the wire rather than the pixel staircase;
4. ``length_px`` is the summed polyline length plus, at each free end, the distance from the
   skeleton's end to the mask border (the skeleton stops about one radius short of a blunt
   end); ``width_px`` is the mean width, area / length;
5. cut points are skeleton points at least ``cut_clearance_px`` from every end, junction
   (crossing/branch), part edge and image border, preferring clearance (up to twice the
   minimum) and then the middle of the edge, at most one per edge and ``max_cut_points`` per
   segment.

Coordinates are pixels, x right, y down, of pixel centres at integer positions (pixel (r, c)
is the point x = c, y = r), as in OpenCV.

Example:
    >>> import numpy as np
    >>> m = np.zeros((60, 200), bool); m[25:33, 10:190] = True
    >>> w = wire_segments(m, min_area_px=10, cut_clearance_px=20)
    >>> len(w), round(w[0].length_px), round(w[0].width_px), w[0].cut_points_xy.tolist()
    (1, 180, 8, [[99.0, 28.0]])
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import ShapeError

__all__ = ["wire_segments", "skeleton_graph", "SkeletonGraph", "polyline_length", "smooth_polyline"]

_OFFS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass
class SkeletonGraph:
    """A skeleton as a graph.

    Attributes:
        chains: ordered pixel chains, each an (N, 2) int array of (row, col), from node to node
            (a closed loop repeats its first pixel at the end).
        ends: (E, 2) int (row, col) end pixels.
        junctions: (J, 2) float (row, col) centres of junction clusters.
    """

    chains: list[np.ndarray]
    ends: np.ndarray
    junctions: np.ndarray


def _neighbour_count(skel: np.ndarray) -> np.ndarray:
    k = np.ones((3, 3), np.float32)
    k[1, 1] = 0
    return cv2.filter2D(skel.astype(np.float32), -1, k, borderType=cv2.BORDER_CONSTANT).astype(np.int32) * skel


def skeleton_graph(skel: np.ndarray) -> SkeletonGraph:
    """Trace a one-pixel-wide skeleton (H, W) bool into chains between end and junction pixels."""
    skel = np.asarray(skel, bool)
    H, W = skel.shape
    nb = _neighbour_count(skel)
    node = skel & (nb != 2)  # ends (1), junctions (>= 3), isolated pixels (0)
    ends = np.argwhere(skel & (nb == 1))
    nj, jlab = cv2.connectedComponents((skel & (nb >= 3)).astype(np.uint8), connectivity=8)
    junctions = np.array([np.argwhere(jlab == i).mean(axis=0) for i in range(1, nj)]).reshape(-1, 2)
    visited = np.zeros((H, W), bool)  # chain (non-node) pixels already traced
    chains: list[np.ndarray] = []
    direct: set[tuple[tuple[int, int], tuple[int, int]]] = set()

    def nbrs(p: tuple[int, int]) -> list[tuple[int, int]]:
        r, c = p
        return [(r + dr, c + dc) for dr, dc in _OFFS
                if 0 <= r + dr < H and 0 <= c + dc < W and skel[r + dr, c + dc]]

    def walk(start: tuple[int, int], first: tuple[int, int]) -> list[tuple[int, int]]:
        path, prev, cur = [start, first], start, first
        while not node[cur]:
            visited[cur] = True
            nxt = [q for q in nbrs(cur) if q != prev and (node[q] or not visited[q])]
            if not nxt:
                break
            # a chain pixel has two neighbours; after the first step prefer the one not adjacent to prev
            q = nxt[0]
            prev, cur = cur, q
            path.append(cur)
        return path

    for r, c in np.argwhere(node):
        s = (int(r), int(c))
        for q in nbrs(s):
            if node[q]:
                if jlab[s] and jlab[s] == jlab[q]:
                    continue  # inside one junction cluster
                key = (min(s, q), max(s, q))
                if key not in direct:
                    direct.add(key)
                    chains.append(np.array([s, q], np.int64))
            elif not visited[q]:
                chains.append(np.asarray(walk(s, q), np.int64))
    # closed loops without any node
    for r, c in np.argwhere(skel & ~node):
        start = (int(r), int(c))
        if visited[start]:
            continue
        visited[start] = True
        path, prev, cur = [start], None, start
        while True:
            nxt = [q for q in nbrs(cur) if q != prev and not visited[q]]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
            visited[cur] = True
            path.append(cur)
        if len(path) > 2:
            path.append(start)
        chains.append(np.asarray(path, np.int64))
    return SkeletonGraph(chains, ends.reshape(-1, 2), junctions)


def smooth_polyline(xy: np.ndarray, window: int = 7) -> np.ndarray:
    """Moving average of an (N, 2) polyline over ``window`` points, end points kept in place."""
    xy = np.asarray(xy, np.float64)
    n = len(xy)
    if n < 3 or window < 2:
        return xy.copy()
    closed = n > 3 and np.array_equal(xy[0], xy[-1])
    h = min(window // 2, (n - 1) // 2)
    if h < 1:
        return xy.copy()
    if closed:
        core = xy[:-1]
        pad = np.concatenate([core[-h:], core, core[:h]])
        k = np.ones(2 * h + 1) / (2 * h + 1)
        sm = np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(2)], axis=1)
        return np.concatenate([sm, sm[:1]])
    out = xy.copy()
    cs = np.concatenate([np.zeros((1, 2)), np.cumsum(xy, axis=0)])
    for i in range(1, n - 1):
        r = min(h, i, n - 1 - i)  # shrink the window towards the ends
        out[i] = (cs[i + r + 1] - cs[i - r]) / (2 * r + 1)
    return out


def polyline_length(xy: np.ndarray) -> float:
    """Summed segment length of an (N, 2) polyline."""
    xy = np.asarray(xy, np.float64)
    if len(xy) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def _prune_spurs(skel: np.ndarray, dist: np.ndarray, rounds: int = 2) -> np.ndarray:
    """Remove end branches shorter than the local wire width (skeleton noise)."""
    skel = skel.copy()
    for _ in range(rounds):
        g = skeleton_graph(skel)
        if len(g.junctions) == 0:
            break
        nb = _neighbour_count(skel)
        changed = False
        for ch in g.chains:
            a, b = tuple(ch[0]), tuple(ch[-1])
            end_a, end_b = nb[a] == 1, nb[b] == 1
            if end_a == end_b:  # end-to-end (a whole wire) or junction-to-junction: keep
                continue
            junction_px = b if end_a else a
            width = 2.0 * float(dist[junction_px])
            if polyline_length(ch.astype(float)) < max(3.0, 1.2 * width):
                inner = ch[:-1] if end_a else ch[1:]
                skel[inner[:, 0], inner[:, 1]] = False
                changed = True
        if not changed:
            break
        from skimage.morphology import skeletonize

        skel = skeletonize(skel)
    return skel


def _cut_points(chains_xy: list[np.ndarray], avoid_xy: np.ndarray, edge_dist: np.ndarray | None,
                clearance: float, max_points: int, shape: tuple[int, int]) -> np.ndarray:
    """Skeleton points whose clearance (ends, junctions, part edges, border) is >= ``clearance``."""
    H, W = shape
    cands = []
    for ch in chains_xy:
        if len(ch) < 2:
            continue
        pts = ch
        clr = np.minimum.reduce([pts[:, 0], pts[:, 1], W - 1 - pts[:, 0], H - 1 - pts[:, 1]])
        if len(avoid_xy):
            d = np.sqrt(((pts[:, None, :] - avoid_xy[None, :, :]) ** 2).sum(-1)).min(axis=1)
            clr = np.minimum(clr, d)
        if edge_dist is not None:
            ij = np.clip(np.round(pts).astype(int), 0, [W - 1, H - 1])
            clr = np.minimum(clr, edge_dist[ij[:, 1], ij[:, 0]])
        ok = clr >= clearance
        if not ok.any():
            continue
        # among the clear points: clearance up to twice the minimum counts, then closeness to the chain middle
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        mid = 0.5 * (arc[ok].min() + arc[ok].max())
        key = np.where(ok, np.minimum(clr, 2 * clearance) * 1e6 - np.abs(arc - mid), -np.inf)
        i = int(np.argmax(key))
        cands.append((float(min(clr[i], 2 * clearance)), pts[i]))
    cands.sort(key=lambda t: -t[0])
    return np.array([p for _, p in cands[:max_points]], np.float64).reshape(-1, 2)


def wire_segments(mask: np.ndarray, *, prob: np.ndarray | None = None, min_area_px: int = 200,
                  cut_clearance_px: float = 40.0, part_edges: np.ndarray | None = None, max_cut_points: int = 3,
                  smooth_window: int = 7, max_side: int | None = 2000, id_prefix: str = "wire_",
                  min_score: float = 0.0):
    """Wire entities from a binary wire mask; see the module docstring.

    Args:
        mask: (H, W) bool wire mask.
        prob: (H, W) float32 wire probability, for each segment's score (mean over its pixels);
            None gives score 1.
        min_area_px: components smaller than this (pixels) are dropped.
        cut_clearance_px: cut points keep at least this far (pixels) from ends, junctions, part
            edges and the image border.
        part_edges: (H, W) bool map of part outlines, or None.
        max_cut_points: most cut points per segment.
        smooth_window: moving-average window (points) of the polylines.
        max_side: images larger than this (longer side, pixels) have their skeletons traced on a
            copy of each component reduced to it (coordinates are mapped back; masks stay full size).
        id_prefix: ids are ``id_prefix + index``, longest segment first.
        min_score: components whose mean ``prob`` is under this are dropped (with ``prob``).

    Returns:
        :class:`~reclaim.scene.Entities` of :class:`~reclaim.scene.Wire`, longest first.
    """
    from skimage.morphology import skeletonize

    from ..scene import Entities, Wire

    m = np.asarray(mask)
    if m.ndim != 2:
        raise ShapeError("mask", "an (H, W) bool mask", m.shape)
    m = m.astype(bool)
    H, W = m.shape
    if prob is not None and np.shape(prob) != (H, W):
        raise ShapeError("prob", f"an (H, W) map like the mask {(H, W)}", np.shape(prob))
    prob = None if prob is None else np.asarray(prob, np.float32)
    if part_edges is not None and np.shape(part_edges) != (H, W):
        raise ShapeError("part_edges", f"an (H, W) bool map like the mask {(H, W)}", np.shape(part_edges))
    edge_dist = None
    if part_edges is not None and np.any(part_edges):
        edge_dist = cv2.distanceTransform((~np.asarray(part_edges, bool)).astype(np.uint8), cv2.DIST_L2,
                                          cv2.DIST_MASK_PRECISE)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m.astype(np.uint8), connectivity=8)
    found = []
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area < max(1, min_area_px):
            continue
        x0, y0, x1, y1 = max(0, x - 1), max(0, y - 1), min(W, x + w + 1), min(H, y + h + 1)
        comp = lab[y0:y1, x0:x1] == i
        score = float(prob[y0:y1, x0:x1][comp].mean()) if prob is not None else 1.0
        if score < min_score:
            continue
        # the geometry of very large images is traced on a reduced copy of the component
        f = 1.0 if max_side is None or max(H, W) <= max_side else max_side / max(H, W)
        g_comp = comp if f == 1.0 else cv2.resize(comp.astype(np.uint8), (max(1, round(comp.shape[1] * f)),
                                                  max(1, round(comp.shape[0] * f))),
                                                  interpolation=cv2.INTER_AREA) > 0
        dist = cv2.distanceTransform(np.pad(g_comp, 1).astype(np.uint8), cv2.DIST_L2,
                                     cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
        skel = skeletonize(g_comp)
        skel = _prune_spurs(skel, dist)
        if not skel.any():
            continue
        g = skeleton_graph(skel)
        off = np.array([x0, y0], np.float64)
        sx = np.array([comp.shape[1] / g_comp.shape[1], comp.shape[0] / g_comp.shape[0]])

        def to_full(rc: np.ndarray, off=off, sx=sx) -> np.ndarray:
            return (np.asarray(rc, np.float64)[:, ::-1] + 0.5) * sx - 0.5 + off

        chains_xy = [to_full(smooth_polyline(ch.astype(np.float64), smooth_window)) for ch in g.chains]
        chains_xy = [c for c in chains_xy if len(c) >= 2] or [to_full(np.argwhere(skel)[:1])]
        # the skeleton stops about one radius short of a blunt end: add that back
        length = float(sum(polyline_length(c) for c in chains_xy))
        length += float(sum(max(0.0, dist[tuple(e)] - 0.5) for e in g.ends)) * float(sx.mean())
        width = float(area / length) if length > 0 else float(2.0 * dist.max() * sx.mean())
        ends_xy = to_full(g.ends.reshape(-1, 2))
        junc_xy = to_full(g.junctions.reshape(-1, 2))
        avoid = np.concatenate([ends_xy, junc_xy]).reshape(-1, 2)
        cuts = _cut_points(chains_xy, avoid, edge_dist, cut_clearance_px, max_cut_points, (H, W))
        full = np.zeros((H, W), bool)
        full[y0:y1, x0:x1] = comp
        found.append((length, full, tuple(chains_xy), width, ends_xy, cuts, score))
    found.sort(key=lambda t: -t[0])
    wires = [Wire(id=f"{id_prefix}{k}", label="wire", score=min(1.0, max(0.0, sc)), mask=full, polylines=pl,
                  length_px=ln, width_px=wd, endpoints_xy=ends, cut_points_xy=cuts)
             for k, (ln, full, pl, wd, ends, cuts, sc) in enumerate(found)]
    return Entities(wires)
