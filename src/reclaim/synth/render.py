"""Render one synthetic scene: the observation a sensor rig would see and its exact truth.

:func:`render_scene` is the library call: ``render_scene(rng, "hdd") -> (Observation, Scene)``.
:func:`render` returns everything behind it (:class:`Rendered`: the canvas with its height and
owner maps, the layers, the lighting), for tests and writers.

The rig is a top-down RGB camera with a depth sensor registered to it (an RGB-D camera): the
depth map is aligned with the image, and the cloud is the depth map unprojected, sub-sampled
to about ``n_points`` points, in the camera's optical frame (``rig.cloud_frame ==
"monocular"``). The world frame has its origin on the table straight below the camera, z up.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from scipy import ndimage

from ..errors import InputError
from ..scene import Camera, Component, Gap, Observation, Predicate, Rig, Scene, Screw, Transform
from .board import BOARD_SIZE_MM, BOARD_STAGES, build_board
from .gpu import GPU_STAGES, build_gpu, gpu_footprint
from .hdd import HDD_STAGES, Edit, HDDBuild, build_hdd
from .materials import BACKGROUNDS, Lighting, background, random_camera, random_lighting, room_environment, shade
from .scene2d import Canvas, GapRegion, Projector, find_gaps

__all__ = ["Rendered", "render", "render_scene", "camera_and_pose", "FAMILIES", "STAGES", "LIGHTINGS", "SENSORS"]

#: "hdd": hard drives; "gpu": graphics cards; "board": a screw board with every head type and artefact (for the
#: screw classifiers)
FAMILIES = ("hdd", "board", "gpu")
STAGES: dict[str, tuple[str, ...]] = {"hdd": HDD_STAGES, "board": BOARD_STAGES, "gpu": GPU_STAGES}
_BUILDERS = {"hdd": build_hdd, "board": build_board, "gpu": build_gpu}
LIGHTINGS = ("soft", "lamp", "bright")
#: "rgbd": a depth camera registered to the top-down RGB camera; "thesis": the thesis' rig, the
#: RGB camera straight down plus a stereo camera at 45 deg to the tilting table
SENSORS = ("rgbd", "thesis")
CLOUD_FRAME = "monocular"


@dataclass
class Rendered:
    """A rendered scene and everything behind it.

    Attributes:
        observation: what the rig saw (rgb, depth, cloud, rig).
        truth: the exact scene (components, screws and artefacts, gaps, predicates).
        canvas: height map, owner map and layers the outputs come from.
        build: what the device builder drew.
        light: the lighting used.
        clean_depth: (H, W) float32 noise-free depth (m).
        cloud_pixels: (N,) int64 flat pixel index of each cloud point.
        groups: component id -> layer indices that form it.
        screw_layers: screw/artefact id -> layer index (raised ones) or -1 (host artefacts).
        gaps: the cavity regions.
        env: the room environment mirror-like parts reflect.
        stereo: with ``sensor="thesis"``, the cloud look of the stereo camera at 45 deg
            (:mod:`reclaim.synth.stereo`); ``observation`` is then the image look.
    """

    observation: Observation
    truth: Scene
    canvas: Canvas
    build: HDDBuild
    light: Lighting
    clean_depth: np.ndarray
    cloud_pixels: np.ndarray
    groups: dict[str, list[int]] = field(default_factory=dict)
    screw_layers: dict[str, int] = field(default_factory=dict)
    gaps: list[GapRegion] = field(default_factory=list)
    env: np.ndarray | None = None
    stereo: Observation | None = None


def _check(family: str, size: Any, stage: str | None, lighting: str | None, bg: str | None) -> tuple[int, int]:
    if family not in FAMILIES:
        raise InputError(f"family: expected one of {', '.join(FAMILIES)}, found {family!r}")
    try:
        W, H = (int(size[0]), int(size[1]))
    except (TypeError, ValueError, IndexError) as exc:
        raise InputError(f"size: expected (width, height) in pixels, found {size!r}") from exc
    if not (64 <= W <= 20000 and 64 <= H <= 20000):
        raise InputError(f"size: expected width and height between 64 and 20000 px, found {W}x{H}")
    if stage is not None and stage not in STAGES[family]:
        raise InputError(f"stage: expected one of {', '.join(STAGES[family])} for {family}, found {stage!r}")
    if lighting is not None and lighting not in LIGHTINGS:
        raise InputError(f"lighting: expected one of {', '.join(LIGHTINGS)}, found {lighting!r}")
    if bg is not None and bg not in BACKGROUNDS:
        raise InputError(f"background: expected one of {', '.join(BACKGROUNDS)}, found {bg!r}")
    return W, H


def camera_and_pose(rng: np.random.Generator, W: int, H: int, L: float, Wd: float, fill: float) -> Projector:
    z = float(rng.uniform(0.45, 0.8))
    r = rng.random()
    if r < 0.55:
        ang = float(rng.choice([0.0, math.pi]) + rng.normal(0, 0.03))
    elif r < 0.75:
        ang = float(rng.choice([0.5, -0.5]) * math.pi + rng.normal(0, 0.03))
    else:
        ang = float(rng.uniform(-math.pi, math.pi))
    c, s = abs(math.cos(ang)), abs(math.sin(ang))
    ext_x, ext_y = L * c + Wd * s, L * s + Wd * c  # rotated footprint (mm)
    ppm = min(fill * W / ext_x, 0.94 * H / ext_y, 0.96 * W / ext_x)  # at the table
    room_x = max(0.0, (W / ppm - ext_x) / 2 * 0.9)
    room_y = max(0.0, (H / ppm - ext_y) / 2 * 0.9)
    off = (float(rng.uniform(-room_x, room_x)), float(rng.uniform(-room_y, room_y)))
    fx = ppm * 1000.0 * z
    fy = fx * float(rng.uniform(0.999, 1.001))
    return Projector(fx=fx, fy=fy, cx=W / 2.0 + float(rng.normal(0, 0.004 * W)),
                     cy=H / 2.0 + float(rng.normal(0, 0.004 * H)), camera_z_m=z, angle_rad=ang, offset_mm=off,
                     width=W, height=H)


def _rig(proj: Projector) -> Rig:
    cam = Camera(name="monocular", K=proj.camera_matrix(), width=proj.width, height=proj.height)
    # camera axes in the world: x_cam = x_world, y_cam = -y_world, z_cam = -z_world
    M = np.eye(4)
    M[:3, :3] = np.diag([1.0, -1.0, -1.0])
    M[2, 3] = proj.camera_z_m
    return Rig(cameras={"monocular": cam}, transforms=(Transform("world", "monocular", M),),
               rgb_camera="monocular", cloud_frame=CLOUD_FRAME)


def _cam_to_world(p: np.ndarray, proj: Projector) -> np.ndarray:
    q = np.asarray(p, np.float64).reshape(-1, 3)
    return np.stack([q[:, 0], -q[:, 1], proj.camera_z_m - q[:, 2]], axis=1)


def _sensor(rng: np.random.Generator, depth: np.ndarray, canvas: Canvas, *, noise: bool, n_points: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth map and cloud as an RGB-D sensor reports them.

    Noise grows with the square of the distance, reflective parts drop out or scatter, and a
    few sparse outliers appear. Returns (depth with 0 = no reading, cloud (N, 3), pixel index).
    """
    H, W = depth.shape
    proj = canvas.proj
    st = max(1, int(round(math.sqrt(H * W / max(n_points, 1)))))
    ys, xs = np.mgrid[st // 2:H:st, st // 2:W:st]
    flat = (ys * W + xs).ravel().astype(np.int64)
    z = depth.ravel()[flat].astype(np.float64)
    if noise:
        # depth map: correlated noise (upsampled) ~ k z^2, dropouts on mirrors
        k = 1.2e-3
        lh, lw = max(2, H // 8), max(2, W // 8)
        nz = cv2.resize(rng.standard_normal((lh, lw), dtype=np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
        mir = canvas.mirror
        sigma = np.float32(k) * depth * depth * (1.0 + 3.0 * mir)
        d_out = depth + nz * sigma
        holes = cv2.resize((rng.random((lh, lw)) < 0.5).astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST)
        drop = (mir > 0.5) & (holes > 0)
        d_out[drop] = 0.0
        # cloud: per-point noise on top, dropouts, outliers
        zp = d_out.ravel()[flat].astype(np.float64)
        keep = zp > 0
        zp = zp + rng.standard_normal(len(zp)) * k * 0.5 * zp * zp
        out = rng.random(len(zp)) < 0.001
        zp[out] += rng.uniform(-0.05, 0.02, int(out.sum()))
        flat, zp = flat[keep], zp[keep]
        z = zp
        depth = d_out.astype(np.float32)
    u = (flat % W).astype(np.float64) + 0.5
    v = (flat // W).astype(np.float64) + 0.5
    cloud = proj.unproject(u, v, z)
    return depth, cloud, flat


def _components(canvas: Canvas, build: HDDBuild) -> tuple[list[Component], dict[str, list[int]]]:
    groups: dict[str, list[int]] = {}
    order: list[str] = []
    for i in build.layers:
        lay = canvas.layers[i]
        if lay.kind != "component":
            continue
        parent = lay.meta.get("merged_into")
        key = canvas.layers[parent].name if parent is not None else lay.name
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append(i)
    comps = []
    proj = canvas.proj
    H, W = canvas.shape
    # each layer's box in the owner map (its visible top face and the walls it shows)
    boxes = ndimage.find_objects(canvas.owner)
    for key in order:
        idx = groups[key]
        # a part's pixels lie inside its layers' boxes: work on that box only
        have = [boxes[i - 1] for i in idx if i - 1 < len(boxes) and boxes[i - 1] is not None]
        if not have:
            continue
        bx0, by0 = min(b[1].start for b in have), min(b[0].start for b in have)
        bx1, by1 = max(b[1].stop for b in have), max(b[0].stop for b in have)
        own = canvas.owner[by0:by1, bx0:bx1]
        sub = np.isin(own, np.asarray(idx, np.int32)) if len(idx) > 1 else own == idx[0]
        ys, xs = np.nonzero(sub)
        if len(xs) == 0:
            continue
        label = canvas.layers[idx[0]].label
        hmed = float(np.median(canvas.height[by0:by1, bx0:bx1][ys, xs]))
        m = np.zeros((H, W), bool)
        m[by0:by1, bx0:bx1] = sub
        bbox = np.array([xs.min() + bx0, ys.min() + by0, xs.max() + bx0 + 1, ys.max() + by0 + 1], np.float64)
        center = np.array([xs.mean() + bx0 + 0.5, ys.mean() + by0 + 0.5])
        zc = proj.camera_z_m - hmed
        p = proj.unproject(center[:1], center[1:], np.array([zc]))
        comps.append(Component(id=key, label=label, score=1.0, bbox_xyxy=bbox, center_xy=center, mask=m,
                               area_px=int(len(xs)), height_m=hmed, world_xyz=_cam_to_world(p, proj)[0]))
    return comps, groups


def _screws(canvas: Canvas, build: HDDBuild, comp_ids: set[str], groups: dict[str, list[int]]
            ) -> tuple[list[Screw], list[Predicate], dict[str, int], dict[str, str]]:
    proj = canvas.proj
    layer_to_comp = {i: k for k, idx in groups.items() for i in idx}
    screws: list[Screw] = []
    preds: list[Predicate] = []
    where: dict[str, int] = {}
    kinds: dict[str, str] = {}
    H, W = canvas.shape
    for i in build.layers:
        lay = canvas.layers[i]
        if lay.kind not in ("screw", "artefact"):
            continue
        own = canvas.owner[max(0, lay.y0):lay.y0 + lay.height.shape[0], max(0, lay.x0):lay.x0 + lay.height.shape[1]]
        mk = lay.mask[max(0, -lay.y0):max(0, -lay.y0) + own.shape[0], max(0, -lay.x0):max(0, -lay.x0) + own.shape[1]]
        n_all = int(lay.mask.sum())
        if n_all == 0 or int((own[mk] == i).sum()) < 0.6 * n_all:
            continue  # hidden or cut by the image border
        meta = lay.meta
        cx, cy = meta["center_px"]
        zt = proj.camera_z_m - meta["top_h_m"]
        p = proj.unproject(np.array([cx]), np.array([cy]), np.array([zt]))
        wxyz = _cam_to_world(p, proj)[0]
        if lay.kind == "screw":
            s = Screw(id=lay.name, label="screw", score=1.0, center_xy=(cx, cy), radius_px=meta["radius_px"],
                      head_type=meta["head_type"], type_score=1.0, bit=meta["bit"], radius_mm=meta["radius_mm"],
                      world_xyz=wxyz)
            host = build.fastens.get(i)
            if host is not None and layer_to_comp.get(host) in comp_ids:
                preds.append(Predicate(id=f"fastens_{len(preds)}", name="screw_fastens",
                                       args=(s.id, layer_to_comp[host]), value=True,
                                       params={"bit": meta["bit"]}))
        else:
            s = Screw(id=lay.name, label="artefact", score=1.0, center_xy=(cx, cy), radius_px=meta["radius_px"],
                      head_type=None, radius_mm=meta["radius_mm"], world_xyz=wxyz)
            kinds[s.id] = meta["artefact"]
        screws.append(s)
        where[s.id] = i
    host_index = {canvas.layers[i].name: i for i in build.layers}
    for a in build.artefacts:
        cx, cy = a["center_px"]
        ix, iy = int(cx), int(cy)
        hi = host_index.get(a["host_name"])
        r = a["radius_px"]
        if not (0 <= ix < W and 0 <= iy < H) or hi is None:
            continue
        # visible when its host owns the ring just around it (a hole shows what lies below it, so
        # its centre belongs to another layer)
        t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        rx = np.clip((cx + (r + 2) * np.cos(t)).astype(int), 0, W - 1)
        ry = np.clip((cy + (r + 2) * np.sin(t)).astype(int), 0, H - 1)
        if (canvas.owner[ry, rx] == hi).mean() < 0.6:
            continue
        if cx - r < 0 or cy - r < 0 or cx + r > W or cy + r > H:
            continue
        zt = proj.camera_z_m - a["seat_h_m"]
        p = proj.unproject(np.array([cx]), np.array([cy]), np.array([zt]))
        s = Screw(id=a["name"], label="artefact", score=1.0, center_xy=(cx, cy), radius_px=r, head_type=None,
                  radius_mm=a["radius_mm"], world_xyz=_cam_to_world(p, proj)[0])
        screws.append(s)
        where[s.id] = -1
        kinds[s.id] = a["artefact"]
    return screws, preds, where, kinds


def _gaps(regions: list[GapRegion], canvas: Canvas, cloud: np.ndarray, cloud_pixels: np.ndarray) -> list[Gap]:
    proj = canvas.proj
    H, W = canvas.shape
    zc = proj.camera_z_m
    gaps = []
    lab = np.full(H * W, -1, np.int32)
    for k, g in enumerate(regions):
        x0, y0, x1, y1 = g.mask_box
        idx = np.nonzero(g.mask.ravel())[0]
        yy, xx = np.divmod(idx, x1 - x0)
        lab[(yy + y0) * W + (xx + x0)] = k
    pt_lab = lab[cloud_pixels] if len(cloud_pixels) else np.zeros(0, np.int32)
    for k, g in enumerate(regions):
        x0, y0, x1, y1 = g.mask_box
        ys, xs = np.nonzero(g.mask)
        surf = g.surface_m[ys, xs]
        floor = canvas.height[ys + y0, xs + x0]
        u, v = xs + x0 + 0.5, ys + y0 + 0.5
        top = proj.unproject(u, v, zc - surf)
        bot = proj.unproject(u, v, zc - floor)
        both = np.concatenate([top, bot])
        # column by column: numpy's (N, 3).min(0) is ten times slower for the same numbers
        center = np.array([(both[:, i].min() + both[:, i].max()) / 2 for i in range(3)])
        pidx = np.nonzero(pt_lab == k)[0].astype(np.int64)
        centroid = cloud[pidx].mean(0) if len(pidx) else bot.mean(0)
        cnts, _ = cv2.findContours(g.mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cnt = max(cnts, key=cv2.contourArea)
        cnt = cv2.approxPolyDP(cnt, max(1.0, 0.3 * proj.px_per_mm()), True).reshape(-1, 2).astype(np.float64)
        cu, cvv = cnt[:, 0] + x0 + 0.5, cnt[:, 1] + y0 + 0.5
        ci, cj = np.clip(cnt[:, 1].astype(int), 0, g.mask.shape[0] - 1), np.clip(cnt[:, 0].astype(int), 0,
                                                                                 g.mask.shape[1] - 1)
        opening = proj.unproject(cu, cvv, zc - g.surface_m[ci, cj])
        gaps.append(Gap(id=f"gap_{k}", label="gap", score=1.0, center_xyz=center, centroid_xyz=centroid,
                        volume_cm3=g.volume_m3 * 1e6, volume_method="height_map_exact", n_points=len(pidx),
                        depth_m=g.max_depth_m, surface_m=float(zc - np.median(surf)), point_indices=pidx,
                        opening=opening, world_xyz=_cam_to_world(center, proj)[0]))
    return gaps


def _truth_2d(canvas: Canvas, build: HDDBuild, proj: Projector, gap_closing_mm: float) -> tuple:
    """Component masks, screws with their predicates, and the cavities of a built canvas."""
    comps, groups = _components(canvas, build)
    screws, preds, where, kinds = _screws(canvas, build, {c.id for c in comps}, groups)
    regions = find_gaps(canvas.height, proj, closing_mm=gap_closing_mm)
    return comps, groups, screws, preds, where, kinds, regions


def _photo_and_cloud(rng: np.random.Generator, nrng: np.random.Generator, canvas: Canvas, proj: Projector,
                     light: Lighting, env: np.ndarray, clean_depth: np.ndarray, camera_noise: bool,
                     sensor_noise: bool, n_points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The camera's RGB image and the depth sensor's depth map and cloud (with their pixels)."""
    # appearance (the albedo buffer is consumed by shading)
    radiance = shade(canvas.height, canvas.albedo.copy(), canvas.gloss, canvas.mirror, light=light, env=env,
                     px_per_mm=proj.px_per_mm(0.0))
    rgb = random_camera(rng, nrng, radiance, light=light, noisy=camera_noise)
    depth, pts, pix = _sensor(nrng, clean_depth, canvas, noise=sensor_noise, n_points=n_points)
    return rgb, depth, pts, pix


def render(rng: np.random.Generator, family: str = "hdd", *, size: tuple[int, int] = (1382, 986),
           stage: str | None = None, lighting: str | None = None, background_kind: str | None = None,
           form_factor: str | None = None, cloud: bool = True, n_points: int = 150_000,
           sensor_noise: bool = True, camera_noise: bool = True, damage: float = 0.05,
           gap_closing_mm: float = 8.0, edit: Edit | None = None, noise_rng: np.random.Generator | None = None,
           light: Lighting | None = None, env: np.ndarray | None = None, sensor: str = "rgbd",
           walls: bool = True) -> Rendered:
    """Render one scene; see :func:`render_scene` for the arguments.

    ``gap_closing_mm`` is the disc that closes the top envelope into the surface the gaps are
    measured against. The remaining ones serve disassembly sequences
    (:mod:`reclaim.synth.sequence`), where the same drive is rendered again after each step:
    ``edit`` (parts removed, unscrewed or moved; hard drives only, :class:`~reclaim.synth.hdd.Edit`),
    ``noise_rng`` (draws the camera and depth-sensor noise instead of ``rng``: a new photo of
    the same scene), ``light`` and ``env`` (the lighting and room environment to use instead
    of drawing them). ``sensor="thesis"`` adds the thesis' stereo look at 45 deg (``stereo``).

    Returns:
        The observation, the truth and everything behind them.
    """
    W, H = _check(family, size, stage, lighting, background_kind)
    if sensor not in SENSORS:
        raise InputError(f"sensor: expected one of {', '.join(SENSORS)}, found {sensor!r}")
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, found {type(rng).__name__}")
    extra: dict[str, Any] = {}
    if family == "board":
        ff, (L, Wd) = "board", BOARD_SIZE_MM
        fill = float(rng.uniform(0.75, 1.0))
    elif family == "gpu":
        ff, (L, Wd) = gpu_footprint(rng, form_factor)
        fill = float(rng.uniform(0.75, 0.97))
        extra["footprint_mm"] = (L, Wd)
    else:
        ff = form_factor or ("3.5" if rng.random() < 0.8 else "2.5")
        if ff not in ("3.5", "2.5"):
            raise InputError(f"form_factor: expected '3.5' or '2.5', found {ff!r}")
        L, Wd = (147.0, 101.6) if ff == "3.5" else (100.0, 69.85)
        fill = float(rng.uniform(0.7, 0.97) if ff == "3.5" else rng.uniform(0.5, 0.8))
    proj = camera_and_pose(rng, W, H, L, Wd, fill)
    bg = background_kind or str(rng.choice(BACKGROUNDS, p=[0.5, 0.3, 0.2]))
    alb, gl, mr = background(rng, H, W, kind=bg, px_per_mm=proj.px_per_mm(0.0))
    canvas = Canvas(proj, alb, gl, mr)
    builder = _BUILDERS[family]
    if edit is not None and family != "hdd":
        raise InputError(f"edit: disassembly edits are for hard drives, not {family!r}")
    if edit:
        extra["edit"] = edit
    build = builder(canvas, rng, stage=stage, form_factor=ff, damage=damage, **extra)
    if walls:
        canvas.perspective_walls()
    drawn_light, drawn_env = random_lighting(rng, preset=lighting), room_environment(rng)
    light = light if light is not None else drawn_light
    env = env if env is not None else drawn_env
    nrng = noise_rng if noise_rng is not None else rng
    clean_depth = canvas.depth()
    # the 2-D truth (masks, screws, cavities) draws no random numbers: it runs on the second
    # core while the image and the cloud are made (numpy and OpenCV release the GIL)
    with ThreadPoolExecutor(1) as pool:
        truth_2d = pool.submit(_truth_2d, canvas, build, proj, gap_closing_mm)
        rgb, depth, pts, pix = _photo_and_cloud(rng, nrng, canvas, proj, light, env, clean_depth, camera_noise,
                                                sensor_noise, n_points)
        comps, groups, screws, preds, where, kinds, regions = truth_2d.result()
    col = rgb.reshape(-1, 3)[pix]
    gaps = _gaps(regions, canvas, pts, pix)
    rig = _rig(proj)
    meta = {
        "synthetic": True, "family": family, "stage": build.stage, "form_factor": ff, "background": bg,
        "camera_height_m": proj.camera_z_m, "mm_per_px_table": 1.0 / proj.px_per_mm(0.0),
        "device_angle_rad": proj.angle_rad, "device_offset_mm": list(proj.offset_mm),
        "lighting": {"azimuth_rad": light.azimuth_rad, "elevation_rad": light.elevation_rad,
                     "intensity": light.intensity, "kelvin": light.kelvin, "ambient": light.ambient},
        "artefact_kinds": kinds, "layout": _jsonable(build.params), "rig": rig.to_dict(),
    }
    truth = Scene(components=comps, screws=screws, gaps=gaps, predicates=preds, image_size=(H, W),
                  frame=CLOUD_FRAME, metadata=meta)
    obs = Observation(rgb=rgb, cloud=pts if cloud else None, depth=depth,
                      cloud_fields={"rgb": col} if cloud else {}, rig=rig, table_angle_deg=0.0,
                      source={"synth": f"{family}/{build.stage}"},
                      meta={"synthetic": True, "stage": build.stage, "family": family})
    out = Rendered(obs, truth, canvas, build, light, clean_depth, pix if cloud else np.zeros(0, np.int64),
                   groups, where, regions, env)
    if sensor == "thesis":
        from .stereo import thesis_looks

        image_look, out.stereo, gaps = thesis_looks(out, nrng, n_points=n_points, noise=sensor_noise)
        out.observation = image_look
        out.truth = truth.replace(gaps=gaps, frame="stereo", metadata={**meta, "rig": image_look.rig.to_dict()})
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, (np.integer, int)) and not isinstance(x, bool):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def render_scene(rng: np.random.Generator, family: str = "hdd", *, size: tuple[int, int] = (1382, 986),
                 stage: str | None = None, lighting: str | None = None, background: str | None = None,
                 form_factor: str | None = None, cloud: bool = True, n_points: int = 150_000,
                 sensor_noise: bool = True, camera_noise: bool = True, damage: float = 0.05,
                 sensor: str = "rgbd") -> tuple[Observation | list[Observation], Scene]:
    """Render one synthetic scene and its exact truth.

    Every choice (layout, stage, materials, lighting, pose, noise) comes from ``rng``: the same
    seed gives the same bytes.

    Args:
        rng: the random generator, e.g. ``np.random.default_rng(7)``.
        family: device family (``"hdd"``, ``"gpu"`` or ``"board"``).
        size: image (width, height) in pixels.
        stage: disassembly stage (see :data:`STAGES`), random when None.
        lighting: ``"soft"``, ``"lamp"`` or ``"bright"``, random when None.
        background: ``"wood"``, ``"mat"`` or ``"steel"``, random when None.
        form_factor: ``"3.5"`` or ``"2.5"`` for drives, random (mostly 3.5) when None; for
            graphics cards one of :data:`~reclaim.synth.gpu.GPU_FORMS`.
        cloud: compute the point cloud.
        n_points: about this many cloud points.
        sensor_noise: depth noise, dropouts and outliers in the depth map and cloud.
        camera_noise: sensor noise, blur, vignetting and JPEG in the image.
        damage: probability of a damaged or displaced part.
        sensor: ``"rgbd"`` (a depth camera registered to the RGB camera) or ``"thesis"`` (the
            RGB camera straight down and a stereo camera at 45 deg to the tilting table).

    Returns:
        (observation, truth): the image (H, W, 3) uint8, depth (H, W) float32 metres, cloud
        (N, 3) metres in the camera frame and the rig; the truth :class:`~reclaim.scene.Scene`
        with components (11 HDD classes, or the graphics-card classes), screws and artefacts,
        gaps and ``screw_fastens`` predicates, in pixels of this image and the camera frame.
        With ``sensor="thesis"`` the first element is ``[image look, stereo cloud look]`` (what
        :meth:`~reclaim.pipeline.StateEstimator.analyze` takes) and the truth's gaps are in the
        stereo frame.

    Example:
        >>> obs, truth = render_scene(np.random.default_rng(0), size=(320, 228))
        >>> obs.rgb.shape, obs.depth.shape == obs.rgb.shape[:2]
        ((228, 320, 3), True)
    """
    r = render(rng, family, size=size, stage=stage, lighting=lighting, background_kind=background,
               form_factor=form_factor, cloud=cloud, n_points=n_points, sensor_noise=sensor_noise,
               camera_noise=camera_noise, damage=damage, sensor=sensor)
    if sensor == "thesis":
        return [r.observation, r.stereo], r.truth
    return r.observation, r.truth
