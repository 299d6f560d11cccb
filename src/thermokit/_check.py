"""Input checks used once at public entry points (internal code trusts its input).

Each helper returns the validated array (converted where that is lossless) and raises
:class:`~thermokit.InvalidInputError` naming the expected and actual shape / dtype.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import SupportsInt

import numpy as np

from thermokit._errors import InvalidInputError


def _shape_str(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"


def check_array(
    value: object,
    name: str,
    shape: Sequence[int | None],
    *,
    dtype: type | np.dtype | None = np.float64,
    finite: bool = True,
) -> np.ndarray:
    """Return ``value`` as an array of ``shape`` (``None`` = any length) and ``dtype``.

    Raises :class:`InvalidInputError` when the number of dimensions or a fixed dimension
    differs, when the values cannot be cast, or (``finite=True``) when any value is NaN/inf.
    """
    try:
        arr = np.asarray(value) if dtype is None else np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{name} must be a numeric array of shape {_shape_str(shape)}: {exc}"
        ) from exc
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=False)
    ):
        raise InvalidInputError(
            f"{name} must have shape {_shape_str(shape)}, got {tuple(arr.shape)}"
        )
    if finite and arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidInputError(
            f"{name} contains {bad} non-finite value(s) (NaN or inf): remove or mask them first"
        )
    return arr


def check_points(value: object, name: str, dim: int) -> np.ndarray:
    """(N, dim) float64 finite points; a single (dim,) point is *not* accepted silently."""
    return check_array(value, name, (None, dim))


def check_matrix(value: object, name: str, rows: int, cols: int) -> np.ndarray:
    return check_array(value, name, (rows, cols))


def check_positive(value: float, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_resolution(value: Iterable[SupportsInt], name: str = "resolution_wh") -> tuple[int, int]:
    """A (width, height) in pixels, both > 0, returned as a tuple of ``int``."""
    w, h = (int(v) for v in value)
    if w <= 0 or h <= 0:
        raise InvalidInputError(f"{name} must be positive, got {value}")
    return w, h


def check_camera_id(value: object, name: str = "camera_id") -> str:
    """A camera's name in its rig: a non-empty ``str`` (returned as given)."""
    if not isinstance(value, str) or not value:
        raise InvalidInputError(f"{name} must be a non-empty string, got {value!r}")
    return value


def check_rig_cameras(
    given: Iterable[str], rig_names: Sequence[str], what: str, hint: str = "is it from another rig?"
) -> None:
    """Raise when ``given`` names a camera that ``rig_names`` does not have.

    ``what`` names the holder of the cameras in the message ("frame set", "frames", a
    recording's folder); ``hint`` says what to check.
    """
    unknown = [c for c in given if c not in rig_names]
    if unknown:
        raise InvalidInputError(
            f"{what} has camera(s) {unknown} that are not in the rig "
            f"({', '.join(rig_names)}): {hint}"
        )


def check_image(
    value: object, name: str = "image", *, channels: Sequence[int] = (1,)
) -> np.ndarray:
    """A (H, W) or (H, W, C) image with C in ``channels``; uint8, uint16 or float32/64."""
    arr = np.asarray(value)
    ok_shape = (arr.ndim == 2 and 1 in channels) or (arr.ndim == 3 and arr.shape[2] in channels)
    if not ok_shape or arr.shape[0] == 0 or arr.shape[1] == 0:
        want = " or ".join("(H, W)" if c == 1 else f"(H, W, {c})" for c in channels)
        raise InvalidInputError(f"{name} must have shape {want}, got {tuple(arr.shape)}")
    if arr.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        raise InvalidInputError(
            f"{name} must be uint8, uint16 or float32/float64, got {arr.dtype}: "
            "convert it (e.g. raw counts to uint16) first"
        )
    return arr
