import json

import numpy as np

from reclaim.cli import main
from reclaim.io.clouds import write_pcd
from reclaim.io.images import write_image
from reclaim.synth.clouds import make_drive_cloud


def test_analyze_cloud_and_image(tmp_path, capsys):
    sample = make_drive_cloud(4242, width=320, height=240)
    cloud = tmp_path / "c.pcd"
    write_pcd(cloud, sample.points)
    img = tmp_path / "i.png"
    write_image(img, np.full((120, 160, 3), 128, np.uint8))
    out = tmp_path / "out"
    code = main(["analyze", str(img), "--cloud", str(cloud), "--out", str(out), "--session", "cell1"])
    assert code == 0
    rep = json.loads((out / "scene.json").read_text())
    assert rep["schema"] == "reclaim.scene/1"
    assert len(rep["gaps"]) == len(sample.gaps) and all(g["volume_cm3"] > 0 for g in rep["gaps"])
    assert any(a["name"] == "lever" for a in rep["affordances"])
    assert (out / "overlay.png").is_file() and (out / "report.txt").is_file()
    # the second look of the session: nothing changed
    code = main(["analyze", str(img), "--cloud", str(cloud), "--out", str(out), "--session", "cell1"])
    assert code == 0
    rep = json.loads((out / "scene.json").read_text())
    assert [c["change"] for c in rep["changes"]] == ["unchanged"]


def test_analyze_bad_input(tmp_path, capsys):
    assert main(["analyze", "--out", str(tmp_path)]) == 2
    assert "neither" in capsys.readouterr().err
    bad = tmp_path / "c.ply"
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 5\nend_header\n1 2\n")
    assert main(["analyze", "--cloud", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "c.ply" in capsys.readouterr().err
