"""``reclaim components IMAGE --json`` and friends, through the CLI entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reclaim.cli import main

from .helpers import FRESH_SEED


@pytest.fixture(scope="module")
def drive_png(tmp_path_factory):
    from reclaim.io.images import write_image
    from reclaim.synth.render import render_scene

    obs, truth = render_scene(np.random.default_rng([FRESH_SEED, 100]), size=(1382, 986), cloud=False,
                              stage="lid_off")
    p = tmp_path_factory.mktemp("img") / "drive.png"
    write_image(p, obs.rgb)
    return p, truth


def test_cli_json_output(drive_png, capsys, tmp_path):
    from reclaim._codec import rle_to_mask
    from reclaim.components.taxonomy import HDD_CLASSES

    path, truth = drive_png
    ov = tmp_path / "overlay.png"
    assert main(["components", str(path), "--json", "--overlay", str(ov)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert isinstance(out, list) and len(out) >= 3
    for d in out:
        assert {"label", "score", "bbox", "mask", "center"} <= set(d)
        assert d["label"] in HDD_CLASSES and 0.0 <= d["score"] <= 1.0
        m = rle_to_mask(d["mask"])
        assert m.shape == (986, 1382) and m.sum() == d["area_px"]
        x0, y0, x1, y1 = d["bbox"]
        assert 0 <= x0 < x1 <= 1382 and 0 <= y0 < y1 <= 986
        assert x0 <= d["center"][0] <= x1 and y0 <= d["center"][1] <= y1
    labels = {d["label"] for d in out}
    assert "platter" in labels and "bay" in labels  # lid_off drives show both
    assert ov.is_file() and ov.stat().st_size > 10_000


def test_cli_errors_and_classes(tmp_path, capsys):
    assert main(["components", str(tmp_path / "missing.png"), "--json"]) == 2
    assert "missing.png: no such image file" in capsys.readouterr().err
    (tmp_path / "x.png").write_bytes(b"not an image")
    assert main(["components", str(tmp_path / "x.png")]) == 2
    assert "x.png" in capsys.readouterr().err
    assert main(["components", "classes", "--family", "gpu", "--json"]) == 0
    names = [c["name"] for c in json.loads(capsys.readouterr().out)]
    assert "fan" in names and "heat_pipe" in names
    assert main(["evaluate", "components"]) == 2
    assert "--synthetic N" in capsys.readouterr().err


def test_cli_starts_without_torch():
    import subprocess
    import sys

    code = "import sys, reclaim.commands.components; print('torch' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"
