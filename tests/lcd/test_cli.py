import json

import pytest
import typer
from typer.testing import CliRunner

from reclaim.commands.lcd import register
from reclaim.errors import InputError


@pytest.fixture
def app():
    a = typer.Typer()
    register(a)
    return a


def _sim(app, out, *extra):
    res = CliRunner().invoke(app, ["lcd", "simulate", "--width", "820", "--height", "500", "--out", str(out),
                                   "--seed", "3", *extra])
    assert res.exit_code == 0, res.output
    return out


def test_simulate_then_path_json_and_gcode(app, tmp_path):
    d = _sim(app, tmp_path / "sim")
    truth = json.loads((d / "truth.json").read_text())
    assert truth["width_mm"] == 820.0 and sorted(truth["edges"]) == ["bottom-left", "top-right"]
    gc = tmp_path / "cut.nc"
    res = CliRunner().invoke(app, ["lcd", str(d / "sensor1_top-right.csv"), str(d / "sensor2_top-right.csv"),
                                   "--json", "--gcode", str(gc)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["ok"] and out["corner"] == "top-right"
    assert abs(out["geometry"]["width_mm"] - 820) < 2 and abs(out["geometry"]["height_mm"] - 500) < 2
    text = gc.read_text()
    assert "PROPOSAL" in text and "G21" in text and "G90" in text and "M3" in text and "M5" in text
    # the explicit form of the same command
    res2 = CliRunner().invoke(app, ["lcd", "path", str(d / "sensor1_top-right.csv"),
                                    str(d / "sensor2_top-right.csv"), "--json"])
    assert res2.exit_code == 0 and json.loads(res2.stdout)["geometry"] == out["geometry"]


def test_refusal_exits_1_with_the_reason_and_writes_no_gcode(app, tmp_path):
    d = _sim(app, tmp_path / "sim", "--offset", "12")
    gc = tmp_path / "cut.nc"
    res = CliRunner().invoke(app, ["lcd", str(d / "sensor1_bottom-left.csv"), str(d / "sensor2_bottom-left.csv"),
                                   "--gcode", str(gc)])
    assert res.exit_code == 1
    assert "not against the fixation edge" in res.stderr
    assert not gc.exists()


def test_four_files_and_damaged_corners(app, tmp_path):
    d = _sim(app, tmp_path / "sim", "--damaged", "top-right")
    files = [str(d / f"sensor{s}_{c}.csv") for c in ("top-right", "bottom-left") for s in (1, 2)]
    res = CliRunner().invoke(app, ["lcd", *files, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["corner"] == "bottom-left" and out["damaged_corners"] == ["top-right"]
    res = CliRunner().invoke(app, ["lcd", *files[:2]])
    assert res.exit_code == 1 and "scan from the bottom-left corner" in res.stderr
    res = CliRunner().invoke(app, ["lcd", *files, "--damaged", "bottom-left"])
    assert res.exit_code == 1 and "manual mode" in res.stderr


def test_plot_option_writes_a_png(app, tmp_path):
    d = _sim(app, tmp_path / "sim")
    png = tmp_path / "scan.png"
    res = CliRunner().invoke(app, ["lcd", str(d / "sensor1_top-right.csv"), str(d / "sensor2_top-right.csv"),
                                   "--plot", str(png), "--set", "safety_margin_mm=4"])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_input_raises_input_error(app, tmp_path):
    d = _sim(app, tmp_path / "sim")
    res = CliRunner().invoke(app, ["lcd", str(d / "sensor2_top-right.csv"), str(d / "sensor1_top-right.csv")])
    assert isinstance(res.exception, InputError) and "expected a scan of sensor 1" in str(res.exception)
    res = CliRunner().invoke(app, ["lcd", str(d / "sensor1_top-right.csv")])
    assert isinstance(res.exception, InputError) and "expected 2 or 4 scan files" in str(res.exception)
    res = CliRunner().invoke(app, ["lcd", str(d / "sensor1_top-right.csv"), str(d / "sensor2_top-right.csv"),
                                   "--corner", "middle"])
    assert isinstance(res.exception, InputError) and "top-right, bottom-left" in str(res.exception)
