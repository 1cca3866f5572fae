import numpy as np
import pytest

from reclaim.errors import ModelError
from reclaim.screws.classify import Ensemble, Prediction, sweep_threshold


class _Fake:
    def __init__(self, p_screw, size=48, version="v"):
        self.p, self.input_size, self.version, self.margin = p_screw, size, version, 0.4

    def predict(self, crops, radius_mm=None):
        n = len(crops)
        probs = np.zeros((n, 13))
        probs[:, 0] = 1 - self.p
        probs[:, 3] = self.p
        return Prediction(probs, np.zeros((n, 3)))


def test_ensemble_is_the_weighted_mean():
    e = Ensemble([_Fake(0.9), _Fake(0.3, size=64)], [1.2, 0.8], threshold=0.5)
    p = e.predict({48: np.zeros((2, 48, 48, 3)), 64: np.zeros((2, 64, 64, 3))})
    assert p.screw_score == pytest.approx([0.66, 0.66])
    assert p.type_probs[:, 2] == pytest.approx([1.0, 1.0])
    assert e.version == "v+v"
    with pytest.raises(ModelError, match="2 classifiers but 1 weights"):
        Ensemble([_Fake(0.5), _Fake(0.5)], [1.0])
    with pytest.raises(ModelError, match="no classifiers"):
        Ensemble([])


def test_threshold_sweep_picks_the_best_f1():
    rng = np.random.default_rng(0)
    y = rng.random(400) < 0.4
    s = np.where(y, rng.uniform(0.55, 1.0, 400), rng.uniform(0.0, 0.6, 400))
    t, m = sweep_threshold(s, y)
    assert 0.55 <= t <= 0.61 and m["f1"] > 0.95
    # the thesis' range on its sum of weights 2.0 is 0.25..0.75 on the mean
    t2, _ = sweep_threshold(s, y, lo=0.25, hi=0.75)
    assert 0.25 <= t2 <= 0.75
