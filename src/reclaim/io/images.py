"""Image files: PNG, JPEG, TIFF, BMP and WebP in; RGB ``uint8`` (or ``uint16``) arrays out.

Everything in memory is RGB (DESIGN.md); the BGR order of OpenCV stays inside this module.

Decoders:
    * PNG, JPEG, BMP, WebP: OpenCV (``cv2.imdecode`` on the file's bytes, so paths with any
      characters work). 8- and 16-bit, grey, grey+alpha, palette, RGB and RGBA.
    * TIFF: tifffile (first page only), 8/16-bit grey, RGB, RGBA, palette, min-is-white,
      contiguous or planar samples.

Policies (shared by every reader here):
    * **Alpha** is dropped (not composited); grey is replicated to three channels.
    * **16-bit** images are scaled to 8 bits by rounding ``v / 257`` (the exact inverse of the
      usual ``v * 257`` widening, so 8-bit data stored as 16 bits comes back unchanged), unless
      ``keep_16bit=True``.
    * **EXIF orientation is applied** (``cv2.IMREAD_COLOR`` honours the EXIF Orientation tag
      of JPEG files and the ``eXIf`` chunk of PNG files), so a portrait phone photo
      comes back upright, as browsers and annotation tools (VIA, Label Studio) show it and
      hence as their pixel coordinates refer to it. :func:`read_image_size` reports the size
      after orientation too. Pass ``exif_orientation=False`` for the stored pixel grid.
      TIFF orientation tags are not applied.
    * **Truncated files are refused**: a JPEG without its end-of-image marker after the image
      data, a PNG without its ``IEND`` chunk, or a TIFF whose strips run past the end of the
      file raise :class:`InputError` instead of returning a partly grey image.
    * Size limits are the decoders' own (OpenCV refuses more than 2**30 pixels); a
      4608x3288 photo is read normally.
"""

from __future__ import annotations

import io
import math
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ._atomic import atomic_path, atomic_write

__all__ = [
    "read_image",
    "read_image_size",
    "read_depth",
    "write_image",
    "describe_image",
    "image_format",
]

PathLike = str | os.PathLike[str]

_SUFFIX_FORMAT = {
    ".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".jpe": "jpeg", ".tif": "tiff",
    ".tiff": "tiff", ".bmp": "bmp", ".webp": "webp",
}
_FORMAT_EXT = {"png": ".png", "jpeg": ".jpg", "tiff": ".tif", "bmp": ".bmp", "webp": ".webp"}


# ------------------------------------------------------------------------------------------
# bytes, formats, headers
# ------------------------------------------------------------------------------------------


def _read_bytes(path: PathLike) -> bytes:
    p = Path(path)
    if not p.exists():
        raise InputError("file not found", path=p)
    if p.is_dir():
        raise InputError("expected an image file, found a folder", path=p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read the file ({exc.strerror or exc})", path=p) from exc
    if not data:
        raise InputError("the file is empty (0 bytes)", path=p)
    return data


def image_format(data: bytes) -> str | None:
    r"""The image format named by a file's first bytes.

    Args:
        data: the file's bytes (the first 16 are enough).

    Returns:
        ``"png"``, ``"jpeg"``, ``"tiff"``, ``"bmp"``, ``"webp"`` or ``None`` when the bytes
        are none of these.

    Example:
        >>> image_format(b"\x89PNG\r\n\x1a\n....")
        'png'
    """
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "png"
    if data.startswith(b"\xff\xd8\xff"):
        return "jpeg"
    if data[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "tiff"
    if data.startswith(b"BM") and len(data) >= 26:
        return "bmp"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "webp"
    return None


def _format_or_fail(data: bytes, path: PathLike) -> str:
    fmt = image_format(data)
    if fmt is None:
        head = data[:8]
        raise InputError(
            f"not an image: expected PNG, JPEG, TIFF, BMP or WebP data, found bytes {head!r}",
            path=path,
        )
    return fmt


def _jpeg_segments(data: bytes) -> tuple[dict[str, Any], int]:
    """Walk a JPEG's marker segments up to the first SOS.

    Returns:
        The frame header facts (``height``, ``width``, ``channels``, ``precision``,
        ``orientation``) and the offset of the first byte after the SOS header, or -1 when the
        header ends before a start-of-scan.
    """
    info: dict[str, Any] = {"orientation": 1}
    pos = 2
    n = len(data)
    while pos + 4 <= n:
        if data[pos] != 0xFF:
            return info, -1
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # standalone markers
            pos += 2
            continue
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        seg = data[pos + 4 : pos + 2 + length]
        if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
            if len(seg) >= 6:
                info["precision"] = seg[0]
                info["height"], info["width"] = struct.unpack(">HH", seg[1:5])
                info["channels"] = seg[5]
        elif marker == 0xE1 and seg.startswith(b"Exif\x00\x00"):
            info["orientation"] = _exif_orientation(seg[6:])
        elif marker == 0xDA:
            return info, pos + 2 + length
        pos += 2 + length
    return info, -1


def _exif_orientation(tiff: bytes) -> int:
    """The Orientation tag (0x0112) of an EXIF block's IFD0, 1 when absent or unreadable."""
    try:
        endian = {b"II": "<", b"MM": ">"}[tiff[:2]]
        (ifd,) = struct.unpack(endian + "I", tiff[4:8])
        (count,) = struct.unpack(endian + "H", tiff[ifd : ifd + 2])
        for i in range(min(count, 512)):
            entry = tiff[ifd + 2 + 12 * i : ifd + 14 + 12 * i]
            tag, typ = struct.unpack(endian + "HH", entry[:4])
            if tag == 0x0112 and typ == 3:
                (value,) = struct.unpack(endian + "H", entry[8:10])
                return int(value) if 1 <= value <= 8 else 1
    except (KeyError, struct.error, IndexError):
        return 1
    return 1


def _png_orientation(data: bytes) -> int:
    """The EXIF orientation of a PNG's ``eXIf`` chunk (before the image data), 1 when absent."""
    pos = 8
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        ctype = data[pos + 4 : pos + 8]
        if ctype == b"eXIf":
            return _exif_orientation(data[pos + 8 : pos + 8 + length])
        if ctype in (b"IDAT", b"IEND"):
            return 1
        pos += 12 + length
    return 1


def _check_complete(data: bytes, fmt: str, path: PathLike) -> None:
    """Refuse files whose end is missing (the decoders would return grey or partial images)."""
    if fmt == "png":
        if data.rfind(b"IEND") < 0:
            raise InputError("truncated PNG: the IEND chunk that ends the image is missing",
                             path=path)
    elif fmt == "jpeg":
        _, scan = _jpeg_segments(data)
        if scan < 0:
            raise InputError("truncated or malformed JPEG: no start-of-scan marker after the header",
                             path=path)
        if data.find(b"\xff\xd9", scan) < 0:
            raise InputError("truncated JPEG: the end-of-image marker (FFD9) is missing",
                             path=path)


def read_image_size(path: PathLike, *, exif_orientation: bool = True) -> tuple[int, int]:
    """The ``(height, width)`` of an image, read from its header without decoding pixels.

    PNG (IHDR) and JPEG (SOF segment), swapped for EXIF orientations 5-8 when
    ``exif_orientation`` (JPEG APP1, PNG ``eXIf``); TIFF (first page, via tifffile) and BMP are read from their headers;
    WebP is decoded.

    Args:
        path: the image file.
        exif_orientation: report the size after applying the EXIF orientation, as
            :func:`read_image` returns it.

    Returns:
        ``(height, width)`` in pixels.

    Raises:
        InputError: the file is missing, empty, not an image, or its header is unreadable.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("file not found" if not p.exists() else "expected an image file", path=p)
    with open(p, "rb") as fh:
        head = fh.read(65536)
    if not head:
        raise InputError("the file is empty (0 bytes)", path=p)
    fmt = _format_or_fail(head, p)
    hw: tuple[int, int] | None = None
    if fmt == "png" and len(head) >= 24 and head[12:16] == b"IHDR":
        w, h = struct.unpack(">II", head[16:24])
        hw = (h, w)
        if exif_orientation and _png_orientation(head) >= 5:
            hw = (w, h)
    elif fmt == "jpeg":
        info, _ = _jpeg_segments(head)
        if "height" not in info:  # large APP segments (thumbnails, ICC profiles)
            info, _ = _jpeg_segments(p.read_bytes())
        if "height" in info:
            hw = (info["height"], info["width"])
            if exif_orientation and info["orientation"] >= 5:
                hw = (hw[1], hw[0])
    elif fmt == "bmp":
        w, h = struct.unpack("<ii", head[18:26])
        hw = (abs(h), w)
    elif fmt == "tiff":
        import tifffile

        try:
            with tifffile.TiffFile(p) as tif:
                page = tif.pages[0]
                hw = (int(page.imagelength), int(page.imagewidth))
        except Exception as exc:  # tifffile raises many types on corrupt headers
            raise InputError(f"unreadable TIFF header ({exc})", path=p) from exc
    else:
        img = read_image(p, exif_orientation=exif_orientation)
        hw = img.shape[:2]
    if hw is None or hw[0] <= 0 or hw[1] <= 0:
        raise InputError(f"unreadable {fmt.upper()} header: no positive image size found", path=p)
    return int(hw[0]), int(hw[1])


# ------------------------------------------------------------------------------------------
# decoding
# ------------------------------------------------------------------------------------------


def _decode_cv(data: bytes, fmt: str, path: PathLike, flags: int) -> np.ndarray:
    import cv2

    _check_complete(data, fmt, path)
    try:
        img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags)
    except cv2.error as exc:
        raise InputError(f"cannot decode the {fmt.upper()} data ({exc.msg or exc})",
                         path=path) from exc
    if img is None:
        raise InputError(f"cannot decode the {fmt.upper()} data: corrupt, truncated or an "
                         "unsupported variant", path=path)
    return img


def _decode_tiff(data: bytes, path: PathLike) -> np.ndarray:
    """First page of a TIFF as (H, W) or (H, W, C) with samples last (native channel order)."""
    import tifffile

    try:
        with tifffile.TiffFile(io.BytesIO(data)) as tif:
            page = tif.pages[0]
            arr = page.asarray()
            photometric = int(page.photometric)
            colormap = page.colormap
            planar = int(page.planarconfig) == 2
            end = max((o + c for o, c in zip(page.dataoffsets, page.databytecounts, strict=False)),
                      default=0)
    except InputError:
        raise
    except Exception as exc:  # tifffile raises many exception types on corrupt files
        raise InputError(f"cannot decode the TIFF data ({type(exc).__name__}: {exc})",
                         path=path) from exc
    if end > len(data):
        raise InputError(f"truncated TIFF: image data runs to byte {end}, the file has "
                         f"{len(data)} bytes", path=path)
    arr = np.asarray(arr)
    if arr.ndim == 3 and planar:
        arr = np.moveaxis(arr, 0, -1)
    if photometric == 3 and colormap is not None:  # palette
        cmap = np.asarray(colormap)
        arr = np.moveaxis(cmap[:, arr], 0, -1)  # uint16 RGB
    elif photometric == 0 and arr.dtype.kind in "ub":  # min-is-white
        arr = np.iinfo(arr.dtype).max - arr if arr.dtype != bool else ~arr
    elif photometric not in (0, 1, 2, 3, 6):
        raise InputError(f"unsupported TIFF photometric interpretation {photometric} "
                         "(expected grey, RGB or palette)", path=path)
    return arr


def _decode_native(path: PathLike) -> tuple[np.ndarray, str]:
    """Decode with the file's own channels and depth; colour images come back RGB(A)."""
    import cv2

    data = _read_bytes(path)
    fmt = _format_or_fail(data, path)
    if fmt == "tiff":
        arr = _decode_tiff(data, path)
    else:
        arr = _decode_cv(data, fmt, path, cv2.IMREAD_UNCHANGED)
        if arr.ndim == 3 and arr.shape[2] == 3:
            arr = cv2.cvtColor(arr, cv2.COLOR_BGR2RGB)
        elif arr.ndim == 3 and arr.shape[2] == 4:
            arr = cv2.cvtColor(arr, cv2.COLOR_BGRA2RGBA)
    return arr, fmt


def _to_rgb(arr: np.ndarray, path: PathLike, *, keep_16bit: bool) -> np.ndarray:
    """(H, W[, C]) native array (RGB order) -> (H, W, 3) RGB uint8/uint16."""
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (2, 3, 4)):
        raise InputError(f"unsupported image shape {arr.shape}: expected grey, grey+alpha, RGB "
                         "or RGBA", path=path)
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"the image is empty ({arr.shape[1]}x{arr.shape[0]} pixels)", path=path)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8) * np.uint8(255)
    if arr.dtype not in (np.uint8, np.uint16):
        raise InputError(f"unsupported pixel type {arr.dtype}: expected 8- or 16-bit unsigned "
                         "integers (float images are depth maps: use read_depth)", path=path)
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    elif arr.shape[2] == 2:  # grey + alpha
        arr = np.repeat(arr[:, :, :1], 3, axis=2)
    elif arr.shape[2] == 4:
        arr = arr[:, :, :3]
    return _scale_depth(np.ascontiguousarray(arr), keep_16bit=keep_16bit)


def _scale_depth(arr: np.ndarray, *, keep_16bit: bool) -> np.ndarray:
    if keep_16bit:
        return arr.astype(np.uint16) * np.uint16(257) if arr.dtype == np.uint8 else arr
    if arr.dtype == np.uint16:
        return ((arr.astype(np.uint32) + 128) // 257).astype(np.uint8)
    return arr


def read_image(path: PathLike, *, keep_16bit: bool = False,
               exif_orientation: bool = True) -> np.ndarray:
    """Read a photo as an ``(H, W, 3)`` RGB array.

    Args:
        path: PNG, JPEG, TIFF, BMP or WebP file (the format is taken from the bytes, not the
            suffix).
        keep_16bit: return ``uint16`` RGB (8-bit files widened by ``* 257``) instead of
            ``uint8``.
        exif_orientation: apply the EXIF Orientation tag (see the module notes).

    Returns:
        ``(H, W, 3)`` RGB, ``uint8`` (or ``uint16`` with ``keep_16bit``), C-contiguous.

    Raises:
        InputError: missing, empty, truncated, not an image, 0x0, or an unsupported channel
            count or pixel type; the message names the file.

    Example:
        >>> import tempfile, numpy as np
        >>> p = tempfile.mkdtemp() + "/x.png"
        >>> _ = write_image(p, np.full((4, 6, 3), (255, 0, 0), np.uint8))
        >>> img = read_image(p)
        >>> img.shape, img.dtype.name, img[0, 0].tolist()
        ((4, 6, 3), 'uint8', [255, 0, 0])
    """
    import cv2

    data = _read_bytes(path)
    fmt = _format_or_fail(data, path)
    if fmt == "tiff":
        return _to_rgb(_decode_tiff(data, path), path, keep_16bit=keep_16bit)
    flags = cv2.IMREAD_COLOR | cv2.IMREAD_ANYDEPTH
    if not exif_orientation:
        flags |= cv2.IMREAD_IGNORE_ORIENTATION
    bgr = _decode_cv(data, fmt, path, flags)
    if bgr.ndim != 3 or bgr.shape[2] != 3:  # pragma: no cover - IMREAD_COLOR guarantees 3
        raise InputError(f"unsupported image shape {bgr.shape}", path=path)
    if bgr.dtype not in (np.uint8, np.uint16):
        raise InputError(f"unsupported pixel type {bgr.dtype}: expected 8- or 16-bit", path=path)
    return _scale_depth(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), keep_16bit=keep_16bit)


def read_depth(path: PathLike, *, scale: float | None = None) -> np.ndarray:
    """Read a depth map as ``(H, W)`` float32 metres, 0 where there is no depth.

    Args:
        path: 16-bit PNG or TIFF (millimetres by default), float TIFF or ``.npy`` (metres by
            default).
        scale: metres per stored unit; default 0.001 for integer files and 1.0 for float
            files. 8-bit files need an explicit scale.

    Returns:
        ``(H, W)`` float32 metres. Zero, negative and non-finite values become 0 (no depth).

    Raises:
        InputError: missing or unreadable file, more than one channel, 8-bit data without a
            scale, or a non-positive/non-finite ``scale``.
    """
    import cv2

    p = Path(path)
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise InputError(f"scale: expected a positive number of metres per unit, found {scale!r}",
                         path=p)
    if p.suffix.lower() == ".npy":
        if not p.is_file():
            raise InputError("file not found", path=p)
        try:
            arr = np.load(p, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f"not a readable .npy array ({exc})", path=p) from exc
    else:
        data = _read_bytes(p)
        fmt = _format_or_fail(data, p)
        if fmt == "tiff":
            arr = _decode_tiff(data, p)
        else:
            arr = _decode_cv(data, fmt, p, cv2.IMREAD_UNCHANGED)
    arr = np.asarray(arr)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise InputError(f"expected a one-channel (H, W) depth map, found shape {arr.shape}",
                         path=p)
    if arr.size == 0:
        raise InputError(f"the depth map is empty (shape {arr.shape})", path=p)
    kind = arr.dtype.kind
    if kind not in "uif":
        raise InputError(f"unsupported depth type {arr.dtype}: expected integers or floats",
                         path=p)
    if scale is None:
        if kind == "f":
            scale = 1.0
        elif arr.dtype.itemsize == 1:
            raise InputError("8-bit depth needs an explicit scale (metres per unit)", path=p)
        else:
            scale = 0.001
    out = arr.astype(np.float32) * np.float32(scale)
    out[~np.isfinite(out) | (out < 0)] = 0.0
    return out


# ------------------------------------------------------------------------------------------
# writing and describing
# ------------------------------------------------------------------------------------------


def write_image(path: PathLike, rgb: np.ndarray, *, quality: int = 95) -> Path:
    """Write an image atomically; the format follows the suffix.

    Args:
        path: ``.png``, ``.jpg``/``.jpeg``, ``.tif``/``.tiff``, ``.bmp`` or ``.webp``.
        rgb: ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA, ``uint8`` or
            ``uint16`` (16-bit for PNG and TIFF only; ``bool`` is written as 0/255).
        quality: JPEG/WebP quality 1-100.

    PNG uses OpenCV's default (fast) compression, TIFF zlib level 1, JPEG 4:2:0 chroma.

    Returns:
        The path written.

    Raises:
        InputError: unknown suffix, wrong shape or dtype, or a folder that does not exist.
    """
    import cv2

    p = Path(path)
    fmt = _SUFFIX_FORMAT.get(p.suffix.lower())
    if fmt is None:
        raise InputError(f"unknown image suffix {p.suffix!r}: expected one of "
                         f"{sorted(_SUFFIX_FORMAT)}", path=p)
    arr = np.asarray(rgb)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8) * np.uint8(255)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (3, 4)):
        raise InputError(f"image: expected (H, W), (H, W, 3) or (H, W, 4), found shape "
                         f"{arr.shape}", path=p)
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"image: expected at least 1x1 pixels, found shape {arr.shape}", path=p)
    if arr.dtype not in (np.uint8, np.uint16):
        raise InputError(f"image: expected uint8 or uint16 pixels, found {arr.dtype}", path=p)
    if arr.dtype == np.uint16 and fmt not in ("png", "tiff"):
        raise InputError(f"16-bit images can be written as PNG or TIFF, not {fmt.upper()}",
                         path=p)
    if fmt == "tiff":
        import tifffile

        with atomic_path(p) as tmp:
            photometric = "minisblack" if arr.ndim == 2 else "rgb"
            extra = {"extrasamples": ["unassalpha"]} if arr.ndim == 3 and arr.shape[2] == 4 else {}
            tifffile.imwrite(tmp, np.ascontiguousarray(arr), photometric=photometric,
                             compression="zlib", compressionargs={"level": 1}, **extra)
        return p
    if arr.ndim == 3:
        code = cv2.COLOR_RGB2BGR if arr.shape[2] == 3 else cv2.COLOR_RGBA2BGRA
        arr = cv2.cvtColor(np.ascontiguousarray(arr), code)
    params: list[int] = []
    if fmt == "jpeg":
        params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    elif fmt == "webp":
        params = [cv2.IMWRITE_WEBP_QUALITY, int(quality)]
    ok, buf = cv2.imencode(_FORMAT_EXT[fmt], arr, params)
    if not ok:  # pragma: no cover - OpenCV encoders fail only on impossible inputs
        raise InputError(f"OpenCV could not encode the image as {fmt.upper()}", path=p)
    atomic_write(p, buf.tobytes())
    return p


def describe_image(path: PathLike) -> dict[str, Any]:
    """Facts about an image file for ``reclaim info``.

    Args:
        path: an image file.

    Returns:
        ``{"path", "format", "width", "height", "channels", "dtype", "bit_depth",
        "file_size", "has_alpha", "exif_orientation" (JPEG, PNG), "min", "max", "mean"}``; the
        statistics are per channel of the stored image (RGB(A) order), computed by OpenCV
        in one pass each.

    Raises:
        InputError: as :func:`read_image`.
    """
    import cv2

    p = Path(path)
    arr, fmt = _decode_native(p)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"unsupported image shape {arr.shape}", path=p)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8)
    channels = 1 if arr.ndim == 2 else int(arr.shape[2])
    planes = [arr] if arr.ndim == 2 else [arr[:, :, i] for i in range(channels)]
    mins, maxs, means = [], [], []
    for plane in planes:
        plane = np.ascontiguousarray(plane)
        if plane.dtype.kind == "f" or plane.dtype.itemsize > 2 or plane.dtype.kind == "i":
            plane = plane.astype(np.float64)
        lo, hi, _, _ = cv2.minMaxLoc(plane)
        mins.append(float(lo))
        maxs.append(float(hi))
        means.append(float(cv2.mean(plane)[0]))
    info: dict[str, Any] = {
        "path": str(p),
        "format": fmt,
        "width": int(arr.shape[1]),
        "height": int(arr.shape[0]),
        "channels": channels,
        "dtype": str(arr.dtype),
        "bit_depth": int(arr.dtype.itemsize * 8),
        "has_alpha": channels in (2, 4),
        "file_size": p.stat().st_size,
        "min": mins,
        "max": maxs,
        "mean": means,
    }
    if fmt == "jpeg":
        info["exif_orientation"] = _jpeg_segments(p.read_bytes())[0]["orientation"]
    elif fmt == "png":
        info["exif_orientation"] = _png_orientation(p.read_bytes())
    return info
