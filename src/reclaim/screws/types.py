"""The 12 screw head types of the thesis and the bit that unscrews each.

    >>> head_type("T8").bit
    'torx_t8'
    >>> [h.name for h in HEAD_TYPES if h.drive == "phillips"]
    ['PH1', 'PH2']
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError

__all__ = ["HeadType", "HEAD_TYPES", "head_type", "bit_for", "NAMES"]


@dataclass(frozen=True)
class HeadType:
    """One head type.

    Attributes:
        name: canonical class name ("T8", "Allen2.5", "Slotted4", "PH2", ...).
        drive: recess family: torx, allen (hex socket), slotted, phillips.
        size: the drive size (Torx number, hex key mm across flats, blade width mm, PH number).
        recess_mm: width of the recess across (points for Torx, flats for hex, slot length).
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
    HeadType("T6", "torx", 6, 1.70, (3.0, 4.5), "torx_t6"),
    HeadType("T7", "torx", 7, 1.97, (3.5, 5.0), "torx_t7"),
    HeadType("T8", "torx", 8, 2.30, (4.0, 6.0), "torx_t8"),
    HeadType("T9", "torx", 9, 2.50, (4.5, 6.5), "torx_t9"),
    HeadType("Allen2.5", "allen", 2.5, 2.50, (4.5, 6.0), "hex_2.5"),
    HeadType("Allen2.75", "allen", 2.75, 2.75, (5.0, 6.5), "hex_2.75"),
    HeadType("Allen4", "allen", 4.0, 4.00, (7.0, 8.5), "hex_4"),
    HeadType("Slotted4", "slotted", 4.0, 4.0, (4.0, 5.5), "slotted_4"),
    HeadType("Slotted6.5", "slotted", 6.5, 6.5, (6.5, 8.0), "slotted_6.5"),
    HeadType("Slotted10", "slotted", 10.0, 10.0, (10.0, 12.0), "slotted_10"),
    HeadType("PH1", "phillips", 1, 3.2, (3.5, 6.0), "phillips_ph1"),
    HeadType("PH2", "phillips", 2, 4.8, (5.5, 9.0), "phillips_ph2"),
)

NAMES: tuple[str, ...] = tuple(h.name for h in HEAD_TYPES)
_BY_NAME = {h.name.lower(): h for h in HEAD_TYPES}
_ALIASES = {"torx6": "T6", "torx7": "T7", "torx8": "T8", "torx9": "T9", "ph1": "PH1", "ph2": "PH2",
            "hex2.5": "Allen2.5", "hex2.75": "Allen2.75", "hex4": "Allen4", "allen_2.5": "Allen2.5",
            "allen_2.75": "Allen2.75", "allen_4": "Allen4", "slotted_4": "Slotted4",
            "slotted_6.5": "Slotted6.5", "slotted_10": "Slotted10"}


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


def bit_for(name: str | None) -> str | None:
    """The bit for a head type name, or None when the type is unknown."""
    if not name:
        return None
    try:
        return head_type(name).bit
    except InputError:
        return None
