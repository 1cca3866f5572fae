"""Shared pytest set-up: the `slow` marker, RNG isolation and the real-data folder."""

from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# `reclaim synth` run in this process (CliRunner) would keep the test process at its peak memory
# for the rest of the session; tests/test_memory.py checks the setting in a child process
os.environ.setdefault("RECLAIM_RETAIN_MEMORY", "0")


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _restore_rng_state():
    """Each test leaves numpy's and Python's global RNG state as it found it."""
    np_state = np.random.get_state()  # noqa: NPY002 - restoring the legacy global state
    py_state = random.getstate()
    yield
    np.random.set_state(np_state)  # noqa: NPY002
    random.setstate(py_state)


def shared_data_dir() -> Path | None:
    """The real data folder (../shared/data or $RECLAIM_DATA), or None where absent."""
    env = os.environ.get("RECLAIM_DATA")
    for cand in ([Path(env)] if env else []) + [ROOT.parent / "shared" / "data", Path("/work/shared/data")]:
        if cand.is_dir():
            return cand
    return None


@pytest.fixture
def shared_data() -> Path:
    """Path of the real data; skips the test cleanly where it is absent."""
    d = shared_data_dir()
    if d is None:
        pytest.skip("real data folder ../shared/data not present")
    return d
