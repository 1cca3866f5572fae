"""A frame graph of rigid transforms (like ROS tf), with joints that depend on a state.

Frames (``world``, ``table``, ``monocular``, ``stereo``, ``end_effector``, ...) are joined by
rigid transforms into a tree; :meth:`FrameGraph.lookup` gives ``target_T_source`` between any
two frames by composing (and inverting) the transforms along the path. A transform that
depends on the table angle is a revolute :class:`Joint`:

    >>> import numpy as np
    >>> g = FrameGraph()
    >>> g.add_joint("world", "table", axis=(1, 0, 0), origin=(0, 0, 0))
    >>> p = g.transform_points([[0, 1.0, 0]], "world", "table", state={"table_angle": 90})
    >>> np.round(p, 6) + 0.0
    array([[0., 0., 1.]])

Matrices are 4x4 homogeneous ``parent_T_child``: they map points given in the child frame into
the parent frame (``p_parent = parent_T_child @ p_child``). Angles in ``state`` are degrees.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import CalibrationError, InputError
from ..scene import Rig, Transform
from .camera import as_points

__all__ = ["Joint", "FrameGraph", "make_transform", "invert_transform", "rotation_about",
           "check_rigid", "state_of", "TABLE_ANGLE"]

TABLE_ANGLE = "table_angle"


def check_rigid(matrix: Any, name: str, *, atol: float = 1e-6) -> np.ndarray:
    """``matrix`` as a float64 (4, 4) rigid transform; :class:`CalibrationError` otherwise.

    Args:
        matrix: (4, 4) homogeneous matrix, or (3, 4) [R | t].
        name: what it is, for the message.
        atol: tolerance of the orthonormality test.
    """
    try:
        M = np.asarray(matrix, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{name}: expected a 4x4 matrix, found {type(matrix).__name__}") from exc
    if M.shape == (3, 4):
        M = np.vstack([M, [0.0, 0.0, 0.0, 1.0]])
    if M.shape != (4, 4):
        raise CalibrationError(f"{name}: expected a 4x4 matrix, found shape {M.shape}")
    if not np.isfinite(M).all():
        raise CalibrationError(f"{name}: matrix has NaN or inf")
    R = M[:3, :3]
    det = float(np.linalg.det(R))
    if abs(det) < 1e-9:
        raise CalibrationError(f"{name}: singular transform (det R = {det:.3g})")
    if not np.allclose(R @ R.T, np.eye(3), atol=atol) or det < 0:
        raise CalibrationError(f"{name}: not a rigid transform (R is not a rotation, det R = "
                               f"{det:.6g}, |R R^T - I| = {np.abs(R @ R.T - np.eye(3)).max():.3g})")
    if not np.allclose(M[3], [0, 0, 0, 1]):
        raise CalibrationError(f"{name}: last row must be [0 0 0 1], found {M[3].tolist()}")
    return M.copy()


def make_transform(R: Any = None, t: Any = None) -> np.ndarray:
    """A 4x4 transform from a rotation (3x3 matrix or Rodrigues 3-vector) and a translation."""
    M = np.eye(4)
    if R is not None:
        Ra = np.asarray(R, dtype=np.float64)
        if Ra.size == 3:
            import cv2

            Ra, _ = cv2.Rodrigues(Ra.reshape(3))
        M[:3, :3] = Ra.reshape(3, 3)
    if t is not None:
        M[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return M


def invert_transform(M: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (R^T, -R^T t)."""
    out = np.eye(4)
    R = M[:3, :3]
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ M[:3, 3]
    return out


def rotation_about(axis: Any, angle_deg: float, origin: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 rotation by ``angle_deg`` about the line through ``origin`` along ``axis``."""
    a = np.asarray(axis, dtype=np.float64).reshape(3)
    a = a / np.linalg.norm(a)
    th = np.radians(angle_deg)
    kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + np.sin(th) * kx + (1 - np.cos(th)) * (kx @ kx)
    o = np.asarray(origin, dtype=np.float64).reshape(3)
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = o - R @ o
    return M


@dataclass(frozen=True)
class Joint:
    """A revolute joint: ``parent_T_child(angle) = Rot(axis, origin, angle) @ parent_T_child(0)``.

    Attributes:
        parent: parent frame.
        child: child frame (it turns with the joint).
        matrix: (4, 4) ``parent_T_child`` at angle 0.
        axis: (3,) rotation axis in the parent frame (normalised on construction).
        origin: (3,) a point of the axis in the parent frame (m).
        variable: name of the state variable (degrees), ``"table_angle"``.
    """

    parent: str
    child: str
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    variable: str = TABLE_ANGLE

    def __post_init__(self) -> None:
        M = check_rigid(self.matrix, f"joint {self.parent}<-{self.child}")
        a = np.asarray(self.axis, dtype=np.float64).reshape(-1)
        o = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) < 1e-12:
            raise CalibrationError(f"joint {self.parent}<-{self.child}: axis must be a non-zero "
                                   f"3-vector, found {a.tolist()}")
        if o.shape != (3,) or not np.isfinite(o).all():
            raise CalibrationError(f"joint {self.parent}<-{self.child}: origin must be a finite "
                                   f"3-vector, found {o.tolist()}")
        object.__setattr__(self, "matrix", M)
        object.__setattr__(self, "axis", a / np.linalg.norm(a))
        object.__setattr__(self, "origin", o)

    def at(self, angle_deg: float) -> np.ndarray:
        """``parent_T_child`` at a joint angle (degrees)."""
        return rotation_about(self.axis, angle_deg, self.origin) @ self.matrix

    def to_dict(self) -> dict[str, Any]:
        return {"parent": self.parent, "child": self.child, "matrix": self.matrix.tolist(),
                "axis": self.axis.tolist(), "origin": self.origin.tolist(),
                "variable": self.variable}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Joint:
        try:
            return cls(parent=str(d["parent"]), child=str(d["child"]),
                       matrix=d.get("matrix", np.eye(4)), axis=d.get("axis", (1.0, 0.0, 0.0)),
                       origin=d.get("origin", (0.0, 0.0, 0.0)),
                       variable=str(d.get("variable", TABLE_ANGLE)))
        except KeyError as exc:
            raise CalibrationError(f"joint: expected parent, child, matrix, axis, origin; "
                                   f"found {sorted(d)}") from exc

    def to_transform(self) -> Transform:
        """The stored form: its angle-0 matrix with ``depends_on`` = the variable."""
        return Transform(parent=self.parent, child=self.child, matrix=self.matrix,
                         depends_on=self.variable, axis=self.axis, origin=self.origin)


@dataclass
class _Edge:
    parent: str
    child: str
    matrix: np.ndarray | None  # fixed parent_T_child
    joint: Joint | None


class FrameGraph:
    """Named frames joined by rigid transforms into a tree; lookups compose along paths.

    Build it by hand (:meth:`add`, :meth:`add_joint`) or from a stored :class:`Rig`
    (:meth:`from_rig`). Each frame has at most one parent; an edge that would close a loop
    is refused (as in ROS tf).
    """

    def __init__(self) -> None:
        self._edges: dict[str, _Edge] = {}  # by child
        self._adj: dict[str, set[str]] = {}

    # -- building -------------------------------------------------------------------------
    def _link(self, edge: _Edge) -> None:
        p, c = edge.parent, edge.child
        for name in (p, c):
            if not isinstance(name, str) or not name:
                raise CalibrationError(f"frame names must be non-empty strings, found {name!r}")
        if p == c:
            raise CalibrationError(f"transform {p}<-{c}: a frame cannot be its own parent")
        if c in self._edges:
            old = self._edges[c]
            raise CalibrationError(f"frame {c!r} already has parent {old.parent!r}; cannot add "
                                   f"{p}<-{c} (each frame has one parent)")
        if p in self._adj and c in self._adj and self._path(p, c) is not None:
            raise CalibrationError(f"transform {p}<-{c} would close a loop in the frame graph")
        self._edges[c] = edge
        self._adj.setdefault(p, set()).add(c)
        self._adj.setdefault(c, set()).add(p)

    def add(self, parent: str, child: str, matrix: Any) -> None:
        """Add a fixed transform.

        Args:
            parent: parent frame name.
            child: child frame name.
            matrix: (4, 4) ``parent_T_child``.
        """
        M = check_rigid(matrix, f"transform {parent}<-{child}")
        self._link(_Edge(parent, child, M, None))

    def add_joint(self, parent: str, child: str, *, matrix: Any = None, axis: Any = (1.0, 0.0, 0.0),
                  origin: Any = (0.0, 0.0, 0.0), variable: str = TABLE_ANGLE) -> None:
        """Add a revolute joint (see :class:`Joint`); ``matrix`` is ``parent_T_child`` at 0 deg."""
        j = Joint(parent, child, np.eye(4) if matrix is None else matrix, axis, origin, variable)
        self._link(_Edge(parent, child, None, j))

    def add_frame(self, name: str) -> None:
        """Declare a frame with no transform yet."""
        self._adj.setdefault(name, set())

    @classmethod
    def from_rig(cls, rig: Rig, *, joints: Iterable[Joint] = ()) -> FrameGraph:
        """Build from the rig's transforms.

        A transform with ``depends_on`` set is a joint: its parameters come from ``joints``
        (matched by parent and child), else from the transform's own ``axis``/``origin``;
        without either, the axis is the parent frame's x axis through its origin. ``matrix``
        is the transform at angle 0.
        """
        by_pair = {(j.parent, j.child): j for j in joints}
        g = cls()
        for name in rig.cameras:
            g.add_frame(name)
        for t in rig.transforms:
            if t.depends_on:
                j = by_pair.pop((t.parent, t.child), None)
                if j is None:  # the joint's axis and origin stored with the transform
                    extra = {k: v for k, v in (("axis", t.axis), ("origin", t.origin)) if v is not None}
                    j = Joint(t.parent, t.child, t.matrix, variable=t.depends_on, **extra)
                g._link(_Edge(t.parent, t.child, None, j))
            else:
                g.add(t.parent, t.child, t.matrix)
        for j in by_pair.values():
            g._link(_Edge(j.parent, j.child, None, j))
        return g

    def to_transforms(self) -> tuple[Transform, ...]:
        """The edges in stored form (joints at angle 0 with ``depends_on``)."""
        out = []
        for e in self._edges.values():
            out.append(e.joint.to_transform() if e.joint is not None
                       else Transform(parent=e.parent, child=e.child, matrix=e.matrix))
        return tuple(out)

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(e.joint for e in self._edges.values() if e.joint is not None)

    # -- queries --------------------------------------------------------------------------
    @property
    def frames(self) -> list[str]:
        return sorted(self._adj)

    def __contains__(self, frame: object) -> bool:
        return frame in self._adj

    def parent(self, frame: str) -> str | None:
        e = self._edges.get(frame)
        return None if e is None else e.parent

    def _path(self, a: str, b: str) -> list[str] | None:
        if a == b:
            return [a]
        prev: dict[str, str] = {a: a}
        q = deque([a])
        while q:
            n = q.popleft()
            for m in self._adj.get(n, ()):
                if m not in prev:
                    prev[m] = n
                    if m == b:
                        path = [b]
                        while path[-1] != a:
                            path.append(prev[path[-1]])
                        return path[::-1]
                    q.append(m)
        return None

    def _edge_matrix(self, e: _Edge, state: Mapping[str, float] | None) -> np.ndarray:
        if e.joint is None:
            return e.matrix  # type: ignore[return-value]
        var = e.joint.variable
        if state is None or var not in state:
            raise CalibrationError(f"transform {e.parent}<-{e.child} depends on {var!r}; pass "
                                   f"state={{'{var}': degrees}}")
        return e.joint.at(float(state[var]))

    def depends_on(self, target: str, source: str) -> set[str]:
        """State variables the transform between two frames depends on."""
        path = self._require_path(target, source)
        out = set()
        for a, b in zip(path[:-1], path[1:], strict=True):
            e = self._edges[b] if b in self._edges and self._edges[b].parent == a else self._edges[a]
            if e.joint is not None:
                out.add(e.joint.variable)
        return out

    def _require_path(self, target: str, source: str) -> list[str]:
        for f in (target, source):
            if f not in self._adj:
                raise CalibrationError(f"unknown frame {f!r}; known frames: {', '.join(self.frames)}")
        path = self._path(target, source)
        if path is None:
            raise CalibrationError(f"no chain of transforms between {target!r} and {source!r}")
        return path

    def lookup(self, target: str, source: str, *,
               state: Mapping[str, float] | None = None) -> np.ndarray:
        """The (4, 4) transform ``target_T_source`` (maps source-frame points into target).

        Args:
            target: frame the result maps into.
            source: frame the points are given in.
            state: values of the state variables the path depends on, e.g.
                ``{"table_angle": 45.0}`` (degrees).
        """
        state = _validate_state(state)
        path = self._require_path(target, source)
        M = np.eye(4)
        # walk target -> source: M = target_T_n1 @ n1_T_n2 @ ...
        for a, b in zip(path[:-1], path[1:], strict=True):
            e = self._edges.get(b)
            if e is not None and e.parent == a:  # a is b's parent: a_T_b stored
                M = M @ self._edge_matrix(e, state)
            else:  # b is a's parent: a_T_b = inverse of b_T_a
                M = M @ invert_transform(self._edge_matrix(self._edges[a], state))
        return M

    def transform_points(self, points: Any, target: str, source: str, *,
                         state: Mapping[str, float] | None = None) -> np.ndarray:
        """Map (N, 3) points from frame ``source`` into frame ``target`` (metres)."""
        P = as_points(points, "points", 3)
        M = self.lookup(target, source, state=state)
        return P @ M[:3, :3].T + M[:3, 3]

    def transform_directions(self, vectors: Any, target: str, source: str, *,
                             state: Mapping[str, float] | None = None) -> np.ndarray:
        """Rotate (N, 3) direction vectors from ``source`` into ``target`` (no translation)."""
        V = as_points(vectors, "vectors", 3)
        return V @ self.lookup(target, source, state=state)[:3, :3].T

    def lookup_across(self, target: str, target_state: Mapping[str, float] | None, source: str,
                      source_state: Mapping[str, float] | None, *, via: str) -> np.ndarray:
        """``target_T_source`` for points fixed in frame ``via`` while the state changes.

        A screw seen by the monocular camera with the table flat and by the stereo camera
        with the table at 45 degrees stays fixed on the table: ``via="table"`` maps it
        ``source --(source_state)--> table --(target_state)--> target``.
        """
        if via not in self._adj:
            raise CalibrationError(f"unknown frame {via!r}; known frames: {', '.join(self.frames)}")
        return self.lookup(target, via, state=target_state) @ self.lookup(via, source, state=source_state)

    def copy(self) -> FrameGraph:
        g = FrameGraph()
        g._edges = dict(self._edges)
        g._adj = {k: set(v) for k, v in self._adj.items()}
        return g

    def __repr__(self) -> str:
        edges = ", ".join(f"{e.parent}->{e.child}{'(joint)' if e.joint else ''}"
                          for e in self._edges.values())
        return f"FrameGraph({edges})"


def state_of(angle_deg: float | None) -> dict[str, float] | None:
    """``{"table_angle": angle_deg}`` (or None)."""
    return None if angle_deg is None else {TABLE_ANGLE: float(angle_deg)}


def _validate_state(state: Any) -> Mapping[str, float] | None:
    if state is None or isinstance(state, Mapping):
        return state
    raise InputError(f"state: expected a mapping like {{'table_angle': 45.0}}, found {state!r}")
