"""Camera calibration and the camera model every other package uses.

``Camera`` (K, distortion, image size) with OpenCV-YAML I/O, conversion to pycolmap and
undistortion; chessboard calibration (``calibrate_camera``); readers for the calibrations that
ship with the public datasets; a synthetic chessboard set with exact ground truth.
"""

from quadavoid.calib.calibrate import (
    MIN_VIEWS,
    CalibrationOptions,
    CalibrationResult,
    View,
    ViewReport,
    calibrate_camera,
    expand_image_paths,
    read_views,
    save_calibration,
    save_camera,
)
from quadavoid.calib.camera import (
    CalibrationError,
    Camera,
    ImageSizeUnknown,
    camera_from_kitti_calib,
    camera_from_middlebury_par,
    read_camera_yaml,
    read_euroc_sensor,
    read_middlebury_par,
    write_camera_yaml,
)
from quadavoid.calib.camera_files import (
    CAMERA_FORMATS,
    read_camera,
    read_colmap_cameras,
    read_ros_camera_info,
    write_camera,
)
from quadavoid.calib.chessboard import Board, find_corners
from quadavoid.calib.images import (
    IMAGE_SUFFIXES,
    ImageError,
    images_in,
    is_image_file,
    read_image,
)
from quadavoid.calib.synthetic import DEMO_CAMERA, SyntheticViews, render_view, synthetic_views

__all__ = [
    "CAMERA_FORMATS",
    "DEMO_CAMERA",
    "IMAGE_SUFFIXES",
    "MIN_VIEWS",
    "Board",
    "CalibrationError",
    "CalibrationOptions",
    "CalibrationResult",
    "Camera",
    "ImageError",
    "ImageSizeUnknown",
    "SyntheticViews",
    "View",
    "ViewReport",
    "calibrate_camera",
    "camera_from_kitti_calib",
    "camera_from_middlebury_par",
    "expand_image_paths",
    "find_corners",
    "images_in",
    "is_image_file",
    "read_camera",
    "read_camera_yaml",
    "read_colmap_cameras",
    "read_euroc_sensor",
    "read_image",
    "read_middlebury_par",
    "read_ros_camera_info",
    "read_views",
    "render_view",
    "save_calibration",
    "save_camera",
    "synthetic_views",
    "write_camera",
    "write_camera_yaml",
]
