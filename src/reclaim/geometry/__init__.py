"""Geometry: cameras, calibration, frames, pixel projection and stereo depth.

* :mod:`.camera` — :class:`PinholeCamera` (project, unproject, undistort, rays, planes).
* :mod:`.calibrate` — chessboard / ChArUco mono and stereo calibration.
* :mod:`.frames` — :class:`FrameGraph` of rigid transforms and table-angle joints (like tf).
* :mod:`.project` — pixel -> world -> other camera, :func:`project_scene`.
* :mod:`.check` — the ruler check of the six transformations.
* :mod:`.stereo` — rectification, SGBM disparity, disparity to cloud.
* :mod:`.synthetic` — rendered calibration boards with exact ground truth.
"""

from .calibrate import (
    Board,
    BoardDetection,
    MonoCalibration,
    StereoCalibration,
    ViewResult,
    calibrate_from_points,
    calibrate_mono,
    calibrate_stereo,
    detect_boards,
)
from .camera import PinholeCamera
from .check import RulerCheck, RulerPoints, read_ruler_points, ruler_check
from .frames import FrameGraph, Joint, check_rigid, invert_transform, make_transform, rotation_about
from .project import Lifted, Projector, project_scene
from .stereo import (
    OPENCV_SAMPLE_SGBM,
    StereoRectification,
    bad_pixel_rate,
    compute_disparity,
    disparity_to_cloud,
    sgbm_matcher,
)

__all__ = [
    "Board", "BoardDetection", "MonoCalibration", "StereoCalibration", "ViewResult",
    "calibrate_from_points", "calibrate_mono", "calibrate_stereo", "detect_boards",
    "PinholeCamera",
    "RulerCheck", "RulerPoints", "read_ruler_points", "ruler_check",
    "FrameGraph", "Joint", "check_rigid", "invert_transform", "make_transform", "rotation_about",
    "Lifted", "Projector", "project_scene",
    "OPENCV_SAMPLE_SGBM", "StereoRectification", "bad_pixel_rate", "compute_disparity",
    "disparity_to_cloud", "sgbm_matcher",
]
