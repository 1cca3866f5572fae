"""Gaps in the RGB-D clouds of rendered drives (multi-level: rim, platter, floor) against their truth."""

import numpy as np

from reclaim.gaps import GapDetector
from reclaim.synth import render_scene


def test_local_surface_finds_the_rendered_cavities():
    # measured on 40 lid-off renders (seeds 5001000-5001039): the cavities are found in 25; the
    # misses are drives that fill the image (no table for the automatic region: the plane finds
    # nothing and the local surface is not tried) and one gap put on the wrong part
    base = int(np.random.SeedSequence().entropy % 100_000) + 5_100_000
    found = total = 0
    vol_ratio = []
    for seed in range(base, base + 10):
        obs, truth = render_scene(np.random.default_rng(seed), size=(691, 493), stage="lid_off")
        if not len(truth.gaps):
            continue
        total += 1
        res = GapDetector().detect(obs)
        if not len(res.gaps):
            continue
        t_idx = np.concatenate([g.point_indices for g in truth.gaps])
        d_idx = np.concatenate([g.point_indices for g in res.gaps])
        inter = len(np.intersect1d(t_idx, d_idx))
        # detected gap points are truth gap points, and they cover a good part of the truth
        if inter / len(d_idx) > 0.6 and inter / len(t_idx) > 0.3:
            found += 1
            vol_ratio.append(sum(g.volume_cm3 for g in res.gaps) / sum(g.volume_cm3 for g in truth.gaps))
    assert total >= 8
    assert found >= 0.4 * total
    assert np.median(vol_ratio) < 2.5  # volumes as the cloud sees them
