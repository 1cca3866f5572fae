"""The issue's targets on a held-out synthetic set at full sensor resolution (slow)."""

from __future__ import annotations

import pytest

from reclaim.eval.gaps import evaluate_gaps, synthetic_clouds
from reclaim.gaps import detect_gaps
from reclaim.synth.clouds import make_drive_cloud

HELD_OUT = range(5000, 5020)  # never used while tuning; benchmarks/bench_gaps.py uses them too


@pytest.mark.slow
def test_targets_on_20_held_out_drives():
    ev = evaluate_gaps(synthetic_clouds(HELD_OUT))
    print(ev)
    assert ev.precision >= 0.95
    assert ev.detection_rate >= 0.95
    assert ev.volume_error["median"] <= 0.10


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5100, 5104))
def test_no_gaps_on_closed_backside_and_emptied_drives(seed):
    for variant in ("closed", "backside", "emptied"):
        res = detect_gaps(make_drive_cloud(seed, variant=variant).points)
        assert len(res.gaps) == 0, (variant, [g.volume_cm3 for g in res.gaps])
