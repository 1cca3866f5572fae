import html as htmllib

import numpy as np
import pytest

from reclaim.scene import SceneReport
from reclaim.viz.html import report_html
from reclaim.viz.outputs import write_report_outputs
from tests.relations.test_predicates import drive_scene


def _report():
    from reclaim.relations import derive

    scene = derive(drive_scene(5)[0])
    return SceneReport(scene=scene, timings={"screws": 0.12, "total": 0.5}, models={"screws": "abc123"},
                       warnings=("wires: <not> available",), version="test", created=0.0)


def test_html_report_lists_every_entity_and_escapes_text():
    rep = _report()
    page = report_html(rep, overlay=np.zeros((20, 30, 3), np.uint8), title="a <b> drive")
    assert page.startswith("<!doctype html>") and "a &lt;b&gt; drive" in page
    for e in list(rep.scene.components) + list(rep.scene.screws) + list(rep.scene.gaps):
        assert f"<td>{htmllib.escape(e.id)}</td>" in page
    for p in rep.scene.predicates:
        assert htmllib.escape(p.name) in page
    assert "wires: &lt;not&gt; available" in page and "data:image/png;base64," in page
    assert "<script" not in page


def test_outputs_are_written_and_read_back(tmp_path):
    from reclaim.io.images import read_image

    rep = _report()
    rgb = np.full((600, 800, 3), 90, np.uint8)
    names = write_report_outputs(tmp_path, rep, rgb=rgb, rerun=False)
    assert names == ["scene.json", "report.txt", "overlay.png", "report.html"]
    assert SceneReport.from_json((tmp_path / "scene.json").read_text()).scene.screws.id.tolist() == \
        rep.scene.screws.id.tolist()
    assert read_image(tmp_path / "overlay.png").shape[0] == 600
    assert (tmp_path / "report.txt").read_text().startswith("Scene")


def test_rerun_recording_when_the_sdk_is_installed(tmp_path):
    pytest.importorskip("rerun")
    from reclaim.viz.rerun import write_rrd

    assert write_rrd(tmp_path / "scene.rrd", _report(), rgb=np.zeros((60, 80, 3), np.uint8))
    data = (tmp_path / "scene.rrd").read_bytes()
    assert len(data) > 100 and data[:4] == b"RRF2"
