"""The PanoTherm pipeline: stages, robustness (dropped / NUC / bad frames), seam, outputs."""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.tolerances import PIPELINE_LOCALIZATION_REL, VEHICLE_MASK_ROW_PX
from thermokit import InvalidInputError, ThermokitError
from thermokit.apps.panotherm import (
    STAGES,
    TRACK_FIELDS,
    OutputsConfig,
    PanoThermPipeline,
    RunOutputs,
    config_from_dict,
    default_detector,
    track_records,
    vehicle_mask,
)
from thermokit.apps.panotherm._defaults import panorama_camera_from_config
from thermokit.camera import CylindricalCamera
from thermokit.detect import Detections, read_mot
from thermokit.geometry import transform_from
from thermokit.io import Recording
from thermokit.sim import simulate
from thermokit.sources import OfflineSynchronizer, recording_sources
from thermokit.thermal import FrameSet
from thermokit.track import ByteTrack
from thermokit.vehicle import VehicleShape
from thermokit.viz import PanoramaView, PanoThermPictures, RadarView

PIPELINE_LOG = "thermokit.apps.panotherm._pipeline"


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> Recording:
    """1.5 s of the blind-spot drive (parked): 41 frame sets with ground truth."""
    folder = tmp_path_factory.mktemp("clip") / "rec"
    simulate("blindspot", folder, seed=0, duration_s=1.5)
    return Recording.open(folder)


@pytest.fixture(scope="module")
def frame_sets(clip) -> list[FrameSet]:
    sync = OfflineSynchronizer(recording_sources(clip.folder), rate_hz=27.0, tolerance_s=0.022)
    sets = list(sync)
    return [fs for fs in sets if not fs.missing()]  # the streams end at different times


def _pipeline(clip: Recording, **kwargs) -> PanoThermPipeline:
    gt = clip.groundtruth
    return PanoThermPipeline(rig=gt.rig, vehicle_from_rig=gt.registration, **kwargs)


def _true_positions(clip: Recording, time_s: float) -> np.ndarray:
    """(K, 2) true vehicle-frame positions of people at ``time_s`` (tracks.csv, nearest row)."""
    t = clip.groundtruth.tracks
    people = np.isin(t["class"], ["person", "static_person"])
    times = np.unique(t["time_s"])
    nearest = times[np.argmin(np.abs(times - time_s))]
    sel = people & (t["time_s"] == nearest)
    return np.stack([t["x_vehicle_m"][sel], t["y_vehicle_m"][sel]], axis=1)


# -- the stages ---------------------------------------------------------------------------------


def test_pipeline_tracks_people_in_metres(clip, frame_sets) -> None:
    pipe = _pipeline(clip)
    rel_errors, ids = [], set()
    for fs in frame_sets:
        result = pipe.process(fs)
        assert tuple(result.timings_s) == STAGES
        assert result.panorama.image.shape == pipe.camera.resolution_wh[::-1]
        d = result.detections
        assert np.all(d.tracker_id >= 1) and len(set(d.tracker_id)) == len(d)
        for key in ("ground_xy_m", "distance_m", "heading_rad", "height_m", "fallback_height"):
            assert len(d.data[key]) == len(d)
        ids.update(d.tracker_id.tolist())
        truth = _true_positions(clip, fs.timestamp_s)
        true_dist = np.hypot(truth[:, 0], truth[:, 1])
        for xy in d.data["ground_xy_m"][d.data["valid"]]:
            nearest = int(np.argmin(np.linalg.norm(truth - xy, axis=1)))
            if 2.0 <= true_dist[nearest] <= 15.0:
                rel_errors.append(np.linalg.norm(truth[nearest] - xy) / true_dist[nearest])
    # the scene has 7 people (6 within the panorama's reach) and a cyclist
    assert 5 <= len(ids) <= 9
    assert len(rel_errors) > 100
    assert np.median(rel_errors) < PIPELINE_LOCALIZATION_REL
    stats = pipe.stats()
    assert stats.frame_sets == len(frame_sets) and stats.track_ids == len(ids)
    assert set(stats.stage_total_s) == set(STAGES) and stats.frame_sets_per_s > 0


def test_camera_that_stops_delivering(clip, frame_sets, caplog) -> None:
    pipe = _pipeline(clip)
    caplog.set_level(logging.WARNING, logger=PIPELINE_LOG)
    rear_col = 0  # column 0 is the rear (azimuth π), the middle of cam2
    row = round(pipe.camera.cy)
    down = 0
    for k, fs in enumerate(frame_sets):
        frames = dict(fs.frames)
        if k >= 5:
            frames["cam2"] = None
            down += 1
        result = pipe.process(FrameSet(frames, fs.index, fs.timestamp_s))
        if k >= 5:
            assert result.missing_cameras == ("cam2",)
            assert not result.panorama.valid_mask[row, rear_col]
            assert not result.detector_mask[row, rear_col]
            (start, end), *_ = result.blind_sectors_rad
            sweep = (end - start) % (2 * np.pi)
            assert (np.pi - start) % (2 * np.pi) < sweep  # the rear is inside the sector
            assert (0.0 - start) % (2 * np.pi) > sweep  # the front is not
            assert 0.8 < sweep < np.deg2rad(105.0)  # less than cam2's field of view
        else:
            assert result.missing_cameras == () and result.blind_sectors_rad == ()
    warnings = [r for r in caplog.records if r.name == PIPELINE_LOG]
    assert len(warnings) == 1 and "cam2" in warnings[0].getMessage()
    assert pipe.stats().missing == {"cam0": 0, "cam1": 0, "cam2": down, "cam3": 0}
    # the radar marks the sector: the same pixel behind the car differs with cam2 down
    radar_down = RadarView(pipe.zone_monitor.zones).render(result)
    ok = _pipeline(clip).process(frame_sets[-1])
    radar_ok = RadarView(pipe.zone_monitor.zones).render(ok)
    behind = (320, 520)  # (col, row): 10 m behind the car at the default scale
    assert np.any(radar_down[behind[1], behind[0]] != radar_ok[behind[1], behind[0]])


def test_nuc_frames_are_ignored_by_the_detector_and_tracks_coast(clip, frame_sets) -> None:
    pipe = _pipeline(clip)
    nuc_sets = range(12, 24)  # 0.44 s, like a shutter event
    static_u = pipe.camera.u_from_azimuth(np.arctan2(-4.0, -10.0))  # the person at (-10, -4) m
    before = after = None
    cam2 = pipe.stitcher.names.index("cam2")
    for k, fs in enumerate(frame_sets):
        frames = dict(fs.frames)
        if k in nuc_sets:
            frames["cam2"] = dataclasses.replace(frames["cam2"], nuc=True)
        result = pipe.process(FrameSet(frames, fs.index, fs.timestamp_s))
        d = result.detections
        centre = np.mod((d.xyxy[:, 0] + d.xyxy[:, 2]) / 2, pipe.camera.width)
        near = np.abs(pipe.camera.cyclic_du(np.full(len(d), static_u), centre)) < 8
        if k in nuc_sets:
            assert result.nuc_cameras == ("cam2",)
            src = result.panorama.source_camera
            assert not np.any(result.detector_mask & (src == cam2))
            coasted = d.data["coasted"]
            assert not (near & ~coasted).any()  # nothing detected where cam2 is the source
            # …but the person there is shown on its track's prediction, with its id
            assert before is not None and d.tracker_id[near & coasted].tolist() == [before]
            assert result.nuc_sectors_rad
            rows = track_records(result)  # the track files say which rows are predictions
            assert [r["coasted"] for r in rows] == coasted.tolist()
        elif near.any():
            tid = int(d.tracker_id[near][0])
            if k < nuc_sets[0]:
                before = tid
            elif after is None:
                after = tid
    assert before is not None and after == before
    assert pipe.stats().nuc["cam2"] == len(nuc_sets)


def test_a_frame_that_does_not_fit_is_dropped_and_counted(clip, frame_sets, caplog) -> None:
    pipe = _pipeline(clip)
    caplog.set_level(logging.WARNING, logger=PIPELINE_LOG)
    for k, fs in enumerate(frame_sets[:6]):
        frames = dict(fs.frames)
        if k in (2, 4):
            f = frames["cam1"]
            frames["cam1"] = dataclasses.replace(f, image=f.image[:120, :160].copy())
        result = pipe.process(FrameSet(frames, fs.index, fs.timestamp_s))
        assert result.missing_cameras == (("cam1",) if k in (2, 4) else ())
    assert pipe.stats().bad_frames["cam1"] == 2
    messages = [r.getMessage() for r in caplog.records if r.name == PIPELINE_LOG]
    assert len([m for m in messages if "does not fit" in m]) == 1


def test_bad_input_is_refused(clip, frame_sets) -> None:
    gt = clip.groundtruth
    with pytest.raises(ThermokitError, match="no rig"):
        PanoThermPipeline()
    with pytest.raises(ThermokitError, match="no registration"):
        PanoThermPipeline(rig=gt.rig)
    pipe = _pipeline(clip)
    with pytest.raises(InvalidInputError, match="FrameSet"):
        pipe.process({"cam0": None})  # type: ignore[arg-type]
    fs = frame_sets[0]
    alien = {**fs.frames, "cam9": dataclasses.replace(fs.frames["cam0"], camera_id="cam9")}
    with pytest.raises(InvalidInputError, match="not in the rig"):
        pipe.process(FrameSet(alien, 0, fs.timestamp_s))
    ground = config_from_dict(
        {"sources": {"simulator": None}, "tracker": {"kind": "ground"}, "zones": []}
    )
    with pytest.raises(ThermokitError, match="bytetrack"):
        PanoThermPipeline(ground, rig=gt.rig, vehicle_from_rig=gt.registration)


# -- the seam and the car ----------------------------------------------------------------------


def _seam_walk(tracker: ByteTrack, width: int = 776, rows: int = 189) -> set[int]:
    """A 6 px wide warm person walking 2 px per frame leftwards through column 0."""
    detector = default_detector()
    ids: set[int] = set()
    for k in range(40):
        image = np.full((rows, width), 5.0, np.float32)
        cols = np.mod(np.arange(6) + 40 - 2 * k, width)
        image[60:90, cols] = 30.0
        tracked = tracker.update(detector(image))
        assert len(tracked) <= 1
        ids.update(tracked.tracker_id.tolist())
    return ids


def test_seam_crossing_keeps_the_id_only_with_wrap() -> None:
    assert len(_seam_walk(ByteTrack(wrap_width=776, frame_rate=27.0))) == 1
    assert len(_seam_walk(ByteTrack(frame_rate=27.0))) >= 2  # the baseline switches


def test_default_detector_keeps_a_head_seen_over_a_parked_car() -> None:
    # 6 m away only the head (5 × 6 px) shows above a car's roof; a lone pixel pair does not
    image = np.full((120, 300), 4.0, np.float32)
    image[60:66, 100:105] = 31.0
    image[80:82, 200] = 31.0
    dets = default_detector()(image)
    np.testing.assert_array_equal(dets.xyxy, [[99.5, 59.5, 104.5, 65.5]])


def test_detections_cut_by_a_nuc_sector_are_dropped(clip, frame_sets) -> None:
    # a person at the edge of a camera in NUC keeps only a part of the body in the panorama
    pipe = _pipeline(clip)
    probe = pipe.process(frame_sets[5])
    src = probe.panorama.source_camera
    cam2 = pipe.stitcher.names.index("cam2")
    row = round(pipe.camera.cy)
    cols = np.flatnonzero(src[row] == cam2)  # where cam2's sector starts at the horizon
    edge = int(cols[0]) if cols[0] > 0 else int(cols[np.argmax(np.diff(cols) > 1) + 1])
    boxes = [[edge - 6.5, row - 10.5, edge - 1.5, row + 10.5],  # 1 px from cam2's pixels
             [edge - 60.5, row - 10.5, edge - 55.5, row + 10.5]]  # fmt: skip
    fake = Detections(np.array(boxes, np.float32), np.full(2, 0.9, np.float32))
    mask = pipe._detector_mask(probe.panorama, frozenset(range(4)), frozenset([cam2]))
    kept = pipe._not_cut_by_blind(fake, pipe._blind_pixels(mask, ("test", cam2)))
    np.testing.assert_array_equal(kept.xyxy, fake.xyxy[1:])
    assert len(pipe._not_cut_by_blind(fake, None)) == 2  # nothing blind: all kept


class _CentralRays:
    """Rays from the rig origin through the unit cylinder (a stitch at infinity)."""

    def __init__(self, camera: CylindricalCamera) -> None:
        self.camera = camera

    def rays(self, uv: np.ndarray):
        d = self.camera.unproject(uv)
        return np.zeros_like(d), d, np.ones(len(d), bool)


def test_vehicle_mask_matches_the_bonnet_edge_by_hand() -> None:
    camera = CylindricalCamera((720, 300), cy=60.0)
    vehicle_from_rig = transform_from(np.eye(3), (0.0, 0.0, 1.85))
    shape = VehicleShape()
    mask = vehicle_mask(_CentralRays(camera), vehicle_from_rig, shape, margin_px=0)
    # straight ahead (u = W/2): the ray meets the bonnet (z = belt) before the front (x = L/2)
    # when its downward slope is at least (1.85 − belt) / (L/2); the cabin starts lower.
    slope = (1.85 - shape.belt_height_m) / (shape.length_m / 2)
    first_row = camera.cy + slope * camera.focal_px
    column = mask[:, camera.width // 2]
    assert not column[: int(np.floor(first_row - VEHICLE_MASK_ROW_PX))].any()
    assert column[int(np.ceil(first_row + VEHICLE_MASK_ROW_PX)) :].all()
    assert not mask[: int(camera.cy) + 1].any()  # nothing at or above the horizon
    grown = vehicle_mask(_CentralRays(camera), vehicle_from_rig, shape, margin_px=3)
    assert grown.sum() > mask.sum() and np.all(grown[mask])


def test_panorama_camera_from_config_keeps_width_and_horizon(clip) -> None:
    rig = clip.groundtruth.rig
    natural = panorama_camera_from_config(rig, 1440, 10_000, 10.0)
    assert natural.width == 1440 and natural.focal_px == pytest.approx(1440 / (2 * np.pi))
    cropped = panorama_camera_from_config(rig, 1440, 240, 10.0)
    assert cropped.resolution_wh == (1440, 240)
    assert cropped.cy / 240 == pytest.approx(natural.cy / natural.height)


# -- outputs --------------------------------------------------------------------------------------


def _frames_in(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def _by_result(rows: list, results: list) -> list[list]:
    """Split the table's rows into one list per result (rows are written in order)."""
    out, k = [], 0
    for r in results:
        out.append(rows[k : k + len(r.detections)])
        k += len(r.detections)
    return out


def test_outputs_round_trip(clip, frame_sets, tmp_path) -> None:
    pipe = _pipeline(clip)
    out = tmp_path / "out"
    config = OutputsConfig(
        out, out / "tracks.csv", out / "tracks.jsonl", out / "mot.txt", out / "pano.mp4",
        out / "radar.mp4",
    )  # fmt: skip
    sinks = RunOutputs(
        config, zones=pipe.zone_monitor.zones, vehicle=pipe.vehicle, pictures=PanoThermPictures
    )
    results = []
    for fs in frame_sets[:12]:
        results.append(pipe.process(fs))
        sinks.write(results[-1])
    written = sinks.close()
    assert set(written) >= {"tracks_csv", "tracks_jsonl", "mot", "panorama_mp4", "radar_mp4"}
    rows = list(csv.DictReader((out / "tracks.csv").open()))
    lines = [json.loads(s) for s in (out / "tracks.jsonl").read_text().splitlines()]
    assert tuple(rows[0]) == TRACK_FIELDS and len(rows) == len(lines)
    assert len(rows) == sum(len(r.detections) for r in results)
    first = results[0].detections
    for i in range(len(first)):
        assert int(rows[i]["track_id"]) == lines[i]["track_id"] == first.tracker_id[i]
        xy = first.data["ground_xy_m"][i]
        if np.all(np.isfinite(xy)):
            assert float(rows[i]["x_m"]) == pytest.approx(xy[0], abs=1e-6)
            assert lines[i]["y_m"] == pytest.approx(xy[1])
        else:
            assert rows[i]["x_m"] == "" and lines[i]["x_m"] is None
        assert bool(int(rows[i]["fallback_height"])) == bool(first.data["fallback_height"][i])
    # the filtered track columns: present, parse, and agree with the result
    filtered = 0
    for r, row, line in zip(
        results, _by_result(rows, results), _by_result(lines, results), strict=True
    ):
        d = r.detections
        for i in range(len(d)):
            assert row[i]["height_source"] in ("measured", "remembered", "prior")
            txy = d.data["track_xy_m"][i]
            if np.all(np.isfinite(txy)):
                filtered += 1
                assert float(row[i]["track_x_m"]) == pytest.approx(txy[0], abs=1e-6)
                assert line[i]["track_y_m"] == pytest.approx(txy[1])
                v = d.data["track_velocity_mps"][i]
                assert float(row[i]["track_vx_mps"]) == pytest.approx(v[0], abs=1e-6)
                assert float(row[i]["track_vy_mps"]) == pytest.approx(v[1], abs=1e-6)
                assert float(row[i]["track_sigma_m"]) > 0
            else:
                assert row[i]["track_x_m"] == "" and line[i]["track_x_m"] is None
    assert filtered > 0
    mot = read_mot(out / "mot.txt")
    assert sorted(mot) == [r.index + 1 for r in results if len(r.detections)]
    np.testing.assert_allclose(mot[results[0].index + 1].xyxy, first.xyxy, atol=1e-3)
    assert _frames_in(out / "pano.mp4") == _frames_in(out / "radar.mp4") == len(results)
    assert (out / "events.csv").read_text().startswith("time_s,kind,zone,track_id")


def test_panorama_view_hatches_a_missing_sector(clip, frame_sets) -> None:
    pipe = _pipeline(clip)
    fs = frame_sets[0]
    full = PanoramaView().render(pipe.process(fs))
    frames = dict(fs.frames)
    frames["cam2"] = None
    down = PanoramaView().render(pipe.process(FrameSet(frames, fs.index, fs.timestamp_s)))
    assert full.shape == down.shape == (*pipe.camera.resolution_wh[::-1], 3)
    row = round(pipe.camera.cy)
    rear = slice(0, 30)  # columns 0..29 are cam2 only
    assert down[row, rear].mean() < 0.6 * full[row, rear].mean()  # darkened, hatched
    front = slice(370, 400)  # cam0 only: the display range shifts a little, nothing more
    diff = np.abs(down[row + 20, front].astype(int) - full[row + 20, front].astype(int))
    assert diff.max() <= 8
