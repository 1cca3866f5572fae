"""Run the docstring examples of the modules that have them."""

import doctest
import importlib

import pytest

MODULES = ["reclaim.scene", "reclaim.config", "reclaim.screws.types", "reclaim.io.clouds"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
