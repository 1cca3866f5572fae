"""The shipped model on freshly rendered drives it never saw (seeds apart from its training data).

The thresholds sit below what the shipped model measured on these very scenes (see
docs/components.md: held-out figures on 40 scenes are in the model card), so that a retrained
model that is clearly worse fails here.
"""

from __future__ import annotations

import pytest

from .helpers import FRESH_SEED

pytest.importorskip("torch")

#: measured with the shipped model on these three scenes: see docs/components.md
MIN_SEGM_AP50 = 0.80  # measured 0.889 (held-out 40 scenes: 0.865)
MIN_MEAN_F = 0.75  # measured 0.853 (held-out 40 scenes: 0.754)


@pytest.fixture(scope="module")
def evaluation():
    from reclaim.components import ComponentSegmenter
    from reclaim.eval.components import evaluate_segmenter, synthetic_scenes

    seg = ComponentSegmenter()
    return evaluate_segmenter(seg, synthetic_scenes(3, seed=FRESH_SEED, size=(1382, 986)))


def test_shipped_model_card():
    from reclaim.components.taxonomy import HDD_CLASSES
    from reclaim.nn.weights import load_weights, shipped

    path = shipped("components")
    assert path.stat().st_size < 25e6
    _, card = load_weights(path)
    assert tuple(card["classes"]) == HDD_CLASSES
    assert card["metrics"]["held_out_synthetic"]["segm"]["AP50"] > 0


def test_shipped_model_on_fresh_scenes(evaluation):
    ev = evaluation
    assert ev.n_images == 3
    assert ev.segm["AP50"] >= MIN_SEGM_AP50, ev.table()
    assert ev.mean_f >= MIN_MEAN_F, ev.table()
    big = {r["class"]: r for r in ev.per_class}
    for name in ("bay", "platter"):
        if name in big and big[name]["truth"]:
            assert big[name]["segm_AP50"] >= 0.8, ev.table()
