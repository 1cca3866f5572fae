import numpy as np
import pytest

from reclaim.config import LcdConfig
from reclaim.errors import InputError
from reclaim.lcd import CORNERS, Scan, detect_pass, find_steps, plan, simulate_scan

SEEDS = [101, 202, 303, 404, 505, 606]


def _rand_tv(rng, **kw):
    w = rng.uniform(400, 1300)
    h = float(np.clip(rng.uniform(0.5, 0.7) * w, 230, 900))
    fr = tuple(float(v) for v in rng.uniform(14, 45) + rng.normal(0, 1.0, 4))
    kw.setdefault("noise_mm", rng.uniform(0.3, 1.0))
    return simulate_scan(rng, width_mm=w, height_mm=h, frame_widths=fr, thickness_mm=rng.uniform(35, 100),
                         recess_mm=rng.uniform(4, 12), **kw)


def test_find_steps_on_a_clean_staircase():
    f = np.r_[np.full(40, 250.0), np.full(40, 190.0), np.full(40, 196.0), np.full(40, 250.0)]
    steps = find_steps(f, window=8, high=2.5, low=1.25)
    assert [s for _, _, s in steps] == [-1, 1, 1]
    for (lo, hi, _), at in zip(steps, (40, 80, 120), strict=True):
        assert lo <= at < hi


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("corner", CORNERS)
def test_every_edge_within_1mm_with_ultrasonic_noise(seed, corner):
    rng = np.random.default_rng(seed)
    tv = _rand_tv(rng)
    s1, s2 = tv.scans[corner]
    for scan in (s1, s2):
        p = detect_pass(scan, corner=corner)
        assert p.ok, p.problem
        truth = tv.truth["edges"][corner][str(scan.sensor)]
        assert [e.name for e in p.edges] == list(truth)
        for e in p.edges:
            assert abs(e.position_mm - truth[e.name]) <= 1.0, (e.name, e.position_mm, truth[e.name])
            # the reported uncertainty is honest: the error is within 4 sigma
            assert abs(e.position_mm - truth[e.name]) <= 4 * e.sigma_mm + 0.05
        assert 0.5 * tv.truth["noise_mm"] < p.noise_mm < 1.6 * tv.truth["noise_mm"]


def test_beam_footprint_correction_matters():
    rng = np.random.default_rng(7)
    tv = simulate_scan(rng, beam_radius_mm=3.0, noise_mm=0.3)
    s1, s2 = tv.scans["top-right"]
    truth = tv.truth["edges"]["top-right"]["2"]
    good = detect_pass(s2, config=LcdConfig(beam_radius_mm=3.0))
    bad = detect_pass(s2, config=LcdConfig(beam_radius_mm=0.0))
    err_good = max(abs(e.position_mm - truth[e.name]) for e in good.edges)
    err_bad = min(abs(e.position_mm - truth[e.name]) for e in bad.edges)
    assert err_good < 0.6 < 2.0 < err_bad


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_bumps_after_the_fourth_edge_do_not_change_the_answer(seed):
    for corner in CORNERS:
        plain = simulate_scan(np.random.default_rng(seed), bezel="plain")
        bumps = simulate_scan(np.random.default_rng(seed), bezel="bumps")
        a, b = plan(*plain.scans[corner]), plan(*bumps.scans[corner])
        assert a.ok and b.ok
        # the scans really differ (there is something after the fourth edge) ...
        d_plain, d_bumps = plain.scans[corner][1].distance_mm, bumps.scans[corner][1].distance_mm
        assert np.sum(np.abs(d_plain - d_bumps) > 5) > 20
        assert len(b.passes[corner][2].later_mm) > len(a.passes[corner][2].later_mm)
        # ... and the answer is the same
        assert a.to_dict()["geometry"] == b.to_dict()["geometry"]
        assert a.to_dict()["path"] == b.to_dict()["path"]


def test_heights_of_frame_and_screen():
    rng = np.random.default_rng(31)
    tv = simulate_scan(rng, thickness_mm=70, recess_mm=8, sound_speed_error=0.0, noise_mm=0.6)
    p = detect_pass(tv.scans["top-right"][1])
    assert p.heights_mm["frame_near"] == pytest.approx(70, abs=0.3)
    assert p.heights_mm["frame_far"] == pytest.approx(70, abs=0.3)
    assert p.heights_mm["screen"] == pytest.approx(62, abs=0.3)
    assert p.height_sigmas_mm["screen"] < 0.1


def test_pass_problems_are_reported_not_raised():
    rng = np.random.default_rng(5)
    tv = simulate_scan(rng, recess_mm=0.5)  # no visible screen step
    p = detect_pass(tv.scans["top-right"][1])
    assert not p.ok and not p.damaged
    assert "expected the far outer" in p.problem or "no inner" in p.problem or "only" in p.problem
    # a pass that starts over the TV
    s2 = tv.scans["top-right"][1]
    inside = s2.x_mm < tv.truth["outer_xyxy_mm"][2] - 30
    cut = Scan(sensor=2, x_mm=s2.x_mm[inside], y_mm=s2.y_mm[inside], distance_mm=s2.distance_mm[inside])
    p = detect_pass(cut, corner="top-right")
    assert not p.ok and "starts over the TV" in p.problem


def test_malformed_passes_raise():
    rng = np.random.default_rng(6)
    s1, s2 = simulate_scan(rng).scans["top-right"]
    with pytest.raises(InputError, match="expected a pass towards -x"):
        detect_pass(Scan(sensor=2, x_mm=s2.x_mm[::-1], y_mm=s2.y_mm, distance_mm=s2.distance_mm), corner="top-right")
    with pytest.raises(InputError, match="straight pass"):
        detect_pass(Scan(sensor=2, x_mm=s2.x_mm, y_mm=s2.y_mm + np.linspace(0, 80, len(s2)),
                         distance_mm=s2.distance_mm), corner="top-right")
    with pytest.raises(InputError, match="from the top-right corner, but bottom-left"):
        detect_pass(s2, corner="bottom-left")
    with pytest.raises(InputError, match="readings with an echo"):
        detect_pass(Scan(sensor=1, x_mm=s1.x_mm, y_mm=s1.y_mm, distance_mm=np.full(len(s1), np.nan)),
                    corner="top-right")
