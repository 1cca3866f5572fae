"""Gaps in the RGB-D clouds of rendered drives (multi-level: rim, platter, floor) against their truth."""

import numpy as np

from reclaim.gaps import GapDetector
from reclaim.synth import render_scene


def test_local_surface_finds_the_rendered_cavities():
    base = int(np.random.SeedSequence().entropy % 100_000) + 5_000_000
    found = total = 0
    vol_ratio = []
    for seed in range(base, base + 4):
        obs, truth = render_scene(np.random.default_rng(seed), size=(691, 493), stage="lid_off")
        if not len(truth.gaps):
            continue
        total += 1
        res = GapDetector().detect(obs)
        t_idx = np.concatenate([g.point_indices for g in truth.gaps])
        if not len(res.gaps):
            continue
        d_idx = np.concatenate([g.point_indices for g in res.gaps])
        inter = len(np.intersect1d(t_idx, d_idx))
        # detected gap points are truth gap points, and they cover a good part of the truth
        if inter / len(d_idx) > 0.6 and inter / len(t_idx) > 0.3:
            found += 1
        vol_ratio.append(sum(g.volume_cm3 for g in res.gaps) / sum(g.volume_cm3 for g in truth.gaps))
    assert total >= 2
    assert found >= total - 1
    assert sorted(vol_ratio)[len(vol_ratio) // 2] < 2.5  # volumes measured as the cloud sees them (median look)
