import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from reclaim.errors import ModelError  # noqa: E402
from reclaim.nn.train import fit  # noqa: E402
from reclaim.nn.weights import load_weights, save_weights  # noqa: E402


def _problem(seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(256, 4, generator=g)
    y = (X @ torch.tensor([1.0, -2.0, 0.5, 3.0]) > 0).long()
    return X, y


def _batches(X, y):
    def gen(epoch):
        order = np.random.default_rng(epoch).permutation(len(X))
        for i in range(0, len(X), 32):
            j = order[i:i + 32]
            yield X[j], y[j]
    return gen


def _step(m, b):
    x, y = b
    logits = m(x)
    return torch.nn.functional.cross_entropy(logits, y), {"acc": float((logits.argmax(1) == y).float().mean())}


def test_fit_learns_checkpoints_and_resumes_to_the_same_weights(tmp_path):
    X, y = _problem()
    torch.manual_seed(0)
    a = torch.nn.Linear(4, 2)
    init = {k: v.clone() for k, v in a.state_dict().items()}
    res = fit(a, epochs=4, batches=_batches(X, y), step=_step,
              make_optimizer=lambda ph: torch.optim.SGD(a.parameters(), lr=0.5), out=tmp_path / "a", progress=False)
    assert res["history"][-1]["acc"] > 0.9 and res["history"][-1]["acc"] > res["history"][0]["acc"] - 1e-9
    # the same run in two halves (stopped after 2 epochs, resumed) ends with the same weights
    b = torch.nn.Linear(4, 2)
    b.load_state_dict(init)
    fit(b, epochs=2, batches=_batches(X, y), step=_step,
        make_optimizer=lambda ph: torch.optim.SGD(b.parameters(), lr=0.5), out=tmp_path / "b", progress=False)
    c = torch.nn.Linear(4, 2)
    res2 = fit(c, epochs=4, batches=_batches(X, y), step=_step,
               make_optimizer=lambda ph: torch.optim.SGD(c.parameters(), lr=0.5), out=tmp_path / "b", progress=False)
    assert res2["resumed_from"] == "epoch 2 step 0"
    for k, v in a.state_dict().items():
        assert torch.allclose(v, c.state_dict()[k], atol=1e-6)
    lines = (tmp_path / "b" / "train.jsonl").read_text().splitlines()
    assert sum('"steps"' in ln for ln in lines) == 4


def test_fit_rebuilds_the_optimizer_at_a_phase_change(tmp_path):
    X, y = _problem(1)
    m = torch.nn.Linear(4, 2)
    phases = []

    def make(ph):
        phases.append(ph)
        return torch.optim.SGD(m.parameters(), lr=0.1 if ph == 0 else 0.01)

    fit(m, epochs=3, batches=_batches(X, y), step=_step, make_optimizer=make, phase_of=lambda e: int(e >= 1),
        out=tmp_path, progress=False)
    assert phases == [0, 1]


def test_weights_round_trip_fp16_and_card(tmp_path):
    m = torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.BatchNorm1d(5))
    card = {"name": "t", "task": "test", "architecture": "mlp", "input": {}, "classes": ["a"], "training": {},
            "metrics": {}, "license": "Apache-2.0"}
    p = save_weights(m.state_dict(), tmp_path / "t.safetensors", card)
    state, got = load_weights(p)
    assert got["name"] == "t" and len(got["sha256_12"]) == 12
    assert state["0.weight"].dtype == torch.float32
    assert torch.allclose(state["0.weight"], m.state_dict()["0.weight"], atol=2e-3)
    assert state["1.num_batches_tracked"].dtype == torch.int64
    assert json.loads((tmp_path / "t.json").read_text())["file"] == "t.safetensors"
    with pytest.raises(ModelError, match="lacks"):
        save_weights(m.state_dict(), tmp_path / "u.safetensors", {"name": "u"})
    (tmp_path / "bad.safetensors").write_bytes(b"not a file")
    with pytest.raises(ModelError, match="bad.safetensors"):
        load_weights(tmp_path / "bad.safetensors")
    with pytest.raises(ModelError, match="not found"):
        load_weights(tmp_path / "missing.safetensors")


def test_every_shipped_card_names_its_own_weights():
    """Each model card in src/reclaim/weights/ names its file and that file's hash (a card copied from
    an earlier model must not describe the new one)."""
    from reclaim.nn.weights import shipped, weights_hash

    folder = shipped("screws").parent
    cards = sorted(folder.glob("*.json"))
    assert len(cards) >= 5
    for card in cards:
        c = json.loads(card.read_text())
        w = folder / c["file"]
        assert w == card.with_suffix(".safetensors") and w.exists(), card.name
        assert c["sha256_12"] == weights_hash(w), card.name
