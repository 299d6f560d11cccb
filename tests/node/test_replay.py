"""``thermokit.node.replay`` on a small synthetic recording: output files, counts, no pixels."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.node.synth import write_recording
from tests.node.truth import PoseGround
from thermokit.node import NodeConfig, replay

ANCHOR = {"lat_deg": 48.137, "lon_deg": 11.576, "alt_m": 519.0}
ZONE = [[10.0, -5.0], [20.0, -5.0], [20.0, 5.0], [10.0, 5.0]]
N = 30


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, PoseGround]:
    folder = tmp_path_factory.mktemp("rec") / "R"
    cam, wfc = write_recording(folder, N, anchor=ANCHOR)
    return folder, PoseGround({"thermal": (cam.K, wfc)})


def _cfg(**output: object) -> NodeConfig:
    return NodeConfig.from_dict(
        {
            "cameras": {
                "thermal": {
                    "chain": [
                        "undistort",
                        "stabilize",
                        "foreground",
                        {"blobs": {"min_area_px": 6}},
                        "refpoint",
                        "ground",
                        "temperature",
                        "wgs84",
                    ]
                }
            },
            "rules": {"zones": [{"name": "lot", "polygon": ZONE}], "enter_frames": 2},
            "output": output,
        }
    )


@pytest.fixture(scope="module")
def default_run(recording: tuple, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    folder, ground = recording
    out = tmp_path_factory.mktemp("out")
    return out, replay(folder, _cfg(), out, ground=ground)


def test_replay_writes_oois_events_and_summary(default_run: tuple) -> None:
    out, summary = default_run
    oois = [json.loads(s) for s in (out / "oois.jsonl").read_text().splitlines()]
    events = [json.loads(s) for s in (out / "events.jsonl").read_text().splitlines()]
    doc = json.loads((out / "summary.json").read_text())
    assert doc["cameras"]["thermal"]["frames"] == N - 1  # one PNG of the wrong size …
    assert doc["cameras"]["thermal"]["skipped_unreadable"] == 1  # … counted, not lost
    assert doc["frame_sets"] == N - 1 and doc["objects"] == summary.objects >= 1
    for o in oois:
        assert {"t", "id", "class", "x_m", "y_m", "lat", "lon", "z_m", "vx", "vy", "sigma_m",
                "area_m2", "temp_mean_c"} <= set(o)  # fmt: skip
    last = [o for o in oois if o["t"] == max(p["t"] for p in oois)]
    assert len(last) == 1 and last[0]["class"] == "person"
    # truth at t = 2.9 s: x = 7.5 + 0.15·25 = 11.25 (centre; the box's bottom is 0.2 m nearer)
    assert last[0]["x_m"] == pytest.approx(11.25 - 0.2, abs=0.3)
    assert last[0]["lat"] == pytest.approx(ANCHOR["lat_deg"], abs=1e-3)
    arrive = [e for e in events if e["type"] == "arrive"]
    assert len(arrive) == 1 and arrive[0]["zone"] == "lot" and arrive[0]["class"] == "person"
    # the true footprint crosses x = 10 m at k = 4 + 2.5 / 0.15 ≈ 20.7, t ≈ 2.07 s
    assert arrive[0]["t"] == pytest.approx(2.07, abs=0.5)


_IMAGE_MAGIC = (b"\x89PNG", b"\xff\xd8\xff", b"GIF8", b"BM", b"II*\x00", b"MM\x00*", b"RIFF")


def _scan_for_pixels(out: Path) -> list[str]:
    found = []
    for p in out.rglob("*"):
        if not p.is_file():
            continue
        data = p.read_bytes()
        if any(m in data for m in _IMAGE_MAGIC) or p.suffix.lower() in (".png", ".jpg", ".npy"):
            found.append(f"{p.name}: image bytes")
        if p.suffix in (".jsonl", ".json"):
            text = data.decode()
            if re.search(r"\[(\s*-?\d+(\.\d+)?\s*,){16,}", text):  # a long numeric array
                found.append(f"{p.name}: a long array")
            for line in text.splitlines() if p.suffix == ".jsonl" else [text]:
                _check_types(json.loads(line), found, p.name)
    return found


def _check_types(v: object, found: list[str], where: str) -> None:
    if isinstance(v, dict):
        for x in v.values():
            _check_types(x, found, where)
    elif isinstance(v, list):
        if len(v) > 8 and all(isinstance(x, int | float) for x in v):
            found.append(f"{where}: a list of {len(v)} numbers")
        for x in v:
            _check_types(x, found, where)
    elif isinstance(v, str) and len(v) > 200:
        found.append(f"{where}: a long string (encoded data?)")


def test_default_output_holds_no_pixels(
    default_run: tuple, recording: tuple, tmp_path: Path
) -> None:
    out, _ = default_run
    assert _scan_for_pixels(out) == []
    # the scan can fail: with thumbnails enabled it finds the PNGs
    folder, ground = recording
    replay(folder, _cfg(thumbnails=True, thumbnail_px=16), tmp_path, ground=ground, max_frames=12)
    thumbs = sorted((tmp_path / "thumbnails").glob("*.png"))
    assert thumbs and _scan_for_pixels(tmp_path)
    lines = [json.loads(s) for s in (tmp_path / "oois.jsonl").read_text().splitlines()]
    assert any("thumbnails" in o for o in lines)


def test_replay_errors(tmp_path: Path, recording: tuple) -> None:
    from thermokit import ThermokitError

    with pytest.raises(ThermokitError, match="not a thermokit recording"):
        replay(tmp_path, _cfg(), tmp_path / "o")
    folder, _ = recording
    cfg = _cfg()
    cfg.ground = {"survey": "survey"}
    with pytest.raises(ThermokitError, match=r"no survey at|no ground calibration"):
        replay(folder, cfg, tmp_path / "o")
