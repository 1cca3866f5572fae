"""Head types of one look made consistent (`reclaim.screws.detector.type_consensus`)."""

from __future__ import annotations

import numpy as np

from reclaim.screws.detector import settled_by_joint, type_consensus
from reclaim.screws.types import NAMES

T6, T7, T8, T9 = (NAMES.index(n) for n in ("T6", "T7", "T8", "T9"))


def _row(**p: float) -> np.ndarray:
    r = np.full(len(NAMES), 1e-3)
    for k, v in p.items():
        r[NAMES.index(k)] = v
    return r / r.sum()


def _lid(extra: np.ndarray, extra_r: float) -> tuple[np.ndarray, np.ndarray]:
    confident = [_row(T8=c, T9=1 - c) for c in (0.99, 0.87, 0.85, 0.89, 0.95)]
    probs = np.array(confident + [extra])
    radii = np.array([2.26, 2.39, 2.34, 2.39, 2.5, extra_r])
    return probs, radii


def test_an_uncertain_head_takes_the_type_its_joint_shares():
    probs, radii = _lid(_row(T9=0.58, T8=0.40), 2.53)  # a lid screw read T9 among lid screws read T8
    out = type_consensus(probs, radii, below=0.8)
    assert out[-1].argmax() == T8
    assert abs(out[-1].max() - probs[-1].max()) < 1e-9  # its reported confidence stays its own
    assert np.array_equal(out[:-1].argmax(axis=1), probs[:-1].argmax(axis=1))  # the confident ones keep theirs
    assert np.allclose(out.sum(axis=1), 1.0)


def test_a_head_of_another_size_or_clearly_another_type_keeps_its_type():
    small, r_small = _lid(_row(T6=0.55, T8=0.40), 1.70)  # a clamp screw: 30 % smaller than the lid's
    assert type_consensus(small, r_small, below=0.8)[-1].argmax() == T6
    other, r_other = _lid(_row(T7=0.75, T6=0.15, T8=0.1), 2.40)  # same size, but T8 is not in question
    assert type_consensus(other, r_other, below=0.8)[-1].argmax() == T7


def test_no_consensus_without_two_confident_heads_that_agree():
    probs = np.array([_row(T8=0.95), _row(T9=0.6, T8=0.4), _row(T7=0.7, T8=0.3)])
    out = type_consensus(probs, np.array([2.4, 2.45, 2.42]), below=0.8)
    assert np.array_equal(out.argmax(axis=1), probs.argmax(axis=1))  # one confident head is no joint
    split = np.array([_row(T8=0.95), _row(T9=0.9), _row(T8=0.9), _row(T9=0.95), _row(T7=0.6, T8=0.39)])
    out = type_consensus(split, np.full(5, 2.4), below=0.8)
    assert out[-1].argmax() == T7  # the confident ones disagree (2 T8, 2 T9): nothing to follow
    assert np.array_equal(type_consensus(probs, np.array([2.4, 2.45, 2.42]), below=0.0), probs)


def _settled(probs: np.ndarray, radii: np.ndarray) -> np.ndarray:
    return settled_by_joint(probs, radii, sure=0.9, below=0.8, size=0.08, share=0.2)


def test_more_views_are_spared_only_for_heads_their_joint_settles():
    probs, radii = _lid(_row(T9=0.58, T8=0.40), 2.40)
    s = _settled(probs, radii)
    # the lid screws read T8 under 0.9 (and the one the consensus turns to T8) follow the two sure ones
    assert s.tolist() == [False, True, True, True, False, True]
    out = type_consensus(probs, radii, below=0.8, size=0.08)
    assert (out[s].argmax(axis=1) == T8).all()  # what the views were spared for is what the joint decides
    small, r_small = _lid(_row(T6=0.55, T8=0.40), 1.70)
    assert not _settled(small, r_small)[-1]  # another size: not of the joint
    other, r_other = _lid(_row(T7=0.85, T8=0.1, T6=0.05), 2.40)
    assert not _settled(other, r_other)[-1]  # confident enough to keep T7: the views decide
    one = np.array([_row(T8=0.95), _row(T9=0.6, T8=0.4), _row(T8=0.7, T9=0.3)])
    assert not _settled(one, np.array([2.4, 2.45, 2.42])).any()  # one sure head is no joint


def test_nms_keeps_one_screw_per_centre():
    """A head (r 15) and the ring round it (its washer or boss, r 27, box IoU 0.31) are one screw: the
    weaker goes. Two heads side by side stay, and so does a ring whose centre lies off the head's."""
    from reclaim.screws.detector import nms_circles

    xy = np.array([[100.0, 100.0], [101.0, 99.0], [160.0, 100.0], [100.0, 160.0], [100.0, 190.0]])
    r = np.array([15.0, 27.0, 15.0, 15.0, 15.0])
    score = np.array([0.99, 0.96, 0.98, 0.97, 0.95])
    assert sorted(nms_circles(xy, r, score).tolist()) == [0, 2, 3, 4]
    assert sorted(nms_circles(xy, r, score, same_centre=0.0).tolist()) == [0, 1, 2, 3, 4]  # by IoU alone
    score[1] = 1.0  # the ring scored higher: it is the one kept there
    assert sorted(nms_circles(xy, r, score).tolist()) == [1, 2, 3, 4]
