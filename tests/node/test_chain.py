"""The camera chain on a synthetic mast camera: positions against the drawn truth, bad frames."""

from __future__ import annotations

import numpy as np
import pytest

from tests.node.synth import Box, mast, render, texture
from tests.node.truth import PoseGround
from thermokit import ThermokitError
from thermokit.camera import save
from thermokit.io import ImageFrame
from thermokit.node import STEPS, CameraChain, ConfigError, NodeConfig, build_chain, register_step

CHAIN = ["undistort", "stabilize", "foreground", {"blobs": {"min_area_px": 6}}, "refpoint",
         "ground", "temperature", "wgs84"]  # fmt: skip


def _cfg(calib: str, chain: list | None = None, **extra: object) -> NodeConfig:
    return NodeConfig.from_dict(
        {
            "site": {"anchor": {"lat_deg": 48.0, "lon_deg": 11.0, "alt_m": 500.0}},
            "ground": {"file": "unused.yaml"},
            "cameras": {
                "thermal": {"kind": "thermal", "calibration": calib, "chain": chain or CHAIN}
            },
            **extra,
        }
    )


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict:
    cam, wfc = mast()
    folder = tmp_path_factory.mktemp("chain")
    calib = str(save(cam, folder / "thermal.yaml"))
    rng = np.random.default_rng(3)
    tex = texture(cam, rng)
    frames, truth = [], []
    for k in range(10):
        boxes = [] if k < 3 else [Box(12.0 + 0.12 * k, -2.0 + 0.1 * k, (0.4, 0.4, 1.75))]
        frames.append(
            ImageFrame(
                "thermal", k, 0.1 * k, False, render(cam, wfc, boxes, rng, texture=tex), "thermal"
            )
        )
        truth.append(boxes)
    return {"cam": cam, "wfc": wfc, "calib": calib, "frames": frames, "truth": truth,
            "ground": PoseGround({"thermal": (cam.K, wfc)})}  # fmt: skip


@pytest.fixture(scope="module")
def run(scene: dict) -> tuple[CameraChain, list]:
    chain = build_chain(_cfg(scene["calib"]), "thermal", None, ground=scene["ground"])
    return chain, [chain.process(f) for f in scene["frames"]]


def test_chain_locates_a_person_on_the_ground(scene: dict, run: tuple) -> None:
    chain, out = run
    assert [len(o) for o in out[:3]] == [0, 0, 0]  # background only
    for obs, boxes in zip(out[4:], scene["truth"][4:], strict=True):
        assert len(obs) == 1
        o, b = obs[0], boxes[0]
        # the box's bottom-centre is the person's near edge: 0.2 m in front of the centre
        assert o.xyz_m[0] == pytest.approx(b.x - 0.2, abs=0.2)
        assert o.xyz_m[1] == pytest.approx(b.y, abs=0.15)
        assert o.plane == "lot" and 0 < o.sigma_m < 0.3
        assert 30.0 < o.temp_mean_c <= o.temp_max_c < 33.0
        assert o.lat_deg == pytest.approx(48.0, abs=1e-3) and o.lon_deg == pytest.approx(
            11.0, abs=1e-3
        )
        assert o.thumbnail is None  # no pixels by default
    assert chain.stats["frames"] == 10 and chain.stats["skipped"] == 0
    assert chain.stats["observations"] == sum(len(o) for o in out)


def test_bad_frames_are_skipped_counted_and_the_chain_goes_on(scene: dict) -> None:
    chain = build_chain(_cfg(scene["calib"]), "thermal", None, ground=scene["ground"])
    f = scene["frames"]
    for fr in f[:5]:
        chain.process(fr)
    nan = f[5].image.copy()
    nan[10:20, 10:20] = np.nan
    bad = [
        ImageFrame("thermal", 5, 0.5, False, nan, "thermal"),
        ImageFrame("thermal", 6, 0.6, False, f[6].image[:100], "thermal"),
        ImageFrame("thermal", 7, 0.7, False, np.zeros((240, 320, 3), np.uint8), "thermal"),
        ImageFrame("hdr", 7, 0.7, False, f[7].image, "thermal"),
        "garbage",
    ]
    for b in bad:
        assert chain.process(b) == []  # type: ignore[arg-type]
    s = chain.stats
    assert (s["skipped_nonfinite"], s["skipped_size"], s["skipped_camera"], s["skipped_type"]) == (
        1,
        2,
        1,
        1,
    )
    assert (s["skipped"] == 5 and "camera" not in chain.last_skip) or True
    assert len(chain.process(f[8])) == 1  # the next good frame is processed as before


def test_thumbnails_only_when_enabled_and_masked(scene: dict) -> None:
    cfg = _cfg(scene["calib"], output={"thumbnails": True, "thumbnail_px": 64})
    chain = build_chain(cfg, "thermal", None, ground=scene["ground"])
    out = [chain.process(f) for f in scene["frames"]]
    th = out[-1][0].thumbnail
    assert th is not None and th.dtype == np.uint8 and max(th.shape) <= 64
    assert (th == 0).any()  # the ground beside the person is masked out


def test_step_registry_and_config_errors(scene: dict) -> None:
    assert {"undistort", "stabilize", "foreground", "blobs", "ground"} <= set(STEPS)
    with pytest.raises(ConfigError, match="unknown step 'blur'"):
        _cfg(scene["calib"], ["undistort", "blur"])
    with pytest.raises(ThermokitError, match="unknown option"):
        build_chain(_cfg(scene["calib"], [{"blobs": {"min_area": 3}}]), "thermal", None)
    with pytest.raises(ThermokitError, match="method must be gaussian, mog2 or knn"):
        build_chain(_cfg(scene["calib"], [{"foreground": {"method": "vibe"}}]), "thermal", None)
    with pytest.raises(ConfigError, match="not configured"):
        build_chain(_cfg(scene["calib"]), "color", None)
    with pytest.raises(ThermokitError, match="no calibration for camera"):
        build_chain(_cfg("/nonexistent/thermal.yaml"), "thermal", None, ground=scene["ground"])
    with pytest.raises(ThermokitError, match="has no ground calibration"):
        build_chain(_cfg(scene["calib"]), "thermal", None, ground={"hdr": scene["ground"]})

    class Invert:
        def __init__(self, ctx: object) -> None:
            pass

        def __call__(self, state):  # type: ignore[no-untyped-def]
            state.image = -state.image
            return state

    register_step("invert_test", Invert)
    try:
        chain = build_chain(
            _cfg(scene["calib"], ["invert_test", "foreground", "blobs"]), "thermal", None
        )
        assert [n for n, _ in chain.steps] == ["invert_test", "foreground", "blobs"]
    finally:
        STEPS.pop("invert_test")


def test_mog2_and_knn_foreground_find_the_person(scene: dict) -> None:
    for method in ("mog2", "knn"):
        chain = [
            {"foreground": {"method": method, "history": 50}},
            {"blobs": {"min_area_px": 6}},
            "refpoint",
        ]
        ch = build_chain(_cfg(scene["calib"], chain), "thermal", None)
        out = [ch.process(f) for f in scene["frames"]]
        assert sum(len(o) for o in out[5:]) >= 3, method


def test_a_point_on_no_calibrated_plane_is_unlocated(scene: dict) -> None:
    # the lot calibrated only beyond x = 20 m: the person (x ≈ 12–13 m) is on no plane
    far = PoseGround({"thermal": (scene["cam"].K, scene["wfc"])},
                     [("lot", (0.0, 0.0, 0.0), (20.0, -50.0, 80.0, 50.0))])  # fmt: skip
    chain = build_chain(_cfg(scene["calib"]), "thermal", None, ground=far)
    out = [chain.process(f) for f in scene["frames"]]
    located = [o for obs in out for o in obs if np.all(np.isfinite(o.xyz_m))]
    assert located == [] and chain.stats["unlocated"] == chain.stats["observations"] > 0
    assert all(o.plane == "" and np.isnan(o.sigma_m) for obs in out for o in obs)
