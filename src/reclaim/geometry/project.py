"""Pixel projection: image pixels to the world (through depth, a cloud or the table plane),
on into another camera, and back; and a whole :class:`~reclaim.scene.Scene` in one call.

A :class:`Projector` holds the frame graph and the cameras. Points that lie on the table move
with it: a screw seen by the monocular camera with the table flat (0 deg) is seen by the stereo
camera with the table tilted (45 deg); :meth:`Projector.relate` maps between frames at two
table states through the ``carry`` frame (``"table"``) the point is fixed in.

World coordinates are given at one table state (``world_angle_deg``, by default the
monocular view's).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import CalibrationError, ShapeError
from ..scene import Camera, Entities, Rig, Scene
from .camera import PinholeCamera, as_points
from .frames import TABLE_ANGLE, FrameGraph, Joint

__all__ = ["Projector", "Lifted", "project_scene"]

SOURCES = ("depth", "cloud", "plane", "none")


def _state(angle: float | None) -> dict[str, float] | None:
    return None if angle is None else {TABLE_ANGLE: float(angle)}


def _apply(M: np.ndarray, P: np.ndarray) -> np.ndarray:
    return P @ M[:3, :3].T + M[:3, 3]


@dataclass(frozen=True)
class Lifted:
    """Pixels lifted to 3-D.

    Attributes:
        points: (N, 3) points in the requested frame (m); NaN where nothing was found.
        camera_points: (N, 3) the same points in the camera frame.
        source: (N,) where each depth came from: ``"depth"``, ``"cloud"``, ``"plane"`` or
            ``"none"``.
    """

    points: np.ndarray
    camera_points: np.ndarray
    source: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


class Projector:
    """Cameras plus a frame graph: pixel <-> world <-> other camera.

    Args:
        graph: the frame graph (with ``world`` and, for the table plane, ``table``).
        cameras: calibrated cameras by frame name.
        world: name of the world frame (z up from the table).
        table: frame of the table surface (its z = 0 plane); without it the world z = 0 plane
            is the table.
        carry: frame points are fixed in when the table state changes (``"table"``); ignored
            if the graph lacks it.
    """

    def __init__(self, graph: FrameGraph, cameras: Mapping[str, PinholeCamera], *,
                 world: str = "world", table: str = "table", carry: str = "table") -> None:
        self.graph = graph
        self.cameras = dict(cameras)
        # while ``_keep_projected`` (project_scene's lifts, which share one cloud), the cloud
        # projected into the camera is kept for the next lift
        self._keep_projected = False
        self._projected: tuple[tuple, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.world = world
        self.table = table if table in graph else world
        self.carry = carry if carry in graph else None
        for name in self.cameras:
            if name not in graph:
                graph.add_frame(name)

    @classmethod
    def from_rig(cls, rig: Rig, *, joints: Iterable[Joint] = (), **kw: Any) -> Projector:
        """Build from a stored rig (see :meth:`FrameGraph.from_rig`)."""
        cams = {k: PinholeCamera.from_camera(c) for k, c in rig.cameras.items()}
        return cls(FrameGraph.from_rig(rig, joints=joints), cams, **kw)

    @classmethod
    def rgbd(cls, camera: PinholeCamera | Camera, world_T_camera: Any, *,
             world: str = "world") -> Projector:
        """One RGB-D sensor (colour + aligned depth): the camera placed in the world.

        Lift its pixels with ``lift(px, name, depth_map=depth)``; its cloud comes from
        :func:`reclaim.io.clouds.depth_to_cloud` in the same camera frame.
        """
        cam = camera if isinstance(camera, PinholeCamera) else PinholeCamera.from_camera(camera)
        g = FrameGraph()
        g.add(world, cam.name, world_T_camera)
        return cls(g, {cam.name: cam}, world=world)

    def camera(self, name: str) -> PinholeCamera:
        try:
            return self.cameras[name]
        except KeyError:
            raise CalibrationError(f"unknown camera {name!r}; the rig has "
                                   f"{', '.join(sorted(self.cameras)) or 'no cameras'}") from None

    # -- transforms -----------------------------------------------------------------------
    def relate(self, target: str, source: str, *, target_angle: float | None = None,
               source_angle: float | None = None) -> np.ndarray:
        """``target_T_source`` for points fixed on the table (the carry frame).

        With one angle (or equal angles) this is the plain lookup at that state; with two,
        points go ``source --(source_angle)--> carry --(target_angle)--> target``.
        """
        if target_angle is None:
            target_angle = source_angle
        if source_angle is None:
            source_angle = target_angle
        if self.carry is not None and target_angle != source_angle:
            return self.graph.lookup_across(target, _state(target_angle), source,
                                            _state(source_angle), via=self.carry)
        return self.graph.lookup(target, source, state=_state(source_angle))

    # -- pixel -> 3-D ---------------------------------------------------------------------
    def lift(self, pixels: Any, camera: str, *, angle_deg: float | None = None,
             depth: Any = None, depth_map: np.ndarray | None = None,
             cloud: np.ndarray | None = None, cloud_frame: str | None = None,
             cloud_angle_deg: float | None = None, plane_height_m: Any = 0.0,
             max_px: float = 2.0, frame: str | None = None,
             frame_angle_deg: float | None = None) -> Lifted:
        """3-D points of pixels of one camera.

        For each pixel the depth comes from, in order: ``depth`` (given per pixel), the
        ``depth_map`` at that pixel (aligned with this camera's image), the nearest (in the
        image, within ``max_px``, front-most) point of ``cloud``, and finally the table plane
        raised by ``plane_height_m``.

        Args:
            pixels: (N, 2) pixels of the camera's raw image.
            camera: camera frame name.
            angle_deg: table angle when the image was taken.
            depth: scalar or (N,) z depth (m) per pixel; NaN = unknown.
            depth_map: (H, W) z depth (m) aligned with the image; 0 / NaN = none.
            cloud: (M, 3) points (m) in ``cloud_frame``.
            cloud_frame: frame of the cloud (default: the camera's).
            cloud_angle_deg: table angle when the cloud was taken (default ``angle_deg``).
            plane_height_m: scalar or (N,) height above the table plane for the fallback.
            max_px: largest image distance from a pixel to a cloud point used for it.
            frame: frame of the result (default the world frame).
            frame_angle_deg: table state of the result frame (default ``angle_deg``).
        """
        cam = self.camera(camera)
        uv = as_points(pixels, "pixels", 2)
        n = len(uv)
        z = np.full(n, np.nan)
        src = np.full(n, "none", dtype=object)
        if depth is not None:
            dz = np.broadcast_to(np.asarray(depth, np.float64), (n,)) if np.ndim(depth) == 0 \
                else np.asarray(depth, np.float64).ravel()
            if dz.shape != (n,):
                raise ShapeError("depth", f"a scalar or ({n},) values", np.shape(depth))
            ok = np.isfinite(dz) & (dz > 0)
            z[ok], src[ok] = dz[ok], "depth"
        if depth_map is not None:
            z, src = self._from_depth_map(uv, cam, depth_map, z, src)
        if cloud is not None:
            z, src = self._from_cloud(uv, cam, cloud, cloud_frame or camera, angle_deg,
                                      cloud_angle_deg, max_px, z, src)
        P = cam.unproject(uv, z)
        todo = ~np.isfinite(z)
        if todo.any():
            h = np.broadcast_to(np.asarray(plane_height_m, np.float64), (n,)) \
                if np.ndim(plane_height_m) == 0 else np.asarray(plane_height_m, np.float64).ravel()
            if h.shape != (n,):
                raise ShapeError("plane_height_m", f"a scalar or ({n},) values", np.shape(plane_height_m))
            h = np.nan_to_num(h, nan=0.0)
            M = self.relate(camera, self.table, target_angle=angle_deg, source_angle=angle_deg)
            normal = M[:3, :3] @ np.array([0.0, 0.0, 1.0])
            rays = cam.rays(uv[todo])
            # plane: normal . X = normal . (t + h * normal) in the camera frame
            offs = normal @ M[:3, 3] + h[todo]
            denom = rays @ normal
            with np.errstate(divide="ignore", invalid="ignore"):
                t = offs / denom
            t = np.where((np.abs(denom) > 1e-12) & (t > 0), t, np.nan)
            hit = rays * t[:, None]
            P[todo] = hit
            src[np.flatnonzero(todo)[np.isfinite(t)]] = "plane"
        out_frame = frame or self.world
        W = self.relate(out_frame, camera, target_angle=frame_angle_deg, source_angle=angle_deg)
        return Lifted(_apply(W, P), P, src.astype(str))

    def _from_depth_map(self, uv, cam, depth_map, z, src):
        D = np.asarray(depth_map, np.float64)
        if D.ndim != 2 or D.shape != (cam.height, cam.width):
            raise ShapeError("depth_map", f"an (H, W) map of {cam.height}x{cam.width} (camera "
                             f"{cam.name!r})", D.shape)
        todo = ~np.isfinite(z)
        with np.errstate(invalid="ignore"):
            xi = np.rint(uv[:, 0])
            yi = np.rint(uv[:, 1])
            inside = todo & np.isfinite(xi) & np.isfinite(yi) & (xi >= 0) & (yi >= 0) & \
                (xi < cam.width) & (yi < cam.height)
        vals = np.full(len(uv), np.nan)
        vals[inside] = D[yi[inside].astype(int), xi[inside].astype(int)]
        ok = inside & np.isfinite(vals) & (vals > 0)
        z = z.copy()
        z[ok], src[ok] = vals[ok], "depth"
        return z, src

    def _from_cloud(self, uv, cam, cloud, cloud_frame, angle, cloud_angle, max_px, z, src):
        from scipy.spatial import cKDTree

        C = as_points(cloud, "cloud", 3)
        todo = ~np.isfinite(z)
        if not todo.any() or len(C) == 0:
            return z, src
        key = (cam.name, cloud_frame, angle, cloud_angle, C.shape)
        if self._keep_projected and self._projected is not None and self._projected[0] == key \
                and self._projected[1] is C:
            Pc, px = self._projected[2], self._projected[3]
        else:
            M = self.relate(cam.name, cloud_frame, target_angle=angle, source_angle=cloud_angle)
            Pc = _apply(M, C)
            Pc = Pc[np.isfinite(Pc[:, 0]) & np.isfinite(Pc[:, 1]) & np.isfinite(Pc[:, 2]) & (Pc[:, 2] > 0)]
            px = cam.project(Pc)
            inside = cam.in_image(px)
            Pc, px = Pc[inside], px[inside]
            self._projected = (key, C, Pc, px) if self._keep_projected else None
        q = uv[todo]
        lo, hi = np.nanmin(q, axis=0) - max_px, np.nanmax(q, axis=0) + max_px
        # only the points near the queried pixels go into the tree (a few screws: a few hundred
        # points of 150,000)
        good = (px[:, 0] >= lo[0]) & (px[:, 1] >= lo[1]) & (px[:, 0] <= hi[0]) & (px[:, 1] <= hi[1])
        Pc, px = Pc[good], px[good]
        if len(Pc) == 0:
            return z, src
        k = min(16, len(Pc))
        dist, idx = cKDTree(px).query(uv[todo], k=k, distance_upper_bound=max_px)
        dist, idx = dist.reshape(len(dist), -1), idx.reshape(len(idx), -1)
        valid = np.isfinite(dist)
        depth = np.where(valid, Pc[np.minimum(idx, len(Pc) - 1), 2], np.inf)
        best = depth.min(axis=1)
        found = np.isfinite(best)
        rows = np.flatnonzero(todo)[found]
        z = z.copy()
        z[rows], src[rows] = best[found], "cloud"
        return z, src

    # -- 3-D -> pixel ---------------------------------------------------------------------
    def to_pixels(self, points: Any, camera: str, *, angle_deg: float | None = None,
                  frame: str | None = None, frame_angle_deg: float | None = None) -> np.ndarray:
        """Pixels in a camera's raw image of (N, 3) points given in ``frame`` (default world).

        Args:
            points: (N, 3) points in metres.
            camera: camera frame name.
            angle_deg: table angle of the camera's view.
            frame: frame of the points (default the world frame).
            frame_angle_deg: table state the points are given at (default ``angle_deg``).

        Returns:
            (N, 2) pixels; NaN behind the camera.
        """
        cam = self.camera(camera)
        M = self.relate(camera, frame or self.world, target_angle=angle_deg,
                        source_angle=frame_angle_deg)
        return cam.project(_apply(M, as_points(points, "points", 3)))

    def pixel_to_pixel(self, pixels: Any, source: str, target: str, *,
                       source_angle_deg: float | None = None,
                       target_angle_deg: float | None = None, **lift_kw: Any) -> np.ndarray:
        """Pixels of ``source`` camera to pixels of ``target`` camera via 3-D (see :meth:`lift`)."""
        L = self.lift(pixels, source, angle_deg=source_angle_deg, frame=target,
                      frame_angle_deg=target_angle_deg, **lift_kw)
        return self.camera(target).project(L.points)


def project_scene(scene: Scene, rig: Rig | Projector, *, joints: Iterable[Joint] = (),
                  depth_map: np.ndarray | None = None, cloud: np.ndarray | None = None,
                  image_angle_deg: float | None = 0.0, cloud_angle_deg: float | None = None,
                  world_angle_deg: float | None = None, camera: str | None = None,
                  cloud_frame: str | None = None, max_px: float = 2.0) -> Scene:
    """Fill the world geometry of a scene's entities (returns a new Scene).

    Screws (``center_xy``), components (``center_xy``; the table-plane fallback is raised by
    ``height_m``) and wire cut points (``cut_points_xy``) are lifted from the RGB camera's
    image through the depth map, the cloud or the table plane; gaps (``center_xyz``, in the
    cloud frame) are transformed. Entities whose point cannot be placed keep ``None``.

    Args:
        scene: the scene with pixel / cloud-frame geometry.
        rig: the rig (or a ready :class:`Projector`).
        joints: joint parameters for table-angle transforms (see :meth:`FrameGraph.from_rig`).
        depth_map: (H, W) z depth (m) aligned with the RGB image.
        cloud: (M, 3) cloud (m) in ``cloud_frame``.
        image_angle_deg: table angle when the image was taken.
        cloud_angle_deg: table angle when the cloud was taken (default ``image_angle_deg``).
        world_angle_deg: table state at which world coordinates are given (default
            ``image_angle_deg``).
        camera: camera of the image (default ``rig.rgb_camera``).
        cloud_frame: frame of the cloud and gaps (default ``rig.cloud_frame``).
        max_px: see :meth:`Projector.lift`.
    """
    if isinstance(rig, Projector):
        proj = rig
        camera = camera or next(iter(proj.cameras), "monocular")
        cloud_frame = cloud_frame or camera
    else:
        proj = Projector.from_rig(rig, joints=joints)
        camera = camera or rig.rgb_camera
        cloud_frame = cloud_frame or rig.cloud_frame
    if cloud_angle_deg is None:
        cloud_angle_deg = image_angle_deg
    if world_angle_deg is None:
        world_angle_deg = image_angle_deg
    kw = {"angle_deg": image_angle_deg, "depth_map": depth_map, "cloud": cloud,
          "cloud_frame": cloud_frame, "cloud_angle_deg": cloud_angle_deg, "max_px": max_px,
          "frame_angle_deg": world_angle_deg}

    def lifted(px: np.ndarray, heights: Any = 0.0) -> np.ndarray:
        if len(px) == 0:
            return np.zeros((0, 3))
        return proj.lift(px, camera, plane_height_m=heights, **kw).points

    out: dict[str, Entities] = {}
    proj._keep_projected = True
    try:
        _lift_entities(scene, out, lifted, depth_map)
    finally:
        proj._keep_projected, proj._projected = False, None
    if len(scene.gaps):
        M = proj.relate(proj.world, cloud_frame, target_angle=world_angle_deg,
                        source_angle=cloud_angle_deg)
        W = _apply(M, np.stack([g.center_xyz for g in scene.gaps]))
        out["gaps"] = Entities(g.replace(world_xyz=_finite(w)) for g, w in zip(scene.gaps, W, strict=True))
    meta = dict(scene.metadata)
    meta["world"] = {"frame": proj.world, "table_angle_deg": world_angle_deg,
                     "image_camera": camera, "image_table_angle_deg": image_angle_deg,
                     "cloud_frame": cloud_frame, "cloud_table_angle_deg": cloud_angle_deg}
    return scene.replace(metadata=meta, **out)


def _finite(p: np.ndarray) -> np.ndarray | None:
    """The point, or None when it could not be placed (NaN)."""
    return p if np.isfinite(p).all() else None


def _lift_entities(scene: Scene, out: dict[str, Entities], lifted: Any, depth_map: np.ndarray | None) -> None:
    """World points of the screws, components and wire cut points (into ``out``)."""
    if len(scene.screws):
        W = lifted(np.stack([s.center_xy for s in scene.screws]))
        out["screws"] = Entities(s.replace(world_xyz=_finite(w)) for s, w in zip(scene.screws, W, strict=True))
    if len(scene.components):
        comps = list(scene.components)
        if depth_map is not None:
            comps = _with_heights(comps, lifted)
        h = np.array([c.height_m if c.height_m is not None else 0.0 for c in comps])
        W = lifted(np.stack([c.center_xy for c in comps]), h)
        out["components"] = Entities(c.replace(world_xyz=_finite(w)) for c, w in zip(comps, W, strict=True))
    if len(scene.wires):
        wires = list(scene.wires)
        counts = [len(w.cut_points_xy) for w in wires]
        allpts = lifted(np.concatenate([w.cut_points_xy for w in wires]) if sum(counts)
                        else np.zeros((0, 2)))
        parts = np.split(allpts, np.cumsum(counts)[:-1])
        out["wires"] = Entities(w.replace(cut_points_world=p if len(p) else None)
                                for w, p in zip(wires, parts, strict=True))


def _with_heights(comps: list, lift: Any, n: int = 400) -> list:
    """Components with ``height_m`` where they had none; one lift for all of them.

    The height is the median world height over a fixed sample of ``n`` of each mask's pixels, from depth.
    """
    todo, pix = [], []
    for k, c in enumerate(comps):
        if c.height_m is None and c.mask is not None:
            flat = np.flatnonzero(c.mask)
            if len(flat):
                i = np.linspace(0, len(flat) - 1, min(n, len(flat))).astype(int)
                ys, xs = np.divmod(flat[i], c.mask.shape[1])
                todo.append((k, len(i)))
                pix.append(np.stack([xs + 0.5, ys + 0.5], axis=1).astype(np.float64))
    if not todo:
        return comps
    z = lift(np.concatenate(pix))[:, 2]
    out, at = list(comps), 0
    for k, m in todo:
        zk = z[at:at + m]
        at += m
        zk = zk[np.isfinite(zk)]
        if len(zk):
            out[k] = comps[k].replace(height_m=float(np.median(zk)))
    return out
