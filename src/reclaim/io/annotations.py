"""Annotation files: COCO instances and VIA 2.x (read and write), Label Studio (read).

Every reader returns the scene model's types: one :class:`reclaim.scene.Scene` per image, with
``image_size=(H, W)`` and ``metadata={"file_name": ..., "image_id": ...}``.

**Which entity an annotation becomes.** The category (COCO) or label (VIA) name decides,
case-insensitively (:func:`classify_label`):

* *screw-like* names become :class:`~reclaim.scene.Screw`: ``screw``, ``screws``, ``bolt``,
  ``artefact``/``artifact``, any name containing ``screw`` (``HexScrew``,
  ``PhillipsScrewHead``) and head-type names (``T8``, ``torx8``, ``TX10``, ``PH2``,
  ``phillips``, ``PZ1``, ``hex``, ``H2.5``, ``allen``, ``slotted``, ``pentalobe``,
  ``triwing``). ``artefact`` gives ``label="artefact"``; ``screw``/``screws`` give
  ``label="screw"``; any other screw-like name gives ``label="screw"`` and keeps the name as
  ``head_type``. A COCO screw annotation becomes a Screw when it has no segmentation or a
  near-circular one (aspect within 0.75-1.33, area within 25 % of the box's inscribed
  ellipse); its centre is the box centre and its radius the mean half-size. Otherwise it stays
  a Component.
* *wire-like* names (``wire``, ``wires``, ``cable``, ``cables``, ``cord``) become
  :class:`~reclaim.scene.Wire` (mask from the segmentation, no polylines unless reclaim wrote
  the file).
* everything else is a :class:`~reclaim.scene.Component` (mask, box, centroid, area).

Pass ``screw_labels=`` / ``wire_labels=`` (sets of names) to replace the rule. In VIA files
the shape matters too: ``circle`` and ``point`` regions are screws (a point has radius 0)
unless their label is neither screw-like nor empty, ``polyline`` regions are wires, and
``polygon``, ``rect`` and ``ellipse`` regions are rasterised into component (or wire) masks.

**Files reclaim writes carry their own entities.** Each COCO annotation written by
:func:`write_coco` has an extra key ``"reclaim"`` holding the entity's fields (and
``"kind"``); each VIA region written by :func:`write_via` has them in its region attributes
(``kind``, ``id``, ``label``, ``score``, ...). Readers use these fields, so
``Scene -> write_coco -> read_coco`` gives an equal Scene (masks exact, floats exact) and
``Scene -> write_via -> read_via`` gives equal screws and wires and equal component masks
for masks without holes. The standard fields stay authoritative for geometry: when a tool
has edited a box or mask so that it no longer matches the stored fields, the geometry is
re-derived from the standard fields.

**Pixel conventions.** Coordinates are continuous pixels with the origin at the top-left
corner of the top-left pixel (DESIGN.md), so pixel ``(col, row)`` has its centre at
``(col + 0.5, row + 0.5)``. VIA (and Label Studio) rects, circles and ellipses are
rasterised as the pixels whose centres lie inside or on the shape; hand-drawn polygons as
pycocotools rasterises COCO polygons (so one outline gives the same mask from either format).
Masks are written to VIA as the outer contours through the centres of their boundary pixels
(regions tagged ``kind``), which :func:`polygons_to_mask` (``cv2.fillPoly``: pixels whose
centres are inside, plus those on the edges) fills back pixel-exactly; holes are lost in VIA (a
region is one outer polygon), so COCO (RLE) is the lossless format for masks with holes.
Regions reclaim wrote that share an ``id`` attribute are merged into one entity (a component
of several parts); regions of other tools each become one entity, with ``<kind>_<n>`` ids.

**Image size.** COCO stores it. VIA does not: it comes from ``image_sizes={file_name: (H, W)}``,
else from the image header in ``image_dir`` (no pixel decoding), else from the ``width``/
``height`` file attributes reclaim writes, else from the extent of the regions (then
``metadata["image_size_source"] = "regions"`` and masks may be cut at the right/bottom).

Errors name the file and the JSON path of the problem, e.g.
``ann.json: images[3].width: expected an integer, found a string 'abc'``.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..scene import Component, Entity, Scene, Screw, Wire
from ._atomic import atomic_write

__all__ = [
    "CocoDataset",
    "DEFAULT_SCREW_LABELS",
    "DEFAULT_WIRE_LABELS",
    "classify_label",
    "read_coco",
    "read_coco_json",
    "coco_json",
    "write_coco",
    "read_via",
    "read_via_json",
    "via_json",
    "write_via",
    "read_label_studio",
    "read_label_studio_json",
    "read_annotations",
    "describe_annotations",
    "detect_format",
    "mask_to_polygons",
    "polygons_to_mask",
    "rle_counts",
    "clip_polygon",
]

PathLike = str | os.PathLike[str]

DEFAULT_SCREW_LABELS = frozenset({"screw", "screws", "bolt", "bolts", "artefact", "artifact"})
DEFAULT_WIRE_LABELS = frozenset({"wire", "wires", "cable", "cables", "cord"})
_ARTEFACT = frozenset({"artefact", "artifact"})
_GENERIC_SCREW = frozenset({"screw", "screws"})
_HEAD_TYPE_RE = re.compile(
    r"^(t|tx|torx|ph|phillips|pz|pozi|pozidriv|h|hex|allen|slot|slotted|flat|tri-?wing|"
    r"pentalobe|p)[\s_-]?\d*(\.\d+)?$"
)
_KINDS = {"component": Component, "screw": Screw, "wire": Wire}
_ROUND_LIMIT = 1 << 20  # fixed-point clip, and the largest size taken from region extents
_CIRCLE_POINTS = 32
_MAX_PIXELS = 1 << 30  # OpenCV's own limit on image size
_MAX_COORD = float(1 << 31)  # boxes beyond this many pixels are refused


def classify_label(name: str, *, screw_labels: Iterable[str] | None = None,
                   wire_labels: Iterable[str] | None = None) -> str:
    """Which entity kind a category or label name maps to.

    Args:
        name: the category / label name.
        screw_labels: names (case-insensitive) that are screws, replacing the default rule.
        wire_labels: names (case-insensitive) that are wires, replacing the default set.

    Returns:
        ``"screw"``, ``"wire"`` or ``"component"``.

    Example:
        >>> [classify_label(n) for n in ("T8", "PhillipsScrewHead", "cable", "platter")]
        ['screw', 'screw', 'wire', 'component']
        >>> classify_label("magnet", screw_labels={"magnet"})
        'screw'
    """
    key = str(name).strip().lower()
    if screw_labels is not None:
        if key in {str(s).strip().lower() for s in screw_labels}:
            return "screw"
    elif key in DEFAULT_SCREW_LABELS or "screw" in key or _HEAD_TYPE_RE.match(key):
        return "screw"
    wires = DEFAULT_WIRE_LABELS if wire_labels is None else {str(s).strip().lower()
                                                             for s in wire_labels}
    if key in wires:
        return "wire"
    return "component"


def _screw_label(name: str) -> tuple[str, str | None]:
    """(label, head_type) of a screw-like category name."""
    key = name.strip().lower()
    if key in _ARTEFACT:
        return "artefact", None
    if key in _GENERIC_SCREW or not key:
        return "screw", None
    return "screw", name


# ------------------------------------------------------------------------------------------
# validation helpers: every failure names the document and the JSON path
# ------------------------------------------------------------------------------------------


def _show(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        text = repr(value)
        return "a string " + (text if len(text) <= 40 else text[:37] + "...'")
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, dict):
        return f"an object with {len(value)} keys"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    return type(value).__name__


class _Doc:
    """The document being read: its name for error messages and the checks that use it."""

    def __init__(self, name: str) -> None:
        self.name = name

    def fail(self, where: str, message: str) -> InputError:
        return InputError(f"{where}: {message}" if where else message, path=self.name)

    def obj(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected an object, found {_show(value)}")
        return value

    def list(self, value: Any, where: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list, found {_show(value)}")
        return value

    def key(self, d: dict[str, Any], key: str, where: str) -> Any:
        if key not in d:
            raise self.fail(where, f"missing required key {key!r}")
        return d[key]

    def str(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise self.fail(where, f"expected a string, found {_show(value)}")
        return value

    def num(self, value: Any, where: str, *, min: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, found {_show(value)}")
        v = float(value)
        if not math.isfinite(v):
            raise self.fail(where, f"expected a finite number, found {value!r}")
        if min is not None and v < min:
            raise self.fail(where, f"expected a number >= {min:g}, found {value!r}")
        return v

    def coord(self, value: Any, where: str, *, min: float | None = None) -> float:
        """A pixel coordinate or length: finite and within +-2**31."""
        v = self.num(value, where, min=min)
        if abs(v) > _MAX_COORD:
            raise self.fail(where, f"expected pixel values within +-{_MAX_COORD:g}, found {value!r}")
        return v

    def coords(self, value: Any, where: str) -> np.ndarray:
        arr = self.nums(value, where)
        if arr.size and np.abs(arr).max() > _MAX_COORD:
            j = int(np.argmax(np.abs(arr)))
            raise self.fail(f"{where}[{j}]", f"expected pixel values within +-{_MAX_COORD:g}, "
                                             f"found {value[j]!r}")
        return arr

    def int(self, value: Any, where: str, *, min: int | None = None) -> int:
        if isinstance(value, float) and math.isfinite(value) and value == int(value):
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, f"expected an integer, found {_show(value)}")
        if min is not None and value < min:
            raise self.fail(where, f"expected an integer >= {min}, found {value}")
        return value

    def ident(self, value: Any, where: str) -> int | str:
        if isinstance(value, bool) or not isinstance(value, (int, str)):
            raise self.fail(where, f"expected an integer or string id, found {_show(value)}")
        return value

    def nums(self, value: Any, where: str) -> np.ndarray:
        items = self.list(value, where)
        for j, v in enumerate(items):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.fail(f"{where}[{j}]", f"expected a number, found {_show(v)}")
        try:
            arr = np.array(items, dtype=np.float64)
        except OverflowError as exc:
            raise self.fail(where, "a number is too large") from exc
        if arr.size and not np.isfinite(arr).all():
            j = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise self.fail(f"{where}[{j}]", f"expected a finite number, found {items[j]!r}")
        return arr

    def entity(self, cls: type[Entity], data: dict[str, Any], where: str) -> Entity:
        """Build an entity from its ``to_dict`` fields, re-raising with the document name."""
        try:
            return cls.from_dict(data, where=where)
        except InputError as exc:
            raise InputError(exc.reason, path=self.name) from exc
        except (TypeError, ValueError, OverflowError) as exc:
            raise self.fail(where, f"invalid {cls.kind} fields ({exc})") from exc


def _load_json(data: bytes | str | dict | list, doc: _Doc) -> Any:
    if not isinstance(data, (str, bytes, bytearray)):
        return data  # already parsed

    def refuse(const: str) -> Any:
        raise doc.fail("", f"not valid JSON: non-standard constant {const} (NaN/Infinity are "
                           "not JSON)")

    try:
        return json.loads(data, parse_constant=refuse)
    except InputError:
        raise
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise doc.fail("", f"not valid JSON ({exc})") from exc
    except RecursionError as exc:
        raise doc.fail("", "not valid JSON (nested too deeply)") from exc


def _read_text(path: PathLike) -> bytes:
    p = Path(path)
    if not p.exists():
        raise InputError("file not found", path=p)
    if p.is_dir():
        raise InputError("expected an annotation file, found a folder", path=p)
    data = p.read_bytes()
    if not data.strip():
        raise InputError("the file is empty", path=p)
    return data


# ------------------------------------------------------------------------------------------
# masks, RLE, polygons
# ------------------------------------------------------------------------------------------


def rle_counts(counts: str | bytes) -> np.ndarray:
    """Decode the run lengths of a compressed COCO RLE string (vectorised, with checks).

    pycocotools' decoder trusts its input; this one refuses characters outside the alphabet,
    an unfinished last number, numbers longer than 32 bits and negative runs, so a malformed
    string is reported instead of decoded into garbage.

    Args:
        counts: the ``counts`` string of a compressed RLE.

    Returns:
        (K,) int64 run lengths, starting with a run of zeros.

    Raises:
        ValueError: the string is not a valid RLE.

    Example:
        >>> from pycocotools import mask as cm
        >>> m = np.zeros((4, 5), np.uint8, order="F"); m[1:3, 2:4] = 1
        >>> rle_counts(cm.encode(m)["counts"]).tolist()
        [9, 2, 2, 2, 5]
    """
    raw = counts.encode("ascii") if isinstance(counts, str) else bytes(counts)
    if not raw:
        return np.zeros(0, dtype=np.int64)
    c = np.frombuffer(raw, dtype=np.uint8).astype(np.int64) - 48
    if c.min() < 0 or c.max() > 63:
        raise ValueError("characters outside the RLE alphabet '0'..'o'")
    more = (c & 0x20) != 0
    if more[-1]:
        raise ValueError("the last number is unfinished")
    ends = np.flatnonzero(~more)
    starts = np.concatenate([[0], ends[:-1] + 1])
    lengths = ends - starts + 1
    if lengths.max() > 7:
        raise ValueError("a run length has more than 32 bits")
    group = np.repeat(np.arange(len(ends)), lengths)
    k = np.arange(len(c)) - starts[group]
    x = np.add.reduceat((c & 0x1F) << (5 * k), starts)
    negative = (c[ends] & 0x10) != 0
    x = np.where(negative, x - (np.int64(1) << (5 * lengths)), x)
    out = x.copy()
    if len(out) > 3:  # counts[m] += counts[m - 2] for m > 2: two running sums
        out[3::2] = np.cumsum(x[3::2]) + x[1]
    if len(out) > 4:
        out[4::2] = np.cumsum(x[4::2]) + x[2]
    if (out < 0).any() or (out >= (1 << 32)).any():
        raise ValueError("negative or too large run length")
    return out


def _count(mask: np.ndarray) -> int:
    """Number of True pixels (OpenCV's countNonZero: ~15x faster than ``mask.sum()``)."""
    import cv2

    m = np.ascontiguousarray(mask)
    return int(cv2.countNonZero(m.view(np.uint8))) if m.size else 0


def _centroid(mask: np.ndarray) -> tuple[float, float]:
    """Mean (x, y) of the pixel centres of a non-empty mask (image moments)."""
    import cv2

    m = cv2.moments(np.ascontiguousarray(mask).view(np.uint8), binaryImage=True)
    return m["m10"] / m["m00"] + 0.5, m["m01"] / m["m00"] + 0.5


def _encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """COCO compressed RLE of an (H, W) bool mask (column-major copy made by cv2.transpose)."""
    import cv2
    from pycocotools import mask as cocomask

    m = np.ascontiguousarray(mask, dtype=bool).view(np.uint8)
    fortran = cv2.transpose(m).T if m.size else np.asfortranarray(m)
    return cocomask.encode(fortran)


def _decode_rle(rle: dict[str, Any]) -> np.ndarray:
    """(H, W) C-contiguous bool mask of a pycocotools RLE."""
    import cv2
    from pycocotools import mask as cocomask

    h, w = rle["size"]
    if h == 0 or w == 0:
        return np.zeros((h, w), dtype=bool)
    fortran = cocomask.decode(rle)  # (H, W) uint8 in column-major order
    return cv2.transpose(np.ascontiguousarray(fortran.T)).view(bool)


def _check_rle(seg: dict[str, Any], where: str, doc: _Doc, hw: tuple[int, int]) -> dict[str, Any]:
    """Validate a COCO RLE object; returns the pycocotools form (compressed, bytes counts)."""
    from pycocotools import mask as cocomask

    size = doc.list(doc.key(seg, "size", where), f"{where}.size")
    if len(size) != 2:
        raise doc.fail(f"{where}.size", f"expected [height, width], found {size!r}")
    h = doc.int(size[0], f"{where}.size[0]", min=0)
    w = doc.int(size[1], f"{where}.size[1]", min=0)
    if (h, w) != hw:
        raise doc.fail(f"{where}.size", f"expected the image size [{hw[0]}, {hw[1]}], found "
                                        f"[{h}, {w}]")
    counts = doc.key(seg, "counts", where)
    if isinstance(counts, list):
        arr = doc.nums(counts, f"{where}.counts")
        if arr.size and ((arr < 0).any() or (arr != np.round(arr)).any() or arr.max() >= 2**32):
            raise doc.fail(f"{where}.counts", "expected non-negative integer run lengths")
        total = int(arr.sum())
        if total != h * w:
            raise doc.fail(f"{where}.counts", f"run lengths add up to {total}, expected "
                                              f"height*width = {h * w}")
        return cocomask.frPyObjects({"size": [h, w], "counts": [int(v) for v in arr]}, h, w)
    if isinstance(counts, (str, bytes)):
        try:
            runs = rle_counts(counts)
        except (ValueError, UnicodeEncodeError) as exc:
            raise doc.fail(f"{where}.counts", f"not a compressed COCO RLE ({exc})") from exc
        total = int(runs.sum())
        if total != h * w:
            raise doc.fail(f"{where}.counts", f"run lengths add up to {total}, expected "
                                              f"height*width = {h * w}")
        raw = counts.encode("ascii") if isinstance(counts, str) else counts
        return {"size": [h, w], "counts": raw}
    raise doc.fail(f"{where}.counts", f"expected a list of run lengths or an RLE string, found "
                                      f"{_show(counts)}")


def _check_polygons(seg: list[Any], where: str, doc: _Doc) -> list[np.ndarray]:
    polys = []
    for j, poly in enumerate(seg):
        arr = doc.coords(poly, f"{where}[{j}]")
        if arr.size % 2:
            raise doc.fail(f"{where}[{j}]", f"expected x, y pairs, found an odd number "
                                            f"({arr.size}) of coordinates")
        if arr.size < 6:
            raise doc.fail(f"{where}[{j}]", f"a polygon needs at least 3 points, found "
                                            f"{arr.size // 2}")
        polys.append(arr)
    return polys


def clip_polygon(xy: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Clip a polygon to an axis-aligned box (Sutherland-Hodgman, vectorised per box side).

    Rasterisers only need the part of a polygon near the image; clipping first keeps
    far-away vertices (``1e9``) from overflowing fixed-point maths or costing time.

    Args:
        xy: (K, 2) ``(x, y)`` polygon.
        box: ``(x0, y0, x1, y1)``.

    Returns:
        (M, 2) clipped polygon; M < 3 when nothing of the polygon is inside the box.

    Example:
        >>> tri = np.array([[-10.0, 1.0], [5.0, 1.0], [5.0, 3.0]])
        >>> np.round(clip_polygon(tri, (0, 0, 4, 4)), 3).tolist()
        [[0.0, 1.0], [4.0, 1.0], [4.0, 2.867], [0.0, 2.333]]
    """
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    x0, y0, x1, y1 = box
    for axis, bound, keep_above in ((0, x0, True), (0, x1, False), (1, y0, True),
                                    (1, y1, False)):
        if len(pts) == 0:
            break
        nxt = np.roll(pts, -1, axis=0)
        inside_p = pts[:, axis] >= bound if keep_above else pts[:, axis] <= bound
        inside_q = nxt[:, axis] >= bound if keep_above else nxt[:, axis] <= bound
        cross = inside_p != inside_q
        denom = np.where(cross, nxt[:, axis] - pts[:, axis], 1.0)
        t = np.where(cross, (bound - pts[:, axis]) / denom, 0.0)
        hit = pts + t[:, None] * (nxt - pts)
        hit[:, axis] = bound
        both = np.stack([pts, hit], axis=1).reshape(-1, 2)
        keep = np.stack([inside_p, cross], axis=1).reshape(-1)
        pts = both[keep]
    return pts


def _segmentation_rle(seg: Any, where: str, doc: _Doc, hw: tuple[int, int]) -> dict | None:
    """The annotation's segmentation as one pycocotools RLE (``None`` when it has none)."""
    from pycocotools import mask as cocomask

    if seg is None or (isinstance(seg, list) and not seg):
        return None
    h, w = hw
    if isinstance(seg, list):
        polys = _check_polygons(seg, where, doc)
        box = (-1.0, -1.0, w + 1.0, h + 1.0)
        flat = [c.ravel().tolist() for c in (clip_polygon(p, box) for p in polys) if len(c) >= 3]
        if not flat:  # every part lies outside the image
            return cocomask.encode(np.zeros((h, w), dtype=np.uint8, order="F"))
        return cocomask.merge(cocomask.frPyObjects(flat, h, w))
    if isinstance(seg, dict):
        return _check_rle(seg, where, doc, hw)
    raise doc.fail(where, f"expected a list of polygons or an RLE object, found {_show(seg)}")


def mask_to_polygons(mask: np.ndarray) -> list[np.ndarray]:
    """Outer contours of a mask as polygons through the centres of its boundary pixels.

    Args:
        mask: (H, W) bool.

    Returns:
        A list of (K, 2) float64 ``(x, y)`` polygons (K >= 3; one- and two-pixel parts repeat
        their last point), in continuous pixel coordinates (pixel centres at ``i + 0.5``).
        :func:`polygons_to_mask` fills them back into the mask with its holes filled.

    Example:
        >>> m = np.zeros((5, 6), bool); m[1:4, 2:5] = True
        >>> [p.tolist() for p in mask_to_polygons(m)]
        [[[2.5, 1.5], [2.5, 3.5], [4.5, 3.5], [4.5, 1.5]]]
    """
    import cv2

    m = np.ascontiguousarray(np.asarray(mask, dtype=np.uint8))
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for c in contours:
        pts = c.reshape(-1, 2).astype(np.float64) + 0.5
        if len(pts) < 3:
            pts = np.concatenate([pts, np.repeat(pts[-1:], 3 - len(pts), axis=0)])
        out.append(pts)
    return out


def polygons_to_mask(polygons: Iterable[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """Fill polygons: the pixels whose centres are inside or on any polygon.

    Args:
        polygons: (K, 2) ``(x, y)`` arrays in continuous pixel coordinates.
        shape: (H, W) of the mask.

    Returns:
        (H, W) bool mask (the union of the polygons).
    """
    import cv2

    m = np.zeros(shape, dtype=np.uint8)
    box = (-1.0, -1.0, shape[1] + 1.0, shape[0] + 1.0)
    clipped = (clip_polygon(p, box) for p in polygons)
    pts = [_fixed(c - 0.5).reshape(-1, 1, 2) for c in clipped if len(c)]
    for p in pts:  # one call per polygon: overlapping parts are a union, not even-odd
        cv2.fillPoly(m, [p], 1, cv2.LINE_8, 8)
    return m.astype(bool)


def _fixed(xy: np.ndarray) -> np.ndarray:
    """Coordinates as OpenCV fixed point with 8 fractional bits (``shift=8``)."""
    return np.round(np.clip(xy, -_ROUND_LIMIT, _ROUND_LIMIT) * 256).astype(np.int32)


def _coco_polygon_mask(xy: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """A polygon rasterised as pycocotools rasterises COCO polygons."""
    from pycocotools import mask as cocomask

    h, w = hw
    clipped = clip_polygon(xy, (-1.0, -1.0, w + 1.0, h + 1.0))
    if len(clipped) < 3:
        return np.zeros(hw, dtype=bool)
    return _decode_rle(cocomask.merge(cocomask.frPyObjects([clipped.ravel().tolist()], h, w)))


def _ellipse_mask(cx: float, cy: float, rx: float, ry: float, theta: float,
                  shape: tuple[int, int]) -> np.ndarray:
    """Pixels whose centres lie inside or on an ellipse.

    VIA's ``theta`` is in radians and turns the x semi-axis ``rx`` towards +y (clockwise on
    screen).
    """
    m = np.zeros(shape, dtype=bool)
    c, s = math.cos(theta), math.sin(theta)
    ex = math.sqrt((rx * c) ** 2 + (ry * s) ** 2)
    ey = math.sqrt((rx * s) ** 2 + (ry * c) ** 2)
    c0 = int(np.clip(math.floor(cx - ex - 0.5), 0, shape[1]))
    c1 = int(np.clip(math.ceil(cx + ex + 0.5), 0, shape[1]))
    r0 = int(np.clip(math.floor(cy - ey - 0.5), 0, shape[0]))
    r1 = int(np.clip(math.ceil(cy + ey + 0.5), 0, shape[0]))
    if c1 <= c0 or r1 <= r0:
        return m
    dx = np.arange(c0, c1)[None, :] + 0.5 - cx
    dy = np.arange(r0, r1)[:, None] + 0.5 - cy
    u = (dx * c + dy * s) / max(rx, 1e-12)
    v = (-dx * s + dy * c) / max(ry, 1e-12)
    m[r0:r1, c0:c1] = u * u + v * v <= 1.0 + 1e-12
    return m


def _rect_mask(x: float, y: float, w: float, h: float, shape: tuple[int, int]) -> np.ndarray:
    """Pixels whose centres lie in [x, x + w) x [y, y + h)."""
    m = np.zeros(shape, dtype=bool)
    c0 = int(np.clip(math.ceil(x - 0.5), 0, shape[1]))
    c1 = int(np.clip(math.ceil(x + w - 0.5), 0, shape[1]))
    r0 = int(np.clip(math.ceil(y - 0.5), 0, shape[0]))
    r1 = int(np.clip(math.ceil(y + h - 0.5), 0, shape[0]))
    m[r0:r1, c0:c1] = True
    return m


def _circle_polygon(cx: float, cy: float, r: float) -> list[float]:
    t = np.linspace(0, 2 * np.pi, _CIRCLE_POINTS, endpoint=False)
    return np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1).ravel().tolist()


def _near_circular(area: float, w: float, h: float) -> bool:
    if w <= 0 or h <= 0:
        return False
    if not 0.75 <= w / h <= 4 / 3:
        return False
    return 0.75 <= area / (math.pi * w * h / 4) <= 1.25


# ------------------------------------------------------------------------------------------
# COCO
# ------------------------------------------------------------------------------------------


@dataclass
class CocoDataset:
    """A COCO instances file in reclaim's types.

    Attributes:
        scenes: one Scene per image, keyed by ``file_name`` (in the file's order).
        categories: ``[{"id", "name", "supercategory"}, ...]`` as in the file.
        info: the file's ``info`` object.
        licenses: the file's ``licenses`` list.
    """

    scenes: dict[str, Scene] = field(default_factory=dict)
    categories: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    licenses: list[Any] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.scenes)


_IMAGE_KEYS = ("id", "file_name", "width", "height", "reclaim")
_SCENE_EXTRA_LISTS = ("gaps", "predicates", "affordances", "changes")


def read_coco(path: PathLike, *, image_dir: PathLike | None = None,
              screw_labels: Iterable[str] | None = None,
              wire_labels: Iterable[str] | None = None,
              load_masks: bool = True) -> CocoDataset:
    """Read a COCO instances JSON file.

    Polygons (one or several parts), RLE (compressed or uncompressed, ``iscrowd`` style) and
    box-only annotations are read; masks are decoded with pycocotools as ``annToMask`` does.

    Args:
        path: the JSON file.
        image_dir: folder of the images; used for images whose ``width``/``height`` are
            missing (read from the image header).
        screw_labels: category names that are screws (replaces the default rule).
        wire_labels: category names that are wires (replaces the default set).
        load_masks: decode masks; with ``False`` components and wires have ``mask=None``
            (a 4608x3288 mask takes 15 MB, so a large data set may not fit in memory).

    Returns:
        The :class:`CocoDataset`.

    Raises:
        InputError: the file is missing, not JSON, or not a valid COCO document; the message
            names the JSON path of the problem.
    """
    p = Path(path)
    return read_coco_json(_read_text(p), name=str(p), image_dir=image_dir,
                          screw_labels=screw_labels, wire_labels=wire_labels,
                          load_masks=load_masks)


def read_coco_json(data: bytes | str | dict, *, name: str = "<memory>",
                   image_dir: PathLike | None = None,
                   screw_labels: Iterable[str] | None = None,
                   wire_labels: Iterable[str] | None = None,
                   load_masks: bool = True) -> CocoDataset:
    """Read a COCO instances document from bytes, text or a parsed dict (see :func:`read_coco`).

    Args:
        data: the JSON text (or the already parsed object).
        name: what error messages call the document.
        image_dir: as :func:`read_coco`.
        screw_labels: as :func:`read_coco`.
        wire_labels: as :func:`read_coco`.
        load_masks: as :func:`read_coco`.

    Returns:
        The :class:`CocoDataset`.
    """
    doc = _Doc(name)
    return _parse_coco(_load_json(data, doc), doc, image_dir=image_dir,
                       screw_labels=screw_labels, wire_labels=wire_labels,
                       load_masks=load_masks, stats=None)


def _parse_coco(top: Any, doc: _Doc, *, image_dir: PathLike | None,
                screw_labels: Iterable[str] | None, wire_labels: Iterable[str] | None,
                load_masks: bool, stats: Counter | None) -> CocoDataset:
    from pycocotools import mask as cocomask

    screw_labels = None if screw_labels is None else frozenset(screw_labels)
    wire_labels = None if wire_labels is None else frozenset(wire_labels)
    top = doc.obj(top, "")
    images = doc.list(doc.key(top, "images", ""), "images")
    anns = doc.list(top.get("annotations", []), "annotations")
    cats = doc.list(top.get("categories", []), "categories")
    info = doc.obj(top.get("info", {}) or {}, "info")
    licenses = doc.list(top.get("licenses", []) or [], "licenses")

    # -- categories -------------------------------------------------------------------------
    categories: list[dict[str, Any]] = []
    cat_by_id: dict[Any, str] = {}
    for i, c in enumerate(cats):
        w = f"categories[{i}]"
        c = doc.obj(c, w)
        cid = doc.ident(doc.key(c, "id", w), f"{w}.id")
        cname = doc.str(doc.key(c, "name", w), f"{w}.name")
        if cid in cat_by_id:
            raise doc.fail(f"{w}.id", f"duplicate category id {cid!r}")
        cat_by_id[cid] = cname
        entry = {"id": cid, "name": cname,
                 "supercategory": str(c.get("supercategory", "") or "")}
        categories.append(entry)

    # -- images -----------------------------------------------------------------------------
    img_by_id: dict[Any, dict[str, Any]] = {}
    order: list[Any] = []
    names: set[str] = set()
    for i, im in enumerate(images):
        w = f"images[{i}]"
        im = doc.obj(im, w)
        iid = doc.ident(doc.key(im, "id", w), f"{w}.id")
        fname = doc.str(doc.key(im, "file_name", w), f"{w}.file_name")
        if iid in img_by_id:
            raise doc.fail(f"{w}.id", f"duplicate image id {iid!r}")
        if fname in names:
            raise doc.fail(f"{w}.file_name", f"duplicate file_name {fname!r}")
        names.add(fname)
        if ("width" not in im or "height" not in im) and image_dir is not None:
            from .images import read_image_size

            height, width = read_image_size(Path(image_dir) / fname)
        else:
            width = doc.int(doc.key(im, "width", w), f"{w}.width", min=1)
            height = doc.int(doc.key(im, "height", w), f"{w}.height", min=1)
            _check_pixels((height, width), doc, w)
        extra = doc.obj(im.get("reclaim", {}) or {}, f"{w}.reclaim")
        meta = {"file_name": fname, "image_id": iid}
        meta.update({k: v for k, v in im.items() if k not in _IMAGE_KEYS})
        img_by_id[iid] = {"hw": (height, width), "meta": meta, "extra": extra, "where": w,
                          "components": [], "screws": [], "wires": []}
        order.append(iid)

    # -- annotations ------------------------------------------------------------------------
    for i, a in enumerate(anns):
        w = f"annotations[{i}]"
        a = doc.obj(a, w)
        iid = doc.key(a, "image_id", w)
        if isinstance(iid, (dict, list)) or iid not in img_by_id:
            raise doc.fail(f"{w}.image_id", f"{_show(iid)} is not the id of any entry in images")
        cid = doc.key(a, "category_id", w)
        if isinstance(cid, (dict, list)) or cid not in cat_by_id:
            raise doc.fail(f"{w}.category_id",
                           f"{_show(cid)} is not the id of any entry in categories")
        img = img_by_id[iid]
        hw = img["hw"]
        cname = cat_by_id[cid]
        bbox = None
        if a.get("bbox") is not None:
            bbox = doc.coords(a["bbox"], f"{w}.bbox")
            if bbox.shape != (4,):
                raise doc.fail(f"{w}.bbox", f"expected [x, y, width, height], found "
                                            f"{len(bbox)} numbers")
            if bbox[2] < 0 or bbox[3] < 0:
                raise doc.fail(f"{w}.bbox", f"negative width or height {bbox[2:].tolist()}")
        seg = a.get("segmentation")
        rle = _segmentation_rle(seg, f"{w}.segmentation", doc, hw)
        if stats is not None:
            stats["rle" if isinstance(seg, dict) else "polygon" if rle is not None else "bbox"] += 1
        if rle is None and bbox is None:
            raise doc.fail(w, "an annotation needs a segmentation or a bbox")
        score = 1.0
        if "score" in a and a["score"] is not None:
            score = doc.num(a["score"], f"{w}.score")
            if not 0 <= score <= 1:
                raise doc.fail(f"{w}.score", f"expected a number in [0, 1], found {score!r}")
        if bbox is None:
            bbox = np.asarray(cocomask.toBbox(rle), dtype=np.float64)
        area = float(cocomask.area(rle)) if rle is not None else float(bbox[2] * bbox[3])
        extra = a.get("reclaim")
        need_mask = rle is not None and load_masks
        if need_mask and isinstance(extra, dict):  # screws written by reclaim have no mask
            need_mask = extra.get("kind") != "screw"
        elif need_mask and extra is None:  # nor do screw heads outlined by a circle
            need_mask = not (classify_label(cname, screw_labels=screw_labels,
                                            wire_labels=wire_labels) == "screw"
                             and _near_circular(area, float(bbox[2]), float(bbox[3])))
        mask = _decode_rle(rle) if need_mask else None
        if extra is not None:
            ent = _coco_reclaim_entity(doc, extra, f"{w}.reclaim", bbox=bbox, mask=mask,
                                       area=area, has_seg=rle is not None, load_masks=load_masks)
        else:
            ent = _coco_entity(cname, bbox=bbox, mask=mask, area=area, rle=rle, score=score,
                               screw_labels=screw_labels, wire_labels=wire_labels)
        img[ent.kind + "s"].append(ent)

    scenes: dict[str, Scene] = {}
    for iid in order:
        img = img_by_id[iid]
        kw: dict[str, Any] = {}
        extra = img["extra"]
        for lst in _SCENE_EXTRA_LISTS:
            if lst in extra:
                items = doc.list(extra[lst], f"{img['where']}.reclaim.{lst}")
                try:
                    part = Scene.from_dict({"schema": "reclaim.scene/1", lst: items},
                                           where=f"{img['where']}.reclaim") if items else None
                except InputError as exc:
                    raise InputError(exc.reason, path=doc.name) from exc
                except (TypeError, ValueError) as exc:
                    raise doc.fail(f"{img['where']}.reclaim.{lst}", str(exc)) from exc
                if part is not None:
                    kw[lst] = getattr(part, lst)
        if "frame" in extra:
            kw["frame"] = doc.str(extra["frame"], f"{img['where']}.reclaim.frame")
        try:
            scene = Scene(components=img["components"], screws=img["screws"], wires=img["wires"],
                          image_size=img["hw"], metadata=img["meta"], **kw)
        except InputError as exc:
            raise InputError(exc.reason, path=doc.name) from exc
        if any(not e.id for e in scene.entities()):
            scene = scene.with_ids()
        scenes[img["meta"]["file_name"]] = scene
    return CocoDataset(scenes=scenes, categories=categories, info=dict(info),
                       licenses=list(licenses))


def _coco_entity(cname: str, *, bbox: np.ndarray, mask: np.ndarray | None, area: float,
                 rle: dict | None, score: float, screw_labels: frozenset | None,
                 wire_labels: frozenset | None) -> Entity:
    """Entity of a plain (foreign) COCO annotation."""
    kind = classify_label(cname, screw_labels=screw_labels, wire_labels=wire_labels)
    x, y, bw, bh = (float(v) for v in bbox)
    if kind == "screw" and (rle is None or _near_circular(area, bw, bh)):
        label, head = _screw_label(cname)
        return Screw(label=label, head_type=head, score=score,
                     center_xy=(x + bw / 2, y + bh / 2), radius_px=(bw + bh) / 4)
    if kind == "wire":
        return Wire(label=cname, score=score, mask=mask)
    bbox_xyxy = np.array([x, y, x + bw, y + bh])
    if mask is not None and _count(mask):
        center = _centroid(mask)
    else:
        center = (x + bw / 2, y + bh / 2)
    return Component(label=cname, score=score, bbox_xyxy=bbox_xyxy, center_xy=center,
                     mask=mask, area_px=int(round(area)))


def _coco_reclaim_entity(doc: _Doc, extra: Any, where: str, *, bbox: np.ndarray,
                         mask: np.ndarray | None, area: float, has_seg: bool,
                         load_masks: bool) -> Entity:
    """Entity of an annotation reclaim wrote (its ``"reclaim"`` key), checked against geometry."""
    extra = doc.obj(extra, where)
    kind = doc.key(extra, "kind", where)
    if not isinstance(kind, str) or kind not in _KINDS:
        raise doc.fail(f"{where}.kind", f"expected one of {sorted(_KINDS)}, found {_show(kind)}")
    cls = _KINDS[kind]
    fields_ = {k: v for k, v in extra.items() if k not in ("kind", "mask")}
    ent = doc.entity(cls, fields_, where)
    x, y, bw, bh = (float(v) for v in bbox)
    if isinstance(ent, Screw):
        cx, cy = ent.center_xy
        r = ent.radius_px
        want = np.array([cx - r, cy - r, 2 * r, 2 * r])
        if not np.allclose(want, bbox, rtol=1e-9, atol=1e-6):  # box edited by another tool
            ent = ent.replace(center_xy=np.array([x + bw / 2, y + bh / 2]), radius_px=(bw + bh) / 4)
        return ent
    if isinstance(ent, Component):
        if mask is not None:
            ent = ent.replace(mask=mask)
            if ent.area_px != _count(mask):  # mask edited: geometry from the standard fields
                center = _centroid(mask) if _count(mask) else (x + bw / 2, y + bh / 2)
                ent = ent.replace(bbox_xyxy=np.array([x, y, x + bw, y + bh]),
                                  center_xy=np.asarray(center), area_px=_count(mask))
        elif not has_seg and not np.allclose(
                [ent.bbox_xyxy[0], ent.bbox_xyxy[1], ent.bbox_xyxy[2] - ent.bbox_xyxy[0],
                 ent.bbox_xyxy[3] - ent.bbox_xyxy[1]], bbox, rtol=1e-9, atol=1e-6):
            ent = ent.replace(bbox_xyxy=np.array([x, y, x + bw, y + bh]),
                              center_xy=np.array([x + bw / 2, y + bh / 2]),
                              area_px=int(round(area)))
        return ent
    if mask is not None:
        ent = ent.replace(mask=mask)
    return ent


def _scenes_of(obj: Any) -> dict[str, Scene]:
    """Normalise a CocoDataset, a {file_name: Scene} mapping, a Scene or Scenes to a dict."""
    if isinstance(obj, CocoDataset):
        return dict(obj.scenes)
    if isinstance(obj, Scene):
        obj = [obj]
    if isinstance(obj, Mapping):
        out = {}
        for k, s in obj.items():
            if not isinstance(s, Scene):
                raise InputError(f"scenes[{k!r}]: expected a Scene, found {type(s).__name__}")
            out[str(k)] = s
        return out
    out = {}
    for i, s in enumerate(obj):
        if not isinstance(s, Scene):
            raise InputError(f"scenes[{i}]: expected a Scene, found {type(s).__name__}")
        fname = str(s.metadata.get("file_name") or f"image_{i}.png")
        if fname in out:
            raise InputError(f"scenes[{i}]: duplicate file_name {fname!r}")
        out[fname] = s
    return out


def _scene_size(scene: Scene, fname: str) -> tuple[int, int]:
    if scene.image_size is not None:
        hw = scene.image_size
    else:
        shapes = {e.mask.shape for e in (*scene.components, *scene.wires) if e.mask is not None}
        if len(shapes) != 1:
            raise InputError(f"scene {fname!r}: image_size is not set and cannot be taken from "
                             "the masks")
        hw = shapes.pop()
    if hw[0] <= 0 or hw[1] <= 0:
        raise InputError(f"scene {fname!r}: expected a positive image_size, found {hw}")
    for e in (*scene.components, *scene.wires):
        if e.mask is not None and e.mask.shape != tuple(hw):
            raise InputError(f"scene {fname!r}: {e.kind} {e.id!r} has a mask of shape "
                             f"{e.mask.shape}, expected the image size {tuple(hw)}")
    return int(hw[0]), int(hw[1])


def _fields_json(e: Entity, *, skip: Iterable[str]) -> dict[str, Any]:
    """``e.to_dict()`` without the fields in ``skip`` (which are not encoded: masks cost)."""
    return {f.name: f.metadata["kind"].encode(getattr(e, f.name)) for f in fields(e)
            if "kind" in f.metadata and f.name not in skip}


def _category_name(e: Entity) -> list[str]:
    if isinstance(e, Screw):
        return [n for n in (e.head_type, e.label, "screw") if n]
    return [n for n in (e.label, e.kind) if n]


def _finite(e: Entity, name: str, value: Any, fname: str) -> None:
    if not np.isfinite(np.asarray(value, dtype=np.float64)).all():
        raise InputError(f"scene {fname!r}: {e.kind} {e.id!r}: {name} is not finite: "
                         f"{np.asarray(value).tolist()}")


def coco_json(dataset_or_scenes: Any, *, categories: Iterable[str | dict] | None = None,
              info: dict[str, Any] | None = None) -> dict[str, Any]:
    """The COCO instances document of scenes (see :func:`write_coco`)."""
    from pycocotools import mask as cocomask

    from .._codec import clean_json

    scenes = _scenes_of(dataset_or_scenes)
    fixed = categories is not None
    if categories is None and isinstance(dataset_or_scenes, CocoDataset):
        categories = dataset_or_scenes.categories
    cat_list: list[dict[str, Any]] = []
    cat_id: dict[str, Any] = {}
    for i, c in enumerate(categories or []):
        entry = {"id": i + 1, "name": c, "supercategory": ""} if isinstance(c, str) else \
            {"id": c["id"], "name": str(c["name"]), "supercategory": str(c.get("supercategory", ""))}
        if entry["name"] in cat_id:
            raise InputError(f"categories[{i}]: duplicate category name {entry['name']!r}")
        cat_id[entry["name"]] = entry["id"]
        cat_list.append(entry)

    def category(e: Entity, fname: str) -> Any:
        names = _category_name(e)
        for n in names:
            if n in cat_id:
                return cat_id[n]
        if fixed:
            raise InputError(f"scene {fname!r}: {e.kind} {e.id!r} has label {names[0]!r}, which "
                             f"is not among the categories {sorted(cat_id)}")
        used = {c["id"] for c in cat_list if isinstance(c["id"], int)}
        new = max(used, default=0) + 1
        cat_id[names[0]] = new
        cat_list.append({"id": new, "name": names[0], "supercategory": ""})
        return new

    images, anns = [], []
    used_ids = {s.metadata.get("image_id") for s in scenes.values()}
    next_id = 1
    for fname, scene in scenes.items():
        h, w = _scene_size(scene, fname)
        iid = scene.metadata.get("image_id")
        if isinstance(iid, bool) or not isinstance(iid, (int, str)) or \
                sum(1 for s in scenes.values() if s.metadata.get("image_id") == iid) > 1:
            while next_id in used_ids:
                next_id += 1
            iid = next_id
            used_ids.add(iid)
        image: dict[str, Any] = {"id": iid, "file_name": fname, "width": w, "height": h}
        for k, v in scene.metadata.items():
            if k not in ("file_name", "image_id", *_IMAGE_KEYS):
                image[k] = clean_json(v)
        extra: dict[str, Any] = {}
        if scene.frame != "camera":
            extra["frame"] = scene.frame
        for lst in _SCENE_EXTRA_LISTS:
            if len(getattr(scene, lst)):
                extra[lst] = [e.to_dict() for e in getattr(scene, lst)]
        if extra:
            image["reclaim"] = extra
        images.append(image)
        for e in (*scene.components, *scene.screws, *scene.wires):
            ann: dict[str, Any] = {"id": len(anns) + 1, "image_id": iid,
                                   "category_id": category(e, fname), "iscrowd": 0}
            mask = getattr(e, "mask", None)
            if isinstance(e, Screw):
                _finite(e, "center_xy", e.center_xy, fname)
                _finite(e, "radius_px", e.radius_px, fname)
                cx, cy = (float(v) for v in e.center_xy)
                r = float(e.radius_px)
                ann["bbox"] = [cx - r, cy - r, 2 * r, 2 * r]
                ann["segmentation"] = [_circle_polygon(cx, cy, r)] if r > 0 else []
                ann["area"] = math.pi * r * r
                ann["attributes"] = {"radius_px": r, "head_type": e.head_type}
            elif mask is not None:
                rle = _encode_mask(mask)
                ann["segmentation"] = {"size": [h, w], "counts": rle["counts"].decode("ascii")}
                ann["area"] = _count(mask)
                if isinstance(e, Component):
                    _finite(e, "bbox_xyxy", e.bbox_xyxy, fname)
                    x0, y0, x1, y1 = (float(v) for v in e.bbox_xyxy)
                    ann["bbox"] = [x0, y0, x1 - x0, y1 - y0]
                else:
                    ann["bbox"] = [float(v) for v in cocomask.toBbox(rle)]
            elif isinstance(e, Component):
                _finite(e, "bbox_xyxy", e.bbox_xyxy, fname)
                x0, y0, x1, y1 = (float(v) for v in e.bbox_xyxy)
                ann["bbox"] = [x0, y0, x1 - x0, y1 - y0]
                ann["segmentation"] = []
                ann["area"] = float(e.area_px) if e.area_px else (x1 - x0) * (y1 - y0)
            else:  # a wire without a mask: box around its polylines
                pts = np.concatenate([p for p in e.polylines] or [np.zeros((0, 2))])
                _finite(e, "polylines", pts, fname)
                if len(pts):
                    lo, hi = pts.min(axis=0), pts.max(axis=0)
                    ann["bbox"] = [float(lo[0]), float(lo[1]), float(hi[0] - lo[0]),
                                   float(hi[1] - lo[1])]
                else:
                    ann["bbox"] = [0.0, 0.0, 0.0, 0.0]
                ann["segmentation"] = []
                ann["area"] = 0.0
            ann["score"] = clean_json(e.score)
            entity = _fields_json(e, skip=("mask",))
            ann["reclaim"] = {"kind": e.kind, **entity}
            if isinstance(e, Wire):
                ann["polylines"] = entity["polylines"]
            anns.append(ann)
    return {"info": clean_json(info if info is not None else (
                dataset_or_scenes.info if isinstance(dataset_or_scenes, CocoDataset) else
                {"description": "written by reclaim"})),
            "licenses": clean_json(dataset_or_scenes.licenses
                                   if isinstance(dataset_or_scenes, CocoDataset) else []),
            "images": images, "annotations": anns, "categories": cat_list}


def write_coco(path: PathLike, dataset_or_scenes: Any, *,
               categories: Iterable[str | dict] | None = None,
               info: dict[str, Any] | None = None, indent: int | None = None) -> Path:
    """Write scenes as a COCO instances JSON file (atomically).

    Components and wires with masks get a compressed RLE segmentation (lossless), ``area``
    (mask pixels) and ``bbox`` ``[x, y, w, h]``; screws get their box, a 32-point circle
    polygon, ``area = pi r^2`` and ``"attributes": {"radius_px", "head_type"}``; wires also
    get ``"polylines"``. Every annotation has ``iscrowd: 0``, ``"score"`` and the extra key
    ``"reclaim"`` holding the entity's fields, so :func:`read_coco` restores it exactly.
    Scene metadata (other than ``file_name``/``image_id``) goes into the image entry.

    Args:
        path: output file.
        dataset_or_scenes: a :class:`CocoDataset`, a ``{file_name: Scene}`` mapping, a Scene
            or a list of Scenes (named by ``metadata["file_name"]``).
        categories: category names or ``{"id", "name", "supercategory"}`` dicts; every
            entity's category name (screw: ``head_type``, else ``label``; others: ``label``,
            else the kind) must be among them. Default: the dataset's categories plus every
            name found, in order of appearance.
        info: the ``info`` object.
        indent: JSON indentation (``None``: compact).

    Returns:
        The path written.

    Raises:
        InputError: a scene without image size, a mask of the wrong shape, non-finite
            geometry, or a label outside ``categories``.
    """
    doc = coco_json(dataset_or_scenes, categories=categories, info=info)
    return atomic_write(path, json.dumps(doc, indent=indent, allow_nan=False))


# ------------------------------------------------------------------------------------------
# VIA 2.x
# ------------------------------------------------------------------------------------------

_LABEL_KEYS = ("label", "class", "name", "type", "category")
_SHAPE_FIELDS = {"screw": ("center_xy", "radius_px"), "wire": ("polylines", "mask"),
                 "component": ("mask",)}
_VIA_SETTINGS = {
    "ui": {"annotation_editor_height": 25, "annotation_editor_fontsize": 0.8,
           "leftsidebar_width": 18,
           "image_grid": {"img_height": 80, "rshape_fill": "none", "rshape_fill_opacity": 0.3,
                          "rshape_stroke": "yellow", "rshape_stroke_width": 2,
                          "show_region_shape": True, "show_image_policy": "all"},
           "image": {"region_label": "label", "region_color": "label",
                     "region_label_font": "10px Sans",
                     "on_image_annotation_editor_placement": "NEAR_REGION"}},
    "core": {"buffer_size": 18, "filepath": {}, "default_filepath": ""},
    "project": {"name": "reclaim"},
}


def read_via(path: PathLike, *, image_dir: PathLike | None = None,
             image_sizes: Mapping[str, tuple[int, int]] | None = None,
             label_key: str | None = None, screw_labels: Iterable[str] | None = None,
             wire_labels: Iterable[str] | None = None,
             load_masks: bool = True) -> dict[str, Scene]:
    """Read a VIA 2.x project or region export (VIA 1.x ``regions`` dicts too).

    Args:
        path: the JSON file: a project (``_via_settings``, ``_via_img_metadata``, ...) or an
            export ``{"<file><size>": {"filename", "size", "regions", "file_attributes"}}``.
        image_dir: folder of the images, for their sizes (headers only).
        image_sizes: ``{file_name: (H, W)}``, taking precedence over everything else.
        label_key: the region attribute holding the label; default: the first of
            ``label``, ``class``, ``name``, ``type``, ``category``, else the only attribute.
        screw_labels: as :func:`read_coco`.
        wire_labels: as :func:`read_coco`.
        load_masks: rasterise component/wire masks (``False``: ``mask=None``).

    Returns:
        ``{file_name: Scene}`` in the file's order; ``metadata["image_id"]`` is the VIA key.

    Raises:
        InputError: not JSON or not a VIA document; the message names the JSON path.
    """
    p = Path(path)
    return read_via_json(_read_text(p), name=str(p), image_dir=image_dir,
                         image_sizes=image_sizes, label_key=label_key,
                         screw_labels=screw_labels, wire_labels=wire_labels,
                         load_masks=load_masks)


def read_via_json(data: bytes | str | dict, *, name: str = "<memory>",
                  image_dir: PathLike | None = None,
                  image_sizes: Mapping[str, tuple[int, int]] | None = None,
                  label_key: str | None = None, screw_labels: Iterable[str] | None = None,
                  wire_labels: Iterable[str] | None = None,
                  load_masks: bool = True) -> dict[str, Scene]:
    """Read a VIA document from bytes, text or a parsed dict (see :func:`read_via`).

    Args:
        data: the JSON text (or the already parsed object).
        name: what error messages call the document.
        image_dir: as :func:`read_via`.
        image_sizes: as :func:`read_via`.
        label_key: as :func:`read_via`.
        screw_labels: as :func:`read_via`.
        wire_labels: as :func:`read_via`.
        load_masks: as :func:`read_via`.

    Returns:
        ``{file_name: Scene}``.
    """
    doc = _Doc(name)
    return _parse_via(_load_json(data, doc), doc, image_dir=image_dir, image_sizes=image_sizes,
                      label_key=label_key, screw_labels=screw_labels, wire_labels=wire_labels,
                      load_masks=load_masks, stats=None)


def _via_entries(top: Any, doc: _Doc) -> tuple[dict[str, Any], str]:
    top = doc.obj(top, "")
    if "_via_img_metadata" in top:
        return doc.obj(top["_via_img_metadata"], "_via_img_metadata"), "_via_img_metadata"
    if any(k.startswith("_via_") for k in top):
        raise doc.fail("", "a VIA project needs the key '_via_img_metadata'")
    return top, ""


def _label_of(attrs: dict[str, Any], label_key: str | None) -> str:
    if label_key is not None:
        value = attrs.get(label_key, "")
    else:
        value = ""
        for k in _LABEL_KEYS:
            if k in attrs:
                value = attrs[k]
                break
        else:
            others = [k for k in attrs if k not in ("kind", "id", "score")]
            if len(others) == 1:
                value = attrs[others[0]]
    if isinstance(value, dict):  # checkbox attribute: {"option": true, ...}
        value = next((k for k, v in value.items() if v), "")
    if value is None or isinstance(value, (list, dict)):
        return ""
    return str(value)


def _coerce(kind_name: str, value: Any) -> Any:
    """Undo what VIA's editor does to attribute values (numbers and lists become strings)."""
    if not isinstance(value, str):
        return value
    if kind_name in ("float", "int"):
        try:
            v = float(value)
        except ValueError:
            return value
        if kind_name == "int" and math.isfinite(v) and v == int(v):
            return int(v)
        return v
    if kind_name in ("vector", "array", "polylines", "json", "strs"):
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return value
    return value


def _region_fields(cls: type[Entity], attrs: dict[str, Any], tagged: bool) -> dict[str, Any]:
    """Entity fields stored in region attributes (all of them when reclaim wrote the file)."""
    skip = set(_SHAPE_FIELDS[cls.kind])
    out: dict[str, Any] = {}
    for f in fields(cls):
        k = f.metadata.get("kind")
        if k is None or f.name in skip or f.name == "label" or f.name not in attrs:
            continue
        if not tagged and f.name != "score":
            continue
        value = _coerce(k.name, attrs[f.name])
        if not tagged:  # foreign files: keep a usable score, ignore anything else
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not 0 <= value <= 1:
                continue
        out[f.name] = value
    return out


def _parse_via(top: Any, doc: _Doc, *, image_dir: PathLike | None,
               image_sizes: Mapping[str, tuple[int, int]] | None, label_key: str | None,
               screw_labels: Iterable[str] | None, wire_labels: Iterable[str] | None,
               load_masks: bool, stats: Counter | None) -> dict[str, Scene]:
    screw_labels = None if screw_labels is None else frozenset(screw_labels)
    wire_labels = None if wire_labels is None else frozenset(wire_labels)
    entries, prefix = _via_entries(top, doc)
    scenes: dict[str, Scene] = {}
    for key, entry in entries.items():
        w0 = f"{prefix}[{json.dumps(key)}]"
        entry = doc.obj(entry, w0)
        fname = doc.str(doc.key(entry, "filename", w0), f"{w0}.filename")
        if fname in scenes:
            raise doc.fail(f"{w0}.filename", f"duplicate filename {fname!r}")
        if "size" in entry and entry["size"] is not None:
            doc.int(entry["size"], f"{w0}.size", min=-1)
        regions = doc.key(entry, "regions", w0)
        if isinstance(regions, dict):  # VIA 1.x: {"0": {...}, "1": {...}}
            items = [(f"{w0}.regions[{json.dumps(k)}]", r) for k, r in regions.items()]
        else:
            regions = doc.list(regions, f"{w0}.regions")
            items = [(f"{w0}.regions[{j}]", r) for j, r in enumerate(regions)]
        fattrs = doc.obj(entry.get("file_attributes", {}) or {}, f"{w0}.file_attributes")

        parsed = []
        for where, r in items:
            r = doc.obj(r, where)
            sa = doc.obj(doc.key(r, "shape_attributes", where), f"{where}.shape_attributes")
            ra = doc.obj(r.get("region_attributes", {}) or {}, f"{where}.region_attributes")
            parsed.append((where, _via_shape(sa, f"{where}.shape_attributes", doc), ra))
            if stats is not None:
                stats[parsed[-1][1]["name"]] += 1

        hw, source = _via_size(fname, fattrs, parsed, image_sizes, image_dir, doc, w0)
        groups: dict[tuple[str, str], dict[str, Any]] = {}
        plain: list[tuple[int, Entity]] = []
        for n, (where, shape, ra) in enumerate(parsed):
            _via_region(n, where, shape, ra, hw, doc, groups, plain, label_key=label_key,
                        screw_labels=screw_labels, wire_labels=wire_labels,
                        load_masks=load_masks)
        for (kind, _), g in groups.items():
            plain.append((g["order"], _via_group_entity(kind, g, doc)))
        plain.sort(key=lambda t: t[0])
        lists: dict[str, list[Entity]] = {"components": [], "screws": [], "wires": []}
        for _, e in plain:
            lists[e.kind + "s"].append(e)
        meta: dict[str, Any] = {"file_name": fname, "image_id": key}
        extra_attrs = {k: v for k, v in fattrs.items() if k not in ("width", "height")}
        if extra_attrs:
            meta["file_attributes"] = extra_attrs
        if source == "regions":
            meta["image_size_source"] = "regions"
        scene = Scene(image_size=hw, metadata=meta, **lists)
        if any(not e.id for e in scene.entities()):
            scene = scene.with_ids()
        scenes[fname] = scene
    return scenes


def _via_shape(sa: dict[str, Any], where: str, doc: _Doc) -> dict[str, Any]:
    """Validate a region's shape_attributes; returns {"name", ...numbers/arrays}."""
    name = doc.str(doc.key(sa, "name", where), f"{where}.name")
    out: dict[str, Any] = {"name": name}
    if name in ("polygon", "polyline"):
        xs = doc.coords(doc.key(sa, "all_points_x", where), f"{where}.all_points_x")
        ys = doc.coords(doc.key(sa, "all_points_y", where), f"{where}.all_points_y")
        if len(xs) != len(ys):
            raise doc.fail(where, f"all_points_x has {len(xs)} values, all_points_y {len(ys)}")
        need = 3 if name == "polygon" else 2
        if len(xs) < need:
            raise doc.fail(f"{where}.all_points_x", f"a {name} needs at least {need} points, "
                                                    f"found {len(xs)}")
        out["xy"] = np.stack([xs, ys], axis=1)
    elif name == "rect":
        for k in ("x", "y"):
            out[k] = doc.coord(doc.key(sa, k, where), f"{where}.{k}")
        for k in ("width", "height"):
            out[k] = doc.coord(doc.key(sa, k, where), f"{where}.{k}", min=0)
    elif name == "circle":
        for k in ("cx", "cy"):
            out[k] = doc.coord(doc.key(sa, k, where), f"{where}.{k}")
        out["r"] = doc.coord(doc.key(sa, "r", where), f"{where}.r", min=0)
    elif name == "ellipse":
        for k in ("cx", "cy"):
            out[k] = doc.coord(doc.key(sa, k, where), f"{where}.{k}")
        for k in ("rx", "ry"):
            out[k] = doc.coord(doc.key(sa, k, where), f"{where}.{k}", min=0)
        out["theta"] = doc.coord(sa.get("theta", 0) or 0, f"{where}.theta")
    elif name == "point":
        for k in ("cx", "cy"):
            out[k] = doc.coord(doc.key(sa, k, where), f"{where}.{k}")
    else:
        raise doc.fail(f"{where}.name", f"unsupported shape {name!r} (expected polygon, "
                                        "polyline, rect, circle, ellipse or point)")
    return out


def _check_pixels(hw: tuple[int, int], doc: _Doc, where: str) -> None:
    if hw[0] * hw[1] > _MAX_PIXELS:
        raise doc.fail(where, f"image size {hw[1]}x{hw[0]} exceeds the limit of {_MAX_PIXELS} "
                              "pixels")


def _shape_extent(shape: dict[str, Any]) -> tuple[float, float]:
    n = shape["name"]
    if "xy" in shape:
        return float(shape["xy"][:, 0].max()), float(shape["xy"][:, 1].max())
    if n == "rect":
        return shape["x"] + shape["width"], shape["y"] + shape["height"]
    if n == "ellipse":
        c, s = math.cos(shape["theta"]), math.sin(shape["theta"])
        rx, ry = shape["rx"], shape["ry"]
        return (shape["cx"] + math.hypot(rx * c, ry * s), shape["cy"] + math.hypot(rx * s, ry * c))
    r = shape.get("r", 0.0)
    return shape["cx"] + r, shape["cy"] + r


def _via_size(fname: str, fattrs: dict[str, Any], parsed: list, image_sizes: Any,
              image_dir: PathLike | None, doc: _Doc, where: str) -> tuple[tuple[int, int], str]:
    if image_sizes is not None and fname in image_sizes:
        h, w = (int(v) for v in image_sizes[fname])
        if h <= 0 or w <= 0:
            raise doc.fail(where, f"image_sizes[{fname!r}]: expected a positive (H, W), found "
                                  f"{(h, w)}")
        return (h, w), "image_sizes"
    if image_dir is not None and (Path(image_dir) / fname).is_file():
        from .images import read_image_size

        return read_image_size(Path(image_dir) / fname), "image"
    if "width" in fattrs and "height" in fattrs:
        w = doc.int(_coerce("int", fattrs["width"]), f"{where}.file_attributes.width", min=1)
        h = doc.int(_coerce("int", fattrs["height"]), f"{where}.file_attributes.height", min=1)
        _check_pixels((h, w), doc, f"{where}.file_attributes")
        return (h, w), "file_attributes"
    ext = [_shape_extent(s) for _, s, _ in parsed]
    w = max([math.floor(x) + 1 for x, _ in ext] + [1])  # the pixel holding the farthest point
    h = max([math.floor(y) + 1 for _, y in ext] + [1])
    if w > _ROUND_LIMIT or h > _ROUND_LIMIT:
        raise doc.fail(where, f"regions reach beyond {_ROUND_LIMIT} pixels and no image size is "
                              "known (pass image_sizes= or image_dir=)")
    _check_pixels((h, w), doc, where)
    return (h, w), "regions"


def _via_region(n: int, where: str, shape: dict[str, Any], ra: dict[str, Any],
                hw: tuple[int, int], doc: _Doc, groups: dict, plain: list, *,
                label_key: str | None, screw_labels: frozenset | None,
                wire_labels: frozenset | None, load_masks: bool) -> None:
    name = shape["name"]
    label = _label_of(ra, label_key)
    tagged = isinstance(ra.get("kind"), str) and ra["kind"] in _KINDS
    if tagged:
        kind = ra["kind"]
        allowed = {"screw": ("circle", "point"), "wire": ("polyline", "polygon", "rect",
                                                          "ellipse"),
                   "component": ("polygon", "rect", "ellipse", "circle")}[kind]
        if name not in allowed:
            raise doc.fail(f"{where}.shape_attributes.name",
                           f"a {kind} region must be one of {allowed}, found {name!r}")
    else:
        cls_of_label = classify_label(label, screw_labels=screw_labels,
                                      wire_labels=wire_labels) if label else ""
        if name == "point":
            kind = "screw"  # a point is a screw of radius 0 whatever its label
        elif name == "circle":
            kind = "screw" if cls_of_label in ("screw", "") else "component"
        elif name == "polyline":
            kind = "wire"
        else:
            kind = "wire" if cls_of_label == "wire" else "component"
    cls = _KINDS[kind]
    extra = _region_fields(cls, ra, tagged)
    ident = extra.get("id", "")
    if not isinstance(ident, str):
        raise doc.fail(f"{where}.region_attributes.id", f"expected a string, found {_show(ident)}")

    if kind == "screw":
        if tagged:
            lab, head = label, extra.pop("head_type", None)
        else:
            lab, head = _screw_label(label)
        data = {**extra, "label": lab, "center_xy": [shape["cx"], shape["cy"]],
                "radius_px": shape.get("r", 0.0)}
        if head is not None:
            data["head_type"] = head
        plain.append((n, doc.entity(Screw, data, f"{where}.region_attributes")))
        return
    if not tagged and name in ("polygon", "rect", "ellipse") and \
            classify_label(label, screw_labels=screw_labels, wire_labels=wire_labels) == "screw":
        # a screw outlined by a polygon or ellipse: a Screw when it is near-circular
        screw = _outlined_screw(shape, label, extra, hw)
        if screw is not None:
            plain.append((n, doc.entity(Screw, screw, f"{where}.region_attributes")))
            return
    key = (kind, ident) if ident else (kind, f"\x00{n}")
    g = groups.setdefault(key, {"order": n, "label": label, "extra": extra, "masks": [],
                                "polylines": [], "where": where, "tagged": tagged,
                                "hw": hw, "load": load_masks,
                                "no_mask": False})
    if tagged and "mask" in ra and ra["mask"] is None:
        g["no_mask"] = True
    if name == "polyline":
        g["polylines"].append(shape["xy"])
    else:
        if load_masks:
            g["masks"].append(_shape_mask(shape, hw, exact=tagged))
        g.setdefault("shapes", []).append(shape)


def _shape_mask(shape: dict[str, Any], hw: tuple[int, int], *, exact: bool) -> np.ndarray:
    """Rasterise one VIA / Label Studio shape.

    Polygons reclaim wrote (``exact``) go through :func:`polygons_to_mask`, which restores the
    mask they came from pixel-exactly; other polygons are rasterised by pycocotools as COCO
    polygons are, so a hand-drawn outline gives the same mask from VIA as from COCO.
    """
    n = shape["name"]
    if n == "polygon":
        if exact:
            return polygons_to_mask([shape["xy"]], hw)
        return _coco_polygon_mask(shape["xy"], hw)
    if n == "rect":
        return _rect_mask(shape["x"], shape["y"], shape["width"], shape["height"], hw)
    if n == "ellipse":
        return _ellipse_mask(shape["cx"], shape["cy"], shape["rx"], shape["ry"], shape["theta"], hw)
    return _ellipse_mask(shape["cx"], shape["cy"], shape["r"], shape["r"], 0.0, hw)  # circle


def _outlined_screw(shape: dict[str, Any], label: str, extra: dict[str, Any],
                    hw: tuple[int, int]) -> dict[str, Any] | None:
    n = shape["name"]
    if n == "ellipse":
        cx, cy, rx, ry = shape["cx"], shape["cy"], shape["rx"], shape["ry"]
        if not (rx > 0 and ry > 0 and 0.75 <= rx / ry <= 4 / 3):
            return None
        center, r = (cx, cy), (rx + ry) / 2
    elif n == "polygon":
        xy = shape["xy"]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        x, y = xy[:, 0], xy[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))
        bw, bh = hi - lo
        if not _near_circular(area, float(bw), float(bh)):
            return None
        center, r = ((lo + hi) / 2).tolist(), float(bw + bh) / 4
    else:
        return None
    lab, head = _screw_label(label)
    data = {**extra, "label": lab, "center_xy": list(center), "radius_px": r}
    if head is not None:
        data["head_type"] = head
    return data


def _via_group_entity(kind: str, g: dict[str, Any], doc: _Doc) -> Entity:
    mask = None
    if g["load"] and g["masks"]:
        mask = np.logical_or.reduce(g["masks"]) if len(g["masks"]) > 1 else g["masks"][0]
    extra = dict(g["extra"])
    where = f"{g['where']}.region_attributes"
    if kind == "wire":
        data = {**extra, "label": g["label"],
                "polylines": [p.tolist() for p in g["polylines"]]}
        ent = doc.entity(Wire, data, where)
        return ent.replace(mask=mask) if mask is not None else ent
    # component
    if g["tagged"]:
        ent = doc.entity(Component, {**extra, "label": g["label"]}, where)
        if g["no_mask"] and all(s["name"] == "rect" for s in g.get("shapes", [])):
            return ent  # a box-only component reclaim wrote as a rect
        if mask is not None:
            if ent.area_px != _count(mask):  # edited in VIA: geometry from the shapes
                fresh = Component.from_mask(mask)
                ent = ent.replace(bbox_xyxy=fresh.bbox_xyxy, center_xy=fresh.center_xy,
                                  area_px=fresh.area_px)
            ent = ent.replace(mask=mask)
        return ent
    if mask is None:  # masks not loaded: box from the shapes
        lo, hi = _shapes_box(g.get("shapes", []))
        return doc.entity(Component, {**extra, "label": g["label"],
                                      "bbox_xyxy": [lo[0], lo[1], hi[0], hi[1]],
                                      "center_xy": [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2]},
                          where)
    base = doc.entity(Component, {**extra, "label": g["label"]}, where)
    fresh = Component.from_mask(mask)
    return base.replace(bbox_xyxy=fresh.bbox_xyxy, center_xy=fresh.center_xy,
                        area_px=fresh.area_px, mask=mask)


def _shapes_box(shapes: list[dict[str, Any]]) -> tuple[list[float], list[float]]:
    los, his = [], []
    for s in shapes:
        if "xy" in s:
            los.append(s["xy"].min(axis=0))
            his.append(s["xy"].max(axis=0))
        elif s["name"] == "rect":
            los.append([s["x"], s["y"]])
            his.append([s["x"] + s["width"], s["y"] + s["height"]])
        else:
            rx = s.get("rx", s.get("r", 0.0))
            ry = s.get("ry", s.get("r", 0.0))
            los.append([s["cx"] - rx, s["cy"] - ry])
            his.append([s["cx"] + rx, s["cy"] + ry])
    if not los:
        return [0.0, 0.0], [0.0, 0.0]
    return np.min(los, axis=0).tolist(), np.max(his, axis=0).tolist()


def _attr_value(v: Any) -> Any:
    """Region attribute values: scalars as they are, lists and objects as JSON text."""
    if isinstance(v, (list, dict)):
        return json.dumps(v, allow_nan=False)
    return v


def via_json(scenes: Any, *, project: bool = True) -> dict[str, Any]:
    """The VIA 2.x document of scenes (see :func:`write_via`)."""
    entries: dict[str, Any] = {}
    labels: dict[str, None] = {}
    attr_names: dict[str, None] = {}
    for fname, scene in _scenes_of(scenes).items():
        h, w = _scene_size(scene, fname)
        iid = scene.metadata.get("image_id")
        size = -1
        if isinstance(iid, str) and iid.startswith(fname):
            try:
                size = int(iid[len(fname):])
            except ValueError:
                size = -1
        key = f"{fname}{size}"
        if key in entries:
            raise InputError(f"scene {fname!r}: duplicate VIA key {key!r}")
        regions: list[dict[str, Any]] = []
        for e in (*scene.components, *scene.screws, *scene.wires):
            d = _fields_json(e, skip=_SHAPE_FIELDS[e.kind])
            attrs = {"label": e.label, "kind": e.kind}
            for k, v in d.items():
                if k in ("label", *_SHAPE_FIELDS[e.kind]) or v is None:
                    continue
                attrs[k] = _attr_value(v)
            labels[e.label] = None
            for k in attrs:
                attr_names[k] = None
            if isinstance(e, Screw):
                _finite(e, "center_xy", e.center_xy, fname)
                _finite(e, "radius_px", e.radius_px, fname)
                cx, cy = (float(v) for v in e.center_xy)
                regions.append({"shape_attributes": {"name": "circle", "cx": cx, "cy": cy,
                                                     "r": float(e.radius_px)},
                                "region_attributes": attrs})
                continue
            mask = e.mask
            if isinstance(e, Component) and mask is None:
                _finite(e, "bbox_xyxy", e.bbox_xyxy, fname)
                x0, y0, x1, y1 = (float(v) for v in e.bbox_xyxy)
                regions.append({"shape_attributes": {"name": "rect", "x": x0, "y": y0,
                                                     "width": x1 - x0, "height": y1 - y0},
                                "region_attributes": {**attrs, "mask": None}})
                continue
            if mask is not None:
                for poly in mask_to_polygons(mask):
                    regions.append({"shape_attributes": {
                        "name": "polygon", "all_points_x": poly[:, 0].tolist(),
                        "all_points_y": poly[:, 1].tolist()}, "region_attributes": attrs})
            if isinstance(e, Wire):
                for line in e.polylines:
                    _finite(e, "polylines", line, fname)
                    pts = line if len(line) >= 2 else np.concatenate([line, line])
                    if not len(pts):
                        continue
                    regions.append({"shape_attributes": {
                        "name": "polyline", "all_points_x": pts[:, 0].tolist(),
                        "all_points_y": pts[:, 1].tolist()}, "region_attributes": attrs})
        fattrs: dict[str, Any] = {"width": w, "height": h}
        extra = scene.metadata.get("file_attributes")
        if isinstance(extra, dict):
            fattrs.update({str(k): _attr_value(v) for k, v in extra.items()})
        entries[key] = {"filename": fname, "size": size, "regions": regions,
                        "file_attributes": fattrs}
    if not project:
        return entries
    region_attrs: dict[str, Any] = {
        "label": {"type": "dropdown", "description": "class name",
                  "options": {lb: "" for lb in labels if lb}, "default_options": {}},
        "kind": {"type": "dropdown", "description": "reclaim entity kind",
                 "options": {k: "" for k in _KINDS}, "default_options": {}},
    }
    for k in attr_names:
        if k not in region_attrs:
            region_attrs[k] = {"type": "text", "description": "", "default_value": ""}
    return {
        "_via_settings": json.loads(json.dumps(_VIA_SETTINGS)),
        "_via_img_metadata": entries,
        "_via_attributes": {"region": region_attrs, "file": {
            "width": {"type": "text", "description": "image width (px)", "default_value": ""},
            "height": {"type": "text", "description": "image height (px)", "default_value": ""},
        }},
        "_via_data_format_version": "2.0.10",
        "_via_image_id_list": list(entries),
    }


def write_via(path: PathLike, scenes: Any, *, project: bool = True,
              indent: int | None = None) -> Path:
    """Write scenes as a VIA 2.x project (or plain region export) atomically.

    Component and wire masks become polygons (outer contours through the centres of the
    boundary pixels; holes are lost), screws circles, wire skeletons polylines, box-only
    components rects. Each region's attributes hold ``label``, ``kind``, ``id``, ``score``
    and the entity's other fields (arrays as JSON text); regions of one entity share its
    ``id``. File attributes hold the image ``width`` and ``height``. VIA has no empty regions:
    a component whose mask is empty is left out (COCO keeps it).

    Args:
        path: output file.
        scenes: a :class:`CocoDataset`, a ``{file_name: Scene}`` mapping, a Scene or Scenes.
        project: write a VIA project (``_via_settings``, ``_via_img_metadata``,
            ``_via_attributes``, ...) rather than the region export VIA's "Export
            Annotations (as json)" writes.
        indent: JSON indentation.

    Returns:
        The path written.
    """
    return atomic_write(path, json.dumps(via_json(scenes, project=project), indent=indent,
                                         allow_nan=False))


# ------------------------------------------------------------------------------------------
# Label Studio (read only)
# ------------------------------------------------------------------------------------------


def read_label_studio(path: PathLike, *, screw_labels: Iterable[str] | None = None,
                      wire_labels: Iterable[str] | None = None,
                      load_masks: bool = True) -> dict[str, Scene]:
    """Read a Label Studio JSON export (``rectanglelabels``, ``polygonlabels``,
    ``ellipselabels``, ``keypointlabels``; coordinates in percent of the image size).

    Args:
        path: the JSON export (a list of tasks).
        screw_labels: as :func:`read_coco`.
        wire_labels: as :func:`read_coco`.
        load_masks: rasterise masks.

    Returns:
        ``{file_name: Scene}``; the file name is the task's image URL's last part.
    """
    p = Path(path)
    return read_label_studio_json(_read_text(p), name=str(p), screw_labels=screw_labels,
                                  wire_labels=wire_labels, load_masks=load_masks)


def read_label_studio_json(data: bytes | str | list, *, name: str = "<memory>",
                           screw_labels: Iterable[str] | None = None,
                           wire_labels: Iterable[str] | None = None,
                           load_masks: bool = True) -> dict[str, Scene]:
    """Read a Label Studio export from bytes, text or parsed JSON (see :func:`read_label_studio`).

    Args:
        data: the JSON text or parsed list.
        name: what error messages call the document.
        screw_labels: as :func:`read_coco`.
        wire_labels: as :func:`read_coco`.
        load_masks: rasterise masks.

    Returns:
        ``{file_name: Scene}``.
    """
    doc = _Doc(name)
    return _parse_label_studio(_load_json(data, doc), doc, screw_labels=screw_labels,
                               wire_labels=wire_labels, load_masks=load_masks, stats=None)


def _parse_label_studio(top: Any, doc: _Doc, *, screw_labels: Any, wire_labels: Any,
                        load_masks: bool, stats: Counter | None) -> dict[str, Scene]:
    tasks = doc.list(top, "")
    scenes: dict[str, Scene] = {}
    for i, t in enumerate(tasks):
        w0 = f"[{i}]"
        t = doc.obj(t, w0)
        tdata = doc.obj(doc.key(t, "data", w0), f"{w0}.data")
        url = next((v for v in tdata.values() if isinstance(v, str)), None)
        if url is None:
            raise doc.fail(f"{w0}.data", "expected the image URL as a string value")
        fname = url.rsplit("/", 1)[-1].split("?", 1)[0] or f"task_{t.get('id', i)}"
        results: list[tuple[str, Any]] = []
        for key in ("annotations", "completions"):
            for j, a in enumerate(doc.list(t.get(key, []) or [], f"{w0}.{key}")):
                a = doc.obj(a, f"{w0}.{key}[{j}]")
                res = doc.list(a.get("result", []) or [], f"{w0}.{key}[{j}].result")
                results.extend((f"{w0}.{key}[{j}].result[{k}]", r) for k, r in enumerate(res))
            if results:
                break
        hw: tuple[int, int] | None = None
        lists: dict[str, list[Entity]] = {"components": [], "screws": [], "wires": []}
        for where, r in results:
            r = doc.obj(r, where)
            rtype = doc.str(doc.key(r, "type", where), f"{where}.type")
            if rtype not in ("rectanglelabels", "polygonlabels", "ellipselabels",
                             "keypointlabels"):
                continue  # choices, text areas, brush masks: not geometry we read
            v = doc.obj(doc.key(r, "value", where), f"{where}.value")
            ow = doc.int(doc.key(r, "original_width", where), f"{where}.original_width", min=1)
            oh = doc.int(doc.key(r, "original_height", where), f"{where}.original_height",
                         min=1)
            if hw is not None and hw != (oh, ow):
                raise doc.fail(where, f"image size {ow}x{oh} differs from {hw[1]}x{hw[0]} of "
                                      "the task's other results")
            hw = (oh, ow)
            _check_pixels(hw, doc, where)
            labs = doc.list(doc.key(v, rtype, f"{where}.value"), f"{where}.value.{rtype}")
            label = str(labs[0]) if labs else ""
            sx, sy = ow / 100.0, oh / 100.0
            if stats is not None:
                stats[rtype] += 1
            kind = classify_label(label, screw_labels=screw_labels, wire_labels=wire_labels)
            if rtype == "polygonlabels":
                pts = doc.list(doc.key(v, "points", f"{where}.value"), f"{where}.value.points")
                rows = [doc.coords(p, f"{where}.value.points[{k}]") for k, p in enumerate(pts)]
                bad = next((k for k, p in enumerate(rows) if p.shape != (2,)), None)
                if bad is not None:
                    raise doc.fail(f"{where}.value.points[{bad}]",
                                   f"expected [x, y], found {len(rows[bad])} numbers")
                if len(rows) < 3:
                    raise doc.fail(f"{where}.value.points", f"a polygon needs at least 3 points, "
                                                            f"found {len(rows)}")
                xy = np.stack(rows)
                shape = {"name": "polygon", "xy": xy * [sx, sy]}
            else:
                x = doc.coord(doc.key(v, "x", f"{where}.value"), f"{where}.value.x") * sx
                y = doc.coord(doc.key(v, "y", f"{where}.value"), f"{where}.value.y") * sy
                rot = math.radians(doc.num(v.get("rotation", 0) or 0, f"{where}.value.rotation"))
                if rtype == "rectanglelabels":
                    bw = doc.coord(doc.key(v, "width", f"{where}.value"), f"{where}.value.width",
                                 min=0) * sx
                    bh = doc.coord(doc.key(v, "height", f"{where}.value"),
                                 f"{where}.value.height", min=0) * sy
                    c, s = math.cos(rot), math.sin(rot)
                    corners = np.array([[0, 0], [bw, 0], [bw, bh], [0, bh]], dtype=np.float64)
                    rotm = np.array([[c, -s], [s, c]])
                    shape = {"name": "polygon", "xy": corners @ rotm.T + [x, y]} if rot else \
                        {"name": "rect", "x": x, "y": y, "width": bw, "height": bh}
                    if kind == "screw":
                        lab, head = _screw_label(label)
                        ctr = np.array([bw / 2, bh / 2]) @ rotm.T + [x, y]
                        lists["screws"].append(Screw(label=lab, head_type=head,
                                                     center_xy=ctr, radius_px=(bw + bh) / 4))
                        continue
                elif rtype == "ellipselabels":
                    rx = doc.coord(doc.key(v, "radiusX", f"{where}.value"),
                                 f"{where}.value.radiusX", min=0) * sx
                    ry = doc.coord(doc.key(v, "radiusY", f"{where}.value"),
                                 f"{where}.value.radiusY", min=0) * sy
                    shape = {"name": "ellipse", "cx": x, "cy": y, "rx": rx, "ry": ry,
                             "theta": rot}
                    if kind == "screw":
                        lab, head = _screw_label(label)
                        lists["screws"].append(Screw(label=lab, head_type=head, center_xy=(x, y),
                                                     radius_px=(rx + ry) / 2))
                        continue
                else:  # keypoint
                    lab, head = _screw_label(label) if kind == "screw" else (label, None)
                    lists["screws"].append(Screw(label=lab, head_type=head, center_xy=(x, y),
                                                 radius_px=0.0))
                    continue
            mask = _shape_mask(shape, hw, exact=False) if load_masks else None
            if kind == "wire":
                lists["wires"].append(Wire(label=label, mask=mask))
            elif mask is not None:
                lists["components"].append(Component.from_mask(mask, label=label))
            else:
                lo, hi = _shapes_box([shape])
                lists["components"].append(Component(
                    label=label, bbox_xyxy=[lo[0], lo[1], hi[0], hi[1]],
                    center_xy=[(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2]))
        if fname in scenes:
            fname = f"{fname}#{t.get('id', i)}"
        scenes[fname] = Scene(image_size=hw, metadata={"file_name": fname,
                                                       "image_id": t.get("id", i)},
                              **lists).with_ids()
    return scenes


# ------------------------------------------------------------------------------------------
# any format
# ------------------------------------------------------------------------------------------


def detect_format(data: Any) -> str:
    """The annotation format of a parsed JSON document.

    Returns:
        ``"coco"``, ``"via-project"``, ``"via"`` (region export) or ``"label-studio"``.

    Raises:
        InputError: none of these.
    """
    if isinstance(data, list):
        if all(isinstance(t, dict) and "data" in t for t in data):
            return "label-studio"
    elif isinstance(data, dict):
        if "_via_img_metadata" in data:
            return "via-project"
        if "images" in data and ("annotations" in data or "categories" in data):
            return "coco"
        if all(isinstance(v, dict) and "filename" in v for v in data.values()):
            return "via"
    raise InputError("not a COCO, VIA or Label Studio annotation document")


def read_annotations(path: PathLike, **kw: Any) -> dict[str, Scene]:
    """Read COCO, VIA or Label Studio annotations, whichever the file holds.

    Args:
        path: the JSON file.
        **kw: options of the format's reader (``image_dir``, ``screw_labels``, ...).

    Returns:
        ``{file_name: Scene}``.
    """
    p = Path(path)
    doc = _Doc(str(p))
    data = _load_json(_read_text(p), doc)
    try:
        fmt = detect_format(data)
    except InputError as exc:
        raise InputError(exc.reason, path=p) from exc
    if fmt == "coco":
        return read_coco_json(data, name=str(p), **kw).scenes
    if fmt == "label-studio":
        return read_label_studio_json(data, name=str(p), **kw)
    return read_via_json(data, name=str(p), **kw)


def describe_annotations(path: PathLike) -> dict[str, Any]:
    """Facts about an annotation file for ``reclaim info`` (masks are not decoded).

    Returns:
        ``{"path", "format", "images", "annotations", "labels": {label: n},
        "kinds": {"component": n, "screw": n, "wire": n}, "shapes": {shape: n},
        "categories" (COCO)}``; shapes are COCO ``polygon``/``rle``/``bbox`` or the VIA /
        Label Studio region types.

    Raises:
        InputError: as the format's reader.
    """
    p = Path(path)
    doc = _Doc(str(p))
    data = _load_json(_read_text(p), doc)
    try:
        fmt = detect_format(data)
    except InputError as exc:
        raise InputError(exc.reason, path=p) from exc
    stats: Counter = Counter()
    out: dict[str, Any] = {"path": str(p), "format": fmt}
    if fmt == "coco":
        ds = _parse_coco(data, doc, image_dir=None, screw_labels=None, wire_labels=None,
                         load_masks=False, stats=stats)
        scenes = ds.scenes
        out["categories"] = [c["name"] for c in ds.categories]
    elif fmt == "label-studio":
        scenes = _parse_label_studio(data, doc, screw_labels=None, wire_labels=None,
                                     load_masks=False, stats=stats)
    else:
        scenes = _parse_via(data, doc, image_dir=None, image_sizes=None, label_key=None,
                            screw_labels=None, wire_labels=None, load_masks=False, stats=stats)
    labels: Counter = Counter()
    kinds: Counter = Counter()
    for s in scenes.values():
        for e in s.entities():
            kinds[e.kind] += 1
            labels[e.head_type if isinstance(e, Screw) and e.head_type else e.label] += 1
    out.update({"images": len(scenes), "annotations": sum(kinds.values()),
                "labels": dict(sorted(labels.items())), "kinds": dict(sorted(kinds.items())),
                "shapes": dict(sorted(stats.items()))})
    return out

