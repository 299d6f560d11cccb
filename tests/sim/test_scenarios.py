"""Scenarios: determinism, written layout, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.boards import BoardSpec
from thermokit.geometry import apply_transform
from thermokit.io import Recording
from thermokit.sim import build_scenario, car, person, simulate
from thermokit.sim._motion import Stationary, WaypointPath


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}  # fmt: skip


def test_same_seed_is_byte_identical_different_seed_differs(tmp_path) -> None:
    a = _files(simulate("parking", tmp_path / "a", seed=3, duration_s=0.4).folder)
    b = _files(simulate("parking", tmp_path / "b", seed=3, duration_s=0.4).folder)
    c = _files(simulate("parking", tmp_path / "c", seed=4, duration_s=0.4).folder)
    assert a.keys() == b.keys() and all(a[k] == b[k] for k in a)
    pngs = [k for k in a if k.endswith(".png") and k in c]
    assert pngs and all(a[k] != c[k] for k in pngs)


def test_blindspot_recording_layout(tmp_path) -> None:
    rec = simulate("blindspot", tmp_path / "r", seed=1, duration_s=0.2)
    back = Recording.open(rec.folder)
    assert back.camera_ids == ["cam0", "cam1", "cam2", "cam3"]
    assert len(back) == len(list(back.frames())) > 0 and back.skipped == []
    meta = back.metadata
    assert meta["scenario"] == "blindspot" and meta["hood_marker"]["size_m"] == 0.4
    for name in ("rig.yaml", "registration.yaml", "tracks.csv", "corners.csv", "ego.csv",
                 "capture_times.csv", "cameras/cam0.yaml", "boxes/cam3.txt"):  # fmt: skip
        assert (rec.folder / "groundtruth" / name).is_file(), name
    frame = next(back.frames("cam0"))
    assert frame.image.dtype == np.uint16 and frame.image.max() < 2**14


def test_parking_has_camera_poses(tmp_path) -> None:
    rec = simulate("parking", tmp_path / "p", seed=2, duration_s=0.3, color_scale=0.125)
    poses = rec.groundtruth.table("camera_poses")
    assert len(poses["rx_rad"]) == 3 * len(rec.index("hdr")[0]) and np.ptp(poses["rx_rad"]) > 0
    assert rec.groundtruth.registration is None
    assert rec.groundtruth.rig.names == ["thermal", "hdr", "color"]


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"name": "highway"}, InvalidInputError, "unknown scenario 'highway'"),
        (
            {"name": "calibration", "board": "hexagons:4x4:1cm"},
            InvalidInputError,
            "unknown board kind",
        ),
        ({"name": "calibration", "board": "chess:9x6"}, InvalidInputError, "KIND:COLSxROWS"),
        (
            {"name": "calibration", "board": "chess:40x30:10cm"},
            InvalidInputError,
            "cannot be placed",
        ),
        ({"name": "calibration", "views": 0}, InvalidInputError, "views must be"),
        ({"name": "calibration", "duration_s": 3.0}, InvalidInputError, "no --duration"),
        ({"name": "calibration", "placement": "random"}, InvalidInputError, "unknown placement"),
        ({"name": "parking", "placement": "edges"}, InvalidInputError, "calibration scenario only"),
        ({"name": "blindspot", "duration_s": 0.0}, InvalidInputError, "duration must be > 0"),
        ({"name": "parking", "duration_s": -2.0}, InvalidInputError, "duration must be > 0"),
        (
            {"name": "blindspot", "board": "chess:9x6:25mm"},
            InvalidInputError,
            "calibration scenario only",
        ),
        ({"name": "blindspot", "seed": -1}, InvalidInputError, "seed must be"),
    ],
)
def test_bad_scenario_input(kwargs, error, match) -> None:
    name = kwargs.pop("name")
    with pytest.raises(error, match=match):
        build_scenario(name, **kwargs)


def test_output_folder_must_be_new(tmp_path) -> None:
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x.txt").write_text("keep")
    with pytest.raises(ThermokitIOError, match="overwrite"):
        simulate("parking", tmp_path / "busy", duration_s=0.1)
    rec = simulate("parking", tmp_path / "busy", duration_s=0.1, overwrite=True)
    assert not (rec.folder / "x.txt").exists()


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: person(1, Stationary(0, 0), height_m=-1.7), "height_m"),
        (lambda: car(1, Stationary(0, 0), length_m=-4.0), "length_m must be > 0"),
        (lambda: WaypointPath(np.array([[0.0, 0.0]])), "K >= 2"),
        (lambda: WaypointPath(np.array([[0.0, 0], [1, 0]]), speed_mps=0.0), "speed_mps"),
        (lambda: WaypointPath(np.array([[0.0, 0], [0, 0]])), "zero-length"),
    ],
)
def test_impossible_object_parameters(make, match) -> None:
    with pytest.raises(ThermokitError, match=match):
        make()


def test_waypoint_path_states() -> None:
    path = WaypointPath(np.array([[0.0, 0.0], [3.0, 4.0]]), 1.0, dwell_s=(1.0, 0.0))
    assert path.state(0.5) == (0.0, 0.0, pytest.approx(np.arctan2(4, 3)), 0.0)
    x, y, _, speed = path.state(3.5)
    assert (x, y, speed) == (pytest.approx(1.5), pytest.approx(2.0), 1.0)
    assert path.end_s == 6.0 and path.state(10.0)[:2] == (3.0, 4.0)


def _single_view_points(scenario, cid: str) -> tuple[np.ndarray, list[float]]:
    """All pattern points of ``cid``'s own views (pixels) and each view's board distance."""
    spec = BoardSpec.parse(scenario.metadata["board"])
    table = scenario.tables["board_poses"]
    camera, points, distances = scenario.rig[cid], [], []
    for k, cams in enumerate(table["cameras"]):
        if cams != cid:
            continue
        pose = np.array([[table[f"m{i}{j}"][k] for j in range(4)] for i in range(3)])
        cam_from_board = scenario.rig.cam_from_rig(cid) @ np.vstack([pose, [0, 0, 0, 1]])
        pc = apply_transform(cam_from_board, spec.object_points())
        uv, ok = camera.project(pc, return_valid=True)
        assert ok.all() and camera.in_image(uv, 3.0).all()  # the whole pattern in view
        points.append(uv)
        distances.append(
            float(np.linalg.norm(apply_transform(cam_from_board, spec.center_m[None])))
        )
    return np.concatenate(points), distances


def test_edge_placement_reaches_the_image_border() -> None:
    """The "edges" views bring pattern points close to every image corner and edge.

    They also hold the board close; "centres" views (the casual session) leave the border
    empty.
    """
    border = {}
    for placement in ("edges", "centres"):
        scenario = build_scenario("calibration", seed=3, views=9, placement=placement)
        assert scenario.metadata["placement"] == placement
        w, h = scenario.rig["cam1"].resolution_wh
        uv, distances = _single_view_points(scenario, "cam1")
        corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1.0]])
        to_corner = [float(np.linalg.norm(uv - c, axis=1).min()) for c in corners]
        to_edge = [uv[:, 0].min(), uv[:, 1].min(), w - 1 - uv[:, 0].max(), h - 1 - uv[:, 1].max()]
        border[placement] = (max(to_corner), max(to_edge), max(distances))
    corner_px, edge_px, farthest_m = border["edges"]
    assert corner_px < 40 and edge_px < 20 and farthest_m < 1.3
    assert border["centres"][0] > 1.5 * corner_px
