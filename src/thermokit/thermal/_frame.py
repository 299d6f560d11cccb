"""The thermal pipeline currencies: :class:`ThermalFrame` and :class:`FrameSet`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from thermokit._check import check_camera_id
from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.thermal._radiometry import Radiometry

_UINT16_MAX = np.iinfo(np.uint16).max


@dataclass(frozen=True, eq=False)
class ThermalFrame:
    """One thermal image with where and when it was taken.

    Parameters
    ----------
    image : (H, W) float32 °C, or (H, W) uint16 raw counts
        Non-empty. A float32 image must be finite everywhere: NaN / inf are refused (keep
        invalid pixels in a separate mask). The array is stored as given, not copied.
    radiometry : Radiometry or None
        Converts counts <-> °C. Required for :meth:`celsius` of a uint16 image and for
        :meth:`counts` of a float32 image; a counts-only frame without it is valid.
    camera_id : str
        Non-empty name of the camera in its rig.
    frame_index : int
        ≥ 0, the camera's own frame counter.
    timestamp_s : float
        Finite, seconds on the sensor clock (float64).
    nuc : bool
        True while a shutter / flat-field correction is in progress: the frame is not
        radiometrically valid.
    """

    image: np.ndarray
    radiometry: Radiometry | None = None
    camera_id: str = "cam0"
    frame_index: int = 0
    timestamp_s: float = 0.0
    nuc: bool = False

    def __post_init__(self) -> None:
        image = self.image
        if not isinstance(image, np.ndarray):
            raise InvalidInputError(
                f"ThermalFrame image must be a numpy array, got {type(image).__name__}"
            )
        if image.dtype not in (np.float32, np.uint16):
            raise InvalidInputError(
                f"ThermalFrame image must be float32 °C or uint16 raw counts, got {image.dtype}: "
                "convert with image.astype(np.float32) (°C) or image.astype(np.uint16) (counts)"
            )
        if image.ndim != 2 or image.size == 0:
            raise InvalidInputError(
                f"ThermalFrame image must have shape (H, W) with H, W > 0, got {image.shape}"
            )
        if image.dtype == np.float32 and not np.all(np.isfinite(image)):
            bad = int(np.count_nonzero(~np.isfinite(image)))
            raise InvalidInputError(
                f"ThermalFrame image has {bad} non-finite pixel(s) (NaN or inf): fill them and "
                "keep a separate validity mask"
            )
        if self.radiometry is not None and not isinstance(self.radiometry, Radiometry):
            raise InvalidInputError(
                "radiometry must be a LinearRadiometry, PlanckRadiometry, LeptonRadiometry (or "
                f"provide celsius_from_counts / counts_from_celsius), got {self.radiometry!r}"
            )
        check_camera_id(self.camera_id)
        if isinstance(self.frame_index, bool | np.bool_) or not isinstance(
            self.frame_index, int | np.integer
        ):
            raise InvalidInputError(f"frame_index must be an int, got {self.frame_index!r}")
        if self.frame_index < 0:
            raise InvalidInputError(f"frame_index must be >= 0, got {self.frame_index}")
        object.__setattr__(self, "frame_index", int(self.frame_index))
        try:
            timestamp_s = float(self.timestamp_s)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"timestamp_s must be a number of seconds, got {self.timestamp_s!r}"
            ) from exc
        if not math.isfinite(timestamp_s):
            raise InvalidInputError(f"timestamp_s must be finite, got {self.timestamp_s!r}")
        object.__setattr__(self, "timestamp_s", timestamp_s)
        if not isinstance(self.nuc, bool | np.bool_):
            raise InvalidInputError(f"nuc must be a bool, got {self.nuc!r}")
        object.__setattr__(self, "nuc", bool(self.nuc))

    @property
    def resolution_wh(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return int(self.image.shape[1]), int(self.image.shape[0])

    @property
    def is_celsius(self) -> bool:
        """True when :attr:`image` holds float32 °C (False: uint16 raw counts)."""
        return self.image.dtype == np.float32

    def celsius(self) -> np.ndarray:
        """Return the image in °C.

        Returns
        -------
        (H, W) float32, °C
            The stored array itself for a °C frame (not a copy); converted with
            :attr:`radiometry` for a counts frame.
        """
        if self.is_celsius:
            return self.image
        if self.radiometry is None:
            raise CalibrationError(
                f"frame {self.frame_index} of camera {self.camera_id!r} holds raw counts and has "
                "no radiometry: pass radiometry=LinearRadiometry(...) / PlanckRadiometry(...) / "
                "LeptonRadiometry() when building the frame"
            )
        return self.radiometry.celsius_from_counts(self.image)

    def counts(self) -> np.ndarray:
        """Return the image as raw counts.

        Returns
        -------
        (H, W) uint16, raw counts
            The stored array itself for a counts frame; for a °C frame the radiometry's
            counts rounded to the nearest integer (error if outside 0…65535).
        """
        if not self.is_celsius:
            return self.image
        if self.radiometry is None:
            raise CalibrationError(
                f"frame {self.frame_index} of camera {self.camera_id!r} holds °C and has no "
                "radiometry to convert back to counts: pass radiometry=... when building it"
            )
        counts = np.rint(self.radiometry.counts_from_celsius(self.image))
        lo, hi = float(counts.min()), float(counts.max())
        if lo < 0 or hi > _UINT16_MAX:
            raise InvalidInputError(
                f"counts of frame {self.frame_index} ({self.camera_id!r}) span [{lo:.0f}, "
                f"{hi:.0f}], outside uint16 [0, {_UINT16_MAX}]: use counts_from_celsius for floats"
            )
        return counts.astype(np.uint16)


@dataclass(frozen=True, eq=False)
class FrameSet:
    """The frames of one rig trigger: one :class:`ThermalFrame` (or None) per camera.

    Parameters
    ----------
    frames : dict[str, ThermalFrame | None]
        Keyed by camera id (each present frame's ``camera_id`` must equal its key);
        None = that camera dropped this frame. At least one key.
    index : int
        ≥ 0, the set's index in the rig's stream.
    timestamp_s : float
        Finite, the set's reference time in seconds (e.g. the trigger), float64.

    Attributes
    ----------
    skew_s : float
        max − min ``timestamp_s`` of the present frames, seconds; 0.0 with fewer than two.
    """

    frames: dict[str, ThermalFrame | None]
    index: int
    timestamp_s: float
    skew_s: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.frames, dict) or not self.frames:
            raise InvalidInputError(
                "FrameSet frames must be a non-empty dict {camera_id: ThermalFrame or None}, "
                f"got {self.frames!r}"
            )
        for key, frame in self.frames.items():
            if frame is None:
                continue
            if not isinstance(frame, ThermalFrame):
                raise InvalidInputError(
                    f"FrameSet frames[{key!r}] must be a ThermalFrame or None, "
                    f"got {type(frame).__name__}"
                )
            if frame.camera_id != key:
                raise InvalidInputError(
                    f"FrameSet key {key!r} holds a frame of camera {frame.camera_id!r}: "
                    "key the dict by each frame's camera_id"
                )
        if isinstance(self.index, bool) or not isinstance(self.index, int | np.integer):
            raise InvalidInputError(f"FrameSet index must be an int, got {self.index!r}")
        if self.index < 0:
            raise InvalidInputError(f"FrameSet index must be >= 0, got {self.index}")
        object.__setattr__(self, "index", int(self.index))
        try:
            timestamp_s = float(self.timestamp_s)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"FrameSet timestamp_s must be a number of seconds, got {self.timestamp_s!r}"
            ) from exc
        if not math.isfinite(timestamp_s):
            raise InvalidInputError(f"FrameSet timestamp_s must be finite, got {timestamp_s}")
        object.__setattr__(self, "timestamp_s", timestamp_s)
        times_s = [f.timestamp_s for f in self.frames.values() if f is not None]
        object.__setattr__(self, "skew_s", float(max(times_s) - min(times_s)) if times_s else 0.0)

    def __len__(self) -> int:
        """Number of camera slots (present or missing)."""
        return len(self.frames)

    def present(self) -> dict[str, ThermalFrame]:
        """The frames that arrived, keyed by camera id, in the set's key order."""
        return {key: frame for key, frame in self.frames.items() if frame is not None}

    def missing(self) -> list[str]:
        """Camera ids whose frame was dropped, in the set's key order."""
        return [key for key, frame in self.frames.items() if frame is None]


@dataclass(frozen=True, eq=False)
class FrameInfo:
    """What a per-frame stage may need to know about the frame set it is updated for.

    Every stage that keeps state over time has one method, ``update(x, frame=None)``: the
    currency it transforms (detections, tracks) and, optionally, this record. A stage that
    needs a field raises a clear error when ``frame`` is missing (see
    ``docs/architecture.md``, "Stages").

    Parameters
    ----------
    index : int
        ≥ 0, the frame set's index (counts frames: gaps, ages, hysteresis).
    time_s : float
        Finite, seconds on the sensor clock (float64).
    blind_columns : (W,) bool or None
        Image / panorama columns that no camera saw in this frame set (a camera dropped or
        in NUC); None when everything was seen.
    """

    index: int
    time_s: float
    blind_columns: np.ndarray | None = None

    def __post_init__(self) -> None:
        if isinstance(self.index, bool) or not isinstance(self.index, (int, np.integer)):
            raise InvalidInputError(f"FrameInfo.index must be an int, got {self.index!r}")
        if self.index < 0:
            raise InvalidInputError(f"FrameInfo.index must be >= 0, got {self.index}")
        if not math.isfinite(float(self.time_s)):
            raise InvalidInputError(f"FrameInfo.time_s must be finite, got {self.time_s!r}")
        object.__setattr__(self, "index", int(self.index))
        object.__setattr__(self, "time_s", float(self.time_s))
        if self.blind_columns is not None:
            cols = np.asarray(self.blind_columns)
            if cols.ndim != 1 or cols.dtype != bool:
                raise InvalidInputError(
                    "FrameInfo.blind_columns must be a (W,) bool array, got "
                    f"{cols.dtype} of shape {cols.shape}"
                )
            object.__setattr__(self, "blind_columns", cols)


def require_frame_info(frame: object, who: str, needs: str, fields: str) -> FrameInfo:
    """Return ``frame`` when it is a :class:`FrameInfo`; else raise saying what ``who`` needs.

    ``needs`` says which information the stage reads from it ("the detections' time") and
    ``fields`` the constructor arguments to pass ("index, time_s").
    """
    if not isinstance(frame, FrameInfo):
        raise InvalidInputError(
            f"{who} needs {needs}: pass frame=thermokit.thermal.FrameInfo({fields}), got "
            f"{type(frame).__name__}"
        )
    return frame
