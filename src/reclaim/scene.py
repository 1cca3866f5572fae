"""reclaim's scene model: what the sensors saw, what the blocks found, and the report.

* :class:`Observation` is one look: an RGB image, optionally a point cloud or depth map, the
  :class:`Rig` (cameras and rigid transforms between frames), a timestamp and the table angle.
* Entities (:class:`Component`, :class:`Screw`, :class:`Wire`, :class:`Gap`,
  :class:`Predicate`, :class:`Affordance`, :class:`Change`) are small frozen dataclasses with
  ``to_dict()`` / ``from_dict()``. Masks are ``(H, W)`` bool arrays in memory and COCO RLE in
  JSON; points are numpy float64 arrays.
* :class:`Entities` is an immutable collection of one entity type that can be indexed by a
  boolean mask or an index list, and whose fields read as arrays::

      >>> s = Entities([Screw(id="screw_0", score=0.9, center_xy=(10, 20), radius_px=5),
      ...               Screw(id="screw_1", score=0.3, center_xy=(40, 20), radius_px=6)])
      >>> [x.id for x in s[s.score > 0.5]]
      ['screw_0']
      >>> s.radius_px
      array([5., 6.])

* :class:`Scene` holds the entity lists; :class:`SceneReport` adds what produced them (config,
  timings, model versions) and is what ``reclaim analyze --json`` prints, with
  ``"schema": "reclaim.scene/1"``.

Conventions (see docs/conventions.md): pixels are (x, y), x right, y down, in OpenCV's
convention (the centre of the top-left pixel is (0, 0), as the camera matrix K assumes); boxes are
``[x0, y0, x1, y1]`` pixel index bounds, x1/y1 exclusive; 3-D points are metres, in the frame named
by the entity's ``frame`` (``"world"`` has z up from the table).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from ._codec import (
    Kind,
    clean_json,
    decode_fields,
    encode_fields,
    equal_values,
    mask_to_rle,
    rle_to_mask,
    schema_of,
)
from .errors import InputError, ShapeError

__all__ = [
    "SCHEMA",
    "Camera",
    "Transform",
    "Rig",
    "Observation",
    "Entity",
    "Component",
    "Screw",
    "Wire",
    "Gap",
    "Predicate",
    "Affordance",
    "Change",
    "Entities",
    "Scene",
    "SceneReport",
    "mask_to_rle",
    "rle_to_mask",
    "report_json_schema",
]

SCHEMA = "reclaim.scene/1"


def _f(kind: str, *, default: Any = None, factory: Any = None, **kw: Any) -> Any:
    meta = {"kind": Kind(kind, **kw)}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def _as_array(value: Any, name: str, *, shape: tuple[int, ...], dtype: Any = np.float64) -> np.ndarray:
    """Convert to an array and check its shape; ``-1`` in ``shape`` matches any length."""
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, f"numbers of shape {shape}", type(value).__name__) from exc
    if arr.size == 0 and len(shape) == 2 and arr.ndim != 2:
        arr = arr.reshape(0, shape[1])
    if arr.ndim != len(shape) or any(s != -1 and s != a for s, a in zip(shape, arr.shape, strict=True)):
        raise ShapeError(name, f"shape {tuple('N' if s == -1 else s for s in shape)}", arr.shape)
    arr = arr.copy()
    arr.flags.writeable = False
    return arr


# ------------------------------------------------------------------------------------------
# entities
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Entity:
    """Common part of every entity: a stable ``id``, a ``label`` and a ``score`` in [0, 1]."""

    kind: ClassVar[str] = "entity"
    #: fields holding (N, k) arrays and their shapes, checked in ``__post_init__``
    _arrays: ClassVar[dict[str, tuple[tuple[int, ...], Any]]] = {}

    id: str = _f("str", default="", description="stable identifier, e.g. 'screw_3'")
    label: str = _f("str", default="", description="class name")
    score: float = _f("float", default=1.0, description="confidence in [0, 1]")

    def __post_init__(self) -> None:
        if not isinstance(self.id, str):
            raise InputError(f"{self.kind}.id: expected a string, found {self.id!r}")
        sc = float(self.score)
        if not (math.isnan(sc) or -1e-9 <= sc <= 1 + 1e-9):
            raise InputError(f"{self.kind} {self.id!r}: score must be in [0, 1], found {sc}")
        object.__setattr__(self, "score", sc)
        for name, (shape, dtype) in self._arrays.items():
            value = getattr(self, name)
            if value is None:
                continue
            object.__setattr__(self, name, _as_array(value, f"{self.kind}.{name}", shape=shape, dtype=dtype))
        for f in fields(self):
            kind = f.metadata.get("kind")
            if kind is None:
                continue
            value = getattr(self, f.name)
            if kind.name == "mask" and value is not None:
                m = np.asarray(value)
                if m.ndim != 2:
                    raise ShapeError(f"{self.kind}.{f.name}", "an (H, W) bool mask", m.shape)
                m = m.astype(bool, copy=True)
                m.flags.writeable = False
                object.__setattr__(self, f.name, m)
            elif kind.name == "polylines":
                object.__setattr__(
                    self,
                    f.name,
                    tuple(_as_array(p, f"{self.kind}.{f.name}", shape=(-1, 2)) for p in value),
                )
            elif kind.name == "strs":
                object.__setattr__(self, f.name, tuple(str(v) for v in value))
            elif kind.name == "json" and value is not None:
                object.__setattr__(self, f.name, dict(value))
            elif kind.name in ("float",) and value is not None:
                object.__setattr__(self, f.name, float(value))
            elif kind.name in ("int",) and value is not None:
                object.__setattr__(self, f.name, int(value))

    # -- JSON -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form of this entity (masks as COCO RLE, NaN as null)."""
        return encode_fields(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, where: str | None = None):
        """Build from :meth:`to_dict` output; raises :class:`InputError` on malformed data."""
        where = where or cls.kind
        kwargs = decode_fields(cls, data, where)
        try:
            return cls(**kwargs)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from exc
        except (TypeError, ValueError, OverflowError) as exc:
            raise InputError(f"{where}: {exc}") from exc

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        return schema_of(cls)

    def replace(self, **changes: Any):
        """A copy with some fields changed (entities are immutable)."""
        return replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            equal_values(getattr(self, f.name), getattr(other, f.name)) for f in fields(self)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Component(Entity):
    """A part of the device (platter, magnet, pcb, ...) as an instance mask and box."""

    kind: ClassVar[str] = "component"
    _arrays: ClassVar = {"bbox_xyxy": ((4,), np.float64), "center_xy": ((2,), np.float64),
                         "world_xyz": ((3,), np.float64)}

    bbox_xyxy: np.ndarray = _f("vector", factory=lambda: np.zeros(4), length=4,
                               description="box [x0, y0, x1, y1] in image pixels")
    center_xy: np.ndarray = _f("vector", factory=lambda: np.zeros(2), length=2,
                               description="mask centroid (x, y) in pixels")
    mask: np.ndarray | None = _f("mask", optional=True, description="instance mask, COCO RLE")
    area_px: int = _f("int", default=0, description="mask area in pixels")
    height_m: float | None = _f("float", optional=True,
                                description="top surface height above the table (m), from depth")
    world_xyz: np.ndarray | None = _f("vector", optional=True, length=3,
                                      description="centre in the world frame (m)")

    @classmethod
    def from_mask(cls, mask: np.ndarray, *, id: str = "", label: str = "", score: float = 1.0,
                  **kw: Any) -> Component:
        """Build a component whose box, centre and area come from its mask."""
        m = np.asarray(mask, dtype=bool)
        ys, xs = np.nonzero(m)
        if len(xs) == 0:
            bbox, center = np.zeros(4), np.zeros(2)
        else:
            bbox = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], dtype=np.float64)
            center = np.array([xs.mean(), ys.mean()])
        return cls(id=id, label=label, score=score, bbox_xyxy=bbox, center_xy=center, mask=m,
                   area_px=int(len(xs)), **kw)


@dataclass(frozen=True, eq=False)
class Screw(Entity):
    """A screw (or, with ``label='artefact'``, a circular thing that is not one)."""

    kind: ClassVar[str] = "screw"
    _arrays: ClassVar = {"center_xy": ((2,), np.float64), "world_xyz": ((3,), np.float64)}

    center_xy: np.ndarray = _f("vector", factory=lambda: np.zeros(2), length=2,
                               description="head centre (x, y) in pixels")
    radius_px: float = _f("float", default=0.0, description="head radius in pixels")
    head_type: str | None = _f("str", optional=True,
                               description="one of the 12 head types, e.g. 'T8', 'PH2'")
    type_score: float | None = _f("float", optional=True, description="head-type confidence")
    bit: str | None = _f("str", optional=True, description="the bit that unscrews it")
    radius_mm: float | None = _f("float", optional=True, description="head radius in mm")
    world_xyz: np.ndarray | None = _f("vector", optional=True, length=3,
                                      description="head centre in the world frame (m)")

    @property
    def bbox_xyxy(self) -> np.ndarray:
        x, y = self.center_xy
        r = self.radius_px
        return np.array([x - r, y - r, x + r, y + r])


@dataclass(frozen=True, eq=False)
class Wire(Entity):
    """A connected group of wire pixels with its skeleton and suggested cut points."""

    kind: ClassVar[str] = "wire"
    _arrays: ClassVar = {"endpoints_xy": ((-1, 2), np.float64), "cut_points_xy": ((-1, 2), np.float64),
                         "cut_points_world": ((-1, 3), np.float64)}

    mask: np.ndarray | None = _f("mask", optional=True, description="wire pixels, COCO RLE")
    polylines: tuple[np.ndarray, ...] = _f("polylines", factory=tuple,
                                           description="skeleton as ordered (x, y) polylines")
    length_px: float = _f("float", default=0.0, description="skeleton length in pixels")
    width_px: float = _f("float", default=0.0, description="mean width in pixels")
    endpoints_xy: np.ndarray = _f("array", factory=lambda: np.zeros((0, 2)), cols=2,
                                  description="skeleton end points (x, y) pixels")
    cut_points_xy: np.ndarray = _f("array", factory=lambda: np.zeros((0, 2)), cols=2,
                                   description="suggested cut points (x, y) pixels")
    cut_points_world: np.ndarray | None = _f("array", optional=True, cols=3,
                                             description="cut points in the world frame (m)")


@dataclass(frozen=True, eq=False)
class Gap(Entity):
    """A gap in the point cloud where a lever or finger fits, with its hull and volume."""

    kind: ClassVar[str] = "gap"
    _arrays: ClassVar = {
        "center_xyz": ((3,), np.float64), "centroid_xyz": ((3,), np.float64),
        "hull_vertices": ((-1, 3), np.float64), "hull_faces": ((-1, 3), np.int64),
        "point_indices": ((-1,), np.int64), "opening": ((-1, 3), np.float64),
        "lever_at": ((3,), np.float64), "lever_direction": ((3,), np.float64),
        "world_xyz": ((3,), np.float64),
    }

    center_xyz: np.ndarray = _f("vector", factory=lambda: np.zeros(3), length=3,
                                description="midpoint of the hull's bounding box (m, cloud frame)")
    centroid_xyz: np.ndarray = _f("vector", factory=lambda: np.zeros(3), length=3,
                                  description="mean of the gap points (m, cloud frame)")
    volume_cm3: float = _f("float", default=0.0, description="gap volume in cm^3")
    volume_method: str = _f("str", default="", description="how volume_cm3 was measured")
    n_points: int = _f("int", default=0, description="number of gap points")
    depth_m: float = _f("float", default=0.0, description="deepest point below the surface (m)")
    surface_m: float | None = _f("float", optional=True,
                                 description="surface level along the depth axis (m)")
    hull_vertices: np.ndarray = _f("array", factory=lambda: np.zeros((0, 3)), cols=3,
                                   description="corrected hull vertices (m)")
    hull_faces: np.ndarray = _f("array", factory=lambda: np.zeros((0, 3), np.int64), cols=3,
                                dtype="int64", description="hull triangles as vertex indices")
    point_indices: np.ndarray = _f("array", factory=lambda: np.zeros(0, np.int64), dtype="int64",
                                   description="indices of the gap points in the input cloud")
    opening: np.ndarray = _f("array", factory=lambda: np.zeros((0, 3)), cols=3,
                             description="outline of the opening at the surface (m)")
    lever_at: np.ndarray | None = _f("vector", optional=True, length=3,
                                     description="lever contact point on the rim (m)")
    lever_direction: np.ndarray | None = _f("vector", optional=True, length=3,
                                            description="unit direction into the gap")
    lever_width_m: float | None = _f("float", optional=True,
                                     description="largest lever width the opening admits (m)")
    world_xyz: np.ndarray | None = _f("vector", optional=True, length=3,
                                      description="centre in the world frame (m)")


@dataclass(frozen=True, eq=False)
class Predicate(Entity):
    """A relation between entities, e.g. ``screw_fastens(screw_3, pcb_1)``."""

    kind: ClassVar[str] = "predicate"

    name: str = _f("str", default="", description="predicate name")
    args: tuple[str, ...] = _f("strs", factory=tuple, description="ids of the entities related")
    value: bool = _f("bool", default=True, description="whether the relation holds")
    params: dict[str, Any] = _f("json", factory=dict, description="measurements behind it")

    def __str__(self) -> str:
        text = f"{self.name}({', '.join(self.args)})"
        return text if self.value else f"not {text}"


@dataclass(frozen=True, eq=False)
class Affordance(Entity):
    """An action the robot can take, with its parameters (``unscrew(screw_3, bit='T8')``)."""

    kind: ClassVar[str] = "affordance"

    name: str = _f("str", default="", description="action: unscrew, cut, lever, grasp")
    target: str = _f("str", default="", description="id of the entity acted on")
    params: dict[str, Any] = _f("json", factory=dict, description="bit, at, direction, width, ...")

    def __str__(self) -> str:
        kw = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{self.name}({self.target}{', ' + kw if kw else ''})"


@dataclass(frozen=True, eq=False)
class Change(Entity):
    """What the bookkeeping noticed since the previous look."""

    kind: ClassVar[str] = "change"
    KINDS: ClassVar[tuple[str, ...]] = ("added", "removed", "moved", "changed", "unchanged", "action_failed",
                                        "unseen")

    change: str = _f("str", default="unchanged", description="one of " + ", ".join(KINDS))
    entity: str | None = _f("str", optional=True, description="id of the entity concerned")
    previous: str | None = _f("str", optional=True, description="its id in the previous scene")
    details: dict[str, Any] = _f("json", factory=dict, description="displacement, IoU, ...")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.change not in self.KINDS:
            raise InputError(f"change.change: expected one of {self.KINDS}, found {self.change!r}")


E = TypeVar("E", bound=Entity)


class Entities(Sequence[E], Generic[E]):
    """An immutable list of entities of one type, indexable like a numpy array.

    ``ents[ents.score > 0.5]`` keeps the entities whose score exceeds 0.5; ``ents[[0, 2]]``
    picks by index; reading a field name (``ents.score``, ``ents.center_xy``) gives the stacked
    numpy array of that field.
    """

    __slots__ = ("_items",)

    def __init__(self, items: Iterable[E] = ()) -> None:
        self._items: tuple[E, ...] = tuple(items)
        types = {type(e) for e in self._items}
        if len(types) > 1:
            raise TypeError(f"Entities holds one entity type, got {sorted(t.__name__ for t in types)}")

    @classmethod
    def empty(cls) -> Entities:
        return cls(())

    @classmethod
    def merge(cls, parts: Iterable[Iterable[E]]) -> Entities:
        """Concatenate several collections into one."""
        out: list[E] = []
        for p in parts:
            out.extend(p)
        return cls(out)

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[E]:
        return iter(self._items)

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, (int, np.integer)):
            return self._items[int(index)]
        if isinstance(index, slice):
            return Entities(self._items[index])
        if isinstance(index, str):
            for e in self._items:
                if e.id == index:
                    return e
            raise KeyError(index)
        idx = np.asarray(index)
        if idx.dtype == bool:
            if idx.shape != (len(self),):
                raise ShapeError("index", f"a bool mask of length {len(self)}", idx.shape)
            return Entities(e for e, keep in zip(self._items, idx, strict=True) if keep)
        if idx.size == 0:
            return Entities()
        if idx.dtype.kind not in "iu":
            raise TypeError(f"cannot index Entities with {idx.dtype}")
        return Entities(self._items[int(i)] for i in idx.ravel())

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_"):
            raise AttributeError(name)
        if not self._items:
            return np.zeros(0)
        if not hasattr(self._items[0], name):
            raise AttributeError(f"{type(self._items[0]).__name__} has no field {name!r}")
        values = [getattr(e, name) for e in self._items]
        try:
            return np.asarray(values) if not isinstance(values[0], np.ndarray) or values[0].ndim <= 1 \
                else np.stack(values)
        except ValueError:
            return np.asarray(values, dtype=object)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Entities):
            return self._items == other._items
        if isinstance(other, (list, tuple)):
            return list(self._items) == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        name = type(self._items[0]).__name__ if self._items else "Entity"
        return f"Entities[{name}]({len(self)})"

    def ids(self) -> list[str]:
        return [e.id for e in self._items]

    def by_id(self) -> dict[str, E]:
        return {e.id: e for e in self._items}


# ------------------------------------------------------------------------------------------
# sensors
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Camera:
    """Intrinsics of one calibrated camera (pinhole with OpenCV's distortion model).

    Attributes:
        name: frame name of the camera (``"monocular"``, ``"stereo"``, ...).
        K: (3, 3) camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]].
        dist: distortion (k1, k2, p1, p2, k3) in OpenCV order (5 values; fewer are zero-padded).
        width, height: image size in pixels.

    """

    name: str = "camera"
    K: np.ndarray = field(default_factory=lambda: np.eye(3))
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    width: int = 0
    height: int = 0

    def __post_init__(self) -> None:
        K = _as_array(self.K, "camera.K", shape=(3, 3))
        d = np.asarray(self.dist, dtype=np.float64).ravel()
        if d.size > 14:
            raise ShapeError("camera.dist", "at most 14 coefficients", d.size)
        d = np.pad(d, (0, max(0, 5 - d.size)))
        d.flags.writeable = False
        if not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"camera {self.name!r}: focal lengths must be finite and > 0, found "
                             f"fx={K[0, 0]}, fy={K[1, 1]}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", d)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def from_fov(cls, width: int, height: int, *, fx: float, fy: float | None = None,
                 name: str = "camera") -> Camera:
        """A distortion-free camera with the principal point at the image centre."""
        K = np.array([[fx, 0, width / 2], [0, fy or fx, height / 2], [0, 0, 1]], dtype=np.float64)
        return cls(name=name, K=K, width=width, height=height)

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "K": self.K.tolist(), "dist": self.dist.tolist(),
                "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Camera:
        try:
            return cls(name=str(d.get("name", "camera")), K=d["K"], dist=d.get("dist", [0] * 5),
                       width=int(d.get("width", 0)), height=int(d.get("height", 0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"camera: expected K, dist, width, height; found {sorted(d)}") from exc

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (self.name == other.name and self.width == other.width and self.height == other.height
                and np.array_equal(self.K, other.K) and np.array_equal(self.dist, other.dist))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Transform:
    """A rigid transform: maps points in frame ``child`` into frame ``parent``.

    ``matrix`` is the (4, 4) homogeneous matrix ``parent_T_child``. ``depends_on`` names a
    state variable (e.g. ``"table_angle"``, degrees) when the transform changes with it: a
    revolute joint, ``parent_T_child(angle) = Rot(axis, origin, angle) @ matrix``, with ``axis``
    and ``origin`` in the parent frame (default: the parent's x axis through its origin); the
    frame graph in :mod:`reclaim.geometry` evaluates such transforms at a given state.
    """

    parent: str
    child: str
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    depends_on: str | None = None
    axis: np.ndarray | None = None
    origin: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("axis", "origin"):
            v = getattr(self, name)
            if v is not None:
                v = _as_array(v, f"transform {self.parent}<-{self.child}.{name}", shape=(3,))
                if not np.isfinite(v).all():
                    raise InputError(f"transform {self.parent}<-{self.child}: {name} has NaN/inf")
                object.__setattr__(self, name, v)
        M = _as_array(self.matrix, f"transform {self.parent}<-{self.child}", shape=(4, 4))
        if not np.isfinite(M).all():
            raise InputError(f"transform {self.parent}<-{self.child}: matrix has NaN/inf")
        R = M[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or not np.allclose(M[3], [0, 0, 0, 1]):
            raise InputError(f"transform {self.parent}<-{self.child}: not a rigid transform "
                             f"(rotation not orthonormal or last row not [0 0 0 1])")
        object.__setattr__(self, "matrix", M)

    def to_dict(self) -> dict[str, Any]:
        d = {"parent": self.parent, "child": self.child, "matrix": self.matrix.tolist(),
             "depends_on": self.depends_on}
        if self.axis is not None:
            d["axis"] = self.axis.tolist()
        if self.origin is not None:
            d["origin"] = self.origin.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Transform:
        try:
            return cls(parent=str(d["parent"]), child=str(d["child"]), matrix=d["matrix"],
                       depends_on=d.get("depends_on"), axis=d.get("axis"), origin=d.get("origin"))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"transform: expected parent, child, matrix; found {sorted(d)}") from exc

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Transform):
            return NotImplemented
        return (self.parent, self.child, self.depends_on) == (other.parent, other.child, other.depends_on) \
            and np.array_equal(self.matrix, other.matrix) and equal_values(self.axis, other.axis) \
            and equal_values(self.origin, other.origin)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Rig:
    """The calibrated sensors: cameras by frame name and the rigid transforms between frames.

    Which camera took the RGB image is ``rgb_camera``; the cloud or depth map is in the frame
    ``cloud_frame``. The geometry package builds a frame graph from ``transforms``.
    """

    cameras: dict[str, Camera] = field(default_factory=dict)
    transforms: tuple[Transform, ...] = ()
    rgb_camera: str = "monocular"
    cloud_frame: str = "stereo"

    def __post_init__(self) -> None:
        object.__setattr__(self, "cameras", dict(self.cameras))
        object.__setattr__(self, "transforms", tuple(self.transforms))

    def to_dict(self) -> dict[str, Any]:
        return {"cameras": {k: c.to_dict() for k, c in self.cameras.items()},
                "transforms": [t.to_dict() for t in self.transforms],
                "rgb_camera": self.rgb_camera, "cloud_frame": self.cloud_frame}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Rig:
        if not isinstance(d, dict):
            raise InputError(f"rig: expected an object, found {type(d).__name__}")
        cams = d.get("cameras", {})
        if not isinstance(cams, dict):
            raise InputError("rig.cameras: expected an object of cameras by name")
        return cls(cameras={k: Camera.from_dict(v) for k, v in cams.items()},
                   transforms=tuple(Transform.from_dict(t) for t in d.get("transforms", [])),
                   rgb_camera=str(d.get("rgb_camera", "monocular")),
                   cloud_frame=str(d.get("cloud_frame", "stereo")))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Rig):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Observation:
    """One look at the device: what the sensors saw at one moment.

    Attributes:
        rgb: (H, W, 3) uint8 RGB image, or None.
        cloud: (N, 3) float64 points in metres in ``rig.cloud_frame``, or None.
        depth: (H, W) float32 depth in metres aligned with ``rgb`` (0 or NaN = no depth), or None.
        cloud_fields: extra per-point fields of the cloud, each an (N,) or (N, k) array
            (``"rgb"``, ``"label"``, ``"intensity"``, ...).
        rig: calibrated cameras and frames, or None.
        timestamp: seconds since the epoch.
        table_angle_deg: tilt of the table when this was taken (0 = flat, top-down view).
        source: where it came from (file paths), for the report.
        meta: facts the readers found (format, organised cloud shape ``(height, width)`` as
            ``"organized_shape"``, number of NaN/inf points dropped as ``"n_invalid"``, ...).

    """

    rgb: np.ndarray | None = None
    cloud: np.ndarray | None = None
    depth: np.ndarray | None = None
    cloud_fields: dict[str, np.ndarray] = field(default_factory=dict)
    rig: Rig | None = None
    timestamp: float = 0.0
    table_angle_deg: float = 0.0
    source: dict[str, str] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.rgb is not None:
            rgb = np.asarray(self.rgb)
            if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
                raise ShapeError("observation.rgb", "an (H, W, 3) uint8 RGB image",
                                 f"{rgb.shape} {rgb.dtype}")
            if rgb.shape[0] == 0 or rgb.shape[1] == 0:
                raise ShapeError("observation.rgb", "a non-empty image", rgb.shape)
        if self.cloud is not None:
            c = np.asarray(self.cloud, dtype=np.float64)
            if c.ndim != 2 or c.shape[1] != 3:
                raise ShapeError("observation.cloud", "(N, 3) points", c.shape)
            object.__setattr__(self, "cloud", c)
            for k, v in self.cloud_fields.items():
                if len(v) != len(c):
                    raise ShapeError(f"observation.cloud_fields[{k!r}]", f"{len(c)} values", len(v))
        if self.depth is not None:
            d = np.asarray(self.depth, dtype=np.float32)
            if d.ndim != 2:
                raise ShapeError("observation.depth", "an (H, W) depth map", d.shape)
            if self.rgb is not None and d.shape != self.rgb.shape[:2]:
                raise ShapeError("observation.depth", f"the rgb size {self.rgb.shape[:2]}", d.shape)
            object.__setattr__(self, "depth", d)

    @property
    def image_size(self) -> tuple[int, int] | None:
        """(H, W) of the image (or depth map), None without either."""
        if self.rgb is not None:
            return int(self.rgb.shape[0]), int(self.rgb.shape[1])
        if self.depth is not None:
            return int(self.depth.shape[0]), int(self.depth.shape[1])
        return None

    def summary(self) -> dict[str, Any]:
        """What the report says about this observation (no pixel data)."""
        return clean_json({
            "image_size": list(self.image_size) if self.image_size else None,
            "n_points": None if self.cloud is None else len(self.cloud),
            "has_depth": self.depth is not None,
            "timestamp": self.timestamp,
            "table_angle_deg": self.table_angle_deg,
            "source": dict(self.source),
            "meta": self.meta,
        })


# ------------------------------------------------------------------------------------------
# scene and report
# ------------------------------------------------------------------------------------------

def _loads(text: str | bytes, where: str) -> Any:
    try:
        return json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not valid JSON ({exc})") from exc


_LISTS: dict[str, type[Entity]] = {
    "components": Component,
    "screws": Screw,
    "wires": Wire,
    "gaps": Gap,
    "predicates": Predicate,
    "affordances": Affordance,
    "changes": Change,
}


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything found in one look.

    Attributes:
        components, screws, wires, gaps, predicates, affordances, changes: entity collections.
        image_size: (H, W) of the image the pixel geometry refers to, or None.
        frame: frame of the 3-D geometry of gaps (``"stereo"``, ``"world"``, ...).
        metadata: frame-level facts (camera id, device family, seed, ...).

    """

    components: Entities[Component] = field(default_factory=Entities)
    screws: Entities[Screw] = field(default_factory=Entities)
    wires: Entities[Wire] = field(default_factory=Entities)
    gaps: Entities[Gap] = field(default_factory=Entities)
    predicates: Entities[Predicate] = field(default_factory=Entities)
    affordances: Entities[Affordance] = field(default_factory=Entities)
    changes: Entities[Change] = field(default_factory=Entities)
    image_size: tuple[int, int] | None = None
    frame: str = "camera"
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, cls in _LISTS.items():
            value = getattr(self, name)
            ents = value if isinstance(value, Entities) else Entities(value)
            for e in ents:
                if not isinstance(e, cls):
                    raise TypeError(f"scene.{name} holds {cls.__name__}, got {type(e).__name__}")
            object.__setattr__(self, name, ents)
        if self.image_size is not None:
            object.__setattr__(self, "image_size", (int(self.image_size[0]), int(self.image_size[1])))
        object.__setattr__(self, "metadata", dict(self.metadata))

    def replace(self, **changes: Any) -> Scene:
        return replace(self, **changes)

    def entities(self) -> Iterator[Entity]:
        """Every perceived entity (components, screws, wires, gaps)."""
        for name in ("components", "screws", "wires", "gaps"):
            yield from getattr(self, name)

    def get(self, id: str) -> Entity:
        """The entity with this id, from any list."""
        for name in _LISTS:
            for e in getattr(self, name):
                if e.id == id:
                    return e
        raise KeyError(id)

    def with_ids(self) -> Scene:
        """A copy where entities without an id get ``<label>_<n>`` ids, unique per list.

        ``magnet_0``, ``screw_2``; ``<kind>_<n>`` for an entity without a label.
        """
        out = {}
        for name in ("components", "screws", "wires", "gaps"):
            ents = getattr(self, name)
            used = {e.id for e in ents if e.id}
            counters: dict[str, int] = {}
            new = []
            for e in ents:
                if not e.id:
                    base = (getattr(e, "label", "") or e.kind).replace(" ", "_")
                    n = counters.get(base, 0)
                    while f"{base}_{n}" in used:
                        n += 1
                    counters[base] = n + 1
                    e = e.replace(id=f"{base}_{n}")
                    used.add(e.id)
                new.append(e)
            out[name] = Entities(new)
        return self.replace(**out)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"schema": SCHEMA}
        for name in _LISTS:
            d[name] = [e.to_dict() for e in getattr(self, name)]
        d["image_size"] = list(self.image_size) if self.image_size else None
        d["frame"] = self.frame
        d["metadata"] = clean_json(self.metadata)
        return d

    @classmethod
    def from_dict(cls, d: Any, *, where: str = "scene") -> Scene:
        if not isinstance(d, dict):
            raise InputError(f"{where}: expected a JSON object, found {type(d).__name__}")
        schema = d.get("schema")
        if schema != SCHEMA:
            raise InputError(f"{where}: expected \"schema\": \"{SCHEMA}\", found {schema!r}")
        kw: dict[str, Any] = {}
        for name, ecls in _LISTS.items():
            items = d.get(name, [])
            if not isinstance(items, list):
                raise InputError(f"{where}.{name}: expected a list, found {type(items).__name__}")
            kw[name] = Entities(ecls.from_dict(x, where=f"{where}.{name}[{i}]") for i, x in enumerate(items))
        size = d.get("image_size")
        if size is not None:
            if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) for v in size)):
                raise InputError(f"{where}.image_size: expected [height, width], found {size!r}")
            kw["image_size"] = tuple(size)
        kw["frame"] = str(d.get("frame", "camera"))
        meta = d.get("metadata", {})
        if not isinstance(meta, dict):
            raise InputError(f"{where}.metadata: expected an object")
        kw["metadata"] = meta
        return cls(**kw)

    def to_json(self, **kw: Any) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, **kw)

    @classmethod
    def from_json(cls, text: str | bytes, *, where: str = "scene") -> Scene:
        return cls.from_dict(_loads(text, where), where=where)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return all(getattr(self, n) == getattr(other, n) for n in _LISTS) and \
            self.image_size == other.image_size and self.frame == other.frame and \
            equal_values(self.metadata, other.metadata)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class SceneReport:
    """A :class:`Scene` plus what produced it: the report a planner reads.

    JSON: ``{"schema": "reclaim.scene/1", "components": [...], "screws": [...], "wires": [...],
    "gaps": [...], "predicates": [...], "affordances": [...], "changes": [...], "config": {...},
    "timings": {"screws": 0.41, ...}, "models": {"screws": "sha256:..."}, ...}``.
    """

    scene: Scene = field(default_factory=Scene)
    config: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    models: dict[str, str] = field(default_factory=dict)
    observation: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    version: str = ""
    created: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "warnings", tuple(self.warnings))
        object.__setattr__(self, "timings", {str(k): float(v) for k, v in self.timings.items()})

    def to_dict(self) -> dict[str, Any]:
        d = self.scene.to_dict()
        d.update({
            "config": clean_json(self.config),
            "timings": clean_json(self.timings),
            "models": dict(self.models),
            "observation": clean_json(self.observation),
            "warnings": list(self.warnings),
            "version": self.version,
            "created": self.created,
        })
        return d

    @classmethod
    def from_dict(cls, d: Any, *, where: str = "report") -> SceneReport:
        if not isinstance(d, dict):
            raise InputError(f"{where}: expected a JSON object, found {type(d).__name__}")
        rest = {k: d[k] for k in ("config", "timings", "models", "observation", "warnings",
                                  "version", "created") if k in d}
        scene_part = {k: v for k, v in d.items() if k not in rest}
        scene = Scene.from_dict(scene_part, where=where)
        for k in ("config", "timings", "models", "observation"):
            if k in rest and not isinstance(rest[k], dict):
                raise InputError(f"{where}.{k}: expected an object, found {type(rest[k]).__name__}")
        try:
            return cls(scene=scene, config=rest.get("config", {}), timings=rest.get("timings", {}),
                       models=rest.get("models", {}), observation=rest.get("observation", {}),
                       warnings=tuple(str(w) for w in rest.get("warnings", [])),
                       version=str(rest.get("version", "")), created=float(rest.get("created", 0.0)))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: {exc}") from exc

    def to_json(self, **kw: Any) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, **kw)

    @classmethod
    def from_json(cls, text: str | bytes, *, where: str = "report") -> SceneReport:
        return cls.from_dict(_loads(text, where), where=where)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SceneReport):
            return NotImplemented
        return self.scene == other.scene and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_text(self) -> str:
        """A plain-text rendering for people and language-model planners."""
        s = self.scene
        lines = [f"Scene ({s.frame} frame): {len(s.components)} components, {len(s.screws)} screws, "
                 f"{len(s.wires)} wires, {len(s.gaps)} gaps."]
        for c in s.components:
            lines.append(f"- {c.id}: {c.label} (score {c.score:.2f}) box {np.round(c.bbox_xyxy).astype(int).tolist()}")
        for sc in s.screws:
            ht = f" {sc.head_type}" if sc.head_type else ""
            lines.append(f"- {sc.id}: screw{ht} at ({sc.center_xy[0]:.0f}, {sc.center_xy[1]:.0f}) px,"
                         f" r={sc.radius_px:.1f} px (score {sc.score:.2f})")
        for w in s.wires:
            lines.append(f"- {w.id}: wire, {w.length_px:.0f} px long, {len(w.cut_points_xy)} cut points")
        for g in s.gaps:
            c = g.center_xyz
            lines.append(f"- {g.id}: gap of {g.volume_cm3:.2f} cm3 at ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m,"
                         f" {g.n_points} points")
        if len(s.predicates):
            lines.append("Relations:")
            lines.extend(f"- {p}" for p in s.predicates)
        if len(s.affordances):
            lines.append("Actions:")
            lines.extend(f"- {a}" for a in s.affordances)
        if len(s.changes):
            lines.append("Changes since the last look:")
            lines.extend(f"- {c.change} {c.entity or ''}".rstrip() for c in s.changes)
        if self.warnings:
            lines.append("Warnings:")
            lines.extend(f"- {w}" for w in self.warnings)
        return "\n".join(lines)


def report_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a :class:`SceneReport` as ``to_json`` writes it."""
    defs = {cls.__name__: cls.json_schema() for cls in _LISTS.values()}
    props: dict[str, Any] = {"schema": {"const": SCHEMA}}
    for name, cls in _LISTS.items():
        props[name] = {"type": "array", "items": {"$ref": f"#/$defs/{cls.__name__}"}}
    props.update({
        "image_size": {"anyOf": [{"type": "array", "items": {"type": "integer"}, "minItems": 2,
                                  "maxItems": 2}, {"type": "null"}], "description": "[height, width]"},
        "frame": {"type": "string", "description": "frame of the 3-D geometry"},
        "metadata": {"type": "object"},
        "config": {"type": "object", "description": "the configuration used"},
        "timings": {"type": "object", "additionalProperties": {"type": ["number", "null"]},
                    "description": "seconds per block"},
        "models": {"type": "object", "additionalProperties": {"type": "string"},
                   "description": "weights file hash per block"},
        "observation": {"type": "object"},
        "warnings": {"type": "array", "items": {"type": "string"}},
        "version": {"type": "string"},
        "created": {"type": "number"},
    })
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://reclaim.invalid/schema/reclaim.scene-1.json",
        "title": "reclaim SceneReport",
        "type": "object",
        "properties": props,
        "required": ["schema", *list(_LISTS)],
        "additionalProperties": False,
        "$defs": defs,
    }
