"""Training: card and settings (fast); a tiny run, resume and fine-tuning (slow)."""

from __future__ import annotations

import json

import pytest

from reclaim.components.training import TrainSettings, make_card
from reclaim.errors import InputError
from reclaim.nn.weights import REQUIRED_CARD_KEYS

from .helpers import write_set


def test_card_has_the_required_keys():
    card = make_card(["platter", "bay"], TrainSettings(epochs=2), config={"fpn_channels": 96}, metrics={"AP": 0.5},
                     data={"images": 3}, internal_size=512)
    assert set(REQUIRED_CARD_KEYS) <= set(card)
    assert card["classes"] == ["platter", "bay"] and card["training"]["epochs"] == 2
    assert card["architecture"]["name"] == "maskrcnn_lite0_fpn"
    json.dumps(card)
    with pytest.raises(InputError, match="unknown"):
        TrainSettings(epoch=3)


@pytest.mark.slow
def test_tiny_training_resume_and_finetune(tmp_path):
    pytest.importorskip("torch")
    from reclaim.components import ComponentSegmenter
    from reclaim.components.training import train_components

    data = write_set(tmp_path / "set", 4, seed=5)
    ann = data / "annotations" / "coco.json"
    out = tmp_path / "m.safetensors"
    r = train_components(ann, data, out, epochs=1, batch_size=2, size=160, warmup_steps=1, progress=False,
                         val_annotations=ann, val_limit=2)
    assert out.is_file() and out.with_suffix(".json").is_file()
    assert len(r["history"]) == 1 and "val_segm_AP" in r["history"][0]
    assert (tmp_path / "m.run" / "last.ckpt").is_file()
    # resume: one more epoch on top of the checkpoint
    r2 = train_components(ann, data, out, epochs=2, batch_size=2, size=160, warmup_steps=1, progress=False)
    assert r2["resumed_from"] == "epoch 1 step 0" and len(r2["history"]) == 2
    # fine-tuning with a new class keeps the old ones first
    ft = tmp_path / "ft.safetensors"
    r3 = train_components(ann, data, ft, init=out, classes=None, epochs=1, batch_size=2, size=160, progress=False)
    assert r3["classes"][: len(r["classes"])] == r["classes"]
    seg = ComponentSegmenter(weights=ft)
    assert seg.classes == tuple(r3["classes"])
