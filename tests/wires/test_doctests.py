"""The docstring examples of the wire modules run."""

import doctest
import importlib

import pytest

MODULES = ["reclaim.wires.segments", "reclaim.wires.tiling", "reclaim.wires.datagen", "reclaim.eval.wires",
           "reclaim.synth.wires"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
