"""The sample writer and the ``reclaim synth`` command: outputs read back through reclaim's readers."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from reclaim.commands.synth import parse_size, register
from reclaim.errors import InputError
from reclaim.io import read_calibration, read_cloud, read_coco, read_depth, read_image, read_via
from reclaim.scene import Rig, Scene
from reclaim.synth.render import render_scene
from reclaim.synth.writer import CROP_CLASSES, SampleWriter, instance_map

SIZE = (360, 260)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    samples = []
    with SampleWriter(out) as w:
        for i, stage in enumerate(["lid_off", "pcb_up"]):
            obs, truth = render_scene(np.random.default_rng(100 + i), size=SIZE, stage=stage)
            name = w.write(obs, truth)
            samples.append((name, obs, truth))
    return out, samples


def test_every_output_reads_back(written):
    out, samples = written
    index = json.loads((out / "index.json").read_text())
    assert index["samples"] == [n for n, _, _ in samples]
    for name, obs, truth in samples:
        rgb = read_image(out / "images" / f"{name}.jpg")
        assert rgb.shape == obs.rgb.shape
        assert np.abs(rgb.astype(int) - obs.rgb.astype(int)).mean() < 3  # JPEG q95
        d = read_depth(out / "depth" / f"{name}.png")
        assert np.abs(d - obs.depth).max() <= 0.5e-3 + 1e-6  # millimetre steps
        assert np.array_equal(d > 0, obs.depth > 0)
        assert np.array_equal(np.load(out / "depth" / f"{name}.npy"), obs.depth)
        m = read_image(out / "masks" / f"{name}.png", keep_16bit=True)
        m = m[..., 0] if m.ndim == 3 else m
        assert np.array_equal(m, instance_map(truth))
        cloud = read_cloud(out / "clouds" / f"{name}.ply")
        assert np.allclose(cloud.cloud, obs.cloud)
        assert np.array_equal(cloud.cloud_fields["rgb"], obs.cloud_fields["rgb"])
        rig = read_calibration(out / "calibration" / f"{name}.yaml")
        assert isinstance(rig, Rig)
        assert np.allclose(rig.cameras["monocular"].K, obs.rig.cameras["monocular"].K)
        back = Scene.from_json((out / "truth" / f"{name}.json").read_text())
        assert back.components == truth.components and back.screws == truth.screws
        assert back.gaps == truth.gaps


def test_coco_and_via_hold_every_instance(written):
    out, samples = written
    coco = read_coco(out / "annotations" / "coco.json")
    assert len(coco) == len(samples)
    for name, _, truth in samples:
        sc = coco.scenes[f"images/{name}.jpg"]
        assert sorted(c.id for c in sc.components) == sorted(c.id for c in truth.components)
        for c in truth.components:
            assert np.array_equal(sc.components[c.id].mask, c.mask)
        assert sorted((s.id, s.head_type) for s in sc.screws) == sorted((s.id, s.head_type) for s in truth.screws)
    via = read_via(out / "annotations" / "via.json", image_sizes={f"images/{n}.jpg": (SIZE[1], SIZE[0])
                                                                   for n, _, _ in samples})
    assert len(via) == len(samples)
    for name, _, truth in samples:
        sc = via[f"images/{name}.jpg"]
        assert len(sc.screws) == len(truth.screws)


def test_crops_are_filed_by_class(written):
    out, samples = written
    n = 0
    for cls in CROP_CLASSES:
        for f in (out / "crops" / cls).iterdir():
            img = read_image(f)
            assert img.shape[0] == img.shape[1] >= 2
            n += 1
    assert n == sum(len(t.screws) for _, _, t in samples)
    first = samples[0][2].screws[0]
    cls = first.head_type or "artefact"
    assert (out / "crops" / cls / f"{samples[0][0]}_{first.id}.png").exists()


def test_writer_refuses_a_used_folder_and_bad_formats(written, tmp_path):
    out, _ = written
    with pytest.raises(InputError, match="index.json"):
        SampleWriter(out)
    with pytest.raises(InputError, match="formats"):
        SampleWriter(tmp_path / "x", formats={"images", "gif"})


def test_cli_synth(tmp_path):
    app = typer.Typer()
    register(app)

    @app.command("noop")
    def _noop() -> None:  # a second command so typer keeps the "synth" name
        pass

    out = tmp_path / "set"
    res = CliRunner().invoke(app, ["synth", "--count", "2", "--seed", "5", "--size", "240x170",
                                   "--stage", "lid_on", "--out", str(out), "--no-progress",
                                   "--formats", "images,truth,coco"])
    assert res.exit_code == 0, res.output
    assert "wrote 2 scenes" in res.output
    t = Scene.from_json((out / "truth" / "hdd_000001.json").read_text())
    assert t.metadata["stage"] == "lid_on" and t.metadata["seed"] == [5, 1]
    # sample i is the same whatever run it came from
    out2 = tmp_path / "again"
    res = CliRunner().invoke(app, ["synth", "--count", "1", "--start", "1", "--seed", "5", "--size", "240x170",
                                   "--stage", "lid_on", "--out", str(out2), "--no-progress", "--formats", "images"])
    assert res.exit_code == 0, res.output
    assert (out / "images" / "hdd_000001.jpg").read_bytes() == (out2 / "images" / "hdd_000001.jpg").read_bytes()
    res = CliRunner().invoke(app, ["synth", "--count", "1", "--stage", "nope", "--out", str(tmp_path / "b")])
    assert res.exit_code != 0


def test_parse_size():
    assert parse_size("1382x986") == (1382, 986)
    with pytest.raises(InputError, match="WIDTHxHEIGHT"):
        parse_size("big")
