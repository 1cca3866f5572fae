"""Lazy re-exports: a package names where each public name lives and imports it on first use."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def attach(package: str, where: dict[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``__getattr__``, ``__dir__`` and ``__all__`` for ``package`` from ``{name: submodule}``."""
    names = sorted(where)

    def __getattr__(name: str) -> Any:
        mod = where.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{mod}"), name)

    def __dir__() -> list[str]:
        return names

    return __getattr__, __dir__, names
