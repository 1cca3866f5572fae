import numpy as np
import pytest

torch = pytest.importorskip("torch")


def test_lite0_imagenet_weights_classify_chelsea_and_coffee():
    import cv2
    from skimage import data

    from reclaim.nn.backbones import efficientnet_lite0, to_tensor

    model = efficientnet_lite0().eval()
    with torch.no_grad():
        for img, cls in ((data.chelsea(), 285), (data.coffee(), 967)):
            x = to_tensor(cv2.resize(img, (224, 224), interpolation=cv2.INTER_AREA))
            assert int(model(x).argmax(1)) == cls


def test_features_only_backbone_gets_every_tensor():
    from reclaim.nn.backbones import lite0_features, lite0_state_dict

    f = lite0_features()
    sd = lite0_state_dict()
    own = f.state_dict()
    shared = [k for k in own if not k.endswith("num_batches_tracked")]
    assert all(torch.equal(own[k], sd[k]) for k in shared)
    outs = f(torch.zeros(1, 3, 128, 128))
    assert [o.shape[1] for o in outs] == [24, 40, 112, 320]
    assert [128 // o.shape[2] for o in outs] == [4, 8, 16, 32]


def test_normalize_convention():
    from reclaim.nn.backbones import normalize

    assert np.allclose(normalize(np.array([[[127, 255, 0]]], np.uint8)), [[[0.0, 1.0, -127 / 128]]])


@pytest.mark.parametrize("out_indices, dropped", [((1, 2, 3), 2), ((2, 3, 4), 0), ((1,), 5)])
def test_trimmed_backbone_gives_the_same_features(out_indices, dropped):
    """Blocks after the last output taken are dropped; the outputs do not change."""
    from reclaim.nn.backbones import lite0_features, trim_unused_blocks

    f = lite0_features(out_indices=out_indices).eval()
    x = torch.from_numpy(np.random.default_rng().normal(size=(1, 3, 96, 128)).astype(np.float32))
    with torch.no_grad():
        want = f(x)
        assert trim_unused_blocks(f) == dropped
        got = f(x)
    assert len(f.blocks) == 7 - dropped and len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert torch.equal(g, w)
