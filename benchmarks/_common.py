"""Helpers the benchmark scripts share (run as ``python benchmarks/bench_x.py``: this folder is on the path)."""

from __future__ import annotations


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB (``VmHWM``; ``ru_maxrss`` survives ``exec`` on Linux)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")
