"""Field codecs: one table per entity drives its JSON form, its parsing and its JSON Schema.

Each dataclass field of an entity carries ``metadata={"kind": Kind(...)}``. A kind knows how
to turn the in-memory value (numpy arrays, bool masks) into plain JSON, back again exactly, and
what JSON Schema describes it. NaN and inf never reach JSON: they become ``null``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["Kind", "encode_fields", "decode_fields", "schema_of", "equal_values", "clean_json"]


def _num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def clean_json(value: Any) -> Any:
    """Turn numpy scalars/arrays and non-finite floats into plain JSON values (NaN -> null)."""
    if isinstance(value, dict):
        return {str(k): clean_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean_json(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _num(value)
    return value


@dataclass(frozen=True)
class Kind:
    """How one field is stored in JSON.

    Attributes:
        name: one of ``str``, ``int``, ``float``, ``bool``, ``vector`` (fixed length floats),
            ``array`` (N x cols numbers), ``mask`` (H x W bool as COCO RLE), ``polylines``
            (list of (K, 2) float arrays), ``strs`` (tuple of str), ``json`` (free dict).
        optional: ``None`` allowed (JSON null).
        length: for ``vector``, its length.
        cols: for ``array``, the number of columns (0 = 1-D).
        dtype: numpy dtype of ``array`` values.
        description: one line for the JSON Schema.

    """

    name: str
    optional: bool = False
    length: int = 0
    cols: int = 0
    dtype: str = "float64"
    description: str = ""

    # -- encode ---------------------------------------------------------------------------
    def encode(self, value: Any) -> Any:
        if value is None:
            return None
        n = self.name
        if n == "str":
            return str(value)
        if n == "int":
            return int(value)
        if n == "float":
            return _num(value)
        if n == "bool":
            return bool(value)
        if n == "vector":
            return [_num(v) for v in np.asarray(value, dtype=np.float64).ravel()]
        if n == "array":
            arr = np.asarray(value)
            if arr.dtype.kind == "f":
                return clean_json(arr.astype(np.float64).tolist())
            return arr.tolist()
        if n == "mask":
            return mask_to_rle(value)
        if n == "polylines":
            return [np.asarray(p, dtype=np.float64).tolist() for p in value]
        if n == "strs":
            return [str(v) for v in value]
        if n == "json":
            return clean_json(value)
        raise AssertionError(f"unknown kind {n}")  # pragma: no cover - programming error

    # -- decode ---------------------------------------------------------------------------
    def decode(self, value: Any, where: str) -> Any:
        if value is None:
            if self.optional:
                return None
            if self.name == "float":
                return float("nan")
            raise InputError(f"{where}: expected a value, found null")
        n = self.name
        try:
            if n == "str":
                if not isinstance(value, str):
                    raise TypeError
                return value
            if n == "int":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise TypeError
                return value
            if n == "float":
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise TypeError
                return float(value)
            if n == "bool":
                if not isinstance(value, bool):
                    raise TypeError
                return value
            if n == "vector":
                arr = np.array([np.nan if v is None else v for v in value], dtype=np.float64)
                if self.length and arr.shape != (self.length,):
                    raise TypeError
                return arr
            if n == "array":
                dtype = np.dtype(self.dtype)
                if self.cols:
                    rows = [[np.nan if v is None else v for v in row] for row in value]
                    arr = np.array(rows, dtype=dtype).reshape(-1, self.cols)
                else:
                    arr = np.array([np.nan if v is None else v for v in value], dtype=dtype)
                    if arr.ndim != 1:
                        raise TypeError
                return arr
            if n == "mask":
                return rle_to_mask(value)
            if n == "polylines":
                return [np.array(p, dtype=np.float64).reshape(-1, 2) for p in value]
            if n == "strs":
                if not all(isinstance(v, str) for v in value):
                    raise TypeError
                return tuple(value)
            if n == "json":
                if not isinstance(value, dict):
                    raise TypeError
                return value
        except InputError:
            raise
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise InputError(
                f"{where}: expected {self.describe()}, found {type(value).__name__} "
                f"{_short(value)}"
            ) from exc
        raise AssertionError(f"unknown kind {n}")  # pragma: no cover

    def describe(self) -> str:
        if self.name == "vector":
            return f"a list of {self.length} numbers"
        if self.name == "array":
            return f"a list of {self.cols}-number rows" if self.cols else "a list of numbers"
        if self.name == "mask":
            return 'a COCO RLE {"size": [h, w], "counts": ...}'
        return {"strs": "a list of strings", "json": "an object", "polylines": "a list of polylines"}.get(
            self.name, f"a {self.name}"
        )

    # -- schema ---------------------------------------------------------------------------
    def schema(self) -> dict[str, Any]:
        num = {"type": ["number", "null"]}
        n = self.name
        if n in ("str", "bool"):
            s: dict[str, Any] = {"type": {"str": "string", "bool": "boolean"}[n]}
        elif n == "int":
            s = {"type": "integer"}
        elif n == "float":
            s = {"type": ["number", "null"]}
        elif n == "vector":
            s = {"type": "array", "items": num, "minItems": self.length, "maxItems": self.length}
        elif n == "array":
            item = {"type": "integer"} if np.dtype(self.dtype).kind in "iu" else num
            if self.cols:
                item = {"type": "array", "items": item, "minItems": self.cols, "maxItems": self.cols}
            s = {"type": "array", "items": item}
        elif n == "mask":
            s = {
                "type": "object",
                "properties": {
                    "size": {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2},
                    "counts": {"type": "string"},
                },
                "required": ["size", "counts"],
            }
        elif n == "polylines":
            pt = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
            s = {"type": "array", "items": {"type": "array", "items": pt}}
        elif n == "strs":
            s = {"type": "array", "items": {"type": "string"}}
        else:
            s = {"type": "object"}
        if self.optional:
            s = {"anyOf": [s, {"type": "null"}]}
        if self.description:
            s["description"] = self.description
        return s


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def mask_to_rle(mask: np.ndarray) -> dict[str, Any]:
    """Encode an (H, W) bool mask as COCO compressed RLE with ``counts`` as str."""
    from pycocotools import mask as cocomask

    m = np.asfortranarray(np.asarray(mask, dtype=np.uint8))
    if m.ndim != 2:
        raise InputError(f"mask: expected an (H, W) array, found shape {m.shape}")
    rle = cocomask.encode(m)
    return {"size": [int(rle["size"][0]), int(rle["size"][1])], "counts": rle["counts"].decode("ascii")}


def rle_to_mask(rle: Any) -> np.ndarray:
    """Decode COCO RLE (compressed str/bytes counts or uncompressed int list) to (H, W) bool."""
    from pycocotools import mask as cocomask

    if not isinstance(rle, dict) or "size" not in rle or "counts" not in rle:
        raise TypeError("not an RLE")
    h, w = (int(v) for v in rle["size"])
    if h < 0 or w < 0:
        raise ValueError("negative size")
    counts = rle["counts"]
    if isinstance(counts, list):
        if sum(int(c) for c in counts) != h * w or any(int(c) < 0 for c in counts):
            raise ValueError("RLE counts do not add up to h*w")
        rle = cocomask.frPyObjects({"size": [h, w], "counts": [int(c) for c in counts]}, h, w)
    elif isinstance(counts, (str, bytes)):
        raw = counts.encode("ascii") if isinstance(counts, str) else counts
        rle = {"size": [h, w], "counts": raw}
    else:
        raise TypeError("counts")
    if h == 0 or w == 0:
        return np.zeros((h, w), dtype=bool)
    out = cocomask.decode(rle)
    if out.shape != (h, w):
        raise ValueError("RLE does not decode to its size")
    return out.astype(bool)


def _kind(f) -> Kind:
    return f.metadata["kind"]


def encode_fields(obj: Any) -> dict[str, Any]:
    """Encode every coded field of a dataclass instance into plain JSON values."""
    return {f.name: _kind(f).encode(getattr(obj, f.name)) for f in fields(obj) if "kind" in f.metadata}


def decode_fields(cls: type, data: Any, where: str) -> dict[str, Any]:
    """Decode a JSON object into constructor kwargs for ``cls``; unknown keys are refused."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected an object, found {type(data).__name__}")
    known = {f.name: f for f in fields(cls) if "kind" in f.metadata}
    extra = set(data) - set(known)
    if extra:
        import difflib

        key = sorted(extra)[0]
        close = difflib.get_close_matches(key, list(known), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InputError(f"{where}: unknown field {key!r}{hint}")
    out = {}
    for name, f in known.items():
        if name in data:
            out[name] = _kind(f).decode(data[name], f"{where}.{name}")
    return out


def schema_of(cls: type) -> dict[str, Any]:
    """JSON Schema (draft 2020-12 object) of one entity class."""
    props = {}
    required = []
    for f in fields(cls):
        if "kind" not in f.metadata:
            continue
        props[f.name] = _kind(f).schema()
        if not _kind(f).optional:
            required.append(f.name)
    return {
        "type": "object",
        "title": cls.__name__,
        "description": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else "",
        "properties": props,
        "required": required,
        "additionalProperties": False,
    }


def equal_values(a: Any, b: Any) -> bool:
    """Equality that understands numpy arrays (NaN equals NaN) and nested containers."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a_arr, b_arr = np.asarray(a), np.asarray(b)
        if a_arr.shape != b_arr.shape:
            return False
        if a_arr.dtype.kind in "fc" or b_arr.dtype.kind in "fc":
            return bool(np.array_equal(a_arr, b_arr, equal_nan=True))
        return bool(np.array_equal(a_arr, b_arr))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(equal_values(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(equal_values(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
