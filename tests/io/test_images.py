"""Image and depth files: round trips, EXIF orientation, sizes from headers, error paths."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reclaim.errors import InputError
from reclaim.io.images import (
    describe_image,
    image_format,
    read_depth,
    read_image,
    read_image_size,
    write_image,
)

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _random_image(seed: int, h: int, w: int, channels: int, dtype) -> np.ndarray:
    rng = np.random.default_rng(seed)
    top = np.iinfo(dtype).max
    shape = (h, w) if channels == 1 else (h, w, channels)
    return rng.integers(0, top + 1, size=shape, dtype=np.int64).astype(dtype)


def _as_rgb16(img: np.ndarray) -> np.ndarray:
    """What read_image(keep_16bit=True) must return for an image written from ``img``."""
    rgb = np.repeat(img[:, :, None], 3, axis=2) if img.ndim == 2 else img[:, :, :3]
    return rgb.astype(np.uint16) * 257 if rgb.dtype == np.uint8 else rgb


def _with_exif_orientation(jpeg: bytes, orientation: int) -> bytes:
    """Insert an APP1 EXIF segment holding only the Orientation tag after the SOI marker."""
    ifd = struct.pack(">H", 1) + struct.pack(">HHIHH", 0x0112, 3, 1, orientation, 0)
    tiff = b"MM\x00*" + struct.pack(">I", 8) + ifd + struct.pack(">I", 0)
    payload = b"Exif\x00\x00" + tiff
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + jpeg[2:]


# ------------------------------------------------------------------------------------------
# round trips
# ------------------------------------------------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), h=st.integers(1, 40), w=st.integers(1, 40),
       channels=st.sampled_from([1, 3, 4]), dtype=st.sampled_from([np.uint8, np.uint16]),
       suffix=st.sampled_from([".png", ".tif", ".tiff"]))
def test_lossless_round_trip(tmp_path, seed, h, w, channels, dtype, suffix):
    img = _random_image(seed, h, w, channels, dtype)
    path = write_image(tmp_path / f"x{suffix}", img)
    got16 = read_image(path, keep_16bit=True)
    assert got16.dtype == np.uint16 and got16.shape == (h, w, 3)
    np.testing.assert_array_equal(got16, _as_rgb16(img))
    got8 = read_image(path)
    assert got8.dtype == np.uint8 and got8.shape == (h, w, 3)
    expect8 = _as_rgb16(img)
    expect8 = np.round(expect8 / 257.0).astype(np.uint8)
    np.testing.assert_array_equal(got8, expect8)
    assert read_image_size(path) == (h, w)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), h=st.integers(16, 64), w=st.integers(16, 64),
       grey=st.booleans())
def test_jpeg_round_trip_is_close(tmp_path, seed, h, w, grey):
    rng = np.random.default_rng(seed)
    # smooth content (JPEG is made for it): a random linear ramp per channel
    yy, xx = np.mgrid[0:h, 0:w]
    chans = []
    for _ in range(1 if grey else 3):
        a, b, c = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(60, 190)
        chans.append(np.clip(a * xx + b * yy + c, 0, 255))
    img = np.stack(chans, axis=2).astype(np.uint8) if not grey else chans[0].astype(np.uint8)
    path = write_image(tmp_path / "x.jpg", img, quality=95)
    got = read_image(path)
    assert got.shape == (h, w, 3) and got.dtype == np.uint8
    ref = np.repeat(img[:, :, None], 3, axis=2) if grey else img
    err = np.abs(got.astype(int) - ref.astype(int))
    assert err.mean() < 2.0 and err.max() <= 24


def test_rgb_order_is_kept(tmp_path):
    img = np.zeros((4, 6, 3), np.uint8)
    img[..., 0] = 200  # red
    img[..., 2] = 10   # blue
    for suffix in (".png", ".tif", ".bmp", ".jpg"):
        got = read_image(write_image(tmp_path / f"c{suffix}", img))
        assert got[..., 0].mean() > 150 and got[..., 2].mean() < 40, suffix
    # the file itself holds BGR as OpenCV expects
    bgr = cv2.imread(str(tmp_path / "c.png"))
    assert bgr[0, 0].tolist() == [10, 0, 200]


def test_16bit_scaling_through_file(tmp_path):
    values = np.array([[0, 128, 129, 257, 25828, 25829, 65535]], np.uint16)
    got = read_image(write_image(tmp_path / "s.png", values))
    assert got[0, :, 0].tolist() == [0, 0, 1, 1, 100, 101, 255]
    assert read_image(tmp_path / "s.png", keep_16bit=True)[0, :, 1].tolist() == values[0].tolist()


def test_alpha_is_dropped_not_composited(tmp_path):
    rng = np.random.default_rng(3)
    ga = rng.integers(0, 256, (5, 7, 2), dtype=np.uint8)
    path = tmp_path / "ga.png"
    bgra = np.dstack([ga[..., 0]] * 3 + [ga[..., 1]])
    cv2.imwrite(str(path), bgra)
    got = read_image(path)
    np.testing.assert_array_equal(got, np.dstack([ga[..., 0]] * 3))


def test_tiff_planar_and_palette(tmp_path):
    rng = np.random.default_rng(5)
    rgb = rng.integers(0, 65536, (6, 9, 3), dtype=np.int64).astype(np.uint16)
    tifffile.imwrite(tmp_path / "planar.tif", np.moveaxis(rgb, -1, 0), photometric="rgb",
                     planarconfig="separate")
    np.testing.assert_array_equal(read_image(tmp_path / "planar.tif", keep_16bit=True), rgb)
    idx = rng.integers(0, 4, (6, 9), dtype=np.uint8)
    cmap = rng.integers(0, 65536, (3, 256), dtype=np.int64).astype(np.uint16)
    tifffile.imwrite(tmp_path / "pal.tif", idx, photometric="palette", colormap=cmap)
    got = read_image(tmp_path / "pal.tif", keep_16bit=True)
    np.testing.assert_array_equal(got, np.moveaxis(cmap[:, idx], 0, -1))
    white = rng.integers(0, 256, (6, 9), dtype=np.int64).astype(np.uint8)
    tifffile.imwrite(tmp_path / "miw.tif", white, photometric="miniswhite")
    np.testing.assert_array_equal(read_image(tmp_path / "miw.tif")[..., 0], 255 - white)


def test_full_size_photo(tmp_path):
    h, w = 3288, 4608
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.dstack([(xx % 256), (yy % 256), ((xx + yy) % 251)]).astype(np.uint8)
    path = write_image(tmp_path / "big.png", img)
    got = read_image(path)
    assert got.shape == (h, w, 3) and got.dtype == np.uint8 and got.flags.c_contiguous
    np.testing.assert_array_equal(got[::97, ::89], img[::97, ::89])
    assert read_image_size(path) == (h, w)


# ------------------------------------------------------------------------------------------
# EXIF orientation
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("orientation, rot", [(1, None), (3, cv2.ROTATE_180),
                                              (6, cv2.ROTATE_90_CLOCKWISE),
                                              (8, cv2.ROTATE_90_COUNTERCLOCKWISE)])
def test_exif_orientation_is_applied(tmp_path, orientation, rot):
    img = np.full((24, 40, 3), 30, np.uint8)
    img[:8, :8] = 250  # a bright block in the top-left corner of the stored grid
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 98])
    assert ok
    path = tmp_path / "phone.jpg"
    path.write_bytes(_with_exif_orientation(buf.tobytes(), orientation))
    upright = img if rot is None else cv2.rotate(img, rot)
    got = read_image(path)
    assert got.shape == upright.shape
    assert np.abs(got.astype(int) - upright.astype(int)).mean() < 3
    assert read_image_size(path) == upright.shape[:2]
    raw = read_image(path, exif_orientation=False)
    assert raw.shape == img.shape
    assert read_image_size(path, exif_orientation=False) == img.shape[:2]
    assert describe_image(path)["exif_orientation"] == orientation


# ------------------------------------------------------------------------------------------
# sizes, formats, description
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".tif", ".bmp", ".webp"])
def test_read_image_size_matches_decoder(tmp_path, suffix):
    img = _random_image(11, 37, 53, 3, np.uint8)
    path = write_image(tmp_path / f"s{suffix}", img)
    assert read_image_size(path) == (37, 53)
    assert read_image(path).shape == (37, 53, 3)
    assert image_format(path.read_bytes()) == {".png": "png", ".jpg": "jpeg", ".tif": "tiff",
                                               ".bmp": "bmp", ".webp": "webp"}[suffix]


def test_format_comes_from_bytes_not_suffix(tmp_path):
    img = _random_image(2, 8, 9, 3, np.uint8)
    path = write_image(tmp_path / "really_png.png", img)
    misnamed = tmp_path / "misnamed.jpg"
    misnamed.write_bytes(path.read_bytes())
    np.testing.assert_array_equal(read_image(misnamed), img)


def test_describe_image(tmp_path):
    rng = np.random.default_rng(8)
    img = rng.integers(0, 65536, (20, 30, 4), dtype=np.int64).astype(np.uint16)
    path = write_image(tmp_path / "d.png", img)
    info = describe_image(path)
    assert info["format"] == "png"
    assert (info["width"], info["height"], info["channels"]) == (30, 20, 4)
    assert info["dtype"] == "uint16" and info["bit_depth"] == 16 and info["has_alpha"]
    assert info["file_size"] == path.stat().st_size
    flat = img.reshape(-1, 4)
    assert info["min"] == flat.min(axis=0).astype(float).tolist()
    assert info["max"] == flat.max(axis=0).astype(float).tolist()
    np.testing.assert_allclose(info["mean"], flat.mean(axis=0), rtol=1e-9)
    grey = describe_image(write_image(tmp_path / "g.tif", img[..., 0]))
    assert grey["channels"] == 1 and grey["format"] == "tiff" and not grey["has_alpha"]


def test_real_photos(shared_data):
    left = shared_data / "opencv-samples" / "left01.jpg"
    img = read_image(left)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert read_image_size(left) == (480, 640)
    ref = cv2.cvtColor(cv2.imread(str(left)), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(img, ref)
    smarties = shared_data / "opencv-samples" / "smarties.png"
    assert read_image(smarties).shape[2] == 3
    assert describe_image(smarties)["format"] == "png"


# ------------------------------------------------------------------------------------------
# depth
# ------------------------------------------------------------------------------------------


def test_depth_uint16_millimetres(tmp_path):
    rng = np.random.default_rng(4)
    mm = rng.integers(0, 5000, (12, 17), dtype=np.int64).astype(np.uint16)
    mm[0, 0] = 0
    for suffix in (".png", ".tif"):
        path = write_image(tmp_path / f"d{suffix}", mm)
        depth = read_depth(path)
        assert depth.dtype == np.float32 and depth.shape == mm.shape
        np.testing.assert_allclose(depth, mm * 0.001, rtol=1e-6)
        assert depth[0, 0] == 0
        np.testing.assert_allclose(read_depth(path, scale=0.0001), mm * 0.0001, rtol=1e-6)


def test_depth_float_and_npy(tmp_path):
    rng = np.random.default_rng(6)
    m = rng.uniform(0.2, 2.0, (9, 11)).astype(np.float32)
    m[1, 1], m[2, 2], m[3, 3] = np.nan, -1.0, np.inf
    tifffile.imwrite(tmp_path / "d.tif", m)
    np.save(tmp_path / "d.npy", m.astype(np.float64))
    for name in ("d.tif", "d.npy"):
        depth = read_depth(tmp_path / name)
        assert depth.dtype == np.float32
        assert depth[1, 1] == 0 and depth[2, 2] == 0 and depth[3, 3] == 0
        ok = np.isfinite(m) & (m >= 0)
        np.testing.assert_allclose(depth[ok], m[ok], rtol=1e-6)


def test_depth_errors(tmp_path):
    write_image(tmp_path / "rgb.png", np.zeros((4, 4, 3), np.uint16))
    with pytest.raises(InputError, match=r"rgb\.png.*one-channel"):
        read_depth(tmp_path / "rgb.png")
    write_image(tmp_path / "d8.png", np.zeros((4, 4), np.uint8))
    with pytest.raises(InputError, match=r"d8\.png.*8-bit depth needs an explicit scale"):
        read_depth(tmp_path / "d8.png")
    assert read_depth(tmp_path / "d8.png", scale=0.01).shape == (4, 4)
    with pytest.raises(InputError, match="scale: expected a positive"):
        read_depth(tmp_path / "d8.png", scale=-1.0)
    (tmp_path / "bad.npy").write_bytes(b"not numpy")
    with pytest.raises(InputError, match=r"bad\.npy.*not a readable \.npy"):
        read_depth(tmp_path / "bad.npy")
    with pytest.raises(InputError, match="file not found"):
        read_depth(tmp_path / "none.npy")


# ------------------------------------------------------------------------------------------
# writing
# ------------------------------------------------------------------------------------------


def test_write_is_atomic(tmp_path):
    good = _random_image(1, 6, 6, 3, np.uint8)
    path = write_image(tmp_path / "keep.jpg", good)
    before = path.read_bytes()
    with pytest.raises(InputError, match="16-bit images can be written as PNG or TIFF"):
        write_image(path, good.astype(np.uint16))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.jpg"]  # no temp files left


@pytest.mark.parametrize("arr, suffix, match", [
    (np.zeros((4, 4, 3), np.uint8), ".gif", "unknown image suffix '.gif'"),
    (np.zeros((4, 4, 2), np.uint8), ".png", r"expected \(H, W\), \(H, W, 3\) or \(H, W, 4\)"),
    (np.zeros((0, 4, 3), np.uint8), ".png", "at least 1x1"),
    (np.zeros((4, 4, 3), np.float32), ".png", "expected uint8 or uint16 pixels, found float32"),
])
def test_write_errors(tmp_path, arr, suffix, match):
    with pytest.raises(InputError, match=match):
        write_image(tmp_path / f"x{suffix}", arr)
    with pytest.raises(InputError, match="does not exist"):
        write_image(tmp_path / "no" / "x.png", np.zeros((2, 2), np.uint8))


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------


def _png_with_ihdr(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    iend = struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND"))
    return b"\x89PNG\r\n\x1a\n" + chunk + iend


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match=r"nothing\.png: file not found"):
        read_image(tmp_path / "nothing.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(InputError, match=r"empty\.png: the file is empty"):
        read_image(tmp_path / "empty.png")
    (tmp_path / "notes.png").write_text("hello, this is text")
    with pytest.raises(InputError, match=r"notes\.png: not an image: expected PNG, JPEG"):
        read_image(tmp_path / "notes.png")
    with pytest.raises(InputError, match="found a folder"):
        read_image(tmp_path)
    (tmp_path / "zero.png").write_bytes(_png_with_ihdr(0, 0))
    with pytest.raises(InputError, match=r"zero\.png: cannot decode the PNG"):
        read_image(tmp_path / "zero.png")
    with pytest.raises(InputError, match=r"zero\.png: unreadable PNG header"):
        read_image_size(tmp_path / "zero.png")


@pytest.mark.parametrize("suffix, match", [
    (".png", "truncated PNG: the IEND chunk"),
    (".jpg", r"truncated JPEG: the end-of-image marker \(FFD9\)"),
    (".tif", "TIFF"),
])
def test_truncated_files(tmp_path, suffix, match):
    rng = np.random.default_rng(9)
    img = rng.integers(0, 256, (120, 160, 3), dtype=np.int64).astype(np.uint8)
    path = write_image(tmp_path / f"t{suffix}", img)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(InputError, match=match):
        read_image(path)


def test_truncated_uncompressed_tiff(tmp_path):
    img = _random_image(10, 50, 60, 3, np.uint8)
    tifffile.imwrite(tmp_path / "u.tif", img, photometric="rgb")
    data = (tmp_path / "u.tif").read_bytes()
    (tmp_path / "u.tif").write_bytes(data[: len(data) - 500])
    with pytest.raises(InputError, match=r"u\.tif: .*TIFF"):
        read_image(tmp_path / "u.tif")


def test_unsupported_pixels(tmp_path):
    tifffile.imwrite(tmp_path / "f.tif", np.zeros((4, 5), np.float32))
    with pytest.raises(InputError, match=r"f\.tif: unsupported pixel type float32.*read_depth"):
        read_image(tmp_path / "f.tif")
    tifffile.imwrite(tmp_path / "five.tif", np.zeros((4, 5, 5), np.uint8),
                     photometric="minisblack", planarconfig="contig")
    with pytest.raises(InputError, match=r"five\.tif: unsupported image shape \(4, 5, 5\)"):
        read_image(tmp_path / "five.tif")
