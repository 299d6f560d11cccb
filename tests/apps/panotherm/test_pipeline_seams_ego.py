"""PanoTherm wiring: the seam profile and the ego-motion inside the pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import PIPELINE_LOCALIZATION_REL
from thermokit import ThermokitError
from thermokit.apps.panotherm import ConfigError, PanoThermPipeline, config_from_dict
from thermokit.io import Recording, read_vehicle_signals
from thermokit.localize import Localizer
from thermokit.pano import ProfileRayModel, SeamRadiusProfile
from thermokit.sim import simulate
from thermokit.sources import OfflineSynchronizer, recording_sources
from thermokit.thermal import FrameSet


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> Recording:
    """1.5 s of the blind-spot drive (parked): a walker passes the right rear overlap strip."""
    folder = tmp_path_factory.mktemp("clip") / "rec"
    simulate("blindspot", folder, seed=0, duration_s=1.5)
    return Recording.open(folder)


@pytest.fixture(scope="module")
def frame_sets(clip) -> list[FrameSet]:
    sync = OfflineSynchronizer(recording_sources(clip.folder), rate_hz=27.0, tolerance_s=0.022)
    return [fs for fs in sync if not fs.missing()]


def _pipeline(clip: Recording, **kwargs) -> PanoThermPipeline:
    gt = clip.groundtruth
    return PanoThermPipeline(rig=gt.rig, vehicle_from_rig=gt.registration, **kwargs)


def _errors(clip: Recording, results) -> list[float]:
    t = clip.groundtruth.tracks
    people = np.isin(t["class"], ["person", "static_person"])
    times = np.unique(t["time_s"])
    out = []
    for r in results:
        nearest = times[np.argmin(np.abs(times - r.time_s))]
        sel = people & (t["time_s"] == nearest)
        truth = np.stack([t["x_vehicle_m"][sel], t["y_vehicle_m"][sel]], axis=1)
        for xy in r.detections.data["ground_xy_m"]:
            if np.all(np.isfinite(xy)):
                d = np.hypot(*(truth - xy).T)
                out.append(float(d.min() / np.hypot(*truth[np.argmin(d)])))
    return out


def test_seam_profile_localises_with_its_rays(clip, frame_sets) -> None:
    pipe = _pipeline(clip, seam_profile=True)
    assert isinstance(pipe.seam_profile, SeamRadiusProfile)
    assert isinstance(pipe.localizer.ray_model, ProfileRayModel)
    plain = _pipeline(clip)  # off by default
    assert plain.seam_profile is None and plain.localizer.ray_model is plain.stitcher
    on = [pipe.process(fs) for fs in frame_sets]
    off = [plain.process(fs) for fs in frame_sets]
    profiled = [r for r in on if r.radius_by_column is not None]
    assert len(profiled) >= len(on) // 2  # the walker stands in a strip most of the clip
    assert all(r.radius_by_column is None for r in off)
    # the profile brings a strip's radius down to the walker's distance (4–5 m here)
    assert min(float(r.radius_by_column.min()) for r in profiled) < 4.5
    # the Localizer follows the profile: positions as good as without it
    e_on, e_off = _errors(clip, on), _errors(clip, off)
    assert np.median(e_on) < PIPELINE_LOCALIZATION_REL
    assert np.median(e_on) <= np.median(e_off) + 0.005


def test_parked_vehicle_has_no_ego_motion(clip, frame_sets) -> None:
    image = _pipeline(clip, ego_motion="panorama")
    signals = read_vehicle_signals(clip.folder)
    can = _pipeline(clip, vehicle_signals=signals)  # auto: the yaw rate where it covers
    for fs in frame_sets:
        a, b = image.process(fs), can.process(fs)
        # walkers move; the background does not: less than a quarter column per frame set
        assert abs(image.ego_motion.columns_from_yaw(a.yaw_change_rad)) < 0.25
        assert b.yaw_change_rad == 0.0
    assert image.ego_motion.counts["panorama"] >= len(frame_sets) - 2
    assert can.ego_motion.counts["vehicle"] == len(frame_sets) - 1


def test_config_keys_and_errors(clip) -> None:
    gt = clip.groundtruth
    cfg = config_from_dict(
        {
            "sources": {"simulator": None},
            "panorama": {"seam_profile": True},
            "ego_motion": "panorama",
        }
    )
    assert cfg.panorama.seam_profile is True and cfg.ego_motion == "panorama"
    pipe = PanoThermPipeline(cfg, rig=gt.rig, vehicle_from_rig=gt.registration)
    assert pipe.seam_profile is not None and pipe.ego_motion.mode == "panorama"
    default = config_from_dict({"sources": {"simulator": None}})
    assert default.panorama.seam_profile is False and default.ego_motion == "auto"
    with pytest.raises(ConfigError, match="ego_motion: expected one of auto, vehicle"):
        config_from_dict({"sources": {"simulator": None}, "ego_motion": "sideways"})
    with pytest.raises(ConfigError, match=r"panorama\.seam_profile: expected true or false"):
        config_from_dict({"sources": {"simulator": None}, "panorama": {"seam_profile": "yes"}})
    with pytest.raises(ThermokitError, match=r"put vehicle\.csv"):
        _pipeline(clip, ego_motion="vehicle")
    st = _pipeline(clip, seam_profile=False).stitcher
    plain = Localizer(st.camera, gt.registration, ray_model=st)
    with pytest.raises(ThermokitError, match="ray_model=ProfileRayModel"):
        _pipeline(clip, stitcher=st, localizer=plain, seam_profile=True)
    _pipeline(clip, stitcher=st, localizer=plain)  # consistent: fine
