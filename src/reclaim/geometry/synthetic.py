"""Rendered calibration targets with exact ground truth (for tests, benchmarks and synth).

* :func:`render_chessboard` projects a chessboard's squares through a known camera (lens
  distortion included; edges subdivided so they bend as a real lens bends them), fills them
  with cv2.fillPoly at ``supersample`` times the resolution and averages down (anti-aliasing),
  then adds noise.
* :func:`render_charuco` renders a ChArUco board by inverse mapping (each pixel's ray meets
  the board plane, the board image is sampled there).
* :func:`random_board_poses` draws board poses that keep the whole board in view.

Poses are ``cam_T_board`` (4, 4): board coordinates (m, z = 0 on the board, x along the
columns) into the camera frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InputError
from .calibrate import Board
from .camera import PinholeCamera
from .frames import make_transform, rotation_about

__all__ = ["render_chessboard", "render_charuco", "random_board_poses", "board_outline", "thesis_rig"]


def board_outline(board: Board) -> np.ndarray:
    """(4, 3) corners of the printed area (board frame, m), white margin included."""
    s = board.square_m
    if board.kind == "charuco":
        x0, y0, x1, y1 = -0.5 * s, -0.5 * s, (board.cols + 0.5) * s, (board.rows + 0.5) * s
    else:
        x0, y0, x1, y1 = -2 * s, -2 * s, (board.cols + 1) * s, (board.rows + 1) * s
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=np.float64)


def random_board_poses(camera: PinholeCamera, board: Board, n: int, *, rng: np.random.Generator,
                       distance_m: tuple[float, float] = (0.35, 0.7), max_tilt_deg: float = 40.0,
                       margin_px: float = 10.0, max_tries: int = 10000) -> list[np.ndarray]:
    """``n`` poses ``cam_T_board`` with the whole printed board inside the image.

    Raises:
        InputError: no pose fits after ``max_tries`` draws (board too large for the view).
    """
    outline = board_outline(board)
    centre = outline.mean(axis=0)
    poses: list[np.ndarray] = []
    for _ in range(max_tries):
        if len(poses) == n:
            break
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        tilt = rng.uniform(0, max_tilt_deg)
        spin = rng.uniform(-30, 30)
        R = rotation_about(axis, tilt)[:3, :3] @ rotation_about((0, 0, 1), spin)[:3, :3]
        z = rng.uniform(*distance_m)
        half = np.array([camera.width / camera.fx, camera.height / camera.fy]) * z / 2
        xy = rng.uniform(-0.6, 0.6, size=2) * half
        t = np.array([xy[0], xy[1], z]) - R @ centre
        M = make_transform(R, t)
        P = outline @ M[:3, :3].T + M[:3, 3]
        if (P[:, 2] <= 0.05).any():
            continue
        # the printed side faces the camera: the board's z axis points away from it
        if (M[:3, :3] @ np.array([0, 0, 1.0])) @ (-(M[:3, :3] @ centre + M[:3, 3])) >= 0:
            continue
        uv = camera.project(P)
        ok = (np.isfinite(uv).all() and uv[:, 0].min() > margin_px and uv[:, 1].min() > margin_px
              and uv[:, 0].max() < camera.width - 1 - margin_px
              and uv[:, 1].max() < camera.height - 1 - margin_px)
        if ok:
            poses.append(M)
    if len(poses) < n:
        raise InputError(f"random_board_poses: found {len(poses)} of {n} poses with the board in view")
    return poses


def _finish(img_ss: np.ndarray, factor: int, rng: np.random.Generator, noise_sigma: float,
            blur_sigma: float) -> np.ndarray:
    h, w = img_ss.shape[0] // factor, img_ss.shape[1] // factor
    img = cv2.resize(img_ss, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32)
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape).astype(np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def render_chessboard(camera: PinholeCamera, cam_T_board: np.ndarray, board: Board, *,
                      rng: np.random.Generator, supersample: int = 4, noise_sigma: float = 2.0,
                      blur_sigma: float = 0.0, background: int = 90, black: int = 25,
                      white: int = 230, subdivide: int = 8) -> np.ndarray:
    """A grey (H, W) uint8 image of a chessboard seen by ``camera`` at pose ``cam_T_board``.

    Args:
        camera: the camera (its distortion is applied).
        cam_T_board: (4, 4) board pose in the camera frame.
        board: a chessboard (``cols`` x ``rows`` inner corners, white margin of one square).
        rng: noise generator.
        supersample: render at this many times the resolution, then average down.
        noise_sigma: Gaussian noise (grey levels).
        blur_sigma: optional Gaussian blur (px) before the noise.
        background: grey level outside the board.
        black: grey level of the dark squares.
        white: grey level of the light squares.
        subdivide: points per square edge (so that distorted edges bend).
    """
    if board.kind != "chessboard":
        raise InputError("render_chessboard: use render_charuco for ChArUco boards")
    f = int(supersample)
    cam = camera.scaled(f)
    s = board.square_m
    img = np.full((cam.height, cam.width), background, np.uint8)
    shift = 4
    t = np.linspace(0.0, 1.0, subdivide + 1)[:-1]

    def polys(x0, y0, x1, y1):
        # (M, 4 * subdivide, 3) outlines of axis-aligned rectangles, edges subdivided
        x0, y0, x1, y1 = (np.asarray(v, np.float64)[:, None] for v in (x0, y0, x1, y1))
        xs = np.concatenate([x0 + (x1 - x0) * t, np.broadcast_to(x1, (len(x0), len(t))),
                             x1 - (x1 - x0) * t, np.broadcast_to(x0, (len(x0), len(t)))], axis=1)
        ys = np.concatenate([np.broadcast_to(y0, (len(x0), len(t))), y0 + (y1 - y0) * t,
                             np.broadcast_to(y1, (len(x0), len(t))), y1 - (y1 - y0) * t], axis=1)
        return np.stack([xs, ys, np.zeros_like(xs)], axis=-1)

    def draw(P, value):
        shape = P.shape
        Pc = P.reshape(-1, 3) @ cam_T_board[:3, :3].T + cam_T_board[:3, 3]
        uv = cam.project(Pc).reshape(shape[0], shape[1], 2)
        if not np.isfinite(uv).all():
            raise InputError("render_chessboard: part of the board is behind the camera")
        pts = np.rint(uv * (1 << shift)).astype(np.int32)
        cv2.fillPoly(img, list(pts), int(value), lineType=cv2.LINE_8, shift=shift)

    o = board_outline(board)
    draw(polys([o[0, 0]], [o[0, 1]], [o[2, 0]], [o[2, 1]]), white)
    i, j = np.meshgrid(np.arange(-1, board.cols), np.arange(-1, board.rows))
    dark = ((i + j) % 2 == 0).ravel()
    i, j = i.ravel()[dark], j.ravel()[dark]
    draw(polys(i * s, j * s, (i + 1) * s, (j + 1) * s), black)
    return _finish(img, f, rng, noise_sigma, blur_sigma)


def render_charuco(camera: PinholeCamera, cam_T_board: np.ndarray, board: Board, *,
                   rng: np.random.Generator, supersample: int = 2, noise_sigma: float = 2.0,
                   background: int = 90, px_per_square: int = 120) -> np.ndarray:
    """A grey (H, W) uint8 image of a ChArUco board (inverse mapping through the lens).

    Args:
        camera: the camera (its distortion is applied).
        cam_T_board: (4, 4) board pose in the camera frame.
        board: a ChArUco board.
        rng: noise generator.
        supersample: render at this many times the resolution, then average down.
        noise_sigma: Gaussian noise (grey levels).
        background: grey level outside the board.
        px_per_square: resolution of the board texture.
    """
    if board.kind != "charuco":
        raise InputError("render_charuco: the board is not a ChArUco board")
    margin = px_per_square // 2
    tex = board.charuco_image(px_per_square, margin_px=margin)
    f = int(supersample)
    cam = camera.scaled(f)
    # the map is smooth: trace rays on a coarse grid and interpolate bilinearly
    step = 4
    gy = np.arange(0, cam.height + step, step, dtype=np.float64)
    gx = np.arange(0, cam.width + step, step, dtype=np.float64)
    xs, ys = np.meshgrid(gx, gy)
    uv = np.column_stack([xs.ravel(), ys.ravel()])
    R, tvec = cam_T_board[:3, :3], cam_T_board[:3, 3]
    hit = cam.intersect_plane(uv, R[:, 2], tvec)
    B = (hit - tvec) @ R  # board coordinates (m)
    scale = px_per_square / board.square_m
    coarse_x = np.nan_to_num(B[:, 0] * scale + margin - 0.5, nan=-1e6).reshape(xs.shape)
    coarse_y = np.nan_to_num(B[:, 1] * scale + margin - 0.5, nan=-1e6).reshape(xs.shape)
    from scipy.ndimage import map_coordinates

    fy, fx = np.mgrid[0:cam.height, 0:cam.width].astype(np.float64) / step
    mx = map_coordinates(coarse_x, [fy, fx], order=1).astype(np.float32)
    my = map_coordinates(coarse_y, [fy, fx], order=1).astype(np.float32)
    img = cv2.remap(tex, mx, my, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    return _finish(img, f, rng, noise_sigma, 0.0)


def thesis_rig(*, mono_height_m: float = 0.35, stereo_distance_m: float = 0.35,
               stereo_angle_deg: float = 45.0, baseline_m: float = 0.06,
               mono_size: tuple[int, int] = (4608, 3288), mono_fx: float = 4000.0,
               stereo_size: tuple[int, int] = (1280, 720), stereo_fx: float = 1000.0,
               mono_dist: tuple[float, ...] = (-0.08, 0.05, 0.0005, -0.0003, 0.0),
               stereo_dist: tuple[float, ...] = (-0.05, 0.02, 0.0, 0.0, 0.0)):
    """A rig laid out as in the thesis, with exact transforms.

    ``world`` has z up from the table centre; the table turns about the world x axis (joint
    ``world -> table``, 0 deg = flat); the monocular camera looks straight down from
    ``mono_height_m``; the stereo pair looks at the table centre along the table normal when
    the table is at ``stereo_angle_deg``, from ``stereo_distance_m``; the right camera is
    ``baseline_m`` to the left camera's +x.

    Returns:
        ``(rig, joints)`` for :meth:`FrameGraph.from_rig` / :func:`write_opencv_yaml`.
    """
    from ..scene import Camera, Rig, Transform
    from .frames import Joint

    def cam(name, size, fx, dist):
        w, h = size
        return Camera(name=name, K=np.array([[fx, 0, w / 2 - 0.5 + 3.0], [0, fx * 1.0005, h / 2 - 0.5 - 2.0],
                                             [0, 0, 1.0]]), dist=np.asarray(dist), width=w, height=h)

    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # camera axes as world columns
    world_T_mono = make_transform(down, (0.0, 0.0, mono_height_m))
    n = rotation_about((1, 0, 0), stereo_angle_deg)[:3, :3] @ np.array([0, 0, 1.0])
    z = -n
    x = np.array([1.0, 0, 0])
    y = np.cross(z, x)
    world_T_stereo = make_transform(np.column_stack([x, y, z]), stereo_distance_m * n)
    left_T_right = make_transform(None, (baseline_m, 0.0, 0.0))
    joint = Joint("world", "table", np.eye(4), axis=(1.0, 0, 0), origin=(0.0, 0, 0))
    rig = Rig(cameras={"monocular": cam("monocular", mono_size, mono_fx, mono_dist),
                       "stereo": cam("stereo", stereo_size, stereo_fx, stereo_dist),
                       "stereo_right": cam("stereo_right", stereo_size, stereo_fx, stereo_dist)},
              transforms=(joint.to_transform(),
                          Transform(parent="world", child="monocular", matrix=world_T_mono),
                          Transform(parent="world", child="stereo", matrix=world_T_stereo),
                          Transform(parent="stereo", child="stereo_right", matrix=left_T_right)),
              rgb_camera="monocular", cloud_frame="stereo")
    return rig, (joint,)
