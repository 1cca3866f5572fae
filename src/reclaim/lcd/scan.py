"""Range scans of the two ultrasonic sensors: the :class:`Scan` type and its CSV format.

A scan is one straight pass of the milling head with one sensor logging: the head position
(x, y in the track frame, mm) and the sensor's distance reading (mm) at every sample. The
format is documented in ``docs/lcd.md``::

    # reclaim.lcd.scan/1
    # sensor: 2
    # corner: top-right
    step,x_mm,y_mm,distance_mm
    0,1210.00,412.50,250.13
    1,1209.50,412.50,250.02

A shorter form gives only ``step,distance_mm`` and the pass in the header
(``# start_mm: X, Y``, ``# step_mm: 0.5``, ``# direction: -x``). A reading that is empty,
``nan`` or outside the sensor's range (see :class:`~reclaim.config.LcdConfig`) means no echo.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import InputError

__all__ = ["Corner", "CORNERS", "SCHEMA", "Scan", "read_scan", "write_scan", "other_corner"]

Corner = Literal["top-right", "bottom-left"]
#: the start corners, default first
CORNERS: tuple[str, str] = ("top-right", "bottom-left")
SCHEMA = "reclaim.lcd.scan/1"
_DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}


def other_corner(corner: str) -> str:
    """The alternative start corner of ``corner``."""
    check_corner(corner)
    return CORNERS[1] if corner == CORNERS[0] else CORNERS[0]


def check_corner(corner: str, *, where: str = "corner") -> str:
    if corner not in CORNERS:
        raise InputError(f"{where}: expected one of {', '.join(CORNERS)}, found {corner!r}")
    return corner


@dataclass(frozen=True, eq=False)
class Scan:
    """One sensor's readings along one straight pass of the head.

    Attributes:
        sensor: 1 (vertical pass, gives the height H) or 2 (horizontal pass, gives W).
        x_mm: (N,) float64 head x in the track frame at each reading (mm).
        y_mm: (N,) float64 head y (mm).
        distance_mm: (N,) float64 distance from the sensor face to the surface below (mm);
            NaN where the sensor gave no echo.
        corner: the start corner the pass belongs to, if known.
        source: the file it was read from, if any (for messages).
        meta: further header entries.
    """

    sensor: int
    x_mm: np.ndarray
    y_mm: np.ndarray
    distance_mm: np.ndarray
    corner: str | None = None
    source: str | None = None
    meta: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = self.source or f"sensor {self.sensor} scan"
        if self.sensor not in (1, 2):
            raise InputError(f"sensor: expected 1 or 2, found {self.sensor!r}", path=self.source)
        arrays = []
        for name in ("x_mm", "y_mm", "distance_mm"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.ndim != 1:
                raise InputError(f"{name}: expected a 1-D array, found shape {a.shape}", path=self.source)
            arrays.append(a)
            object.__setattr__(self, name, a)
        if len({a.shape[0] for a in arrays}) != 1:
            raise InputError(
                f"x_mm, y_mm, distance_mm: expected equal lengths, found "
                f"{', '.join(str(a.shape[0]) for a in arrays)}", path=self.source)
        if not (np.isfinite(arrays[0]).all() and np.isfinite(arrays[1]).all()):
            raise InputError(f"{where}: head positions must all be finite numbers")
        if self.corner is not None:
            check_corner(self.corner, where=f"{where}: corner")

    def __len__(self) -> int:
        return int(self.distance_mm.shape[0])


def read_scan(path: str | os.PathLike[str], *, sensor: int | None = None) -> Scan:
    """Read one sensor's scan CSV (format in ``docs/lcd.md``).

    Args:
        path: the CSV file.
        sensor: the sensor it is expected to be (1 or 2); overrides a missing ``# sensor:``
            header, and must agree with one that is present.

    Returns:
        The :class:`Scan`.

    Raises:
        InputError: missing file, bad header, a value that is not a number (the message names
            the line and the column), too few rows, or a sensor number that disagrees.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("scan file not found" if not p.exists() else "expected a file, found a folder", path=p)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"expected a UTF-8 text CSV, found undecodable bytes ({exc.reason})", path=p) from exc
    lines = text.splitlines()
    meta: dict[str, str] = {}
    header: list[str] | None = None
    header_line = 0
    data_lines: list[str] = []
    data_lineno: list[int] = []
    for i, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            if header is None and ":" in body:
                k, v = body.split(":", 1)
                meta[k.strip().lower()] = v.strip()
            continue
        if header is None:
            header = [c.strip().lower() for c in line.split(",")]
            header_line = i
            continue
        data_lines.append(line)
        data_lineno.append(i)
    if header is None:
        raise InputError("expected a header line such as 'step,x_mm,y_mm,distance_mm', found none", path=p)
    if "distance_mm" not in header:
        raise InputError(f"line {header_line}: expected a 'distance_mm' column, found columns {header}", path=p)
    full = "x_mm" in header and "y_mm" in header
    if not full and "step" not in header:
        raise InputError(
            f"line {header_line}: expected columns x_mm and y_mm, or step (with start_mm, step_mm and "
            f"direction in the header), found {header}", path=p)
    if len(data_lines) < 10:
        raise InputError(f"expected at least 10 readings, found {len(data_lines)}", path=p)
    table = _parse_rows(data_lines, data_lineno, header, p)
    col = {name: table[:, j] for j, name in enumerate(header)}

    if full:
        x, y = col["x_mm"], col["y_mm"]
        bad = ~(np.isfinite(x) & np.isfinite(y))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            c = "x_mm" if not np.isfinite(x[i]) else "y_mm"
            raise InputError(f"line {data_lineno[i]}, column {c}: expected a head position in mm, found none", path=p)
    else:
        x, y = _positions_from_steps(col["step"], meta, p, data_lineno)
    if "step" in col:
        steps = col["step"]
        if not np.isfinite(steps).all():
            i = int(np.flatnonzero(~np.isfinite(steps))[0])
            raise InputError(f"line {data_lineno[i]}, column step: expected a sample number, found none", path=p)
        order = np.argsort(steps, kind="stable")
        x, y, dist = x[order], y[order], col["distance_mm"][order]
    else:
        dist = col["distance_mm"]

    file_sensor = meta.get("sensor")
    if file_sensor is not None:
        try:
            fs = int(file_sensor)
        except ValueError:
            raise InputError(f"header 'sensor': expected 1 or 2, found {file_sensor!r}", path=p) from None
        if sensor is not None and fs != sensor:
            raise InputError(f"expected a scan of sensor {sensor}, found the header 'sensor: {fs}'", path=p)
        sensor = fs
    if sensor is None:
        raise InputError("expected the header line '# sensor: 1' or '# sensor: 2', found none", path=p)
    corner = meta.get("corner")
    if corner is not None:
        check_corner(corner, where=f"{p}: header 'corner'")
    extra = {k: v for k, v in meta.items() if k not in ("sensor", "corner")}
    return Scan(sensor=sensor, x_mm=x, y_mm=y, distance_mm=dist, corner=corner, source=str(p), meta=extra)


def _parse_rows(rows: list[str], linenos: list[int], header: list[str], path: Path) -> np.ndarray:
    """Numbers of the data rows; empty fields and 'nan' become NaN; errors name line and column."""
    try:
        table = np.loadtxt(rows, delimiter=",", ndmin=2, dtype=np.float64,
                           converters=lambda s: float(s) if s.strip() else math.nan)
    except ValueError:
        table = None
    if table is not None and table.shape[1] == len(header):
        return table
    # slow path, only to say where the file is wrong
    for row, ln in zip(rows, linenos, strict=True):
        cells = row.split(",")
        if len(cells) != len(header):
            raise InputError(f"line {ln}: expected {len(header)} columns ({','.join(header)}), "
                             f"found {len(cells)}", path=path)
        for name, cell in zip(header, cells, strict=True):
            try:
                float(cell) if cell.strip() else None
            except ValueError:
                raise InputError(f"line {ln}, column {name}: expected a number, found {cell.strip()!r}",
                                 path=path) from None
    raise InputError("could not read the readings as numbers", path=path)  # pragma: no cover


def _positions_from_steps(steps: np.ndarray, meta: dict[str, str], path: Path,
                          linenos: list[int]) -> tuple[np.ndarray, np.ndarray]:
    missing = [k for k in ("start_mm", "step_mm", "direction") if k not in meta]
    if missing:
        raise InputError(f"a step-only scan needs the header entries {', '.join(missing)} "
                         "(e.g. '# start_mm: 1210, 412.5', '# step_mm: 0.5', '# direction: -x')", path=path)
    try:
        sx, sy = (float(v) for v in meta["start_mm"].replace(";", ",").split(","))
        step = float(meta["step_mm"])
    except ValueError:
        raise InputError(f"header start_mm/step_mm: expected 'X, Y' and a number, found "
                         f"{meta['start_mm']!r} / {meta['step_mm']!r}", path=path) from None
    if meta["direction"] not in _DIRECTIONS:
        raise InputError(f"header direction: expected one of {', '.join(_DIRECTIONS)}, found "
                         f"{meta['direction']!r}", path=path)
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"header step_mm: expected a positive number, found {step}", path=path)
    if not np.isfinite(steps).all():
        i = int(np.flatnonzero(~np.isfinite(steps))[0])
        raise InputError(f"line {linenos[i]}, column step: expected a sample number, found none", path=path)
    dx, dy = _DIRECTIONS[meta["direction"]]
    return sx + dx * step * steps, sy + dy * step * steps


def write_scan(scan: Scan, path: str | os.PathLike[str]) -> Path:
    """Write a scan as CSV (full form), atomically; NaN readings are written as ``nan``.

    Returns:
        The path written.
    """
    from ..io._atomic import atomic_write

    head = [f"# {SCHEMA}", f"# sensor: {scan.sensor}"]
    if scan.corner:
        head.append(f"# corner: {scan.corner}")
    head += [f"# {k}: {v}" for k, v in scan.meta.items()]
    head.append("step,x_mm,y_mm,distance_mm")
    n = len(scan)
    table = np.column_stack([np.arange(n), scan.x_mm, scan.y_mm, scan.distance_mm])
    import io

    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt=["%d", "%.3f", "%.3f", "%.3f"])
    return atomic_write(path, "\n".join(head) + "\n" + buf.getvalue())
