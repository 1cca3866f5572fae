"""reclaim's exceptions: one hierarchy under :class:`ReclaimError`.

Bad input raises :class:`InputError` whose message names the file (or parameter), what was
expected and what was found. The CLI prints the message on one line and exits with status 2;
the service answers 4xx with the same text.
"""

from __future__ import annotations

from os import PathLike

__all__ = [
    "ReclaimError",
    "InputError",
    "ShapeError",
    "ConfigError",
    "CalibrationError",
    "ModelError",
    "MissingDependencyError",
]


class ReclaimError(Exception):
    """Base class of every error reclaim raises on purpose."""


class InputError(ReclaimError, ValueError):
    """A file or value given to reclaim is missing, malformed or out of range.

    Args:
        message: what was expected and what was found.
        path: the file concerned, if any; it is put in front of the message.

    """

    def __init__(self, message: str, *, path: str | PathLike[str] | None = None) -> None:
        self.path = None if path is None else str(path)
        self.reason = message
        super().__init__(f"{self.path}: {message}" if self.path else message)


class ShapeError(InputError):
    """An array has the wrong shape or dtype."""

    def __init__(self, name: str, expected: str, actual: object, *, path: str | None = None):
        self.expected = expected
        self.actual = actual
        super().__init__(f"{name}: expected {expected}, got {actual}", path=path)


class ConfigError(InputError):
    """A configuration key or value is invalid (unknown keys get a "did you mean")."""


class CalibrationError(ReclaimError, ValueError):
    """Calibration failed or a calibration file lacks what is needed."""


class ModelError(ReclaimError, RuntimeError):
    """A model file is missing, corrupt or does not fit the architecture."""


class MissingDependencyError(ReclaimError, ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


def require(module: str, extra: str):
    """Import an optional dependency or raise :class:`MissingDependencyError` naming the extra.

    Args:
        module: dotted module name, e.g. ``"torch"``.
        extra: the pip extra that provides it, e.g. ``"train"``.

    Returns:
        The imported module.

    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            f"{module} is needed for this; install it with: pip install 'reclaim[{extra}]'"
        ) from exc
