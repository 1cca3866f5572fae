import cv2
import numpy as np
import pytest

from reclaim.errors import CalibrationError, InputError
from reclaim.geometry import Board, PinholeCamera, calibrate_from_points, calibrate_mono, calibrate_stereo
from reclaim.geometry.synthetic import random_board_poses, render_charuco, render_chessboard
from reclaim.io.calibration import read_calibration
from tests.conftest import shared_data_dir

SAMPLES = [f"{i:02d}" for i in range(1, 15) if i != 10]


@pytest.fixture(scope="module")
def samples():
    d = shared_data_dir()
    if d is None or not (d / "opencv-samples").is_dir():
        pytest.skip("real data folder ../shared/data not present")
    return d / "opencv-samples"


@pytest.fixture(scope="module")
def sample_mono(samples):
    """OpenCV's sample calibration (9x6, 25 mm, fix aspect ratio as its sample did), once."""
    return calibrate_mono([samples / f"left{s}.jpg" for s in SAMPLES], board=Board(9, 6, 0.025),
                          fix_aspect_ratio=True)


@pytest.fixture(scope="module")
def sample_stereo(samples):
    return calibrate_stereo([samples / f"left{s}.jpg" for s in SAMPLES],
                            [samples / f"right{s}.jpg" for s in SAMPLES], board=Board(9, 6, 0.025),
                            fix_aspect_ratio=True)


def test_opencv_sample_mono_matches_opencvs_result(sample_mono, samples):
    ref = read_calibration(samples / "left_intrinsics.yml")
    cam = sample_mono.camera
    assert abs(cam.fx / ref.fx - 1) < 0.01 and abs(cam.fy / ref.fy - 1) < 0.01
    assert abs(cam.cx - ref.cx) < 3 and abs(cam.cy - ref.cy) < 3
    assert cam.fx == pytest.approx(cam.fy)  # fixed aspect ratio
    assert 0.1 < sample_mono.rms_px < 0.45  # OpenCV reports 0.39
    assert len(sample_mono.used) == 13 and not sample_mono.failed
    errs = sample_mono.per_image_errors
    assert abs(cam.dist[0] - ref.dist[0]) < 0.02
    # OpenCV's 23x23 cornerSubPix window pulls corner 45 of left02 ~5.8 px off (squares are
    # ~25 px there); our window shrinks with the square size, so that view fits well
    assert errs["left02.jpg"] < 0.6


def test_opencv_sample_stereo(sample_stereo, samples):
    s = sample_stereo
    # the sample cameras are ~3.3 squares apart, horizontally
    assert 0.07 < s.baseline_m < 0.10
    assert abs(s.T[0]) > 5 * max(abs(s.T[1]), abs(s.T[2]))
    assert s.rms_px < 1.0
    ref = read_calibration(samples / "intrinsics.yml")
    assert abs(s.left.fx / ref.cameras["stereo"].fx - 1) < 0.01
    # E and F agree with R, T: x_r^T F x_l = 0 for the board corners
    rect = s.rectification()
    assert rect.baseline_m == pytest.approx(s.baseline_m)
    tx = np.array([[0, -s.T[2], s.T[1]], [s.T[2], 0, -s.T[0]], [-s.T[1], s.T[0], 0]])
    E = tx @ s.R
    np.testing.assert_allclose(E / np.linalg.norm(E), s.E / np.linalg.norm(s.E), atol=1e-6)
    rig = s.to_rig()
    assert set(rig.cameras) == {"stereo", "stereo_right"}
    np.testing.assert_allclose(rig.transforms[0].matrix[:3, 3], -s.R.T @ s.T, atol=1e-9)


def test_opencv_sample_rectification_aligns_rows(sample_stereo, samples):
    rect = sample_stereo.rectification()
    board = Board(9, 6, 0.025)
    L = cv2.imread(str(samples / "left01.jpg"), cv2.IMREAD_GRAYSCALE)
    R = cv2.imread(str(samples / "right01.jpg"), cv2.IMREAD_GRAYSCALE)
    rl, rr = rect.rectify(L, R)
    dl, dr = board.detect(rl), board.detect(rr)
    assert dl.found and dr.found
    dy = dl.image_points[:, 1] - dr.image_points[:, 1]
    assert np.abs(dy).mean() < 0.5


def _render_set(cam, board, n, seed, *, max_tilt_deg=45, **kw):
    rng = np.random.default_rng(seed)
    poses = random_board_poses(cam, board, n, rng=rng, distance_m=(0.3, 0.6), max_tilt_deg=max_tilt_deg)
    render = render_chessboard if board.kind == "chessboard" else render_charuco
    return [render(cam, p, board, rng=rng, **kw) for p in poses], poses


def test_rendered_chessboards_recover_known_intrinsics():
    truth = PinholeCamera.from_params(812.0, 809.0, 330.0, 247.0, dist=(-0.21, 0.09, 0.0008, -0.0006, 0.0),
                                      width=640, height=480)
    board = Board(9, 6, 0.025)
    # 20 views with tilts up to 60 deg: the principal point's standard deviation is ~0.5 px
    images, _ = _render_set(truth, board, 20, seed=123, max_tilt_deg=60, noise_sigma=3.0)
    res = calibrate_mono(images, board=board)
    cam = res.camera
    assert abs(cam.fx / truth.fx - 1) < 0.005 and abs(cam.fy / truth.fy - 1) < 0.005
    assert abs(cam.cx - truth.cx) < 2 and abs(cam.cy - truth.cy) < 2
    assert res.rms_px <= 0.3
    assert abs(cam.dist[0] - truth.dist[0]) < 0.03
    assert np.all(res.std_intrinsics[:4] < 1.0)


def test_rendered_charuco_boards():
    truth = PinholeCamera.from_params(760.0, 760.0, 318.0, 243.0, dist=(-0.15, 0.05, 0, 0, 0),
                                      width=640, height=480)
    board = Board(7, 5, 0.03, kind="charuco")
    images, poses = _render_set(truth, board, 8, seed=7, noise_sigma=2.0)
    det = board.detect(images[0])
    assert det.found and len(det.image_points) >= 12
    P = det.object_points @ poses[0][:3, :3].T + poses[0][:3, 3]
    assert np.median(np.linalg.norm(det.image_points - truth.project(P), axis=1)) < 0.3
    res = calibrate_mono(images, board=board)
    assert abs(res.camera.fx / truth.fx - 1) < 0.01
    assert abs(res.camera.cx - truth.cx) < 3 and abs(res.camera.cy - truth.cy) < 3
    assert res.rms_px <= 0.3


def test_rendered_stereo_pair_recovers_the_baseline():
    rng = np.random.default_rng(99)
    left = PinholeCamera.from_params(700.0, 700.0, 322.0, 238.0, dist=(-0.1, 0.02, 0, 0, 0), width=640,
                                     height=480, name="stereo")
    right = PinholeCamera.from_params(705.0, 705.0, 316.0, 243.0, dist=(-0.12, 0.03, 0, 0, 0), width=640,
                                      height=480, name="stereo_right")
    from reclaim.geometry import make_transform

    right_T_left = make_transform(np.radians([0.5, -2.0, 0.3]), (-0.06, 0.001, 0.0005))
    board = Board(9, 6, 0.02)
    L, R = [], []
    while len(L) < 12:
        pose = random_board_poses(left, board, 1, rng=rng, distance_m=(0.35, 0.6), max_tilt_deg=35)[0]
        pr = right_T_left @ pose
        # the right view must show the whole board too
        uv = right.project(board.object_points() @ pr[:3, :3].T + pr[:3, 3])
        if not (right.in_image(uv).all() and uv[:, 0].min() > 30 and uv[:, 0].max() < 610):
            continue
        L.append(render_chessboard(left, pose, board, rng=rng))
        R.append(render_chessboard(right, pr, board, rng=rng))
    res = calibrate_stereo(L, R, board=board)
    assert res.baseline_m == pytest.approx(np.linalg.norm(right_T_left[:3, 3]), rel=0.01)
    np.testing.assert_allclose(res.T, right_T_left[:3, 3], atol=0.002)
    ang = np.degrees(np.linalg.norm(cv2.Rodrigues(res.R @ right_T_left[:3, :3].T)[0]))
    assert ang < 0.1
    assert res.rms_px < 0.3


# -- bad input -----------------------------------------------------------------------------


def test_boards_not_found_are_listed_not_fatal():
    truth = PinholeCamera.from_params(800.0, 800.0, 320.0, 240.0, width=640, height=480)
    board = Board(9, 6, 0.025)
    images, _ = _render_set(truth, board, 5, seed=3)
    blank = np.random.default_rng(0).integers(0, 255, (480, 640), dtype=np.uint8)
    res = calibrate_mono(images[:4] + [blank] + images[4:], board=board)
    assert [v.name for v in res.failed] == ["image_4"]
    assert "no 9x6 chessboard" in res.failed[0].reason
    assert len(res.used) == 5 and np.isnan(res.views[4].error_px)


def test_too_few_boards_names_the_failed_images():
    board = Board(9, 6, 0.025)
    truth = PinholeCamera.from_params(800.0, 800.0, 320.0, 240.0, width=640, height=480)
    images, _ = _render_set(truth, board, 2, seed=4)
    blank = np.full((480, 640), 128, np.uint8)
    with pytest.raises(CalibrationError, match=r"board found in 2 of 3 images, need at least 3.*image_2"):
        calibrate_mono(images + [blank], board=board)
    with pytest.raises(CalibrationError, match="no calibration images"):
        calibrate_mono([], board=board)
    with pytest.raises(CalibrationError, match="too few views"):
        calibrate_from_points([board.object_points()], [np.zeros((54, 2))], (640, 480))


def test_wrong_board_size_is_not_found():
    truth = PinholeCamera.from_params(800.0, 800.0, 320.0, 240.0, width=640, height=480)
    images, _ = _render_set(truth, Board(9, 6, 0.025), 3, seed=5)
    with pytest.raises(CalibrationError, match="board found in 0 of 3"):
        calibrate_mono(images, board=Board(7, 5, 0.025))


def test_inconsistent_image_sizes():
    truth = PinholeCamera.from_params(800.0, 800.0, 320.0, 240.0, width=640, height=480)
    images, _ = _render_set(truth, Board(9, 6, 0.025), 3, seed=6)
    with pytest.raises(CalibrationError, match=r"inconsistent image sizes: image_0 is 640x480 but image_2 is 600x480"):
        calibrate_mono(images[:2] + [images[2][:, :600]])
    with pytest.raises(CalibrationError, match="3 left images but 2 right"):
        calibrate_stereo(images, images[:2])


def test_unreadable_image_file(tmp_path):
    bad = tmp_path / "not_an_image.jpg"
    bad.write_bytes(b"hello")
    with pytest.raises(InputError, match="not_an_image.jpg"):
        calibrate_mono([bad])
    with pytest.raises(InputError, match="missing.png"):
        calibrate_mono([tmp_path / "missing.png"])


@pytest.mark.parametrize("spec, match", [("9-6", "COLSxROWS"), ("1x6", "at least 2x2")])
def test_bad_board_specs(spec, match):
    with pytest.raises(CalibrationError, match=match):
        Board.parse(spec)
    with pytest.raises(CalibrationError, match="square size"):
        Board(9, 6, 0.0)
    with pytest.raises(CalibrationError, match="dictionary"):
        Board(5, 5, 0.03, kind="charuco", dictionary="DICT_NOPE")


def test_full_size_photo_is_searched_downscaled_and_refined_at_full_size():
    rng = np.random.default_rng(31)
    cam = PinholeCamera.from_params(4000.0, 4000.0, 2310.0, 1640.0, dist=(-0.08, 0.05, 0, 0, 0),
                                    width=4608, height=3288)
    board = Board(9, 6, 0.025)
    pose = random_board_poses(cam, board, 1, rng=rng, distance_m=(0.7, 0.9), max_tilt_deg=30)[0]
    img = render_chessboard(cam, pose, board, rng=rng, supersample=2, noise_sigma=2.0)
    det = board.detect(img)
    assert det.found and det.image_size == (4608, 3288)
    P = board.object_points() @ pose[:3, :3].T + pose[:3, 3]
    err = np.linalg.norm(det.image_points - cam.project(P), axis=1)
    assert np.median(err) < 0.3
