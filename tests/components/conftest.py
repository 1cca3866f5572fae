"""Component tests run torch on one thread: the test machine is shared, and oversubscribed
OpenMP threads make small convolutions many times slower."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module", autouse=True)
def _one_torch_thread():
    try:
        import torch
    except ImportError:  # pragma: no cover - the torch-free tests still run
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
