import json

import numpy as np
import pytest

from reclaim.errors import ModelError
from reclaim.screws.classify import Ensemble, Prediction, TypeEnsemble, sweep_threshold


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


class _FakeTyper:
    """A fixed-scale head-type classifier that reads type ``k`` with probability ``p`` (rest on ``k + 1``)."""

    def __init__(self, k, p, window_mm=6.4, size=96, version="t"):
        self.k, self.p, self.window_mm, self.input_size, self.version, self.path = k, p, window_mm, size, version, version
        self.cropped = 0

    def crops(self, rgb, xy, r, mm_per_px=None):
        self.cropped += 1
        return np.zeros((len(xy), self.input_size, self.input_size, 3), np.uint8)

    def predict(self, crops, radius_mm=None):
        probs = np.zeros((len(crops), 13))
        probs[:, 1 + self.k], probs[:, 2 + self.k] = self.p, 1 - self.p
        return Prediction(probs, np.ones((len(crops), 3)))


def test_type_ensemble_reads_the_weighted_mean_from_one_crop_per_head():
    a, b = _FakeTyper(0, 0.6, version="a"), _FakeTyper(1, 0.9, version="b")  # a: T6 0.6 / T7 0.4; b: T7 0.9 / T8 0.1
    e = TypeEnsemble([a, b])
    crops = e.crops(np.zeros((50, 50, 3), np.uint8), np.zeros((3, 2)), np.ones(3), 0.1)
    assert crops.shape == (3, 96, 96, 3) and a.cropped == 1 and b.cropped == 0
    p = e.predict(crops)
    assert p.type_probs[0, :3] == pytest.approx([0.3, 0.65, 0.05])  # neither member alone reads it this way
    assert p.type_probs.argmax(axis=1).tolist() == [1, 1, 1]
    assert TypeEnsemble([a, b], [3.0, 1.0]).predict(crops).type_probs[0, :3] == pytest.approx([0.45, 0.525, 0.025])
    assert e.version == "a+b" and e.window_mm == 6.4
    with pytest.raises(ModelError, match="must crop alike"):
        TypeEnsemble([a, _FakeTyper(0, 0.5, window_mm=8.0)])
    with pytest.raises(ModelError, match="2 classifiers but 3 weights"):
        TypeEnsemble([a, b], [1, 1, 1])
    with pytest.raises(ModelError, match="no classifiers"):
        TypeEnsemble([])


def test_threshold_sweep_picks_the_best_f1():
    rng = np.random.default_rng(0)
    y = rng.random(400) < 0.4
    s = np.where(y, rng.uniform(0.55, 1.0, 400), rng.uniform(0.0, 0.6, 400))
    t, m = sweep_threshold(s, y)
    assert 0.55 <= t <= 0.61 and m["f1"] > 0.95
    # the thesis' range on its sum of weights 2.0 is 0.25..0.75 on the mean
    t2, _ = sweep_threshold(s, y, lo=0.25, hi=0.75)
    assert 0.25 <= t2 <= 0.75


def test_fixed_scale_type_classifier_trains_from_earlier_weights_and_is_used_with_a_scale(tmp_path):
    """`train_classifier(init=, window_mm=)` writes a fixed-scale card; the detector uses such a model
    for the head type only when the image scale is known."""
    pytest.importorskip("torch")
    from reclaim.config import ScrewConfig
    from reclaim.nn.weights import shipped
    from reclaim.screws import ScrewDetector
    from reclaim.screws.classify import ScrewClassifier
    from reclaim.screws.dataset import render_type_dataset
    from reclaim.screws.train import train_classifier
    from reclaim.synth import render_scene

    seed = int(np.random.SeedSequence().entropy % 10_000) + 70_000
    data = render_type_dataset([seed], family="board", size=32, window_mm=6.4, image_size=(691, 493))
    m = train_classifier(data, data, out=tmp_path / "t", size=32, epochs=1, frozen_epochs=0, batch=8,
                         scale_dropout=0.0, init=shipped("screws"), window_mm=6.4, progress=False, threads=1)
    assert 0.0 <= m["type_accuracy"] <= 1.0
    typer = ScrewClassifier.load(tmp_path / "t" / "model.safetensors")
    assert typer.window_mm == 6.4 and typer.input_size == 32
    assert "screws.safetensors" in typer.card["training"]["initialisation"]

    # a model whose type head always says PH1 shows where the detector takes its types from
    class _PH1:
        window_mm, input_size, version, path = 6.4, 32, "ph1", "ph1"

        def crops(self, rgb, xy, r, mm_per_px=None):
            assert mm_per_px is not None and np.all(np.asarray(mm_per_px) > 0), "the fixed-scale model needs a scale"
            return typer.crops(rgb, xy, r, mm_per_px)

        def predict(self, crops, radius_mm=None):
            p = np.zeros((len(crops), 13))
            p[:, 11] = 1.0  # PH1
            return Prediction(p, np.zeros((len(crops), 3)))

    obs, truth = render_scene(np.random.default_rng(seed), "board", size=(1382, 986), cloud=False)
    det = ScrewDetector(ScrewConfig(candidates="hough"), typer=_PH1())
    with_scale = det.detect(obs.rgb, mm_per_px=truth.metadata["mm_per_px_table"])
    assert len(with_scale) and set(with_scale.head_type) == {"PH1"}
    without = det.detect(obs.rgb)
    assert len(without) and len(set(without.head_type)) > 1
    with pytest.raises(ModelError, match="window_mm"):
        ScrewDetector(ScrewConfig(candidates="hough"), typer=ScrewClassifier.load(None))


def test_cli_trains_the_type_classifier_and_collects_fixed_scale_crops(tmp_path):
    pytest.importorskip("torch")
    from reclaim.cli import main
    from reclaim.io.images import read_image, write_image
    from reclaim.screws.classify import ScrewClassifier
    from reclaim.synth import render_scene

    out = tmp_path / "types"
    assert main(["train", "screws", "--types", "--boards", "2", "--size", "32", "--epochs", "1",
                 "--frozen-epochs", "0", "--batch", "8", "--seed", "7", "--threads", "1", "--out", str(out)]) == 0
    clf = ScrewClassifier.load(out / "model.safetensors")
    assert clf.window_mm == 6.4 and clf.card["name"] == "screw_types"

    obs, truth = render_scene(np.random.default_rng(3), "board", size=(691, 493), cloud=False)
    write_image(tmp_path / "b.png", obs.rgb)
    mpp = truth.metadata["mm_per_px_table"]
    assert main(["collect", str(tmp_path / "b.png"), "--out", str(tmp_path / "c"), "--size", "32",
                 "--mm-per-px", str(mpp), "--window-mm", "6.4"]) == 0
    crops = sorted((tmp_path / "c" / "unlabelled").glob("*.png"))
    assert crops and read_image(crops[0]).shape[:2] == (32, 32)
    # a fixed window needs the scale
    assert main(["collect", str(tmp_path / "b.png"), "--out", str(tmp_path / "d"), "--window-mm", "6.4"]) != 0


def test_screws_of_unknown_type_count_for_the_detector_not_for_the_types():
    """UNTYPED crops (a boxed photo, a ``screw/`` folder) are screws for the detector's figures and
    are left out of the type accuracy and the confusion matrix."""
    from reclaim.screws.dataset import UNTYPED, CropSet
    from reclaim.screws.train import evaluate_crops

    n = 6
    data = CropSet(np.zeros((n, 48, 48, 3), np.uint8), np.array([0, 0, 3, 3, UNTYPED, UNTYPED]),
                   np.full(n, np.nan, np.float32), np.full((n, 3), np.nan, np.float32), np.arange(n).astype(object))

    class _Says:  # artefact on the first two, T8 (index 3) on the rest, except the last: artefact
        def predict(self, crops, radius_mm=None):
            p = np.zeros((n, 13))
            p[[0, 1, 5], 0] = 1.0
            p[[2, 3, 4], 3] = 1.0
            return Prediction(p, np.zeros((n, 3)))

    r = evaluate_crops(_Says(), data, threshold=0.5)
    assert r["type_accuracy"] == 1.0  # on the two typed screws only
    assert r["detector_recall"] == pytest.approx(3 / 4) and r["detector_precision"] == 1.0
    assert r["accuracy"] == pytest.approx(5 / 6)
    assert np.array(r["confusion"]).sum() == 4


def test_training_takes_screws_of_unknown_type(tmp_path):
    """A crop set with UNTYPED screws trains (their loss is 'not an artefact' only) and the model
    learns to accept them."""
    pytest.importorskip("torch")
    from reclaim.nn.weights import shipped
    from reclaim.screws.classify import ScrewClassifier
    from reclaim.screws.dataset import UNTYPED, CropSet
    from reclaim.screws.train import train_classifier

    rng = np.random.default_rng()
    n = 128
    yy, xx = np.mgrid[:32, :32]
    disc = (np.hypot(xx - 15.5, yy - 15.5) < 9)[..., None]
    images = rng.integers(90, 110, (n, 32, 32, 3)).astype(np.uint8)
    labels = np.where(np.arange(n) % 2 == 0, UNTYPED, 0)
    images[labels == UNTYPED] = np.where(disc, 230, images[labels == UNTYPED])
    data = CropSet(images, labels, np.full(n, np.nan, np.float32), np.full((n, 3), np.nan, np.float32),
                   np.arange(n).astype(object))
    m = train_classifier(data, data, out=tmp_path / "u", size=32, epochs=3, frozen_epochs=0, batch=16,
                         scale_dropout=0.0, init=shipped("screws"), progress=False, threads=1, lr=1e-3)
    clf = ScrewClassifier.load(tmp_path / "u" / "model.safetensors")
    p = clf.predict(images).screw_score
    assert p[labels == UNTYPED].mean() > p[labels == 0].mean() + 0.3
    assert m["detector_f1"] > 0.8


def test_training_keeps_the_best_epoch_and_trains_the_blocks_asked_for(tmp_path):
    """`keep_best` saves the epoch with the highest validation metric, not the last; `frozen_blocks=0`
    trains the first blocks too, while the stem keeps its weights."""
    pytest.importorskip("torch")
    import torch

    from reclaim.nn.weights import load_weights, shipped
    from reclaim.screws.dataset import CropSet
    from reclaim.screws.train import train_classifier

    rng = np.random.default_rng()
    n = 96
    yy, xx = np.mgrid[:32, :32]
    disc = (np.hypot(xx - 15.5, yy - 15.5) < rng.uniform(6, 10))[..., None]
    labels = np.where(np.arange(n) % 2 == 0, 1, 0)
    images = rng.integers(80, 120, (n, 32, 32, 3)).astype(np.uint8)
    images[labels == 1] = np.where(disc, 220, images[labels == 1])
    data = CropSet(images, labels, np.full(n, np.nan, np.float32), np.full((n, 3), np.nan, np.float32),
                   np.arange(n).astype(object))
    m = train_classifier(data, data, out=tmp_path / "b", size=32, epochs=3, frozen_epochs=0, batch=16,
                         scale_dropout=0.0, init=shipped("screws"), progress=False, threads=1, lr=3e-3,
                         frozen_blocks=0, keep_best="accuracy")
    card = json.loads((tmp_path / "b" / "model.json").read_text())
    hist = [h["val_accuracy"] for h in card["training"]["history"]]
    assert len(hist) == 3 and m["accuracy"] == pytest.approx(max(hist))
    assert card["training"]["selected"].startswith(f"epoch {int(np.argmax(hist)) + 1} of 3")
    assert (tmp_path / "b" / "best.pt").is_file()
    before, _ = load_weights(shipped("screws"))
    after, _ = load_weights(tmp_path / "b" / "model.safetensors")
    stem = [k for k in after if k.startswith("backbone.conv_stem")]
    block0 = [k for k in after if k.startswith("backbone.blocks.0.") and k.endswith("weight")]
    assert stem and block0
    assert all(torch.equal(after[k].float(), before[k].float()) for k in stem)
    assert any(not torch.equal(after[k].float(), before[k].float()) for k in block0)
    from reclaim.errors import InputError

    with pytest.raises(InputError, match="keep_best 'nope'"):
        train_classifier(data, data, out=tmp_path / "c", size=32, epochs=1, frozen_epochs=0, batch=16,
                         scale_dropout=0.0, init=shipped("screws"), progress=False, threads=1, keep_best="nope")
    assert not (tmp_path / "c" / "last.ckpt").exists()  # it failed before training


def test_type_weights_may_name_several_files_read_together():
    """``screws.type_weights`` takes one file or several; several are a TypeEnsemble, and an
    ensemble of one model twice reads what the model reads."""
    pytest.importorskip("torch")
    from reclaim.config import ScrewConfig
    from reclaim.nn.weights import shipped
    from reclaim.screws import ScrewDetector
    from reclaim.screws.classify import ScrewClassifier
    from reclaim.screws.detector import load_typer

    try:
        path = str(shipped("screw_types"))
    except ModelError:
        pytest.skip("no shipped head-type classifier in this install")
    one = load_typer(path)
    assert isinstance(one, ScrewClassifier)
    det = ScrewDetector(ScrewConfig(candidates="hough", type_weights=[path, path], type_ensemble_weights=[2.0, 1.0]))
    assert isinstance(det.typer, TypeEnsemble) and det.typer.version == f"{one.version}+{one.version}"
    rng = np.random.default_rng(int(np.random.SeedSequence().entropy % 10_000))
    crops = rng.integers(0, 255, (4, one.input_size, one.input_size, 3), dtype=np.uint8)
    rmm = rng.uniform(1.5, 3.0, 4)
    np.testing.assert_allclose(det.typer.predict(crops, rmm).probs, one.predict(crops, rmm).probs, atol=1e-5)
    with pytest.raises(ModelError, match="empty list"):
        load_typer([])
    with pytest.raises(ModelError, match="2 classifiers but 1 weights"):
        load_typer([path, path], [1.0])
