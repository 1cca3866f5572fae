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
MIN_SEGM_AP = 0.65  # measured 0.768 (held-out 40 scenes: 0.753 and 0.724)
MIN_SEGM_AP50 = 0.80  # measured 1.000 (held-out 40 scenes: 0.961 and 0.959)
MIN_MEAN_F = 0.80  # measured 0.928 (held-out 40 scenes: 0.875 and 0.862)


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
    assert ev.segm["AP"] >= MIN_SEGM_AP, ev.table()
    assert ev.segm["AP50"] >= MIN_SEGM_AP50, ev.table()
    assert ev.mean_f >= MIN_MEAN_F, ev.table()
    big = {r["class"]: r for r in ev.per_class}
    for name in ("bay", "platter"):
        if name in big and big[name]["truth"]:
            assert big[name]["segm_AP50"] >= 0.8, ev.table()


@pytest.mark.slow
def test_shipped_model_meets_the_synthetic_targets():
    """The issue's targets on 40 drives rendered now with a seed drawn now: mask AP >= 0.70, AP50 >= 0.90."""
    import numpy as np

    from reclaim.components import ComponentSegmenter
    from reclaim.eval.components import evaluate_segmenter, synthetic_scenes

    seed = int(np.random.SeedSequence().entropy % 1_000_000) + 3_000_000
    ev = evaluate_segmenter(ComponentSegmenter(), synthetic_scenes(40, seed=seed, size=(1382, 986)))
    assert ev.segm["AP"] >= 0.70 and ev.segm["AP50"] >= 0.90, (seed, ev.table())
