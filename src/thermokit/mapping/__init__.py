"""3D thermal mapping: RGB-D readers, Open3D tracking + TSDF fusion, thermal poses, temperature.

Pipeline pieces (the app ``thermokit.apps.mapping`` wires them):

- readers: :func:`open_rgbd` over TUM RGB-D, ``frame-XXXXXX`` (3DMatch / 7-Scenes), Redwood
  (``depth/`` + ``color/``) and thermokit recordings → :class:`RGBDFrame`;
- :func:`reconstruct`: Open3D tensor RGB-D odometry (frame-to-model or frame-to-frame,
  multi-scale) and ``VoxelBlockGrid`` TSDF fusion, lost frames reported as spans;
- :func:`extract_mesh`: marching cubes + quadric decimation → :class:`Mesh`;
- :func:`interpolate_poses`: thermal-frame poses on SE(3) (cubic spline over the four
  neighbouring poses; linear and nearest baselines);
- :func:`project_temperatures`: raycast thermal frames onto the mesh, robust per-vertex fusion;
- measurements (:func:`temperature_area`, :func:`region_stats`, :func:`point_distance`) on
  the temperature mesh;
- files: TUM / Redwood trajectories, PLY with float vertex properties.

Open3D is imported inside the functions that need it.
"""

from thermokit.io import read_ply, write_ply  # re-exported: the map's mesh format
from thermokit.mapping._frames import RGBD_SKIP_REASONS, RGBDFrame
from thermokit.mapping._intrinsics import TUM_INTRINSICS, read_intrinsics
from thermokit.mapping._measure import (
    Distance,
    RegionStats,
    TemperatureArea,
    point_distance,
    region_mask,
    region_stats,
    temperature_area,
    triangle_areas_m2,
)
from thermokit.mapping._mesh import Mesh, extract_mesh
from thermokit.mapping._open import detect_layout, open_rgbd
from thermokit.mapping._poses import POSE_METHODS, interpolate_poses
from thermokit.mapping._readers import (
    DEFAULT_FRAME_RATE,
    LAYOUTS,
    RGBDSequence,
    describe_skips,
)
from thermokit.mapping._reconstruct import (
    ODOMETRY_METHODS,
    TRACKING_MODES,
    FrameTrack,
    Reconstruction,
    ReconstructionConfig,
    exposure_ratio,
    lost_spans,
    reconstruct,
)
from thermokit.mapping._recording import (
    open_recording_rgbd,
    read_time_offset,
    recording_camera,
    recording_extrinsics,
    thermal_frames,
)
from thermokit.mapping._temperature import (
    MAX_INCIDENCE_DEG,
    OUTLIER_K,
    TemperatureProjector,
    ThermalView,
    VertexTemperatures,
    project_temperatures,
)
from thermokit.mapping._trajectory import (
    Trajectory,
    absolute_trajectory_error,
    align_umeyama,
    read_redwood_log,
    read_tum_trajectory,
    write_tum_trajectory,
)

__all__ = [
    "DEFAULT_FRAME_RATE",
    "LAYOUTS",
    "MAX_INCIDENCE_DEG",
    "ODOMETRY_METHODS",
    "OUTLIER_K",
    "POSE_METHODS",
    "RGBD_SKIP_REASONS",
    "TRACKING_MODES",
    "TUM_INTRINSICS",
    "Distance",
    "FrameTrack",
    "Mesh",
    "RGBDFrame",
    "RGBDSequence",
    "Reconstruction",
    "ReconstructionConfig",
    "RegionStats",
    "TemperatureArea",
    "TemperatureProjector",
    "ThermalView",
    "Trajectory",
    "VertexTemperatures",
    "absolute_trajectory_error",
    "align_umeyama",
    "describe_skips",
    "detect_layout",
    "exposure_ratio",
    "extract_mesh",
    "interpolate_poses",
    "lost_spans",
    "open_recording_rgbd",
    "open_rgbd",
    "point_distance",
    "project_temperatures",
    "read_intrinsics",
    "read_ply",
    "read_redwood_log",
    "read_time_offset",
    "read_tum_trajectory",
    "reconstruct",
    "recording_camera",
    "recording_extrinsics",
    "region_mask",
    "region_stats",
    "temperature_area",
    "thermal_frames",
    "triangle_areas_m2",
    "write_ply",
    "write_tum_trajectory",
]
