"""Tiles merged without seams."""

from __future__ import annotations

import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.wires.tiling import blend_weights, predict_tiled, tile_starts


@pytest.mark.parametrize("n,tile,overlap", [(100, 100, 10), (101, 100, 10), (640, 256, 32), (1000, 384, 64),
                                            (50, 128, 16)])
def test_tile_starts_cover_with_overlap(n, tile, overlap):
    s = tile_starts(n, tile, overlap)
    assert s[0] == 0
    if n > tile:
        assert s[-1] + tile == n
        assert all(b - a <= tile - overlap for a, b in zip(s, s[1:], strict=False))
    else:
        assert s == [0]


def test_tile_starts_rejects_bad_overlap():
    with pytest.raises(InputError, match="overlap"):
        tile_starts(100, 32, 32)


@pytest.mark.parametrize("shape,tile,overlap,multiple", [((300, 500), 128, 32, 1), ((457, 640), 256, 64, 32),
                                                         ((200, 900), 192, 48, 32), ((100, 90), 128, 16, 32)])
def test_constant_and_linear_fields_exact(shape, tile, overlap, multiple):
    H, W = shape
    yy, xx = np.mgrid[:H, :W].astype(np.float32)
    field = np.stack([0.7 * np.ones_like(xx), 0.001 * xx + 0.002 * yy, xx * 0 + 0.2], axis=2)
    const = predict_tiled(lambda t: t[..., 0], field, tile=tile, overlap=overlap, multiple=multiple)
    np.testing.assert_allclose(const, 0.7, rtol=0, atol=1e-6)
    lin = predict_tiled(lambda t: t[..., 1], field, tile=tile, overlap=overlap, multiple=multiple)
    np.testing.assert_allclose(lin, field[..., 1], rtol=0, atol=1e-5)


def test_tiles_see_padded_multiples_and_blend_smoothly():
    seen = []

    def pred(t):
        seen.append(t.shape[:2])
        # each tile adds a tile-specific offset: blending must give a continuous field (no step)
        return np.full(t.shape[:2], float(len(seen)), np.float32)

    out = predict_tiled(pred, np.zeros((300, 700, 3), np.float32), tile=256, overlap=64, multiple=32)
    assert all(h % 32 == 0 and w % 32 == 0 for h, w in seen)
    assert np.abs(np.diff(out, axis=1)).max() < 0.2  # ramps, not seams
    assert np.abs(np.diff(out, axis=0)).max() < 0.2


def test_blend_weights_positive_and_ramped():
    w = blend_weights(64, 64, 16)
    assert w.min() > 0 and w.max() == pytest.approx(1.0)
    assert w[0, 32] < 0.05 and w[32, 32] == pytest.approx(1.0)
    wb = blend_weights(64, 64, 16, top=True, left=True)
    assert wb[0, 0] == pytest.approx(1.0)
