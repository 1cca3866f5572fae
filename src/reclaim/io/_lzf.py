"""LZF (liblzf) decompression and a literal-only compressor, as PCL's binary_compressed uses.

LZF is a byte stream of tokens. A control byte ``c`` below 32 starts a literal run of
``c + 1`` bytes that follow it. Otherwise ``c >> 5`` is the back-reference length minus 2
(7 means one more length byte follows and is added) and ``((c & 31) << 8) | next_byte`` is
the distance minus 1 back into the output already produced; the copy may overlap itself
(a run of one repeated pattern).

When the optional C extension ``python-lzf`` (PyPI, module ``lzf``; built from source, so
it needs a C compiler at install time) is importable, :func:`decompress` and :func:`compress`
use it (about 40x faster). Without it, :func:`decompress_py` decodes in pure Python (one loop
iteration per token, slices for the copies; PCL's 640x480 organised clouds take about half a
second) and :func:`compress` falls back to :func:`compress_literal`, which writes literal runs
only: valid LZF that every decoder (PCL's included) reads, at 33/32 of the input size,
vectorised with numpy.
"""

from __future__ import annotations

import numpy as np

try:  # optional accelerator
    import lzf as _clzf
except ImportError:  # pragma: no cover - depends on the environment
    _clzf = None

__all__ = ["LZFError", "decompress", "decompress_py", "compress", "compress_literal", "HAVE_C"]

#: whether the C extension (python-lzf) is used
HAVE_C = _clzf is not None

#: the largest output one input byte can produce (a 3-byte back-reference copies 264 bytes)
MAX_RATIO = 88


class LZFError(ValueError):
    """The LZF stream is corrupt or does not decode to the size announced."""


def decompress(data: bytes | bytearray | memoryview, size: int) -> bytes:
    """Decode an LZF stream that must produce exactly ``size`` bytes (C when available).

    Args:
        data: the compressed stream.
        size: the uncompressed size announced by the container (PCD header).

    Raises:
        LZFError: the stream is corrupt or does not decode to exactly ``size`` bytes.
    """
    src = bytes(data)
    if _clzf is None or size == 0 or not src:
        return decompress_py(src, size)
    if size < 0 or size > MAX_RATIO * len(src) + 32:
        raise LZFError(f"{len(src)} compressed bytes cannot decode to {size} bytes")
    try:
        out = _clzf.decompress(src, size)
    except ValueError as exc:
        raise LZFError(f"corrupt LZF stream ({exc})") from None
    if out is None:
        raise LZFError(f"stream decodes to more than the {size} bytes announced")
    if len(out) != size:
        raise LZFError(f"stream decodes to {len(out)} bytes, {size} announced")
    return out


def compress(data: bytes | bytearray | memoryview) -> bytes:
    """LZF-compress ``data``: real compression with the C extension, else literal runs."""
    raw = bytes(data)
    if _clzf is not None and raw:
        out = _clzf.compress(raw, len(raw) + len(raw) // 32 + 64)
        if out is not None:
            return out
    return compress_literal(raw)


def decompress_py(data: bytes | bytearray | memoryview, size: int) -> bytes:
    """Decode an LZF stream that must produce exactly ``size`` bytes, in pure Python.

    Args:
        data: the compressed stream.
        size: the uncompressed size announced by the container (PCD header).

    Returns:
        The ``size`` decoded bytes.

    Raises:
        LZFError: a token runs past the end of the input, a back-reference points before
            the start of the output, the output would exceed ``size``, or it ends short.
    """
    src = bytes(data)
    n_in = len(src)
    if size < 0:
        raise LZFError(f"negative uncompressed size {size}")
    if size > MAX_RATIO * n_in + 32:
        raise LZFError(f"{n_in} compressed bytes cannot decode to {size} bytes")
    out = bytearray()
    i = 0
    # fast path: a prefix of full 32-byte literal runs (what compress_literal writes) is
    # copied in one vectorised step; the tokens there are known without a scan.
    full = min(n_in // 33, size // 32)
    if full and src[0] == 31:
        blocks = np.frombuffer(src, dtype=np.uint8, count=full * 33).reshape(full, 33)
        ok = blocks[:, 0] == 31
        p = full if ok.all() else int(np.argmin(ok))
        out += blocks[:p, 1:].tobytes()
        i = p * 33
    while i < n_in:
        c = src[i]
        i += 1
        if c < 32:
            j = i + c + 1
            if j > n_in:
                raise LZFError(f"literal run of {c + 1} bytes at input byte {i - 1} runs past the "
                               f"end of the {n_in}-byte stream")
            out += src[i:j]
            i = j
        else:
            length = c >> 5
            if length == 7:
                if i >= n_in:
                    raise LZFError("stream ends inside a back-reference")
                length += src[i]
                i += 1
            if i >= n_in:
                raise LZFError("stream ends inside a back-reference")
            dist = ((c & 31) << 8 | src[i]) + 1
            i += 1
            length += 2
            start = len(out) - dist
            if start < 0:
                raise LZFError(f"back-reference {dist} bytes back at output byte {len(out)} points "
                               "before the start of the output")
            if dist >= length:
                out += out[start:start + length]
            else:  # overlapping copy: the last `dist` bytes repeat
                pattern = out[start:]
                out += (pattern * (length // dist + 1))[:length]
        if len(out) > size:
            raise LZFError(f"stream decodes to more than the {size} bytes announced")
    if len(out) != size:
        raise LZFError(f"stream decodes to {len(out)} bytes, {size} announced")
    return bytes(out)


def compress_literal(data: bytes | bytearray | memoryview) -> bytes:
    """Encode ``data`` as a valid LZF stream of literal runs only (no compression).

    Each run of up to 32 bytes gets one control byte, so the stream is ``n + ceil(n / 32)``
    bytes long. Any LZF decoder reads it back exactly.
    """
    buf = np.frombuffer(bytes(data), dtype=np.uint8)
    n = buf.size
    full = n // 32
    parts = []
    if full:
        blocks = np.empty((full, 33), dtype=np.uint8)
        blocks[:, 0] = 31
        blocks[:, 1:] = buf[: full * 32].reshape(full, 32)
        parts.append(blocks.tobytes())
    rest = n - full * 32
    if rest:
        parts.append(bytes([rest - 1]) + buf[full * 32:].tobytes())
    return b"".join(parts)
