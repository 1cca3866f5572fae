"""The screw block: candidates -> crops -> ensemble -> refined, typed screws.

:class:`ScrewDetector` is built once (models loaded once) and turns a photo into
:class:`~reclaim.scene.Screw` entities: Hough candidates (and, when a heatmap model is given,
learned ones, fused), one batched pass of the classifier ensemble over their crops, the
threshold, the regression's refinement of each circle, and a non-maximum suppression of
duplicates. With the image scale (``mm_per_px``, from the rig or given by hand) the Hough stage
runs at a fixed scale, radii are reported in millimetres and the classifier can tell sizes apart.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import cv2
import numpy as np

from ..config import ScrewConfig
from ..errors import CalibrationError, ModelError
from ..scene import Entities, Observation, Screw
from .classify import Ensemble, Prediction, ScrewClassifier, TypeEnsemble
from .propose import Candidates, circle_iou, crop_candidates, find_candidates, merge_candidates, resolve_roi
from .types import NAMES, bit_for

__all__ = ["ScrewDetector", "load_typer", "rig_mm_per_px", "head_scales", "head_scale_fn", "head_relief",
           "head_relief_fn", "nms_circles"]


_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    """The one worker thread the Hough stage runs on beside the heatmap (made on first use)."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(1, thread_name_prefix="reclaim-hough")
        return _POOL


def rig_mm_per_px(obs: Observation, *, height_m: float = 0.0) -> float | None:
    """Millimetres per pixel on the table plane (or ``height_m`` above it) for the observation's RGB
    camera, None when unknown.

    From the camera's focal length and its distance to the world's z = 0 plane (the table) along
    the optical axis; synthetic observations also carry it in their metadata.
    """
    meta = obs.meta or {}
    if meta.get("mm_per_px_table"):
        cam_h = float(meta.get("camera_height_m") or 0.0)
        shrink = (cam_h - height_m) / cam_h if height_m and cam_h > height_m else 1.0
        return float(meta["mm_per_px_table"]) * shrink
    rig = obs.rig
    if rig is None or rig.rgb_camera not in rig.cameras:
        return None
    try:
        from ..geometry import Projector

        proj = Projector.from_rig(rig)
        cam = proj.camera(rig.rgb_camera)
        W, H = cam.image_size if getattr(cam, "image_size", None) else (None, None)
        u, v = ((W - 1) / 2, (H - 1) / 2) if W else (cam.K[0, 2], cam.K[1, 2])
        xyz = proj.lift(np.array([[u, v], [u + 1, v]]), rig.rgb_camera, angle_deg=float(obs.table_angle_deg or 0.0),
                        plane_height_m=float(height_m)).points
        d = float(np.linalg.norm(xyz[1] - xyz[0])) * 1000.0
        return d if np.isfinite(d) and d > 0 else None
    except (CalibrationError, ValueError, np.linalg.LinAlgError):  # a rig that cannot say its scale: go on
        return None  # without it (a programming error still raises: it once hid a wrong keyword here)


def _head_depths(obs: Observation, xy: np.ndarray, r: np.ndarray, rings: Sequence[tuple[float, int]],
                 cloud_obs: Observation | None = None) -> tuple[np.ndarray | None, Any]:
    """Camera depth (m, NaN where unknown) at points around each circle: per ``(share, n)`` of
    ``rings``, ``n`` points at ``share`` of its radius (n = 1: the centre), from ``obs.depth`` or
    ``cloud_obs`` through the rig; (N, K) and the RGB camera, or (None, None) without either.
    """
    rig = obs.rig
    cloud = cloud_obs.cloud if cloud_obs is not None else None
    if not len(xy) or rig is None or rig.rgb_camera not in rig.cameras or (obs.depth is None and cloud is None):
        return None, None
    from ..geometry import Projector

    proj = Projector.from_rig(rig)
    offs = []
    for share, n in rings:
        ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        offs.append(share * np.column_stack([np.cos(ang), np.sin(ang)]) if n > 1 else np.zeros((1, 2)))
    ring = np.concatenate(offs)
    pts = xy[:, None, :] + r[:, None, None] * ring[None]
    angle = float(obs.table_angle_deg or 0.0)
    cloud_angle = float(cloud_obs.table_angle_deg or 0.0) if cloud_obs is not None else angle
    try:
        lifted = proj.lift(pts.reshape(-1, 2), rig.rgb_camera, angle_deg=angle, depth_map=obs.depth, cloud=cloud,
                           cloud_frame=rig.cloud_frame, cloud_angle_deg=cloud_angle, frame=rig.rgb_camera,
                           frame_angle_deg=angle)
    except (CalibrationError, ValueError, np.linalg.LinAlgError):
        return None, None
    z = np.where(np.isin(lifted.source, ["depth", "cloud"]), lifted.camera_points[:, 2], np.nan)
    return z.reshape(len(xy), -1), proj.camera(rig.rgb_camera)


def head_scales(obs: Observation, center_xy: np.ndarray, radius_px: np.ndarray, *,
                cloud_obs: Observation | None = None, min_samples: int = 3) -> np.ndarray:
    """Millimetres per pixel at each screw head, from the head's own distance to the camera.

    The table-plane scale (:func:`rig_mm_per_px`) is off for a head that stands above the table: a
    lid screw 28 mm up, seen from 60 cm, is imaged ~5 % larger, about half the step from a T8 to a
    T9 recess. Here each head's depth is the median of the depth map (``obs.depth``, aligned with
    the image) or of the cloud (``cloud_obs``, through the rig) at its centre and eight points at
    half its radius; the scale is the size of one pixel at that depth through the RGB camera.

    Returns:
        (N,) mm per px; NaN where the head has fewer than ``min_samples`` depth samples, or no rig.
    """
    xy = np.asarray(center_xy, np.float64).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(radius_px, np.float64), (len(xy),))
    out = np.full(len(xy), np.nan)
    z, cam = _head_depths(obs, xy, r, ((0.0, 1), (0.5, 8)), cloud_obs)
    if z is None:
        return out
    enough = np.isfinite(z).sum(axis=1) >= min_samples
    if not enough.any():
        return out
    zm = np.full(len(xy), np.nan)
    zm[enough] = np.nanmedian(z[enough], axis=1)
    p0 = cam.unproject(xy, zm)
    dx = np.linalg.norm(cam.unproject(xy + [1.0, 0.0], zm) - p0, axis=1)
    dy = np.linalg.norm(cam.unproject(xy + [0.0, 1.0], zm) - p0, axis=1)
    out = 500.0 * (dx + dy)
    out[~(np.isfinite(out) & (out > 0))] = np.nan
    return out


def head_relief(obs: Observation, center_xy: np.ndarray, radius_px: np.ndarray, *,
                cloud_obs: Observation | None = None, min_samples: int = 5) -> np.ndarray:
    """How far each circle's inside stands out of what lies around it (mm; NaN where unknown).

    The median depth of the centre and 16 points at 0.3 and 0.6 of the radius, against that of 32
    points at 1.4 and 1.8 radii (``obs.depth`` or ``cloud_obs`` through the rig). A screw head sits on
    or stands above its part (a countersunk one is flush): -1.5 to +2 mm on rendered drives, measured
    on their true circles and depth. An empty threaded hole goes down: -1.7 to -5.5 mm, 88 % of them
    under -2 mm. The cloud's nearest front-most point in a narrow hole may be its rim, so there a
    hole reads shallower, never deeper.
    """
    xy = np.asarray(center_xy, np.float64).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(radius_px, np.float64), (len(xy),))
    out = np.full(len(xy), np.nan)
    z, _ = _head_depths(obs, xy, r, ((0.0, 1), (0.3, 8), (0.6, 8), (1.4, 16), (1.8, 16)), cloud_obs)
    if z is None:
        return out
    inner, outer = z[:, :17], z[:, 17:]
    ok = (np.isfinite(inner).sum(axis=1) >= min_samples) & (np.isfinite(outer).sum(axis=1) >= min_samples)
    if ok.any():
        out[ok] = (np.nanmedian(outer[ok], axis=1) - np.nanmedian(inner[ok], axis=1)) * 1000.0
    return out


def head_scale_fn(obs: Observation, *, cloud_obs: Observation | None = None, head_height_mm: float = 0.0,
                  use_depth: bool = True) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``(centres, radii) -> (N,)`` mm per px at each head, for :meth:`ScrewDetector.detect`'s ``head_scale``.

    Each head's own scale from ``obs.depth`` or ``cloud_obs`` (:func:`head_scales`, with
    ``use_depth``); where that is unknown, the rig's scale on a plane ``head_height_mm`` above the
    table (NaN without a rig: the detector then keeps the image's scale).
    """
    at = rig_mm_per_px(obs, height_m=head_height_mm / 1000.0)
    fallback = np.nan if at is None else at
    has_depth = use_depth and obs.rig is not None and (
        obs.depth is not None or (cloud_obs is not None and cloud_obs.cloud is not None))

    def head(xy: np.ndarray, r: np.ndarray) -> np.ndarray:
        h = head_scales(obs, xy, r, cloud_obs=cloud_obs) if has_depth else np.full(len(xy), np.nan)
        return np.where(np.isfinite(h), h, fallback)

    return head


def head_relief_fn(obs: Observation, *, cloud_obs: Observation | None = None
                   ) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
    """``(centres, radii) -> (N,)`` :func:`head_relief` for :meth:`ScrewDetector.detect`, or None
    when ``obs`` has neither a depth map nor a cloud with a rig.
    """
    if obs.rig is None or (obs.depth is None and (cloud_obs is None or cloud_obs.cloud is None)):
        return None
    return lambda xy, r: head_relief(obs, xy, r, cloud_obs=cloud_obs)


def nms_circles(center_xy: np.ndarray, radius: np.ndarray, score: np.ndarray, *, iou: float = 0.4,
                same_centre: float = 0.5) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression of circles: box IoU > ``iou`` drops the weaker,
    and so do centres closer than ``same_centre`` times the smaller radius (two screws cannot share a
    centre: a head and the larger ring round it, its washer or boss, overlap by less than ``iou``
    when the ring is 1.6 times as wide, and were reported as two screws of two sizes).
    """
    order = np.argsort(-np.asarray(score), kind="stable")
    if len(order) == 0:
        return order
    xy = np.asarray(center_xy, np.float64).reshape(-1, 2)
    r = np.asarray(radius, np.float64).reshape(-1)
    ov = circle_iou(xy, r, xy, r)
    near = np.linalg.norm(xy[:, None] - xy[None], axis=2) < same_centre * np.minimum(r[:, None], r[None])
    keep: list[int] = []
    alive = np.ones(len(order), bool)
    for i in order:
        if not alive[i]:
            continue
        keep.append(int(i))
        alive &= (ov[i] <= iou) & ~near[i]
    return np.array(keep, np.int64)


def load_typer(paths: str | Sequence[str] | None = None, weights: Sequence[float] | None = None
               ) -> ScrewClassifier | TypeEnsemble | None:
    """The fixed-scale head-type classifier: the weights file(s) ``paths`` (several: a
    :class:`TypeEnsemble` with ``weights``), or None for the shipped ``screw_types`` (None when this
    install has none, and the candidate classifier names the types).
    """
    if paths is None:
        from ..nn.weights import WEIGHTS_DIR

        if not (WEIGHTS_DIR / "screw_types.safetensors").is_file():
            return None
        members = [ScrewClassifier.load(None, name="screw_types")]
    else:
        members = [ScrewClassifier.load(p, name="screw_types") for p in ([paths] if isinstance(paths, str) else paths)]
        if not members:
            raise ModelError("screws.type_weights: an empty list (leave it out for the shipped head-type classifier)")
    if len(members) == 1 and weights is None:
        return members[0]
    return TypeEnsemble(members, weights)


class ScrewDetector:
    """Screws in a photo, with head type, bit and score.

    Args:
        cfg: the screw configuration (Hough settings, thresholds, weights files).
        ensemble: an explicit ensemble (default: the files in ``cfg.weights`` with
            ``cfg.ensemble_weights``, or the shipped model).
        heatmap: an explicit :class:`~reclaim.screws.heatmap.HeatmapProposer` (default: the
            shipped centre heatmap when ``cfg.candidates`` is ``fused`` or ``heatmap``).
        typer: an explicit fixed-scale head-type classifier (default: ``cfg.type_weights`` or the
            shipped ``screw_types`` when ``cfg.type_classifier``); used when the scale is known.
    """

    def __init__(self, cfg: ScrewConfig | None = None, *, ensemble: Ensemble | None = None,
                 heatmap: Any = None, typer: ScrewClassifier | TypeEnsemble | None = None) -> None:
        self.cfg = cfg or ScrewConfig()
        if ensemble is None:
            paths = self.cfg.weights or [None]
            members = [ScrewClassifier.load(p) for p in paths]
            thr = self.cfg.detector_threshold
            if thr is None:
                thr = float(members[0].card.get("threshold", 0.5))
            ensemble = Ensemble(members, self.cfg.ensemble_weights, thr)
        self.ensemble = ensemble
        self.heatmap = heatmap
        if heatmap is None and self.cfg.candidates != "hough":
            from .heatmap import HeatmapProposer

            try:
                self.heatmap = HeatmapProposer.load(self.cfg.heatmap_weights, threshold=self.cfg.heatmap_threshold)
            except ModelError:
                if self.cfg.heatmap_weights is not None or self.cfg.candidates == "heatmap":
                    raise
                self.heatmap = None  # no shipped heatmap in this install: Hough alone
        self.typer = typer
        if typer is None and self.cfg.type_classifier:
            self.typer = load_typer(self.cfg.type_weights, self.cfg.type_ensemble_weights)
        if self.typer is not None and self.typer.window_mm is None:
            raise ModelError(f"{self.typer.path}: not a fixed-scale head-type classifier (its card has no "
                             "input.window_mm)")
        cm = self.cfg.classify_mm_per_px
        if cm is None:
            cm = self.ensemble.members[0].card.get("input", {}).get("mm_per_px")
        self.classify_mm_per_px = float(cm) if cm else None
        self.timings: dict[str, float] = {}

    @property
    def version(self) -> str:
        return (self.ensemble.version + (f"+heatmap:{self.heatmap.version}" if self.heatmap is not None else "")
                + (f"+types:{self.typer.version}" if self.typer is not None else ""))

    def candidates(self, rgb: np.ndarray, *, mm_per_px: float | None = None,
                   roi_xyxy: tuple[float, float, float, float] | None = None) -> Candidates:
        """The candidate circles in full-resolution pixels: Hough, the heatmap's peaks, or both.

        Fused, Hough's circles come first and a heatmap peak overlapping one (box IoU > 0.5) is
        dropped; heatmap peaks outside the device region are dropped too.
        """
        src = self.cfg.candidates if self.heatmap is not None else "hough"
        if src == "hough":
            return find_candidates(rgb, self.cfg, mm_per_px=mm_per_px, roi_xyxy=roi_xyxy)
        hough = None
        roi = roi_xyxy
        if src != "heatmap":  # fused: Hough (OpenCV) runs beside the heatmap (torch), both outside the GIL
            roi = resolve_roi(rgb, self.cfg, roi_xyxy)
            hough = _pool().submit(find_candidates, rgb, self.cfg, mm_per_px=mm_per_px, roi_xyxy=roi)
        try:
            heat = self.heatmap.propose(rgb, mm_per_px=mm_per_px, roi_xyxy=roi)
        finally:
            hough = hough.result() if hough is not None else None
        if roi is not None and len(heat):
            x0, y0, x1, y1 = roi
            inside = ((heat.center_xy[:, 0] >= x0) & (heat.center_xy[:, 0] < x1)
                      & (heat.center_xy[:, 1] >= y0) & (heat.center_xy[:, 1] < y1))
            heat = heat[inside]
        return heat if hough is None else merge_candidates(hough, heat)

    def _crops(self, rgb: np.ndarray, xy: np.ndarray, r: np.ndarray) -> dict[int, np.ndarray]:
        """The circles' crops at every input size the ensemble's members take."""
        margin = self.ensemble.members[0].margin
        sizes = {m.input_size for m in self.ensemble.members}
        return {s: crop_candidates(rgb, xy, r, size=s, margin=margin) for s in sizes}

    def classify_view(self, rgb: np.ndarray, mm_per_px: float | None) -> tuple[np.ndarray, float]:
        """The image the candidate classifier crops from and its size relative to ``rgb``.

        ``rgb`` itself, or, when the scale is known and at least 1.5 x finer than
        :attr:`classify_mm_per_px`, ``rgb`` shrunk by the whole factor ``k`` nearest to their ratio
        (area filter; a whole factor is ~10 x faster than any other), so its crops look like those
        the classifier was trained on.
        """
        cm = self.classify_mm_per_px
        k = round(cm / mm_per_px) if cm and mm_per_px and mm_per_px > 0 else 1
        if k < 2:
            return rgb, 1.0
        H, W = rgb.shape[:2]
        h, w = max(1, H // k), max(1, W // k)
        src = np.ascontiguousarray(rgb[:h * k, :w * k])
        return cv2.resize(src, (w, h), interpolation=cv2.INTER_AREA), 1.0 / k

    def score(self, rgb: np.ndarray, cands: Candidates, *, mm_per_px: float | None = None,
              view: tuple[np.ndarray, float] | None = None) -> Prediction:
        """One batched ensemble pass over the candidates' crops (from ``view``, default
        :meth:`classify_view` of ``rgb``); offsets are in units of the candidates' radii.
        """
        rmm = cands.radius * mm_per_px if mm_per_px else None
        view = view if view is not None else self.classify_view(rgb, mm_per_px)
        return self.ensemble.predict(self._view_crops(view, cands.center_xy, cands.radius), rmm)

    def _view_crops(self, view: tuple[np.ndarray, float], xy: np.ndarray, r: np.ndarray) -> dict[int, np.ndarray]:
        """:meth:`_crops` of circles given in the photo's pixels, from a :meth:`classify_view` of it."""
        img, f = view
        if f != 1.0:  # pixel centres: photo pixel i spans [i - .5, i + .5], i.e. [(i + .5) f - 1, (i + .5) f] there
            xy, r = (np.asarray(xy, np.float64) + 0.5) * f - 0.5, np.asarray(r, np.float64) * f
        return self._crops(img, xy, r)

    def detect(self, rgb: np.ndarray, *, mm_per_px: float | None = None,
               roi_xyxy: tuple[float, float, float, float] | None = None, keep_all: bool = False,
               head_scale: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
               track: np.ndarray | None = None,
               head_relief: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> Entities:
        """Screws in ``rgb`` (H, W, 3 uint8) as :class:`Screw` entities, strongest first.

        Args:
            rgb: the photo.
            mm_per_px: the image scale on the device (from the calibration), None when unknown.
            roi_xyxy: device region (default: ``cfg.roi_xyxy`` or automatic).
            keep_all: also return the candidates below the threshold, labelled ``artefact``.
            head_scale: ``(centres, radii) -> (N,)`` mm per px at each accepted head (NaN: not
                known, ``mm_per_px`` is used), e.g. :func:`head_scales` from a depth map; the head
                type and ``radius_mm`` are read at it.
            track: (K, 3) centres and radii (x, y, r in pixels) of the screws of the previous look:
                a candidate whose refined centre lies within the larger of the two radii of one of
                them is a screw from ``cfg.track_threshold`` on (hysteresis).
            head_relief: ``(centres, radii) -> (N,)`` mm each accepted circle's inside stands out of
                its surroundings (NaN: not known), e.g. :func:`head_relief` from a depth map; one
                more than ``cfg.hole_depth_mm`` down is an empty hole, not a screw.
        """
        t0 = time.perf_counter()
        cands = self.candidates(rgb, mm_per_px=mm_per_px, roi_xyxy=roi_xyxy)
        t1 = time.perf_counter()
        if len(cands) == 0:
            self.timings = {"candidates": t1 - t0, "classify": 0.0}
            return Entities()
        view = self.classify_view(rgb, mm_per_px)
        pred = self.score(rgb, cands, mm_per_px=mm_per_px, view=view)
        t2 = time.perf_counter()
        score = pred.screw_score.copy()
        types = pred.type_probs
        # refine each circle by the regression
        r = cands.radius
        xy = cands.center_xy + pred.offset[:, :2] * r[:, None]
        rr = r * np.exp(np.clip(pred.offset[:, 2], -0.7, 0.7))

        def look_again(idx: np.ndarray) -> Prediction:
            """Crop ``idx`` again on their refined circles: new types, circles moved once more."""
            again = self.score(rgb, Candidates(xy[idx], rr[idx], score[idx], cands.source[idx]),
                               mm_per_px=mm_per_px, view=view)
            types[idx] = again.type_probs
            xy[idx] = xy[idx] + again.offset[:, :2] * rr[idx, None]
            rr[idx] = rr[idx] * np.exp(np.clip(again.offset[:, 2], -0.3, 0.3))
            return again

        # a doubtful candidate is scored again on its refined circle (its first crop may be off the head)
        redo = np.flatnonzero((score < self.ensemble.threshold) & (score >= self.cfg.rescore_from))
        if self.cfg.rescore_from < 1.0 and len(redo):
            score[redo] = look_again(redo).screw_score
        is_screw = score >= self.ensemble.threshold
        if track is not None and len(track) and self.cfg.track_threshold < self.ensemble.threshold:
            tr = np.asarray(track, np.float64).reshape(-1, 3)
            d = np.linalg.norm(xy[:, None, :] - tr[None, :, :2], axis=2)
            near = (d <= np.maximum(rr[:, None], tr[None, :, 2])).any(axis=1)
            is_screw |= near & (score >= self.cfg.track_threshold)
        # second look: the accepted candidates cropped again on their refined circles, so the head
        # type sees a better centre and scale (the sizes of one drive differ by ~15 %)
        acc = np.flatnonzero(is_screw)
        for _ in range(max(0, self.cfg.refine_passes - 1)):
            if not len(acc):
                break
            look_again(acc)
        # an empty threaded hole goes down where a head sits on its part or stands above it
        if head_relief is not None and self.cfg.hole_depth_mm is not None and len(acc):
            rel = np.asarray(head_relief(xy[acc], rr[acc]), np.float64).reshape(-1)
            if rel.shape != (len(acc),):
                raise ValueError(f"head_relief: expected one value per accepted screw ({len(acc)}), found {rel.shape}")
            hole = np.isfinite(rel) & (rel < -self.cfg.hole_depth_mm)
            is_screw[acc[hole]] = False
            acc = acc[~hole]
        typer = self.typer if mm_per_px else None
        # each head's own scale where its depth is known (a lid screw stands ~3 cm nearer the camera
        # than the table the calibration's scale is for)
        scale = np.full(len(xy), float(mm_per_px) if mm_per_px else np.nan)
        if head_scale is not None and mm_per_px and len(acc):
            h = np.asarray(head_scale(xy[acc], rr[acc]), np.float64).reshape(-1)
            if h.shape != (len(acc),):
                raise ValueError(f"head_scale: expected one scale per accepted screw ({len(acc)}), found {h.shape}")
            scale[acc] = np.where(np.isfinite(h) & (h > 0), h, scale[acc])
        # the heads that are reported: one per screw (types are read for these only)
        keep = acc[nms_circles(xy[acc], rr[acc], score[acc])] if len(acc) else acc
        views = self.cfg.type_views
        if len(keep) and (typer is not None or views > 1):
            sc = scale[keep] if mm_per_px else None
            base = self._head_types(rgb, xy[keep], rr[keep], sc, 1, typer, view) if typer is not None else types[keep]
            if views > 1:  # the heads read with less confidence: again, averaged over turned copies
                unsure = base.max(axis=1) < self.cfg.type_views_below
                if self.cfg.type_views_settled and mm_per_px and self.cfg.type_consensus_below > 0:
                    unsure &= ~settled_by_joint(base, rr[keep] * scale[keep], sure=self.cfg.type_views_below,
                                                below=self.cfg.type_consensus_below,
                                                size=self.cfg.type_consensus_size, share=self.cfg.type_consensus_share)
                unsure = np.flatnonzero(unsure)
                if len(unsure):
                    base = base.copy()
                    base[unsure] = self._head_types(rgb, xy[keep][unsure], rr[keep][unsure],
                                                    sc[unsure] if sc is not None else None, views, typer, view)
            types[keep] = base
        if self.cfg.type_consensus_below > 0 and mm_per_px:  # (type_consensus needs three heads itself)
            types[keep] = type_consensus(types[keep], rr[keep] * scale[keep], below=self.cfg.type_consensus_below,
                                         size=self.cfg.type_consensus_size, share=self.cfg.type_consensus_share)
        if keep_all:
            rest = np.flatnonzero(~is_screw)
            keep = np.concatenate([keep, rest[np.argsort(-score[rest], kind="stable")]])
        out = []
        for i in keep:
            k = int(types[i].argmax())
            typed = bool(is_screw[i]) and types[i, k] >= self.cfg.type_threshold
            name = NAMES[k] if typed else None
            out.append(Screw(label="screw" if is_screw[i] else "artefact", score=float(score[i]),
                             center_xy=(float(xy[i, 0]), float(xy[i, 1])), radius_px=float(rr[i]),
                             head_type=name, type_score=float(types[i, k]) if typed else None,
                             bit=bit_for(name), radius_mm=float(rr[i] * scale[i]) if mm_per_px else None))
        self.timings = {"candidates": t1 - t0, "classify": t2 - t1, "n_candidates": float(len(cands))}
        return Entities(out)

    def _head_types(self, rgb: np.ndarray, xy: np.ndarray, rr: np.ndarray, mm_per_px: float | np.ndarray | None,
                    views: int, typer: ScrewClassifier | TypeEnsemble | None, view: tuple[np.ndarray, float]
                    ) -> np.ndarray:
        """Head-type probabilities of refined circles: by the fixed-scale ``typer`` from ``rgb`` (or
        the ensemble, from its ``view`` of it, when None), averaged over ``views`` turned/mirrored
        copies of each crop (one batch); ``mm_per_px`` is the image's scale or one per circle.
        """
        n = len(xy)
        tf = [(k % 4, k >= 4) for k in range(views)]

        def turned(c: np.ndarray) -> np.ndarray:
            if views == 1:
                return c
            return np.ascontiguousarray(np.concatenate([np.rot90(c[:, :, ::-1] if flip else c, k, axes=(1, 2))
                                                        for k, flip in tf]))

        rmm = np.tile(rr * mm_per_px, views) if mm_per_px is not None else None
        if typer is not None:
            p = typer.predict(turned(typer.crops(rgb, xy, rr, mm_per_px)), rmm)
        else:
            p = self.ensemble.predict({s: turned(c) for s, c in self._view_crops(view, xy, rr).items()}, rmm)
        return p.type_probs.reshape(views, n, -1).mean(axis=0)

    def run(self, obs: Observation, cloud_obs: Observation | None = None, *, track: np.ndarray | None = None
            ) -> Entities:
        """The pipeline's call: detect in ``obs.rgb`` with the scale from its rig, the head types read
        at each head's own scale where ``obs.depth`` or ``cloud_obs`` (through the rig) gives its depth,
        elsewhere at the scale ``head_height_mm`` above the table; with that depth, an accepted circle
        whose inside lies more than ``hole_depth_mm`` below its surroundings is an empty hole
        (:func:`head_relief`); ``track``: see :meth:`detect`.
        """
        head = head_scale_fn(obs, cloud_obs=cloud_obs, head_height_mm=self.cfg.head_height_mm)
        return self.detect(obs.rgb, mm_per_px=rig_mm_per_px(obs), head_scale=head, track=track,
                           head_relief=head_relief_fn(obs, cloud_obs=cloud_obs))


def _joint_types(p: np.ndarray, radius_mm: np.ndarray, voter: np.ndarray, *, size: float, min_heads: int
                 ) -> np.ndarray:
    """(N,) the type each non-voting head's joint agrees on, -1 where there is none: at least
    ``min_heads`` other voting heads of its size (radii within ``size``), two thirds of them on one type.
    """
    k = p.argmax(axis=1)
    lr = np.log(np.maximum(np.asarray(radius_mm, np.float64), 1e-6))
    out = np.full(len(p), -1, np.int64)
    for u in np.flatnonzero(~voter):
        near = voter & (np.abs(lr - lr[u]) <= np.log1p(size))
        near[u] = False
        if near.sum() < min_heads:
            continue
        votes = np.bincount(k[near], minlength=p.shape[1])
        t = int(votes.argmax())
        if votes[t] * 3 >= 2 * near.sum():
            out[u] = t
    return out


def settled_by_joint(probs: np.ndarray, radius_mm: np.ndarray, *, sure: float, below: float, size: float,
                     share: float, min_heads: int = 2) -> np.ndarray:
    """(N,) bool: the heads whose type their joint already settles, so more views of them change nothing.

    A head is settled when at least ``min_heads`` other heads of its size (radii within ``size``)
    are read with a confidence of at least ``sure``, two thirds of them agree on a type ``t``, and
    either the head itself is read as ``t`` or :func:`type_consensus` would make it ``t`` (its own
    confidence under ``below`` and its probability for ``t`` at least ``share``).
    """
    p = np.asarray(probs, np.float64)
    if len(p) < min_heads + 1:
        return np.zeros(len(p), bool)
    conf, k = p.max(axis=1), p.argmax(axis=1)
    t = _joint_types(p, radius_mm, conf >= sure, size=size, min_heads=min_heads)
    pt = p[np.arange(len(p)), np.maximum(t, 0)]
    return (t >= 0) & ((t == k) | ((conf < below) & (pt >= share)))


def type_consensus(probs: np.ndarray, radius_mm: np.ndarray, *, below: float, size: float = 0.15,
                   share: float = 0.2, min_heads: int = 2) -> np.ndarray:
    """Head types of one look made consistent: the screws of one joint are one type.

    A head read with a confidence under ``below`` takes the type ``t`` that the confident heads
    (confidence >= ``below``) of its size share (radii within ``size``, at least ``min_heads`` of
    them and two thirds agreeing), where its own probability for ``t`` is at least ``share``: the
    lid's T8 read T9 at 0.56 among seven lid screws read T8 at 0.76-0.99 becomes T8. A head that
    is clearly of another type (its own probability for ``t`` under ``share``) keeps its type.

    Args:
        probs: (N, 12) head-type probabilities of the accepted screws of one image.
        radius_mm: (N,) their radii in mm.
        below: heads under this confidence may follow; heads at or above it vote.
        size: heads whose radii differ by at most this share are of one size.
        share: the least own probability for the shared type that lets a head follow.
        min_heads: the fewest confident heads of its size a head follows.

    Returns:
        (N, 12) probabilities; in a changed head's row ``t`` and its old type swap places, so its
        reported confidence stays its own, low, top probability.
    """
    p = np.array(probs, dtype=np.float64, copy=True)
    n = len(p)
    if n < min_heads + 1:
        return p.astype(probs.dtype, copy=False)
    k = p.argmax(axis=1)
    joint = _joint_types(p, radius_mm, p.max(axis=1) >= below, size=size, min_heads=min_heads)
    for u in np.flatnonzero(joint >= 0):
        t = int(joint[u])
        if t == k[u] or p[u, t] < share:
            continue
        p[u, t], p[u, k[u]] = p[u, k[u]], p[u, t]  # t on top, with the head's own (low) confidence
    return p.astype(probs.dtype, copy=False)
