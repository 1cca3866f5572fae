import json
import subprocess
import sys

import numpy as np
import pytest

from reclaim.cli import main
from tests.helpers import random_report


def run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_help_lists_verbs(capsys):
    code, out, _ = run(["--help"], capsys)
    assert code == 0
    for verb in ("info", "schema", "config", "demo", "version"):
        assert verb in out


def test_schema_is_json(capsys):
    code, out, _ = run(["schema"], capsys)
    assert code == 0
    assert json.loads(out)["properties"]["schema"]["const"] == "reclaim.scene/1"


def test_config_prints_yaml_with_overrides(capsys):
    code, out, _ = run(["config", "gaps.sor_k=33"], capsys)
    assert code == 0 and "sor_k: 33" in out
    code, _, err = run(["config", "gaps.sork=33"], capsys)
    assert code == 2 and "did you mean 'sor_k'" in err and "Traceback" not in err
    code, out, _ = run(["config", "--describe"], capsys)
    assert "gaps.dbscan_eps_m = 0.006" in out


def test_info_on_a_report(tmp_path, capsys):
    p = tmp_path / "r.json"
    rep = random_report(np.random.default_rng(0))
    p.write_text(rep.to_json())
    code, out, _ = run(["info", str(p), "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    assert d["kind"] == "report" and d["screws"] == len(rep.scene.screws)


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("missing.ply", None, "missing.ply: file not found"),
        ("x.weird", b"abc", "unknown file type .weird"),
        ("e.json", b"", "empty file"),
        ("b.json", b"{oops", "not valid JSON"),
        ("r.json", b'{"schema": "reclaim.scene/1", "screws": 3}', "screws: expected a list"),
    ],
)
def test_info_bad_input_one_line_exit_2(tmp_path, capsys, name, content, match):
    p = tmp_path / name
    if content is not None:
        p.write_bytes(content)
    code, _, err = run(["info", str(p)], capsys)
    assert code == 2
    assert match in err
    assert err.count("\n") == 1 and err.startswith("error: ")


def test_demo_runs(tmp_path, capsys):
    code, out, _ = run(["demo", "--out", str(tmp_path)], capsys)
    assert code == 0
    summary = json.loads((tmp_path / "demo.json").read_text())
    assert summary["steps"]["scene model"]["status"] == "ok"
    assert all(s["status"] in ("ok", "skipped") for s in summary["steps"].values())
    # the rendered drive: real screws counted apart from the screw-like artefacts beside them
    truth = json.loads((tmp_path / "synth_truth.json").read_text())
    syn = summary["steps"]["synthetic scene"]
    assert syn["screws"] == sum(1 for s in truth["screws"] if s["label"] == "screw") >= 1
    assert syn["screws"] + syn["artefacts"] == len(truth["screws"])
    # the rendered drive analysed with the shipped models
    a = summary["steps"]["analyze"]
    assert a["status"] == "ok" and a["components"] >= 3 and a["screws"] >= 1
    for f in ("scene.json", "overlay.png", "report.html", "report.txt"):
        assert (tmp_path / f).is_file()


def test_console_script_does_not_import_torch():
    code = ("import sys, reclaim.cli; reclaim.cli.main(['--help']); "
            "assert 'torch' not in sys.modules and 'sklearn' not in sys.modules, sorted(sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
