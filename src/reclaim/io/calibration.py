"""Calibration files: OpenCV FileStorage YAML/XML and ROS camera_info YAML.

Read (the format is detected from the content):

* OpenCV FileStorage (``%YAML`` / ``<?xml`` header), as OpenCV's own samples write it:
  a mono calibration (``camera_matrix``, ``distortion_coefficients``, ``image_width``,
  ``image_height``; e.g. ``left_intrinsics.yml``), a stereo pair (``M1``, ``D1``, ``M2``,
  ``D2`` and optionally ``R``, ``T``; e.g. ``intrinsics.yml`` / ``extrinsics.yml``), or a
  reclaim rig (``reclaim_rig: 1`` with ``cameras``, ``transforms``, ``joints``);
* ROS camera_info YAML (``image_width``, ``image_height``, ``camera_name``,
  ``camera_matrix: {rows, cols, data}``, ``distortion_model``, ``distortion_coefficients``,
  ``rectification_matrix``, ``projection_matrix``);
* plain YAML/JSON of :meth:`Rig.to_dict` / :meth:`Camera.to_dict`.

Write: :func:`write_opencv_yaml` (a camera or a rig, FileStorage YAML that OpenCV reads back)
and :func:`write_camera_info` (ROS). Files are written to a temporary file and renamed into
place. Unreadable files raise :class:`~reclaim.errors.InputError`; readable files that lack a
field raise :class:`~reclaim.errors.CalibrationError` naming the field.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CalibrationError, InputError
from ..scene import Camera, Rig, Transform
from ._atomic import atomic_path

__all__ = ["read_calibration", "read_rig", "write_opencv_yaml", "write_camera_info",
           "describe_calibration", "detect_format"]

RIG_VERSION = 1


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------


def detect_format(path: str | Path) -> str:
    """``"opencv"`` (FileStorage), ``"ros"`` (camera_info) or ``"yaml"`` (Rig/Camera dict)."""
    p = Path(path)
    head = _head(p)
    if head.startswith("%YAML") or head.startswith("<?xml") or head.startswith("<opencv_storage"):
        return "opencv"
    data = _load_yaml(p)
    if isinstance(data, dict) and isinstance(data.get("camera_matrix"), dict):
        return "ros"
    return "yaml"


def _head(p: Path) -> str:
    if not p.is_file():
        raise InputError("calibration file not found", path=p)
    try:
        with p.open("rb") as fh:
            raw = fh.read(256)
        return raw.decode("utf-8").lstrip("\ufeff").lstrip()
    except UnicodeDecodeError as exc:
        raise InputError("not a text calibration file (expected OpenCV YAML/XML or ROS "
                         "camera_info YAML)", path=p) from exc


def _load_yaml(p: Path) -> Any:
    import yaml

    try:
        return yaml.safe_load(p.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"not valid YAML ({first}); expected OpenCV YAML/XML or ROS camera_info",
                         path=p) from exc


# ------------------------------------------------------------------------------------------
# OpenCV FileStorage
# ------------------------------------------------------------------------------------------


class _FS:
    """Small reader around cv2.FileStorage with error messages that name the file."""

    def __init__(self, path: Path) -> None:
        import cv2

        self.path = path
        try:
            self.fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        except (cv2.error, SystemError) as exc:
            msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else "parse error"
            raise InputError(f"OpenCV cannot parse this file ({msg[:200]})", path=path) from exc
        if not self.fs.isOpened():
            raise InputError("OpenCV cannot open this file", path=path)

    def node(self, name: str, parent: Any = None):
        n = (parent if parent is not None else self.fs.root()).getNode(name)
        return None if n.isNone() else n

    def has(self, name: str, parent: Any = None) -> bool:
        return self.node(name, parent) is not None

    def mat(self, name: str, parent: Any = None, *, where: str = "",
            shape: tuple[int, ...] | None = None, required: bool = True) -> np.ndarray | None:
        n = self.node(name, parent)
        if n is None:
            if required:
                raise CalibrationError(f"{self.path}: missing field {where}{name}")
            return None
        import cv2

        try:
            m = n.mat()
        except (cv2.error, SystemError) as exc:
            raise CalibrationError(f"{self.path}: field {where}{name} is a malformed matrix "
                                   f"(rows x cols does not match its data)") from exc
        if m is None and n.isSeq():
            m = np.array([n.at(i).real() for i in range(n.size())])
        if m is None:
            raise CalibrationError(f"{self.path}: field {where}{name} is not a matrix")
        m = np.asarray(m, dtype=np.float64)
        if shape is not None and m.size != int(np.prod(shape)):
            raise CalibrationError(f"{self.path}: field {where}{name} has {m.size} values, "
                                   f"expected shape {shape}")
        return m.reshape(shape) if shape is not None else m

    def num(self, name: str, parent: Any = None, default: float | None = None) -> float | None:
        n = self.node(name, parent)
        return default if n is None else float(n.real())

    def text(self, name: str, parent: Any = None, default: str | None = None) -> str | None:
        n = self.node(name, parent)
        return default if n is None else n.string()

    def close(self) -> None:
        self.fs.release()


def _camera_from_fs(fs: _FS, parent: Any, name: str, where: str) -> Camera:
    K = fs.mat("camera_matrix", parent, where=where, shape=(3, 3))
    d = fs.mat("distortion_coefficients", parent, where=where)
    w = fs.num("image_width", parent)
    h = fs.num("image_height", parent)
    if w is None or h is None:
        raise CalibrationError(f"{fs.path}: missing field {where}image_width / image_height")
    return _camera(name, K, d, w, h, fs.path)


def _camera(name: str, K: Any, d: Any, w: Any, h: Any, path: Path) -> Camera:
    try:
        return Camera(name=name, K=np.asarray(K, np.float64).reshape(3, 3),
                      dist=np.asarray(d, np.float64).ravel(), width=int(w), height=int(h))
    except (InputError, ValueError) as exc:
        raise CalibrationError(f"{path}: camera {name!r}: {exc}") from exc


def _read_opencv(p: Path) -> tuple[Camera | Rig, tuple, dict[str, Any]]:
    from ..geometry.frames import Joint

    fs = _FS(p)
    try:
        extra: dict[str, Any] = {}
        for key in ("avg_reprojection_error", "rms", "baseline_m"):
            v = fs.num(key)
            if v is not None:
                extra[key] = v
        if fs.has("reclaim_rig"):
            cams_node = fs.node("cameras")
            if cams_node is None or not cams_node.isMap():
                raise CalibrationError(f"{p}: missing field cameras (a map of cameras by name)")
            cams = {k: _camera_from_fs(fs, cams_node.getNode(k), k, f"cameras.{k}.")
                    for k in cams_node.keys()}
            transforms = []
            tn = fs.node("transforms")
            for i in range(tn.size() if tn is not None else 0):
                item = tn.at(i)
                where = f"transforms[{i}]."
                parent, child = fs.text("parent", item), fs.text("child", item)
                if not parent or not child:
                    raise CalibrationError(f"{p}: missing field {where}parent / child")
                M = fs.mat("matrix", item, where=where, shape=(4, 4))
                dep = fs.text("depends_on", item) or None
                transforms.append(_transform(parent, child, M, dep, p))
            joints = []
            jn = fs.node("joints")
            for i in range(jn.size() if jn is not None else 0):
                item = jn.at(i)
                where = f"joints[{i}]."
                joints.append(Joint(
                    parent=fs.text("parent", item) or "", child=fs.text("child", item) or "",
                    matrix=fs.mat("matrix", item, where=where, shape=(4, 4)),
                    axis=fs.mat("axis", item, where=where, shape=(3,)),
                    origin=fs.mat("origin", item, where=where, shape=(3,)),
                    variable=fs.text("variable", item) or "table_angle"))
            rig = Rig(cameras=cams, transforms=tuple(transforms),
                      rgb_camera=fs.text("rgb_camera") or next(iter(cams), "monocular"),
                      cloud_frame=fs.text("cloud_frame") or next(iter(cams), "stereo"))
            return rig, tuple(joints), extra
        if fs.has("M1") or fs.has("M2"):
            w = fs.num("image_width", default=0)
            h = fs.num("image_height", default=0)
            names = (fs.text("left_name") or "stereo", fs.text("right_name") or "stereo_right")
            left = _camera(names[0], fs.mat("M1", shape=(3, 3)), fs.mat("D1"), w, h, p)
            right = _camera(names[1], fs.mat("M2", shape=(3, 3)), fs.mat("D2"), w, h, p)
            transforms = []
            R = fs.mat("R", required=False)
            T = fs.mat("T", required=False)
            if (R is None) != (T is None):
                raise CalibrationError(f"{p}: missing field {'T' if T is None else 'R'} "
                                       f"(R and T come together)")
            if R is not None:
                from ..geometry.frames import invert_transform, make_transform

                right_T_left = make_transform(R.reshape(3, 3) if R.size == 9 else R.ravel(),
                                              T.ravel())
                transforms.append(_transform(names[0], names[1], invert_transform(right_T_left),
                                             None, p))
                extra["baseline_m"] = float(np.linalg.norm(T))
            for key in ("R1", "R2", "P1", "P2", "Q", "E", "F"):
                m = fs.mat(key, required=False)
                if m is not None:
                    extra[key] = m
            return (Rig(cameras={left.name: left, right.name: right}, transforms=tuple(transforms),
                        rgb_camera=left.name, cloud_frame=left.name), (), extra)
        if fs.has("camera_matrix"):
            name = fs.text("camera_name") or p.stem
            cam = _camera_from_fs(fs, None, name, "")
            pv = fs.mat("per_view_reprojection_errors", required=False)
            if pv is not None:
                extra["per_view_reprojection_errors"] = pv.ravel()
            return cam, (), extra
        keys = list(fs.fs.root().keys())
        raise CalibrationError(f"{p}: missing field camera_matrix (or M1/D1/M2/D2, or "
                               f"reclaim_rig); found {keys}")
    finally:
        fs.close()


def _transform(parent: str, child: str, M: Any, dep: str | None, p: Path) -> Transform:
    from ..geometry.frames import check_rigid

    try:
        M = check_rigid(M, f"{p}: transform {parent}<-{child}")
        return Transform(parent=parent, child=child, matrix=M, depends_on=dep)
    except InputError as exc:
        raise CalibrationError(str(exc)) from exc


# ------------------------------------------------------------------------------------------
# ROS camera_info and plain dicts
# ------------------------------------------------------------------------------------------


def _ros_matrix(d: Any, key: str, shape: tuple[int, int], p: Path, *, required: bool = True):
    node = d.get(key)
    if node is None:
        if required:
            raise CalibrationError(f"{p}: missing field {key}")
        return None
    if not isinstance(node, dict) or "data" not in node:
        raise CalibrationError(f"{p}: field {key} must be {{rows, cols, data}}, found {node!r}")
    data = np.asarray(node["data"], dtype=np.float64).ravel()
    rows, cols = node.get("rows", shape[0]), node.get("cols", shape[1])
    if key == "distortion_coefficients":
        return data
    if data.size != int(rows) * int(cols) or (int(rows), int(cols)) != shape:
        raise CalibrationError(f"{p}: field {key} must be {shape[0]}x{shape[1]}, found "
                               f"{rows}x{cols} with {data.size} values")
    return data.reshape(shape)


def _read_ros(d: dict[str, Any], p: Path) -> tuple[Camera, dict[str, Any]]:
    for key in ("image_width", "image_height", "camera_matrix", "distortion_coefficients"):
        if key not in d:
            raise CalibrationError(f"{p}: missing field {key} (ROS camera_info)")
    model = str(d.get("distortion_model", "plumb_bob"))
    if model not in ("plumb_bob", "rational_polynomial"):
        raise CalibrationError(f"{p}: distortion_model {model!r} is not supported (expected "
                               f"plumb_bob or rational_polynomial)")
    K = _ros_matrix(d, "camera_matrix", (3, 3), p)
    dist = _ros_matrix(d, "distortion_coefficients", (1, 5), p)
    cam = _camera(str(d.get("camera_name") or p.stem), K, dist, d["image_width"],
                  d["image_height"], p)
    extra: dict[str, Any] = {}
    for key, shape in (("rectification_matrix", (3, 3)), ("projection_matrix", (3, 4))):
        m = _ros_matrix(d, key, shape, p, required=False)
        if m is not None:
            extra[key] = m
    return cam, extra


def _read_plain(d: Any, p: Path) -> tuple[Camera | Rig, tuple]:
    from ..geometry.frames import Joint

    if not isinstance(d, dict):
        raise CalibrationError(f"{p}: expected a calibration mapping, found {type(d).__name__}")
    try:
        if "cameras" in d:
            joints = tuple(Joint.from_dict(j) for j in d.get("joints", []) or [])
            return Rig.from_dict({k: v for k, v in d.items() if k != "joints"}), joints
        if "K" in d:
            return Camera.from_dict(d), ()
    except InputError as exc:
        raise CalibrationError(f"{p}: {exc}") from exc
    raise CalibrationError(f"{p}: missing field camera_matrix (ROS), K (camera) or cameras (rig); "
                           f"found {sorted(map(str, d))}")


# ------------------------------------------------------------------------------------------
# public API
# ------------------------------------------------------------------------------------------


def _read_any(path: str | Path) -> tuple[Camera | Rig, tuple, dict[str, Any], str]:
    obj, joints, extra, fmt = _read_any_raw(path)
    if isinstance(obj, Rig) and joints:
        obj = _attach_joints(obj, joints)
    return obj, joints, extra, fmt


def _attach_joints(rig: Rig, joints: tuple) -> Rig:
    """Copy each joint's axis and origin onto its transform, so the Rig alone carries them."""
    by_pair = {(j.parent, j.child): j for j in joints}
    out = []
    for t in rig.transforms:
        j = by_pair.get((t.parent, t.child))
        if j is not None and t.depends_on:
            t = Transform(parent=t.parent, child=t.child, matrix=t.matrix, depends_on=t.depends_on,
                          axis=j.axis, origin=j.origin)
        out.append(t)
    return Rig(cameras=rig.cameras, transforms=tuple(out), rgb_camera=rig.rgb_camera, cloud_frame=rig.cloud_frame)


def _read_any_raw(path: str | Path) -> tuple[Camera | Rig, tuple, dict[str, Any], str]:
    p = Path(path)
    fmt = detect_format(p)
    if fmt == "opencv":
        obj, joints, extra = _read_opencv(p)
        return obj, joints, extra, fmt
    data = _load_yaml(p)
    if fmt == "ros":
        cam, extra = _read_ros(data, p)
        return cam, (), extra, fmt
    obj, joints = _read_plain(data, p)
    return obj, joints, {}, fmt


def read_calibration(path: str | Path) -> Camera | Rig:
    """Read a calibration file: a :class:`Camera` (mono) or a :class:`Rig` (stereo / rig).

    Raises:
        InputError: the file is missing or not parseable.
        CalibrationError: a required field is missing or invalid (named in the message).
    """
    return _read_any(path)[0]


def read_rig(path: str | Path):
    """Read a calibration file as ``(Rig, joints)``; a mono file gives a one-camera rig.

    ``joints`` are the :class:`~reclaim.geometry.frames.Joint` parameters of the rig's
    table-angle transforms (stored under ``joints``).
    """
    obj, joints, _, _ = _read_any(path)
    if isinstance(obj, Camera):
        return Rig(cameras={obj.name: obj}, rgb_camera=obj.name, cloud_frame=obj.name), ()
    return obj, joints


def _write_cam(fs: Any, cam: Camera) -> None:
    fs.write("image_width", int(cam.width))
    fs.write("image_height", int(cam.height))
    fs.write("camera_matrix", np.asarray(cam.K, np.float64))
    fs.write("distortion_coefficients", np.asarray(cam.dist, np.float64).reshape(1, -1))


def write_opencv_yaml(path: str | Path, camera_or_rig: Camera | Rig | Any, *,
                      joints: Iterable[Any] = (), extra: Mapping[str, Any] | None = None) -> Path:
    """Write a camera or a rig as OpenCV FileStorage YAML (atomically).

    A camera is written as OpenCV's calibration sample writes it (``image_width``,
    ``image_height``, ``camera_name``, ``camera_matrix``, ``distortion_coefficients``). A rig
    is written with ``reclaim_rig: 1``, ``rgb_camera``, ``cloud_frame``, ``cameras`` (a map of
    the same per-camera fields), ``transforms`` (parent, child, 4x4 ``matrix`` =
    parent_T_child, ``depends_on``) and ``joints`` (parent, child, matrix at 0 deg, axis,
    origin, variable).

    Args:
        path: output file.
        camera_or_rig: a :class:`Camera`, :class:`Rig` or PinholeCamera.
        joints: joint parameters of table-angle transforms.
        extra: more top-level entries (numbers, strings or arrays), e.g. RMS, stereo R, T,
            R1, P1, Q as OpenCV's stereo sample writes them.

    Returns:
        The path written.
    """
    import cv2

    obj = getattr(camera_or_rig, "camera", camera_or_rig)
    if not isinstance(obj, (Camera, Rig)):
        raise InputError(f"write_opencv_yaml: expected a Camera or a Rig, found {type(obj).__name__}")
    p = Path(path)
    with atomic_path(p) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        if isinstance(obj, Camera):
            fs.write("camera_name", obj.name)
            _write_cam(fs, obj)
        else:
            fs.write("reclaim_rig", RIG_VERSION)
            fs.write("rgb_camera", obj.rgb_camera)
            fs.write("cloud_frame", obj.cloud_frame)
            fs.startWriteStruct("cameras", cv2.FileNode_MAP)
            for name, cam in obj.cameras.items():
                fs.startWriteStruct(name, cv2.FileNode_MAP)
                _write_cam(fs, cam)
                fs.endWriteStruct()
            fs.endWriteStruct()
            fs.startWriteStruct("transforms", cv2.FileNode_SEQ)
            for t in obj.transforms:
                fs.startWriteStruct("", cv2.FileNode_MAP)
                fs.write("parent", t.parent)
                fs.write("child", t.child)
                fs.write("matrix", np.asarray(t.matrix, np.float64))
                fs.write("depends_on", t.depends_on or "")
                fs.endWriteStruct()
            fs.endWriteStruct()
            fs.startWriteStruct("joints", cv2.FileNode_SEQ)
            for j in joints:
                fs.startWriteStruct("", cv2.FileNode_MAP)
                fs.write("parent", j.parent)
                fs.write("child", j.child)
                fs.write("matrix", np.asarray(j.matrix, np.float64))
                fs.write("axis", np.asarray(j.axis, np.float64).reshape(1, 3))
                fs.write("origin", np.asarray(j.origin, np.float64).reshape(1, 3))
                fs.write("variable", j.variable)
                fs.endWriteStruct()
            fs.endWriteStruct()
        for key, value in (extra or {}).items():
            if isinstance(value, str):
                fs.write(key, value)
            elif isinstance(value, (int, np.integer)):
                fs.write(key, int(value))
            elif np.ndim(value) == 0:
                fs.write(key, float(value))
            else:
                fs.write(key, np.asarray(value, np.float64))
        fs.release()
    return p


def write_camera_info(path: str | Path, camera: Camera | Any, *, rectification: Any = None,
                      projection: Any = None) -> Path:
    """Write a camera as ROS camera_info YAML (atomically).

    Args:
        path: output file.
        camera: a :class:`Camera` or PinholeCamera.
        rectification: (3, 3) rectification matrix (stereo R1/R2); identity by default.
        projection: (3, 4) projection matrix (stereo P1/P2); ``[K | 0]`` by default.
    """
    import yaml

    cam = getattr(camera, "camera", camera)
    if not isinstance(cam, Camera):
        raise InputError(f"write_camera_info: expected a Camera, found {type(cam).__name__}")
    d = np.asarray(cam.dist, np.float64)
    if np.any(d[8:] != 0):
        raise CalibrationError(f"camera {cam.name!r}: ROS camera_info holds at most 8 distortion "
                               f"coefficients, found {d.size} non-zero beyond 8")
    model = "rational_polynomial" if d.size > 5 and np.any(d[5:] != 0) else "plumb_bob"
    d = d[:8] if model == "rational_polynomial" else d[:5]
    R = np.eye(3) if rectification is None else np.asarray(rectification, np.float64).reshape(3, 3)
    P = np.hstack([cam.K, np.zeros((3, 1))]) if projection is None else \
        np.asarray(projection, np.float64).reshape(3, 4)

    def m(a: np.ndarray, rows: int, cols: int) -> dict[str, Any]:
        return {"rows": rows, "cols": cols, "data": [float(v) for v in np.ravel(a)]}

    doc = {"image_width": int(cam.width), "image_height": int(cam.height),
           "camera_name": cam.name, "camera_matrix": m(cam.K, 3, 3),
           "distortion_model": model, "distortion_coefficients": m(d, 1, d.size),
           "rectification_matrix": m(R, 3, 3), "projection_matrix": m(P, 3, 4)}
    p = Path(path)
    with atomic_path(p) as tmp:
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None), encoding="utf-8")
    return p


def describe_calibration(path: str | Path) -> dict[str, Any]:
    """A JSON-ready summary of a calibration file (for ``reclaim info``)."""
    obj, joints, extra, fmt = _read_any(path)
    cams = [obj] if isinstance(obj, Camera) else list(obj.cameras.values())

    def cam_info(c: Camera) -> dict[str, Any]:
        return {"name": c.name, "width": c.width, "height": c.height, "fx": c.fx, "fy": c.fy,
                "cx": c.cx, "cy": c.cy, "skew": float(c.K[0, 1]),
                "dist": [float(v) for v in c.dist]}

    out: dict[str, Any] = {"path": str(path), "format": fmt,
                           "kind": "camera" if isinstance(obj, Camera) else "rig",
                           "cameras": [cam_info(c) for c in cams]}
    if isinstance(obj, Rig):
        from ..geometry.frames import Joint  # noqa: F401 - joints are Joint objects

        out["rgb_camera"] = obj.rgb_camera
        out["cloud_frame"] = obj.cloud_frame
        out["transforms"] = []
        for t in obj.transforms:
            R = t.matrix[:3, :3]
            ang = float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
            out["transforms"].append({"parent": t.parent, "child": t.child,
                                      "translation_m": t.matrix[:3, 3].tolist(),
                                      "distance_m": float(np.linalg.norm(t.matrix[:3, 3])),
                                      "rotation_deg": ang, "depends_on": t.depends_on})
        out["joints"] = [j.to_dict() for j in joints]
    for k, v in extra.items():
        if np.ndim(v) == 0:
            out[k] = float(v)
    return out
