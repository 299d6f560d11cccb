"""Replay a recording through the node in process: chains → fusion → JSON lines.

Deterministic: frames are taken in frame-index order (the cameras share the thermal
camera's trigger), every camera's chain sees its frames in order, and the fusion updates once
per frame index with the observations of the cameras that delivered that frame.
"""

from __future__ import annotations

import heapq
import json
import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import ThermokitIOError
from thermokit.fusion import Observation, Ooi, event_record
from thermokit.io import ImageFrame, Recording, write_image
from thermokit.node._build import build_fusion
from thermokit.node._chain import CameraChain, build_chain, chain_summary
from thermokit.node._config import NodeConfig
from thermokit.node._resources import load_ground
from thermokit.node._steps import GroundMapping

SUMMARY_FORMAT = "thermokit-node-replay"
SUMMARY_VERSION = 1


def _num(v: float, nd: int) -> float | None:
    return round(float(v), nd) if math.isfinite(v) else None


def ooi_record(o: Ooi, thumbnails: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The JSON object of one OOI at one frame set (a line of ``oois.jsonl``, docs/node.md)."""
    rec: dict[str, Any] = {
        "t": round(o.t, 4),
        "id": o.id,
        "class": o.cls,
        "x_m": _num(o.xyz_m[0], 3),
        "y_m": _num(o.xyz_m[1], 3),
        "z_m": _num(o.xyz_m[2], 3),
        "vx": _num(o.velocity_mps[0], 3),
        "vy": _num(o.velocity_mps[1], 3),
        "sigma_m": _num(o.sigma_m, 3),
        "lat": _num(o.lat_deg, 8),
        "lon": _num(o.lon_deg, 8),
        "alt_m": _num(o.alt_m, 3),
        "area_m2": _num(o.area_m2, 3),
        "temp_mean_c": _num(o.temp_mean_c, 2),
        "temp_min_c": _num(o.temp_min_c, 2),
        "temp_max_c": _num(o.temp_max_c, 2),
        "cameras": list(o.cameras),
        "boxes": {c: [round(float(v), 1) for v in b] for c, b in o.boxes_px.items()},
        "estimated": list(o.estimated),
        "last_seen_t": _num(o.last_seen_t, 4),
    }
    if thumbnails:
        rec["thumbnails"] = dict(thumbnails)
    return rec


@dataclass
class ReplaySummary:
    """What a replay did (``summary.json``)."""

    recording: str
    cameras: dict[str, dict[str, Any]]
    frame_sets: int
    objects: int
    events: int
    events_by_type: dict[str, int]
    seconds: float
    fusion: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": SUMMARY_FORMAT,
            "schema_version": SUMMARY_VERSION,
            "recording": self.recording,
            "cameras": self.cameras,
            "frame_sets": self.frame_sets,
            "objects": self.objects,
            "events": self.events,
            "events_by_type": self.events_by_type,
            "fusion": self.fusion,
            "time_s": round(self.seconds, 3),
        }


def _frame_sets(rec: Recording, cameras: list[str]) -> Iterator[tuple[int, dict[str, ImageFrame]]]:
    """Frames of all cameras grouped by frame index, in order."""
    iters = {c: iter(rec.images(c)) for c in cameras}
    heap: list[tuple[int, int, str, ImageFrame]] = []
    order = {c: i for i, c in enumerate(cameras)}

    def push(c: str) -> None:
        f = next(iters[c], None)
        if f is not None:
            heapq.heappush(heap, (int(f.frame_index), order[c], c, f))

    for c in cameras:
        push(c)
    while heap:
        k = heap[0][0]
        group: dict[str, ImageFrame] = {}
        while heap and heap[0][0] == k:
            _, _, c, f = heapq.heappop(heap)
            group[c] = f
            push(c)
        yield k, group


def replay(
    recording_folder: str | Path,
    cfg: NodeConfig,
    out_dir: str | Path,
    *,
    ground: Mapping[str, GroundMapping] | GroundMapping | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_frames: int | None = None,
) -> ReplaySummary:
    """Run the node over a recording and write ``oois.jsonl``, ``events.jsonl``, ``summary.json``.

    Parameters
    ----------
    recording_folder : a thermokit recording with the cameras of ``cfg``
    cfg : the node config
    out_dir : created if needed; the three files are overwritten
    ground : the ground calibration (default: as the config says, from ``survey/``)
    progress : called with (frame sets done, frame sets in total)
    max_frames : stop after this many frame sets

    Raises
    ------
    ThermokitIOError
        Not a recording; missing calibration / survey.
    ConfigError
        The config does not fit the recording.
    """
    folder = Path(recording_folder)
    if not (folder / "recording.yaml").is_file():
        raise ThermokitIOError(
            f"{folder} is not a thermokit recording (no recording.yaml): pass the folder that "
            "`thermokit sim parking --out` or a recorder wrote"
        )
    t_start = time.perf_counter()
    rec = Recording.open(folder)
    cameras = list(cfg.cameras)
    if ground is None:
        ground = load_ground(cfg, folder, cameras)
    chains: dict[str, CameraChain] = {
        c: build_chain(cfg, c, folder, ground=ground) for c in cameras
    }
    fusion = build_fusion(cfg, folder, ground=ground)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    thumbs = bool(cfg.output.get("thumbnails", False))
    if thumbs:
        (out / "thumbnails").mkdir(exist_ok=True)
    total = max(len(rec.index(c)[0]) for c in cameras)
    if max_frames is not None:
        total = min(total, int(max_frames))
    n_sets = 0
    by_type: dict[str, int] = {}
    skipped_before = len(rec.skipped)
    with (out / "oois.jsonl").open("w") as f_oois, (out / "events.jsonl").open("w") as f_events:
        for k, group in _frame_sets(rec, cameras):
            if max_frames is not None and n_sets >= max_frames:
                break
            obs: dict[str, list[Observation]] = {
                c: chains[c].process(fr) for c, fr in group.items()
            }
            master = group.get(cameras[0]) or next(iter(group.values()))
            t = float(master.timestamp_s)
            oois, events = fusion.update(t, obs)
            for o in oois:
                names: dict[str, str] = {}
                if thumbs:
                    for cam, img in o.thumbnails.items():
                        name = f"thumbnails/{o.id}_{k:06d}_{cam}.png"
                        write_image(out / name, np.ascontiguousarray(img))
                        names[cam] = name
                f_oois.write(json.dumps(ooi_record(o, names)) + "\n")
            for ev in events:
                r = event_record(ev)
                by_type[r["type"]] = by_type.get(r["type"], 0) + 1
                f_events.write(json.dumps(r) + "\n")
            n_sets += 1
            if progress is not None:
                progress(n_sets, total)
    unreadable: dict[str, int] = {}
    for file, _reason in rec.skipped[skipped_before:]:
        cam = Path(file).parent.name
        unreadable[cam] = unreadable.get(cam, 0) + 1
    cams_summary = {}
    for c, ch in chains.items():
        s = chain_summary(ch)
        s["skipped_unreadable"] = unreadable.get(c, 0)
        s["skipped"] += s["skipped_unreadable"]
        cams_summary[c] = s
    summary = ReplaySummary(
        str(folder),
        cams_summary,
        n_sets,
        fusion.stats["objects"],
        sum(by_type.values()),
        by_type,
        time.perf_counter() - t_start,
        dict(fusion.stats),
    )
    (out / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
    return summary
