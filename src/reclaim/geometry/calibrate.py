"""Chessboard / ChArUco calibration of one camera and of a stereo pair (OpenCV).

* :class:`Board` describes the target (``Board.parse("9x6", square_m=0.025)``) and finds it
  in an image (:meth:`Board.detect`, sub-pixel corners).
* :func:`calibrate_mono` gives a :class:`MonoCalibration`: the camera, the RMS and per-image
  reprojection errors, and the images where the board was not found (listed, not fatal).
* :func:`calibrate_stereo` gives a :class:`StereoCalibration`: both cameras, R, T, E, F, the
  rectification and the baseline.

Bad input (too few boards found, images of different sizes, unreadable images) raises
:class:`~reclaim.errors.CalibrationError` (:class:`~reclaim.errors.InputError` for files that
cannot be read) naming what is wrong; the functions never return None.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from ..errors import CalibrationError, InputError
from ..scene import Camera, Rig, Transform
from .camera import PinholeCamera
from .frames import invert_transform, make_transform

__all__ = [
    "Board",
    "BoardDetection",
    "ViewResult",
    "MonoCalibration",
    "StereoCalibration",
    "calibrate_mono",
    "calibrate_stereo",
    "calibrate_from_points",
    "detect_boards",
]

ImageLike = str | Path | np.ndarray

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-4)
_CALIB_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-12)
#: longest side above which the board is searched in a downscaled copy first
_DETECT_MAX_SIDE = 1600


# ------------------------------------------------------------------------------------------
# board
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BoardDetection:
    """The board found (or not) in one image.

    Attributes:
        name: image name (file name or ``"image_<i>"``).
        found: whether enough corners were found.
        image_points: (N, 2) float32 sub-pixel corners (x, y).
        object_points: (N, 3) float32 board coordinates of those corners (m, z = 0).
        image_size: (width, height).
        reason: why the board was not found ("" when found).
        ids: (N,) corner ids (ChArUco; for a chessboard the corner index).
    """

    name: str
    found: bool
    image_points: np.ndarray
    object_points: np.ndarray
    image_size: tuple[int, int]
    reason: str = ""
    ids: np.ndarray | None = None

    def __bool__(self) -> bool:
        return self.found


@dataclass(frozen=True)
class Board:
    """A calibration target.

    Attributes:
        cols: chessboard inner corners along x (``9`` in ``9x6``); ChArUco squares along x.
        rows: chessboard inner corners along y; ChArUco squares along y.
        square_m: side of one square (m).
        kind: ``"chessboard"`` or ``"charuco"``.
        marker_m: ChArUco marker side (m); default 0.7 * square.
        dictionary: ArUco dictionary name (``"DICT_4X4_50"``, ...).
    """

    cols: int = 9
    rows: int = 6
    square_m: float = 0.025
    kind: Literal["chessboard", "charuco"] = "chessboard"
    marker_m: float | None = None
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if self.kind not in ("chessboard", "charuco"):
            raise CalibrationError(f"board kind: expected 'chessboard' or 'charuco', found {self.kind!r}")
        least = 2 if self.kind == "chessboard" else 3
        if int(self.cols) < least or int(self.rows) < least:
            raise CalibrationError(f"board: needs at least {least}x{least} "
                                   f"{'inner corners' if self.kind == 'chessboard' else 'squares'}, "
                                   f"found {self.cols}x{self.rows}")
        if not self.square_m > 0:
            raise CalibrationError(f"board: square size must be > 0 m, found {self.square_m}")
        if self.kind == "charuco":
            if not hasattr(cv2, "aruco"):
                raise CalibrationError("ChArUco boards need cv2.aruco, which this OpenCV lacks")
            if not hasattr(cv2.aruco, self.dictionary):
                raise CalibrationError(f"board: unknown ArUco dictionary {self.dictionary!r}")
            if self.marker_m is not None and not 0 < self.marker_m < self.square_m:
                raise CalibrationError(f"board: marker size must be in (0, square), found {self.marker_m}")

    @classmethod
    def parse(cls, spec: str, *, square_m: float = 0.025, kind: str = "chessboard",
              marker_m: float | None = None, dictionary: str = "DICT_4X4_50") -> Board:
        """A board from ``"COLSxROWS"`` (e.g. ``"9x6"``: inner corners of a chessboard)."""
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", str(spec))
        if not m:
            raise CalibrationError(f"board: expected COLSxROWS such as '9x6', found {spec!r}")
        return cls(int(m.group(1)), int(m.group(2)), float(square_m), kind,  # type: ignore[arg-type]
                   marker_m, dictionary)

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows) as OpenCV's chessboard functions take it."""
        return int(self.cols), int(self.rows)

    @property
    def n_corners(self) -> int:
        if self.kind == "chessboard":
            return self.cols * self.rows
        return (self.cols - 1) * (self.rows - 1)

    def object_points(self) -> np.ndarray:
        """(N, 3) float32 corner coordinates on the board (m), row by row, z = 0."""
        if self.kind == "charuco":
            return np.asarray(self._charuco().getChessboardCorners(), dtype=np.float32).reshape(-1, 3)
        grid = np.mgrid[0:self.cols, 0:self.rows].T.reshape(-1, 2)
        pts = np.zeros((self.cols * self.rows, 3), np.float32)
        pts[:, :2] = grid * self.square_m
        return pts

    def _charuco(self):
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        marker = self.marker_m if self.marker_m is not None else 0.7 * self.square_m
        return cv2.aruco.CharucoBoard((int(self.cols), int(self.rows)), float(self.square_m),
                                      float(marker), d)

    def charuco_image(self, px_per_square: int = 100, *, margin_px: int = 0) -> np.ndarray:
        """The printable ChArUco board image (uint8 grey), ``px_per_square`` per square."""
        if self.kind != "charuco":
            raise CalibrationError("charuco_image: this board is a plain chessboard")
        size = (self.cols * px_per_square + 2 * margin_px, self.rows * px_per_square + 2 * margin_px)
        return self._charuco().generateImage(size, marginSize=margin_px, borderBits=1)

    def detect(self, image: np.ndarray, *, name: str = "image", subpix_window: int = 11) -> BoardDetection:
        """Find the board's corners in an image, refined to sub-pixel accuracy.

        Args:
            image: (H, W) uint8 grey or (H, W, 3) uint8 image.
            name: image name for the result.
            subpix_window: cv2.cornerSubPix window half-size (px); reduced automatically
                when the squares are small in the image.

        Returns:
            A :class:`BoardDetection` (falsy when not found, with the reason).
        """
        gray = _to_gray(image, name)
        size = (int(gray.shape[1]), int(gray.shape[0]))
        if self.kind == "charuco":
            return self._detect_charuco(gray, name, size, subpix_window)
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        scale = min(1.0, _DETECT_MAX_SIDE / max(size))
        small = gray if scale == 1.0 else cv2.resize(gray, None, fx=scale, fy=scale,
                                                     interpolation=cv2.INTER_AREA)
        ok, corners = cv2.findChessboardCorners(small, self.pattern_size,
                                                flags=flags | cv2.CALIB_CB_FAST_CHECK)
        if not ok:
            ok, corners = cv2.findChessboardCornersSB(small, self.pattern_size,
                                                      flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok or corners is None:
            return BoardDetection(name, False, np.zeros((0, 2), np.float32),
                                  np.zeros((0, 3), np.float32), size,
                                  f"no {self.cols}x{self.rows} chessboard found")
        corners = np.asarray(corners, np.float32).reshape(-1, 1, 2)
        if scale != 1.0:
            corners = (corners + 0.5) / scale - 0.5
        corners = _refine(gray, corners, subpix_window)
        return BoardDetection(name, True, corners.reshape(-1, 2), self.object_points(), size,
                              ids=np.arange(self.n_corners))

    def _detect_charuco(self, gray: np.ndarray, name: str, size: tuple[int, int],
                        subpix_window: int) -> BoardDetection:
        board = self._charuco()
        det = cv2.aruco.CharucoDetector(board)
        corners, ids, _, _ = det.detectBoard(gray)
        n = 0 if ids is None else len(ids)
        if n < 6:
            return BoardDetection(name, False, np.zeros((0, 2), np.float32),
                                  np.zeros((0, 3), np.float32), size,
                                  f"only {n} ChArUco corners found (need 6)")
        ids = np.asarray(ids).ravel()
        obj = np.asarray(board.getChessboardCorners(), np.float32).reshape(-1, 3)[ids]
        if np.linalg.matrix_rank(obj[:, :2] - obj[:, :2].mean(0), tol=1e-9) < 2:
            return BoardDetection(name, False, np.zeros((0, 2), np.float32),
                                  np.zeros((0, 3), np.float32), size,
                                  "ChArUco corners found are collinear")
        pts = np.asarray(corners, np.float32).reshape(-1, 2)
        return BoardDetection(name, True, pts, obj, size, ids=ids)


def _refine(gray: np.ndarray, corners: np.ndarray, subpix_window: int) -> np.ndarray:
    """Refine corners (cv2.cornerSubPix), window at most ~40% of the corner spacing."""
    pts = corners.reshape(-1, 2)
    if len(pts) > 1:
        d = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        spacing = float(np.percentile(d, 10))
        win = int(max(2, min(subpix_window, 0.4 * spacing)))
    else:
        win = int(subpix_window)
    return cv2.cornerSubPix(gray, corners.reshape(-1, 1, 2).astype(np.float32), (win, win),
                            (-1, -1), _SUBPIX_CRITERIA)


def _to_gray(image: np.ndarray, name: str) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img[..., :3], cv2.COLOR_RGB2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise InputError(f"{name}: expected an (H, W) or (H, W, 3) image, found shape {img.shape}")
    if img.dtype != np.uint8:
        if img.dtype == np.uint16:
            img = (img >> 8).astype(np.uint8)
        else:
            img = np.clip(img, 0, 255).astype(np.uint8)
    return img


def _load(item: ImageLike, i: int) -> tuple[np.ndarray, str]:
    if isinstance(item, np.ndarray):
        return _to_gray(item, f"image_{i}"), f"image_{i}"
    from ..io.images import read_image

    p = Path(item)
    rgb = read_image(p, exif_orientation=False)  # InputError naming the file when unreadable
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), p.name


def detect_boards(images: Sequence[ImageLike], *, board: Board, subpix_window: int = 11,
                  names: Sequence[str] | None = None) -> list[BoardDetection]:
    """Detect the board in each image (paths are read in grey) and check the sizes agree.

    Raises:
        InputError: an image file cannot be read.
        CalibrationError: no images, or images of different sizes.
    """
    if len(images) == 0:
        raise CalibrationError("no calibration images given")
    out: list[BoardDetection] = []
    for i, item in enumerate(images):
        gray, nm = _load(item, i)
        if names is not None:
            nm = names[i]
        det = board.detect(gray, name=nm, subpix_window=subpix_window)
        if out and det.image_size != out[0].image_size:
            raise CalibrationError(
                f"inconsistent image sizes: {out[0].name} is {out[0].image_size[0]}x"
                f"{out[0].image_size[1]} but {nm} is {det.image_size[0]}x{det.image_size[1]}")
        out.append(det)
    return out


# ------------------------------------------------------------------------------------------
# results
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ViewResult:
    """One calibration image: found or not, and its reprojection error.

    Attributes:
        name: image name.
        found: the board was detected (and used).
        error_px: RMS reprojection error over this view's corners (NaN when not used).
        n_points: corners used.
        rvec: (3,) board rotation (Rodrigues) in the camera frame, or None.
        tvec: (3,) board origin in the camera frame (m), or None.
        reason: why the image was not used.
    """

    name: str
    found: bool
    error_px: float = float("nan")
    n_points: int = 0
    rvec: np.ndarray | None = None
    tvec: np.ndarray | None = None
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "found": self.found,
                "error_px": None if not np.isfinite(self.error_px) else float(self.error_px),
                "n_points": self.n_points, "reason": self.reason}


@dataclass(frozen=True)
class MonoCalibration:
    """Result of :func:`calibrate_mono` (always a success; failures raise).

    Attributes:
        camera: the calibrated camera.
        rms_px: RMS reprojection error over all corners of all used views (cv2's value).
        views: one :class:`ViewResult` per input image, in order.
        std_intrinsics: standard deviations of (fx, fy, cx, cy, k1, k2, p1, p2, k3, ...).
        flags: cv2 calibration flags used.
        board: the target.
    """

    camera: PinholeCamera
    rms_px: float
    views: tuple[ViewResult, ...]
    std_intrinsics: np.ndarray = field(default_factory=lambda: np.zeros(0))
    flags: int = 0
    board: Board = field(default_factory=Board)

    def __bool__(self) -> bool:
        return True

    @property
    def used(self) -> list[ViewResult]:
        return [v for v in self.views if v.found]

    @property
    def failed(self) -> list[ViewResult]:
        """Images where the board was not found (with the reason)."""
        return [v for v in self.views if not v.found]

    @property
    def per_image_errors(self) -> dict[str, float]:
        return {v.name: v.error_px for v in self.views if v.found}

    def summary(self) -> dict[str, Any]:
        c = self.camera
        return {"camera": c.name, "image_size": [c.width, c.height], "rms_px": self.rms_px,
                "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "dist": c.dist.tolist(),
                "n_used": len(self.used), "n_failed": len(self.failed),
                "views": [v.to_dict() for v in self.views]}


@dataclass(frozen=True)
class StereoCalibration:
    """Result of :func:`calibrate_stereo`.

    Attributes:
        left: left camera (the reference, frame of the cloud).
        right: right camera.
        R: (3, 3) rotation, right_R_left (cv2.stereoCalibrate's R: X_right = R X_left + T).
        T: (3,) translation right_t_left (m).
        E: (3, 3) essential matrix.
        F: (3, 3) fundamental matrix.
        rms_px: RMS reprojection error over both cameras (cv2's value).
        views: per pair, errors of the left and right view (:class:`ViewResult` of the left
            image; the right error is in ``right_errors``).
        right_errors: per pair, RMS error of the right view (NaN when unused).
        left_mono: the left camera's own mono calibration (before the joint refinement).
        right_mono: the right camera's mono calibration.
    """

    left: PinholeCamera
    right: PinholeCamera
    R: np.ndarray
    T: np.ndarray
    E: np.ndarray
    F: np.ndarray
    rms_px: float
    views: tuple[ViewResult, ...]
    right_errors: tuple[float, ...]
    left_mono: MonoCalibration
    right_mono: MonoCalibration

    def __bool__(self) -> bool:
        return True

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.T))

    @property
    def right_T_left(self) -> np.ndarray:
        return make_transform(self.R, self.T)

    @property
    def left_T_right(self) -> np.ndarray:
        return invert_transform(self.right_T_left)

    @property
    def failed(self) -> list[ViewResult]:
        return [v for v in self.views if not v.found]

    def rectification(self, *, alpha: float = 0.0):
        """The :class:`~reclaim.geometry.stereo.StereoRectification` of this pair."""
        from .stereo import StereoRectification

        return StereoRectification.from_cameras(self.left, self.right, self.right_T_left, alpha=alpha)

    def to_rig(self, *, rgb_camera: str | None = None) -> Rig:
        """A :class:`Rig` with both cameras and the transform ``left_T_right``."""
        return Rig(cameras={self.left.name: self.left.camera, self.right.name: self.right.camera},
                   transforms=(Transform(parent=self.left.name, child=self.right.name,
                                         matrix=_orthonormal(self.left_T_right)),),
                   rgb_camera=rgb_camera or self.left.name, cloud_frame=self.left.name)

    def summary(self) -> dict[str, Any]:
        return {"left": self.left.name, "right": self.right.name, "rms_px": self.rms_px,
                "baseline_m": self.baseline_m, "T": self.T.tolist(),
                "R_deg": float(np.degrees(np.linalg.norm(cv2.Rodrigues(self.R)[0]))),
                "n_pairs": sum(v.found for v in self.views), "n_failed": len(self.failed),
                "left_rms_px": self.left_mono.rms_px, "right_rms_px": self.right_mono.rms_px,
                "views": [dict(v.to_dict(), right_error_px=None if not np.isfinite(e) else e)
                          for v, e in zip(self.views, self.right_errors, strict=True)]}


def _orthonormal(M: np.ndarray) -> np.ndarray:
    """Re-orthonormalise the rotation (SVD) so it passes strict rigidity checks."""
    U, _, Vt = np.linalg.svd(M[:3, :3])
    out = M.copy()
    out[:3, :3] = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return out


# ------------------------------------------------------------------------------------------
# calibration
# ------------------------------------------------------------------------------------------


def _flags(fix_aspect_ratio: bool, zero_tangent: bool, fix_k3: bool, rational: bool) -> int:
    f = 0
    if fix_aspect_ratio:
        f |= cv2.CALIB_FIX_ASPECT_RATIO
    if zero_tangent:
        f |= cv2.CALIB_ZERO_TANGENT_DIST
    if fix_k3:
        f |= cv2.CALIB_FIX_K3
    if rational:
        f |= cv2.CALIB_RATIONAL_MODEL
    return f


def calibrate_from_points(object_points: Sequence[np.ndarray], image_points: Sequence[np.ndarray],
                          image_size: tuple[int, int], *, names: Sequence[str] | None = None,
                          fix_aspect_ratio: bool = False, zero_tangent: bool = False,
                          fix_k3: bool = False, rational: bool = False, aspect_ratio: float = 1.0,
                          min_views: int = 3, camera_name: str = "camera",
                          board: Board | None = None) -> MonoCalibration:
    """Intrinsics and distortion from corner correspondences (cv2.calibrateCameraExtended).

    Args:
        object_points: per view, (N, 3) board points (m, z = 0).
        image_points: per view, (N, 2) pixels.
        image_size: (width, height).
        names: per view names.
        fix_aspect_ratio: keep fx / fy = ``aspect_ratio`` (OpenCV's sample uses this).
        zero_tangent: fix p1 = p2 = 0.
        fix_k3: fix k3 = 0.
        rational: the 8-coefficient rational model.
        aspect_ratio: fx / fy when fixed.
        min_views: fewest views accepted.
        camera_name: name of the camera (frame) in the result.
        board: the board, recorded in the result.

    Raises:
        CalibrationError: fewer than ``min_views`` views, or OpenCV fails.
    """
    names = list(names) if names is not None else [f"image_{i}" for i in range(len(image_points))]
    if len(object_points) != len(image_points) or len(names) != len(image_points):
        raise CalibrationError("object_points, image_points and names differ in length")
    if len(image_points) < min_views:
        raise CalibrationError(f"too few views: {len(image_points)} with the board found, "
                               f"need at least {min_views}")
    obj = [np.asarray(o, np.float32).reshape(-1, 1, 3) for o in object_points]
    img = [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in image_points]
    for o, p, n in zip(obj, img, names, strict=True):
        if len(o) != len(p) or len(o) < 4:
            raise CalibrationError(f"{n}: {len(o)} object points vs {len(p)} image points "
                                   f"(need the same number, at least 4)")
    flags = _flags(fix_aspect_ratio, zero_tangent, fix_k3, rational)
    K0 = np.eye(3)
    K0[0, 0] = aspect_ratio
    try:
        rms, K, dist, rvecs, tvecs, std_in, _, per_view = cv2.calibrateCameraExtended(
            obj, img, tuple(int(v) for v in image_size), K0, None, flags=flags,
            criteria=_CALIB_CRITERIA)
    except cv2.error as exc:
        raise CalibrationError(f"cv2.calibrateCamera failed: {str(exc).strip().splitlines()[-1]}") from exc
    if not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CalibrationError(f"calibration diverged: K = {K.tolist()}")
    cam = PinholeCamera(Camera(name=camera_name, K=K, dist=np.asarray(dist).ravel(),
                               width=int(image_size[0]), height=int(image_size[1])))
    views = tuple(ViewResult(n, True, float(e), len(p), np.asarray(r).ravel(), np.asarray(t).ravel())
                  for n, p, e, r, t in zip(names, img, np.asarray(per_view).ravel(), rvecs, tvecs,
                                           strict=True))
    return MonoCalibration(cam, float(rms), views, np.asarray(std_in).ravel(), flags,
                           board or Board())


def _merge_views(dets: Sequence[BoardDetection], used: MonoCalibration) -> tuple[ViewResult, ...]:
    by_name = {v.name: v for v in used.views}
    return tuple(by_name[d.name] if d.found else ViewResult(d.name, False, reason=d.reason)
                 for d in dets)


def calibrate_mono(images: Sequence[ImageLike], *, board: Board | None = None,
                   fix_aspect_ratio: bool = False, zero_tangent: bool = False, fix_k3: bool = False,
                   rational: bool = False, subpix_window: int = 11, min_images: int = 3,
                   camera_name: str = "camera") -> MonoCalibration:
    """Calibrate one camera from images of a board.

    Args:
        images: image paths (read in grey) or arrays.
        board: the target; default a 9x6 chessboard of 25 mm squares.
        fix_aspect_ratio: keep fx = fy.
        zero_tangent: fix p1 = p2 = 0.
        fix_k3: fix k3 = 0.
        rational: the 8-coefficient rational model.
        subpix_window: cornerSubPix window half-size (px).
        min_images: fewest images with the board found.
        camera_name: frame name of the camera.

    Returns:
        A :class:`MonoCalibration`; images without a board are in ``.failed``.

    Raises:
        CalibrationError: no images, fewer than ``min_images`` boards found (the message names
            the images that failed), or images of different sizes.
        InputError: an image cannot be read.
    """
    board = board or Board()
    dets = detect_boards(images, board=board, subpix_window=subpix_window)
    ok = [d for d in dets if d.found]
    if len(ok) < min_images:
        bad = ", ".join(f"{d.name} ({d.reason})" for d in dets if not d.found)
        raise CalibrationError(f"board found in {len(ok)} of {len(dets)} images, need at least "
                               f"{min_images}" + (f"; not found in: {bad}" if bad else ""))
    res = calibrate_from_points([d.object_points for d in ok], [d.image_points for d in ok],
                                ok[0].image_size, names=[d.name for d in ok],
                                fix_aspect_ratio=fix_aspect_ratio, zero_tangent=zero_tangent,
                                fix_k3=fix_k3, rational=rational, min_views=min_images,
                                camera_name=camera_name, board=board)
    return MonoCalibration(res.camera, res.rms_px, _merge_views(dets, res), res.std_intrinsics,
                           res.flags, board)


def calibrate_stereo(left_images: Sequence[ImageLike], right_images: Sequence[ImageLike], *,
                     board: Board | None = None, fix_aspect_ratio: bool = False,
                     zero_tangent: bool = False, fix_k3: bool = False, rational: bool = False,
                     fix_intrinsic: bool = False, subpix_window: int = 11, min_pairs: int = 3,
                     names: tuple[str, str] = ("stereo", "stereo_right")) -> StereoCalibration:
    """Calibrate a stereo pair from simultaneous images of a board.

    Each camera is first calibrated alone on all its images; cv2.stereoCalibrate then finds
    R, T (and refines the intrinsics unless ``fix_intrinsic``) on the pairs where both views
    show the board.

    Args:
        left_images: left images (paths or arrays), in pair order.
        right_images: right images, same length and order.
        board: the target; default a 9x6 chessboard of 25 mm squares.
        fix_aspect_ratio: keep fx = fy in both cameras.
        zero_tangent: fix p1 = p2 = 0.
        fix_k3: fix k3 = 0.
        rational: the 8-coefficient rational model.
        fix_intrinsic: keep the mono intrinsics and only solve R, T.
        subpix_window: cornerSubPix window half-size (px).
        min_pairs: fewest pairs with the board in both views.
        names: frame names of the left and right cameras.

    Raises:
        CalibrationError: lists of different length, too few pairs, different image sizes.
    """
    board = board or Board()
    if len(left_images) != len(right_images):
        raise CalibrationError(f"stereo: {len(left_images)} left images but {len(right_images)} right")
    ldet = detect_boards(left_images, board=board, subpix_window=subpix_window)
    rdet = detect_boards(right_images, board=board, subpix_window=subpix_window)
    if ldet[0].image_size != rdet[0].image_size:
        raise CalibrationError(f"inconsistent image sizes: left images are {ldet[0].image_size} "
                               f"but right images are {rdet[0].image_size}")
    kw = {"fix_aspect_ratio": fix_aspect_ratio, "zero_tangent": zero_tangent, "fix_k3": fix_k3,
          "rational": rational}
    pairs = []
    for dl, dr in zip(ldet, rdet, strict=True):
        if dl.found and dr.found:
            if board.kind == "charuco":  # keep the corners both views saw
                common = _common_corners(dl, dr)
                if common is None:
                    continue
                pairs.append(common)
            else:
                pairs.append((dl.object_points, dl.image_points, dr.image_points, dl.name))
    if len(pairs) < min_pairs:
        bad = ", ".join(f"{dl.name}/{dr.name}" for dl, dr in zip(ldet, rdet, strict=True)
                        if not (dl.found and dr.found))
        raise CalibrationError(f"board found in both views of {len(pairs)} of {len(ldet)} pairs, "
                               f"need at least {min_pairs}" + (f"; missing in: {bad}" if bad else ""))
    lmono = _mono_from(ldet, board, names[0], min_pairs, kw)
    rmono = _mono_from(rdet, board, names[1], min_pairs, kw)
    obj = [np.asarray(p[0], np.float32).reshape(-1, 1, 3) for p in pairs]
    il = [np.asarray(p[1], np.float32).reshape(-1, 1, 2) for p in pairs]
    ir = [np.asarray(p[2], np.float32).reshape(-1, 1, 2) for p in pairs]
    flags = _flags(**kw) | (cv2.CALIB_FIX_INTRINSIC if fix_intrinsic else cv2.CALIB_USE_INTRINSIC_GUESS)
    size = ldet[0].image_size
    try:
        out = cv2.stereoCalibrateExtended(
            obj, il, ir, lmono.camera.K.copy(), lmono.camera.dist.copy(), rmono.camera.K.copy(),
            rmono.camera.dist.copy(), size, None, None, flags=flags, criteria=_CALIB_CRITERIA)
    except cv2.error as exc:
        raise CalibrationError(f"cv2.stereoCalibrate failed: {str(exc).strip().splitlines()[-1]}") from exc
    rms, K1, D1, K2, D2, R, T, E, F, _, _, per_view = out
    if not np.isfinite(T).all() or np.linalg.norm(T) <= 0:
        raise CalibrationError(f"stereo calibration diverged: T = {np.ravel(T).tolist()}")
    left = PinholeCamera(Camera(name=names[0], K=K1, dist=np.ravel(D1), width=size[0], height=size[1]))
    right = PinholeCamera(Camera(name=names[1], K=K2, dist=np.ravel(D2), width=size[0], height=size[1]))
    pv = {p[3]: e for p, e in zip(pairs, np.asarray(per_view).reshape(-1, 2), strict=True)}
    views, rerr = [], []
    for dl, dr in zip(ldet, rdet, strict=True):
        if dl.name in pv:
            e = pv[dl.name]
            views.append(ViewResult(dl.name, True, float(e[0]), len(dl.image_points)))
            rerr.append(float(e[1]))
        else:
            why = dl.reason or dr.reason or "too few common ChArUco corners"
            views.append(ViewResult(dl.name, False, reason=f"{why} ({dr.name})" if dr.reason else why))
            rerr.append(float("nan"))
    return StereoCalibration(left, right, np.asarray(R, np.float64), np.asarray(T, np.float64).ravel(),
                             np.asarray(E), np.asarray(F), float(rms), tuple(views), tuple(rerr),
                             lmono, rmono)


def _mono_from(dets: list[BoardDetection], board: Board, name: str, min_views: int,
               kw: dict[str, bool]) -> MonoCalibration:
    ok = [d for d in dets if d.found]
    res = calibrate_from_points([d.object_points for d in ok], [d.image_points for d in ok],
                                ok[0].image_size, names=[d.name for d in ok], min_views=min_views,
                                camera_name=name, board=board, **kw)
    return MonoCalibration(res.camera, res.rms_px, _merge_views(dets, res), res.std_intrinsics,
                           res.flags, board)


def _common_corners(dl: BoardDetection, dr: BoardDetection):
    _, li, ri = np.intersect1d(dl.ids, dr.ids, return_indices=True)
    if len(li) < 6:
        return None
    return dl.object_points[li], dl.image_points[li], dr.image_points[ri], dl.name
