import cv2
import numpy as np
import pytest

from reclaim.config import StereoConfig
from reclaim.errors import CalibrationError, InputError, ShapeError
from reclaim.geometry import (
    OPENCV_SAMPLE_SGBM,
    PinholeCamera,
    StereoRectification,
    bad_pixel_rate,
    compute_disparity,
    disparity_to_cloud,
    make_transform,
)
from tests.conftest import shared_data_dir


@pytest.fixture(scope="module")
def aloe():
    d = shared_data_dir()
    if d is None or not (d / "opencv-samples" / "aloeGT.png").is_file():
        pytest.skip("real data folder ../shared/data not present")
    d = d / "opencv-samples"
    L = cv2.imread(str(d / "aloeL.jpg"))  # BGR, as OpenCV's stereo_match.py reads them
    R = cv2.imread(str(d / "aloeR.jpg"))
    gt = cv2.imread(str(d / "aloeGT.png"), cv2.IMREAD_UNCHANGED).astype(np.float64)
    return L, R, gt


def test_aloe_bad_pixels_no_worse_than_opencvs_sample(aloe):
    L, R, gt = aloe
    # aloeGT.png stores disparity x1 at this size (1282x1110): its median (59) matches SGBM's
    grey = [cv2.cvtColor(x, cv2.COLOR_BGR2GRAY) for x in (L, R)]
    # our defaults with the disparity range set for the scene (GT reaches 211 px)
    ours = compute_disparity(*grey, config=StereoConfig(num_disparities=160))
    # stereo_match.py's settings verbatim on its colour input (at full size; the sample itself
    # pyrDown-s the pair, for which its 16..112 range was chosen)
    sample = compute_disparity(L, R, matcher=cv2.StereoSGBM_create(**OPENCV_SAMPLE_SGBM))
    assert abs(np.nanmedian(sample) - np.median(gt[gt > 0])) < 3
    a, b = bad_pixel_rate(ours, gt), bad_pixel_rate(sample, gt)
    assert a["bad"] <= b["bad"] and a["bad_valid"] <= b["bad_valid"]
    assert a["bad"] < 0.30 and a["bad_valid"] < 0.05 and a["coverage"] > 0.75


def test_bad_pixel_rate_counts():
    gt = np.array([[10.0, 20.0, 0.0], [30.0, 40.0, 50.0]])
    est = np.array([[10.5, 25.0, 7.0], [np.nan, 40.0, 47.0]])
    r = bad_pixel_rate(est, gt, threshold=2.0)
    assert r["n"] == 5
    assert r["bad"] == pytest.approx(3 / 5)  # 25 vs 20, missing, 47 vs 50
    assert r["bad_valid"] == pytest.approx(2 / 4)
    assert r["coverage"] == pytest.approx(4 / 5)
    with pytest.raises(ShapeError):
        bad_pixel_rate(est[:1], gt)
    with pytest.raises(InputError, match="no valid pixels"):
        bad_pixel_rate(est, np.zeros_like(gt))


def _textured_pair(rng, left, right, rect_T, depth):
    """A fronto-parallel textured wall at ``depth`` seen by a raw (distorted) pair."""
    tex = cv2.GaussianBlur(rng.integers(0, 256, (1200, 1600)).astype(np.uint8), (0, 0), 1.5)
    tex = cv2.equalizeHist(tex)
    out = []
    for cam, T in ((left, np.eye(4)), (right, rect_T)):
        ys, xs = np.mgrid[0:cam.height, 0:cam.width]
        uv = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
        # ray in this camera, wall z = depth in the left frame
        Tinv = np.linalg.inv(T)
        d = cam.rays(uv) @ Tinv[:3, :3].T
        o = Tinv[:3, 3]
        t = (depth - o[2]) / d[:, 2]
        X = o + d * t[:, None]
        mx = ((X[:, 0] + 0.4) / 0.8 * 1600).reshape(cam.height, cam.width).astype(np.float32)
        my = ((X[:, 1] + 0.3) / 0.6 * 1200).reshape(cam.height, cam.width).astype(np.float32)
        out.append(cv2.remap(tex, mx, my, cv2.INTER_LINEAR))
    return out


def test_rectify_sgbm_and_cloud_recover_a_wall():
    rng = np.random.default_rng(0)
    left = PinholeCamera.from_params(500, 500, 318, 242, dist=(-0.05, 0.01, 0, 0, 0), width=640, height=480,
                                     name="stereo")
    right = PinholeCamera.from_params(505, 505, 322, 238, dist=(-0.04, 0.01, 0, 0, 0), width=640, height=480,
                                      name="stereo_right")
    right_T_left = make_transform(np.radians([0.3, 1.0, -0.2]), (-0.06, 0.0005, 0.0))
    rect = StereoRectification.from_cameras(left, right, right_T_left)
    assert rect.baseline_m == pytest.approx(np.linalg.norm(right_T_left[:3, 3]))
    L, R = _textured_pair(rng, left, right, right_T_left, depth=0.5)
    rl, rr = rect.rectify(L, R)
    disp = compute_disparity(rl, rr, config=StereoConfig(num_disparities=96))
    expected = rect.focal_px * rect.baseline_m / 0.5
    core = disp[140:340, 200:440]
    assert np.nanmedian(core) == pytest.approx(expected, abs=0.5)
    pts, _ = disparity_to_cloud(disp, rect.Q)
    # back into the raw left frame: the wall is at z = 0.5 there
    M = rect.rectified_to_left()
    raw = pts @ M[:3, :3].T
    assert np.median(raw[:, 2]) == pytest.approx(0.5, abs=0.005)


def test_disparity_to_cloud_through_q():
    f, B, cx, cy = 700.0, 0.08, 320.0, 240.0
    Q = np.array([[1, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, 1 / B, 0]])
    disp = np.full((480, 640), 56.0, np.float32)
    disp[:10] = np.nan
    col = np.zeros((480, 640, 3), np.uint8)
    pts, c = disparity_to_cloud(disp, Q, colors=col)
    assert len(pts) == 470 * 640 and c.shape == (len(pts), 3)
    np.testing.assert_allclose(pts[:, 2], f * B / 56.0, rtol=1e-5)
    pts, _ = disparity_to_cloud(disp, Q, max_depth_m=0.5)
    assert len(pts) == 0


def test_bad_stereo_input():
    cam = PinholeCamera.from_params(500, 500, 320, 240, width=640, height=480)
    with pytest.raises(CalibrationError, match="baseline is zero"):
        StereoRectification.from_cameras(cam, cam, np.eye(4))
    with pytest.raises(CalibrationError, match="singular"):
        StereoRectification.from_cameras(cam, cam, np.zeros((4, 4)))
    small = PinholeCamera.from_params(500, 500, 160, 120, width=320, height=240)
    with pytest.raises(CalibrationError, match="image size"):
        StereoRectification.from_cameras(cam, small, make_transform(None, (0.1, 0, 0)))
    with pytest.raises(ShapeError, match="same shape"):
        compute_disparity(np.zeros((10, 10), np.uint8), np.zeros((10, 12), np.uint8))
