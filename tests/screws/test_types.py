import pytest

from reclaim.errors import InputError
from reclaim.screws.types import HEAD_TYPES, NAMES, bit_for, head_type


def test_twelve_types_and_aliases():
    assert len(HEAD_TYPES) == 12 and len(set(NAMES)) == 12
    assert head_type("torx8").name == "T8" and head_type("hex2.5").name == "Allen2.5"
    assert head_type("slot6.5").name == "Slotted6.5" and head_type("PH2").bit == "ph2"
    assert bit_for(None) is None and bit_for("nothing") is None
    with pytest.raises(InputError, match="did you mean 'T8'"):
        head_type("T88")


def test_renderer_draws_the_types_the_classifier_knows():
    from reclaim.synth.screwheads import HEAD_TYPES as RENDERED

    assert tuple(RENDERED) == NAMES
    for h in HEAD_TYPES:
        r = RENDERED[h.name]
        assert (r.bit, r.drive, r.recess_mm, tuple(r.head_diameter_mm)) == (h.bit, h.drive, h.recess_mm, h.head_diameter_mm)
