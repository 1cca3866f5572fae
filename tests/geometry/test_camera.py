import cv2
import numpy as np
import pytest

from reclaim.errors import CalibrationError, InputError, ShapeError
from reclaim.geometry import Board, PinholeCamera
from reclaim.geometry.synthetic import random_board_poses, render_chessboard
from reclaim.scene import Camera


def _cam(dist=(-0.27, 0.09, 0.0015, -0.0008, -0.01), skew=0.0):
    return PinholeCamera.from_params(535.9, 536.4, 342.3, 235.6, skew=skew, dist=dist, width=640,
                                     height=480, name="monocular")


def _points(rng, n):
    return np.column_stack([rng.uniform(-0.35, 0.35, (n, 2)), rng.uniform(0.4, 1.5, n)])


def test_from_camera_round_trip():
    cam = Camera(name="m", K=np.array([[500.0, 0.2, 320], [0, 501, 240], [0, 0, 1]]),
                 dist=[0.1, -0.01], width=640, height=480)
    pc = PinholeCamera.from_camera(cam)
    assert pc.to_camera() is cam
    assert (pc.fx, pc.fy, pc.cx, pc.cy, pc.skew) == (500.0, 501.0, 320.0, 240.0, 0.2)
    assert pc.dist.shape == (5,) and pc.has_distortion


def test_project_matches_opencv_and_round_trip():
    rng = np.random.default_rng(11)
    cam = _cam()
    P = _points(rng, 5000)
    uv = cam.project(P)
    ref, _ = cv2.projectPoints(P.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist)
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-9)
    back = cam.unproject(uv, P[:, 2])
    np.testing.assert_allclose(back, P, atol=1e-9)
    # pixel -> 3-D -> pixel within 0.01 px, over the whole image including the corners
    grid = np.stack(np.meshgrid(np.linspace(0, 639, 41), np.linspace(0, 479, 31)), -1).reshape(-1, 2)
    z = rng.uniform(0.3, 2.0, len(grid))
    again = cam.project(cam.unproject(grid, z))
    assert np.abs(again - grid).max() <= 0.01


def test_skew_is_honoured():
    rng = np.random.default_rng(5)
    cam = _cam(skew=3.0)
    P = _points(rng, 200)
    uv = cam.project(P, distort=False)
    manual = (cam.K @ (P / P[:, 2:3]).T).T[:, :2]
    np.testing.assert_allclose(uv, manual, atol=1e-9)
    assert np.abs(cam.project(cam.unproject(uv, P[:, 2], undistort=False), distort=False) - uv).max() < 1e-9
    grid = rng.uniform([0, 0], [640, 480], (500, 2))
    assert np.abs(cam.project(cam.unproject(grid, 1.0)) - grid).max() <= 0.01


def test_behind_camera_and_bad_depth_give_nan():
    cam = _cam()
    uv = cam.project(np.array([[0.1, 0.1, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    assert np.isnan(uv[:2]).all() and np.isfinite(uv[2]).all()
    P = cam.unproject([[10.0, 20.0], [30.0, 40.0]], [np.nan, -1.0])
    assert np.isnan(P).all()
    assert cam.project(np.zeros((0, 3))).shape == (0, 2)


def test_undistort_points_matches_opencv():
    rng = np.random.default_rng(3)
    cam = _cam()
    uv = rng.uniform([0, 0], [640, 480], (1000, 2))
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, None, cam.K, None,
                              (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)).reshape(-1, 2)
    ours = cam.undistort_points(uv)
    np.testing.assert_allclose(ours, ref, atol=1e-6)
    np.testing.assert_allclose(cam.distort_points(ours), uv, atol=1e-6)


def test_rays_and_plane_intersection():
    rng = np.random.default_rng(8)
    cam = _cam()
    uv = rng.uniform([0, 0], [640, 480], (300, 2))
    d = cam.rays(uv)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    # a tilted plane through (0, 0, 0.6)
    n = np.array([0.1, -0.3, -1.0])
    n /= np.linalg.norm(n)
    X = cam.intersect_plane(uv, n, [0, 0, 0.6])
    np.testing.assert_allclose((X - [0, 0, 0.6]) @ n, 0.0, atol=1e-12)
    np.testing.assert_allclose(cam.project(X), uv, atol=1e-6)
    # a plane behind the camera is never hit
    assert np.isnan(cam.intersect_plane(uv, [0, 0, 1.0], [0, 0, -1.0])).all()
    with pytest.raises(InputError, match="normal"):
        cam.intersect_plane(uv, [0, 0, 0], [0, 0, 1])


def test_undistort_image_straightens_a_rendered_board():
    rng = np.random.default_rng(21)
    cam = PinholeCamera.from_params(600, 600, 321, 238, dist=(-0.3, 0.1, 0, 0, 0), width=640,
                                    height=480)
    board = Board(9, 6, 0.025)
    pose = random_board_poses(cam, board, 1, rng=rng, distance_m=(0.45, 0.5), max_tilt_deg=20)[0]
    img = render_chessboard(cam, pose, board, rng=rng, noise_sigma=1.0)
    und, ideal = cam.undistort_image(img, alpha=0.0)
    det = board.detect(und)
    assert det.found
    P = board.object_points() @ pose[:3, :3].T + pose[:3, 3]
    err = np.linalg.norm(det.image_points - ideal.project(P), axis=1)
    assert np.median(err) < 0.15 and err.max() < 0.5
    assert not ideal.has_distortion
    with pytest.raises(ShapeError, match="image of 480x640"):
        cam.undistort_image(np.zeros((10, 10), np.uint8))


def test_scaled_camera_maps_pixels_consistently():
    rng = np.random.default_rng(2)
    cam = _cam()
    P = _points(rng, 100)
    s = cam.scaled(4)
    np.testing.assert_allclose(s.project(P), (cam.project(P) + 0.5) * 4 - 0.5, atol=1e-9)
    assert (s.width, s.height) == (2560, 1920)


def test_bad_intrinsics():
    with pytest.raises(CalibrationError, match="upper triangular"):
        PinholeCamera(Camera(K=np.array([[500.0, 0, 320], [1.0, 500, 240], [0, 0, 1]])))
    with pytest.raises(InputError, match="focal lengths"):
        PinholeCamera.from_params(-1, 500, 0, 0)
    with pytest.raises(ShapeError, match=r"\(N, 2\)"):
        _cam().unproject(np.zeros((4, 3)), 1.0)
    with pytest.raises(ShapeError, match="depth"):
        _cam().unproject(np.zeros((4, 2)), np.ones(3))
