"""The datagen: determinism, shapes, aligned masks, folder layout, COCO input."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.wires.datagen import MODES, augment_sample, datagen, load_sources, write_datagen
from reclaim.wires.dataset import list_samples, read_sample, write_sample


def _source(seed: int, h: int = 90, w: int = 130):
    """An image whose wire pixels are pure red and whose background is green noise."""
    rng = np.random.default_rng(seed)
    m = np.zeros((h, w), np.uint8)
    for _ in range(3):
        p = rng.integers(0, [w, h], size=(2, 2))
        cv2.line(m, tuple(int(v) for v in p[0]), tuple(int(v) for v in p[1]), 1, 5)
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 1] = rng.integers(60, 200, (h, w))
    rgb[m > 0] = (255, 0, 0)
    return rgb, m > 0, None


SOURCES = [_source(i) for i in range(4)]


def test_deterministic_and_resumable():
    a = list(datagen(SOURCES, count=6, seed=7, size=(96, 64)))
    b = list(datagen(SOURCES, count=6, seed=7, size=(96, 64)))
    for x, y in zip(a, b, strict=True):
        assert x[0].tobytes() == y[0].tobytes() and np.array_equal(x[1], y[1]) and x[3] == y[3]
    tail = list(datagen(SOURCES, count=2, seed=7, size=(96, 64), start=4))
    assert tail[0][0].tobytes() == a[4][0].tobytes()
    other = list(datagen(SOURCES, count=6, seed=8, size=(96, 64)))
    assert any(x[0].tobytes() != y[0].tobytes() for x, y in zip(a, other, strict=True))


@pytest.mark.parametrize("mode", MODES)
def test_modes_keep_masks_aligned(mode):
    for i in range(3):
        rgb, m, d, got = augment_sample(np.random.default_rng([1, i]), SOURCES, size=(120, 80), mode=mode)
        assert got == mode
        assert rgb.shape == (80, 120, 3) and m.shape == d.shape == (80, 120) and m.dtype == bool
        if m.sum() < 20:
            continue
        red = (rgb[..., 0] > 150) & (rgb[..., 1] < 100)
        # the mask follows the red wire pixels (resampling blurs the edges a little)
        assert (red & m).sum() / max(1, red.sum()) > 0.7
        assert (red & m).sum() / m.sum() > 0.5


def test_mode_mix_and_bad_input():
    modes = {augment_sample(np.random.default_rng([2, i]), SOURCES, size=(64, 64))[3] for i in range(20)}
    assert modes == set(MODES)
    with pytest.raises(InputError, match="at least one"):
        augment_sample(np.random.default_rng(0), [], size=(64, 64))
    with pytest.raises(InputError, match="mode"):
        augment_sample(np.random.default_rng(0), SOURCES, size=(64, 64), mode="jumble")


def test_folder_round_trip_and_write_datagen(tmp_path):
    ann = tmp_path / "ann"
    for i, (rgb, m, _) in enumerate(SOURCES):
        write_sample(ann, f"a{i}", rgb, m)
    samples = list_samples(ann)
    assert [s.name for s in samples] == ["a0", "a1", "a2", "a3"]
    rgb, m, d = read_sample(samples[0])
    assert np.array_equal(m, SOURCES[0][1]) and d is None
    out = tmp_path / "gen"
    n = write_datagen(ann, out, count=5, seed=3, size=(96, 64), long_side=130, progress=False)
    assert n == 5
    again = write_datagen(ann, out, count=5, seed=3, size=(96, 64), long_side=130, progress=False)
    assert again == 0  # resumes: nothing left to do
    gen = list_samples(out)
    assert len(gen) == 5
    src, _ = load_sources(ann, long_side=130)
    ref = next(datagen(src, count=1, seed=3, size=(96, 64)))
    rgb0, m0, _ = read_sample(gen[0])
    assert np.array_equal(rgb0, ref[0]) and np.array_equal(m0, ref[1])


def test_coco_annotations(tmp_path):
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    rgb = np.full((40, 60, 3), 80, np.uint8)
    cv2.imwrite(str(imgs / "x.png"), rgb)
    coco = {"images": [{"id": 1, "file_name": "x.png", "width": 60, "height": 40}],
            "categories": [{"id": 3, "name": "wire"}, {"id": 4, "name": "screw"}],
            "annotations": [{"id": 1, "image_id": 1, "category_id": 3,
                             "segmentation": [[10, 10, 50, 10, 50, 14, 10, 14]]},
                            {"id": 2, "image_id": 1, "category_id": 4,
                             "segmentation": [[0, 30, 5, 30, 5, 35, 0, 35]]}]}
    (tmp_path / "ann.json").write_text(json.dumps(coco))
    src, names = load_sources(tmp_path / "ann.json", images=imgs, long_side=60)
    assert names == ["x"]
    m = src[0][1]
    assert m[12, 30] and not m[32, 2] and 150 < m.sum() < 200
    with pytest.raises(InputError, match="--images"):
        load_sources(tmp_path / "ann.json")


def test_layout_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="no folder"):
        list_samples(tmp_path / "missing")
    (tmp_path / "images").mkdir()
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InputError, match="a.png has no mask"):
        list_samples(tmp_path)
    (tmp_path / "masks").mkdir()
    cv2.imwrite(str(tmp_path / "masks" / "a.png"), np.zeros((9, 8), np.uint8))
    with pytest.raises(InputError, match="differs"):
        read_sample(list_samples(tmp_path)[0])
