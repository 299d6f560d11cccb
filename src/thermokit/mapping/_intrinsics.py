"""Depth-camera intrinsics from the files RGB-D datasets ship with."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from thermokit._errors import ThermokitIOError
from thermokit.camera import PinholeCamera, load

#: TUM RGB-D's published depth/colour intrinsics per sensor (vision.in.tum.de, "File Formats").
TUM_INTRINSICS = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}


def _pinhole(fx: float, fy: float, cx: float, cy: float, wh: tuple[int, int]) -> PinholeCamera:
    return PinholeCamera(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), wh)


def read_intrinsics(
    path: str | Path, resolution_wh: tuple[int, int] | None = None
) -> PinholeCamera:
    """A pinhole camera from an intrinsics file.

    Parameters
    ----------
    path : str or Path
        An Open3D ``PinholeCameraIntrinsic`` JSON (``width``, ``height``, column-major
        ``intrinsic_matrix``), a thermokit calibration YAML (``thermokit.camera.load``), or a
        text file with a 3×3 matrix (``camera-intrinsics.txt`` of 3DMatch / 7-Scenes style).
    resolution_wh : (width, height) or None
        Needed for a 3×3 text file (it carries no size); ignored otherwise.

    Raises
    ------
    ThermokitIOError
        Missing or malformed file, or a 3×3 text file without ``resolution_wh``.
    """
    path = Path(path)
    if not path.is_file():
        raise ThermokitIOError(f"intrinsics file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        cam = load(path)
        if not isinstance(cam, PinholeCamera):
            raise ThermokitIOError(f"{path} holds a {type(cam).__name__}, not one pinhole camera")
        return cam
    text = path.read_text(encoding="utf-8", errors="replace")
    if suffix == ".json":
        try:
            doc = json.loads(text)
            k = np.asarray(doc["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T
            wh = (int(doc["width"]), int(doc["height"]))
        except (ValueError, KeyError, TypeError) as exc:
            raise ThermokitIOError(
                f"{path} is not an Open3D PinholeCameraIntrinsic JSON (width, height, "
                f"intrinsic_matrix): {exc}"
            ) from exc
        return _pinhole(k[0, 0], k[1, 1], k[0, 2], k[1, 2], wh)
    try:
        k = np.array([[float(v) for v in ln.split()] for ln in text.splitlines() if ln.strip()])
    except ValueError as exc:
        raise ThermokitIOError(f"{path}: not a 3×3 matrix of numbers") from exc
    if k.shape != (3, 3):
        raise ThermokitIOError(f"{path}: expected a 3×3 intrinsic matrix, got shape {k.shape}")
    if resolution_wh is None:
        raise ThermokitIOError(f"{path} has no image size; the reader passes it from the images")
    return _pinhole(k[0, 0], k[1, 1], k[0, 2], k[1, 2], resolution_wh)


def tum_intrinsics(folder: Path, resolution_wh: tuple[int, int]) -> PinholeCamera | None:
    """TUM's published intrinsics when the folder name says which sensor, else None."""
    name = str(folder.resolve()).lower()
    for key, (fx, fy, cx, cy) in TUM_INTRINSICS.items():
        if key in name:
            return _pinhole(fx, fy, cx, cy, resolution_wh)
    return None
