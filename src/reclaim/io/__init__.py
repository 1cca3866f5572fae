"""File formats: every reader returns the scene model's types.

    images       read_image, read_depth, write_image            PNG, JPEG, TIFF (8/16-bit)
    clouds       read_cloud, write_ply, write_pcd, depth_to_cloud PLY, PCD (ascii/binary/LZF), NPY
    calibration  read_calibration, write_opencv_yaml, write_camera_info  OpenCV YAML, ROS camera_info
    annotations  read_coco, write_coco, read_via, write_via      COCO instances, VIA 2.x

Names are loaded lazily, so ``import reclaim.io`` costs nothing until a reader is used.
"""

from __future__ import annotations

from .._lazy import attach

_WHERE = {
    "read_image": "images", "read_depth": "images", "write_image": "images", "describe_image": "images",
    "read_cloud": "clouds", "write_ply": "clouds", "write_pcd": "clouds", "write_cloud": "clouds",
    "depth_to_cloud": "clouds", "describe_cloud": "clouds", "read_cloud_arrays": "clouds",
    "read_cloud_bytes": "clouds", "encode_ply": "clouds", "encode_pcd": "clouds",
    "read_calibration": "calibration", "write_opencv_yaml": "calibration",
    "write_camera_info": "calibration", "describe_calibration": "calibration",
    "read_image_size": "images", "image_format": "images",
    "CocoDataset": "annotations", "read_coco_json": "annotations", "coco_json": "annotations",
    "read_via_json": "annotations", "via_json": "annotations", "read_label_studio": "annotations",
    "read_label_studio_json": "annotations", "read_annotations": "annotations",
    "detect_format": "annotations", "mask_to_polygons": "annotations", "polygons_to_mask": "annotations",
    "read_coco": "annotations", "write_coco": "annotations", "read_via": "annotations",
    "write_via": "annotations", "describe_annotations": "annotations",
    "atomic_write": "_atomic", "atomic_path": "_atomic",
}

__getattr__, __dir__, __all__ = attach(__name__, _WHERE)
