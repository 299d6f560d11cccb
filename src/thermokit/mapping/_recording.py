"""RGB-D frames and calibration from a thermokit recording (depth, colour and thermal cameras).

A recording of the mapping rig holds a ``depth`` camera (kind depth), a colour camera (kind
color, its own clock) and a thermal camera. Calibration comes from files given by the caller
or, for simulated recordings, from ``groundtruth/``: ``cameras/<id>.yaml`` (intrinsics),
``rig.yaml`` (``rig_from_cam``; the rig frame is the depth camera's), ``time.yaml`` (clock
offsets) and ``trajectory.txt`` (TUM, the reference trajectory).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera import PinholeCamera, Rig, load, load_transform
from thermokit.io import Recording
from thermokit.mapping._intrinsics import read_intrinsics
from thermokit.mapping._readers import RGBDSequence, _Entry
from thermokit.mapping._trajectory import Trajectory, read_tum_trajectory


def read_time_offset(path: str | Path, camera_id: str) -> float:
    """A camera's clock offset from a time-calibration YAML: ``t_depth = t_camera + offset``.

    Two writers are understood:

    - ``thermokit calibrate time`` (``t_reference = t_camera + offset_s``): top-level
      ``offset_s`` with ``camera`` (must be ``camera_id`` when present); the reference must
      be the depth camera's clock.
    - the simulator's ``groundtruth/time.yaml`` (``timestamp_s = capture_time_s + offset_s +
      delay_s``, capture times on the depth clock): ``<camera_id>_minus_depth_offset_s`` or
      ``<camera_id>: {offset_s}``, returned with the sign flipped.

    Also read: ``{<camera_id>: {offset_s}}`` and ``{offsets_s: {<camera_id>: x}}`` in the
    ``t_depth = t_camera + offset`` sense.

    Raises
    ------
    ThermokitIOError
        Missing or unreadable file, or no offset for that camera in it.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ThermokitIOError(f"cannot read time calibration {path}: {exc}") from exc
    if not isinstance(doc, dict):
        raise ThermokitIOError(f"{path} is not a YAML mapping")

    def num(value: Any) -> bool:
        return isinstance(value, int | float) and not isinstance(value, bool)

    minus: Any = doc.get(f"{camera_id}_minus_depth_offset_s")
    if num(minus):
        return -float(minus)
    definition = " ".join(str(doc.get("definition", "")).split())
    stamp_minus_capture = "timestamp_s = capture_time_s + offset_s" in definition
    sub = doc.get(camera_id)
    if isinstance(sub, dict) and num(sub.get("offset_s")):
        return -float(sub["offset_s"]) if stamp_minus_capture else float(sub["offset_s"])
    table = doc.get("offsets_s")
    if isinstance(table, dict) and num(table.get(camera_id)):
        return float(table[camera_id])
    if num(doc.get("offset_s")):
        named = doc.get("camera")
        if named is not None and named != camera_id:
            raise ThermokitIOError(
                f"{path} calibrates camera {named!r}, not {camera_id!r}: pass the file made "
                "for this camera (--time-calibration) or --time-offset"
            )
        return float(doc["offset_s"])
    raise ThermokitIOError(
        f"{path} has no clock offset for camera {camera_id!r} (looked for offset_s, "
        f"{camera_id}.offset_s, {camera_id}_minus_depth_offset_s, offsets_s.{camera_id}): pass "
        "the offset explicitly (--time-offset)"
    )


def recording_camera(
    rec: Recording, camera_id: str, given: PinholeCamera | str | Path | None = None
) -> PinholeCamera:
    """A recording camera's intrinsics: given, else ``groundtruth/cameras/<id>.yaml``."""
    if isinstance(given, PinholeCamera):
        return given
    if given is not None:
        return read_intrinsics(given)
    path = rec.folder / "groundtruth" / "cameras" / f"{camera_id}.yaml"
    if path.is_file():
        cam = load(path)
        if isinstance(cam, PinholeCamera):
            return cam
    raise ThermokitIOError(
        f"no intrinsics for camera {camera_id!r} of {rec.folder}: pass a calibration file "
        "(--intrinsics for the depth camera, --thermal-intrinsics for the thermal camera)"
    )


def recording_extrinsics(
    rec: Recording, dst: str, src: str, given: str | Path | np.ndarray | None = None
) -> np.ndarray | None:
    """``dst_from_src`` between two rig cameras.

    Given (a file or a matrix), else from ``groundtruth/rig.yaml``; None when neither exists.
    """
    if isinstance(given, np.ndarray):
        return given
    if given is not None:
        return load_transform(given)
    rig = rec.groundtruth.rig
    if isinstance(rig, Rig) and dst in rig.names and src in rig.names:
        return rig.cam_from_cam(dst, src)
    return None


def _register(
    depth_m: np.ndarray,
    depth_cam: PinholeCamera,
    rgb: np.ndarray,
    rgb_cam: PinholeCamera,
    rgb_from_depth: np.ndarray,
) -> np.ndarray:
    """The colour of each depth pixel (black where there is no depth or no colour)."""
    h, w = depth_m.shape
    rows, cols = np.mgrid[0:h, 0:w]
    z = depth_m.ravel().astype(np.float64)
    ok = z > 0
    uv = np.stack([cols.ravel(), rows.ravel()], axis=1)[ok].astype(np.float64)
    rays = depth_cam.unproject(uv, return_valid=True)[0]
    pts = rays / rays[:, 2:3] * z[ok, None]
    pts = pts @ rgb_from_depth[:3, :3].T + rgb_from_depth[:3, 3]
    uv_c, valid = rgb_cam.project(pts, return_valid=True)
    map_x = np.full(h * w, -1.0, dtype=np.float32)
    map_y = np.full(h * w, -1.0, dtype=np.float32)
    idx = np.flatnonzero(ok)[valid]
    map_x[idx] = uv_c[valid, 0]
    map_y[idx] = uv_c[valid, 1]
    return cv2.remap(
        rgb,
        map_x.reshape(h, w),
        map_y.reshape(h, w),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )


def open_recording_rgbd(
    folder: str | Path,
    *,
    intrinsics: PinholeCamera | str | Path | None = None,
    depth_camera: str = "depth",
    colour_camera: str | None = "rgb",
    colour_offset_s: float | None = None,
    colour_intrinsics: PinholeCamera | str | Path | None = None,
    depth_from_colour: str | Path | np.ndarray | None = None,
) -> RGBDSequence:
    """An :class:`RGBDSequence` over a recording's depth camera, colour registered to depth.

    Each depth frame gets the colour frame nearest in time (after ``colour_offset_s``), within
    half a colour frame period; the colour image is warped onto the depth pixels with the
    colour camera's intrinsics and ``depth_from_colour``. Without a colour camera (or its
    calibration) the frames carry no colour and tracking uses geometry only (noted).
    """
    rec = Recording.open(folder)
    if depth_camera not in rec.camera_ids or rec.kind(depth_camera) != "depth":
        depth_ids = [c for c in rec.camera_ids if rec.kind(c) == "depth"]
        raise InvalidInputError(
            f"{folder} has no depth camera {depth_camera!r} (depth cameras: "
            f"{', '.join(depth_ids) or 'none'}): pass --depth-camera"
        )
    cam = recording_camera(rec, depth_camera, intrinsics)
    notes = [f"depth camera {depth_camera!r}, depth scale {rec.depth_scale(depth_camera):g}/m"]
    rgb_cam: PinholeCamera | None = None
    rgb_from_depth: np.ndarray | None = None
    if colour_camera is not None and colour_camera in rec.camera_ids:
        if rec.kind(colour_camera) != "color":
            raise InvalidInputError(
                f"camera {colour_camera!r} is {rec.kind(colour_camera)}, not color"
            )
        try:
            rgb_cam = recording_camera(rec, colour_camera, colour_intrinsics)
        except ThermokitIOError:
            rgb_cam = None
        d_from_c = recording_extrinsics(rec, depth_camera, colour_camera, depth_from_colour)
        if rgb_cam is None or d_from_c is None:
            notes.append(f"colour camera {colour_camera!r} has no calibration: depth-only tracking")
            rgb_cam = None
        else:
            rgb_from_depth = np.linalg.inv(d_from_c)
        if colour_offset_s is None:
            tfile = rec.folder / "groundtruth" / "time.yaml"
            colour_offset_s = 0.0
            if tfile.is_file():
                try:
                    colour_offset_s = read_time_offset(tfile, colour_camera)
                    notes.append(
                        f"colour clock offset {colour_offset_s * 1e3:.2f} ms from {tfile.name}"
                    )
                except ThermokitIOError:
                    pass
    elif colour_camera is not None:
        notes.append(f"no colour camera {colour_camera!r}: depth-only tracking")
    offset = 0.0 if colour_offset_s is None else float(colour_offset_s)
    n_depth = len(rec.index(depth_camera)[0])
    colour_used = rgb_cam is not None and rgb_from_depth is not None
    same = (
        colour_used
        and rgb_cam is not None
        and rgb_from_depth is not None
        and rgb_cam.resolution_wh == cam.resolution_wh
        and np.allclose(rgb_cam.K, cam.K)
        and rgb_cam.model == cam.model
        and np.allclose(rgb_from_depth, np.eye(4), atol=1e-9)
    )

    def entries() -> Iterator[_Entry]:
        colour_iter = rec.images(colour_camera) if colour_used and colour_camera else iter(())
        window: list[Any] = []
        exhausted = not colour_used
        for frame in rec.images(depth_camera):
            t = frame.timestamp_s
            while not exhausted and (not window or window[-1].timestamp_s + offset <= t + 0.1):
                nxt = next(colour_iter, None)
                if nxt is None:
                    exhausted = True
                else:
                    window.append(nxt)
            while len(window) > 2 and window[1].timestamp_s + offset <= t:
                window.pop(0)
            depth = np.nan_to_num(frame.image, nan=0.0)
            rgb = None
            if colour_used and window:
                best = min(window, key=lambda c: abs(c.timestamp_s + offset - t))
                period = _period(window)
                if abs(best.timestamp_s + offset - t) <= 0.5 * period + 1e-6:
                    assert rgb_cam is not None and rgb_from_depth is not None
                    rgb = (
                        best.image
                        if same
                        else _register(depth, cam, best.image, rgb_cam, rgb_from_depth)
                    )

            def load(
                depth: np.ndarray = depth, rgb: np.ndarray | None = rgb
            ) -> tuple[np.ndarray, np.ndarray | None]:
                return depth, rgb

            yield _Entry(frame.frame_index, t, f"{depth_camera}/{frame.frame_index:06d}", load)

    seq = RGBDSequence("recording", rec.folder, cam, entries, count=n_depth, notes=notes)
    traj = rec.folder / "groundtruth" / "trajectory.txt"
    if traj.is_file():
        ref = read_tum_trajectory(traj)
        idx, ts, _ = rec.index(depth_camera)
        stamps = np.column_stack([idx.astype(np.float64), ts])
        if len(stamps):
            seq.reference = _reference_by_time(ref, stamps)
    return seq


def _period(window: list[Any]) -> float:
    if len(window) < 2:
        return 1.0 / 30.0
    return float(np.median(np.diff([c.timestamp_s for c in window])))


def _reference_by_time(ref: Trajectory, rows: np.ndarray) -> Trajectory | None:
    """Reference poses at the depth frames' timestamps (exact or within 1 ms)."""
    idx, stamps = rows[:, 0].astype(np.int64), rows[:, 1]
    k = np.clip(np.searchsorted(ref.timestamps_s, stamps), 0, len(ref) - 1)
    k0 = np.clip(k - 1, 0, len(ref) - 1)
    near = np.where(
        np.abs(ref.timestamps_s[k] - stamps) <= np.abs(ref.timestamps_s[k0] - stamps), k, k0
    )
    ok = np.abs(ref.timestamps_s[near] - stamps) <= 1e-3
    if np.count_nonzero(ok) < 2 and len(ref) == len(stamps):
        # Truth at capture times, frames stamped otherwise: one pose per frame, in order.
        order = np.argsort(stamps, kind="stable")
        return Trajectory(stamps[order], ref.world_from_cam, idx[order])
    if np.count_nonzero(ok) < 2:
        return None
    _, first = np.unique(stamps[ok], return_index=True)
    sel = np.flatnonzero(ok)[first]
    return Trajectory(stamps[sel], ref.world_from_cam[near[sel]], idx[sel])


def thermal_frames(rec: Recording, camera_id: str) -> Iterator[Any]:
    """The thermal camera's frames (``ImageFrame``: °C image, ``nuc``), in time order."""
    if camera_id not in rec.camera_ids or rec.kind(camera_id) != "thermal":
        thermal = [c for c in rec.camera_ids if rec.kind(c) == "thermal"]
        raise InvalidInputError(
            f"{rec.folder} has no thermal camera {camera_id!r} (thermal cameras: "
            f"{', '.join(thermal) or 'none'}): pass --thermal-camera"
        )
    return rec.images(camera_id)
