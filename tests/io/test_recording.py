"""thermokit.io.Recording: write / read round trip, damaged files, frame sets."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.io import Recording
from thermokit.thermal import LinearRadiometry, ThermalFrame

RAD = LinearRadiometry(0.01, -40.0)


def _write(folder, rng, n=5, cams=("cam0", "cam1"), drop=()):
    frames = []
    with Recording.create(folder, list(cams), radiometry=RAD, metadata={"note": "t"}) as rec:
        for i in range(n):
            for k, cid in enumerate(cams):
                if (cid, i) in drop:
                    continue
                img = rng.integers(0, 2**14, (12, 16), dtype=np.uint16)
                f = ThermalFrame(img, RAD, cid, i, i / 27 + 0.004 * k, nuc=(i == 2))
                rec.append(f)
                frames.append(f)
    return frames


def test_round_trip_frames_timestamps_flags(tmp_path, rng) -> None:
    written = _write(tmp_path / "rec", rng)
    rec = Recording.open(tmp_path / "rec")
    assert len(rec) == len(written) == 10 and rec.camera_ids == ["cam0", "cam1"]
    back = list(rec.frames())
    assert [f.timestamp_s for f in back] == sorted(f.timestamp_s for f in written)
    for a, b in zip(sorted(written, key=lambda f: f.timestamp_s), back, strict=True):
        np.testing.assert_array_equal(a.image, b.image)
        assert (a.camera_id, a.frame_index, a.timestamp_s, a.nuc) == (
            b.camera_id, b.frame_index, b.timestamp_s, b.nuc)  # fmt: skip
        assert b.radiometry == RAD
    assert [f.frame_index for f in rec.frames("cam1")] == list(range(5))
    assert rec.metadata == {"note": "t"} and rec.skipped == []
    assert rec.groundtruth.rig is None and rec.groundtruth.tracks is None
    assert rec.groundtruth.boxes is None and rec.groundtruth.registration is None


def test_empty_recording(tmp_path) -> None:
    Recording.create(tmp_path / "e", ["cam0"]).close()
    rec = Recording.open(tmp_path / "e")
    assert len(rec) == 0 and list(rec.frames()) == [] and list(rec.frame_sets(0.01)) == []


def test_frame_sets_group_by_time_with_dropped_camera(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng, n=4, drop={("cam1", 2)})
    sets = list(Recording.open(tmp_path / "r").frame_sets(0.015))
    assert len(sets) == 4
    assert sets[2].missing() == ["cam1"] and sets[2].frames["cam0"].frame_index == 2
    assert sets[1].skew_s == pytest.approx(0.004)
    with pytest.raises(InvalidInputError, match="tolerance_s"):
        list(Recording.open(tmp_path / "r").frame_sets(0))


def test_truncated_png_is_skipped_and_counted(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng, n=3)
    png = tmp_path / "r" / "frames" / "cam0" / "000001.png"
    png.write_bytes(png.read_bytes()[:40])
    (tmp_path / "r" / "frames" / "cam1" / "000002.png").unlink()
    rec = Recording.open(tmp_path / "r")
    assert len(list(rec.frames())) == 4
    assert len(rec.skipped) == 2 and "000001.png" in rec.skipped[0][0]


def test_truncated_last_csv_row_is_skipped(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng, n=2)
    csv = tmp_path / "r" / "frames.csv"
    csv.write_text(csv.read_text() + "cam0,7,0.5")
    rec = Recording.open(tmp_path / "r")
    assert len(rec) == 4 and "truncated" in rec.skipped[0][1]


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        (lambda d: (d / "recording.yaml").unlink(), "recording.yaml is missing"),
        (lambda d: (d / "recording.yaml").write_text("cameras: [1, 2\n"), "not valid YAML"),
        (lambda d: (d / "recording.yaml").write_text("format: other\n"), "not a thermokit"),
        (lambda d: (d / "frames.csv").unlink(), "frames.csv is missing"),
        (lambda d: (d / "frames.csv").write_text("a,b\n"), "must start with the header"),
        (
            lambda d: (d / "frames.csv").write_text(
                "camera_id,frame_index,timestamp_s,nuc,file\ncamX,0,0.0,0,f.png\ncam0,1,0.1,0,g\n"
            ),
            "line 2 is malformed",
        ),
    ],
)
def test_malformed_index_files(tmp_path, rng, damage, match) -> None:
    _write(tmp_path / "r", rng, n=1)
    damage(tmp_path / "r")
    with pytest.raises(ThermokitIOError, match=match):
        Recording.open(tmp_path / "r")


def test_existing_folder_is_refused_unless_overwrite(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng, n=1)
    with pytest.raises(ThermokitIOError, match="exists and is not empty"):
        Recording.create(tmp_path / "r", ["cam0"])
    Recording.create(tmp_path / "r", ["cam9"], overwrite=True).close()
    assert Recording.open(tmp_path / "r").camera_ids == ["cam9"]


def test_append_errors(tmp_path) -> None:
    with Recording.create(tmp_path / "r", ["cam0"]) as rec:
        with pytest.raises(InvalidInputError, match="not in this recording"):
            rec.append(ThermalFrame(np.zeros((4, 4), np.uint16), camera_id="cam5"))
        with pytest.raises(InvalidInputError, match="ThermalFrame"):
            rec.append(np.zeros((4, 4), np.uint16))  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="cameras must be"):
        Recording.create(tmp_path / "x", [])


def test_groundtruth_tables_round_trip(tmp_path) -> None:
    with Recording.create(tmp_path / "r", ["cam0"]) as rec:
        rec.write_table(
            "tracks",
            {
                "time_s": [0.0, 1 / 3],
                "object_id": [1, 2],
                "class": ["person", "car"],
                "x_m": [1.25, np.nan],
            },
        )
        rec.write_boxes("cam0", [0, 3], [1, 2], [[1.5, 2.0, 11.0, 30.25], [0, 0, 5, 5]],
                        [1, 3], [1.0, 0.5])  # fmt: skip
    gt = Recording.open(tmp_path / "r").groundtruth
    t = gt.tracks
    assert t["time_s"][1] == 1 / 3 and list(t["class"]) == ["person", "car"]
    assert t["x_m"][0] == 1.25 and np.isnan(t["x_m"][1])
    b = gt.boxes["cam0"]
    np.testing.assert_array_equal(b["frame_index"], [0, 3])
    np.testing.assert_allclose(b["xyxy"][0], [1.5, 2.0, 11.0, 30.25])
    assert list(b["class_id"]) == [1, 3] and list(b["visibility"]) == [1.0, 0.5]
