"""Calibration of thermal cameras and rigs.

Board detection (``acircles``, ``circles``, ``chess``, ``mask`` boards, spec
``KIND:COLSxROWS:PITCH``) with thermal preprocessing and geometric validation of every view
(:func:`detect_board`, :func:`find_board`, :func:`detect_views`, :func:`detect_instants`);
intrinsics (:func:`calibrate_intrinsics`, :func:`calibrate_detections` → :class:`IntrinsicsResult`;
:func:`load_intrinsics` reads a saved one back with its covariance)
and their projection uncertainty per pixel (:func:`projection_uncertainty_px`);
rig extrinsics (:func:`calibrate_rig` → :class:`RigResult`); reports (:func:`write_report`);
rig ↔ vehicle registration (:func:`register_marker`, :func:`register_ground_points`);
temporal calibration (:func:`track_blob`, :func:`estimate_time_offset`) and timestamp de-jitter
(:func:`dejitter_timestamps`); thermal ↔ depth extrinsics from natural lines
(:func:`depth_lines`, :func:`thermal_lines`, :func:`calibrate_from_lines`); ground-plane
calibration of a sensor node from surveyed buckets / marks (:func:`calibrate_ground` →
:class:`GroundCalibration`, :func:`find_targets`).
"""

from thermokit.calib._compare import reprojection_difference_px
from thermokit.calib._dejitter import Dejittered, dejitter_timestamps, least_squares_timestamps
from thermokit.calib._detection import BoardDetection, Rejection, detect_board, find_board
from thermokit.calib._ground import CameraGround, GroundCalibration, PlaneCalibration
from thermokit.calib._ground_calibrate import (
    TargetModel,
    calibrate_camera_ground,
    calibrate_ground,
    undistort,
)
from thermokit.calib._ground_detect import TargetDetections, TargetRejection, find_targets
from thermokit.calib._ground_survey import SitePoints, read_planes, read_points
from thermokit.calib._intrinsics import (
    MODELS,
    IntrinsicsPrior,
    calibrate_detections,
    calibrate_intrinsics,
    load_intrinsics,
)
from thermokit.calib._intrinsics_result import IntrinsicsResult
from thermokit.calib._lines import (
    LinesExtrinsics,
    calibrate_from_lines,
    calibrate_lines_extrinsics,
    pair_lines,
)
from thermokit.calib._lines_detect import depth_lines, ransac_planes, thermal_lines
from thermokit.calib._orient import board_symmetries, canonical_order
from thermokit.calib._preprocess import PREPROCESSING, frame_problem, preprocess
from thermokit.calib._registration import (  # rig ↔ vehicle registration
    HoodMarker,
    MarkerObservation,
    RaySolution,
    Registration,
    camera_pixel_rays,
    detect_marker,
    facing_camera,
    register_ground_points,
    register_marker,
    solve_pose_from_rays,
)
from thermokit.calib._report import write_report
from thermokit.calib._rig import RigResult, calibrate_rig, detect_instants, pnp_cam_from_board
from thermokit.calib._temporal import (
    MotionSignals,
    TimeOffset,
    estimate_time_offset,
    integer_lag_offset,
)
from thermokit.calib._temporal_blob import BlobTrack, find_blob, track_blob
from thermokit.calib._uncertainty import (
    intrinsics_information,
    projection_uncertainty_px,
    uncertainty_grid,
)
from thermokit.calib._validate import ValidationScores, validate_detection
from thermokit.calib._views import detect_views

__all__ = [  # board detection and intrinsics
    "MODELS",
    "PREPROCESSING",
    "BoardDetection",
    "IntrinsicsPrior",
    "IntrinsicsResult",
    "Rejection",
    "ValidationScores",
    "board_symmetries",
    "calibrate_detections",
    "calibrate_intrinsics",
    "canonical_order",
    "detect_board",
    "detect_views",
    "find_board",
    "frame_problem",
    "intrinsics_information",
    "load_intrinsics",
    "preprocess",
    "projection_uncertainty_px",
    "reprojection_difference_px",
    "uncertainty_grid",
    "validate_detection",
    "write_report",
]
__all__ += [
    "HoodMarker",
    "MarkerObservation",
    "RaySolution",
    "Registration",
    "camera_pixel_rays",
    "detect_marker",
    "facing_camera",
    "register_ground_points",
    "register_marker",
    "solve_pose_from_rays",
]
__all__ += ["RigResult", "calibrate_rig", "detect_instants", "pnp_cam_from_board"]  # rig extrinsics
__all__ += [  # temporal calibration, de-jitter, thermal ↔ depth extrinsics from lines
    "BlobTrack",
    "Dejittered",
    "LinesExtrinsics",
    "MotionSignals",
    "TimeOffset",
    "calibrate_from_lines",
    "calibrate_lines_extrinsics",
    "dejitter_timestamps",
    "depth_lines",
    "estimate_time_offset",
    "find_blob",
    "integer_lag_offset",
    "least_squares_timestamps",
    "pair_lines",
    "ransac_planes",
    "thermal_lines",
    "track_blob",
]
__all__ += [  # ground-plane calibration of a sensor node (issue #19)
    "CameraGround",
    "GroundCalibration",
    "PlaneCalibration",
    "SitePoints",
    "TargetDetections",
    "TargetModel",
    "TargetRejection",
    "calibrate_camera_ground",
    "calibrate_ground",
    "find_targets",
    "read_planes",
    "read_points",
    "undistort",
]
