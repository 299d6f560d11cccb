"""Frame sources: iterables and replay pacing, UVC Y16 decoding, flirpy adapter, recordings."""

from __future__ import annotations

import sys
import time
import types
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.io import Recording
from thermokit.sim import build_scenario
from thermokit.sources import (
    FlirpySource,
    FrameSource,
    IterableSource,
    RecordingSource,
    ReplayClock,
    UvcSource,
    counts_from_capture,
    recording_sources,
    simulator_sources,
)
from thermokit.sources import _sources as sources_module
from thermokit.thermal import ThermalFrame

W, H = 8, 6


def frame(cam: str, index: int, t: float, nuc: bool = False) -> ThermalFrame:
    return ThermalFrame(np.full((H, W), index, np.uint16), None, cam, index, t, nuc)


class FakeTime:
    """A clock whose sleep advances it: deterministic pacing tests."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.t += dt


# --- FrameSource / IterableSource / ReplayClock ------------------------------------------------


def test_iterable_source_reads_in_order_then_none() -> None:
    frames = [frame("cam0", i, 0.1 * i) for i in range(3)]
    with IterableSource("cam0", frames) as src:
        assert isinstance(src, FrameSource) and not src.live
        assert [f.frame_index for f in src] == [0, 1, 2]
        assert src.read() is None


def test_iterable_source_refuses_other_cameras() -> None:
    src = IterableSource("cam0", [frame("cam1", 0, 0.0)])
    with pytest.raises(InvalidInputError, match="got a frame of 'cam1'"):
        src.read()
    with pytest.raises(InvalidInputError, match="camera_id must be a non-empty string, got ''"):
        IterableSource("", [])
    with pytest.raises(InvalidInputError, match="camera_id must be a non-empty string, got 3"):
        RecordingSource("anywhere", 3)  # type: ignore[arg-type]


def test_replay_clock_paces_at_recorded_times() -> None:
    fake = FakeTime()
    replay = ReplayClock(2.0, clock=fake, sleep=fake.sleep)
    src = IterableSource(
        "cam0", [frame("cam0", i, 50.0 + 0.5 * i) for i in range(4)], replay=replay
    )
    assert src.live
    starts = []
    for _ in range(4):
        src.read()
        starts.append(fake.t)
    # at 2x, recorded 0.5 s steps are played 0.25 s apart, from the first read on
    assert np.allclose(np.diff(starts), 0.25)
    late = FakeTime()
    replay = ReplayClock(1.0, clock=late, sleep=late.sleep)
    replay.wait_until(0.0)
    late.t += 5.0  # the consumer fell behind: no sleeping until it catches up
    replay.wait_until(1.0)
    assert late.sleeps == []
    with pytest.raises(InvalidInputError, match="speed"):
        ReplayClock(0.0)


# --- UVC ----------------------------------------------------------------------------------------


def y16_bytes(image: np.ndarray) -> np.ndarray:
    return np.frombuffer(image.astype("<u2").tobytes(), dtype=np.uint8)


@pytest.mark.parametrize("layout", ["uint16", "row", "flat_rows", "flat"])
def test_counts_from_capture_layouts(layout: str, rng: np.random.Generator) -> None:
    image = rng.integers(0, 65536, (H, W), dtype=np.uint16)
    raw = {
        "uint16": image,
        "row": y16_bytes(image).reshape(1, W * H * 2),
        "flat_rows": y16_bytes(image).reshape(H, W * 2),
        "flat": y16_bytes(image),
    }[layout]
    out = counts_from_capture(raw, (W, H), 0)
    assert out.dtype == np.uint16 and out.shape == (H, W)
    assert np.array_equal(out, image)


def test_counts_from_capture_explains_wrong_frames() -> None:
    with pytest.raises(ThermokitError, match=r"shape \(1, 100\) uint8.*not 8x6.*resolution_wh"):
        counts_from_capture(np.zeros((1, 100), np.uint8), (W, H), "/dev/video0")
    with pytest.raises(ThermokitError, match=r"8-bit colour.*Y16"):
        counts_from_capture(np.zeros((H, W, 3), np.uint8), (W, H), 0)


def test_uvc_missing_device_fails_before_opening(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match=r"does not exist.*v4l2-ctl"):
        UvcSource("cam0", str(tmp_path / "video9"))
    if sys.platform.startswith("linux") and not Path("/dev/video97").exists():
        with pytest.raises(ThermokitIOError, match=r"video device 97 \(/dev/video97\) does not"):
            UvcSource("cam0", 97)
    with pytest.raises(InvalidInputError, match="index"):
        UvcSource("cam0", -1)
    with pytest.raises(InvalidInputError, match=r"resolution_wh must be positive, got \(320, 0\)"):
        UvcSource("cam0", str(tmp_path / "video9"), resolution_wh=(320, 0))  # before the device


class FakeCapture:
    """Stands in for cv2.VideoCapture: returns Y16 frames as OpenCV 4.x did, (1, W·H·2)."""

    opened = True
    instances: ClassVar[list[FakeCapture]] = []

    def __init__(self, device: object, backend: int) -> None:
        self.device, self.backend = device, backend
        self.props: dict[int, float] = {}
        self.count = 0
        self.released = False
        FakeCapture.instances.append(self)

    def isOpened(self) -> bool:  # OpenCV's name
        return self.opened

    def set(self, prop: int, value: float) -> bool:
        self.props[prop] = value
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.count >= 3:
            return False, None
        image = np.full((H, W), 1000 + self.count, np.uint16)
        image[0, 0] = 65535
        self.count += 1
        return True, y16_bytes(image).reshape(1, -1)

    def release(self) -> None:
        self.released = True


def test_uvc_source_with_a_fake_capture(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    device = tmp_path / "video0"
    device.touch()
    monkeypatch.setattr(sources_module.cv2, "VideoCapture", FakeCapture)
    fake = FakeTime(7.0)
    src = UvcSource("cam2", str(device), resolution_wh=(W, H), fps=27, clock=fake)
    cap = FakeCapture.instances[-1]
    assert cap.backend == cv2.CAP_V4L2
    assert cap.props[cv2.CAP_PROP_CONVERT_RGB] == 0
    assert cap.props[cv2.CAP_PROP_FORMAT] == -1
    assert cap.props[cv2.CAP_PROP_FOURCC] == cv2.VideoWriter_fourcc(*"Y16 ")
    assert (cap.props[cv2.CAP_PROP_FRAME_WIDTH], cap.props[cv2.CAP_PROP_FRAME_HEIGHT]) == (W, H)
    frames = []
    for _ in range(3):
        frames.append(src.read())
        fake.t += 0.037
    assert [f.frame_index for f in frames] == [0, 1, 2]
    assert [f.timestamp_s for f in frames] == pytest.approx([7.0, 7.037, 7.074])
    assert frames[1].image[1, 1] == 1001 and frames[1].image[0, 0] == 65535
    assert frames[0].camera_id == "cam2" and not frames[0].nuc
    assert src.read() is None  # the device stopped
    src.close()
    assert cap.released and src.read() is None


def test_uvc_source_that_cannot_open(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    device = tmp_path / "video0"
    device.touch()

    class Closed(FakeCapture):
        opened = False

    monkeypatch.setattr(sources_module.cv2, "VideoCapture", Closed)
    with pytest.raises(ThermokitIOError, match="could not open video device"):
        UvcSource("cam0", str(device))


# --- flirpy -------------------------------------------------------------------------------------


def test_flirpy_missing_gives_the_pip_command(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("flirpy", "flirpy.camera", "flirpy.camera.lepton", "flirpy.camera.boson"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(ThermokitError, match="pip install flirpy"):
        FlirpySource("cam0", "lepton")
    with pytest.raises(InvalidInputError, match="'lepton' or 'boson'"):
        FlirpySource("cam0", "tau")


def install_fake_flirpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fake flirpy modules: a Lepton with telemetry and a Boson with an FFC-state query."""

    class Lepton:
        def __init__(self) -> None:
            self.frame_count, self.status, self.closed = 0, 0, False

        def grab(self, device_id: int | None = None) -> np.ndarray:
            self.frame_count += 2  # the camera's own counter: every other frame reaches us
            self.status = (2 << 4) if self.frame_count == 4 else (3 << 4)  # FFC in progress
            return np.full((H, W), 3000, np.uint16)

        def close(self) -> None:
            self.closed = True

    class Boson:
        conn = object()

        def grab(self, device_id: int | None = None) -> np.ndarray:
            return np.full((H, W), 4000, np.uint16)

        def get_ffc_state(self) -> int:
            return 2

    pkg, cam = types.ModuleType("flirpy"), types.ModuleType("flirpy.camera")
    lepton, boson = (
        types.ModuleType("flirpy.camera.lepton"),
        types.ModuleType("flirpy.camera.boson"),
    )
    lepton.Lepton, boson.Boson = Lepton, Boson  # type: ignore[attr-defined]
    for name, module in [
        ("flirpy", pkg),
        ("flirpy.camera", cam),
        ("flirpy.camera.lepton", lepton),
        ("flirpy.camera.boson", boson),
    ]:
        monkeypatch.setitem(sys.modules, name, module)


def test_flirpy_lepton_telemetry(monkeypatch: pytest.MonkeyPatch) -> None:
    install_fake_flirpy(monkeypatch)
    with FlirpySource("cam1", "lepton", clock=FakeTime(3.0)) as src:
        frames = [src.read() for _ in range(3)]
        camera = src._camera
    assert [f.frame_index for f in frames] == [2, 4, 6]  # from telemetry: gaps are visible
    assert [f.nuc for f in frames] == [False, True, False]
    assert frames[0].image.dtype == np.uint16 and frames[0].timestamp_s == 3.0
    assert camera.closed


def test_flirpy_boson_ffc_state(monkeypatch: pytest.MonkeyPatch) -> None:
    install_fake_flirpy(monkeypatch)
    src = FlirpySource("cam0", "boson")
    first, second = src.read(), src.read()
    assert (first.frame_index, second.frame_index) == (0, 1) and first.nuc
    src.close()
    assert src.read() is None


# --- recordings ---------------------------------------------------------------------------------


def make_recording(folder: Path, rng: np.random.Generator) -> dict[str, list[ThermalFrame]]:
    """Two cameras at 27 Hz, cam1 3 ms behind, cam1 dropping frame 3, a NUC frame on cam0."""
    written: dict[str, list[ThermalFrame]] = {"cam0": [], "cam1": []}
    with Recording.create(folder, ["cam0", "cam1"]) as rec:
        for i in range(8):
            for cam, lag in (("cam0", 0.0), ("cam1", 0.003)):
                if cam == "cam1" and i == 3:
                    continue
                image = rng.integers(0, 16384, (H, W), dtype=np.uint16)
                f = ThermalFrame(
                    image, None, cam, i, 10.0 + i / 27.0 + lag, cam == "cam0" and i == 5
                )
                rec.append(f)
                written[cam].append(f)
    return written


def test_recording_source_replays_one_camera(tmp_path: Path, rng: np.random.Generator) -> None:
    written = make_recording(tmp_path / "rec", rng)
    with RecordingSource(tmp_path / "rec", "cam1") as src:
        got = list(src)
    want = written["cam1"]
    assert [f.frame_index for f in got] == [f.frame_index for f in want] == [0, 1, 2, 4, 5, 6, 7]
    assert [f.timestamp_s for f in got] == pytest.approx([f.timestamp_s for f in want])
    assert all(np.array_equal(g.image, w.image) for g, w in zip(got, want, strict=True))
    nuc = [f.frame_index for f in RecordingSource(tmp_path / "rec", "cam0") if f.nuc]
    assert nuc == [5]


def test_recording_sources_share_a_replay_clock(tmp_path: Path, rng: np.random.Generator) -> None:
    make_recording(tmp_path / "rec", rng)
    sources = recording_sources(tmp_path / "rec", realtime=True, speed=4.0)
    assert list(sources) == ["cam0", "cam1"] and all(s.live for s in sources.values())
    start = time.monotonic()
    counts = {cam: sum(1 for _ in src) for cam, src in sources.items()}
    elapsed = time.monotonic() - start
    assert counts == {"cam0": 8, "cam1": 7}
    # cam0 spans 7/27 s of recording, cam1 then replays on the same (already late) clock
    assert elapsed >= (7 / 27.0) / 4.0 - 1e-3
    assert elapsed < 2.0


def test_recording_errors(tmp_path: Path, rng: np.random.Generator) -> None:
    with pytest.raises(ThermokitIOError, match=r"recording folder .* does not exist"):
        RecordingSource(tmp_path / "none", "cam0")
    with pytest.raises(ThermokitIOError, match="does not exist"):
        recording_sources(tmp_path / "none")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ThermokitIOError, match="not a recording"):
        RecordingSource(tmp_path / "empty", "cam0")
    make_recording(tmp_path / "rec", rng)
    with pytest.raises(InvalidInputError, match=r"no camera 'cam7'.*cam0"):
        RecordingSource(tmp_path / "rec", "cam7")


# --- simulator ----------------------------------------------------------------------------------


def test_simulator_sources_deliver_the_rig_frames() -> None:
    scenario = build_scenario("blindspot", seed=3, duration_s=0.12)
    schedules = {cam: [t for t in s if not t.dropped] for cam, s in scenario.schedules.items()}
    sources = simulator_sources(scenario)
    assert list(sources) == scenario.rig.names == ["cam0", "cam1", "cam2", "cam3"]
    for cam in reversed(scenario.rig.names):  # any order: frames are routed per camera
        with sources[cam] as src:
            got = list(src)
        want = schedules[cam]
        assert [f.frame_index for f in got] == [t.frame_index for t in want]
        assert [f.timestamp_s for f in got] == pytest.approx([t.timestamp_s for t in want])
        assert all(f.camera_id == cam and f.image.shape == (240, 320) for f in got)
        assert got[0].image.dtype == np.uint16 and got[0].radiometry is not None
