"""Gaps in the RGB-D clouds of rendered drives (multi-level: rim, platter, floor) against their truth."""

import numpy as np
import pytest

from reclaim.gaps import GapDetector
from reclaim.synth import render_scene
from reclaim.synth.render import render


def test_local_surface_finds_the_rendered_cavities():
    # measured on 40 lid-off renders (seeds 5001000-5001039): the cavities are found in 29 (25
    # before the table came from the rig: drives that fill the image had no table for the
    # automatic region, and thin 2.5" drives stand less than 8 mm above it)
    base = int(np.random.SeedSequence().entropy % 100_000) + 5_100_000
    found = total = 0
    vol_ratio = []
    for seed in range(base, base + 16):  # 29 of 40 found: with 16 scenes fewer than 40 % is a 1-in-400 draw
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
    assert total >= 12, base
    assert found >= 0.4 * total, (base, found, total)
    assert np.median(vol_ratio) < 2.5, base  # volumes as the cloud sees them


def test_local_envelope_ignores_speckle():
    """Depth speckle on a flat part (a mirror platter) must not lift the local surface above it."""
    from reclaim.gaps.surface import LocalSurface

    rng = np.random.default_rng(int(np.random.SeedSequence().entropy % 2**32))
    a, b = np.meshgrid(np.arange(0, 0.08, 0.0005), np.arange(0, 0.06, 0.0005))
    ab = np.column_stack([a.ravel(), b.ravel()])
    depth = np.full(len(ab), 0.50) + rng.normal(0, 0.0002, len(ab))
    spikes = rng.random(len(ab)) < 0.03  # 3 % of the points read 4 mm too near
    depth[spikes] -= 0.004
    raw = LocalSurface.fit(ab, depth, cell=0.001, median_cells=1)
    med = LocalSurface.fit(ab, depth, cell=0.001, median_cells=5)
    inner = (slice(10, -10), slice(10, -10))
    assert np.median(0.50 - raw.grid[inner]) > 0.003  # lifted to the spikes: the plate would be a gap
    assert np.abs(0.50 - med.grid[inner]).max() < 0.0015


def test_platter_below_the_rim_is_not_a_gap():
    """Regression: on this drive the rim plane made the platter, 5 mm below the rim, an 18.9 cm3 "gap"
    (under the volume filter, so auto kept the plane); the level rule switches to the local surface."""
    from reclaim.eval.predicates import match_entities

    obs, truth = render_scene(np.random.default_rng([880000, 14]), "hdd", size=(1382, 986), stage="lid_off")
    res = GapDetector().detect(obs)
    assert res.surface_mode == "local" and any("wider than" in w for w in res.warnings)
    pred = truth.replace(components=[], screws=[], wires=[], gaps=list(res.gaps))
    m = match_entities(pred, truth.replace(components=[], screws=[], wires=[]))
    assert len(m.gaps) == len(res.gaps)  # every gap found lies in a truth gap


def test_deep_plane_probe_skips_to_the_local_surface_with_the_same_gaps():
    """On a lid-off 3.5" drive the rim plane puts the whole interior below its level; auto then
    skips the plane's clustering and gives exactly what the local surface gives."""
    base = int(np.random.SeedSequence().entropy % 100_000)
    for i in range(40):  # about one lid-off drive in six at this size has it (4 of 24 measured)
        obs, _ = render_scene(np.random.default_rng([5_300_000, base, i]), "hdd", size=(1382, 986), stage="lid_off")
        res = GapDetector().detect(obs)
        if res.plane_too_deep:
            break
    else:
        raise AssertionError(f"no drive of 40 (base {base}) had more than 100 cm3 below its rim plane")
    assert res.surface_mode == "local" and any("below its level" in w for w in res.warnings)
    local = GapDetector(surface="local").detect(obs)
    assert [g.volume_cm3 for g in res.gaps] == [g.volume_cm3 for g in local.gaps]
    assert all(np.array_equal(a.point_indices, b.point_indices) for a, b in zip(res.gaps, local.gaps, strict=True))


def _two_pockets(wall_mm: float, rng: np.random.Generator) -> np.ndarray:
    """A 60 x 60 mm plate 0.4 m below the camera with two 14 x 14 mm pockets, 12 mm deep, that a
    wall ``wall_mm`` thick parts (camera frame, m; random points, 16 per mm2)."""
    ab = rng.uniform(0.0, 0.06, (57_600, 2))
    a, b = ab[:, 0] * 1e3, ab[:, 1] * 1e3
    pocket = (b >= 23) & (b < 37) & (((a >= 10) & (a < 24)) | ((a >= 24 + wall_mm) & (a < 38 + wall_mm)))
    return np.column_stack([ab - 0.03, np.where(pocket, 0.412, 0.400)])


@pytest.mark.parametrize("wall_mm", [3.5, 5.0])
def test_two_cavities_a_thin_wall_parts_stay_two(wall_mm):
    """Against the local surface the gap voxels are grouped as connected regions of the voxel grid
    (``local_clustering="grid"``): two cavities that a wall thinner than DBSCAN's 6 mm radius parts
    (the thesis' clustering, ``"same"``, merges them) stay two, as in the renderer's truth."""
    pts = _two_pockets(wall_mm, np.random.default_rng(int(np.random.SeedSequence().entropy % 2**32)))
    # sor_alpha 3: the cloud has no points on the pockets' walls, and the default outlier removal
    # drops the rim cells where the depth jumps by 12 mm, which the opening then grows over
    kw = {"surface": "local", "roi": [-0.03, 0.03, -0.03, 0.03, 0.3, 0.5], "sor_alpha": 3.0}
    two = GapDetector(**kw).detect(pts)
    one = GapDetector(**kw, local_clustering="same").detect(pts)
    assert len(two.gaps) == 2 and len(one.gaps) == 1, (two.gaps, one.gaps, two.skipped)
    for g in two.gaps:
        assert g.volume_cm3 == pytest.approx(14 * 14 * 12 * 1e-3, rel=0.15)
    assert one.gaps[0].volume_cm3 == pytest.approx(sum(g.volume_cm3 for g in two.gaps), rel=0.1)
    # a wall 1 mm thick is lost in the 5 mm median of the depth: one cavity either way (2.5 mm
    # walls part them on 6 of 10 draws of the points, 3 mm on 39 of 40, 3.5 and 5 mm on 60 of 60)
    assert len(GapDetector(**kw).detect(_two_pockets(1.0, np.random.default_rng(1))).gaps) == 1


def _plate_with(hole_mm: tuple[float, float, float, float], depth_m: float, rng: np.random.Generator) -> np.ndarray:
    """A 60 x 60 mm plate 0.4 m below the camera with one rectangular pocket (a0, a1, b0, b1 in mm)."""
    ab = rng.uniform(0.0, 0.06, (57_600, 2))
    a, b = ab[:, 0] * 1e3, ab[:, 1] * 1e3
    a0, a1, b0, b1 = hole_mm
    hole = (a >= a0) & (a < a1) & (b >= b0) & (b < b1)
    return np.column_stack([ab - 0.03, np.where(hole, 0.400 + depth_m, 0.400)])


def test_small_pockets_with_a_wide_opening_are_kept_and_narrow_slivers_are_not():
    """Against the local surface a gap under ``local_min_volume_cm3`` (2 cm3) is kept from
    ``local_small_volume_cm3`` (0.3) on when its opening is at least ``local_small_opening_cm2``
    (1 cm2): a pocket between two parts, not one of the slivers the closing disc leaves in the
    inside corners of an open floor (0.3-0.6 cm2 in the box-shaped emptied bays of the thesis-like
    clouds). Between two parts the pipeline keeps pockets from ``pocket_opening_cm2`` (0.3 cm2) on."""
    rng = np.random.default_rng(int(np.random.SeedSequence().entropy % 2**32))
    kw = {"surface": "local", "roi": [-0.03, 0.03, -0.03, 0.03, 0.3, 0.5], "sor_alpha": 3.0}
    pocket = _plate_with((20, 32, 25, 35), 0.008, rng)  # 12 x 10 mm, 8 mm deep: 0.96 cm3
    res = GapDetector(**kw).detect(pocket)
    assert len(res.gaps) == 1 and res.gaps[0].volume_cm3 == pytest.approx(0.96, rel=0.15), res.skipped
    assert not GapDetector(**kw, local_small_volume_cm3=2.0).detect(pocket).gaps  # before: under 2 cm3
    slot = _plate_with((20, 23, 22, 38), 0.016, rng)  # 3 x 16 mm, 16 mm deep: 0.77 cm3, 0.48 cm2 open
    res = GapDetector(**kw).detect(slot)
    assert not res.gaps and any("opening" in s.reason for s in res.skipped), res.skipped
    assert len(GapDetector(**kw, local_small_opening_cm2=0.0).detect(slot).gaps) == 1


def test_an_empty_bay_gives_fewer_gaps_from_its_wall_shadows():
    """An emptied bay is a floor wider than the closing disc: no cavity but the truth's few small
    pockets. Before session 25 the renderer drew no walls, and the cloud held floor points under the
    rim beside every wall the camera sees: the local surface found gaps there, openings scattered in
    many pieces (a 2.3 cm3 one: 253 cells in 100 pieces, the largest 52), which the rule
    ``local_min_opening_piece`` drops (9 such gaps -> 1 on 12 drives, seed 910000). With the walls
    drawn, the wall is in the cloud and such gaps are rare (none on 16 drives, base 10585), with or
    without the rule; the rule stays for real clouds (dropouts beside walls) and never adds a gap."""
    base = int(np.random.SeedSequence().entropy % 100_000)
    with_rule = without = 0
    for i in range(16):
        obs, truth = render_scene(np.random.default_rng([6_200_000, base, i]), "hdd", size=(1382, 986),
                                  stage="empty_bay")
        t_idx = np.concatenate([g.point_indices for g in truth.gaps]) if truth.gaps else np.zeros(0, int)
        res = GapDetector().detect(obs)
        old = GapDetector(local_min_opening_piece=0.0).detect(obs)
        with_rule += sum(1 for g in res.gaps if np.isin(g.point_indices, t_idx).mean() < 0.5)  # in no cavity
        without += sum(1 for g in old.gaps if np.isin(g.point_indices, t_idx).mean() < 0.5)
    assert with_rule <= without, (base, with_rule, without)
    assert with_rule <= 6, (base, with_rule, without)  # 0-5 per 8 drives before the walls, 0 of 16 since


def test_a_drive_whose_rim_band_lies_on_its_platter_is_measured_against_the_local_surface():
    """A 2.5" drive (seed [1280000, 10], found in session 24) whose platter, 7 mm below the rim, fills
    the rim band: the plane is fitted to the platter, the floor pockets beside it lie 1.4 mm below that
    on average, and the plane finds nothing. The local surface then finds the larger pocket (1.31 cm3),
    with its volume."""
    # rendered as before session 25 (no walls drawn): with its walls this drive's plane finds the pockets
    r = render(np.random.default_rng([1_280_000, 10]), "hdd", size=(1382, 986), stage="lid_off", walls=False)
    obs, truth = r.observation, r.truth
    assert truth.metadata["form_factor"] == "2.5"
    det = GapDetector()
    plane = det._detect(obs, local=False)
    assert not plane.gaps and not plane.bimodal  # the plane alone: nothing
    res = det.detect(obs)
    assert res.surface_mode == "local" and any("plane surface found nothing" in w for w in res.warnings)
    big = max(truth.gaps, key=lambda g: g.volume_cm3)
    hit = [g for g in res.gaps if np.intersect1d(g.point_indices, big.point_indices).size >= 0.5 * len(g.point_indices)]
    assert hit and hit[0].volume_cm3 == pytest.approx(big.volume_cm3, rel=0.3)


def test_a_closed_lid_still_has_no_gaps():
    """When the plane finds nothing the local surface looks too; on a closed drive it finds nothing
    either, and the plane's answer (and reason) stands."""
    base = int(np.random.SeedSequence().entropy % 100_000) + 5_200_000
    for i in range(4):
        obs, _ = render_scene(np.random.default_rng([base, i]), size=(691, 493), stage="lid_on")
        res = GapDetector().detect(obs)
        assert not res.gaps, (base, i, [g.volume_cm3 for g in res.gaps])
        # the plane's answer stands, unless the drive fills the view (the local surface then looks
        # anyway, docs/gaps.md "Close-ups get the local surface"; [5207217, 0] is one)
        assert res.surface_mode == "plane" or res.no_table, (base, i)
