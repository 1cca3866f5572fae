"""The taxonomy covers the synthetic drive classes and the graphics-card parts."""

from __future__ import annotations

import pytest

from reclaim.components import taxonomy as tx
from reclaim.errors import InputError
from reclaim.synth.hdd import HDD_CLASSES as SYNTH_HDD


def test_drive_classes_are_the_synth_classes_in_order():
    assert tx.HDD_CLASSES == SYNTH_HDD
    assert tx.class_names("hdd") == SYNTH_HDD


def test_graphics_card_classes_cover_the_issue():
    gpu = set(tx.class_names("gpu"))
    for name in ("pcb", "fan", "bay", "heat_pipe", "socket"):
        assert name in gpu
    assert "platter" not in gpu


def test_every_class_has_colour_and_description():
    names = [c.name for c in tx.TAXONOMY]
    assert len(names) == len(set(names))
    colors = [c.color for c in tx.TAXONOMY]
    assert len(set(colors)) == len(colors)
    for c in tx.TAXONOMY:
        assert len(c.color) == 3 and all(isinstance(v, int) and 0 <= v <= 255 for v in c.color)
        assert c.description and "\n" not in c.description
        assert set(c.families) <= set(tx.FAMILIES) and c.families


@pytest.mark.parametrize(("raw", "want"), [("Read-Write Head", "rw_head"), ("shroud", "bay"), ("PCB", "pcb"),
                                           ("top damper", "top_dumper"), ("heatpipe", "heat_pipe"),
                                           ("something else", "something_else")])
def test_canonical_label(raw, want):
    assert tx.canonical_label(raw) == want


def test_unknown_class_and_family_raise():
    with pytest.raises(InputError, match="component class: expected one of .*found 'toaster'"):
        tx.get_class("toaster")
    with pytest.raises(InputError, match="family: expected one of hdd, gpu, found 'phone'"):
        tx.classes("phone")
    assert tx.color_of("toaster") == (128, 128, 128)
