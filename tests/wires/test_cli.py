"""`reclaim wires ...`: segment JSON output, datagen, render, errors, and the train/evaluate hooks."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from reclaim._codec import rle_to_mask
from reclaim.cli import main
from reclaim.io.images import read_image, write_image
from reclaim.synth.wires import render_wire_scene
from tests.wires.test_segmenter import needs_weights


def run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_module_imports_no_torch():
    code = ("import sys, reclaim.commands.wires, reclaim.wires; "
            "print(any(m in sys.modules for m in ('torch', 'albumentations', 'segmentation_models_pytorch')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_missing_image_is_one_line_error(tmp_path, capsys):
    code, _, err = run(["wires", str(tmp_path / "nope.png")], capsys)
    assert code == 2 and "nope.png" in err and "no such image" in err and "Traceback" not in err


def test_train_and_evaluate_hooks_registered(capsys):
    code, out, _ = run(["train", "wires", "--help"], capsys)
    assert code == 0 and "--epochs" in out
    code, _, err = run(["evaluate", "wires"], capsys)
    assert code == 2 and "--synthetic" in err


def test_render_and_datagen_commands(tmp_path, capsys):
    code, out, _ = run(["wires", "render", "--count", "2", "--out", str(tmp_path / "r"), "--size", "128x96",
                        "--seed", "5"], capsys)
    assert code == 0, out
    assert sorted(p.name for p in (tmp_path / "r" / "masks").iterdir()) == ["r0000000.png", "r0000001.png"]
    code, out, _ = run(["wires", "datagen", str(tmp_path / "r"), "--count", "3", "--out", str(tmp_path / "g"),
                        "--size", "96x64", "--long-side", "128", "--seed", "2"], capsys)
    assert code == 0 and "wrote 3 samples" in out
    img = read_image(tmp_path / "g" / "images" / "g0000002.png")
    assert img.shape == (64, 96, 3)
    code, _, err = run(["wires", "datagen", str(tmp_path / "r"), "--count", "3", "--out", str(tmp_path / "g"),
                        "--size", "96by64"], capsys)
    assert code == 2 and "WIDTHxHEIGHT" in err


@needs_weights
def test_segment_json_and_mask_out(tmp_path, capsys):
    rgb, wire, _, _ = render_wire_scene(np.random.default_rng([4711, 1]), size=(480, 342), base="background",
                                        n_wires=2)
    path = tmp_path / "scene.png"
    write_image(path, rgb)
    code, out, err = run(["wires", str(path), "--json", "--mask-out", str(tmp_path / "m.png"), "--threads", "1"],
                         capsys)
    assert code == 0, err
    segs = json.loads(out)
    assert isinstance(segs, list) and segs
    for s in segs:
        assert {"polylines", "length_px", "width_px", "endpoints", "cut_points", "mask"} <= set(s)
        m = rle_to_mask(s["mask"])
        assert m.shape == wire.shape and m.sum() > 0
        assert s["length_px"] > 0 and all(len(p) >= 2 for p in s["polylines"])
    mask = read_image(tmp_path / "m.png")
    assert mask.shape[:2] == wire.shape
    union = np.zeros(wire.shape, bool)
    for s in segs:
        union |= rle_to_mask(s["mask"])
    assert (union & wire).sum() / max(1, (union | wire).sum()) > 0.3
