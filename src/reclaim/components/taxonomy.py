"""The component classes: the IMAGINE drive taxonomy and the graphics-card parts.

Every class has a display colour (RGB, for overlays) and a one-line description. The drive
classes are the eleven of the thesis (and of :data:`reclaim.synth.hdd.HDD_CLASSES`, in the same
order); the graphics-card classes cover what a disassembled card shows. ``pcb`` belongs to both
families. Foreign annotation files often spell classes differently: :func:`canonical_label`
maps the usual variants (``"shroud"`` -> ``"bay"`` for cards, ``"read_write_head"`` ->
``"rw_head"``...) onto the names here.

    >>> [c.name for c in classes("hdd")][:3]
    ['magnet', 'fpc', 'rw_head']
    >>> get_class("platter").color
    (70, 130, 230)
    >>> canonical_label("Read-Write Head")
    'rw_head'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["ComponentClass", "HDD_CLASSES", "GPU_CLASSES", "FAMILIES", "TAXONOMY", "classes", "class_names",
           "get_class", "canonical_label", "color_of"]


@dataclass(frozen=True)
class ComponentClass:
    """One component class.

    Attributes:
        name: the label used everywhere (snake_case).
        families: the device families that have it (``"hdd"``, ``"gpu"``).
        color: display colour, RGB 0..255.
        description: one line saying what the part is.
    """

    name: str
    families: tuple[str, ...]
    color: tuple[int, int, int]
    description: str


_H, _G, _B = ("hdd",), ("gpu",), ("hdd", "gpu")

#: Every class, the drive classes first in the thesis' order, then the graphics-card classes.
TAXONOMY: tuple[ComponentClass, ...] = (
    ComponentClass("magnet", _H, (230, 60, 60), "voice-coil magnet plate(s) that drive the actuator arm"),
    ComponentClass("fpc", _H, (240, 170, 40), "flexible printed circuit linking the arm to the drive's connector"),
    ComponentClass("rw_head", _H, (250, 240, 60), "actuator arm with the read/write heads at its tip"),
    ComponentClass("spindle_hub", _H, (160, 90, 220), "spindle motor hub at the centre of the platters"),
    ComponentClass("platters_clamp", _H, (240, 110, 200), "clamp ring screwed onto the hub that holds the platters"),
    ComponentClass("platter", _H, (70, 130, 230), "mirror-like magnetic disc(s)"),
    ComponentClass("bay", _B, (120, 200, 120), "drive: cast base (bay) holding the parts; card: cooler shroud"),
    ComponentClass("lid", _H, (150, 150, 160), "top cover of a closed drive"),
    ComponentClass("pcb", _B, (40, 170, 90), "printed circuit board (drive controller board, card board)"),
    ComponentClass("head_contacts", _H, (250, 140, 90), "connector block where the fpc meets the pcb"),
    ComponentClass("top_dumper", _H, (90, 210, 210), "parking ramp / crash stop near the arm"),
    ComponentClass("fan", _G, (60, 200, 250), "cooling fan (rotor and frame)"),
    ComponentClass("heat_sink", _G, (190, 190, 90), "finned aluminium or copper heat sink"),
    ComponentClass("heat_pipe", _G, (210, 120, 50), "copper heat pipe running from the die plate to the fins"),
    ComponentClass("socket", _G, (180, 60, 140), "GPU die and its package / socket area"),
    ComponentClass("memory_chip", _G, (100, 100, 230), "VRAM package around the GPU"),
    ComponentClass("backplate", _G, (120, 120, 120), "metal plate on the back of the card"),
    ComponentClass("bracket", _G, (200, 200, 220), "I/O bracket with the display connectors"),
    ComponentClass("power_connector", _G, (230, 200, 150), "auxiliary PCIe power connector"),
    ComponentClass("capacitor", _G, (140, 220, 60), "capacitor or choke of the voltage regulator"),
)

_BY_NAME = {c.name: c for c in TAXONOMY}
FAMILIES: tuple[str, ...] = ("hdd", "gpu")
#: Drive classes in the thesis' order (equal to ``reclaim.synth.hdd.HDD_CLASSES``).
HDD_CLASSES: tuple[str, ...] = tuple(c.name for c in TAXONOMY if "hdd" in c.families)
#: Graphics-card classes.
GPU_CLASSES: tuple[str, ...] = tuple(c.name for c in TAXONOMY if "gpu" in c.families)

_ALIASES = {
    "read_write_head": "rw_head", "readwrite_head": "rw_head", "head": "rw_head", "arm": "rw_head",
    "actuator": "rw_head", "actuator_arm": "rw_head", "rwhead": "rw_head",
    "spindle": "spindle_hub", "hub": "spindle_hub",
    "clamp": "platters_clamp", "platter_clamp": "platters_clamp",
    "disk": "platter", "disc": "platter", "platters": "platter",
    "base": "bay", "shroud": "bay", "cooler_shroud": "bay", "cover": "lid", "top_cover": "lid",
    "board": "pcb", "flex": "fpc", "flex_cable": "fpc", "ribbon": "fpc",
    "head_contact": "head_contacts", "connector": "head_contacts",
    "top_damper": "top_dumper", "damper": "top_dumper", "ramp": "top_dumper", "parking_ramp": "top_dumper",
    "magnets": "magnet", "fans": "fan", "heatsink": "heat_sink", "heatpipe": "heat_pipe",
    "heat_pipes": "heat_pipe", "gpu": "socket", "die": "socket", "gpu_die": "socket", "vram": "memory_chip",
    "memory": "memory_chip", "back_plate": "backplate", "io_bracket": "bracket",
    "power": "power_connector", "pcie_power": "power_connector", "capacitors": "capacitor",
}


def classes(family: str | None = None) -> tuple[ComponentClass, ...]:
    """The classes of ``family`` (``"hdd"``, ``"gpu"``), or all of them when None.

    Raises:
        InputError: for an unknown family.
    """
    if family is None:
        return TAXONOMY
    if family not in FAMILIES:
        raise InputError(f"family: expected one of {', '.join(FAMILIES)}, found {family!r}")
    return tuple(c for c in TAXONOMY if family in c.families)


def class_names(family: str | None = None) -> tuple[str, ...]:
    """The class names of ``family`` (all when None), in taxonomy order."""
    return tuple(c.name for c in classes(family))


def get_class(name: str) -> ComponentClass:
    """The class called ``name`` (after :func:`canonical_label`).

    Raises:
        InputError: the name is no component class; the message lists the valid ones.
    """
    key = canonical_label(name)
    if key not in _BY_NAME:
        raise InputError(f"component class: expected one of {', '.join(_BY_NAME)}, found {name!r}")
    return _BY_NAME[key]


def canonical_label(name: str) -> str:
    """Normalise a label: lower case, snake_case, and the usual synonyms mapped onto the taxonomy.

    An unknown label comes back normalised but otherwise unchanged.
    """
    key = re.sub(r"[^a-z0-9]+", "_", str(name).strip().lower()).strip("_")
    return key if key in _BY_NAME else _ALIASES.get(key, key)


def color_of(name: str) -> tuple[int, int, int]:
    """Display colour (RGB) of a class; grey for a label outside the taxonomy."""
    c = _BY_NAME.get(canonical_label(name))
    return c.color if c is not None else (128, 128, 128)
