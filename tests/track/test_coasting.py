"""CoastingTracker: one stage for box tracking + id bridging + coasting through blind spells."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.camera import CylindricalCamera
from thermokit.detect import Detections
from thermokit.geometry import transform_from
from thermokit.localize import Localizer
from thermokit.thermal import FrameInfo
from thermokit.track import ByteTrack, CoastingTracker, Reacquirer

WIDTH = 720  # panorama columns
RATE_HZ = 20.0


def _localizer() -> Localizer:
    camera = CylindricalCamera((WIDTH, 300), cy=60.0)
    return Localizer(camera, transform_from(np.eye(3), (0.0, 0.0, 1.85)))


def _people(centres: list[float], temperature_c: float = 33.0) -> Detections:
    """Boxes 10 px wide, rows 70..100 (≈ 5 m away), x1 in [−0.5, W); a detector column."""
    cx = np.asarray(centres, float).reshape(-1)
    xyxy = np.stack([cx - 5, np.full_like(cx, 70.0), cx + 5, np.full_like(cx, 100.0)], 1)
    xyxy[:, [0, 2]] -= (np.floor((xyxy[:, 0] + 0.5) / WIDTH) * WIDTH)[:, None]
    temp = np.full(len(cx), temperature_c, np.float32)
    return Detections(xyxy.astype(np.float32), np.full(len(cx), 0.9, np.float32), None, None,
                      {"temperature_max_c": temp})  # fmt: skip


def _stage(max_coast_s: float = 0.5, localizer: Localizer | None = None) -> CoastingTracker:
    localizer = localizer or _localizer()
    return CoastingTracker(
        ByteTrack(wrap_width=WIDTH, frame_rate=RATE_HZ),
        Reacquirer(WIDTH, RATE_HZ, max_coast_s=max_coast_s),
        localize=localizer.update,
    )


def _frame(index: int, blind: np.ndarray | None = None) -> FrameInfo:
    return FrameInfo(index, index / RATE_HZ, blind)


def test_a_track_coasts_through_a_blind_spell_and_keeps_its_id() -> None:
    loc = _localizer()
    stage = _stage(max_coast_s=0.5, localizer=loc)  # 0.5 s = 10 frame sets at 20 Hz
    blind = np.zeros(WIDTH, bool)
    blind[100:160] = True
    shown: dict[int, Detections] = {}
    for f in range(50):
        a = 100.0 + min(f, 19)  # walks 1 px per frame set, stops in the blind sector
        spell = 20 <= f < 34
        people = [400.0] if spell else [a, 400.0]  # the detector is blind there
        shown[f] = stage.update(loc.update(_people(people)), _frame(f, blind if spell else None))
    a_id, b_id = shown[19].tracker_id.tolist()
    coasted = [f for f, d in shown.items() if d.data["coasted"].any()]
    # shown on its prediction from the first blind frame set, at most max_coast_s after it
    # vanished (last seen at 19)
    assert coasted == list(range(20, 30))
    assert (coasted[-1] - 19) / RATE_HZ <= 0.5
    for f in coasted:
        d = shown[f]
        assert d.tracker_id.tolist() == [b_id, a_id] and d.data["coasted"].tolist() == [0, 1]
        assert np.isnan(d.data["temperature_max_c"][1])  # no detector statistics there
        assert np.all(np.isfinite(d.data["ground_xy_m"][1]))  # localised forecast box
        assert d.confidence[1] == 0.0
    for f in range(30, 34):
        assert shown[f].tracker_id.tolist() == [b_id]  # coasted long enough: not shown
    assert stage.coasting()[0].tolist() == []  # re-found: nothing held any more
    assert shown[34].tracker_id.tolist() == [b_id]  # ByteTrack's new track: unconfirmed
    for f in range(35, 50):  # re-found where it stopped: the same id
        assert shown[f].tracker_id.tolist() == [a_id, b_id]
        assert not shown[f].data["coasted"].any()
    assert stage.reacquirer is not None and stage.reacquirer.bridged == 1  # ByteTrack lost it


def test_coasting_holds_the_last_ground_position_for_the_zones() -> None:
    loc = _localizer()
    stage = _stage(localizer=loc)
    blind = np.zeros(WIDTH, bool)
    blind[80:120] = True
    for f in range(10):
        last = stage.update(loc.update(_people([100.0])), _frame(f))
    stage.update(loc.update(_people([])), _frame(10, blind))
    ids, xy_m = stage.coasting()
    assert ids.tolist() == last.tracker_id.tolist()
    np.testing.assert_array_equal(xy_m, last.data["ground_xy_m"])
    no_reacquirer = CoastingTracker(ByteTrack())
    ids, xy_m = no_reacquirer.coasting()
    assert ids.shape == (0,) and ids.dtype == np.int64 and xy_m.shape == (0, 2)


def test_a_frame_info_is_required_with_a_reacquirer() -> None:
    stage = _stage()
    with pytest.raises(InvalidInputError, match=r"CoastingTracker.update\(\) needs .*FrameInfo"):
        stage.update(_people([100.0]))
    with pytest.raises(InvalidInputError, match=r"blind_columns must have shape \(720,\)"):
        stage.update(_people([100.0]), _frame(0, np.zeros(10, bool)))
    assert stage.tracker.frame_id == 0  # refused before anything changed
    with pytest.raises(InvalidInputError, match=r"takes thermokit\.detect\.Detections"):
        stage.update(np.zeros((1, 4)), _frame(0))  # type: ignore[arg-type]
    # without a reacquirer the frame is optional: ByteTrack plus the coasted column
    plain = CoastingTracker(ByteTrack(wrap_width=WIDTH))
    out = plain.update(_people([100.0]))
    assert out.tracker_id.tolist() == [1] and out.data["coasted"].tolist() == [False]


def test_bad_components_are_refused() -> None:
    with pytest.raises(InvalidInputError, match=r"forecast_xyxy\(\) method like"):
        CoastingTracker(Reacquirer(WIDTH, RATE_HZ))  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="reacquirer must be"):
        CoastingTracker(ByteTrack(), reacquirer=object())  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="localize must be a callable"):
        CoastingTracker(ByteTrack(), localize=3)  # type: ignore[arg-type]


def test_zero_detections() -> None:
    loc = _localizer()
    stage = _stage(localizer=loc)
    blind = np.zeros(WIDTH, bool)
    blind[:50] = True
    for f, cols in enumerate((None, blind)):  # nothing tracked yet, then blind: nothing shown
        out = stage.update(loc.update(_people([])), _frame(f, cols))
        assert len(out) == 0 and out.xyxy.shape == (0, 4)
        assert out.data["coasted"].shape == (0,) and out.data["ground_xy_m"].shape == (0, 2)
    for f in range(2, 6):
        stage.update(loc.update(_people([300.0])), _frame(f))
    blind[280:320] = True
    out = stage.update(loc.update(_people([])), _frame(6, blind))  # only the coasting row
    assert len(out) == 1 and out.data["coasted"].tolist() == [True]


def _scene(num_frames: int, rng: np.random.Generator) -> list[tuple[Detections, np.ndarray]]:
    """Four people, noisy boxes, random misses, three blind spells: per frame set, the inputs.

    One person crosses the seam, one stops in a blind spell; one spell is longer than
    max_coast_s. Per frame set: the detector's output and the blind columns.
    """
    spells = [(30, 46, 95, 170), (60, 72, 280, 350), (80, 118, 470, 530)]  # frames, columns
    frames = []
    for f in range(num_frames):
        centres = [
            100.0 + min(f, 31) * 1.5,  # stops at frame 31 inside the first spell
            350.0 - 0.5 * f,
            (700.0 + 1.5 * f) % WIDTH,  # crosses the seam
            500.0,
        ]
        blind = np.zeros(WIDTH, bool)
        for f0, f1, c0, c1 in spells:
            if f0 <= f < f1:
                blind[c0:c1] = True
        keep = []
        for c in centres:
            cols = np.mod(np.arange(np.floor(c - 5), np.ceil(c + 5) + 1).astype(int), WIDTH)
            keep.append(not blind[cols].any() and rng.random() > 0.05)
        seen = [c + rng.normal(0.0, 0.3) for c, k in zip(centres, keep, strict=True) if k]
        frames.append((_people(seen, 30.0 + rng.random()), blind))
    return frames


def _reference(
    tracker: ByteTrack, re: Reacquirer, loc: Localizer, dets: Detections, frame: FrameInfo
) -> Detections:
    """The manual sequence the PanoTherm pipeline ran before the stage existed (the spec).

    Forecast, one joint localisation of detections + forecasts in blind columns, update,
    reacquire, coast the lost ones.
    """
    blind = frame.blind_columns
    n = len(dets)
    data = {**dets.data, "coasted": np.zeros(n, bool)}
    dets = Detections(dets.xyxy, dets.confidence, dets.class_id, dets.tracker_id, data)
    ahead = None
    if blind is not None and blind.any():
        ids, xyxy = tracker.forecast_xyxy()
        centre = np.floor(0.5 * (xyxy[:, 0] + xyxy[:, 2]) + 0.5).astype(np.int64) % WIDTH
        keep = blind[centre]
        if keep.any():
            xyxy = xyxy[keep]
            xyxy[:, [0, 2]] -= (np.floor((xyxy[:, 0] + 0.5) / WIDTH) * WIDTH)[:, None]
            m = len(xyxy)
            fill = {
                k: np.full((m, *v.shape[1:]), np.nan if v.dtype.kind == "f" else 0, v.dtype)
                for k, v in data.items()
            }
            fill["coasted"] = np.ones(m, bool)
            ahead = Detections(xyxy.astype(np.float32), np.zeros(m, np.float32),
                               np.zeros(m, np.int64), ids[keep], fill)  # fmt: skip
    if ahead is None:
        located = loc.update(dets)
    else:
        both = loc.update(Detections.merge([dets, ahead]))
        located, ahead = both[np.arange(n)], both[np.arange(n, len(both))]
    located = re.update(tracker.update(located), frame)
    if ahead is None:
        return located
    lost_ids, _, _ = tracker.lost_xyxy()
    ahead = ahead[np.isin(ahead.tracker_id, lost_ids)]
    ids, index = re.coast(ahead.tracker_id, ahead.xyxy, frame, located.tracker_id)
    if not len(ids):
        return located
    return Detections.merge([located, ahead[index].with_tracker_id(ids)])


def _same_rows(a: Detections, b: Detections) -> None:
    for name in ("xyxy", "confidence", "class_id", "tracker_id"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name
    assert set(a.data) == set(b.data)
    for key, x in a.data.items():
        y = b.data[key]
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), key


def test_the_stage_gives_exactly_the_rows_of_the_old_manual_sequence() -> None:
    rng = np.random.default_rng(17)
    scene = _scene(130, rng)
    loc = _localizer()
    stage = _stage(max_coast_s=1.0, localizer=loc)
    ref_tracker = ByteTrack(wrap_width=WIDTH, frame_rate=RATE_HZ)
    ref_re = Reacquirer(WIDTH, RATE_HZ, max_coast_s=1.0)
    coasted = 0
    for f, (dets, blind) in enumerate(scene):
        frame = _frame(f, blind if blind.any() else None)
        expected = _reference(ref_tracker, ref_re, loc, dets, _frame(f, blind))
        got = stage.update(loc.update(dets), frame)
        _same_rows(got, expected)
        for x, y in zip(stage.coasting(), ref_re.coasting(), strict=True):
            assert x.tobytes() == y.tobytes()
        coasted += int(expected.data["coasted"].sum())
    # the scene exercised what is compared: coasting rows and bridged ids
    assert coasted >= 20 and ref_re.bridged >= 1
    assert stage.reacquirer is not None and stage.reacquirer.bridged == ref_re.bridged


def test_without_a_reacquirer_the_stage_is_the_box_tracker() -> None:
    scene = _scene(60, np.random.default_rng(3))
    stage = CoastingTracker(ByteTrack(wrap_width=WIDTH, frame_rate=RATE_HZ))
    ref = ByteTrack(wrap_width=WIDTH, frame_rate=RATE_HZ)
    for f, (dets, blind) in enumerate(scene):
        got = stage.update(dets, _frame(f, blind))
        expected = ref.update(dets)
        assert not got.data["coasted"].any()
        data = {**expected.data, "coasted": np.zeros(len(expected), bool)}
        _same_rows(got, Detections(expected.xyxy, expected.confidence, expected.class_id,
                                   expected.tracker_id, data))  # fmt: skip
    stage.reset()
    assert stage.tracker.num_tracks == 0
