"""Readers of RGB-D sequences in four layouts, all yielding :class:`RGBDFrame`.

Layouts (``open_rgbd`` detects which):

- ``tum``: TUM RGB-D — ``rgb.txt`` / ``depth.txt`` (``timestamp file`` lines), optional
  ``associations.txt`` (``t_rgb rgb t_depth depth``), optional ``groundtruth.txt`` (TUM poses);
  depth PNG scale 5000 per metre.
- ``frames``: ``frame-XXXXXX.color.{jpg,png}``, ``frame-XXXXXX.depth.png`` (millimetres;
  65535 = no data) and optional ``frame-XXXXXX.pose.txt`` (4×4 ``world_from_cam``), with
  ``camera-intrinsics.txt`` (3×3) beside them (3DMatch / 7-Scenes).
- ``redwood``: ``depth/*.png`` (mm), ``color/*.{jpg,png}``, an Open3D intrinsics JSON
  (``camera*.json`` / ``intrinsic*.json``) and optional ``trajectory.log``.
- ``recording``: a thermokit recording with a ``depth`` camera and optionally a colour camera
  (see ``docs/recording-format.md``); colour is registered to depth with the truth or given
  calibration.

Bad frames (unreadable, no depth, sizes that differ, timestamps duplicated or out of order)
are skipped and counted in :attr:`RGBDSequence.skipped`; a sequence where nothing is readable
raises.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from thermokit._errors import ThermokitError, ThermokitIOError
from thermokit.camera import PinholeCamera
from thermokit.io import read_image
from thermokit.mapping._frames import RGBD_SKIP_REASONS, RGBDFrame
from thermokit.mapping._intrinsics import read_intrinsics, tum_intrinsics
from thermokit.mapping._trajectory import Trajectory, read_redwood_log, read_tum_trajectory

LAYOUTS = ("tum", "frames", "redwood", "recording")
#: Frame rate assumed for layouts that store no timestamps (Redwood, frame-XXXXXX).
DEFAULT_FRAME_RATE = 30.0
#: Largest |t_rgb - t_depth| (s) when pairing TUM rgb.txt and depth.txt (TUM's associate.py).
TUM_MAX_DIFFERENCE_S = 0.02


class _Skip(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class _Entry:
    frame_index: int
    timestamp_s: float
    name: str
    load: Callable[[], tuple[np.ndarray, np.ndarray | None]]


@dataclass
class RGBDSequence:
    """An RGB-D sequence on disk; iterate it for :class:`RGBDFrame` in time order.

    Attributes
    ----------
    layout : one of :data:`LAYOUTS`
    source : the folder read
    camera : depth-camera intrinsics
    reference : Trajectory or None
        The poses shipped with the data (TUM ``groundtruth.txt``, Redwood ``trajectory.log``,
        ``frame-*.pose.txt``, a recording's ``groundtruth/trajectory.txt``), ``frame_index``
        matching the frames'.
    skipped : list of (name, reason)
        Frames skipped while iterating; reasons are keys of ``RGBD_SKIP_REASONS``.
    notes : list of str
        What the reader assumed (intrinsics source, frame rate, colour registration).
    """

    layout: str
    source: Path
    camera: PinholeCamera
    entries: list[_Entry] | Callable[[], Iterator[_Entry]]
    count: int = -1
    reference: Trajectory | None = None
    skipped: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.entries) if isinstance(self.entries, list) else self.count

    @property
    def skipped_counts(self) -> dict[str, int]:
        """Number of skipped frames per reason."""
        return dict(Counter(reason for _, reason in self.skipped))

    def __iter__(self) -> Iterator[RGBDFrame]:
        self.skipped = []
        last_t: float | None = None
        yielded = 0
        listed = 0
        for entry in self.entries if isinstance(self.entries, list) else self.entries():
            listed += 1
            if last_t is not None and entry.timestamp_s == last_t:
                self.skipped.append((entry.name, "duplicate_timestamp"))
                continue
            if last_t is not None and entry.timestamp_s < last_t:
                self.skipped.append((entry.name, "out_of_order"))
                continue
            try:
                depth_m, rgb = entry.load()
            except _Skip as skip:
                self.skipped.append((entry.name, skip.reason))
                continue
            except ThermokitIOError:
                self.skipped.append((entry.name, "unreadable"))
                continue
            if rgb is not None and rgb.shape[:2] != depth_m.shape:
                self.skipped.append((entry.name, "size_mismatch"))
                continue
            if depth_m.shape != (self.camera.resolution_wh[1], self.camera.resolution_wh[0]):
                self.skipped.append((entry.name, "size_mismatch"))
                continue
            if not np.any(np.isfinite(depth_m) & (depth_m > 0)):
                self.skipped.append((entry.name, "no_depth"))
                continue
            last_t = entry.timestamp_s
            yielded += 1
            yield RGBDFrame(depth_m, rgb, entry.timestamp_s, entry.frame_index, self.camera)
        if yielded == 0 and listed:
            raise ThermokitError(
                f"no usable RGB-D frame in {self.source} ({listed} listed): "
                + describe_skips(self.skipped)
            )


def describe_skips(skipped: list[tuple[str, str]]) -> str:
    """One line: ``12 no_depth (depth all zero / NaN …), 3 unreadable (…)``."""
    counts = Counter(reason for _, reason in skipped)
    if not counts:
        return "none skipped"
    return ", ".join(f"{n} {r} ({RGBD_SKIP_REASONS.get(r, r)})" for r, n in counts.most_common())


# -- helpers ---------------------------------------------------------------------------------
def _depth_png(path: Path, scale: float, invalid: int | None = None) -> np.ndarray:
    raw = read_image(path)
    if raw.ndim != 2 or raw.dtype != np.uint16:
        raise _Skip("unreadable")
    depth = raw.astype(np.float32) / np.float32(scale)
    if invalid is not None:
        depth[raw == invalid] = 0.0
    return depth


def _colour(path: Path | None) -> np.ndarray | None:
    if path is None:
        return None
    img = read_image(path)
    if img.ndim == 2:
        img = cv2.cvtColor(
            img if img.dtype == np.uint8 else (img >> 8).astype(np.uint8), cv2.COLOR_GRAY2RGB
        )
    return img


def _image_size(path: Path) -> tuple[int, int]:
    img = read_image(path)
    return int(img.shape[1]), int(img.shape[0])


def _camera_or(
    camera: PinholeCamera | str | Path | None,
    fallback: Callable[[], PinholeCamera | None],
    size_from: Path | None,
    where: Path,
) -> tuple[PinholeCamera, str]:
    if isinstance(camera, PinholeCamera):
        return camera, "given camera"
    if camera is not None:
        wh = _image_size(size_from) if size_from is not None else None
        return read_intrinsics(camera, wh), f"intrinsics from {camera}"
    found = fallback()
    if found is None:
        raise ThermokitIOError(
            f"no intrinsics found for {where}: pass intrinsics=FILE (CLI --intrinsics; an Open3D "
            "JSON, a thermokit camera YAML or a 3×3 text matrix)"
        )
    return found, "intrinsics found beside the data"


def _sorted_listing(folder: Path, suffixes: tuple[str, ...]) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes and p.is_file())


def _number(stem: str, fallback: int) -> int:
    digits = re.findall(r"\d+", stem)
    return int(digits[-1]) if digits else fallback


# -- TUM -------------------------------------------------------------------------------------
def _read_list(path: Path) -> list[tuple[float, str]]:
    out = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.split()
        try:
            out.append((float(parts[0]), parts[1]))
        except (ValueError, IndexError) as exc:
            raise ThermokitIOError(f"{path}:{n}: expected 'timestamp file', got {text!r}") from exc
    return out


def _associate(
    rgb: list[tuple[float, str]], depth: list[tuple[float, str]], max_difference_s: float
) -> list[tuple[float, str, str | None]]:
    """Each depth entry with its nearest colour entry within the tolerance (or None)."""
    if not rgb:
        return [(t, f, None) for t, f in depth]
    t_rgb = np.array([t for t, _ in rgb])
    order = np.argsort(t_rgb)
    t_sorted = t_rgb[order]
    out: list[tuple[float, str, str | None]] = []
    for t, f in depth:
        k = int(np.searchsorted(t_sorted, t))
        best = min((abs(t_sorted[j] - t), j) for j in (k - 1, k) if 0 <= j < len(t_sorted))
        out.append((t, f, rgb[order[best[1]]][1] if best[0] <= max_difference_s else None))
    return out


def _open_tum(
    folder: Path, camera: PinholeCamera | str | Path | None, depth_scale: float | None
) -> RGBDSequence:
    scale = 5000.0 if depth_scale is None else depth_scale
    assoc = folder / "associations.txt"
    if assoc.is_file():
        pairs: list[tuple[float, str, str | None]] = []
        for n, line in enumerate(assoc.read_text(encoding="utf-8").splitlines(), 1):
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            if len(parts) < 4:
                raise ThermokitIOError(f"{assoc}:{n}: expected 't_rgb rgb t_depth depth'")
            # Either order is in use; the depth file is the one under depth/.
            a, b = (parts[0], parts[1]), (parts[2], parts[3])
            (t_dep, file_dep), (_, file_col) = (
                (b, a) if "depth" in b[1] or "depth" not in a[1] else (a, b)
            )
            pairs.append((float(t_dep), file_dep, file_col))
    else:
        depth_list = _read_list(folder / "depth.txt")
        rgb_list = _read_list(folder / "rgb.txt") if (folder / "rgb.txt").is_file() else []
        pairs = _associate(rgb_list, depth_list, TUM_MAX_DIFFERENCE_S)
    if not pairs:
        raise ThermokitIOError(f"{folder}: depth.txt / associations.txt lists no frame")
    first = folder / pairs[0][1]
    wh = _image_size(first) if first.is_file() else (640, 480)
    cam, note = _camera_or(
        camera, lambda: tum_intrinsics(folder, wh), first if first.is_file() else None, folder
    )
    entries = []
    for i, (t, f_d, f_c) in enumerate(pairs):

        def load(f_d: str = f_d, f_c: str | None = f_c) -> tuple[np.ndarray, np.ndarray | None]:
            if f_c is None:
                raise _Skip("no_colour_match")
            return _depth_png(folder / f_d, scale), _colour(folder / f_c)

        entries.append(_Entry(i, t, f_d, load))
    seq = RGBDSequence("tum", folder, cam, entries, notes=[note, f"depth scale {scale:g}/m"])
    gt = folder / "groundtruth.txt"
    if gt.is_file():
        seq.reference = _match_reference(read_tum_trajectory(gt), entries)
    return seq


def _match_reference(
    gt: Trajectory, entries: list[_Entry], max_dt_s: float = 0.02
) -> Trajectory | None:
    """Ground-truth poses interpolated at the frames' timestamps (within ``max_dt_s`` of a pose)."""
    from thermokit.mapping._poses import interpolate_poses

    if len(gt) < 2:
        return None
    times = np.array([e.timestamp_s for e in entries])
    idx = np.array([e.frame_index for e in entries])
    k = np.clip(np.searchsorted(gt.timestamps_s, times), 1, len(gt) - 1)
    near = np.minimum(np.abs(gt.timestamps_s[k] - times), np.abs(gt.timestamps_s[k - 1] - times))
    inside = (times >= gt.timestamps_s[0]) & (times <= gt.timestamps_s[-1]) & (near <= max_dt_s)
    _, first = np.unique(times[inside], return_index=True)
    sel = np.flatnonzero(inside)[first]
    if len(sel) < 2:
        return None
    poses = np.asarray(interpolate_poses(gt, times[sel], method="linear"))
    return Trajectory(times[sel], poses, idx[sel])


# -- frame-XXXXXX ----------------------------------------------------------------------------
_FRAME_RE = re.compile(r"^frame-(\d+)\.depth\.png$")


def _open_frames(
    folder: Path,
    camera: PinholeCamera | str | Path | None,
    depth_scale: float | None,
    frame_rate: float,
) -> RGBDSequence:
    scale = 1000.0 if depth_scale is None else depth_scale
    depth_files = sorted(p for p in folder.iterdir() if _FRAME_RE.match(p.name))
    first = depth_files[0]

    def find() -> PinholeCamera | None:
        for cand in (
            folder / "camera-intrinsics.txt",
            folder.parent / "camera-intrinsics.txt",
            folder / "intrinsics.txt",
        ):
            if cand.is_file():
                return read_intrinsics(cand, _image_size(first))
        return None

    cam, note = _camera_or(camera, find, first, folder)
    entries, poses, pose_idx = [], [], []
    for p in depth_files:
        m = _FRAME_RE.match(p.name)
        assert m is not None
        n = int(m.group(1))
        stem = folder / f"frame-{m.group(1)}"
        colour = next(
            (c for c in (Path(f"{stem}.color.png"), Path(f"{stem}.color.jpg")) if c.is_file()), None
        )

        def load(p: Path = p, colour: Path | None = colour) -> tuple[np.ndarray, np.ndarray | None]:
            return _depth_png(p, scale, invalid=65535), _colour(colour)

        entries.append(_Entry(n, n / frame_rate, p.name, load))
        pose_file = Path(f"{stem}.pose.txt")
        if pose_file.is_file():
            try:
                mat = np.loadtxt(pose_file).reshape(4, 4)
            except ValueError:
                continue
            if np.all(np.isfinite(mat)):
                poses.append(mat)
                pose_idx.append(n)
    seq = RGBDSequence(
        "frames",
        folder,
        cam,
        entries,
        notes=[
            note,
            f"depth scale {scale:g}/m",
            f"no timestamps: frame number / {frame_rate:g} Hz",
        ],
    )
    if len(poses) >= 2:
        seq.reference = Trajectory(
            np.array(pose_idx) / frame_rate, np.array(poses), np.array(pose_idx)
        )
    return seq


# -- Redwood ---------------------------------------------------------------------------------
def _open_redwood(
    folder: Path,
    camera: PinholeCamera | str | Path | None,
    depth_scale: float | None,
    frame_rate: float,
) -> RGBDSequence:
    scale = 1000.0 if depth_scale is None else depth_scale
    depth_files = _sorted_listing(folder / "depth", (".png",))
    colour_dir = next(
        (folder / d for d in ("color", "colour", "image", "rgb") if (folder / d).is_dir()), None
    )
    colours = (
        {}
        if colour_dir is None
        else {p.stem: p for p in _sorted_listing(colour_dir, (".jpg", ".jpeg", ".png"))}
    )
    if not depth_files:
        raise ThermokitIOError(f"{folder / 'depth'} holds no PNG depth image")

    def find() -> PinholeCamera | None:
        for cand in sorted(folder.glob("camera*.json")) + sorted(folder.glob("intrinsic*.json")):
            return read_intrinsics(cand)
        return None

    cam, note = _camera_or(camera, find, depth_files[0], folder)
    entries = []
    for i, p in enumerate(depth_files):
        n = _number(p.stem, i)
        colour = colours.get(p.stem)

        def load(p: Path = p, colour: Path | None = colour) -> tuple[np.ndarray, np.ndarray | None]:
            return _depth_png(p, scale), _colour(colour)

        entries.append(_Entry(n, n / frame_rate, f"depth/{p.name}", load))
    seq = RGBDSequence(
        "redwood",
        folder,
        cam,
        entries,
        notes=[
            note,
            f"depth scale {scale:g}/m",
            f"no timestamps: frame number / {frame_rate:g} Hz",
        ],
    )
    log = folder / "trajectory.log"
    if log.is_file():
        poses = read_redwood_log(log)
        if len(poses) == len(entries):
            idx = np.array([e.frame_index for e in entries])
            seq.reference = Trajectory(idx / frame_rate, np.array(poses), idx)
        else:
            seq.notes.append(
                f"trajectory.log has {len(poses)} poses for {len(entries)} frames: not used"
            )
    return seq
