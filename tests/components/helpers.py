"""Builders shared by the component tests: tiny data sets and an untrained model file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reclaim.components.taxonomy import HDD_CLASSES

#: seeds the shipped model never saw (training [7001, i], held-out [9901, i])
FRESH_SEED = 31337


def write_set(out: Path, n: int, *, seed: int, size: tuple[int, int] = (320, 228),
              formats: frozenset[str] = frozenset({"images", "coco", "via"})) -> Path:
    """Render ``n`` drives into ``out`` (images + COCO + VIA); returns ``out``."""
    from reclaim.synth.render import render_scene
    from reclaim.synth.writer import SampleWriter

    with SampleWriter(out, formats=set(formats)) as w:
        for i in range(n):
            obs, truth = render_scene(np.random.default_rng([seed, i]), size=size, cloud=False)
            w.write(obs, truth)
    return out


def untrained_model_file(path: Path, *, classes: tuple[str, ...] = HDD_CLASSES, seed: int = 0) -> Path:
    """An untrained (random, no ImageNet) component model written like a shipped one."""
    import torch

    from reclaim.components.model import build_model, model_config
    from reclaim.components.training import TrainSettings, make_card
    from reclaim.nn.weights import save_weights

    torch.manual_seed(seed)
    model = build_model(len(classes), pretrained_backbone=False)
    card = make_card(classes, TrainSettings(), config=model_config(), metrics={}, data={"untrained": True},
                     internal_size=256)
    return save_weights(model.state_dict(), path, card)
