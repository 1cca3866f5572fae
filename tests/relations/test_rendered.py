"""Predicates derived from a rendered scene's exact geometry against what the renderer built."""

import numpy as np

from reclaim.relations import derive
from reclaim.scene import Scene
from reclaim.synth import render_scene


def test_screw_fastens_matches_the_renderer_on_fresh_drives():
    base = int(np.random.SeedSequence().entropy % 1_000_000) + 3_000_000
    tp = fp = fn = 0
    contains_ok = contains_n = 0
    for seed in range(base, base + 5):
        _, truth = render_scene(np.random.default_rng(seed), size=(1036, 740), cloud=False)
        built = {p.args for p in truth.predicates if p.name == "screw_fastens"}
        d = derive(Scene(components=truth.components, screws=truth.screws, image_size=truth.image_size))
        got = {p.args for p in d.predicates if p.name == "screw_fastens" and p.value}
        tp, fp, fn = tp + len(built & got), fp + len(got - built), fn + len(built - got)
        bays = [c.id for c in truth.components if c.label == "bay"]
        platters = [c.id for c in truth.components if c.label == "platter"]
        if bays and platters and truth.metadata["stage"] != "pcb_up":
            contains_n += 1
            contains_ok += any(p.name == "contains" and p.args == (bays[0], platters[0]) for p in d.predicates)
    assert tp + fn > 0
    assert tp / max(tp + fp, 1) >= 0.95 and tp / max(tp + fn, 1) >= 0.95
    assert contains_ok == contains_n
