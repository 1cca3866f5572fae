import numpy as np

from reclaim.synth import render_scene
from reclaim.synth.screwheads import HEAD_TYPE_NAMES, HEAD_TYPES


def test_boards_draw_every_head_type_at_its_size():
    base = int(np.random.SeedSequence().entropy % 100_000) + 4_000_000
    seen = set()
    for seed in (base, base + 1, base + 2):
        obs, truth = render_scene(np.random.default_rng(seed), "board", size=(691, 493), cloud=False)
        mpp = truth.metadata["mm_per_px_table"]
        screws = [s for s in truth.screws if s.label == "screw"]
        assert len(screws) >= 10 and any(s.label == "artefact" for s in truth.screws)
        for s in screws:
            seen.add(s.head_type)
            lo, hi = HEAD_TYPES[s.head_type].head_diameter_mm
            # the head as drawn: its diameter within the type's range (or shrunk to fit the grid)
            assert 2 * s.radius_mm <= hi + 0.05
            assert abs(s.radius_px * mpp - s.radius_mm) < 0.15 * s.radius_mm
    assert len(seen) >= 10 and seen <= set(HEAD_TYPE_NAMES)


def test_board_is_deterministic():
    a, _ = render_scene(np.random.default_rng(5), "board", size=(320, 228), cloud=False)
    b, _ = render_scene(np.random.default_rng(5), "board", size=(320, 228), cloud=False)
    assert np.array_equal(a.rgb, b.rgb)
