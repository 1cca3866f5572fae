import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from reclaim.commands.calibrate import register
from reclaim.errors import CalibrationError, InputError
from reclaim.geometry import Projector
from reclaim.geometry.synthetic import thesis_rig
from reclaim.io.calibration import read_calibration, read_rig, write_opencv_yaml
from reclaim.scene import Camera, Rig

SAMPLES = [f"{i:02d}" for i in range(1, 15) if i != 10]


@pytest.fixture
def app():
    a = typer.Typer()
    register(a)
    return a


def test_mono_on_opencv_samples(app, shared_data, tmp_path):
    d = shared_data / "opencv-samples"
    out = tmp_path / "cam.yaml"
    r = CliRunner().invoke(app, ["calibrate", "mono", *[str(d / f"left{s}.jpg") for s in SAMPLES],
                                 "--board", "9x6", "--square", "0.025", "--fix-aspect", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "RMS reprojection error" in r.output and "left14.jpg" in r.output
    cam = read_calibration(out)
    assert isinstance(cam, Camera) and cam.name == "monocular"
    assert abs(cam.fx / 535.916 - 1) < 0.01
    ros = tmp_path / "cam_ros.yaml"
    extra = tmp_path / "more"
    extra.mkdir()
    import cv2

    cv2.imwrite(str(extra / "blank.png"), np.full((480, 640), 200, np.uint8))
    r = CliRunner().invoke(app, ["calibrate", "mono", *[str(d / f"left{s}.jpg") for s in SAMPLES[:6]],
                                 str(extra), "--fix-aspect", "--out", str(ros), "--format", "ros"])
    # the folder's blank image is listed as not found, not fatal
    assert r.exit_code == 0, r.output
    assert "blank.png" in r.output and "not found" in r.output
    assert read_calibration(ros).fx == pytest.approx(cam.fx, rel=0.02)


def test_stereo_on_opencv_samples(app, shared_data, tmp_path):
    d = shared_data / "opencv-samples"
    out = tmp_path / "rig.yaml"
    args = ["calibrate", "stereo", "--out", str(out), "--fix-aspect"]
    for s in SAMPLES:
        args += ["--left", str(d / f"left{s}.jpg"), "--right", str(d / f"right{s}.jpg")]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "baseline" in r.output
    rig = read_calibration(out)
    assert isinstance(rig, Rig) and set(rig.cameras) == {"stereo", "stereo_right"}
    assert 0.07 < np.linalg.norm(rig.transforms[0].matrix[:3, 3]) < 0.10
    import cv2

    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)  # OpenCV stereo-sample keys are there too
    assert fs.getNode("Q").mat().shape == (4, 4) and fs.getNode("M1").mat().shape == (3, 3)


def test_check_command(app, tmp_path):
    rig, joints = thesis_rig()
    rig_p = write_opencv_yaml(tmp_path / "rig.yaml", rig, joints=joints)
    back, back_joints = read_rig(rig_p)
    proj = Projector.from_rig(back, joints=back_joints)
    rng = np.random.default_rng(0)
    W = np.column_stack([rng.uniform(-0.05, 0.05, (5, 2)), np.zeros(5)])
    m = proj.to_pixels(W, "monocular", angle_deg=0.0)
    s = proj.to_pixels(W, "stereo", angle_deg=45.0, frame_angle_deg=0.0) + 0.5
    lines = ["id,x_m,y_m,z_m,mono_u,mono_v,stereo_u,stereo_v"]
    lines += [f"p{i},{w[0]},{w[1]},{w[2]},{a[0]},{a[1]},{b[0]},{b[1]}"
              for i, (w, a, b) in enumerate(zip(W, m, s, strict=True))]
    pts = tmp_path / "points.csv"
    pts.write_text("\n".join(lines) + "\n")
    js = tmp_path / "check.json"
    r = CliRunner().invoke(app, ["calibrate", "check", "--rig", str(rig_p), "--points", str(pts), "--json", str(js)])
    assert r.exit_code == 0, r.output
    assert "mono_to_world" in r.output and "stereo_to_mono" in r.output
    res = json.loads(js.read_text())
    assert res["summary"]["mono_to_world"]["max_mm"] < 1e-6
    # half a pixel of stereo error at ~0.35 m and f = 1000 px is ~0.25 mm
    assert 0.1 < res["summary"]["world_to_stereo"]["mean_mm"] < 0.4
    assert len(res["points"]) == 5


def test_errors_are_raised_for_the_main_app(app, tmp_path):
    blank = tmp_path / "blank.png"
    import cv2

    cv2.imwrite(str(blank), np.full((48, 64), 128, np.uint8))
    r = CliRunner().invoke(app, ["calibrate", "mono", str(blank), "--out", str(tmp_path / "c.yaml")])
    assert isinstance(r.exception, CalibrationError) and "board found in 0 of 1" in str(r.exception)
    assert not (tmp_path / "c.yaml").exists()
    r = CliRunner().invoke(app, ["calibrate", "mono", str(blank), "--out", "x.yaml", "--format", "json"])
    assert isinstance(r.exception, InputError) and "--format" in str(r.exception)
    r = CliRunner().invoke(app, ["calibrate", "check", "--rig", str(tmp_path / "nope.yaml"), "--points", "p.csv"])
    assert isinstance(r.exception, InputError) and "nope.yaml" in str(r.exception)
