"""A recording on disk: frames of several cameras, their timing, and optional ground truth.

Layout (see ``docs/recording-format.md``)::

    recording.yaml              cameras, radiometry, calibration references, metadata
    frames.csv                  camera_id,frame_index,timestamp_s,nuc,file (one row per frame)
    frames/<camera_id>/<frame_index>.png   16-bit raw counts (thermal), 16-bit depth
                                (depth cameras, ``depth_scale`` units per metre) or 8-bit RGB
                                (colour cameras)
    groundtruth/                cameras/<id>.yaml, rig.yaml, registration.yaml, tracks.csv,
                                corners.csv, boxes/<camera_id>.txt (MOTChallenge), …

Frames are appended one by one (PNG first, then its CSV row, flushed), so a crash loses at
most the frame being written.
"""

from __future__ import annotations

import csv
import math
import shutil
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from thermokit._errors import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.camera import Rig, load, load_transform, save, save_transform
from thermokit.io._image import read_image, write_image
from thermokit.thermal import FrameSet, Radiometry, ThermalFrame, radiometry_from_dict

FORMAT = "thermokit-recording"
SCHEMA_VERSION = 1
_FRAME_COLUMNS = ["camera_id", "frame_index", "timestamp_s", "nuc", "file"]
_TEXT_COLUMNS = {"class", "camera_id", "target", "object_class", "frame"}
MOT_CLASSES = {"person": 1, "cyclist": 2, "car": 3, "static_person": 7}
#: Camera kinds a recording holds; ``thermal`` is the default (absent ``kind`` key).
KINDS = ("thermal", "depth", "color", "hdr")
DEFAULT_DEPTH_SCALE = 1000.0  # PNG units per metre: millimetres, as Kinect / TUM / Redwood


@dataclass(frozen=True)
class ImageFrame:
    """One frame of any camera kind, as :meth:`Recording.images` yields it.

    Attributes
    ----------
    camera_id, frame_index, timestamp_s, nuc : as in ``frames.csv``
    image : thermal: (H, W) float32 °C; depth: (H, W) float32 metres, NaN = no measurement;
        colour: (H, W, 3) uint8 RGB; hdr: (H, W) uint16 linear grey (high-dynamic-range
        camera: counts proportional to irradiance × exposure, 0 … 65535)
    kind : ``thermal``, ``depth``, ``color`` or ``hdr``
    """

    camera_id: str
    frame_index: int
    timestamp_s: float
    nuc: bool
    image: np.ndarray
    kind: str


@dataclass(frozen=True)
class _Row:
    camera_id: str
    frame_index: int
    timestamp_s: float
    nuc: bool
    file: str


def _fmt(v: object) -> str:
    if isinstance(v, bool | np.bool_):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return repr(float(v)) if math.isfinite(v) else ""
    return str(v)


class GroundTruth:
    """Accessors for ``groundtruth/``; each returns None when that file is absent."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    @property
    def rig(self) -> Rig | None:
        p = self.folder / "rig.yaml"
        if not p.is_file():
            return None
        rig = load(p)
        if not isinstance(rig, Rig):
            raise ThermokitIOError(
                f"{p} holds a single {rig.model} camera, not a rig: write it with "
                "Recording.write_calibration_truth"
            )
        return rig

    @property
    def cameras(self) -> dict[str, Any] | None:
        d = self.folder / "cameras"
        if not d.is_dir():
            return None
        return {p.stem: load(p) for p in sorted(d.glob("*.yaml"))}

    @property
    def registration(self) -> np.ndarray | None:
        """(4, 4) ``vehicle_from_rig`` for vehicle scenarios."""
        p = self.folder / "registration.yaml"
        return load_transform(p, "vehicle_from_rig") if p.is_file() else None

    def table(self, name: str) -> dict[str, np.ndarray] | None:
        """``groundtruth/<name>.csv`` as columns (numeric columns float64, text columns str)."""
        return _read_table(self.folder / f"{name}.csv")

    @property
    def tracks(self) -> dict[str, np.ndarray] | None:
        return self.table("tracks")

    @property
    def corners(self) -> dict[str, np.ndarray] | None:
        return self.table("corners")

    @property
    def boxes(self) -> dict[str, dict[str, np.ndarray]] | None:
        """The recorded boxes, per camera.

        ``frame_index`` (0-based), ``object_id``, ``xyxy`` (N, 4) float64 pixels, ``class_id``,
        ``visibility``.
        """
        d = self.folder / "boxes"
        if not d.is_dir():
            return None
        return {p.stem: _read_mot(p) for p in sorted(d.glob("*.txt"))}


def _read_table(path: Path) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ThermokitIOError(f"cannot read {path}: {exc}") from exc
    if not rows:
        raise ThermokitIOError(f"{path} is empty: it needs a header line")
    header, body = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for k, name in enumerate(header):
        values = [r[k] if k < len(r) else "" for r in body]
        if name in _TEXT_COLUMNS:
            cols[name] = np.array(values, dtype=str)
            continue
        try:
            cols[name] = np.array([float(v) if v != "" else np.nan for v in values])
        except ValueError:
            cols[name] = np.array(values, dtype=str)
    return cols


def _read_mot(path: Path) -> dict[str, np.ndarray]:
    try:
        data = np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError) as exc:
        raise ThermokitIOError(f"cannot read MOT file {path}: {exc}") from exc
    if data.size == 0:
        data = np.zeros((0, 9))
    if data.shape[1] < 9:
        raise ThermokitIOError(f"{path}: MOT ground truth needs 9 columns, got {data.shape[1]}")
    xywh = data[:, 2:6]
    return {
        "frame_index": data[:, 0].astype(np.int64) - 1,
        "object_id": data[:, 1].astype(np.int64),
        "xyxy": np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], axis=1),
        "class_id": data[:, 7].astype(np.int64),
        "visibility": data[:, 8],
    }


@dataclass(eq=False)
class Recording:
    """A recording folder (see the module docstring).

    Build with :meth:`create` (writing) or :meth:`open` (reading); use as a context manager
    when writing.

    Examples
    --------
    Two cameras, three trigger instants; ``cam1`` drops its last frame:

    >>> import tempfile
    >>> import numpy as np
    >>> from thermokit.io import Recording
    >>> from thermokit.thermal import LinearRadiometry, ThermalFrame
    >>> tmp = tempfile.TemporaryDirectory()
    >>> rad = LinearRadiometry(gain_c_per_count=0.01, offset_c=-40.0)
    >>> with Recording.create(tmp.name, ["cam0", "cam1"], radiometry=rad) as rec:
    ...     for k in range(3):
    ...         for cam in ("cam0", "cam1")[: 2 if k < 2 else 1]:
    ...             counts = np.full((24, 32), 6000 + k, np.uint16)
    ...             _ = rec.append(ThermalFrame(counts, rad, cam, k, k / 27 + 0.001))
    >>> rec = Recording.open(tmp.name)
    >>> len(rec), rec.camera_ids
    (5, ['cam0', 'cam1'])
    >>> [sorted(s.present()) for s in rec.frame_sets(tolerance_s=0.01)]
    [['cam0', 'cam1'], ['cam0', 'cam1'], ['cam0']]
    >>> round(float(next(rec.frames("cam1")).celsius()[0, 0]), 2)
    20.0
    >>> tmp.cleanup()
    """

    folder: Path
    config: dict[str, Any]
    _rows: list[_Row] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    _csv: Any = None
    _writer: Any = None

    # -- writing -------------------------------------------------------------------------
    @classmethod
    def create(
        cls,
        folder: str | Path,
        cameras: Sequence[str] | Mapping[str, Any],
        *,
        radiometry: Radiometry | Mapping[str, Radiometry] | None = None,
        metadata: Mapping[str, Any] | None = None,
        calibration: Mapping[str, str] | None = None,
        overwrite: bool = False,
        kinds: Mapping[str, str] | None = None,
        depth_scale: float = DEFAULT_DEPTH_SCALE,
    ) -> Recording:
        """Start a new recording.

        Parameters
        ----------
        folder : created; an existing non-empty folder is refused unless ``overwrite``
        cameras : camera ids (stable names such as ``cam0``), or a mapping id → camera model
            (its resolution is recorded)
        radiometry : one model for all cameras or one per camera id
        metadata : scenario description etc. (YAML-serialisable values)
        calibration : references to calibration files, relative to ``folder``
        overwrite : delete an existing folder's contents first
        kinds : camera id → ``thermal`` (default), ``depth``, ``color`` or ``hdr`` for the cameras
            that are not thermal; depth and colour frames are written with
            :meth:`append_image`
        depth_scale : PNG units per metre of the depth cameras (default 1000: millimetres)
        """
        folder = Path(folder)
        ids = list(cameras)
        if not ids or any(not isinstance(c, str) or not c or "/" in c for c in ids):
            raise InvalidInputError(
                f"cameras must be non-empty ids without '/', e.g. ['cam0', 'cam1'], got {ids!r}"
            )
        kinds = dict(kinds or {})
        for cid, kind in kinds.items():
            if cid not in ids:
                raise InvalidInputError(
                    f"kinds names camera {cid!r}, which is not in cameras ({', '.join(ids)})"
                )
            if kind not in KINDS:
                raise InvalidInputError(
                    f"camera {cid!r}: kind must be one of {', '.join(KINDS)}, got {kind!r}"
                )
        scale = float(depth_scale)
        if not math.isfinite(scale) or scale <= 0:
            raise InvalidInputError(
                f"depth_scale must be > 0 PNG units per metre (1000 = millimetres), "
                f"got {depth_scale!r}"
            )
        if folder.exists():
            if not folder.is_dir():
                raise ThermokitIOError(f"{folder} exists and is not a folder: choose another path")
            if any(folder.iterdir()):
                if not overwrite:
                    raise ThermokitIOError(
                        f"output folder {folder} exists and is not empty: choose another folder "
                        "or pass overwrite=True (--overwrite) to replace it"
                    )
                shutil.rmtree(folder)
        try:
            (folder / "frames").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ThermokitIOError(f"cannot create {folder}: {exc}") from exc
        cams: dict[str, dict[str, Any]] = {}
        for cid in ids:
            entry: dict[str, Any] = {}
            model = cameras[cid] if isinstance(cameras, Mapping) else None
            if model is not None:
                entry["resolution_wh"] = [int(v) for v in model.resolution_wh]
            kind = kinds.get(cid, "thermal")
            if kind != "thermal":
                entry["kind"] = kind
                if kind == "depth":
                    entry["depth_scale"] = scale
            else:
                rad = radiometry.get(cid) if isinstance(radiometry, Mapping) else radiometry
                if rad is not None:
                    entry["radiometry"] = rad.to_dict()
            cams[cid] = entry
        config = {
            "format": FORMAT,
            "schema_version": SCHEMA_VERSION,
            "cameras": cams,
            "calibration": dict(calibration or {}),
            "metadata": _plain(dict(metadata or {})),
        }
        rec = cls(folder, config)
        rec._write_config()
        rec._csv = (folder / "frames.csv").open("w", newline="", encoding="utf-8")
        rec._writer = csv.writer(rec._csv)
        rec._writer.writerow(_FRAME_COLUMNS)
        rec._csv.flush()
        return rec

    def _write_config(self) -> None:
        text = yaml.safe_dump(self.config, sort_keys=False, allow_unicode=True)
        tmp = self.folder / "recording.yaml.tmp"
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(self.folder / "recording.yaml")

    def append(self, frame: ThermalFrame) -> Path:
        """Write one frame (16-bit PNG of its raw counts) and its ``frames.csv`` row."""
        if self._writer is None:
            raise ThermokitError("this recording is not open for writing: use Recording.create")
        if not isinstance(frame, ThermalFrame):
            raise InvalidInputError(f"append() takes a ThermalFrame, got {type(frame).__name__}")
        self._check_camera(frame.camera_id)
        if self.kind(frame.camera_id) != "thermal":
            raise InvalidInputError(
                f"camera {frame.camera_id!r} is a {self.kind(frame.camera_id)} camera: write its "
                "frames with append_image(camera_id, frame_index, timestamp_s, image)"
            )
        return self._write_row(
            frame.camera_id, frame.frame_index, frame.timestamp_s, frame.nuc, frame.counts()
        )

    def append_image(
        self,
        camera_id: str,
        frame_index: int,
        timestamp_s: float,
        image: np.ndarray,
        *,
        nuc: bool = False,
    ) -> Path:
        """Write one frame of a depth or colour camera and its ``frames.csv`` row.

        Parameters
        ----------
        camera_id : a camera created with ``kinds={camera_id: "depth" | "color" | "hdr"}``
        frame_index : the camera's frame counter (>= 0; gaps are dropped frames)
        timestamp_s : the camera's own clock, seconds
        image : depth: (H, W) float metres (NaN, inf, 0 and negative values = no
            measurement; stored as ``round(metres × depth_scale)`` in a 16-bit PNG);
            colour: (H, W, 3) uint8 RGB; hdr: (H, W) uint16 linear grey (16-bit PNG)
        nuc : recorded in ``frames.csv`` (meaningful for thermal cameras; default False)

        Raises
        ------
        InvalidInputError
            Unknown or thermal camera, a negative index, a non-finite timestamp, an image of
            the wrong dtype / shape, a depth beyond what 16 bits hold at this scale.
        """
        if self._writer is None:
            raise ThermokitError("this recording is not open for writing: use Recording.create")
        self._check_camera(camera_id)
        kind = self.kind(camera_id)
        if isinstance(frame_index, bool) or not isinstance(frame_index, int | np.integer):
            raise InvalidInputError(f"frame_index must be an int >= 0, got {frame_index!r}")
        if frame_index < 0:
            raise InvalidInputError(f"frame_index must be >= 0, got {frame_index}")
        if not math.isfinite(float(timestamp_s)):
            raise InvalidInputError(f"timestamp_s must be finite seconds, got {timestamp_s!r}")
        arr = np.asarray(image)
        if kind == "thermal":
            raise InvalidInputError(
                f"camera {camera_id!r} is thermal: write its frames with append(ThermalFrame)"
            )
        want = self.config["cameras"][camera_id].get("resolution_wh")
        if kind == "depth":
            if arr.ndim != 2 or arr.dtype.kind != "f" or arr.size == 0:
                raise InvalidInputError(
                    f"depth image for {camera_id!r} must be (H, W) float metres, got shape "
                    f"{arr.shape} dtype {arr.dtype}"
                )
            scale = self.depth_scale(camera_id)
            valid = np.isfinite(arr) & (arr > 0)
            if valid.any() and float(arr[valid].max()) * scale > 65535.0:
                raise InvalidInputError(
                    f"depth up to {float(arr[valid].max()):.3f} m does not fit 16 bits at "
                    f"depth_scale {scale:g}: create the recording with a smaller depth_scale"
                )
            stored = np.zeros(arr.shape, np.uint16)
            stored[valid] = np.rint(arr[valid] * scale).astype(np.uint16)
        elif kind == "hdr":
            if arr.ndim != 2 or arr.dtype != np.uint16 or arr.size == 0:
                raise InvalidInputError(
                    f"hdr image for {camera_id!r} must be (H, W) uint16 linear grey, got shape "
                    f"{arr.shape} dtype {arr.dtype}"
                )
            stored = arr
        else:
            if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or arr.size == 0:
                raise InvalidInputError(
                    f"colour image for {camera_id!r} must be (H, W, 3) uint8 RGB, got shape "
                    f"{arr.shape} dtype {arr.dtype}"
                )
            stored = arr
        if want is not None and (arr.shape[1], arr.shape[0]) != tuple(want):
            raise InvalidInputError(
                f"{camera_id!r} image is {arr.shape[1]}x{arr.shape[0]}, the recording says "
                f"{want[0]}x{want[1]}"
            )
        return self._write_row(camera_id, int(frame_index), float(timestamp_s), bool(nuc), stored)

    def _check_camera(self, camera_id: str) -> None:
        if camera_id not in self.config["cameras"]:
            raise InvalidInputError(
                f"camera {camera_id!r} is not in this recording "
                f"({', '.join(self.config['cameras'])}): list it in Recording.create(cameras=...)"
            )

    def _write_row(
        self, camera_id: str, frame_index: int, timestamp_s: float, nuc: bool, image: np.ndarray
    ) -> Path:
        rel = f"frames/{camera_id}/{frame_index:06d}.png"
        write_image(self.folder / rel, image)
        row = _Row(camera_id, frame_index, timestamp_s, nuc, rel)
        self._writer.writerow([_fmt(getattr(row, c)) for c in _FRAME_COLUMNS])
        self._csv.flush()
        self._rows.append(row)
        return self.folder / rel

    def update_metadata(self, **values: Any) -> None:
        """Add / replace metadata entries in ``recording.yaml``."""
        self.config["metadata"].update(_plain(values))
        self._write_config()

    def write_calibration_truth(self, rig: Rig, vehicle_from_rig: np.ndarray | None = None) -> None:
        """Ground-truth intrinsics / extrinsics as thermokit calibration YAML."""
        gt = self.folder / "groundtruth"
        for cid in rig.names:
            save(rig.cameras[cid], gt / "cameras" / f"{cid}.yaml", camera_id=cid)
        save(rig, gt / "rig.yaml")
        if vehicle_from_rig is not None:
            save_transform(gt / "registration.yaml", "vehicle_from_rig", vehicle_from_rig)

    def write_table(self, name: str, columns: Mapping[str, Sequence[Any] | np.ndarray]) -> Path:
        """``groundtruth/<name>.csv`` from equal-length columns (floats keep 17 digits)."""
        lengths = {len(v) for v in columns.values()}
        if len(lengths) > 1:
            raise InvalidInputError(f"table {name!r} columns differ in length: {sorted(lengths)}")
        path = self.folder / "groundtruth" / f"{name}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(list(columns))
            for row in zip(*columns.values(), strict=True):
                w.writerow([_fmt(v) for v in row])
        return path

    def write_boxes(
        self,
        camera_id: str,
        frame_index: Sequence[Any] | np.ndarray,
        object_id: Sequence[Any] | np.ndarray,
        xyxy: Sequence[Any] | np.ndarray,
        class_id: Sequence[Any] | np.ndarray,
        visibility: Sequence[Any] | np.ndarray,
    ) -> Path:
        """MOTChallenge ground truth ``frame, id, left, top, width, height, 1, class, visibility``.

        frame = frame_index + 1; pixel coordinates as thermokit ``uv``.
        """
        path = self.folder / "groundtruth" / "boxes" / f"{camera_id}.txt"
        path.parent.mkdir(parents=True, exist_ok=True)
        xyxy = np.asarray(xyxy, float).reshape(-1, 4)
        with path.open("w", encoding="utf-8") as f:
            for fi, oid, b, cls_id, vis in zip(
                frame_index, object_id, xyxy, class_id, visibility, strict=True
            ):
                f.write(
                    f"{int(fi) + 1},{int(oid)},{b[0]:.3f},{b[1]:.3f},{b[2] - b[0]:.3f},"
                    f"{b[3] - b[1]:.3f},1,{int(cls_id)},{float(vis):.3f}\n"
                )
        return path

    def close(self) -> None:
        """Finish writing (the recording stays readable even without it)."""
        if self._csv is not None:
            self._csv.close()
            self._csv = self._writer = None

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading -------------------------------------------------------------------------
    @classmethod
    def open(cls, folder: str | Path) -> Recording:
        """Open a recording for reading.

        Raises
        ------
        ThermokitIOError
            The folder, ``recording.yaml`` or ``frames.csv`` is missing or malformed.
        """
        folder = Path(folder)
        path = folder / "recording.yaml"
        if not path.is_file():
            raise ThermokitIOError(
                f"{folder} is not a recording: {path.name} is missing (write recordings with "
                "thermokit.io.Recording or `thermokit sim`)"
            )
        try:
            config = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise ThermokitIOError(f"{path} is not valid YAML: {exc}") from exc
        if not isinstance(config, dict) or config.get("format") != FORMAT:
            raise ThermokitIOError(f"{path} is not a thermokit recording (needs format: {FORMAT})")
        if int(config.get("schema_version", 0)) > SCHEMA_VERSION:
            raise ThermokitIOError(
                f"{path} has schema_version {config['schema_version']}, newer than this "
                f"thermokit reads ({SCHEMA_VERSION}): upgrade thermokit"
            )
        cams = config.get("cameras")
        if not isinstance(cams, dict) or not cams:
            raise ThermokitIOError(f"{path} lists no cameras (a 'cameras' mapping is required)")
        for cid, entry in cams.items():
            kind = entry.get("kind", "thermal") if isinstance(entry, dict) else None
            if kind not in KINDS:
                raise ThermokitIOError(
                    f"{path}: camera {cid!r} has kind {kind!r}; a camera entry is a mapping "
                    f"whose kind is one of {', '.join(KINDS)} (absent = thermal)"
                )
            if kind == "depth":
                scale = entry.get("depth_scale", DEFAULT_DEPTH_SCALE)
                if (
                    isinstance(scale, bool)
                    or not isinstance(scale, int | float)
                    or not math.isfinite(scale)
                    or scale <= 0
                ):
                    raise ThermokitIOError(
                        f"{path}: depth camera {cid!r} has depth_scale {scale!r}; it must be "
                        "> 0 PNG units per metre (1000 = millimetres)"
                    )
        config.setdefault("metadata", {})
        config.setdefault("calibration", {})
        rec = cls(folder, config)
        rec._rows = rec._read_index()
        return rec

    def _read_index(self) -> list[_Row]:
        path = self.folder / "frames.csv"
        try:
            with path.open(newline="", encoding="utf-8") as f:
                lines = list(csv.reader(f))
        except FileNotFoundError:
            raise ThermokitIOError(f"{path} is missing: the recording has no frame index") from None
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise ThermokitIOError(f"cannot read {path}: {exc}") from exc
        if not lines or lines[0] != _FRAME_COLUMNS:
            raise ThermokitIOError(
                f"{path} must start with the header {','.join(_FRAME_COLUMNS)}, "
                f"got {','.join(lines[0]) if lines else 'an empty file'}"
            )
        rows = []
        for n, line in enumerate(lines[1:], start=2):
            try:
                if len(line) != len(_FRAME_COLUMNS):
                    raise ValueError(f"{len(line)} fields instead of {len(_FRAME_COLUMNS)}")
                cid, idx, ts, nuc, file = line
                if cid not in self.config["cameras"]:
                    raise ValueError(f"camera {cid!r} is not listed in recording.yaml")
                if nuc not in ("0", "1"):
                    raise ValueError(f"nuc must be 0 or 1, got {nuc!r}")
                row = _Row(cid, int(idx), float(ts), nuc == "1", file)
                if not math.isfinite(row.timestamp_s) or row.frame_index < 0:
                    raise ValueError("timestamp_s must be finite and frame_index >= 0")
            except ValueError as exc:
                if n == len(lines):  # a last line cut by a crash
                    self.skipped.append((f"frames.csv line {n}", f"truncated row: {exc}"))
                    continue
                raise ThermokitIOError(f"{path} line {n} is malformed: {exc}") from None
            rows.append(row)
        order = {c: k for k, c in enumerate(self.config["cameras"])}
        rows.sort(key=lambda r: (r.timestamp_s, order[r.camera_id], r.frame_index))
        return rows

    @property
    def camera_ids(self) -> list[str]:
        return list(self.config["cameras"])

    @property
    def metadata(self) -> dict[str, Any]:
        return self.config["metadata"]

    def kind(self, camera_id: str) -> str:
        """The camera's kind: ``thermal``, ``depth``, ``color`` or ``hdr``."""
        entry = self.config["cameras"].get(camera_id)
        if entry is None:
            raise InvalidInputError(
                f"camera {camera_id!r} is not in this recording ({', '.join(self.camera_ids)})"
            )
        return str(entry.get("kind", "thermal"))

    def depth_scale(self, camera_id: str) -> float:
        """PNG units per metre of a depth camera (1000 = millimetres)."""
        if self.kind(camera_id) != "depth":
            raise InvalidInputError(
                f"camera {camera_id!r} is a {self.kind(camera_id)} camera, not a depth camera"
            )
        return float(self.config["cameras"][camera_id].get("depth_scale", DEFAULT_DEPTH_SCALE))

    def index(self, camera_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One camera's ``frames.csv`` rows without reading an image, in frame-index order.

        Returns
        -------
        frame_index : (N,) int64
        timestamp_s : (N,) float64, the camera's clock
        nuc : (N,) bool
        """
        self.kind(camera_id)  # an unknown camera raises
        rows = sorted((r for r in self._rows if r.camera_id == camera_id),
                      key=lambda r: r.frame_index)  # fmt: skip
        return (
            np.array([r.frame_index for r in rows], np.int64),
            np.array([r.timestamp_s for r in rows], np.float64),
            np.array([r.nuc for r in rows], bool),
        )

    @property
    def thermal_ids(self) -> list[str]:
        """The thermal cameras, in the recording's order."""
        return [c for c in self.camera_ids if self.kind(c) == "thermal"]

    def radiometry(self, camera_id: str) -> Radiometry | None:
        entry = self.config["cameras"].get(camera_id)
        if entry is None:
            raise InvalidInputError(f"camera {camera_id!r} is not in this recording")
        d = entry.get("radiometry")
        return None if d is None else radiometry_from_dict(dict(d))

    @property
    def groundtruth(self) -> GroundTruth:
        return GroundTruth(self.folder / "groundtruth")

    def __len__(self) -> int:
        return len(self._rows)

    def _load(self, row: _Row, radiometry: dict[str, Radiometry | None]) -> ThermalFrame | None:
        try:
            image = read_image(self.folder / row.file)
        except ThermokitIOError as exc:
            self.skipped.append((row.file, str(exc)))
            return None
        entry = self.config["cameras"][row.camera_id]
        want = entry.get("resolution_wh")
        if image.dtype != np.uint16 or image.ndim != 2:
            self.skipped.append((row.file, f"not a 16-bit grey PNG ({image.dtype}, {image.shape})"))
            return None
        if want is not None and (image.shape[1], image.shape[0]) != tuple(want):
            self.skipped.append((row.file, f"size {image.shape[::-1]} instead of {tuple(want)}"))
            return None
        return ThermalFrame(
            image, radiometry[row.camera_id], row.camera_id, row.frame_index, row.timestamp_s,
            row.nuc,
        )  # fmt: skip

    def frames(self, camera_id: str | None = None) -> Iterator[ThermalFrame]:
        """Thermal frames in time order (all thermal cameras, or one).

        Depth and colour cameras are read with :meth:`images`. Unreadable PNGs are skipped
        and listed in :attr:`skipped`.
        """
        if camera_id is not None and self.kind(camera_id) != "thermal":
            raise InvalidInputError(
                f"camera {camera_id!r} is a {self.kind(camera_id)} camera: read it with "
                f"images({camera_id!r})"
            )
        thermal = set(self.thermal_ids)
        rads = {c: self.radiometry(c) for c in thermal}
        for row in self._rows:
            if (camera_id is None and row.camera_id in thermal) or row.camera_id == camera_id:
                frame = self._load(row, rads)
                if frame is not None:
                    yield frame

    def images(self, camera_id: str) -> Iterator[ImageFrame]:
        """One camera's frames in time order as :class:`ImageFrame` (any kind).

        Depth comes as float32 metres with NaN where the PNG holds 0, colour as uint8 RGB,
        thermal as float32 °C (the camera needs a radiometry). Unreadable images and images
        of the wrong layout or size are skipped and listed in :attr:`skipped`.
        """
        kind = self.kind(camera_id)
        if kind == "thermal":
            for frame in self.frames(camera_id):
                yield ImageFrame(
                    frame.camera_id, frame.frame_index, frame.timestamp_s, frame.nuc,
                    np.asarray(frame.celsius(), np.float32), kind,
                )  # fmt: skip
            return
        entry = self.config["cameras"][camera_id]
        want = entry.get("resolution_wh")
        scale = self.depth_scale(camera_id) if kind == "depth" else 1.0
        for row in self._rows:
            if row.camera_id != camera_id:
                continue
            try:
                image = read_image(self.folder / row.file)
            except ThermokitIOError as exc:
                self.skipped.append((row.file, str(exc)))
                continue
            if kind == "depth" and (image.dtype != np.uint16 or image.ndim != 2):
                self.skipped.append(
                    (row.file, f"not a 16-bit grey depth PNG ({image.dtype}, {image.shape})")
                )
                continue
            if kind == "hdr" and (image.dtype != np.uint16 or image.ndim != 2):
                self.skipped.append(
                    (row.file, f"not a 16-bit grey HDR PNG ({image.dtype}, {image.shape})")
                )
                continue
            if kind == "color" and (image.dtype != np.uint8 or image.ndim != 3):
                self.skipped.append(
                    (row.file, f"not an 8-bit RGB PNG ({image.dtype}, {image.shape})")
                )
                continue
            if want is not None and (image.shape[1], image.shape[0]) != tuple(want):
                self.skipped.append(
                    (row.file, f"size {image.shape[1::-1]} instead of {tuple(want)}")
                )
                continue
            if kind == "depth":
                metres = image.astype(np.float32) / np.float32(scale)
                metres[image == 0] = np.nan
                image = metres
            yield ImageFrame(row.camera_id, row.frame_index, row.timestamp_s, row.nuc, image, kind)

    def frame_sets(self, tolerance_s: float) -> Iterator[FrameSet]:
        """Group frames of all thermal cameras by nearest timestamps.

        A set starts at its earliest frame and collects, per camera, the first frame within
        ``tolerance_s`` of it; a camera without one is None (dropped). ``FrameSet.timestamp_s``
        is the mean of the present frames' timestamps.
        """
        tol = float(tolerance_s)
        if not math.isfinite(tol) or tol <= 0:
            raise InvalidInputError(f"tolerance_s must be > 0 seconds, got {tolerance_s!r}")
        thermal = self.thermal_ids
        rads = {c: self.radiometry(c) for c in thermal}
        groups: list[dict[str, _Row]] = []
        current: dict[str, _Row] = {}
        start = 0.0
        for row in self._rows:
            if row.camera_id not in rads:
                continue
            if current and (row.camera_id in current or row.timestamp_s - start > tol):
                groups.append(current)
                current = {}
            if not current:
                start = row.timestamp_s
            current[row.camera_id] = row
        if current:
            groups.append(current)
        for index, group in enumerate(groups):
            frames = {c: (self._load(group[c], rads) if c in group else None)
                      for c in thermal}  # fmt: skip
            times = [f.timestamp_s for f in frames.values() if f is not None]
            if times:
                yield FrameSet(frames, index, float(np.mean(times)))


def _plain(value: Any) -> Any:
    """Convert numpy scalars / arrays / tuples to YAML-safe Python values."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, Path):
        return str(value)
    return value
