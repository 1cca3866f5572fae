import numpy as np
import pytest

from reclaim.errors import CalibrationError, InputError
from reclaim.geometry import FrameGraph
from reclaim.geometry.synthetic import thesis_rig
from reclaim.io.calibration import (
    describe_calibration,
    detect_format,
    read_calibration,
    read_rig,
    write_camera_info,
    write_opencv_yaml,
)
from reclaim.scene import Camera, Rig


def _camera(rng, name="monocular", n_dist=5):
    K = np.array([[rng.uniform(400, 4000), rng.uniform(-1, 1), rng.uniform(300, 2000)],
                  [0, rng.uniform(400, 4000), rng.uniform(200, 1600)], [0, 0, 1]])
    return Camera(name=name, K=K, dist=rng.normal(0, 0.05, n_dist), width=4608, height=3288)


def test_reads_opencvs_own_files(shared_data):
    d = shared_data / "opencv-samples"
    cam = read_calibration(d / "left_intrinsics.yml")
    assert isinstance(cam, Camera)
    assert (cam.width, cam.height) == (640, 480)
    assert cam.fx == pytest.approx(535.9157, abs=1e-3) and cam.cy == pytest.approx(235.5708, abs=1e-3)
    assert cam.dist[0] == pytest.approx(-0.26637, abs=1e-5)
    rig = read_calibration(d / "intrinsics.yml")
    assert isinstance(rig, Rig) and set(rig.cameras) == {"stereo", "stereo_right"}
    assert rig.cameras["stereo_right"].cx == pytest.approx(334.5574, abs=1e-3)
    info = describe_calibration(d / "left_intrinsics.yml")
    assert info["format"] == "opencv" and info["kind"] == "camera"
    assert info["avg_reprojection_error"] == pytest.approx(0.3926, abs=1e-4)
    # OpenCV's image lists are not calibrations
    with pytest.raises(CalibrationError, match="missing field camera_matrix.*imagelist"):
        read_calibration(d / "stereo_calib.xml")
    with pytest.raises(InputError, match="left01.jpg"):
        read_calibration(d / "left01.jpg")


@pytest.mark.parametrize("n_dist", [5, 8])
def test_opencv_yaml_round_trip(tmp_path, n_dist):
    cam = _camera(np.random.default_rng(n_dist), n_dist=n_dist)
    p = write_opencv_yaml(tmp_path / "cam.yaml", cam, extra={"avg_reprojection_error": 0.25})
    assert detect_format(p) == "opencv"
    back = read_calibration(p)
    assert back.name == cam.name and (back.width, back.height) == (4608, 3288)
    np.testing.assert_array_equal(back.K, cam.K)
    np.testing.assert_array_equal(back.dist, cam.dist)
    assert describe_calibration(p)["avg_reprojection_error"] == 0.25
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_opencv_reads_our_file_back(tmp_path):
    import cv2

    cam = _camera(np.random.default_rng(1))
    p = write_opencv_yaml(tmp_path / "cam.yml", cam)
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), cam.K)
    assert fs.getNode("image_width").real() == 4608


def test_camera_info_round_trip(tmp_path):
    import yaml

    rng = np.random.default_rng(2)
    cam = _camera(rng, name="stereo")
    P = np.hstack([cam.K, [[-40.0], [0], [0]]])
    p = write_camera_info(tmp_path / "cam.yaml", cam, rectification=np.eye(3), projection=P)
    d = yaml.safe_load(p.read_text())
    assert list(d) == ["image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
                       "distortion_coefficients", "rectification_matrix", "projection_matrix"]
    assert d["distortion_model"] == "plumb_bob" and d["camera_matrix"]["rows"] == 3
    assert d["projection_matrix"]["data"][3] == -40.0
    assert detect_format(p) == "ros"
    back = read_calibration(p)
    assert back == cam
    cam8 = _camera(rng, n_dist=8)
    d8 = yaml.safe_load(write_camera_info(tmp_path / "c8.yaml", cam8).read_text())
    assert d8["distortion_model"] == "rational_polynomial" and len(d8["distortion_coefficients"]["data"]) == 8
    np.testing.assert_allclose(read_calibration(tmp_path / "c8.yaml").dist, cam8.dist)


def test_rig_round_trip_with_joints(tmp_path):
    rig, joints = thesis_rig()
    p = write_opencv_yaml(tmp_path / "rig.yaml", rig, joints=joints, extra={"rms": 0.31})
    back, bj = read_rig(p)
    assert back == rig
    assert [j.to_dict() for j in bj] == [j.to_dict() for j in joints]
    g1, g2 = FrameGraph.from_rig(rig, joints=joints), FrameGraph.from_rig(back, joints=bj)
    st = {"table_angle": 45.0}
    np.testing.assert_allclose(g1.lookup("monocular", "stereo_right", state=st),
                               g2.lookup("monocular", "stereo_right", state=st), atol=1e-12)
    info = describe_calibration(p)
    assert info["kind"] == "rig" and len(info["transforms"]) == 4 and info["rms"] == 0.31
    right = [t for t in info["transforms"] if t["child"] == "stereo_right"][0]
    assert right["distance_m"] == pytest.approx(0.06)
    # a mono file reads as a one-camera rig
    cam_p = write_opencv_yaml(tmp_path / "c.yaml", rig.cameras["monocular"])
    r1, j1 = read_rig(cam_p)
    assert list(r1.cameras) == ["monocular"] and j1 == ()


def test_plain_yaml_rig(tmp_path):
    import yaml

    rig, joints = thesis_rig()
    d = rig.to_dict()
    d["joints"] = [j.to_dict() for j in joints]
    p = tmp_path / "rig.yaml"
    p.write_text(yaml.safe_dump(d))
    back, bj = read_rig(p)
    assert back == rig and len(bj) == 1


def test_missing_fields_name_the_field(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                 "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                 "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n")
    with pytest.raises(CalibrationError, match="missing field distortion_coefficients"):
        read_calibration(p)
    p.write_text("%YAML:1.0\n---\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                 "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n")
    with pytest.raises(CalibrationError, match="missing field D1"):
        read_calibration(p)
    p.write_text("image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 0, 0]}\n"
                 "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n")
    with pytest.raises(CalibrationError, match="camera_matrix must be 3x3"):
        read_calibration(p)
    p.write_text("image_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\n")
    with pytest.raises(CalibrationError, match="missing field image_width"):
        read_calibration(p)
    p.write_text("image_width: 640\nimage_height: 480\ndistortion_model: equidistant\n"
                 "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\n"
                 "distortion_coefficients: {rows: 1, cols: 4, data: [0, 0, 0, 0]}\n")
    with pytest.raises(CalibrationError, match="equidistant"):
        read_calibration(p)
    p.write_text("foo: 1\n")
    with pytest.raises(CalibrationError, match=r"missing field .*found \['foo'\]"):
        read_calibration(p)


def test_singular_transform_in_a_rig_file(tmp_path):
    rig, joints = thesis_rig()
    p = write_opencv_yaml(tmp_path / "rig.yaml", rig, joints=joints)
    text = p.read_text()
    # break the world -> monocular transform: a zero rotation
    i = text.index("child: monocular")
    j = text.index("data: [", i)
    k = text.index("]", j)
    p.write_text(text[:j] + "data: [ 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 1. ]"
                 + text[k + 1:])
    with pytest.raises(CalibrationError, match="singular"):
        read_rig(p)


def test_malformed_matrix(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                 "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0. ]\n")
    with pytest.raises(CalibrationError, match="camera_matrix is a malformed matrix"):
        read_calibration(p)


def test_unreadable_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_calibration(tmp_path / "nope.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("%YAML:1.0\n---\ncamera_matrix: [ : : \n")
    with pytest.raises(InputError, match="OpenCV cannot parse"):
        read_calibration(p)
    p.write_text("a: [unclosed\n")
    with pytest.raises(InputError, match="not valid YAML"):
        read_calibration(p)
    p.write_bytes(b"\xff\xd8\xff\xe0binary")
    with pytest.raises(InputError, match="not a text calibration file"):
        read_calibration(p)
    with pytest.raises(InputError, match="folder"):
        write_opencv_yaml(tmp_path / "missing" / "x.yaml", _camera(np.random.default_rng(0)))
