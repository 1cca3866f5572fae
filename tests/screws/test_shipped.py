"""The shipped screw model on scenes rendered fresh (seeds never trained on), and the CLI."""

import json

import cv2
import numpy as np
import pytest

from reclaim.cli import main
from reclaim.eval.screws import evaluate_synthetic
from reclaim.io.images import write_image
from reclaim.screws import ScrewDetector
from reclaim.screws.propose import circle_iou
from reclaim.synth import render_scene


def _fresh_seeds(n: int) -> list[int]:
    base = int(np.random.SeedSequence().entropy % 1_000_000) + 2_000_000  # outside every training range
    return list(range(base, base + n))


@pytest.fixture(scope="module")
def detector():
    return ScrewDetector()


def test_shipped_model_on_fresh_drives(detector):
    r = evaluate_synthetic(detector, _fresh_seeds(10))  # 6 drives: AP50 0.667 once, a few screws each
    if r["screws"] == 0:
        pytest.skip("no visible screws in these renders")
    # measured on three sets of 20 drives: candidate recall 0.96-1.0, AP50 0.97-0.99, drive 1.0,
    # type 0.93-0.98 (the fixed-scale type classifier at each head's scale from the rendered depth),
    # IoU 0.90-0.91; ten drives vary more
    assert r["candidate_recall"] >= 0.70
    assert r["ap50"] >= 0.70
    assert r["drive_accuracy"] >= 0.70
    assert r["type_accuracy"] >= 0.75  # sizes within a drive are the weak part (T8 taken for T9)
    assert r["mean_iou_detections"] > 0.80


@pytest.mark.slow
def test_shipped_models_meet_the_synthetic_targets_on_eighty_fresh_drives(detector):
    """The issue's targets, on drives rendered with a seed drawn at run time: detection AP50 >= 0.95,
    head types >= 0.97 on the detected screws, and the fused candidates above Hough's recall.
    Session 13, on fixed fresh sets of 40 drives: AP50 0.971 and 0.994, types 0.987 and 0.969; one
    random set of 40 gave AP50 0.947 (a few confident false detections move the AP of ~160 screws by
    points), so the test draws 80 drives (~320 screws)."""
    from reclaim.config import ScrewConfig

    seeds = _fresh_seeds(80)
    r = evaluate_synthetic(detector, seeds)
    assert r["screws"] > 160
    assert r["ap50"] >= 0.95
    assert r["type_accuracy"] >= 0.97
    hough = ScrewDetector(ScrewConfig(candidates="hough"), heatmap=detector.heatmap)
    assert r["candidate_recall"] > evaluate_synthetic(hough, seeds)["candidate_recall"]


@pytest.mark.slow
def test_shipped_models_meet_the_synthetic_targets_at_the_thesis_camera_resolution(detector):
    """The same targets on 80 fresh drives rendered at 4608 x 3288, the thesis' camera (~0.04 mm per
    px; the candidate classifier sees them shrunk by 3, the head types are read at full resolution).
    Session 18, validation sets 962000-79 and 963000-79: AP50 0.962 and 0.936 before the classify
    view and the second look, 0.99 after; types 0.97-0.98 (~5 min)."""
    r = evaluate_synthetic(detector, _fresh_seeds(80), size=(4608, 3288))
    assert r["screws"] > 160
    assert r["ap50"] >= 0.95
    assert r["type_accuracy"] >= 0.97


def test_cli_json_fields(tmp_path, capsys, detector):
    """`reclaim screws IMAGE --json` on two fresh screw boards (one board varies too much: 16 of 18
    found once): the fields, and the true screws found with the right kind of bit."""
    from reclaim.screws.types import head_type

    names = {"torx6", "torx7", "torx8", "torx9", "allen2.5", "allen2.75", "allen4", "slotted4", "slotted6.5",
             "slotted10", "phillips1", "phillips2"}
    n_true = found = drive = bit = 0
    for seed in _fresh_seeds(2):
        obs, truth = render_scene(np.random.default_rng(seed), "board", cloud=False)
        img = tmp_path / f"board_{seed}.png"
        write_image(img, obs.rgb)
        mpp = truth.metadata["mm_per_px_table"]
        assert main(["screws", str(img), "--json", "--mm-per-px", str(mpp)]) == 0
        got = json.loads(capsys.readouterr().out)
        assert isinstance(got, list) and got
        for s in got:
            assert set(s) >= {"center", "radius", "score", "type", "type_score", "bit"}
            assert s["type"] in names and 0 <= s["score"] <= 1 and len(s["center"]) == 2
        true = [t for t in truth.screws if t.label == "screw"]
        n_true += len(true)
        for t in true:
            d = [np.hypot(s["center"][0] - t.center_xy[0], s["center"][1] - t.center_xy[1]) for s in got]
            j = int(np.argmin(d))
            if d[j] < 0.5 * t.radius_px:
                found += 1
                drive += head_type(got[j]["head_type"]).drive == head_type(t.head_type).drive
                bit += got[j]["bit"] == t.bit
    assert found >= 0.9 * n_true
    assert drive >= 0.75 * found
    assert bit >= 0.3 * found  # type accuracy on boards is ~0.6


def test_collect_writes_crops_and_index(tmp_path, capsys):
    # a drive with its screws in: a random stage can be an empty bay whose 2-3 px holes, defocused at
    # this size, give no candidate at all (seed 2600007, 1 of 200 fresh drives)
    obs, _ = render_scene(np.random.default_rng(_fresh_seeds(1)[0]), size=(691, 493), cloud=False, stage="lid_off")
    img = tmp_path / "drive.png"
    write_image(img, obs.rgb)
    out = tmp_path / "crops"
    assert main(["collect", str(img), "--out", str(out)]) == 0
    rows = (out / "index.csv").read_text().splitlines()
    crops = list((out / "unlabelled").glob("*.png"))
    assert len(rows) == len(crops) + 1 and crops
    assert rows[0].startswith("file,image,x,y,radius")
    assert main(["collect", str(tmp_path / "nothing.png"), "--out", str(out)]) == 2


def test_evaluate_cli_takes_the_configuration(tmp_path, capsys):
    """``reclaim evaluate screws --set screws.candidates=hough`` scores Hough alone on the same drives; an
    unknown key is refused, naming it, before anything is written."""
    seed = str(_fresh_seeds(1)[0])
    runs = {}
    for src in ("hough", "fused"):
        out = tmp_path / src
        assert main(["evaluate", "screws", "--synthetic", "3", "--seed", seed, "--out", str(out), "--json",
                     "--set", f"screws.candidates={src}"]) == 0
        runs[src] = json.loads(capsys.readouterr().out)["synthetic"]
        assert (out / "metrics.json").is_file() and (out / "pr.png").is_file()
    assert runs["hough"]["images"] == runs["fused"]["images"] == 3
    assert runs["hough"]["screws"] == runs["fused"]["screws"]  # the same truth: only the candidates differ
    assert runs["fused"]["candidate_recall"] >= runs["hough"]["candidate_recall"]  # Hough's circles come first
    bad = tmp_path / "bad"
    assert main(["evaluate", "screws", "--synthetic", "1", "--seed", seed, "--out", str(bad),
                 "--set", "screws.no_such_key=1"]) == 2
    assert "no_such_key" in capsys.readouterr().err and not bad.exists()


def test_type_views_keep_the_screws_and_give_probabilities(detector):
    from reclaim.config import ScrewConfig

    obs, truth = render_scene(np.random.default_rng(_fresh_seeds(1)[0]), "board", cloud=False)
    mpp = float(truth.metadata["mm_per_px_table"])

    def run(**kw):
        return ScrewDetector(ScrewConfig(**kw), heatmap=detector.heatmap).detect(obs.rgb, mm_per_px=mpp)

    one, four = run(type_views=1), run(type_views=4, type_views_below=1.0)
    # the views change the head types only: the same screws in the same places
    assert len(one) == len(four) > 0
    assert np.allclose([s.center_xy for s in one], [s.center_xy for s in four])
    assert all(s.head_type is not None and 0.0 < s.type_score <= 1.0 for s in four if s.label == "screw")
    # only the heads read with less confidence than type_views_below get the views
    gated = run(type_views=8, type_views_below=0.9)
    none = run(type_views=8, type_views_below=0.0)
    assert [(s.head_type, s.type_score) for s in none] == [(s.head_type, s.type_score) for s in one]
    for a, g in zip(one, gated, strict=True):
        if a.type_score is not None and a.type_score >= 0.9:
            assert (g.head_type, g.type_score) == (a.head_type, a.type_score)


def test_pipeline_reads_head_types_at_each_heads_scale_from_the_cloud():
    """With the thesis rig the screw block gets the stereo cloud: each accepted head's radius in mm
    is measured at its own distance, not on the table plane (heads on a closed drive stand ~3 cm up,
    so the table-plane scale would make them ~4 % larger)."""
    from reclaim.config import (
        BookkeepingConfig,
        ComponentConfig,
        EstimatorConfig,
        GapConfig,
        RelationsConfig,
        WireConfig,
    )
    from reclaim.pipeline import StateEstimator

    cfg = EstimatorConfig(components=ComponentConfig(enabled=False), wires=WireConfig(enabled=False),
                          gaps=GapConfig(enabled=False), relations=RelationsConfig(enabled=False),
                          bookkeeping=BookkeepingConfig(enabled=False), concurrent=False)
    est = StateEstimator(cfg)
    rng = np.random.default_rng(_fresh_seeds(1)[0])
    for _ in range(10):
        looks, truth = render_scene(rng, "hdd", stage="lid_on", sensor="thesis", n_points=60_000)
        table = truth.metadata["mm_per_px_table"]
        heads = np.array([s.radius_mm / s.radius_px for s in truth.screws if s.label == "screw"]) / table
        if len(heads) < 3 or np.median(heads) > 0.985:  # a low (2.5-inch) drive: heads near the table
            continue
        rep = est.analyze(looks)
        screws = [s for s in rep.scene.screws if s.label == "screw" and s.radius_mm]
        if len(screws) >= 3:
            break
    else:
        pytest.skip("no tall closed drive with 3 screws found in 10 renders")
    ratio = np.array([s.radius_mm / s.radius_px for s in screws]) / table
    assert np.median(ratio) == pytest.approx(np.median(heads), abs=0.005)  # not 1.0: the table's scale
    assert (ratio > 0.9).all() and (ratio <= 1.0 + 1e-6).all()


def test_a_screw_of_the_previous_look_is_kept_from_the_lower_track_threshold(detector):
    """Hysteresis: a candidate below the detector threshold stays a screw at a tracked place only."""
    from reclaim.config import ScrewConfig

    obs, truth = render_scene(np.random.default_rng(_fresh_seeds(1)[0]), size=(1382, 986), cloud=False)
    mpp = float(truth.metadata["mm_per_px_table"])
    every = detector.detect(obs.rgb, mm_per_px=mpp, keep_all=True)
    screws = [s for s in every if s.label == "screw"]

    def apart(c):  # not a second circle on an accepted screw (which the screws' NMS would drop)
        return all(np.hypot(c.center_xy[0] - s.center_xy[0], c.center_xy[1] - s.center_xy[1]) > c.radius_px + s.radius_px
                   for s in screws)

    weak = [s for s in every if s.label == "artefact" and apart(s)]
    assert weak, "a drive has circular artefacts"
    a = weak[0]  # the strongest rejected candidate away from the screws
    cfg = ScrewConfig(track_threshold=max(0.0, a.score - 1e-6))
    det = ScrewDetector(cfg, heatmap=detector.heatmap)
    plain = det.detect(obs.rgb, mm_per_px=mpp)
    here = np.array([[*a.center_xy, a.radius_px]])
    far = here + np.array([[200.0, 150.0, 0.0]])
    kept = det.detect(obs.rgb, mm_per_px=mpp, track=here)
    elsewhere = det.detect(obs.rgb, mm_per_px=mpp, track=far)

    def near(ents):  # a promoted candidate is refined once more: its centre moves (up to ~0.45 r seen)
        tol = max(3.0, a.radius_px)  # the other screws are further than r + their radius (apart)
        return [s for s in ents if np.hypot(s.center_xy[0] - a.center_xy[0], s.center_xy[1] - a.center_xy[1]) < tol]

    assert not near(plain) and not near(elsewhere)
    (got,) = near(kept)
    assert got.label == "screw" and got.score < detector.ensemble.threshold and got.head_type is not None
    assert len(kept) == len(plain) + 1 and len(elsewhere) == len(plain)
    # the strongest artefact stays out when the track threshold is above its score
    strict = ScrewDetector(ScrewConfig(track_threshold=min(1.0, a.score + 1e-3)), heatmap=detector.heatmap)
    assert not near(strict.detect(obs.rgb, mm_per_px=mpp, track=here))


def test_fused_candidates_are_hough_then_heatmap_whatever_the_threads(detector):
    """The fused source runs Hough on a worker thread beside the heatmap: its candidates are those of
    the two sources run one after the other, also when several threads detect at once."""
    from concurrent.futures import ThreadPoolExecutor

    from reclaim.config import ScrewConfig
    from reclaim.screws.propose import find_candidates, merge_candidates, resolve_roi

    obs, truth = render_scene(np.random.default_rng(_fresh_seeds(1)[0]), size=(691, 493), stage="lid_off",
                              cloud=False)
    mpp = truth.metadata["mm_per_px_table"]
    roi = resolve_roi(obs.rgb, detector.cfg)
    hough = find_candidates(obs.rgb, detector.cfg, mm_per_px=mpp, roi_xyxy=roi)
    heat_only = ScrewDetector(ScrewConfig(candidates="heatmap"), ensemble=detector.ensemble, heatmap=detector.heatmap,
                              typer=detector.typer)
    want = merge_candidates(hough, heat_only.candidates(obs.rgb, mm_per_px=mpp, roi_xyxy=roi))
    assert len(hough) and len(want) >= len(hough)
    with ThreadPoolExecutor(3) as pool:
        got = list(pool.map(lambda _: detector.candidates(obs.rgb, mm_per_px=mpp), range(3)))
    for g in got:
        np.testing.assert_allclose(g.center_xy, want.center_xy)
        np.testing.assert_allclose(g.radius, want.radius)
        assert list(g.source) == list(want.source)


def test_a_finer_photo_is_resampled_for_the_candidate_classifier(detector):
    """The candidate classifier was trained on crops of renders at 0.09-0.18 mm per px; a photo of a
    finer scale (the thesis' 4608 x 3288 camera: ~0.04) is resampled to the card's scale for its
    crops. The same drive enlarged three times over gives the same screws, at three times the
    coordinates, and the same scores."""
    from reclaim.synth.render import render

    for seed in _fresh_seeds(10):  # a drive with screws to find (a lid_off draw may show none)
        r = render(np.random.default_rng(seed), "hdd", stage="lid_off", cloud=False)
        if sum(t.label == "screw" for t in r.truth.screws) >= 3:
            break
    rgb, mpp = r.observation.rgb, float(r.truth.metadata["mm_per_px_table"])
    cm = detector.classify_mm_per_px
    assert cm and 0.09 <= cm <= 0.18
    view, f = detector.classify_view(rgb, mpp)
    assert view is rgb and f == 1.0  # the scales it was trained at: the photo itself
    assert detector.classify_view(rgb, None)[0] is rgb  # no scale: nothing to resample to
    big = cv2.resize(rgb, None, fx=3, fy=3, interpolation=cv2.INTER_CUBIC)
    view, f = detector.classify_view(big, mpp / 3)
    k = round(cm / (mpp / 3))  # 2-6 for the renders' 0.09-0.18 mm per px
    assert k >= 2 and f == 1 / k and view.shape[:2] == (big.shape[0] // k, big.shape[1] // k)
    small = detector.detect(rgb, mm_per_px=mpp)
    large = detector.detect(big, mm_per_px=mpp / 3)
    truth = [t for t in r.truth.screws if t.label == "screw"]
    assert len(small) >= 0.8 * len(truth) > 0
    thr = detector.ensemble.threshold
    for s in small:
        d = [np.hypot(g.center_xy[0] - (3 * s.center_xy[0] + 1), g.center_xy[1] - (3 * s.center_xy[1] + 1)) for g in large]
        j = int(np.argmin(d)) if d else -1
        if s.score < thr + 0.1 and (j < 0 or d[j] >= 0.3 * 3 * s.radius_px):
            continue  # a screw at the threshold may fall under it: scores agree within 0.1, not exactly
        assert d[j] < 0.3 * 3 * s.radius_px, "a screw of the photo is missing from the enlarged one"
        assert abs(large[j].score - s.score) < 0.1
        # the same head, by the AP's criterion (box IoU >= 0.5): the refined circles of the two
        # resamplings differ by up to ~20 % in radius on about 1 drive in 150 (a head read T6 in one
        # and T7 in the other, session 24's scan of 600 drives)
        big_r = np.array([3 * s.radius_px])
        assert circle_iou(np.array([large[j].center_xy]), np.array([large[j].radius_px]),
                          np.array([[3 * s.center_xy[0] + 1, 3 * s.center_xy[1] + 1]]), big_r)[0, 0] >= 0.5
