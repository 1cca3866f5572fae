from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from reclaim.commands.gaps import register
from reclaim.errors import InputError

from .helpers import half_cloud


@pytest.fixture(scope="module")
def app():
    a = typer.Typer()
    register(a)
    return a


@pytest.fixture(scope="module")
def cloud_file(tmp_path_factory):
    sc = half_cloud(7302)
    path = tmp_path_factory.mktemp("c") / "drive.npy"
    np.save(path, sc.points)
    return sc, path


def test_json_output_has_center_volume_points_hull(app, cloud_file):
    sc, path = cloud_file
    r = CliRunner().invoke(app, ["gaps", str(path), "--json"])
    assert r.exit_code == 0, r.output
    gaps = json.loads(r.output)
    assert len(gaps) == len(sc.gaps)
    for g in gaps:
        assert len(g["center"]) == 3 and g["volume_cm3"] > 0.1 and g["n_points"] > 10
        assert len(g["hull"]["vertices"]) >= 4 and len(g["hull"]["faces"]) >= 4
    # `gaps detect CLOUD` is the same command
    r2 = CliRunner().invoke(app, ["gaps", "detect", str(path), "--json", "--clustering", "hdbscan"])
    assert r2.exit_code == 0 and len(json.loads(r2.output)) == len(sc.gaps)


def test_a_clustering_named_on_the_command_line_is_used_against_either_surface():
    from reclaim.commands.gaps import _config

    assert _config(None, None).local_clustering == "grid"
    cfg = _config(None, None, clustering="hdbscan")
    assert cfg.clustering == "hdbscan" and cfg.local_clustering == "same"


def test_table_output_and_options(app, cloud_file):
    sc, path = cloud_file
    r = CliRunner().invoke(app, ["gaps", str(path), "--threshold", "yen"])
    assert r.exit_code == 0, r.output
    assert "gap_0" in r.output and "threshold yen" in r.output
    r = CliRunner().invoke(app, ["gaps", str(path), "--json", "--diagnostics", "--roi", "5,6,5,6,5,6"])
    d = json.loads(r.output)
    assert d["gaps"] == [] and any("empty" in w for w in d["warnings"])


def test_bad_input_raises_input_error(app, cloud_file, tmp_path):
    _, path = cloud_file
    for args, match in ([["gaps", str(path), "--roi", "1,2,3"], "6 numbers"],
                        [["gaps", str(path), "--threshold", "median"], "threshold"],
                        [["gaps", str(tmp_path / "nope.pcd")], "no such file"],
                        [["gaps", "evaluate"], "expected annotated clouds"]):
        r = CliRunner().invoke(app, args)
        assert isinstance(r.exception, InputError), (args, r.output)
        assert match in str(r.exception)


def test_evaluate_synthetic(app):
    r = CliRunner().invoke(app, ["gaps", "evaluate", "--synthetic", "1", "--seed", "7305",
                                 "--resolution", "half", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["n_clouds"] == 1 and d["detection_rate"] == 1.0 and d["precision"] == 1.0
    r = CliRunner().invoke(app, ["gaps", "--help"])
    assert "evaluate" in r.output and "detect" in r.output
