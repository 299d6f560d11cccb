"""FLIR radiometric JPEG (R-JPEG) files: raw counts and camera metadata to °C through ``flyr``.

A FLIR R-JPEG is an ordinary JPEG (the palette picture) whose APP1 segments tagged
``FLIR`` + NUL carry an FFF container: the raw sensor counts (a PNG or 16-bit array), the camera
info record with the Planck constants ``R1, R2, B, F, O`` and the measurement parameters
(emissivity, object distance, reflected / atmospheric / window temperatures, humidity and the
atmospheric transmission constants). The parsing and the radiometric formula are ``flyr``'s
(an optional extra: ``pip install 'thermokit[flir]'``); this module finds out whether a file
is one, turns flyr's failures into :class:`~thermokit.ThermokitIOError` and collects the
metadata in one dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import ThermokitError, ThermokitIOError

_FLIR_MAGIC = b"FLIR\x00"


@dataclass(frozen=True)
class FlirMetadata:
    """What a FLIR R-JPEG says about its measurement (units converted to thermokit's).

    Attributes
    ----------
    make, model : str or None
        Camera maker and model from the JPEG's EXIF.
    resolution_wh : (int, int)
        Size of the thermal (raw) image, which is often smaller than the JPEG picture.
    emissivity : float
    object_distance_m : float
    reflected_temperature_c, atmospheric_temperature_c : float
    ir_window_temperature_c : float
    ir_window_transmission : float
    relative_humidity : float
        As stored (a fraction 0–1 in current cameras).
    planck_r1, planck_r2, planck_b, planck_f, planck_o : float
        Planck constants: ``raw = R1 / (R2 · (exp(B / T) − F)) − O`` with T in kelvin.
    """

    make: str | None
    model: str | None
    resolution_wh: tuple[int, int]
    emissivity: float
    object_distance_m: float
    reflected_temperature_c: float
    atmospheric_temperature_c: float
    ir_window_temperature_c: float
    ir_window_transmission: float
    relative_humidity: float
    planck_r1: float
    planck_r2: float
    planck_b: float
    planck_f: float
    planck_o: float

    def summary(self) -> str:
        """A short line: camera and the parameters that shape the conversion to °C."""
        camera = " ".join(p for p in (self.make, self.model) if p) or "unknown camera"
        return (
            f"{camera}, {self.resolution_wh[0]}x{self.resolution_wh[1]}, emissivity "
            f"{self.emissivity:.2f}, distance {self.object_distance_m:.1f} m, reflected "
            f"{self.reflected_temperature_c:.1f} °C"
        )


def has_flir_segment(path: str | Path) -> bool:
    """True when ``path`` is a JPEG with a FLIR APP1 segment (before its image data).

    Walks the JPEG marker segments up to start-of-scan; it does not decode the image.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    bool
        False for other files (PNG, TIFF, plain JPEG) and unreadable ones.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            if f.read(2) != b"\xff\xd8":
                return False
            while True:
                marker = f.read(2)
                if len(marker) < 2 or marker[0] != 0xFF:
                    return False
                if marker[1] in (0xD9, 0xDA):  # end of image / start of scan
                    return False
                if 0xD0 <= marker[1] <= 0xD7 or marker[1] == 0x01:  # no length
                    continue
                size = f.read(2)
                if len(size) < 2:
                    return False
                length = int.from_bytes(size, "big")
                if marker[1] == 0xE1:
                    head = f.read(min(5, length - 2))
                    if head == _FLIR_MAGIC:
                        return True
                    f.seek(length - 2 - len(head), 1)
                else:
                    f.seek(length - 2, 1)
    except OSError:
        return False


def read_flir_rjpeg(path: str | Path) -> tuple[np.ndarray, FlirMetadata]:
    """Read a FLIR radiometric JPEG as °C, with its camera and measurement metadata.

    Parameters
    ----------
    path : str or Path
        A FLIR R-JPEG (a JPEG with FLIR APP1 segments holding raw thermal data).

    Returns
    -------
    temperature_c : (H, W) float32, °C
        The thermal image at its own resolution (see ``metadata.resolution_wh``), converted
        by flyr with the file's Planck constants, emissivity, distances, temperatures and
        humidity.
    metadata : FlirMetadata

    Raises
    ------
    ThermokitError
        ``flyr`` is not installed (``pip install 'thermokit[flir]'``).
    ThermokitIOError
        The file is missing, not a FLIR JPEG, or its FLIR segments hold no (readable)
        thermal data — e.g. a JPEG re-saved by an editor or a non-radiometric export.

    Examples
    --------
    >>> from thermokit.io import read_flir_rjpeg
    >>> temperature_c, meta = read_flir_rjpeg("IR_0001.jpg")  # doctest: +SKIP
    >>> meta.emissivity, temperature_c.dtype  # doctest: +SKIP
    (0.95, dtype('float32'))
    """
    path = Path(path)
    if not path.is_file():
        raise ThermokitIOError(f"{path} does not exist: check the path (and the shell's glob)")
    if not has_flir_segment(path):
        raise ThermokitIOError(
            f"{path} is not a FLIR radiometric JPEG (no FLIR APP1 segment): export "
            "radiometric JPEGs from the camera / FLIR Tools, or read it as an ordinary image"
        )
    try:
        import flyr
    except ImportError as exc:
        raise ThermokitError(
            f"{path} is a FLIR radiometric JPEG: reading it needs flyr, an optional extra: "
            "pip install 'thermokit[flir]'"
        ) from exc
    try:
        thermogram = flyr.unpack(str(path))
        celsius = np.asarray(thermogram.celsius, dtype=np.float64)
        info: dict[str, Any] = dict(thermogram.metadata)
    except Exception as exc:  # flyr raises ValueError, KeyError, struct / PIL errors
        what = "no raw-data record" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        raise ThermokitIOError(
            f"{path} is an R-JPEG without readable thermal data ({what}): "
            "the FLIR segments are incomplete, e.g. the file was re-saved by an editor; use "
            "the camera's original file"
        ) from exc
    if celsius.ndim != 2 or celsius.size == 0 or not np.isfinite(celsius).any():
        raise ThermokitIOError(
            f"{path} is an R-JPEG without thermal data (raw image of shape {celsius.shape}, "
            "no finite temperature): use the camera's original file"
        )
    camera = thermogram.camera_metadata
    metadata = FlirMetadata(
        make=None if camera is None else camera.make,
        model=None if camera is None else camera.model,
        resolution_wh=(int(celsius.shape[1]), int(celsius.shape[0])),
        emissivity=float(info["emissivity"]),
        object_distance_m=float(info["object_distance"]),
        reflected_temperature_c=float(info["reflected_apparent_temperature"]) - 273.15,
        atmospheric_temperature_c=float(info["atmospheric_temperature"]) - 273.15,
        ir_window_temperature_c=float(info["ir_window_temperature"]) - 273.15,
        ir_window_transmission=float(info["ir_window_transmission"]),
        relative_humidity=float(info["relative_humidity"]),
        planck_r1=float(info["planck_r1"]),
        planck_r2=float(info["planck_r2"]),
        planck_b=float(info["planck_b"]),
        planck_f=float(info["planck_f"]),
        planck_o=float(info["planck_o"]),
    )
    return celsius.astype(np.float32), metadata
