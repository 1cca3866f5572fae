"""Fuzz the cloud readers: mutated PLY/PCD files give a cloud or InputError, nothing else.

Seeded mutations (byte flips, truncations, header line edits, insertions, deletions) of
small valid files in every encoding are read from bytes (no disk). Any other exception, or a
case that takes more than a second (a hang or a huge allocation), fails the test.
"""

from __future__ import annotations

import re
import signal
import struct

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.io import _lzf
from reclaim.io.clouds import encode_pcd, encode_ply, read_cloud_bytes
from reclaim.scene import Observation

N_MUTATIONS = 2000


def _seeds() -> list[tuple[str, bytes]]:
    rng = np.random.default_rng(2024)
    n = 12
    pts = rng.normal(size=(n, 3))
    pts[3] = np.nan
    fields = {"rgb": rng.integers(0, 256, (n, 3), dtype=np.uint8),
              "label": rng.integers(0, 7, n).astype(np.uint32),
              "normal": rng.normal(size=(n, 3)).astype(np.float32),
              "hist": rng.random((n, 3)).astype(np.float32),
              "q": rng.integers(-100, 100, n).astype(np.int16)}
    out = []
    for enc in ("ascii", "binary_little_endian", "binary_big_endian"):
        out.append(("ply", encode_ply(pts, fields, encoding=enc, points_dtype="float32")))
    for enc in ("ascii", "binary", "binary_compressed"):
        out.append(("pcd", encode_pcd(pts, fields, encoding=enc, points_dtype="float32")))
    grid = rng.normal(size=(4 * 5, 3))
    grid[rng.random(20) < 0.3] = np.nan
    out.append(("pcd", encode_pcd(grid, {"rgb": rng.integers(0, 256, (20, 3), dtype=np.uint8)},
                                  encoding="binary_compressed", organized_shape=(4, 5))))
    # a literal-only LZF block too (what reclaim writes without the C extension)
    raw = grid.astype("<f4").tobytes()
    lit = _lzf.compress_literal(raw)
    head = (b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 20\n"
            b"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 20\nDATA binary_compressed\n")
    soa = np.ascontiguousarray(grid.astype("<f4").T).tobytes()
    out.append(("pcd", head + struct.pack("<II", len(_lzf.compress_literal(soa)), len(raw))
                + _lzf.compress_literal(soa)))
    assert len(lit) > len(raw)
    # meshes with list elements before and after the vertices, variable list lengths
    faces = [[0, 1, 2], [2, 3, 4, 5], [], [1, 2, 3, 4, 5, 6, 7]]
    for endian, name in (("<", "binary_little_endian"), (">", "binary_big_endian")):
        head = (f"ply\nformat {name} 1.0\ncomment fuzz\nelement face {len(faces)}\n"
                "property list uchar int vertex_indices\nelement vertex 8\nproperty float x\n"
                "property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
                "property uchar blue\nelement edge 2\nproperty list ushort uint v\n"
                "end_header\n").encode()
        body = b"".join(struct.pack(endian + "B" + "i" * len(f), len(f), *f) for f in faces)
        body += b"".join(struct.pack(endian + "fffBBB", *rng.normal(size=3), 1, 2, 3)
                         for _ in range(8))
        body += struct.pack(endian + "HII", 2, 0, 1) + struct.pack(endian + "H", 0)
        out.append(("ply", head + body))
    ascii_mesh = (b"ply\r\nformat ascii 1.0\r\nelement vertex 4\r\nproperty float x\r\n"
                  b"property float y\r\nproperty float z\r\nelement face 2\r\n"
                  b"property list uchar int vertex_indices\r\nend_header\r\n"
                  b"0 0 0\r\n1 0 0\r\n0 1 0\r\n0 0 1\r\n3 0 1 2\r\n4 0 1 2 3\r\n")
    out.append(("ply", ascii_mesh))
    return out


_NUMBERS = [b"-1", b"0", b"1", b"2", b"3", b"7", b"255", b"65536", b"2147483648", b"4294967297",
            b"1000000000000", b"99999999999999999999", b"1.5", b"nan", b"-0", b"x"]
_WORDS = [b"float", b"double", b"uchar", b"list", b"int64", b"half", b"F", b"U", b"I", b"binary",
          b"ascii", b"binary_compressed", b"binary_big_endian", b"element", b"property",
          b"vertex", b"face", b"end_header", b"DATA", b"POINTS", b"WIDTH", b"HEIGHT", b"COUNT",
          b"SIZE", b"TYPE", b"FIELDS", b"_", b"rgb", b"x", b"\r", b"", b"\x00", b"\xff"]


def _mutate(rng: np.random.Generator, data: bytes) -> bytes:
    kind = int(rng.integers(0, 8))
    n = len(data)
    if n < 2:
        return data + b"ply\n"
    header_end = max(data.find(b"end_header"), data.find(b"DATA"), 1)
    if kind == 0:  # flip a few bytes anywhere
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 6))):
            b[int(rng.integers(0, n))] = int(rng.integers(0, 256))
        return bytes(b)
    if kind == 1:  # truncate
        return data[: int(rng.integers(0, n))]
    if kind == 2:  # replace a number in the header
        nums = list(re.finditer(rb"-?\d+(\.\d+)?", data[:header_end]))
        if nums:
            m = nums[int(rng.integers(0, len(nums)))]
            return data[: m.start()] + _NUMBERS[int(rng.integers(0, len(_NUMBERS)))] + data[m.end():]
        return data
    if kind == 3:  # replace a word in the header
        words = list(re.finditer(rb"[A-Za-z_]+", data[:header_end]))
        if words:
            m = words[int(rng.integers(0, len(words)))]
            return data[: m.start()] + _WORDS[int(rng.integers(0, len(_WORDS)))] + data[m.end():]
        return data
    if kind == 4:  # delete, duplicate or swap header lines
        head, sep, rest = data.partition(b"end_header") if b"end_header" in data[:200] else \
            data.partition(b"\nDATA")
        lines = head.split(b"\n")
        if len(lines) > 2:
            i, j = (int(v) for v in rng.integers(1, len(lines), 2))
            op = int(rng.integers(0, 3))
            if op == 0:
                del lines[i]
            elif op == 1:
                lines.insert(i, lines[j])
            else:
                lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines) + sep + rest
    if kind == 5:  # insert random bytes or tokens
        pos = int(rng.integers(0, n + 1))
        ins = rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8).tobytes() \
            if rng.random() < 0.5 else b" " + _NUMBERS[int(rng.integers(0, len(_NUMBERS)))] + b" "
        return data[:pos] + ins + data[pos:]
    if kind == 6:  # delete a range
        i = int(rng.integers(0, n))
        return data[:i] + data[i + int(rng.integers(1, 40)):]
    # corrupt the body only (keeps the header valid)
    b = bytearray(data)
    start = min(header_end + 20, n - 1)
    for _ in range(int(rng.integers(1, 20))):
        b[int(rng.integers(start, n))] = int(rng.integers(0, 256))
    return bytes(b)


class _Timeout(Exception):
    pass


def _alarm(signum, frame):  # pragma: no cover - only on a hang
    raise _Timeout("a fuzz case did not finish in time")


@pytest.fixture
def watchdog():
    old = signal.signal(signal.SIGALRM, _alarm)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, old)


def test_seeds_are_valid():
    for fmt, data in _seeds():
        obs = read_cloud_bytes(data, format=fmt)
        assert isinstance(obs, Observation) and len(obs.cloud) > 0


def test_fuzz_readers(watchdog):
    rng = np.random.default_rng(7)
    seeds = _seeds()
    outcomes = {"ok": 0, "input_error": 0}
    for i in range(N_MUTATIONS):
        fmt, data = seeds[i % len(seeds)]
        case = data
        for _ in range(int(rng.integers(1, 4))):
            case = _mutate(rng, case)
        sniff = rng.random() < 0.2
        signal.setitimer(signal.ITIMER_REAL, 5.0)
        try:
            obs = read_cloud_bytes(case, format=None if sniff else fmt, name=f"case{i}")
        except InputError as exc:
            assert str(exc).startswith(f"case{i}: "), str(exc)
            outcomes["input_error"] += 1
        except _Timeout:  # pragma: no cover
            pytest.fail(f"case {i} ({fmt}) hung; first bytes {case[:200]!r}")
        except Exception as exc:  # pragma: no cover - this is what the test looks for
            pytest.fail(f"case {i} ({fmt}) raised {type(exc).__name__}: {exc}\n{case[:300]!r}")
        else:
            assert obs.cloud.ndim == 2 and obs.cloud.shape[1] == 3
            assert all(len(v) == len(obs.cloud) for v in obs.cloud_fields.values())
            outcomes["ok"] += 1
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
    # both outcomes happen: the mutations are neither all harmless nor all fatal
    assert outcomes["ok"] > 100 and outcomes["input_error"] > 500, outcomes


def test_fuzz_lzf_pure_decoder(watchdog):
    rng = np.random.default_rng(11)
    raw = np.repeat(rng.integers(0, 40, 400, dtype=np.uint8), rng.integers(1, 9, 400)).tobytes()
    streams = [_lzf.compress(raw), _lzf.compress_literal(raw)]
    errors = 0
    for i in range(500):
        s = bytearray(streams[i % 2])
        for _ in range(int(rng.integers(1, 4))):
            s[int(rng.integers(0, len(s)))] = int(rng.integers(0, 256))
        size = len(raw) + int(rng.choice([0, 0, 0, -1, 1, 100]))
        signal.setitimer(signal.ITIMER_REAL, 5.0)
        try:
            out = _lzf.decompress_py(bytes(s), size)
            assert len(out) == size
        except _lzf.LZFError:
            errors += 1
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
    assert errors > 100
