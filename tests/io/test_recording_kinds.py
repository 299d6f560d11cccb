"""thermokit.io.Recording with depth and colour cameras next to thermal ones."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.io import ImageFrame, Recording
from thermokit.thermal import LinearRadiometry, ThermalFrame

RAD = LinearRadiometry(0.01, -40.0)
KINDS = {"depth": "depth", "rgb": "color"}


def _depth(rng, h=12, w=16):
    d = rng.uniform(0.4, 6.0, (h, w)).astype(np.float32)
    d[0, 0], d[0, 1], d[0, 2], d[0, 3] = np.nan, 0.0, np.inf, -1.0
    return d


def _write(folder, rng, n=3, scale=1000.0):
    depths, rgbs = [], []
    with Recording.create(folder, ["thermal", "depth", "rgb"], kinds=KINDS,
                          radiometry={"thermal": RAD}, depth_scale=scale) as rec:  # fmt: skip
        for i in range(n):
            counts = rng.integers(5000, 7000, (12, 16), dtype=np.uint16)
            rec.append(ThermalFrame(counts, RAD, "thermal", i, i / 25 + 0.011, nuc=(i == 1)))
            depths.append(_depth(rng))
            rec.append_image("depth", i, i / 30, depths[-1])
            rgbs.append(rng.integers(0, 256, (12, 16, 3), dtype=np.uint8))
            rec.append_image("rgb", i, i / 30 + 0.004, rgbs[-1])
    return depths, rgbs


def test_depth_and_colour_round_trip(tmp_path, rng) -> None:
    depths, rgbs = _write(tmp_path / "r", rng)
    rec = Recording.open(tmp_path / "r")
    assert rec.camera_ids == ["thermal", "depth", "rgb"] and rec.thermal_ids == ["thermal"]
    assert [rec.kind(c) for c in rec.camera_ids] == ["thermal", "depth", "color"]
    assert rec.depth_scale("depth") == 1000.0
    back = list(rec.images("depth"))
    assert [f.frame_index for f in back] == [0, 1, 2]
    for want, got in zip(depths, back, strict=True):
        assert isinstance(got, ImageFrame) and got.kind == "depth"
        assert got.image.dtype == np.float32
        no_data = ~(np.isfinite(want) & (want > 0))
        np.testing.assert_array_equal(np.isnan(got.image), no_data)
        # stored in millimetres: at most half a millimetre off
        assert np.nanmax(np.abs(got.image - want)[~no_data]) <= 0.0005 + 1e-6
    for want, got in zip(rgbs, rec.images("rgb"), strict=True):
        np.testing.assert_array_equal(got.image, want)
        assert got.timestamp_s == pytest.approx(got.frame_index / 30 + 0.004)


def test_thermal_only_views_ignore_other_kinds(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng)
    rec = Recording.open(tmp_path / "r")
    assert {f.camera_id for f in rec.frames()} == {"thermal"}
    sets = list(rec.frame_sets(tolerance_s=0.01))
    assert len(sets) == 3 and all(sorted(s.present()) == ["thermal"] for s in sets)
    thermal = list(rec.images("thermal"))
    assert [f.nuc for f in thermal] == [False, True, False]
    assert thermal[0].image.dtype == np.float32 and thermal[0].kind == "thermal"


def test_depth_scale_changes_what_is_stored(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng, n=1, scale=5000.0)  # TUM RGB-D's scale
    cfg = yaml.safe_load((tmp_path / "r" / "recording.yaml").read_text())
    assert cfg["cameras"]["depth"] == {"kind": "depth", "depth_scale": 5000.0}
    rec = Recording.open(tmp_path / "r")
    (frame,) = rec.images("depth")
    assert np.nanmax(frame.image) <= 65535 / 5000.0


def test_wrong_frames_for_the_kind_are_refused(tmp_path, rng) -> None:
    with Recording.create(tmp_path / "r", ["thermal", "depth", "rgb"], kinds=KINDS,
                          radiometry={"thermal": RAD}) as rec:  # fmt: skip
        with pytest.raises(InvalidInputError, match="append_image"):
            rec.append(ThermalFrame(np.zeros((4, 4), np.uint16), RAD, "depth", 0, 0.0))
        with pytest.raises(InvalidInputError, match="append\\(ThermalFrame\\)"):
            rec.append_image("thermal", 0, 0.0, np.zeros((4, 4), np.float32))
        with pytest.raises(InvalidInputError, match="float metres"):
            rec.append_image("depth", 0, 0.0, np.zeros((4, 4), np.uint16))
        with pytest.raises(InvalidInputError, match="uint8 RGB"):
            rec.append_image("rgb", 0, 0.0, np.zeros((4, 4), np.uint8))
        with pytest.raises(InvalidInputError, match="smaller depth_scale"):
            rec.append_image("depth", 0, 0.0, np.full((4, 4), 70.0, np.float32))
        with pytest.raises(InvalidInputError, match="frame_index"):
            rec.append_image("rgb", -1, 0.0, np.zeros((4, 4, 3), np.uint8))
        with pytest.raises(InvalidInputError, match="timestamp_s"):
            rec.append_image("rgb", 0, float("nan"), np.zeros((4, 4, 3), np.uint8))
        with pytest.raises(InvalidInputError, match="not in this recording"):
            rec.append_image("cam9", 0, 0.0, np.zeros((4, 4, 3), np.uint8))
    rec = Recording.open(tmp_path / "r")
    with pytest.raises(InvalidInputError, match="images\\('rgb'\\)"):
        list(rec.frames("rgb"))
    with pytest.raises(InvalidInputError, match="not a depth camera"):
        rec.depth_scale("rgb")


@pytest.mark.parametrize(
    ("kinds", "scale", "match"),
    [({"depth": "lidar"}, 1000.0, "kind must be one of"), ({"cam9": "depth"}, 1000.0,
     "not in cameras"), ({"depth": "depth"}, 0.0, "depth_scale must be > 0")],
)  # fmt: skip
def test_bad_kinds_at_create(tmp_path, kinds, scale, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Recording.create(tmp_path / "r", ["depth"], kinds=kinds, depth_scale=scale)


def test_bad_kind_in_yaml_and_damaged_images(tmp_path, rng) -> None:
    _write(tmp_path / "r", rng)
    path = tmp_path / "r" / "frames" / "depth" / "000001.png"
    path.write_bytes(path.read_bytes()[:40])  # truncated
    rgb = tmp_path / "r" / "frames" / "rgb" / "000002.png"
    depth0 = (tmp_path / "r" / "frames" / "depth" / "000000.png").read_bytes()
    rgb.write_bytes(depth0)  # a 16-bit grey PNG where colour belongs
    rec = Recording.open(tmp_path / "r")
    assert [f.frame_index for f in rec.images("depth")] == [0, 2]
    assert [f.frame_index for f in rec.images("rgb")] == [0, 1]
    reasons = dict(rec.skipped)
    assert "frames/rgb/000002.png" in reasons and "RGB" in reasons["frames/rgb/000002.png"]
    assert "frames/depth/000001.png" in reasons
    cfg_path = tmp_path / "r" / "recording.yaml"
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["cameras"]["depth"]["kind"] = "sonar"
    cfg_path.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ThermokitIOError, match="kind 'sonar'"):
        Recording.open(tmp_path / "r")
    cfg["cameras"]["depth"] = {"kind": "depth", "depth_scale": -3}
    cfg_path.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ThermokitIOError, match="depth_scale"):
        Recording.open(tmp_path / "r")


def test_open_frames_reads_the_thermal_camera_of_a_mixed_recording(tmp_path, rng) -> None:
    from thermokit.io import open_frames

    _write(tmp_path / "r", rng)
    seq = open_frames([tmp_path / "r"])  # one thermal camera: no --camera needed
    frames = list(seq)
    assert [f.number for f in frames] == [1, 3] and seq.skipped["nuc"] == 1
    assert frames[0].image.dtype == np.float32  # °C through the radiometry
    raw = list(open_frames([tmp_path / "r"], celsius=False))
    assert raw[0].image.dtype == np.uint16
    np.testing.assert_allclose(RAD.celsius_from_counts(raw[0].image), frames[0].image, atol=1e-3)
    with pytest.raises(InvalidInputError, match="no thermal camera 'depth'"):
        open_frames([tmp_path / "r"], camera="depth")


def test_hdr_camera_round_trips_16_bit_linear_grey(tmp_path) -> None:
    rec = Recording.create(tmp_path / "r", ["hdr"], kinds={"hdr": "hdr"})
    img = np.random.default_rng(3).integers(0, 65536, size=(6, 8), dtype=np.uint16)
    rec.append_image("hdr", 0, 0.0, img)
    with pytest.raises(InvalidInputError, match="uint16 linear grey"):
        rec.append_image("hdr", 1, 0.1, img.astype(np.uint8))
    rec.close()
    back = Recording.open(tmp_path / "r")
    assert back.kind("hdr") == "hdr"
    (frame,) = list(back.images("hdr"))
    assert frame.image.dtype == np.uint16
    np.testing.assert_array_equal(frame.image, img)
