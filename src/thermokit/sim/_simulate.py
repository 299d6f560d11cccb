"""The scenario registry and the one-call entry point :func:`simulate`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from thermokit._errors import InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.io import Recording
from thermokit.sim._parking_run import build_parking, run_parking
from thermokit.sim._parking_scene import DEFAULT_COLOR_SCALE
from thermokit.sim._room_run import RoomFrame, run_room
from thermokit.sim._scenario_calibration import DEFAULT_BOARD, calibration_scenario
from thermokit.sim._scenario_outdoor import blindspot_scenario, parking_scenario
from thermokit.sim._scenario_room import build_room_scenario
from thermokit.sim._scenario_workcell import simulate_workcell
from thermokit.sim._scenarios import Scenario, SimFrame, check_workers, run

#: Scenarios of thermal rigs (:func:`build_scenario` → :class:`Scenario`).
SCENARIOS = ("calibration", "blindspot", "parking")
#: Scenarios with depth / colour cameras besides the thermal ones (written by their own
#: function, not through :func:`build_scenario` / :func:`run`).
MULTI_KIND_SCENARIOS = ("workcell", "room")
#: Scenarios of RGB-D + thermal rigs (:func:`~thermokit.sim.build_room_scenario`).
RGBD_SCENARIOS = ("room",)
DEFAULT_DURATION_S = {"blindspot": 20.0, "parking": 30.0}


def build_scenario(
    name: str,
    *,
    seed: int = 0,
    duration_s: float | None = None,
    board: str | BoardSpec | None = None,
    views: int | None = None,
    placement: str | None = None,
    drive: str | None = None,
) -> Scenario:
    """Build a named scenario.

    Parameters
    ----------
    name : one of :data:`SCENARIOS`
    seed : everything random derives from it (same seed → identical recording)
    duration_s : length of the video scenarios (default :data:`DEFAULT_DURATION_S`);
        the calibration scenario's length follows from its views
    board : calibration board spec (calibration only; default :data:`DEFAULT_BOARD`)
    views : views per camera (calibration only; default 12)
    placement : how the calibration views are placed (calibration only; default
        ``"edges"``, see :func:`~thermokit.sim.calibration_scenario`)
    drive : the ego car's drive (blindspot only): ``straight`` (default) or ``turns``

    Raises
    ------
    InvalidInputError
        Unknown scenario, options that do not apply to it, or impossible values.
    """
    if name in RGBD_SCENARIOS:
        raise InvalidInputError(
            f"{name!r} is an RGB-D + thermal scenario: build it with build_room_scenario() or "
            "write it with simulate()"
        )
    if name in MULTI_KIND_SCENARIOS:
        raise InvalidInputError(
            f"scenario {name!r} has depth and colour cameras: write it with simulate({name!r}, "
            f"out) or thermokit sim {name} --out DIR"
        )
    if name not in SCENARIOS:
        raise InvalidInputError(
            f"unknown scenario {name!r}: choose one of "
            f"{', '.join(SCENARIOS + MULTI_KIND_SCENARIOS)}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidInputError(f"seed must be an int >= 0, got {seed!r}")
    if drive is not None and name != "blindspot":
        raise InvalidInputError(f"--drive applies to the blindspot scenario only, not to {name!r}")
    if name == "calibration":
        if duration_s is not None:
            raise InvalidInputError(
                "the calibration scenario has no --duration: its length is set by --views"
            )
        return calibration_scenario(seed, board or DEFAULT_BOARD, 12 if views is None else views,
                                    placement=placement or "edges")  # fmt: skip
    if board is not None or views is not None or placement is not None:
        raise InvalidInputError(
            f"--board, --views and --placement apply to the calibration scenario only, not to "
            f"{name!r}"
        )
    duration = DEFAULT_DURATION_S[name] if duration_s is None else duration_s
    if name == "blindspot":
        return blindspot_scenario(seed, duration, drive=drive or "straight")
    builder = blindspot_scenario if name == "blindspot" else parking_scenario
    return builder(seed, duration)


def simulate(
    name: str,
    out: str | Path,
    *,
    seed: int = 0,
    duration_s: float | None = None,
    board: str | BoardSpec | None = None,
    views: int | None = None,
    placement: str | None = None,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    on_frame: Callable[[SimFrame], None] | Callable[[RoomFrame], None] | None = None,
    workers: int = 1,
    variant: str | None = None,
    dark: bool = False,
    drive: str | None = None,
    lighting: str | None = None,
    color_scale: float | None = None,
) -> Recording:
    """Build the scenario and write it to ``out`` as a recording with ground truth.

    See :func:`build_scenario` for the parameters and ``docs/recording-format.md``;
    ``workers`` render processes (the recording is the same for any number, see
    :func:`~thermokit.sim.frames`). ``workcell`` (:func:`~thermokit.sim.simulate_workcell`)
    renders in this process and ignores ``workers`` and ``on_frame``. ``variant`` (``walk`` |
    ``timecal``) and ``dark`` apply to the ``room`` scenario only (see
    :func:`~thermokit.sim.build_room_scenario`). ``parking`` writes the sensor node's test bed
    (three cameras, survey, calibration, events; :func:`~thermokit.sim.build_parking`):
    ``lighting`` (``sun`` default, ``shade``, ``night``) and ``color_scale`` (the colour
    camera's resolution factor, default 0.5) apply to it only.
    """
    if name != "parking" and (lighting is not None or color_scale is not None):
        raise InvalidInputError(
            f"--lighting and --color-scale apply to the parking scenario only, not to {name!r}"
        )
    if name == "parking":
        if board is not None or views is not None or placement is not None:
            raise InvalidInputError(
                "--board, --views and --placement apply to the calibration scenario only, not "
                "to 'parking'"
            )
        if drive is not None:
            raise InvalidInputError(
                "--drive applies to the blindspot scenario only, not to 'parking'"
            )
        if variant is not None or dark:
            raise InvalidInputError(
                "--variant and --dark apply to the room scenario only, not to 'parking'"
            )
        check_workers(workers)
        sc = build_parking(
            seed, DEFAULT_DURATION_S["parking"] if duration_s is None else duration_s,
            lighting=lighting or "sun",
            color_scale=DEFAULT_COLOR_SCALE if color_scale is None else color_scale,
        )  # fmt: skip
        return run_parking(sc, out, overwrite=overwrite, progress=progress,
                           on_frame=on_frame, workers=workers)  # type: ignore[arg-type]  # fmt: skip
    if drive is not None and name != "blindspot":
        raise InvalidInputError(f"--drive applies to the blindspot scenario only, not to {name!r}")
    if name not in RGBD_SCENARIOS and (variant is not None or dark):
        raise InvalidInputError(
            f"--variant and --dark apply to the room scenario only, not to {name!r}"
        )
    if name == "workcell":
        if board is not None or views is not None or placement is not None:
            raise InvalidInputError(
                "--board, --views and --placement apply to the calibration scenario only, not "
                "to 'workcell'"
            )
        return simulate_workcell(out, seed=seed, duration_s=duration_s, overwrite=overwrite,
                                 progress=progress)  # fmt: skip
    if name in RGBD_SCENARIOS:
        if board is not None or views is not None or placement is not None:
            raise InvalidInputError(
                "--board, --views and --placement apply to the calibration scenario only, "
                f"not to {name!r}"
            )
        room = build_room_scenario(seed, duration_s, variant=variant or "walk", dark=dark)
        return run_room(room, out, overwrite=overwrite, progress=progress,
                        on_frame=on_frame, workers=workers)  # type: ignore[arg-type]  # fmt: skip
    scenario = build_scenario(name, seed=seed, duration_s=duration_s, board=board, views=views,
                              placement=placement, drive=drive)  # fmt: skip
    return run(scenario, out, overwrite=overwrite, progress=progress,
               on_frame=on_frame, workers=workers)  # type: ignore[arg-type]  # fmt: skip
