"""LCD TV frame removal: ultrasonic range scans -> TV geometry -> a proposed milling path.

Two ultrasonic range sensors ride on the milling head. From the start corner (top-right;
bottom-left when that corner is damaged) sensor 2 passes along x over the TV and sensor 1
along y; each pass shows four edges (outer, inner, inner, outer), later ones are ignored.
From them come W, H, the four frame widths, the frame top and screen heights, and an
anticlockwise milling rectangle on the frame, as JSON and as G-code, for the operator to
confirm. Checks refuse misplaced TVs, odd sizes and inconsistent frames. Nothing is ever sent
to a machine. See ``docs/lcd.md`` for the track frame, the CSV format and the rules.

Modules:
    scan        the Scan type and its CSV format
    edges       robust edge detection in one pass
    geometry    W, H, frames, heights with uncertainties, and the safety checks
    path        the milling rectangle and its moves
    gcode       the G-code program
    plan        plan() / plan_tv(): the rules, LcdResult
    simulate    simulated scans with ground truth
    plot        plot_scan(): a figure of the passes and the path (matplotlib)

Example:
    >>> import numpy as np
    >>> from reclaim.lcd import simulate_scan, plan
    >>> tv = simulate_scan(np.random.default_rng(0), width_mm=700, height_mm=420)
    >>> res = plan(*tv.scans["top-right"])
    >>> res.ok, abs(res.geometry.width_mm - 700) < 2
    (True, True)
"""

from __future__ import annotations

from .edges import EDGE_NAMES, Edge, PassEdges, detect_pass, find_steps
from .gcode import to_gcode
from .geometry import TVGeometry, check_geometry, measure
from .path import MillingPath, Move, milling_path
from .plan import LcdResult, plan, plan_tv
from .plot import plot_scan
from .scan import CORNERS, Scan, other_corner, read_scan, write_scan
from .simulate import SimulatedTV, simulate_scan

__all__ = [
    "CORNERS", "EDGE_NAMES", "Edge", "LcdResult", "MillingPath", "Move", "PassEdges", "Scan",
    "SimulatedTV", "TVGeometry", "check_geometry", "detect_pass", "find_steps", "measure",
    "milling_path", "other_corner", "plan", "plan_tv", "plot_scan", "read_scan",
    "simulate_scan", "to_gcode", "write_scan",
]
