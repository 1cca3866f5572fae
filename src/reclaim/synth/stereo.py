"""The thesis' stereo camera as a sensor model for the 2.5D renderer: the cloud look at 45 deg.

The rig is :func:`reclaim.geometry.synthetic.thesis_rig`'s: ``world`` has z up from the table,
origin on the table straight below the monocular camera (the renderer's world frame); the
table turns about the world x axis (joint ``world -> table``, 0 deg = flat, the monocular
look); the stereo pair is mounted at ``mount_deg`` (45) so that it looks at the world origin
along the table normal when the table is tilted to ``mount_deg``, from ``distance_m``; the right
camera sits ``baseline_m`` to the left camera's +x. The rendered height field is fixed in the
``table`` frame (at 0 deg the table frame is the renderer's world frame).

:func:`stereo_look` takes the thesis' cloud look: the table tilted to ``angle_deg`` (default
45: the stereo camera looks along the table normal, so the device is seen face-on and hides
what lies behind its walls by perspective and, for the right camera, by the baseline; with
``angle_deg=0`` the flat table is seen obliquely at 45 deg and tall parts hide a strip behind
them as long as they are tall). The height field's surface points (one per canvas pixel, more
when the canvas is coarser than the stereo image) and its walls (vertical segments at each
height step that faces the camera) are projected into the left camera with a z-buffer at the
stereo resolution; a point the right camera cannot see is dropped (no match). The depth then
gets stereo noise in disparity (``sigma_z = z^2 * sigma_d / (f * b)``: correlated and per-pixel
parts, 1/16 px quantisation), more noise and holes on mirror-like and glossy parts, mixed
("flying") pixels at depth edges, random dropouts and sparse outliers; the table continues
beyond the canvas. The cloud is in the left camera's optical frame (``rig.cloud_frame ==
"stereo"``), each point on the ray through the surface point it measures.

Per-point truth is in ``cloud_fields``: ``"pixel"`` (flat index of the canvas pixel the point
came from, -1 for the table beyond the canvas), ``"artefact"`` (0 measured, 1 outlier, 2 mixed
edge pixel) and ``"rgb"``. :func:`stereo_truth_gaps` recomputes the truth gaps for the stereo
cloud; :func:`thesis_looks` gives the image look and the cloud look that
:meth:`reclaim.pipeline.StateEstimator.analyze` takes, sharing one rig.

    >>> import numpy as np
    >>> from reclaim.synth.render import render
    >>> r = render(np.random.default_rng(0), size=(320, 228), stage="lid_off", cloud=False)
    >>> look = stereo_look(r, np.random.default_rng(1), size=(320, 180), fx=250.0, n_points=5000)
    >>> look.rig.cloud_frame, look.table_angle_deg, look.cloud.shape
    ('stereo', 45.0, (5000, 3))
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from ..geometry.frames import FrameGraph, Joint, state_of
from ..geometry.synthetic import thesis_rig
from ..scene import Camera, Gap, Observation, Rig
from .render import Rendered, _gaps
from .scene2d import Canvas, Projector

__all__ = ["stereo_rig", "stereo_look", "stereo_truth_gaps", "thesis_looks", "STEREO_FRAME"]

STEREO_FRAME = "stereo"
#: height steps smaller than this (m) get no wall points
_WALL_MIN_M = 5e-4
#: most samples along one wall segment
_WALL_MAX_SAMPLES = 128
#: depth edges (m between neighbours) where pixels mix foreground and background, and their share
_EDGE_STEP_M = 3e-3
_EDGE_MIX = 0.15


def _apply(M: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``M`` (4, 4) applied to (N, 3) points (column arithmetic: no BLAS threads for a 3x3)."""
    P = np.asarray(P, np.float64).reshape(-1, 3)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    out = np.empty_like(P)
    for i in range(3):
        out[:, i] = M[i, 0] * x + M[i, 1] * y + M[i, 2] * z + M[i, 3]
    return out


def stereo_rig(proj: Projector, *, mount_deg: float = 45.0, distance_m: float = 0.35, baseline_m: float = 0.06,
               size: tuple[int, int] = (1280, 720), fx: float = 1000.0) -> tuple[Rig, tuple[Joint, ...]]:
    """The thesis rig around a rendered monocular camera: exact, distortion-free cameras.

    The transforms are :func:`~reclaim.geometry.synthetic.thesis_rig`'s (``world <- table``
    joint, ``world <- monocular`` at the render's camera height, ``world <- stereo`` at
    ``mount_deg``, ``stereo <- stereo_right``). Intrinsics are stored in OpenCV's pixel-centre
    convention (what :class:`~reclaim.geometry.PinholeCamera` reads): the monocular camera's
    principal point is the render's (pixel-corner convention) minus half a pixel.

    Args:
        proj: the render's camera (``rendered.canvas.proj``).
        mount_deg: table angle at which the stereo camera looks along the table normal.
        distance_m: distance from the stereo camera to the world origin (on the table).
        baseline_m: stereo baseline (right camera at +x of the left one).
        size: stereo image (width, height) in pixels.
        fx: stereo focal length (px; fy = fx, principal point at the image centre).

    Returns:
        ``(rig, joints)``: the rig (``rgb_camera="monocular"``, ``cloud_frame="stereo"``) and the
        table joint.
    """
    w, h = int(size[0]), int(size[1])
    base, joints = thesis_rig(mono_height_m=proj.camera_z_m, stereo_distance_m=distance_m,
                              stereo_angle_deg=mount_deg, baseline_m=baseline_m,
                              mono_size=(proj.width, proj.height), mono_fx=proj.fx, stereo_size=(w, h),
                              stereo_fx=fx, mono_dist=(0.0,) * 5, stereo_dist=(0.0,) * 5)
    mono = Camera(name="monocular", K=np.array([[proj.fx, 0, proj.cx - 0.5], [0, proj.fy, proj.cy - 0.5],
                                                [0, 0, 1.0]]), width=proj.width, height=proj.height)
    Ks = np.array([[fx, 0, (w - 1) / 2.0], [0, fx, (h - 1) / 2.0], [0, 0, 1.0]])
    cams = {"monocular": mono, "stereo": Camera(name="stereo", K=Ks, width=w, height=h),
            "stereo_right": Camera(name="stereo_right", K=Ks, width=w, height=h)}
    return Rig(cameras=cams, transforms=base.transforms, rgb_camera="monocular", cloud_frame=STEREO_FRAME), joints


def _check(rng: Any, angle_deg: float, mount_deg: float, distance_m: float, baseline_m: float, size: Any,
           fx: float, disparity_noise_px: float, n_points: int | None) -> tuple[int, int]:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, found {type(rng).__name__}")
    try:
        w, h = int(size[0]), int(size[1])
    except (TypeError, ValueError, IndexError) as exc:
        raise InputError(f"size: expected (width, height) in pixels, found {size!r}") from exc
    if not (16 <= w <= 8000 and 16 <= h <= 8000):
        raise InputError(f"size: expected width and height between 16 and 8000 px, found {w}x{h}")
    for name, v in (("distance_m", distance_m), ("baseline_m", baseline_m), ("fx", fx)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name}: expected a finite value > 0, found {v!r}")
    if not (math.isfinite(disparity_noise_px) and disparity_noise_px >= 0):
        raise InputError(f"disparity_noise_px: expected a finite value >= 0, found {disparity_noise_px!r}")
    if not (math.isfinite(angle_deg) and math.isfinite(mount_deg) and abs(angle_deg - mount_deg) < 80):
        raise InputError(f"angle_deg: expected a table angle within 80 deg of the stereo mount ({mount_deg}), "
                         f"found {angle_deg!r}")
    if n_points is not None and n_points < 0:
        raise InputError(f"n_points: expected None (every pixel) or a count >= 0, found {n_points}")
    return w, h


def _surface_samples(canvas: Canvas, s: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) table-frame points of the height field (``s`` x ``s`` per pixel) and their pixel."""
    proj = canvas.proj
    H, W = canvas.shape
    zc = proj.camera_z_m
    if s == 1:
        ys, xs = np.mgrid[0:H, 0:W]
        u, v = xs.ravel() + 0.5, ys.ravel() + 0.5
        pix = np.arange(H * W, dtype=np.int64)
    else:
        sub = (np.arange(s) + 0.5) / s
        ys, xs = np.mgrid[0:H, 0:W]
        u = (xs.ravel()[:, None, None] + sub[None, None, :]).repeat(s, axis=1).ravel()
        v = (ys.ravel()[:, None, None] + sub[None, :, None]).repeat(s, axis=2).ravel()
        pix = np.repeat(np.arange(H * W, dtype=np.int64), s * s)
    h = canvas.height.ravel()[pix].astype(np.float64)
    z = zc - h
    # monocular optical frame (x right, y down, z down) -> table frame at 0 deg (x, -y, height)
    P = np.stack([(u - proj.cx) * z / proj.fx, -(v - proj.cy) * z / proj.fy, h], axis=1)
    return P, pix


def _wall_samples(canvas: Canvas, s: int, cam_table: np.ndarray, to_left_px: Any
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Points on the walls at the height field's steps that face the camera, and their pixel.

    A step between two neighbouring pixels is a wall along the monocular ray through their
    common edge (what the 2.5D model implies); it belongs to the higher pixel. Walls whose
    outward side (towards the lower pixel) faces away from ``cam_table`` (the camera centre,
    table frame) are skipped; each wall gets samples ~1.5 per stereo pixel of its projection.
    """
    proj = canvas.proj
    hgt = canvas.height
    H, W = hgt.shape
    zc = proj.camera_z_m
    parts = []
    # walls between horizontal neighbours (x, x + 1) and vertical neighbours (y, y + 1)
    for axis in (1, 0):
        d = np.diff(hgt, axis=axis)
        ys, xs = np.nonzero(np.abs(d) > _WALL_MIN_M)
        if len(xs) == 0:
            continue
        if axis == 1:
            a, b = ys * W + xs, ys * W + xs + 1
            ub, vb = xs + 1.0, ys + 0.5
        else:
            a, b = ys * W + xs, (ys + 1) * W + xs
            ub, vb = xs + 0.5, ys + 1.0
        ha, hb = hgt.ravel()[a].astype(np.float64), hgt.ravel()[b].astype(np.float64)
        first_high = ha > hb
        owner = np.where(first_high, a, b)
        lo, hi = np.minimum(ha, hb), np.maximum(ha, hb)
        # outward normal (table frame): towards the lower pixel; image +y is table -y
        sign = np.where(first_high, 1.0, -1.0)
        normal = np.zeros((len(xs), 3))
        if axis == 1:
            normal[:, 0] = sign
        else:
            normal[:, 1] = -sign
        zm = zc - 0.5 * (lo + hi)
        mid = np.stack([(ub - proj.cx) * zm / proj.fx, -(vb - proj.cy) * zm / proj.fy, 0.5 * (lo + hi)], axis=1)
        keep = np.einsum("ij,ij->i", normal, cam_table[None, :] - mid) > 0
        if not keep.any():
            continue
        ub, vb, lo, hi, owner = ub[keep], vb[keep], lo[keep], hi[keep], owner[keep]
        if s > 1:  # s positions along the edge
            off = np.tile((np.arange(s) + 0.5) / s - 0.5, len(ub))
            ub, vb = np.repeat(ub, s), np.repeat(vb, s)
            if axis == 1:
                vb = vb + off
            else:
                ub = ub + off
            lo, hi, owner = (np.repeat(x, s) for x in (lo, hi, owner))
        parts.append((ub, vb, lo, hi, owner))
    if not parts:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    ub, vb, lo, hi, owner = (np.concatenate(x) for x in zip(*parts, strict=True))

    def at(hh: np.ndarray, uu: np.ndarray, vv: np.ndarray) -> np.ndarray:
        z = zc - hh
        return np.stack([(uu - proj.cx) * z / proj.fx, -(vv - proj.cy) * z / proj.fy, hh], axis=1)

    # samples per wall from its length in the left image
    top, bot = to_left_px(at(hi, ub, vb)), to_left_px(at(lo, ub, vb))
    length = np.linalg.norm(top - bot, axis=1)
    n = np.clip(np.ceil(1.5 * np.nan_to_num(length, nan=0.0, posinf=0.0)).astype(np.int64) + 1, 2,
                _WALL_MAX_SAMPLES)
    rep = np.repeat(np.arange(len(n)), n)
    k = np.arange(len(rep)) - np.repeat(np.cumsum(n) - n, n)
    t = (k + 0.5) / n[rep]
    hh = lo[rep] + t * (hi[rep] - lo[rep])
    return at(hh, ub[rep], vb[rep]), owner[rep]


def _project(P: np.ndarray, K: np.ndarray, w: int, h: int, *, dx: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel index (-1 outside / behind) and depth of camera-frame points (no distortion),
    for a camera shifted by ``dx`` along x (the right camera of a rectified pair).
    """
    z = P[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * (P[:, 0] - dx) / z + K[0, 2]
        v = K[1, 1] * P[:, 1] / z + K[1, 2]
    iu, iv = np.rint(u), np.rint(v)
    ok = (z > 1e-6) & (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
    q = np.full(len(P), -1, np.int64)
    q[ok] = iv[ok].astype(np.int64) * w + iu[ok].astype(np.int64)
    return q, z


def _zbuffer(q: np.ndarray, z: np.ndarray, n_pix: int) -> tuple[np.ndarray, np.ndarray]:
    """Nearest depth per pixel and the index of a point that has it (-1 where none)."""
    ok = q >= 0
    qi, zi = q[ok], z[ok]
    zb = np.full(n_pix, np.inf)
    np.minimum.at(zb, qi, zi)
    win = zi <= zb[qi]
    idx = np.full(n_pix, -1, np.int64)
    idx[qi[win]] = np.nonzero(ok)[0][win]
    return zb, idx


def _colours(rendered: Rendered | Canvas) -> np.ndarray:
    if isinstance(rendered, Canvas):
        return np.clip(np.rint(rendered.albedo.reshape(-1, 3) * 255.0), 0, 255).astype(np.uint8)
    if rendered.observation.rgb is not None:
        return rendered.observation.rgb.reshape(-1, 3)
    return _colours(rendered.canvas)


def stereo_look(rendered: Rendered | Canvas, rng: np.random.Generator, *, angle_deg: float = 45.0,
                mount_deg: float = 45.0, distance_m: float = 0.35, baseline_m: float = 0.06,
                size: tuple[int, int] = (1280, 720), fx: float = 1000.0, disparity_noise_px: float = 0.2,
                noise: bool = True, n_points: int | None = 150_000, outlier_rate: float = 0.001,
                dropout_rate: float = 0.01, extend_table: bool = True) -> Observation:
    """The cloud look of the thesis' stereo camera at a rendered scene.

    Args:
        rendered: a render (:func:`reclaim.synth.render.render`; ``cloud=False`` is enough) or a
            bare :class:`~reclaim.synth.scene2d.Canvas` (colours from its albedo).
        rng: draws the noise, dropouts, outliers and the sub-sample.
        angle_deg: table angle of the look (thesis 45; 0 = flat table seen obliquely).
        mount_deg: table angle at which the stereo camera looks along the table normal.
        distance_m: distance from the stereo camera to the world origin on the table (m).
        baseline_m: stereo baseline (m).
        size: stereo image (width, height) in pixels.
        fx: stereo focal length (px).
        disparity_noise_px: disparity noise sigma_d (px); depth noise is ``z^2 sigma_d / (f b)``.
        noise: add noise, holes, dropouts, mixed edge pixels and outliers (False: exact depths of
            the points both cameras see).
        n_points: sub-sample to at most this many points (None: every valid pixel).
        outlier_rate: share of sparse outliers (depth off by -50 .. +20 mm).
        dropout_rate: share of random dropouts (failed matches).
        extend_table: the table continues beyond the canvas (points with ``pixel == -1``).

    Returns:
        The look: ``cloud`` (N, 3) float64 metres in the left stereo camera's optical frame,
        ``cloud_fields`` ``"pixel"`` (N,) int64, ``"artefact"`` (N,) uint8 and ``"rgb"``
        (N, 3) uint8, the rig (:func:`stereo_rig`), ``table_angle_deg=angle_deg``.
    """
    w, h = _check(rng, angle_deg, mount_deg, distance_m, baseline_m, size, fx, disparity_noise_px, n_points)
    canvas = rendered if isinstance(rendered, Canvas) else rendered.canvas
    proj = canvas.proj
    H, W = canvas.shape
    rig, joints = stereo_rig(proj, mount_deg=mount_deg, distance_m=distance_m, baseline_m=baseline_m,
                             size=(w, h), fx=fx)
    graph = FrameGraph.from_rig(rig, joints=joints)
    st = state_of(angle_deg)
    S_T = graph.lookup(STEREO_FRAME, "table", state=st)  # table -> left camera
    cam_table = graph.lookup("table", STEREO_FRAME, state=st)[:3, 3]
    K = rig.cameras[STEREO_FRAME].K
    n_pix = w * h

    # samples: enough that each stereo pixel of a surface facing the camera gets one or more
    canvas_mm = 1.0 / proj.px_per_mm(0.0)
    stereo_mm = 1000.0 * max(distance_m - 0.03, 0.05) / fx
    s = int(np.clip(math.ceil(1.5 * canvas_mm / stereo_mm - 1e-9), 1, 4))
    P_t, pix = _surface_samples(canvas, s)

    def to_left_px(Pt: np.ndarray) -> np.ndarray:
        Pc = _apply(S_T, Pt)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.stack([K[0, 0] * Pc[:, 0] / Pc[:, 2], K[1, 1] * Pc[:, 1] / Pc[:, 2]], axis=1)

    Pw_t, wpix = _wall_samples(canvas, s, cam_table, to_left_px)
    P_t = np.concatenate([P_t, Pw_t])
    pix = np.concatenate([pix, wpix])
    del Pw_t, wpix

    # left z-buffer; the right camera must see the winner too
    P_s = _apply(S_T, P_t)
    del P_t
    q, z = _project(P_s, K, w, h)
    _, win = _zbuffer(q, z, n_pix)
    qr, zr = _project(P_s, K, w, h, dx=baseline_m)
    zbuf_r, _ = _zbuffer(qr, zr, n_pix)
    has = win >= 0
    wi = win[has]
    qw, zw = qr[wi], zr[wi]
    seen_r = qw >= 0  # inside the right image, and not behind what the right camera sees there
    seen_r[seen_r] = zw[seen_r] <= zbuf_r[qw[seen_r]] + 1.5e-3 + 3.0 * zw[seen_r] / fx
    valid = np.zeros(n_pix, bool)
    valid[np.flatnonzero(has)[seen_r]] = True
    pt_map = np.zeros((n_pix, 3))
    pt_map[valid] = P_s[win[valid]]
    pix_map = np.full(n_pix, -1, np.int64)
    pix_map[valid] = pix[win[valid]]
    del P_s, q, z, qr, zr

    if extend_table:  # rays that meet the table outside the canvas
        todo = np.flatnonzero(~has)
        if len(todo):
            iv, iu = np.divmod(todo, w)
            rays = np.stack([(iu - K[0, 2]) / K[0, 0], (iv - K[1, 2]) / K[1, 1], np.ones(len(todo))], axis=1)
            nrm, org = S_T[:3, 2], S_T[:3, 3]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (nrm @ org) / (rays @ nrm)
            hit = rays * t[:, None]
            T_S = graph.lookup("table", STEREO_FRAME, state=st)
            ht = _apply(T_S, hit)
            zc = proj.camera_z_m
            uc = proj.cx + proj.fx * ht[:, 0] / zc
            vc = proj.cy - proj.fy * ht[:, 1] / zc
            out = np.isfinite(t) & (t > 0) & ~((uc >= 0) & (uc < W) & (vc >= 0) & (vc < H))
            valid[todo[out]] = True
            pt_map[todo[out]] = hit[out]

    z_clean = pt_map[:, 2]
    artefact = np.zeros(n_pix, np.uint8)
    z_out = z_clean.copy()
    if noise:
        mirror = np.zeros(n_pix, np.float32)
        gloss = np.zeros(n_pix, np.float32)
        inside = pix_map >= 0
        mirror[inside] = canvas.mirror.ravel()[pix_map[inside]]
        gloss[inside] = canvas.gloss.ravel()[pix_map[inside]]
        fb = fx * baseline_m
        with np.errstate(divide="ignore", invalid="ignore"):
            disp = np.where(valid, fb / z_clean, 0.0)
        # correlated (matching window) and per-pixel disparity noise, unit variance overall
        lh, lw = max(2, h // 12), max(2, w // 12)
        corr = cv2.resize(rng.standard_normal((lh, lw)).astype(np.float32), (w, h),
                          interpolation=cv2.INTER_LINEAR).ravel().astype(np.float64)
        corr /= max(float(corr.std()), 1e-9)
        white = rng.standard_normal(n_pix)
        factor = 1.0 + 3.0 * mirror + 1.0 * gloss
        disp = disp + disparity_noise_px * factor * (0.6 * corr + 0.8 * white)
        disp = np.round(disp * 16.0) / 16.0  # SGBM's sub-pixel steps
        # holes: patches of mirror-like parts, glossy speckle, failed matches
        ph, pw = max(2, h // 10), max(2, w // 10)
        patches = cv2.resize((rng.random((ph, pw)) < 0.5).astype(np.uint8), (w, h),
                             interpolation=cv2.INTER_NEAREST).ravel() > 0
        drop = ((mirror > 0.5) & patches) | (rng.random(n_pix) < dropout_rate + 0.1 * gloss) | (disp <= 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            z_out = np.where(valid & ~drop, fb / disp, 0.0)
        valid &= ~drop
        # mixed pixels at depth edges: somewhere between the near and the far side
        zm = np.where(valid, z_clean, np.nan).reshape(h, w).astype(np.float32)
        near = cv2.erode(np.nan_to_num(zm, nan=np.inf), np.ones((3, 3), np.uint8)).ravel()
        far = cv2.dilate(np.nan_to_num(zm, nan=0.0), np.ones((3, 3), np.uint8)).ravel()
        edge = valid & np.isfinite(near) & (far - near > _EDGE_STEP_M) & (rng.random(n_pix) < _EDGE_MIX)
        z_out[edge] = near[edge] + rng.random(int(edge.sum())) * (far[edge] - near[edge])
        artefact[edge] = 2
        out = valid & (rng.random(n_pix) < outlier_rate)
        z_out[out] += rng.uniform(-0.05, 0.02, int(out.sum()))
        artefact[out] = 1
        valid &= z_out > 0.01

    sel = np.flatnonzero(valid)
    if n_points is not None and len(sel) > n_points:
        sel = np.sort(rng.choice(sel, size=n_points, replace=False))
    cloud = pt_map[sel] * (z_out[sel] / z_clean[sel])[:, None]
    pixel = pix_map[sel]
    colours = _colours(rendered)
    rgb = np.empty((len(sel), 3), np.uint8)
    own = pixel >= 0
    rgb[own] = colours[pixel[own]]
    if (~own).any():
        table = canvas.owner.ravel() == 0
        rgb[~own] = np.median(colours[table], axis=0).astype(np.uint8) if table.any() else 128
    meta: dict[str, Any] = {"synthetic": True, "sensor": "stereo", "stereo_size": [w, h],
                            "mount_deg": float(mount_deg), "distance_m": float(distance_m),
                            "baseline_m": float(baseline_m), "disparity_noise_px": float(disparity_noise_px),
                            "n_valid_px": int(valid.sum())}
    src = {} if isinstance(rendered, Canvas) else dict(rendered.observation.source)
    if src:
        src = {k: f"{v}/stereo" for k, v in src.items()}
    return Observation(cloud=cloud, cloud_fields={"rgb": rgb, "pixel": pixel, "artefact": artefact[sel]},
                       rig=rig, table_angle_deg=float(angle_deg), source=src, meta=meta)


def stereo_truth_gaps(rendered: Rendered, look: Observation) -> list[Gap]:
    """The render's truth gaps, measured in a stereo look's cloud and frame.

    Point indices are the look's points whose canvas pixel lies in the gap (outliers and mixed
    edge pixels left out); ``center_xyz``, ``centroid_xyz`` and ``opening`` are in the look's
    cloud frame at its table angle, ``surface_m`` is the opening's mean depth along its z axis;
    volume, depth and ``world_xyz`` (world frame at 0 deg, the pipeline's) are the render's.
    """
    if look.cloud is None or look.rig is None or "pixel" not in look.cloud_fields:
        raise InputError("stereo_truth_gaps: expected a look from stereo_look (cloud, rig and the "
                         "'pixel' field)")
    from ..geometry import Projector as RigProjector

    rp = RigProjector.from_rig(look.rig)
    frame, angle = look.rig.cloud_frame, look.table_angle_deg
    to_mono = rp.relate("monocular", frame, target_angle=0.0, source_angle=angle)
    to_look = rp.relate(frame, "monocular", target_angle=angle, source_angle=0.0)
    pixel = np.asarray(look.cloud_fields["pixel"], np.int64)
    art = look.cloud_fields.get("artefact")
    ok = pixel >= 0
    if art is not None:
        ok &= np.asarray(art) == 0
    vidx = np.flatnonzero(ok)
    # the render measures its gaps in its monocular camera frame (the table flat)
    mono = _apply(to_mono, look.cloud[vidx])
    gaps = _gaps(rendered.gaps, rendered.canvas, mono, pixel[vidx])
    out = []
    for g in gaps:
        pi = vidx[g.point_indices]
        opening = _apply(to_look, g.opening) if len(g.opening) else g.opening
        out.append(g.replace(center_xyz=_apply(to_look, g.center_xyz[None])[0],
                             centroid_xyz=_apply(to_look, g.centroid_xyz[None])[0], opening=opening,
                             point_indices=pi, n_points=len(pi),
                             surface_m=float(opening[:, 2].mean()) if len(opening) else g.surface_m))
    return out


def thesis_looks(rendered: Rendered, rng: np.random.Generator, **kw: Any
                 ) -> tuple[Observation, Observation, list[Gap]]:
    """The thesis' two looks at a render, sharing one rig, and the truth gaps of the cloud look.

    Args:
        rendered: the render.
        rng: noise generator of the stereo look.
        **kw: :func:`stereo_look` options.

    Returns:
        ``(image_look, cloud_look, gaps)``: the image look is the render's RGB image and
        registered depth map with the table flat (0 deg) and no cloud; the cloud look is
        :func:`stereo_look`'s; the gaps are :func:`stereo_truth_gaps`'.
    """
    look = stereo_look(rendered, rng, **kw)
    obs = rendered.observation
    image = Observation(rgb=obs.rgb, depth=obs.depth, rig=look.rig, timestamp=obs.timestamp, table_angle_deg=0.0,
                        source=dict(obs.source), meta=dict(obs.meta))
    return image, look, stereo_truth_gaps(rendered, look)
