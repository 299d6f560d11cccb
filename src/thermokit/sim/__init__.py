"""The synthetic thermal world with ground truth (uses the core layer only).

- scene: shapes (:class:`Plane`, :class:`Rect`, :class:`Box`, :class:`Sphere`,
  :class:`Cylinder`), :class:`Material` and textures, :class:`SceneObject` / :class:`Scene`,
  builders (:func:`person`, :func:`cyclist`, :func:`car`, :func:`building`, :func:`tree`,
  :func:`bucket`, :func:`ground`);
- motion: :class:`Stationary`, :class:`WaypointPath`, :class:`KeyframePoses`,
  :class:`WindShake`;
- :class:`Renderer` (ray casting through the full camera model, anti-aliasing, PSF);
- sensor: :class:`SensorParams`, :class:`ThermalSensor` (14-bit counts, NETD, FPN,
  vignetting, AGC, ~27 Hz timing, NUC, drops);
- targets: :func:`board_target`, :func:`marker_target`, :func:`bucket_target`;
- rigs: the PanoTherm roof rig and the mast camera;
- scenarios: :func:`build_scenario`, :func:`simulate` (``calibration``, ``blindspot``,
  ``parking``) → a :class:`thermokit.io.Recording` with ground truth; ``workcell``
  (:class:`Workcell`, :func:`simulate_workcell`: thermal + depth + colour cameras and a
  projector, for thermal SAR);
- the sensor node's ``parking`` test bed (thermal + HDR + colour head over a lot of three
  planes, survey, events): :func:`build_parking`, :func:`run_parking` (also through
  :func:`simulate`), :func:`parking_frames`, :func:`events_from_tracks`;
- the RGB-D + thermal ``room`` scenario (3D thermal mapping): :func:`build_room_scenario`,
  :func:`run_room` (also through :func:`simulate`), the truth mesh :func:`read_ply` /
  :func:`write_ply`.
"""

from thermokit.io import read_ply, write_ply  # re-exported: the truth mesh's format
from thermokit.sim._motion import KeyframePoses, Stationary, WaypointPath, WindShake
from thermokit.sim._objects import (
    PosedPart,
    Scene,
    SceneObject,
    bucket,
    building,
    car,
    cyclist,
    ground,
    person,
    tree,
)
from thermokit.sim._parking_run import (
    ParkingFrame,
    ParkingScenario,
    build_parking,
    events_from_tracks,
    parking_frames,
    run_parking,
)
from thermokit.sim._render import RENDER_MODEL_VERSION, Renderer, RenderResult
from thermokit.sim._rigs import (
    CAR_LENGTH_M,
    CAR_WIDTH_M,
    PANOTHERM_DISTORTION,
    PANOTHERM_HFOV_DEG,
    PANOTHERM_RESOLUTION_WH,
    look_rotation,
    mast_camera,
    panotherm_camera,
    panotherm_rig,
    panotherm_vehicle_from_rig,
)
from thermokit.sim._room_run import RoomFrame, room_frames, run_room
from thermokit.sim._scenario_calibration import DEFAULT_BOARD, PLACEMENTS, calibration_scenario
from thermokit.sim._scenario_drone import DroneSequence, drone_sequence
from thermokit.sim._scenario_outdoor import (
    HOOD_MARKER_SIZE_M,
    blindspot_scenario,
    parking_scenario,
)
from thermokit.sim._scenario_room import VARIANTS as ROOM_VARIANTS
from thermokit.sim._scenario_room import RoomScenario, build_room_scenario
from thermokit.sim._scenario_workcell import Workcell, simulate_workcell
from thermokit.sim._scenarios import Scenario, SimFrame, frames, make_renderers, run
from thermokit.sim._scene import (
    Box,
    Cylinder,
    GroundTexture,
    HeightProfile,
    HotZones,
    Material,
    Part,
    Plane,
    Rect,
    Sky,
    Sphere,
)
from thermokit.sim._sensor import FrameTiming, SensorOutput, SensorParams, ThermalSensor
from thermokit.sim._simulate import (
    MULTI_KIND_SCENARIOS,
    RGBD_SCENARIOS,
    SCENARIOS,
    build_scenario,
    simulate,
)
from thermokit.sim._targets import (
    BoardTexture,
    MarkerTexture,
    Target,
    board_target,
    bucket_target,
    marker_target,
)

__all__ = [
    "CAR_LENGTH_M",
    "CAR_WIDTH_M",
    "DEFAULT_BOARD",
    "HOOD_MARKER_SIZE_M",
    "MULTI_KIND_SCENARIOS",
    "PANOTHERM_DISTORTION",
    "PANOTHERM_HFOV_DEG",
    "PANOTHERM_RESOLUTION_WH",
    "PLACEMENTS",
    "RENDER_MODEL_VERSION",
    "RGBD_SCENARIOS",
    "ROOM_VARIANTS",
    "SCENARIOS",
    "BoardTexture",
    "Box",
    "Cylinder",
    "DroneSequence",
    "FrameTiming",
    "GroundTexture",
    "HeightProfile",
    "HotZones",
    "KeyframePoses",
    "MarkerTexture",
    "Material",
    "ParkingFrame",
    "ParkingScenario",
    "Part",
    "Plane",
    "PosedPart",
    "Rect",
    "RenderResult",
    "Renderer",
    "RoomFrame",
    "RoomScenario",
    "Scenario",
    "Scene",
    "SceneObject",
    "SensorOutput",
    "SensorParams",
    "SimFrame",
    "Sky",
    "Sphere",
    "Stationary",
    "Target",
    "ThermalSensor",
    "WaypointPath",
    "WindShake",
    "Workcell",
    "blindspot_scenario",
    "board_target",
    "bucket",
    "bucket_target",
    "build_parking",
    "build_room_scenario",
    "build_scenario",
    "building",
    "calibration_scenario",
    "car",
    "cyclist",
    "drone_sequence",
    "events_from_tracks",
    "frames",
    "ground",
    "look_rotation",
    "make_renderers",
    "marker_target",
    "mast_camera",
    "panotherm_camera",
    "panotherm_rig",
    "panotherm_vehicle_from_rig",
    "parking_frames",
    "parking_scenario",
    "person",
    "read_ply",
    "room_frames",
    "run",
    "run_parking",
    "run_room",
    "simulate",
    "simulate_workcell",
    "tree",
    "write_ply",
]
