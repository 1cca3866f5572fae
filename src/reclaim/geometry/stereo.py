"""Stereo depth: rectification, semi-global matching (OpenCV SGBM), disparity to cloud.

The thesis' stereo camera computes SGM on an FPGA; a plain calibrated stereo pair works the
same way here:

1. :class:`StereoRectification` (cv2.stereoRectify) from the two cameras and ``right_T_left``
   rectifies a raw pair so that epipolar lines are image rows;
2. :func:`compute_disparity` runs cv2.StereoSGBM with a :class:`~reclaim.config.StereoConfig`;
3. :func:`disparity_to_cloud` turns the disparity into points through Q, in the rectified left
   camera frame (or, with ``rectified_to_left``, in the raw left camera frame).

:func:`reclaim.io.clouds.depth_to_cloud` covers the single-RGB-D-sensor case (colour +
aligned depth + intrinsics give the cloud); :meth:`reclaim.geometry.project.Projector.rgbd`
gives its projection.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ..config import StereoConfig
from ..errors import CalibrationError, InputError, ShapeError
from ..scene import Camera
from .camera import PinholeCamera
from .frames import check_rigid

__all__ = ["StereoRectification", "compute_disparity", "sgbm_matcher", "disparity_to_cloud",
           "bad_pixel_rate", "OPENCV_SAMPLE_SGBM"]

_MODES = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "hh": cv2.STEREO_SGBM_MODE_HH,
          "sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY, "hh4": cv2.STEREO_SGBM_MODE_HH4}

#: the settings of OpenCV's samples/python/stereo_match.py (for comparison)
OPENCV_SAMPLE_SGBM: dict[str, Any] = {
    "minDisparity": 16, "numDisparities": 112 - 16, "blockSize": 16,
    "P1": 8 * 3 * 3 ** 2, "P2": 32 * 3 * 3 ** 2, "disp12MaxDiff": 1, "uniquenessRatio": 10,
    "speckleWindowSize": 100, "speckleRange": 32,
}


@dataclass(frozen=True, eq=False)
class StereoRectification:
    """Rectification of a calibrated stereo pair (cv2.stereoRectify).

    Attributes:
        left: raw left camera.
        right: raw right camera.
        right_T_left: (4, 4) transform of left-camera points into the right camera frame.
        R1: (3, 3) rotation raw left -> rectified left.
        R2: (3, 3) rotation raw right -> rectified right.
        P1: (3, 4) projection of the rectified left camera.
        P2: (3, 4) projection of the rectified right camera.
        Q: (4, 4) disparity-to-depth matrix.
        roi_left: valid region (x, y, w, h) of the rectified left image.
        roi_right: valid region of the rectified right image.
    """

    left: PinholeCamera
    right: PinholeCamera
    right_T_left: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    roi_left: tuple[int, int, int, int]
    roi_right: tuple[int, int, int, int]
    _maps: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def from_cameras(cls, left: PinholeCamera, right: PinholeCamera, right_T_left: Any, *,
                     alpha: float = 0.0) -> StereoRectification:
        """Rectify a pair.

        Args:
            left: raw left camera.
            right: raw right camera (same image size).
            right_T_left: (4, 4) transform (cv2.stereoCalibrate's [R | T]).
            alpha: 0 crops to valid pixels, 1 keeps all source pixels.
        """
        M = check_rigid(right_T_left, "stereo right_T_left")
        if left.image_size != right.image_size or left.width <= 0:
            raise CalibrationError(f"stereo: cameras must share a known image size, found "
                                   f"{left.image_size} and {right.image_size}")
        if np.linalg.norm(M[:3, 3]) < 1e-9:
            raise CalibrationError("stereo: baseline is zero (T = 0); cannot rectify")
        R1, R2, P1, P2, Q, roi1, roi2 = cv2.stereoRectify(
            left.K, left.dist, right.K, right.dist, left.image_size, M[:3, :3].copy(),
            M[:3, 3].reshape(3, 1).copy(),
            flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
        return cls(left, right, M, R1, R2, P1, P2, Q, tuple(int(v) for v in roi1),
                   tuple(int(v) for v in roi2))

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.right_T_left[:3, 3]))

    @property
    def focal_px(self) -> float:
        return float(self.P1[0, 0])

    @property
    def rectified_left(self) -> PinholeCamera:
        """The distortion-free camera of the rectified left image."""
        return PinholeCamera(Camera(name=self.left.name + "_rect", K=self.P1[:, :3],
                                    width=self.left.width, height=self.left.height))

    def maps(self) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """cv2.remap tables of both images (computed once)."""
        if "m" not in self._maps:
            size = self.left.image_size
            ml = cv2.initUndistortRectifyMap(self.left.K, self.left.dist, self.R1, self.P1, size,
                                             cv2.CV_16SC2)
            mr = cv2.initUndistortRectifyMap(self.right.K, self.right.dist, self.R2, self.P2, size,
                                             cv2.CV_16SC2)
            self._maps["m"] = (ml, mr)
        return self._maps["m"]

    def rectify(self, left_image: np.ndarray, right_image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectify a raw pair (images of the calibrated size)."""
        for nm, img in (("left_image", left_image), ("right_image", right_image)):
            if np.asarray(img).shape[:2] != (self.left.height, self.left.width):
                raise ShapeError(nm, f"an image of {self.left.height}x{self.left.width}",
                                 np.asarray(img).shape)
        (l1, l2), (r1, r2) = self.maps()
        return (cv2.remap(left_image, l1, l2, cv2.INTER_LINEAR),
                cv2.remap(right_image, r1, r2, cv2.INTER_LINEAR))

    def rectified_to_left(self) -> np.ndarray:
        """(4, 4) transform of rectified-left-frame points into the raw left camera frame."""
        M = np.eye(4)
        M[:3, :3] = self.R1.T
        return M


def sgbm_matcher(config: StereoConfig | None = None, *, channels: int = 1, **overrides: Any):
    """A cv2.StereoSGBM built from a :class:`StereoConfig` (P1/P2 from the block size).

    ``overrides`` are raw cv2.StereoSGBM_create keywords (``minDisparity``, ``P1``, ...).
    """
    c = config or StereoConfig()
    bs = int(c.block_size)
    kw: dict[str, Any] = {
        "minDisparity": int(c.min_disparity), "numDisparities": int(c.num_disparities),
        "blockSize": bs, "P1": 8 * channels * bs * bs, "P2": 32 * channels * bs * bs,
        "disp12MaxDiff": int(c.disp12_max_diff), "uniquenessRatio": int(c.uniqueness_ratio),
        "speckleWindowSize": int(c.speckle_window_size), "speckleRange": int(c.speckle_range),
        "mode": _MODES[c.mode],
    }
    kw.update(overrides)
    return cv2.StereoSGBM_create(**kw)


def compute_disparity(left: np.ndarray, right: np.ndarray, *, config: StereoConfig | None = None,
                      matcher: Any = None) -> np.ndarray:
    """Disparity of a rectified pair with semi-global matching.

    Args:
        left: rectified left image, (H, W) uint8 grey or (H, W, 3) uint8.
        right: rectified right image, same shape.
        config: SGBM settings (default :class:`StereoConfig`).
        matcher: a ready cv2.StereoMatcher (overrides ``config``).

    Returns:
        (H, W) float32 disparity in pixels; NaN where SGBM found none.
    """
    L, R = np.asarray(left), np.asarray(right)
    if L.shape != R.shape or L.ndim not in (2, 3) or L.dtype != np.uint8:
        raise ShapeError("stereo pair", "two uint8 images of the same shape",
                         f"{L.shape} {L.dtype} and {R.shape} {R.dtype}")
    ch = 1 if L.ndim == 2 else L.shape[2]
    m = matcher if matcher is not None else sgbm_matcher(config, channels=ch)
    raw = m.compute(L, R)
    disp = raw.astype(np.float32) / 16.0
    disp[raw < m.getMinDisparity() * 16] = np.nan
    return disp


def disparity_to_cloud(disparity: np.ndarray, Q: np.ndarray, *, colors: np.ndarray | None = None,
                       max_depth_m: float | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (rectified left frame, metres) of valid disparities (cv2.reprojectImageTo3D).

    Args:
        disparity: (H, W) float disparity (px), NaN or <= 0 invalid.
        Q: (4, 4) disparity-to-depth matrix.
        colors: optional (H, W, 3) image whose colours go with the points.
        max_depth_m: drop points farther than this.

    Returns:
        (N, 3) float64 points and (N, 3) colours (or None), row-major pixel order.
    """
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2:
        raise ShapeError("disparity", "(H, W)", d.shape)
    Qa = np.asarray(Q, dtype=np.float64)
    if Qa.shape != (4, 4):
        raise ShapeError("Q", "(4, 4)", Qa.shape)
    pts = cv2.reprojectImageTo3D(np.nan_to_num(d, nan=0.0), Qa)
    valid = np.isfinite(d) & (d > 0)
    P = pts[valid].astype(np.float64)
    keep = np.isfinite(P).all(axis=1) & (P[:, 2] > 0)
    if max_depth_m is not None:
        keep &= P[:, 2] <= max_depth_m
    col = None
    if colors is not None:
        c = np.asarray(colors)
        if c.shape[:2] != d.shape:
            raise ShapeError("colors", f"an image of {d.shape}", c.shape)
        col = c[valid][keep]
    return P[keep], col


def bad_pixel_rate(disparity: np.ndarray, gt: np.ndarray, *, threshold: float = 2.0,
                   valid_gt: np.ndarray | None = None) -> dict[str, float]:
    """Middlebury-style bad-pixel rate: share of GT pixels with |d - gt| > threshold.

    Pixels where the estimate is missing (NaN) count as bad.

    Args:
        disparity: (H, W) estimate (px), NaN = none.
        gt: (H, W) ground truth (px), 0 or NaN = unknown.
        threshold: error in px above which a pixel is bad.
        valid_gt: optional mask of GT pixels to score (default gt > 0).

    Returns:
        ``{"bad": rate (all GT pixels, missing = bad), "bad_valid": rate over pixels with an
        estimate, "coverage": share of GT pixels with an estimate, "n": GT pixels}``.
    """
    d = np.asarray(disparity, dtype=np.float64)
    g = np.asarray(gt, dtype=np.float64)
    if d.shape != g.shape:
        raise ShapeError("disparity", f"the ground-truth shape {g.shape}", d.shape)
    mask = (np.isfinite(g) & (g > 0)) if valid_gt is None else np.asarray(valid_gt, bool)
    n = int(mask.sum())
    if n == 0:
        raise InputError("bad_pixel_rate: the ground truth has no valid pixels")
    has = mask & np.isfinite(d)
    err = np.abs(d - g)
    bad_est = has & (err > threshold)
    return {"bad": float((bad_est.sum() + (mask & ~has).sum()) / n),
            "bad_valid": float(bad_est.sum() / max(1, has.sum())),
            "coverage": float(has.sum() / n), "n": n}
