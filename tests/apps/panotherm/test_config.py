"""PanoTherm YAML configuration: the example, unknown keys, paths, values."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from thermokit import ThermokitError, ThermokitIOError
from thermokit.apps.panotherm import (
    ConfigError,
    RecordingSourceConfig,
    UvcSourceConfig,
    config_from_dict,
    load_config,
)
from thermokit.apps.panotherm import _config as config_module
from thermokit.apps.panotherm._defaults import panorama_camera_from_config
from thermokit.detect import BlobConfig, HotSpotDetector
from thermokit.pano import DEFAULT_PROJECTION_RADIUS_M, panorama_camera_for_rig
from thermokit.sim import panotherm_rig
from thermokit.thermal import LeptonRadiometry, LinearRadiometry
from thermokit.track import ByteTrack

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "panotherm.yaml"


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """A folder holding a recording folder with rig and registration files, as the example expects.

    A simulated recording keeps its true ones in groundtruth/.
    """
    truth = tmp_path / "panotherm_sim" / "groundtruth"
    truth.mkdir(parents=True)
    (truth / "rig.yaml").write_text("%YAML:1.0\n")
    (truth / "registration.yaml").write_text("%YAML:1.0\n")
    return tmp_path


def write(folder: Path, data: dict, name: str = "run.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(data))
    return path


def minimal(**extra: object) -> dict:
    return {"sources": {"recording": {"folder": "panotherm_sim"}}, **extra}


def test_example_loads(workdir: Path) -> None:
    shutil.copy(EXAMPLE, workdir / "panotherm.yaml")
    cfg = load_config(workdir / "panotherm.yaml")
    assert isinstance(cfg.sources, RecordingSourceConfig)
    assert cfg.sources.folder == (workdir / "panotherm_sim").resolve()
    truth = (workdir / "panotherm_sim" / "groundtruth").resolve()
    assert cfg.rig == truth / "rig.yaml"
    assert cfg.registration == truth / "registration.yaml"
    # the rig's own panorama (776 px for the simulated rig), as `thermokit demo` uses
    assert (cfg.panorama.width, cfg.panorama.rows) == (None, None)
    assert cfg.panorama.projection_radius_m == 5.0
    assert cfg.detector.kind == "hotspot" and cfg.tracker.kind == "bytetrack"
    assert [z.name for z in cfg.zones] == ["left_blind_spot", "right_blind_spot", "front", "rear"]
    out = (workdir / "panotherm_out").resolve()
    assert cfg.outputs.folder == out
    assert cfg.outputs.tracks_csv == out / "tracks.csv"  # `true` = default name
    assert cfg.outputs.mot == out / "tracks_mot.txt"
    assert cfg.outputs.tracks_jsonl is None and cfg.outputs.rerun is None
    detector = cfg.detector.build(wrap=True)
    assert isinstance(detector, HotSpotDetector)
    assert detector.window_c == (24.0, 40.0)
    assert isinstance(detector.blob, BlobConfig) and detector.blob.min_area_px == 20
    assert isinstance(cfg.tracker.build(wrap_width=1440), ByteTrack)


def test_relative_paths_use_the_config_folder(
    workdir: Path, tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    cfg = load_config(write(workdir, minimal(rig="panotherm_sim/groundtruth/rig.yaml")))
    assert cfg.rig == (workdir / "panotherm_sim" / "groundtruth" / "rig.yaml").resolve()


def test_defaults_of_a_minimal_file(workdir: Path) -> None:
    cfg = load_config(write(workdir, minimal()))
    assert cfg.rig is None and cfg.sources.realtime is False
    assert cfg.sync.rate_hz == 27.0 and cfg.sync.tolerance_s is None
    assert len(cfg.zones) == 4  # 'default'
    assert cfg.outputs.tracks_csv is None


def test_default_panorama_is_the_rigs_own(workdir: Path) -> None:
    """No panorama width / rows: the pipeline's panorama is the rig's natural one.

    776 px for the simulated rig, the same as ``thermokit demo`` and ``PanoThermPipeline()``
    use.
    """
    rig = panotherm_rig()
    natural = panorama_camera_for_rig(rig)
    p = load_config(write(workdir, minimal())).panorama
    assert (p.width, p.rows, p.projection_radius_m) == (None, None, DEFAULT_PROJECTION_RADIUS_M)
    camera = panorama_camera_from_config(rig, p.width, p.rows, p.projection_radius_m)
    assert camera.resolution_wh == natural.resolution_wh == (776, 188)
    wide = load_config(write(workdir, minimal(panorama={"width": 1440}))).panorama
    camera = panorama_camera_from_config(rig, wide.width, wide.rows, wide.projection_radius_m)
    assert camera.width == 1440 and camera.height > natural.height  # rows follow the width


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (minimal(detectr={}), r"top level: unknown key 'detectr'; did you mean 'detector'\?"),
        (minimal(panorama={"widht": 10}), r"panorama: unknown key 'widht'; did you mean 'width'"),
        (
            minimal(detector={"params": {"delta": 2.0}}),
            r"detector.params: unknown key 'delta'; did you mean 'delta_c'",
        ),
        (
            minimal(detector={"params": {"blob": {"min_area": 3}}}),
            r"detector.params.blob: unknown key 'min_area'; did you mean 'min_area_px'",
        ),
        (
            minimal(tracker={"params": {"track_buffr": 3}}),
            r"did you mean 'track_buffer'",
        ),
        (
            {"sources": {"recording": {"folder": "panotherm_sim", "real_time": True}}},
            r"sources.recording: unknown key 'real_time'; did you mean 'realtime'",
        ),
        ({"sources": {"uvcc": {}}}, r"sources: unknown key 'uvcc'; did you mean 'uvc'"),
        (
            minimal(zones=[{"name": "a", "polygon": [[0, 0], [1, 0], [0, 1]]}]),
            r"zones\[0\]: unknown key 'polygon'; did you mean 'polygon_xy_m'",
        ),
        (minimal(outputs={"radar_mp5": True}), r"did you mean 'radar_mp4'"),
        (minimal(zones={"defaults": {}}), r"did you mean 'default'"),
    ],
)
def test_unknown_keys_name_the_closest(workdir: Path, data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_config(write(workdir, data))


def test_unknown_key_lists_the_valid_ones(workdir: Path) -> None:
    with pytest.raises(ConfigError, match=r"valid keys: .*outputs, panorama, registration, rig"):
        load_config(write(workdir, minimal(zzz=1)))


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (minimal(rig="missing/rig.yaml"), r"rig: file .*missing/rig.yaml does not exist"),
        ({"sources": {"recording": {"folder": "nowhere"}}}, r"folder .*nowhere does not exist"),
        (minimal(registration="reg.yaml"), r"registration: file .*reg.yaml does not exist"),
        (
            minimal(detector={"kind": "onnx", "params": {"model_path": "m.onnx"}}),
            r"model_path: file .*m.onnx does not exist",
        ),
    ],
)
def test_missing_files_fail_up_front(workdir: Path, data: dict, match: str) -> None:
    with pytest.raises(ThermokitIOError, match=match):
        load_config(write(workdir, data))


def test_missing_config_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ThermokitIOError, match="does not exist"):
        load_config(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("sources: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ConfigError, match="top level: expected a mapping"):
        load_config(bad)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({}, "'sources' section is required"),
        (
            {"sources": {"recording": {"folder": "panotherm_sim"}, "uvc": {"devices": {"a": 0}}}},
            "exactly one source kind",
        ),
        ({"sources": {"recording": {}}}, "'folder'.*is required"),
        ({"sources": {"uvc": {"devices": {}}}}, "at least one camera"),
        ({"sources": {"uvc": {"devices": {"cam0": 1.5}}}}, r"devices.cam0: expected a device"),
        ({"sources": {"flirpy": {"model": "tau", "devices": {"c": 0}}}}, "'lepton' or 'boson'"),
        (
            {"sources": {"simulator": {"scenario": "blindspots"}}},
            r"unknown scenario 'blindspots'; did you mean 'blindspot'",
        ),
        ({"sources": {"simulator": {"fps": 27}}}, r"sources.simulator: unknown key 'fps'"),
        (minimal(panorama={"width": -5}), r"panorama.width: expected an integer > 0"),
        (minimal(panorama={"rows": 2.5}), r"panorama.rows: expected an integer"),
        (minimal(sync={"rate_hz": "fast"}), r"sync.rate_hz: expected a number"),
        (minimal(schema_version=2), "schema_version 2 is not supported"),
        (minimal(detector={"kind": "yolo"}), r"unknown kind 'yolo'"),
        (minimal(detector={"kind": "onnx"}), "needs model_path"),
        (minimal(detector={"params": {"wrap": True}}), "set by the app"),
        (minimal(tracker={"params": {"wrap_width": 9}}), "set by the app"),
        (minimal(zones=[{"name": "z", "polygon_xy_m": [[0, 0], [1, 1], [2, 2]]}]), "degenerate"),
        (minimal(zones=[{"name": "z"}]), "needs 'name' and 'polygon_xy_m'"),
        (
            minimal(
                zones=[
                    {"name": "z", "polygon_xy_m": [[0, 0], [1, 0], [0, 1]]},
                    {"name": "z", "polygon_xy_m": [[0, 0], [2, 0], [0, 2]]},
                ]
            ),
            "unique",
        ),
        (minimal(zones={"default": {"car_length_m": -1}}), "car_length_m"),
        (minimal(zones=5), "expected 'default'"),
        (minimal(outputs={"tracks_csv": 3}), "expected a file name, true or false"),
        ({"sources": {"recording": {"folder": "panotherm_sim", "realtime": "yes"}}}, "true or"),
    ],
)
def test_bad_values(workdir: Path, data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_config(write(workdir, data))


def test_sources_kinds(workdir: Path) -> None:
    cfg = load_config(
        write(
            workdir,
            {
                "sources": {
                    "uvc": {
                        "devices": {"cam0": "/dev/video0", "cam1": 2},
                        "resolution_wh": [160, 120],
                        "fps": 9,
                    }
                }
            },
        )
    )
    assert isinstance(cfg.sources, UvcSourceConfig)
    assert cfg.sources.devices == {"cam0": "/dev/video0", "cam1": 2}
    assert cfg.sources.resolution_wh == (160, 120) and cfg.sources.fps == 9.0
    sim = config_from_dict({"sources": {"simulator": {"seed": 3}}}, base_dir=workdir)
    assert (sim.sources.kind, sim.sources.scenario, sim.sources.seed) == (
        "simulator",
        "blindspot",
        3,
    )
    assert sim.sources.duration_s is None and sim.sources.realtime is False
    flir = config_from_dict({"sources": {"flirpy": {"devices": {"c": None}}}}, base_dir=workdir)
    assert flir.sources.model == "lepton" and flir.sources.devices == {"c": None}


def test_zones_forms(workdir: Path) -> None:
    none = load_config(write(workdir, minimal(zones=[])))
    assert none.zones == ()
    custom = load_config(
        write(workdir, minimal(zones=[{"name": "kerb", "polygon_xy_m": [[0, 0], [2, 0], [2, 1]]}]))
    )
    assert [z.name for z in custom.zones] == ["kerb"]
    assert custom.zones[0].contains(np.array([[1.5, 0.5]]))[0]
    wide = load_config(write(workdir, minimal(zones={"default": {"side_width_m": 5.0}})))
    left = next(z for z in wide.zones if z.name == "left_blind_spot")
    assert left.contains(np.array([[0.0, 0.9 + 4.5]]))[0]  # 4.5 m beside the car: inside


def test_outputs_paths(workdir: Path) -> None:
    cfg = load_config(
        write(
            workdir,
            minimal(outputs={"folder": "out", "radar_mp4": "views/radar.mp4", "mot": "/abs/m.txt"}),
        )
    )
    out = (workdir / "out").resolve()
    assert cfg.outputs.folder == out
    assert cfg.outputs.radar_mp4 == out / "views" / "radar.mp4"
    assert cfg.outputs.mot == Path("/abs/m.txt")
    (workdir / "afile").write_text("x")
    with pytest.raises(ThermokitIOError, match="not a folder"):
        load_config(write(workdir, minimal(outputs={"folder": "afile"})))


def test_rerun_output_without_the_extra(workdir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(config_module.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ConfigError, match=r'pip install "thermokit\[viz\]"'):
        load_config(write(workdir, minimal(outputs={"rerun": True})))


def test_config_error_is_a_thermokit_error() -> None:
    assert issubclass(ConfigError, ThermokitError)


def _uvc(workdir: Path, **extra):
    body = {"devices": {"cam0": 0}, **extra}
    return config_from_dict({"sources": {"uvc": body}}, base_dir=workdir).sources


def test_live_source_radiometry(workdir: Path) -> None:
    # default: FLIR Lepton TLinear (what PureThermal UVC boards and flirpy's Lepton deliver)
    assert _uvc(workdir).radiometry == LeptonRadiometry(0.01)
    assert _uvc(workdir, radiometry="lepton_tlinear").radiometry == LeptonRadiometry(0.01)
    low_gain = _uvc(workdir, radiometry={"lepton_tlinear": {"resolution_k": 0.1}})
    assert low_gain.radiometry == LeptonRadiometry(0.1)
    linear = _uvc(workdir, radiometry={"linear": {"gain_c_per_count": 0.04, "offset_c": -300}})
    assert linear.radiometry == LinearRadiometry(0.04, -300.0)
    assert linear.radiometry.celsius_from_counts(np.array([10_000]))[0] == pytest.approx(100.0)
    assert _uvc(workdir, radiometry="none").radiometry is None
    flir = config_from_dict(
        {"sources": {"flirpy": {"devices": {"c": 0}, "radiometry": "none"}}}, base_dir=workdir
    )
    assert flir.sources.radiometry is None
    assert (
        config_from_dict(
            {"sources": {"flirpy": {"devices": {"c": 0}}}}, base_dir=workdir
        ).sources.radiometry
        == LeptonRadiometry()
    )


@pytest.mark.parametrize(
    ("radiometry", "match"),
    [
        ("lepton", r"unknown radiometry 'lepton'; did you mean 'lepton_tlinear'"),
        ({"linear": {"gain_c_per_count": 0.04}}, r"linear: needs offset_c"),
        ({"linear": {"gain_c_per_count": -1, "offset_c": 0}}, r"gain_c_per_count: expected"),
        ({"linear": {"gain": 1, "offset_c": 0}}, r"unknown key 'gain'.*gain_c_per_count"),
        ({"lepton_tlinear": {"resolution_k": 0.05}}, r"resolution_k must be one of"),
        ({"none": {"x": 1}}, "'none' takes no parameters"),
        (None, r"expected a kind or \{kind: \{parameters\}\}"),
        ({"linear": {}, "none": {}}, r"expected a kind or"),
    ],
)
def test_bad_live_source_radiometry(workdir: Path, radiometry: object, match: str) -> None:
    with pytest.raises(ConfigError, match=r"sources\.uvc\.radiometry.*" + match):
        _uvc(workdir, radiometry=radiometry)


def test_the_run_says_how_live_frames_become_celsius() -> None:
    from thermokit.apps.panotherm._runner import _radiometry_note

    assert "0.01 K per count" in _radiometry_note("UVC", LeptonRadiometry())
    assert "°C = 0.04 · counts + -300" in _radiometry_note("UVC", LinearRadiometry(0.04, -300))
    assert "raw counts" in _radiometry_note("flirpy", None)
