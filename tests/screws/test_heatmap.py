import numpy as np
import pytest

from reclaim.screws.heatmap import STRIDE, heatmap_targets


def test_targets_put_each_centre_in_its_cell_with_the_sub_cell_offset():
    centers = np.array([[10.0, 21.0], [40.3, 7.9]])
    radii = np.array([8.0, 12.0])
    heat, reg, mask = heatmap_targets((64, 64), centers, radii)
    assert heat.shape == (16, 16) and mask.sum() == 2
    for (cx, cy), r in zip(centers, radii, strict=True):
        u, v = (cx + 0.5) / STRIDE - 0.5, (cy + 0.5) / STRIDE - 0.5
        iu, iv = round(u), round(v)
        assert mask[iv, iu] and heat[iv, iu] == 1.0
        # decoding the targets gives the centre back in pixels
        x = (iu + reg[0, iv, iu] + 0.5) * STRIDE - 0.5
        y = (iv + reg[1, iv, iu] + 0.5) * STRIDE - 0.5
        assert (x, y) == pytest.approx((cx, cy), abs=1e-5)
        assert np.exp(reg[2, iv, iu]) == pytest.approx(r)
    assert 0 < heat[4, 4] < 1 and heat.min() >= 0


@pytest.mark.slow
def test_heatmap_training_smoke(tmp_path):
    pytest.importorskip("torch")
    from reclaim.screws.heatmap import HeatmapProposer
    from reclaim.screws.heatmap_train import render_heatmap_scenes, train_heatmap

    scenes = render_heatmap_scenes([5, 6], family="board")
    train_heatmap(scenes, out=tmp_path, epochs=1, steps_per_epoch=2, batch=2, size=128, progress=False)
    hp = HeatmapProposer.load(tmp_path / "model.safetensors", threshold=0.0)
    c = hp.propose(np.zeros((300, 400, 3), np.uint8))
    assert c.center_xy.shape[1] == 2 and (c.radius > 0).all()
