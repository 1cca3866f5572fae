"""Point-cloud files: PLY, PCD and NPY/NPZ readers and writers, and depth maps to clouds.

Readers return :class:`reclaim.scene.Observation` with ``cloud`` (N, 3) float64 metres and the
per-point ``cloud_fields``:

* ``"rgb"``: (N, 3) uint8, from PLY ``red green blue`` (or ``r g b``, ``diffuse_*``) and from
  PCD's packed ``rgb`` / ``rgba`` float or uint32 field (PCL packs ``0xAARRGGBB``);
  ``"alpha"`` (N,) uint8 where the file has an alpha channel (PLY ``alpha``, PCD ``rgba``);
* ``"normal"``: (N, 3), from PLY ``nx ny nz`` or PCD ``normal_x normal_y normal_z``;
* ``"label"`` (integer), ``"intensity"``, ``"curvature"`` and every other property or field
  by its own name, in its own dtype; PCD fields with ``COUNT`` k > 1 (e.g. ``fpfh``) and PLY
  properties ``name_0 .. name_{k-1}`` (k >= 2, same type, in a row) become one (N, k) field;
* ``"index"``: for organised clouds (PCD ``HEIGHT`` > 1, depth maps), the flat row-major
  index of each kept point in the ``height x width`` grid.

``meta`` holds ``format`` (``"ply"``, ``"pcd"``, ``"npy"``, ``"depth"``), ``encoding``,
``n_points_file`` (points in the file), ``n_invalid`` (points with a NaN/inf coordinate,
dropped unless ``drop_invalid=False``), ``organized_shape`` ``[height, width]`` for organised
clouds, ``fields`` (names of ``cloud_fields``), ``properties`` (the file's own
names and types) and ``warnings`` (list of strings).

A file that holds **zero points** (or only invalid ones) is not an error: the reader returns
an empty ``(0, 3)`` cloud, ``meta["empty"] = True`` and a line in ``meta["warnings"]``; the
caller (e.g. the gap detector) decides what an empty look means.

Every malformed input raises :class:`reclaim.errors.InputError` naming the file, what was
expected and what was found. Sizes announced by headers are checked against the bytes
present before anything is allocated, so a header claiming 10^12 points fails at once.

Writers (:func:`write_ply`, :func:`write_pcd`, :func:`write_cloud`) write to a temporary file
and rename it into place. Round trips are exact: points keep float64 (or float32 if asked),
fields keep their dtype. Limits of the formats: PLY has no 64-bit integers (int64/uint64
fields are written as 32-bit when their values fit, else refused), (N, 1) fields come back
as (N,), bool fields come back as uint8. ``binary_compressed`` PCD is written with literal
LZF runs only (valid LZF, no size gain; see :mod:`reclaim.io._lzf`).

Example:
    >>> import numpy as np, tempfile, os
    >>> pts = np.array([[0.0, 0.1, 0.5], [0.2, -0.1, 0.6]])
    >>> path = os.path.join(tempfile.mkdtemp(), "two.ply")
    >>> _ = write_ply(path, pts, {"rgb": np.array([[255, 0, 0], [0, 255, 0]], np.uint8)})
    >>> obs = read_cloud(path)
    >>> obs.cloud.shape, obs.cloud_fields["rgb"][1].tolist(), obs.meta["encoding"]
    ((2, 3), [0, 255, 0], 'binary_little_endian')
"""

from __future__ import annotations

import io
import os
import re
import struct
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..scene import Camera, Observation, Rig
from . import _lzf
from ._atomic import atomic_write

__all__ = [
    "read_cloud",
    "read_cloud_arrays",
    "read_cloud_bytes",
    "write_cloud",
    "write_ply",
    "write_pcd",
    "encode_ply",
    "encode_pcd",
    "depth_to_cloud",
    "describe_cloud",
    "CLOUD_SUFFIXES",
]

CLOUD_SUFFIXES = {".ply": "ply", ".pcd": "pcd", ".npy": "npy", ".npz": "npz"}

PLY_ENCODINGS = ("ascii", "binary_little_endian", "binary_big_endian")
PCD_ENCODINGS = ("ascii", "binary", "binary_compressed")

# PLY scalar types (names of the 1.0 spec and the int8.. aliases) -> numpy type codes
_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_PLY_NAME_OF = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
                "u4": "uint", "f4": "float", "f8": "double"}

_COLOUR_NAMES = (("red", "green", "blue"), ("r", "g", "b"),
                 ("diffuse_red", "diffuse_green", "diffuse_blue"))
_ALPHA_NAMES = ("alpha", "a", "diffuse_alpha")
_NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))

_MAX_HEADER = 1 << 20  # bytes of header we are willing to scan for PCD
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


class _Bad(Exception):
    """Internal: a malformed file; turned into InputError with the file name at the top."""


# ==========================================================================================
# public readers
# ==========================================================================================


def read_cloud(path: str | os.PathLike[str], *, drop_invalid: bool = True) -> Observation:
    """Read a PLY, PCD, NPY or NPZ point cloud into an :class:`Observation`.

    Args:
        path: the file; its format comes from the suffix (``.ply``, ``.pcd``, ``.npy``,
            ``.npz``), or from its first bytes when the suffix is unknown.
        drop_invalid: drop points with a NaN or inf coordinate (counted in
            ``meta["n_invalid"]``); organised clouds keep the grid position of every kept
            point in the ``"index"`` field.

    Returns:
        An Observation with ``cloud`` (N, 3) float64 metres, ``cloud_fields``,
        ``source={"cloud": str(path)}`` and ``meta`` (see the module docstring).

    Raises:
        InputError: missing, empty, truncated or malformed file, unknown format.
    """
    data, fmt = _load(path)
    return read_cloud_bytes(data, format=fmt, name=str(path), drop_invalid=drop_invalid)


def read_cloud_arrays(
    path: str | os.PathLike[str], *, drop_invalid: bool = False
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    """Read a cloud file into plain arrays, keeping invalid points by default.

    Returns:
        ``(points, fields, meta)``: (N, 3) float64 points, the per-point fields and the
        same ``meta`` as :func:`read_cloud`.
    """
    data, fmt = _load(path)
    return _decode(data, fmt, str(path), drop_invalid)


def read_cloud_bytes(
    data: bytes, *, format: str | None = None, name: str = "<bytes>", drop_invalid: bool = True
) -> Observation:
    """Read a cloud held in memory (an upload, a fuzz case) into an :class:`Observation`.

    Args:
        data: the file's bytes.
        format: ``"ply"``, ``"pcd"``, ``"npy"`` or ``"npz"``; None sniffs the first bytes.
        name: shown in error messages and stored as ``source["cloud"]``.
        drop_invalid: as in :func:`read_cloud`.
    """
    points, fields, meta = _decode(data, format, name, drop_invalid)
    return Observation(cloud=points, cloud_fields=fields, source={"cloud": name}, meta=meta)


def _load(path: str | os.PathLike[str]) -> tuple[bytes, str | None]:
    p = Path(path)
    if not p.exists():
        raise InputError("expected a point-cloud file, found nothing at this path", path=p)
    if not p.is_file():
        raise InputError("expected a point-cloud file, found a folder", path=p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror}", path=p) from exc
    suffix = p.suffix.lower()
    fmt = CLOUD_SUFFIXES.get(suffix)
    if fmt is None:
        fmt = _sniff(data)
        if fmt is None:
            raise InputError(
                f"unknown point-cloud extension {suffix or '(none)'!r}: expected one of "
                f"{', '.join(CLOUD_SUFFIXES)}, and the content is not PLY, PCD or NPY either",
                path=p)
    return data, fmt


def _sniff(data: bytes) -> str | None:
    head = data[:64].lstrip()
    if data[:4] in (b"ply\n", b"ply\r"):
        return "ply"
    if data[:6] == b"\x93NUMPY":
        return "npy"
    if data[:4] == b"PK\x03\x04":
        return "npz"
    if head.startswith((b"# .PCD", b"#.PCD", b"VERSION", b"FIELDS")):
        return "pcd"
    return None


def _decode(data: bytes, fmt: str | None, name: str,
            drop_invalid: bool) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise InputError(f"expected the file's bytes, found {type(data).__name__}", path=name)
    data = bytes(data)
    if not data:
        raise InputError("expected a point-cloud file, found an empty (0-byte) file", path=name)
    if fmt is None:
        fmt = _sniff(data)
        if fmt is None:
            raise InputError(f"expected a PLY, PCD or NPY file, found content starting with "
                             f"{data[:16]!r}", path=name)
    fmt = fmt.lower().lstrip(".")
    with np.errstate(all="ignore"):  # NaN payloads etc. are checked explicitly, not warned
        return _decode_checked(data, fmt, name, drop_invalid)


def _decode_checked(data: bytes, fmt: str, name: str,
                    drop_invalid: bool) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    try:
        if fmt == "ply":
            columns, meta = _parse_ply(data)
            points, fields = _assemble(columns, group=True)
        elif fmt == "pcd":
            columns, meta = _parse_pcd(data)
            points, fields = _assemble(columns, group=False)
        elif fmt in ("npy", "npz"):
            points, fields, meta = _parse_numpy(data, fmt)
        else:
            raise InputError(f"unknown cloud format {fmt!r}: expected ply, pcd, npy or npz",
                             path=name)
    except _Bad as exc:
        raise InputError(str(exc), path=name) from None
    # safety net: anything a parser did not foresee is still reported, never raised raw
    except (ValueError, IndexError, struct.error, OverflowError, TypeError, KeyError,
            EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError, RuntimeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"malformed {fmt.upper()} file ({type(exc).__name__}: {exc})",
                         path=name) from exc
    return _finish(points, fields, meta, drop_invalid)


def _finish(points: np.ndarray, fields: dict[str, np.ndarray], meta: dict[str, Any],
            drop_invalid: bool) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    valid = np.isfinite(points).all(axis=1)
    n_invalid = int(n - np.count_nonzero(valid))
    shape = meta.get("organized_shape")
    if shape is not None:
        fields["index"] = np.arange(n, dtype=np.int64)
    if drop_invalid and n_invalid:
        points = points[valid]
        fields = {k: v[valid] for k, v in fields.items()}
    meta.setdefault("warnings", [])
    meta["n_points_file"] = n
    meta["n_invalid"] = n_invalid
    meta["fields"] = list(fields)
    if len(points) == 0:
        meta["empty"] = True
        meta["warnings"].append("the file holds no points" if n == 0
                                else f"all {n} points are invalid (NaN/inf)")
    return np.ascontiguousarray(points), fields, meta


# ==========================================================================================
# columns -> points and named fields
# ==========================================================================================


def _native(a: np.ndarray) -> np.ndarray:
    if a.dtype.byteorder not in ("=", "|") and a.dtype.byteorder != _NATIVE:
        return a.astype(a.dtype.newbyteorder("="))
    return np.array(a, copy=True)


_NATIVE = "<" if np.little_endian else ">"


def _to_uint8(a: np.ndarray, what: str) -> np.ndarray:
    if a.dtype == np.uint8:
        return np.array(a, copy=True)
    a = np.asarray(a)
    if a.dtype.kind == "f":
        finite = a[np.isfinite(a)]
        scale = 255.0 if finite.size and finite.max() <= 1.0 else 1.0
        with np.errstate(over="ignore", invalid="ignore"):
            b = np.nan_to_num(a.astype(np.float64) * scale, nan=0.0, posinf=255.0, neginf=0.0)
        return np.clip(np.rint(b), 0, 255).astype(np.uint8)
    return np.clip(a.astype(np.int64), 0, 255).astype(np.uint8)


def _assemble(columns: list[tuple[str, np.ndarray]],
              *, group: bool) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Map a file's columns (in order) onto points and reclaim's field names."""
    cols = {name: arr for name, arr in columns}
    low = {name.lower(): name for name, _ in columns}
    missing = [c for c in ("x", "y", "z") if c not in low]
    if missing:
        raise _Bad(f"expected coordinate fields x, y, z; missing {', '.join(missing)} "
                   f"(found {', '.join(cols) or 'none'})")
    used: set[str] = set()
    n = len(cols[low["x"]])
    points = np.empty((n, 3), dtype=np.float64)
    for j, c in enumerate("xyz"):
        arr = cols[low[c]]
        if arr.ndim != 1:
            raise _Bad(f"expected coordinate {c} to be one value per point, found COUNT "
                       f"{arr.shape[1]}")
        points[:, j] = arr
        used.add(low[c])
    fields: dict[str, np.ndarray] = {}
    for names in _COLOUR_NAMES:
        if all(nm in low for nm in names) and "rgb" not in fields:
            fields["rgb"] = np.stack([_to_uint8(cols[low[nm]], nm) for nm in names], axis=1)
            used.update(low[nm] for nm in names)
    for nm in _ALPHA_NAMES:
        if nm in low and "rgb" in fields and "alpha" not in fields:
            fields["alpha"] = _to_uint8(cols[low[nm]], nm)
            used.add(low[nm])
    for names in _NORMAL_NAMES:
        if all(nm in low for nm in names) and "normal" not in fields:
            parts = [_native(cols[low[nm]]) for nm in names]
            if all(p.ndim == 1 for p in parts):
                dt = np.result_type(*parts)
                fields["normal"] = np.stack([p.astype(dt) for p in parts], axis=1)
                used.update(low[nm] for nm in names)
    for packed in ("rgb", "rgba"):
        if packed in low and low[packed] not in used and "rgb" not in fields:
            arr = cols[low[packed]]
            if arr.ndim == 1 and arr.dtype.itemsize == 4:
                u = _native(arr).view(np.uint32)
                fields["rgb"] = np.stack([(u >> 16) & 255, (u >> 8) & 255, u & 255],
                                         axis=1).astype(np.uint8)
                if packed == "rgba":
                    fields["alpha"] = (u >> 24).astype(np.uint8)
                used.add(low[packed])
            elif arr.ndim == 2 and arr.shape[1] in (3, 4):
                fields["rgb"] = _to_uint8(arr[:, :3], packed)
                used.add(low[packed])
    rest = [(nm, a) for nm, a in columns if nm not in used and nm != "_"]
    if group:
        rest = _group_columns(rest)
    for nm, a in rest:
        key = nm if nm not in fields else f"{nm}_{len(fields)}"
        a = _native(a)
        if nm.lower() == "label" and a.dtype.kind == "f" and a.ndim == 1:
            if np.isfinite(a).all() and np.array_equal(a, np.rint(a)) and \
                    (a.size == 0 or np.abs(a).max() < 2**53):
                a = a.astype(np.int64)
        fields[key] = a
    return points, fields


def _group_columns(cols: list[tuple[str, np.ndarray]]) -> list[tuple[str, np.ndarray]]:
    """Join PLY properties ``base_0 .. base_{k-1}`` (k >= 2, same dtype) into one (N, k)."""
    out: list[tuple[str, np.ndarray]] = []
    i = 0
    pat = re.compile(r"^(.+)_(\d+)$")
    names = {nm for nm, _ in cols}
    while i < len(cols):
        nm, a = cols[i]
        m = pat.match(nm)
        if m and m.group(2) == "0" and a.ndim == 1 and m.group(1) not in names:
            base = m.group(1)
            j = i + 1
            while j < len(cols) and cols[j][0] == f"{base}_{j - i}" and \
                    cols[j][1].dtype == a.dtype and cols[j][1].ndim == 1:
                j += 1
            if j - i >= 2:
                out.append((base, np.stack([_native(c) for _, c in cols[i:j]], axis=1)))
                i = j
                continue
        out.append((nm, a))
        i += 1
    return out


# ==========================================================================================
# PLY
# ==========================================================================================


class _PlyProp:
    __slots__ = ("name", "type", "list_type")

    def __init__(self, name: str, type_: str, list_type: str | None = None):
        self.name, self.type, self.list_type = name, type_, list_type


class _PlyElement:
    __slots__ = ("name", "count", "props")

    def __init__(self, name: str, count: int):
        self.name, self.count, self.props = name, count, []

    @property
    def has_list(self) -> bool:
        return any(p.list_type is not None for p in self.props)


def _ply_type(tok: str, line_no: int) -> str:
    t = _PLY_TYPES.get(tok.lower())
    if t is None:
        raise _Bad(f"header line {line_no}: unknown property type {tok!r} (expected one of "
                   f"char uchar short ushort int uint float double or int8..float64)")
    return t


def _int_token(tok: str, what: str, line_no: int) -> int:
    try:
        v = int(tok)
    except ValueError:
        raise _Bad(f"header line {line_no}: expected an integer {what}, found {tok!r}") from None
    if v < 0:
        raise _Bad(f"header line {line_no}: expected a non-negative {what}, found {v}")
    return v


def _parse_ply(data: bytes) -> tuple[list[tuple[str, np.ndarray]], dict[str, Any]]:
    if data[:4] not in (b"ply\n", b"ply\r") and data[:3] != b"ply":
        raise _Bad(f"expected a PLY file starting with 'ply', found {data[:16]!r}")
    end = re.search(rb"[\r\n]end_header[ \t]*(\r\n|\n|\r|$)", data)
    if end is None:
        raise _Bad("expected an 'end_header' line, found none (truncated or not a PLY header)")
    body_start = end.end()
    lines = data[: end.start()].decode("latin-1").splitlines()
    if not lines or lines[0].strip() != "ply":
        raise _Bad(f"expected 'ply' on the first line, found {lines[0][:40] if lines else ''!r}")
    encoding = None
    comments: list[str] = []
    elements: list[_PlyElement] = []
    for k, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line:
            continue
        tok = line.split()
        key = tok[0]
        if key == "format":
            if len(tok) < 2 or tok[1] not in PLY_ENCODINGS:
                raise _Bad(f"header line {k}: unknown format line {line[:60]!r} (expected "
                           f"'format ascii|binary_little_endian|binary_big_endian 1.0')")
            encoding = tok[1]
        elif key in ("comment", "obj_info"):
            comments.append(line[len(key):].strip())
        elif key == "element":
            if len(tok) != 3:
                raise _Bad(f"header line {k}: expected 'element NAME COUNT', found {line[:60]!r}")
            elements.append(_PlyElement(tok[1], _int_token(tok[2], "element count", k)))
        elif key == "property":
            if not elements:
                raise _Bad(f"header line {k}: property before any element line")
            el = elements[-1]
            if len(tok) >= 2 and tok[1] == "list":
                if len(tok) != 5:
                    raise _Bad(f"header line {k}: expected 'property list COUNT_TYPE ITEM_TYPE "
                               f"NAME', found {line[:60]!r}")
                ct = _ply_type(tok[2], k)
                if ct[0] == "f":
                    raise _Bad(f"header line {k}: list count type must be an integer type, "
                               f"found {tok[2]!r}")
                prop = _PlyProp(tok[4], _ply_type(tok[3], k), ct)
            elif len(tok) == 3:
                prop = _PlyProp(tok[2], _ply_type(tok[1], k))
            else:
                raise _Bad(f"header line {k}: expected 'property TYPE NAME', found {line[:60]!r}")
            if any(p.name == prop.name for p in el.props):
                raise _Bad(f"header line {k}: property {prop.name!r} appears twice in element "
                           f"{el.name!r}")
            el.props.append(prop)
        else:
            raise _Bad(f"header line {k}: unknown header line {line[:60]!r} (expected format, "
                       f"comment, obj_info, element or property)")
    if encoding is None:
        raise _Bad("expected a 'format ...' line in the header, found none")
    vertex = [e for e in elements if e.name == "vertex"]
    if not vertex:
        raise _Bad(f"expected an 'element vertex N' line, found elements "
                   f"{[e.name for e in elements] or 'none'}")
    if not vertex[0].props:
        raise _Bad("expected properties x, y, z for element vertex, found none")
    names = len({e.name for e in elements}) != len(elements)
    if names:
        raise _Bad("an element name appears twice in the header")
    meta: dict[str, Any] = {
        "format": "ply", "encoding": encoding, "comments": comments,
        "elements": {e.name: e.count for e in elements},
        "properties": {p.name: (f"list {p.list_type} {p.type}" if p.list_type else p.type)
                       for p in vertex[0].props},
    }
    if encoding == "ascii":
        columns, extra = _ply_ascii(data, body_start, elements, len(lines) + 2)
    else:
        columns, extra = _ply_binary(data, body_start, elements,
                                     "<" if encoding == "binary_little_endian" else ">")
    meta["warnings"] = extra
    return columns, meta


def _ply_binary(data: bytes, pos: int, elements: list[_PlyElement],
                endian: str) -> tuple[list[tuple[str, np.ndarray]], list[str]]:
    columns: list[tuple[str, np.ndarray]] = []
    n_data = len(data)
    for el in elements:
        is_vertex = el.name == "vertex" and not columns
        if not el.props:
            if el.count and is_vertex:
                raise _Bad("expected properties x, y, z for element vertex, found none")
            continue
        if not el.has_list:
            dt = np.dtype([(p.name, endian + p.type) for p in el.props])
            need = el.count * dt.itemsize
            if pos + need > n_data:
                raise _Bad(f"truncated: element {el.name!r} needs {el.count} x {dt.itemsize} = "
                           f"{need} bytes at byte {pos}, the file has {n_data - pos} left")
            if is_vertex:
                arr = np.frombuffer(data, dtype=dt, count=el.count, offset=pos)
                columns = [(p.name, arr[p.name]) for p in el.props]
            pos += need
        else:
            pos, cols = _ply_binary_lists(data, pos, el, endian, keep=is_vertex)
            if is_vertex:
                columns = cols
    return columns, []


def _ply_binary_lists(data: bytes, pos: int, el: _PlyElement, endian: str,
                      *, keep: bool) -> tuple[int, list[tuple[str, np.ndarray]]]:
    """Walk (or, when every row has the same list lengths, view at once) a list element."""
    n_data = len(data)
    if el.count == 0:
        return pos, [(p.name, np.zeros(0, endian + p.type)) for p in el.props if not p.list_type]
    # structure of the first row
    fields = []
    q = pos
    for p in el.props:
        if p.list_type is None:
            fields.append((p.name, endian + p.type))
            q += np.dtype(p.type).itemsize
        else:
            cs = np.dtype(p.list_type).itemsize
            if q + cs > n_data:
                raise _Bad(f"truncated: element {el.name!r} ends inside its first row")
            ln = int(np.frombuffer(data, endian + p.list_type, 1, q)[0])
            if ln < 0:
                raise _Bad(f"element {el.name!r}: negative list length {ln}")
            fields.append((f"{p.name}\0n", endian + p.list_type))
            if ln:
                fields.append((p.name, endian + p.type, (ln,)))
            q += cs + ln * np.dtype(p.type).itemsize
    dt = np.dtype(fields)
    if pos + el.count * dt.itemsize <= n_data:
        arr = np.frombuffer(data, dtype=dt, count=el.count, offset=pos)
        uniform = all(
            (arr[f"{p.name}\0n"] == arr[f"{p.name}\0n"][0]).all()
            for p in el.props if p.list_type is not None)
        if uniform:
            cols = [(p.name, arr[p.name]) for p in el.props if p.list_type is None] if keep else []
            return pos + el.count * dt.itemsize, cols
    # rows differ: walk them (each row is at least one byte, so this ends with the data)
    scalars: dict[str, list[Any]] = {p.name: [] for p in el.props if p.list_type is None}
    for _ in range(el.count):
        for p in el.props:
            if p.list_type is None:
                size = np.dtype(p.type).itemsize
                if pos + size > n_data:
                    raise _Bad(f"truncated: element {el.name!r} runs past the end of the file")
                if keep:
                    scalars[p.name].append(data[pos:pos + size])
                pos += size
            else:
                cs = np.dtype(p.list_type).itemsize
                if pos + cs > n_data:
                    raise _Bad(f"truncated: element {el.name!r} runs past the end of the file")
                ln = int(np.frombuffer(data, endian + p.list_type, 1, pos)[0])
                if ln < 0:
                    raise _Bad(f"element {el.name!r}: negative list length {ln}")
                pos += cs + ln * np.dtype(p.type).itemsize
                if pos > n_data:
                    raise _Bad(f"truncated: element {el.name!r} runs past the end of the file")
    cols = []
    if keep:
        for p in el.props:
            if p.list_type is None:
                cols.append((p.name, np.frombuffer(b"".join(scalars[p.name]), endian + p.type)))
    return pos, cols


def _ascii_values(body: bytes, *, first_line: int) -> np.ndarray:
    """All whitespace-separated numbers of an ascii body as float64 (C speed)."""
    if b"\0" in body:
        raise _Bad("expected ascii numbers, found NUL bytes in the data")
    try:
        return np.fromstring(body, dtype=np.float64, sep=" ")
    except ValueError:
        pass
    for m in re.finditer(rb"\S+", body):
        tok = m.group()
        try:
            float(tok)
            bad = b"_" in tok
        except ValueError:
            bad = True
        if bad:
            line = first_line + body.count(b"\n", 0, m.start())
            raise _Bad(f"line {line}: expected a number, found {tok[:30].decode('latin-1')!r}")
    raise _Bad("expected whitespace-separated numbers, found text that does not parse")


def _cast_checked(vals: np.ndarray, type_: str, what: str) -> np.ndarray:
    dt = np.dtype(type_)
    if dt.kind == "f":
        with np.errstate(over="ignore", invalid="ignore"):
            return vals.astype(dt)
    if vals.size:
        info = np.iinfo(dt)
        ok = np.isfinite(vals) & (vals == np.floor(vals)) & (vals >= info.min) & (vals <= info.max)
        if not ok.all():
            bad = float(vals[~ok][0])
            raise _Bad(f"{what}: expected {dt.name} values, found {bad!r}")
    return vals.astype(dt)


def _ply_ascii(data: bytes, pos: int, elements: list[_PlyElement],
               header_lines: int) -> tuple[list[tuple[str, np.ndarray]], list[str]]:
    body = data[pos:]
    # every value takes at least one byte: refuse absurd counts before parsing
    need_min = sum(el.count * len(el.props) for el in elements)
    if need_min > len(body) + 1:
        raise _Bad(f"truncated: the header announces at least {need_min} ascii values, the "
                   f"{len(body)}-byte body cannot hold them")
    vals = _ascii_values(body, first_line=header_lines)
    k = 0
    columns: list[tuple[str, np.ndarray]] = []
    warnings: list[str] = []
    for el in elements:
        is_vertex = el.name == "vertex" and not columns
        np_ = len(el.props)
        if not np_:
            continue
        if not el.has_list:
            n = el.count * np_
            if k + n > len(vals):
                raise _Bad(f"truncated: element {el.name!r} needs {el.count} rows x {np_} values, "
                           f"found {max(0, len(vals) - k)} values")
            if is_vertex:
                block = vals[k:k + n].reshape(el.count, np_)
                columns = [(p.name, _cast_checked(block[:, j], p.type, f"property {p.name!r}"))
                           for j, p in enumerate(el.props)]
            k += n
        else:
            k, cols = _ply_ascii_lists(vals, k, el, keep=is_vertex)
            if is_vertex:
                columns = cols
    if k < len(vals):
        warnings.append(f"{len(vals) - k} values after the last element were ignored")
    return columns, warnings


def _ply_ascii_lists(vals: np.ndarray, k: int, el: _PlyElement,
                     *, keep: bool) -> tuple[int, list[tuple[str, np.ndarray]]]:
    def length_at(i: int) -> int:
        if i >= len(vals):
            raise _Bad(f"truncated: element {el.name!r} runs past the end of the data")
        v = vals[i]
        if not (np.isfinite(v) and v == int(v) and 0 <= v <= 1 << 31):
            raise _Bad(f"element {el.name!r}: expected a list length, found {v!r}")
        return int(v)

    if el.count == 0:
        return k, [(p.name, np.zeros(0, p.type)) for p in el.props if not p.list_type]
    offsets, lens, q = [], [], k
    for p in el.props:
        offsets.append(q - k)
        if p.list_type is None:
            q += 1
        else:
            ln = length_at(q)
            lens.append((q - k, ln))
            q += 1 + ln
    width = q - k
    if k + el.count * width <= len(vals):
        block = vals[k:k + el.count * width].reshape(el.count, width)
        if all((block[:, off] == ln).all() for off, ln in lens):
            cols = [(p.name, _cast_checked(block[:, off], p.type, f"property {p.name!r}"))
                    for p, off in zip(el.props, offsets, strict=True) if p.list_type is None]
            return k + el.count * width, (cols if keep else [])
    scalars: dict[str, list[float]] = {p.name: [] for p in el.props if p.list_type is None}
    for _ in range(el.count):
        for p in el.props:
            if p.list_type is None:
                if k >= len(vals):
                    raise _Bad(f"truncated: element {el.name!r} runs past the end of the data")
                scalars[p.name].append(vals[k])
                k += 1
            else:
                k += 1 + length_at(k)
                if k > len(vals):
                    raise _Bad(f"truncated: element {el.name!r} runs past the end of the data")
    cols = [(nm, _cast_checked(np.array(v, dtype=np.float64), t, f"property {nm!r}"))
            for nm, v, t in ((p.name, scalars[p.name], p.type) for p in el.props
                             if p.list_type is None)] if keep else []
    return k, cols


# ==========================================================================================
# PCD
# ==========================================================================================

_PCD_KEYS = ("VERSION", "FIELDS", "COLUMNS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT",
             "VIEWPOINT", "POINTS", "DATA")


def _pcd_dtype(type_: str, size: int, field: str) -> str:
    if type_ == "F" and size in (4, 8):
        return f"<f{size}"
    if type_ in ("I", "U") and size in (1, 2, 4, 8):
        return f"<{type_.lower()}{size}"
    raise _Bad(f"field {field!r}: expected TYPE F with SIZE 4/8 or TYPE I/U with SIZE 1/2/4/8, "
               f"found TYPE {type_} SIZE {size}")


def _parse_pcd(data: bytes) -> tuple[list[tuple[str, np.ndarray]], dict[str, Any]]:
    header: dict[str, list[str]] = {}
    pos = 0
    line_no = 0
    encoding = None
    limit = min(len(data), _MAX_HEADER)
    while pos < limit:
        nl = data.find(b"\n", pos, limit)
        end = limit if nl < 0 else nl
        line = data[pos:end].decode("latin-1").strip()
        pos = end + 1
        line_no += 1
        if not line or line.startswith("#"):
            continue
        tok = line.split()
        key = tok[0].upper()
        if key not in _PCD_KEYS and header and re.match(r"^[-+.0-9]", line):
            raise _Bad(f"header line {line_no}: expected a 'DATA ascii|binary|binary_compressed' "
                       f"line before the point data, found {line[:40]!r}")
        if key not in _PCD_KEYS:
            raise _Bad(f"header line {line_no}: unknown header line {line[:60]!r} (expected "
                       f"{', '.join(_PCD_KEYS)})")
        if key == "COLUMNS":
            key = "FIELDS"
        if key in header:
            raise _Bad(f"header line {line_no}: {key} appears twice")
        header[key] = tok[1:]
        if key == "DATA":
            if len(tok) != 2 or tok[1].lower() not in PCD_ENCODINGS:
                raise _Bad(f"header line {line_no}: expected 'DATA ascii|binary|binary_compressed'"
                           f", found {line[:60]!r}")
            encoding = tok[1].lower()
            break
    if encoding is None:
        raise _Bad("expected a 'DATA ascii|binary|binary_compressed' line ending the header, "
                   "found none")
    pos = min(pos, len(data))
    names = header.get("FIELDS")
    if not names:
        raise _Bad("expected a FIELDS line naming the fields, found none")
    nf = len(names)

    def ints(key: str, default: int | None) -> list[int]:
        vals = header.get(key)
        if vals is None:
            if default is None:
                raise _Bad(f"expected a {key} line, found none")
            return [default] * nf
        if len(vals) != nf:
            raise _Bad(f"{key}: expected {nf} values (one per field), found {len(vals)}")
        try:
            out = [int(v) for v in vals]
        except ValueError:
            raise _Bad(f"{key}: expected integers, found {' '.join(vals)[:60]!r}") from None
        if any(v <= 0 for v in out):
            raise _Bad(f"{key}: expected positive integers, found {' '.join(vals)[:60]!r}")
        return out

    sizes = ints("SIZE", None)
    counts = ints("COUNT", 1)
    types = header.get("TYPE", ["F"] * nf)
    if len(types) != nf:
        raise _Bad(f"TYPE: expected {nf} values (one per field), found {len(types)}")
    types = [t.upper() for t in types]

    def one_int(key: str) -> int | None:
        vals = header.get(key)
        if vals is None:
            return None
        if len(vals) != 1:
            raise _Bad(f"{key}: expected one integer, found {' '.join(vals)[:60]!r}")
        try:
            v = int(vals[0])
        except ValueError:
            raise _Bad(f"{key}: expected an integer, found {vals[0][:30]!r}") from None
        if v < 0:
            raise _Bad(f"{key}: expected a non-negative integer, found {v}")
        return v

    width, height, points = one_int("WIDTH"), one_int("HEIGHT"), one_int("POINTS")
    if width is None:
        if points is None:
            raise _Bad("expected WIDTH (or POINTS) in the header, found neither")
        width, height = points, 1 if height is None else height
    height = 1 if height is None else height
    if points is None:
        points = width * height
    if points != width * height:
        raise _Bad(f"POINTS {points} != WIDTH {width} x HEIGHT {height}")
    seen: set[str] = set()
    for nm in names:
        if nm != "_" and nm in seen:
            raise _Bad(f"FIELDS: field {nm!r} appears twice")
        seen.add(nm)
    dts = [_pcd_dtype(t, s, nm) for t, s, nm in zip(types, sizes, names, strict=True)]
    point_size = sum(s * c for s, c in zip(sizes, counts, strict=True))
    viewpoint = header.get("VIEWPOINT")
    meta: dict[str, Any] = {
        "format": "pcd", "encoding": encoding,
        "version": " ".join(header.get("VERSION", [])) or None,
        "width": width, "height": height,
        "properties": {nm: f"{t}{s}" + (f"x{c}" if c > 1 else "")
                       for nm, t, s, c in zip(names, types, sizes, counts, strict=True)
                       if nm != "_"},
    }
    if viewpoint is not None:
        try:
            vp = [float(v) for v in viewpoint]
        except ValueError:
            raise _Bad(f"VIEWPOINT: expected 7 numbers, found {' '.join(viewpoint)[:60]!r}") from None
        if len(vp) != 7:
            raise _Bad(f"VIEWPOINT: expected 7 numbers (tx ty tz qw qx qy qz), found {len(vp)}")
        meta["viewpoint"] = vp
    if height > 1:
        meta["organized_shape"] = [height, width]
    warnings: list[str] = []
    body_len = len(data) - pos
    if encoding == "binary":
        need = points * point_size
        if need > body_len:
            raise _Bad(f"truncated: {points} points x {point_size} bytes = {need} bytes expected "
                       f"after the header, found {body_len}")
        dt = np.dtype([(nm if nm != "_" else f"_\0{i}", d, (c,) if c > 1 else ())
                       for i, (nm, d, c) in enumerate(zip(names, dts, counts, strict=True))])
        arr = np.frombuffer(data, dtype=dt, count=points, offset=pos)
        columns = [(nm, arr[nm]) for nm in names if nm != "_"]
    elif encoding == "binary_compressed":
        if body_len < 8:
            raise _Bad(f"truncated: expected the 8-byte compressed/uncompressed sizes after the "
                       f"header, found {body_len} bytes")
        csize, usize = struct.unpack_from("<II", data, pos)
        if csize > body_len - 8:
            raise _Bad(f"truncated: compressed block of {csize} bytes announced, "
                       f"{body_len - 8} bytes follow")
        if usize != points * point_size:
            raise _Bad(f"binary_compressed: uncompressed size {usize} != {points} points x "
                       f"{point_size} bytes")
        if points == 0:
            raw = b""
        else:
            try:
                raw = _lzf.decompress(memoryview(data)[pos + 8:pos + 8 + csize], usize)
            except _lzf.LZFError as exc:
                raise _Bad(f"corrupt LZF data: {exc}") from None
        columns = []
        off = 0
        for nm, d, s, c in zip(names, dts, sizes, counts, strict=True):
            a = np.frombuffer(raw, dtype=d, count=points * c, offset=off)
            off += points * s * c
            if nm != "_":
                columns.append((nm, a.reshape(points, c) if c > 1 else a))
    else:
        per_point = sum(counts)
        body = data[pos:]
        if points * per_point > len(body) + 1:
            raise _Bad(f"truncated: {points} points x {per_point} values announced, the "
                       f"{len(body)}-byte body cannot hold them")
        vals = _ascii_values(body, first_line=line_no + 1)
        if len(vals) < points * per_point:
            raise _Bad(f"truncated: expected {points} points x {per_point} values, found "
                       f"{len(vals)} values ({len(vals) // max(per_point, 1)} points)")
        if len(vals) > points * per_point:
            warnings.append(f"{len(vals) - points * per_point} values after the last point "
                            "were ignored")
        block = vals[: points * per_point].reshape(points, per_point)
        tokens = None
        columns = []
        j = 0
        for nm, d, c in zip(names, dts, counts, strict=True):
            sub = block[:, j:j + c] if c > 1 else block[:, j]
            j += c
            if nm == "_":
                continue
            if np.dtype(d).kind in "iu" and np.dtype(d).itemsize == 8:
                # 64-bit integers do not survive float64: parse their tokens as integers
                if tokens is None:
                    tokens = np.array(body.split()[: points * per_point]).reshape(
                        points, per_point)
                tok = tokens[:, j - c:j] if c > 1 else tokens[:, j - c]
                try:
                    columns.append((nm, tok.astype(d)))
                except (ValueError, OverflowError):
                    raise _Bad(f"field {nm!r}: expected {np.dtype(d).name} integers, found "
                               f"values that are not") from None
            elif nm in ("rgb", "rgba") and c == 1 and np.dtype(d).itemsize == 4:
                columns.append((nm, _ascii_packed_colour(sub, d)))
            else:
                columns.append((nm, _cast_checked(sub, d, f"field {nm!r}")))
    meta["warnings"] = warnings
    return columns, meta


def _ascii_packed_colour(vals: np.ndarray, dtype: str) -> np.ndarray:
    """PCL writes packed colour in ascii as the uint32 (even under TYPE F); old files wrote
    the float whose bits are the colour. Integral values are read as the former.
    """
    finite = np.isfinite(vals)
    if finite.all() and np.array_equal(vals, np.floor(vals)) and \
            (vals.size == 0 or (vals.min() >= 0 and vals.max() < 2**32)):
        return vals.astype(np.uint32)
    if np.dtype(dtype).kind == "f":
        with np.errstate(over="ignore", invalid="ignore"):
            return vals.astype(np.float32).view(np.uint32)
    return _cast_checked(vals, dtype, "field 'rgb'").view(np.uint32)


# ==========================================================================================
# NPY / NPZ
# ==========================================================================================


def _npy_array(raw: bytes, what: str) -> np.ndarray:
    """Parse one .npy blob, checking the announced shape against the bytes present."""
    f = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    except ValueError as exc:
        raise _Bad(f"{what}: not a valid .npy header ({exc})") from None
    if dtype.hasobject:
        raise _Bad(f"{what}: expected a numeric array, found dtype {dtype} (object arrays are "
                   "not loaded)")
    count = 1
    for s in shape:
        count *= s
    need = count * dtype.itemsize
    have = len(raw) - f.tell()
    if need > have:
        raise _Bad(f"{what}: truncated: shape {shape} {dtype} needs {need} bytes, found {have}")
    arr = np.frombuffer(raw, dtype=dtype, count=count, offset=f.tell())
    order = "F" if fortran else "C"
    return np.array(arr.reshape(shape, order=order), copy=True)


def _parse_numpy(data: bytes, fmt: str):
    meta: dict[str, Any] = {"format": "npy", "encoding": fmt, "warnings": []}
    extra: dict[str, np.ndarray] = {}
    if fmt == "npz" or data[:4] == b"PK\x03\x04":
        meta["encoding"] = "npz"
        try:
            zf = zipfile.ZipFile(io.BytesIO(data))
            members = {n[:-4] if n.endswith(".npy") else n: n for n in zf.namelist()}
            key = next((k for k in ("points", "cloud", "xyz") if k in members), None)
            if key is None:
                raise _Bad(f"expected an array named 'points' in the .npz, found "
                           f"{sorted(members) or 'none'}")
            arrays = {k: _npy_array(zf.read(n), f"array {k!r}") for k, n in members.items()}
        except zipfile.BadZipFile as exc:
            raise _Bad(f"expected an .npz (zip) archive, found a damaged one ({exc})") from None
        pts = arrays.pop(key)
        extra = arrays
    else:
        if data[:6] != b"\x93NUMPY":
            raise _Bad(f"expected an .npy file starting with \\x93NUMPY, found {data[:8]!r}")
        pts = _npy_array(data, "array")
    fields: dict[str, np.ndarray] = {}
    if pts.dtype.names:
        cols = [(nm, pts[nm]) for nm in pts.dtype.names]
        points, fields = _assemble(cols, group=False)
    else:
        if pts.ndim != 2 or pts.shape[1] < 3 or pts.dtype.kind not in "fiu":
            raise _Bad(f"expected an (N, 3) or (N, >=3) numeric array, found shape "
                       f"{pts.shape} dtype {pts.dtype}")
        points = pts[:, :3].astype(np.float64)
        more = pts[:, 3:]
        if more.shape[1] == 3 and not extra and _looks_like_rgb(more):
            fields["rgb"] = np.rint(more).astype(np.uint8)
        else:
            for j in range(more.shape[1]):
                fields[f"c{j + 3}"] = np.array(more[:, j], copy=True)
    ignored = []
    for k, v in extra.items():
        if v.ndim >= 1 and v.shape[0] == len(points) and v.ndim <= 2:
            fields[k] = v
        else:
            ignored.append(k)
    if ignored:
        meta["warnings"].append(f"arrays {ignored} do not have one row per point and were ignored")
    meta["properties"] = {k: str(v.dtype) for k, v in fields.items()}
    return points, fields, meta


def _looks_like_rgb(a: np.ndarray) -> bool:
    if a.size == 0 or not np.isfinite(a).all():
        return False
    return bool(a.min() >= 0 and a.max() <= 255 and a.max() > 1 and np.array_equal(a, np.rint(a)))


# ==========================================================================================
# writers
# ==========================================================================================


def _check_points(points: Any, what: str) -> np.ndarray:
    try:
        p = np.asarray(points)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: expected (N, 3) numeric points, found {type(points).__name__}") \
            from exc
    if p.size == 0 and p.ndim != 2:
        p = p.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3 or p.dtype.kind not in "fiu":
        raise InputError(f"{what}: expected (N, 3) numeric points, found shape {p.shape} "
                         f"dtype {p.dtype}")
    return p


def _prepare(points: Any, fields: Mapping[str, Any] | None, points_dtype: str, what: str
             ) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
    """Validate the inputs and return typed points and the fields as (name, array) pairs."""
    p = _check_points(points, what)
    if points_dtype not in ("float64", "float32"):
        raise InputError(f"{what}: points_dtype must be 'float64' or 'float32', found "
                         f"{points_dtype!r}")
    p = p.astype(points_dtype)
    out = []
    for name, value in (fields or {}).items():
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise InputError(f"{what}: field names must be letters, digits and _ . -, found "
                             f"{name!r}")
        a = np.asarray(value)
        if a.ndim == 0 or a.ndim > 2 or a.shape[0] != len(p):
            raise InputError(f"{what}: field {name!r}: expected ({len(p)},) or ({len(p)}, k) "
                             f"values, found shape {a.shape}")
        if a.dtype.kind == "b":
            a = a.astype(np.uint8)
        elif a.dtype.kind == "f" and a.dtype.itemsize not in (4, 8):
            a = a.astype(np.float32 if a.dtype.itemsize < 4 else np.float64)
        elif a.dtype.kind not in "fiu":
            raise InputError(f"{what}: field {name!r}: expected numbers, found dtype {a.dtype}")
        if a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        out.append((name, a))
    return p, out


def _colour(a: np.ndarray, what: str) -> np.ndarray:
    if a.ndim != 2 or a.shape[1] != 3:
        raise InputError(f"{what}: field 'rgb': expected (N, 3) uint8, found shape {a.shape}")
    if a.dtype != np.uint8:
        if a.size and (not np.isfinite(a).all() or a.min() < 0 or a.max() > 255
                       or not np.array_equal(a, np.rint(a))):
            raise InputError(f"{what}: field 'rgb': expected integers 0..255, found values "
                             f"{a.min()}..{a.max()}")
        a = a.astype(np.uint8)
    return a


def _ply_columns(p: np.ndarray, fields: list[tuple[str, np.ndarray]],
                 what: str) -> list[tuple[str, np.ndarray]]:
    cols = [("x", p[:, 0]), ("y", p[:, 1]), ("z", p[:, 2])]
    for name, a in fields:
        if name == "rgb":
            c = _colour(a, what)
            cols += [("red", c[:, 0]), ("green", c[:, 1]), ("blue", c[:, 2])]
            continue
        if name == "normal" and a.ndim == 2 and a.shape[1] == 3:
            cols += [("nx", a[:, 0]), ("ny", a[:, 1]), ("nz", a[:, 2])]
            continue
        if a.dtype.itemsize == 8 and a.dtype.kind in "iu":
            info = np.iinfo(np.int32 if a.dtype.kind == "i" else np.uint32)
            if a.size and (a.min() < info.min or a.max() > info.max):
                raise InputError(f"{what}: field {name!r}: PLY has no 64-bit integers and the "
                                 f"values {a.min()}..{a.max()} do not fit 32 bits")
            a = a.astype(info.dtype)
        if name == "alpha":
            a = a.astype(np.uint8) if a.dtype.kind in "iu" else a
        if a.ndim == 1:
            cols.append((name, a))
        else:
            cols += [(f"{name}_{j}", a[:, j]) for j in range(a.shape[1])]
    names = [c[0] for c in cols]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise InputError(f"{what}: properties {sorted(dup)} would appear twice")
    return cols


def _ascii_rows(cols: list[np.ndarray]) -> bytes:
    """Format columns as ascii rows, exactly (floats with enough digits to read back)."""
    if not cols or len(cols[0]) == 0:
        return b""
    fmts = []
    for a in cols:
        if a.dtype.kind == "f":
            fmts.append("%.9g" if a.dtype.itemsize <= 4 else "%.17g")
        else:
            fmts.append("%d")
    fmt = " ".join(fmts)
    lists = [a.tolist() for a in cols]
    return ("\n".join(fmt % row for row in zip(*lists, strict=True)) + "\n").encode("ascii")


def encode_ply(points: Any, fields: Mapping[str, Any] | None = None, *,
               encoding: str = "binary_little_endian", points_dtype: str = "float64",
               comments: tuple[str, ...] = ("written by reclaim",)) -> bytes:
    """The bytes of a PLY file holding one vertex element (see :func:`write_ply`)."""
    what = "write_ply"
    if encoding not in PLY_ENCODINGS:
        raise InputError(f"{what}: encoding must be one of {PLY_ENCODINGS}, found {encoding!r}")
    p, flist = _prepare(points, fields, points_dtype, what)
    cols = _ply_columns(p, flist, what)
    head = ["ply", f"format {encoding} 1.0"]
    head += [f"comment {c}" for c in comments]
    head.append(f"element vertex {len(p)}")
    head += [f"property {_PLY_NAME_OF[a.dtype.str[1:]]} {nm}" for nm, a in cols]
    head.append("end_header")
    header = ("\n".join(head) + "\n").encode("ascii")
    if encoding == "ascii":
        return header + _ascii_rows([a for _, a in cols])
    endian = "<" if encoding == "binary_little_endian" else ">"
    dt = np.dtype([(nm, endian + a.dtype.str[1:]) for nm, a in cols])
    rec = np.empty(len(p), dtype=dt)
    for nm, a in cols:
        rec[nm] = a
    return header + rec.tobytes()


def write_ply(path: str | os.PathLike[str], points: Any, fields: Mapping[str, Any] | None = None,
              *, encoding: str = "binary_little_endian", points_dtype: str = "float64") -> Path:
    """Write points (and per-point fields) as a PLY file, atomically.

    Args:
        path: the output file.
        points: (N, 3) points in metres.
        fields: per-point arrays by name: ``"rgb"`` (N, 3) uint8 becomes ``red green blue``,
            ``"normal"`` (N, 3) becomes ``nx ny nz``, (N, k) arrays become
            ``name_0 .. name_{k-1}``, everything else one property of its own dtype.
        encoding: ``"binary_little_endian"``, ``"binary_big_endian"`` or ``"ascii"``.
        points_dtype: ``"float64"`` (``double``, exact) or ``"float32"`` (``float``).

    Returns:
        The path written.
    """
    data = encode_ply(points, fields, encoding=encoding, points_dtype=points_dtype)
    return atomic_write(path, data)


def _pcd_type(a: np.ndarray) -> tuple[str, int]:
    return {"f": "F", "i": "I", "u": "U"}[a.dtype.kind], a.dtype.itemsize


def encode_pcd(points: Any, fields: Mapping[str, Any] | None = None, *,
               encoding: str = "binary", organized_shape: tuple[int, int] | None = None,
               points_dtype: str = "float64",
               viewpoint: tuple[float, ...] = (0, 0, 0, 1, 0, 0, 0)) -> bytes:
    """The bytes of a PCD v0.7 file (see :func:`write_pcd`)."""
    what = "write_pcd"
    if encoding not in PCD_ENCODINGS:
        raise InputError(f"{what}: encoding must be one of {PCD_ENCODINGS}, found {encoding!r}")
    p, flist = _prepare(points, fields, points_dtype, what)
    fdict = dict(flist)
    width, height = len(p), 1
    if organized_shape is not None:
        try:
            height, width = (int(v) for v in organized_shape)
        except (TypeError, ValueError):
            raise InputError(f"{what}: organized_shape must be (height, width), found "
                             f"{organized_shape!r}") from None
        if height < 1 or width < 0:
            raise InputError(f"{what}: organized_shape must be positive, found {organized_shape}")
        if height * width != len(p):
            idx = fdict.pop("index", None)
            if idx is None:
                raise InputError(f"{what}: {len(p)} points do not fill an organised "
                                 f"{height} x {width} grid, and no 'index' field places them")
            idx = np.asarray(idx)
            if idx.ndim != 1 or idx.dtype.kind not in "iu" or (idx.size and (
                    idx.min() < 0 or idx.max() >= height * width)) or \
                    len(np.unique(idx)) != len(idx):
                raise InputError(f"{what}: field 'index' must hold distinct grid positions "
                                 f"0..{height * width - 1}")
            grid = np.full((height * width, 3), np.nan, dtype=p.dtype)
            grid[idx] = p
            p = grid
            for k, a in list(fdict.items()):
                g = np.full((height * width,) + a.shape[1:], np.nan if a.dtype.kind == "f" else 0,
                            dtype=a.dtype)
                g[idx] = a
                fdict[k] = g
        elif height > 1:
            fdict.pop("index", None)  # implied by the grid order
    n = len(p)
    cols: list[tuple[str, np.ndarray, str, int, int]] = []  # name, data (n, c), type, size, count
    for j, c in enumerate("xyz"):
        cols.append((c, p[:, j:j + 1], *_pcd_type(p), 1))
    alpha = fdict.get("alpha")
    for name, a in fdict.items():
        if name == "rgb":
            c = _colour(a, what).astype(np.uint32)
            u = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
            if alpha is not None and alpha.ndim == 1:
                u |= alpha.astype(np.uint32) << 24
                cols.append(("rgba", u[:, None], "U", 4, 1))
            else:
                cols.append(("rgb", u.view(np.float32)[:, None], "F", 4, 1))
            continue
        if name == "alpha" and "rgb" in fdict and a.ndim == 1:
            continue
        if name == "normal" and a.ndim == 2 and a.shape[1] == 3:
            for j, ax in enumerate("xyz"):
                cols.append((f"normal_{ax}", a[:, j:j + 1], *_pcd_type(a), 1))
            continue
        a2 = a[:, None] if a.ndim == 1 else a
        cols.append((name, a2, *_pcd_type(a), a2.shape[1]))
    names = [c[0] for c in cols]
    dup = {nm for nm in names if names.count(nm) > 1}
    if dup:
        raise InputError(f"{what}: fields {sorted(dup)} would appear twice")
    vp = " ".join(f"{float(v):.17g}" for v in viewpoint)
    header = "\n".join([
        "# .PCD v0.7 - Point Cloud Data file format",
        "VERSION 0.7",
        "FIELDS " + " ".join(names),
        "SIZE " + " ".join(str(c[3]) for c in cols),
        "TYPE " + " ".join(c[2] for c in cols),
        "COUNT " + " ".join(str(c[4]) for c in cols),
        f"WIDTH {width}",
        f"HEIGHT {height}",
        f"VIEWPOINT {vp}",
        f"POINTS {n}",
        f"DATA {encoding}",
    ]).encode("ascii") + b"\n"
    if encoding == "ascii":
        flat = []
        for nm, a, _t, _s, _c in cols:
            if nm == "rgb":  # PCL writes packed colour as the uint32 in ascii
                a = a.view(np.uint32)
            flat += [a[:, j] for j in range(a.shape[1])]
        return header + _ascii_rows(flat)
    if encoding == "binary":
        dt = np.dtype([(nm, "<" + a.dtype.str[1:], (c,) if c > 1 else ())
                       for nm, a, _t, _s, c in cols])
        rec = np.empty(n, dtype=dt)
        for nm, a, _t, _s, c in cols:
            rec[nm] = a if c > 1 else a[:, 0]
        return header + rec.tobytes()
    raw = b"".join(np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<")).tobytes()
                   for _, a, _t, _s, _c in cols)
    comp = _lzf.compress(raw) if raw else b""
    return header + struct.pack("<II", len(comp), len(raw)) + comp


def write_pcd(path: str | os.PathLike[str], points: Any, fields: Mapping[str, Any] | None = None,
              *, encoding: str = "binary", organized_shape: tuple[int, int] | None = None,
              points_dtype: str = "float64") -> Path:
    """Write points (and per-point fields) as a PCD v0.7 file, atomically.

    Args:
        path: the output file.
        points: (N, 3) points in metres (NaN allowed: organised clouds pad with NaN).
        fields: per-point arrays by name: ``"rgb"`` (N, 3) uint8 is packed PCL-style into a
            float ``rgb`` field (or a uint32 ``rgba`` one when an ``"alpha"`` field is given),
            ``"normal"`` (N, 3) becomes ``normal_x normal_y normal_z``, (N, k) arrays one
            field with ``COUNT k``.
        encoding: ``"binary"``, ``"ascii"`` or ``"binary_compressed"`` (literal-only LZF).
        organized_shape: ``(height, width)`` of an organised cloud. With N == height x width
            the points are the grid in row-major order; with fewer points, the ``"index"``
            field (as :func:`read_cloud` gives it) places them and the rest is NaN.
        points_dtype: ``"float64"`` (exact) or ``"float32"``.

    Returns:
        The path written.
    """
    data = encode_pcd(points, fields, encoding=encoding, organized_shape=organized_shape,
                      points_dtype=points_dtype)
    return atomic_write(path, data)


def write_cloud(path: str | os.PathLike[str], cloud: Observation | Any,
                fields: Mapping[str, Any] | None = None, *, encoding: str | None = None,
                points_dtype: str = "float64") -> Path:
    """Write an Observation's cloud (or bare points) in the format the suffix names.

    Args:
        path: ``.ply``, ``.pcd``, ``.npz`` (points and every field) or ``.npy`` (points only).
        cloud: an :class:`Observation` with a cloud (its ``cloud_fields`` and, for PCD, its
            ``meta["organized_shape"]`` are written too) or (N, 3) points.
        fields: per-point fields; with an Observation they are added to its own.
        encoding: the format's encoding; None picks binary (little endian for PLY).
        points_dtype: ``"float64"`` or ``"float32"``.
    """
    organized = None
    if isinstance(cloud, Observation):
        if cloud.cloud is None:
            raise InputError("write_cloud: the observation has no cloud", path=path)
        merged = dict(cloud.cloud_fields)
        merged.update(fields or {})
        points, fields = cloud.cloud, merged
        organized = cloud.meta.get("organized_shape")
    else:
        points = cloud
    suffix = Path(path).suffix.lower()
    fmt = CLOUD_SUFFIXES.get(suffix)
    if fmt == "ply":
        return write_ply(path, points, fields, encoding=encoding or "binary_little_endian",
                         points_dtype=points_dtype)
    if fmt == "pcd":
        return write_pcd(path, points, fields, encoding=encoding or "binary",
                         organized_shape=organized, points_dtype=points_dtype)
    if fmt in ("npy", "npz"):
        p, flist = _prepare(points, fields, points_dtype, "write_cloud")
        buf = io.BytesIO()
        if fmt == "npy":
            if flist:
                raise InputError(f"write_cloud: .npy holds the points only; write .npz to keep "
                                 f"the fields {[n for n, _ in flist]}", path=path)
            np.save(buf, p)
        else:
            if any(n == "points" for n, _ in flist):
                raise InputError("write_cloud: a field may not be called 'points' in .npz",
                                 path=path)
            np.savez(buf, points=p, **dict(flist))
        return atomic_write(path, buf.getvalue())
    raise InputError(f"write_cloud: unknown extension {suffix or '(none)'!r}; expected one of "
                     f"{', '.join(CLOUD_SUFFIXES)}", path=path)


# ==========================================================================================
# depth maps
# ==========================================================================================


def depth_to_cloud(depth: np.ndarray, camera: Camera, *, rgb: np.ndarray | None = None,
                   depth_scale: float = 1.0, min_depth: float = 0.0,
                   max_depth: float = float("inf")) -> Observation:
    """Unproject a depth map through a pinhole camera into a cloud (OpenCV optical frame).

    Pixel (row v, column u) with depth z maps to ``x = (u' - cx) z / fx``,
    ``y = (v' - cy) z / fy`` where (u', v') is the pixel undistorted with ``camera.dist``
    (plain (u, v) when the distortion is zero, with the skew of ``K`` honoured). Pixel
    coordinates follow OpenCV's calibration convention (pixel centres at integers), which is
    what ``K`` refers to.

    Args:
        depth: (H, W) depth; 0, NaN and values outside ``(min_depth, max_depth]`` (after
            scaling) are skipped.
        camera: the depth camera's intrinsics; its width/height, when set, must match.
        rgb: optional (H, W, 3) uint8 image aligned with the depth; becomes field ``"rgb"``.
        depth_scale: factor to metres (0.001 for depth in millimetres).
        min_depth: smallest kept depth in metres (exclusive).
        max_depth: largest kept depth in metres (inclusive).

    Returns:
        An Observation with ``cloud`` (N, 3), fields ``"index"`` (flat pixel index) and
        ``"rgb"`` if given, ``depth`` (metres), ``meta["organized_shape"] = [H, W]``.
    """
    d = np.asarray(depth)
    if d.ndim != 2 or d.dtype.kind not in "fiu" or d.size == 0:
        raise InputError(f"depth_to_cloud: expected an (H, W) numeric depth map, found shape "
                         f"{d.shape} dtype {d.dtype}")
    h, w = d.shape
    if not isinstance(camera, Camera):
        raise InputError(f"depth_to_cloud: expected a reclaim.scene.Camera, found "
                         f"{type(camera).__name__}")
    if camera.width and camera.height and (camera.width, camera.height) != (w, h):
        raise InputError(f"depth_to_cloud: camera {camera.name!r} is {camera.width} x "
                         f"{camera.height}, the depth map is {w} x {h}")
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise InputError(f"depth_to_cloud: depth_scale must be > 0, found {depth_scale}")
    if rgb is not None:
        rgb = np.asarray(rgb)
        if rgb.shape != (h, w, 3) or rgb.dtype != np.uint8:
            raise InputError(f"depth_to_cloud: rgb must be ({h}, {w}, 3) uint8, found "
                             f"{rgb.shape} {rgb.dtype}")
    z = d.astype(np.float64).ravel() * float(depth_scale)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z > max(min_depth, 0.0)) & (z <= max_depth)
    idx = np.flatnonzero(valid)
    zv = z[idx]
    v, u = np.divmod(idx, w)
    K = camera.K
    yn = (v - K[1, 2]) / K[1, 1]
    xn = (u - K[0, 2] - K[0, 1] * yn) / K[0, 0]
    if np.any(camera.dist != 0) and len(idx):
        import cv2

        # K (with its skew) is inverted above; OpenCV then removes the distortion,
        # iterated to convergence (its default stops after 5 iterations)
        norm = cv2.undistortPoints(
            np.ascontiguousarray(np.stack([xn, yn], axis=1).reshape(-1, 1, 2)), np.eye(3),
            camera.dist, None, None, None,
            (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)).reshape(-1, 2)
        xn, yn = norm[:, 0], norm[:, 1]
    cloud = np.stack([xn * zv, yn * zv, zv], axis=1)
    fields: dict[str, np.ndarray] = {"index": idx.astype(np.int64)}
    if rgb is not None:
        fields["rgb"] = rgb.reshape(-1, 3)[idx]
    n_invalid = int(h * w - len(idx))
    meta = {"format": "depth", "encoding": str(d.dtype), "organized_shape": [h, w],
            "n_points_file": h * w, "n_invalid": n_invalid, "fields": list(fields),
            "depth_scale": float(depth_scale), "warnings": []}
    if not len(idx):
        meta["empty"] = True
        meta["warnings"].append("no pixel has a valid depth")
    rig = Rig(cameras={camera.name: camera}, rgb_camera=camera.name, cloud_frame=camera.name)
    return Observation(rgb=rgb, cloud=cloud, depth=(z.reshape(h, w)).astype(np.float32),
                       cloud_fields=fields, rig=rig, meta=meta)


# ==========================================================================================
# description
# ==========================================================================================


def describe_cloud(obs: Observation) -> dict[str, Any]:
    """A JSON-ready summary of a cloud for ``reclaim info``.

    Returns:
        ``count``, ``bounds`` (``{"min": [x, y, z], "max": [...]}``, None when empty),
        ``fields`` (name -> ``{"dtype", "shape"}``), ``format``, ``encoding``,
        ``organized_shape``, ``n_invalid``, ``source`` and ``warnings``.
    """
    if not isinstance(obs, Observation) or obs.cloud is None:
        raise InputError("describe_cloud: expected an Observation with a cloud")
    c = obs.cloud
    finite = c[np.isfinite(c).all(axis=1)]
    bounds = None
    if len(finite):
        bounds = {"min": finite.min(axis=0).tolist(), "max": finite.max(axis=0).tolist()}
    return {
        "count": int(len(c)),
        "bounds": bounds,
        "fields": {k: {"dtype": str(v.dtype), "shape": list(v.shape)}
                   for k, v in obs.cloud_fields.items()},
        "format": obs.meta.get("format"),
        "encoding": obs.meta.get("encoding"),
        "organized_shape": obs.meta.get("organized_shape"),
        "n_invalid": obs.meta.get("n_invalid", 0),
        "source": dict(obs.source),
        "warnings": list(obs.meta.get("warnings", [])),
    }
