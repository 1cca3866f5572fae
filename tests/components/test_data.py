"""Data sets from COCO and VIA, and the training augmentations."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reclaim.components.data import decode_masks, epoch_batches, load_dataset, prepare
from reclaim.components.taxonomy import HDD_CLASSES
from reclaim.errors import InputError

from .helpers import write_set


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_set(tmp_path_factory.mktemp("set"), 3, seed=77)


def test_coco_and_via_read_the_same_instances(dataset):
    coco, classes = load_dataset(dataset / "annotations" / "coco.json", dataset, classes=HDD_CLASSES)
    via, _ = load_dataset(dataset / "annotations" / "via.json", dataset, classes=HDD_CLASSES)
    assert classes == HDD_CLASSES and len(coco) == len(via) == 3
    for a, b in zip(coco, via, strict=True):
        assert sorted(a.labels.tolist()) == sorted(b.labels.tolist())
        assert len(a) > 0 and a.size_hw == (228, 320) and a.image.is_file()
        # screws and artefacts (also in the COCO file) are not component instances
        assert set(a.labels.tolist()) <= set(range(len(HDD_CLASSES)))
        # VIA stores outer polygons (holes filled): each VIA mask covers its COCO mask
        ma, mb = decode_masks(a.rles, a.size_hw).astype(bool), decode_masks(b.rles, b.size_hw).astype(bool)
        for lab in set(a.labels.tolist()):
            ka = int(np.flatnonzero(a.labels == lab)[0])
            kb = max(np.flatnonzero(b.labels == lab), key=lambda k: int((mb[k] & ma[ka]).sum()))
            assert (ma[ka] & mb[kb]).sum() >= 0.9 * ma[ka].sum()


def test_classes_default_to_those_present(dataset):
    _, classes = load_dataset(dataset / "annotations" / "coco.json", dataset)
    assert set(classes) <= set(HDD_CLASSES) and "bay" in classes
    assert list(classes) == [c for c in HDD_CLASSES if c in classes]


def test_missing_image_and_bad_file(dataset, tmp_path):
    doc = json.loads((dataset / "annotations" / "coco.json").read_text())
    doc["images"][1]["file_name"] = "images/nowhere.jpg"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"bad\.json: image 'images/nowhere\.jpg'"):
        load_dataset(bad, dataset)
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(InputError, match="junk.json: not a readable JSON"):
        load_dataset(tmp_path / "junk.json", dataset)
    with pytest.raises(InputError, match="no instance of a component class"):
        load_dataset(dataset / "annotations" / "coco.json", dataset, classes=("fan",))


def test_prepare_resizes_flips_and_is_deterministic(dataset):
    samples, _ = load_dataset(dataset / "annotations" / "coco.json", dataset, classes=HDD_CLASSES)
    s = samples[0]
    img, masks, labels = prepare(s, np.random.default_rng(0), size=160, train=False)
    assert img.shape == (114, 160, 3) and masks.shape == (len(labels), 114, 160)
    a = prepare(s, np.random.default_rng(5), size=160, train=True)
    b = prepare(s, np.random.default_rng(5), size=160, train=True)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    sizes = {max(prepare(s, np.random.default_rng(k), size=160, train=True)[0].shape[:2]) for k in range(8)}
    assert len(sizes) > 2 and min(sizes) >= 128 and max(sizes) <= 200  # scale jitter 0.8 .. 1.15
    # a flip moves the masks with the image: the mask-weighted mean colour is unchanged
    img2, masks2, _ = prepare(s, np.random.default_rng(1), size=160, train=True, color=False, scale_range=(1, 1))
    k = int(np.argmax(masks.reshape(len(masks), -1).sum(1)))
    m1, m2 = masks[k].astype(bool), masks2[k].astype(bool)
    np.testing.assert_allclose(img[m1].mean(0), img2[m2].mean(0), atol=2.0)


def test_epoch_batches_targets(dataset):
    pytest.importorskip("torch")
    samples, _ = load_dataset(dataset / "annotations" / "coco.json", dataset, classes=HDD_CLASSES)
    batches = list(epoch_batches(samples, 0, seed=1, batch_size=2, size=128))
    assert len(batches) == 1
    epoch, i, imgs, tgts = batches[0]
    assert (epoch, i, len(imgs)) == (0, 0, 2)
    for im, t in zip(imgs, tgts, strict=True):
        assert im.shape[0] == 3 and float(im.max()) <= 1.0
        assert t["masks"].shape[1:] == im.shape[1:]
        b = t["boxes"]
        assert (b[:, 2] > b[:, 0]).all() and (b[:, 3] > b[:, 1]).all()
        assert int(t["labels"].min()) >= 1
