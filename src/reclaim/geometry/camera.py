"""A pinhole camera with OpenCV's distortion model: project, unproject, undistort, rays.

:class:`PinholeCamera` wraps the stored intrinsics (:class:`reclaim.scene.Camera`) and adds
the operations, all vectorised over ``(N, 2)`` pixels or ``(N, 3)`` points:

    >>> import numpy as np
    >>> cam = PinholeCamera.from_params(500.0, 500.0, 320.0, 240.0, width=640, height=480)
    >>> cam.project(np.array([[0.1, -0.05, 1.0]]))
    array([[370., 215.]])
    >>> cam.unproject(np.array([[370.0, 215.0]]), 1.0)
    array([[ 0.1 , -0.05,  1.  ]])

Conventions: pixels are (x, y), x right, y down, with OpenCV's origin (the centre of the
top-left pixel is (0, 0)); 3-D points are metres in the camera's optical frame (z forward,
x right, y down); depth means the z coordinate (as depth maps store it), not the range.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ..errors import CalibrationError, InputError, ShapeError
from ..scene import Camera

__all__ = ["PinholeCamera", "as_points"]

#: iterate the inverse distortion until it converges (OpenCV's default is a fixed 5 steps)
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)


def as_points(value: Any, name: str, dim: int) -> np.ndarray:
    """``value`` as a float64 ``(N, dim)`` array; a single point of shape ``(dim,)`` gives N = 1."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, f"(N, {dim}) numbers", type(value).__name__) from exc
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None, :]
    if arr.size == 0:
        return np.zeros((0, dim))
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ShapeError(name, f"(N, {dim}) array", arr.shape)
    return arr


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """Pinhole intrinsics plus OpenCV distortion, built around a stored :class:`Camera`.

    Attributes:
        camera: the stored intrinsics (name, K (3, 3) with skew in K[0, 1], dist (k1, k2, p1,
            p2, k3[, ...]) in OpenCV order, width, height).
    """

    camera: Camera
    _K_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise InputError(f"PinholeCamera: expected a reclaim.scene.Camera, found "
                             f"{type(self.camera).__name__}")
        K = self.camera.K
        if not np.allclose(K[2], [0, 0, 1]) or abs(K[1, 0]) > 1e-12:
            raise CalibrationError(f"camera {self.camera.name!r}: K must be upper triangular with "
                                   f"last row [0 0 1], found {K.tolist()}")
        object.__setattr__(self, "_K_inv", np.linalg.inv(K))

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_camera(cls, camera: Camera) -> PinholeCamera:
        """Wrap stored intrinsics."""
        return cls(camera)

    @classmethod
    def from_params(cls, fx: float, fy: float, cx: float, cy: float, *, skew: float = 0.0,
                    dist: Any = (0.0, 0.0, 0.0, 0.0, 0.0), width: int = 0, height: int = 0,
                    name: str = "camera") -> PinholeCamera:
        """Build from focal lengths (px), principal point (px), skew and distortion.

        Args:
            fx: focal length along x in pixels.
            fy: focal length along y in pixels.
            cx: principal point x in pixels.
            cy: principal point y in pixels.
            skew: K[0, 1].
            dist: (k1, k2, p1, p2, k3[, k4, k5, k6, ...]) in OpenCV order.
            width: image width in pixels.
            height: image height in pixels.
            name: frame name of the camera.
        """
        K = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)
        return cls(Camera(name=name, K=K, dist=np.asarray(dist, dtype=np.float64), width=width,
                          height=height))

    def to_camera(self) -> Camera:
        """The stored intrinsics."""
        return self.camera

    # -- parameters -----------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.camera.name

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the usual name
        return self.camera.K

    @property
    def dist(self) -> np.ndarray:
        return self.camera.dist

    @property
    def width(self) -> int:
        return self.camera.width

    @property
    def height(self) -> int:
        return self.camera.height

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height), the order OpenCV takes."""
        return self.camera.width, self.camera.height

    @property
    def fx(self) -> float:
        return self.camera.fx

    @property
    def fy(self) -> float:
        return self.camera.fy

    @property
    def cx(self) -> float:
        return self.camera.cx

    @property
    def cy(self) -> float:
        return self.camera.cy

    @property
    def skew(self) -> float:
        return float(self.camera.K[0, 1])

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.camera.dist != 0))

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view in degrees (pinhole part only)."""
        return (float(np.degrees(2 * np.arctan2(self.width / 2, self.fx))),
                float(np.degrees(2 * np.arctan2(self.height / 2, self.fy))))

    def scaled(self, factor: float, *, name: str | None = None) -> PinholeCamera:
        """The same camera for an image resized by ``factor`` (pixel-corner convention)."""
        if not factor > 0:
            raise InputError(f"PinholeCamera.scaled: factor must be > 0, found {factor}")
        K = self.K.copy()
        K[:2, :2] *= factor
        K[:2, 2] = (K[:2, 2] + 0.5) * factor - 0.5
        return PinholeCamera(Camera(name=name or self.name, K=K, dist=self.dist,
                                    width=round(self.width * factor),
                                    height=round(self.height * factor)))

    # -- normalised coordinates -----------------------------------------------------------
    def _to_pixels(self, xy_norm: np.ndarray) -> np.ndarray:
        K = self.K
        return np.column_stack([K[0, 0] * xy_norm[:, 0] + K[0, 1] * xy_norm[:, 1] + K[0, 2],
                                K[1, 1] * xy_norm[:, 1] + K[1, 2]])

    def _from_pixels(self, uv: np.ndarray) -> np.ndarray:
        Ki = self._K_inv
        return np.column_stack([Ki[0, 0] * uv[:, 0] + Ki[0, 1] * uv[:, 1] + Ki[0, 2],
                                Ki[1, 1] * uv[:, 1] + Ki[1, 2]])

    def normalize(self, pixels: Any, *, undistort: bool = True) -> np.ndarray:
        """Ideal normalised image coordinates (x/z, y/z) of pixels.

        Args:
            pixels: (N, 2) pixel coordinates in the (distorted) image.
            undistort: remove the lens distortion (iterated to convergence).

        Returns:
            (N, 2) float64 normalised coordinates.
        """
        uv = as_points(pixels, "pixels", 2)
        xy = self._from_pixels(uv)
        if undistort and self.has_distortion and len(xy):
            xy = cv2.undistortPoints(np.ascontiguousarray(xy.reshape(-1, 1, 2)), np.eye(3),
                                     self.dist, None, None, None, _UNDISTORT_CRITERIA).reshape(-1, 2)
        return xy

    # -- projection -----------------------------------------------------------------------
    def project(self, points: Any, *, distort: bool = True) -> np.ndarray:
        """Pixels of 3-D points given in the camera frame.

        Args:
            points: (N, 3) points in metres, camera optical frame.
            distort: apply the lens distortion (cv2.projectPoints); False gives the ideal
                pinhole image.

        Returns:
            (N, 2) float64 pixels; NaN for points on or behind the image plane (z <= 0).
        """
        P = as_points(points, "points", 3)
        out = np.full((len(P), 2), np.nan)
        front = P[:, 2] > 0
        if not front.any():
            return out
        Pf = P[front]
        if distort and self.has_distortion:
            xy, _ = cv2.projectPoints(np.ascontiguousarray(Pf.reshape(-1, 1, 3)), np.zeros(3),
                                      np.zeros(3), np.eye(3), self.dist)
            xy = xy.reshape(-1, 2)
        else:
            xy = Pf[:, :2] / Pf[:, 2:3]
        out[front] = self._to_pixels(xy)
        return out

    def unproject(self, pixels: Any, depth: Any, *, undistort: bool = True) -> np.ndarray:
        """3-D points (camera frame) of pixels at a given depth (z, metres).

        Args:
            pixels: (N, 2) pixel coordinates.
            depth: z of each point, scalar or (N,); NaN or <= 0 gives a NaN point.
            undistort: remove lens distortion first.

        Returns:
            (N, 3) float64 points in metres.
        """
        xy = self.normalize(pixels, undistort=undistort)
        z = np.broadcast_to(np.asarray(depth, dtype=np.float64), (len(xy),)).copy() \
            if np.ndim(depth) == 0 else np.asarray(depth, dtype=np.float64).ravel()
        if z.shape != (len(xy),):
            raise ShapeError("depth", f"a scalar or ({len(xy)},) values", np.shape(depth))
        z = np.where(z > 0, z, np.nan)
        return np.column_stack([xy * z[:, None], z])

    def rays(self, pixels: Any, *, undistort: bool = True) -> np.ndarray:
        """Unit direction (camera frame) of the ray through each pixel.

        Args:
            pixels: (N, 2) pixel coordinates.
            undistort: remove lens distortion first.

        Returns:
            (N, 3) float64 unit vectors with z > 0.
        """
        xy = self.normalize(pixels, undistort=undistort)
        d = np.column_stack([xy, np.ones(len(xy))])
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def intersect_plane(self, pixels: Any, normal: Any, point: Any, *,
                        undistort: bool = True) -> np.ndarray:
        """Where the rays of pixels meet a plane (e.g. the table), in the camera frame.

        Args:
            pixels: (N, 2) pixel coordinates.
            normal: (3,) plane normal in the camera frame.
            point: (3,) a point of the plane in the camera frame (m).
            undistort: remove lens distortion first.

        Returns:
            (N, 3) points in metres; NaN where a ray is parallel to the plane or meets it
            behind the camera.
        """
        n = np.asarray(normal, dtype=np.float64).reshape(3)
        p0 = np.asarray(point, dtype=np.float64).reshape(3)
        if not np.linalg.norm(n) > 0:
            raise InputError(f"intersect_plane: the plane normal must be non-zero, found {n.tolist()}")
        d = self.rays(pixels, undistort=undistort)
        denom = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (p0 @ n) / denom
        t = np.where((np.abs(denom) > 1e-12) & (t > 0), t, np.nan)
        return d * t[:, None]

    # -- undistortion ---------------------------------------------------------------------
    def undistort_points(self, pixels: Any) -> np.ndarray:
        """Pixels of the distortion-free image with the same K (the inverse of the lens).

        Args:
            pixels: (N, 2) pixels of the distorted (raw) image.

        Returns:
            (N, 2) float64 pixels of the ideal pinhole image.
        """
        return self._to_pixels(self.normalize(pixels, undistort=True))

    def distort_points(self, pixels: Any) -> np.ndarray:
        """Inverse of :meth:`undistort_points`: ideal pinhole pixels to raw image pixels."""
        xy = self.normalize(pixels, undistort=False)
        return self.project(np.column_stack([xy, np.ones(len(xy))]))

    def undistortion_maps(self, *, alpha: float = 0.0) -> tuple[np.ndarray, np.ndarray, PinholeCamera]:
        """Remap tables from the raw image to an undistorted one and the camera of the latter.

        Args:
            alpha: 0 keeps only valid pixels, 1 keeps every source pixel
                (cv2.getOptimalNewCameraMatrix).

        Returns:
            (map1, map2, camera) for cv2.remap, with the new pinhole camera (no distortion).
        """
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(f"camera {self.name!r}: image size unknown ({self.width}x{self.height})")
        size = self.image_size
        if self.has_distortion:
            newK, _ = cv2.getOptimalNewCameraMatrix(self.K, self.dist, size, alpha, size)
        else:
            newK = self.K.copy()
        m1, m2 = cv2.initUndistortRectifyMap(self.K, self.dist, None, newK, size, cv2.CV_16SC2)
        cam = PinholeCamera(Camera(name=self.name, K=newK, dist=np.zeros(5), width=self.width,
                                   height=self.height))
        return m1, m2, cam

    def undistort_image(self, image: np.ndarray, *, alpha: float = 0.0,
                        interpolation: int = cv2.INTER_LINEAR) -> tuple[np.ndarray, PinholeCamera]:
        """Undistort an image of this camera.

        Args:
            image: (H, W) or (H, W, C) image of size (height, width).
            alpha: see :meth:`undistortion_maps`.
            interpolation: cv2 interpolation flag.

        Returns:
            The undistorted image and the distortion-free camera that sees it.
        """
        img = np.asarray(image)
        if img.ndim not in (2, 3) or img.shape[:2] != (self.height, self.width):
            raise ShapeError("image", f"an image of {self.height}x{self.width} (camera "
                             f"{self.name!r})", img.shape)
        m1, m2, cam = self.undistortion_maps(alpha=alpha)
        return cv2.remap(img, m1, m2, interpolation), cam

    # -- misc -----------------------------------------------------------------------------
    def in_image(self, pixels: Any) -> np.ndarray:
        """(N,) bool: pixels inside the image (finite, 0 <= x < width, 0 <= y < height)."""
        uv = as_points(pixels, "pixels", 2)
        with np.errstate(invalid="ignore"):
            return (np.isfinite(uv).all(axis=1) & (uv[:, 0] >= -0.5) & (uv[:, 1] >= -0.5)
                    & (uv[:, 0] < self.width - 0.5) & (uv[:, 1] < self.height - 0.5))

    def __repr__(self) -> str:
        return (f"PinholeCamera({self.name!r}, {self.width}x{self.height}, fx={self.fx:.2f}, "
                f"fy={self.fy:.2f}, cx={self.cx:.2f}, cy={self.cy:.2f}, "
                f"dist={np.round(self.dist[:5], 5).tolist()})")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PinholeCamera):
            return NotImplemented
        return self.camera == other.camera

    __hash__ = None  # type: ignore[assignment]
