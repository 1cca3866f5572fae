"""The 12 screw head types of the thesis and the bit that unscrews each.

    >>> head_type("T8").bit
    'torx8'
    >>> [h.name for h in HEAD_TYPES if h.drive == "phillips"]
    ['PH1', 'PH2']
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError

__all__ = ["HeadType", "HEAD_TYPES", "head_type", "bit_for", "slug", "NAMES"]


@dataclass(frozen=True)
class HeadType:
    """One head type.

    Attributes:
        name: canonical class name ("T8", "Allen2.5", "Slotted4", "PH2", ...).
        drive: recess family: torx, hex (Allen socket), slot, phillips.
        size: the drive size (Torx number, hex key mm across flats, slotted head mm, PH number).
        recess_mm: Torx point-to-point size, hexagon across flats, slot blade width or Phillips
            cross span (the renderer in :mod:`reclaim.synth.screwheads` draws the same numbers).
        head_diameter_mm: typical head diameter range (min, max) for that drive size.
        bit: name of the bit the robot picks.
    """

    name: str
    drive: str
    size: float
    recess_mm: float
    head_diameter_mm: tuple[float, float]
    bit: str


#: The 12 classes, in the order of the classifier's outputs.
HEAD_TYPES: tuple[HeadType, ...] = (
    HeadType("T6", "torx", 6, 1.70, (3.4, 4.4), "torx6"),
    HeadType("T7", "torx", 7, 1.97, (3.8, 4.8), "torx7"),
    HeadType("T8", "torx", 8, 2.31, (4.2, 5.6), "torx8"),
    HeadType("T9", "torx", 9, 2.50, (4.6, 6.0), "torx9"),
    HeadType("Allen2.5", "hex", 2.5, 2.50, (4.8, 5.8), "hex2.5"),
    HeadType("Allen2.75", "hex", 2.75, 2.75, (5.2, 6.4), "hex2.75"),
    HeadType("Allen4", "hex", 4.0, 4.00, (7.0, 9.0), "hex4"),
    HeadType("Slotted4", "slot", 4.0, 0.60, (4.0, 6.0), "slot4"),
    HeadType("Slotted6.5", "slot", 6.5, 1.00, (6.5, 9.0), "slot6.5"),
    HeadType("Slotted10", "slot", 10.0, 1.60, (10.0, 14.0), "slot10"),
    HeadType("PH1", "phillips", 1, 2.40, (3.8, 5.6), "ph1"),
    HeadType("PH2", "phillips", 2, 3.80, (6.0, 8.5), "ph2"),
)

NAMES: tuple[str, ...] = tuple(h.name for h in HEAD_TYPES)
_BY_NAME = {h.name.lower(): h for h in HEAD_TYPES}
_ALIASES = {"torx6": "T6", "torx7": "T7", "torx8": "T8", "torx9": "T9", "ph1": "PH1", "ph2": "PH2",
            "hex2.5": "Allen2.5", "hex2.75": "Allen2.75", "hex4": "Allen4", "allen_2.5": "Allen2.5",
            "allen_2.75": "Allen2.75", "allen_4": "Allen4", "slot4": "Slotted4", "slot6.5": "Slotted6.5",
            "slot10": "Slotted10", "slotted_4": "Slotted4", "slotted_6.5": "Slotted6.5", "slotted_10": "Slotted10",
            "phillips1": "PH1", "phillips2": "PH2", "slotted4": "Slotted4", "slotted6.5": "Slotted6.5",
            "slotted10": "Slotted10", "allen2.5": "Allen2.5", "allen2.75": "Allen2.75", "allen4": "Allen4"}
#: the names the CLI's JSON uses (issue 6): torx6 ... phillips2
_SLUGS = {"T6": "torx6", "T7": "torx7", "T8": "torx8", "T9": "torx9", "Allen2.5": "allen2.5",
          "Allen2.75": "allen2.75", "Allen4": "allen4", "Slotted4": "slotted4", "Slotted6.5": "slotted6.5",
          "Slotted10": "slotted10", "PH1": "phillips1", "PH2": "phillips2"}


def head_type(name: str) -> HeadType:
    """Look up a head type by its name or a common alias ("torx8", "hex2.5", "ph2")."""
    key = str(name).strip().lower().replace(" ", "")
    key = _ALIASES.get(key, key).lower()
    if key in _BY_NAME:
        return _BY_NAME[key]
    import difflib

    close = difflib.get_close_matches(str(name), list(NAMES), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise InputError(f"unknown screw head type {name!r}{hint} (known: {', '.join(NAMES)})")


def slug(name: str | None) -> str | None:
    """The JSON name of a head type (``"T8"`` -> ``"torx8"``, ``"PH2"`` -> ``"phillips2"``), None if unknown."""
    if not name:
        return None
    try:
        return _SLUGS[head_type(name).name]
    except InputError:
        return None


def bit_for(name: str | None) -> str | None:
    """The bit for a head type name, or None when the type is unknown."""
    if not name:
        return None
    try:
        return head_type(name).bit
    except InputError:
        return None
