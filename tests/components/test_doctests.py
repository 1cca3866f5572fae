"""The docstring examples of the component modules run."""

import doctest
import importlib

import pytest

MODULES = ["reclaim.components", "reclaim.components.taxonomy", "reclaim.components.data", "reclaim.eval.components"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
