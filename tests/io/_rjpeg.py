r"""Build FLIR radiometric JPEGs for tests, following the published layout (exiftool's FLIR tags).

A FLIR R-JPEG is a JPEG whose APP1 segments ``FF E1 <len> "FLIR\0" 01 <chunk> <last chunk>``
together hold an FFF container: a 64-byte header (``"FFF\0"``, creator, version, offset and
count of the record directory), a directory of 32-byte entries (type, subtype, version,
index, offset, length, ...; big-endian) and the records. Type 1 is the raw data (subtype 3:
a PNG of 16-bit counts stored little-endian, preceded by a 32-byte header with the width and
height), type 32 the camera info (little-endian floats at the offsets exiftool documents).

The raw counts are computed here from chosen object temperatures with the FLIR measurement
model written out physically (Planck curve, reflection, two atmosphere paths and a window),
so a reader's °C can be checked against temperatures this module chose, not against the
reader's own formula.
"""

from __future__ import annotations

import io
import math
import struct
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image


@dataclass(frozen=True)
class FlirParams:
    """Camera info written into the file (FLIR stores temperatures in kelvin)."""

    emissivity: float = 0.95
    object_distance_m: float = 2.0
    reflected_c: float = 20.0
    atmospheric_c: float = 22.0
    ir_window_c: float = 20.0
    ir_window_transmission: float = 1.0
    relative_humidity: float = 0.5
    # constants of a FLIR E-series camera (the sample values exiftool's docs quote)
    r1: float = 21106.77
    r2: float = 0.012545258
    b: float = 1501.0
    f: float = 1.0
    o: int = -7340
    alpha1: float = 0.006569
    alpha2: float = 0.01262
    beta1: float = -0.002276
    beta2: float = -0.00667
    x: float = 1.9


def _planck_counts(t_k: np.ndarray | float, p: FlirParams) -> np.ndarray:
    """Raw counts of a black body at ``t_k`` kelvin: ``R1 / (R2 (exp(B / T) − F)) − O``."""
    return p.r1 / (p.r2 * (np.exp(p.b / np.asarray(t_k, np.float64)) - p.f)) - p.o


def _half_path_transmission(p: FlirParams) -> float:
    """Atmospheric transmission over half the object distance (FLIR's two-band model)."""
    h2o = p.relative_humidity * math.exp(
        1.5587
        + 0.06939 * p.atmospheric_c
        - 0.00027816 * p.atmospheric_c**2
        + 0.00000068455 * p.atmospheric_c**3
    )
    d = math.sqrt(p.object_distance_m / 2)
    band1 = math.exp(-d * (p.alpha1 + p.beta1 * math.sqrt(h2o)))
    band2 = math.exp(-d * (p.alpha2 + p.beta2 * math.sqrt(h2o)))
    return p.x * band1 + (1 - p.x) * band2


def raw_from_celsius(temperature_c: np.ndarray, p: FlirParams) -> np.ndarray:
    """Counts the camera measures for objects at ``temperature_c`` (float64, unrounded).

    Light path: the object emits ε·S(T) and reflects (1 − ε)·S(T_refl); the first half of
    the atmosphere passes τ and adds (1 − τ)·S(T_atm); the window passes τ_w and adds
    (1 − τ_w)·S(T_win); the second half of the atmosphere passes τ and adds (1 − τ)·S(T_atm).
    """
    tau = _half_path_transmission(p)
    s_obj = _planck_counts(np.asarray(temperature_c, np.float64) + 273.15, p)
    s_refl = _planck_counts(p.reflected_c + 273.15, p)
    s_atm = _planck_counts(p.atmospheric_c + 273.15, p)
    s_win = _planck_counts(p.ir_window_c + 273.15, p)
    at_object = p.emissivity * s_obj + (1 - p.emissivity) * s_refl
    after_air1 = tau * at_object + (1 - tau) * s_atm
    after_window = p.ir_window_transmission * after_air1 + (1 - p.ir_window_transmission) * s_win
    return tau * after_window + (1 - tau) * s_atm


def _raw_record(raw: np.ndarray) -> bytes:
    """Type-1 record: 32-byte header (width, height little-endian) + PNG of byte-swapped u16."""
    h, w = raw.shape
    header = struct.pack("<HHH", 2, w, h).ljust(32, b"\x00")
    ok, png = cv2.imencode(".png", raw.astype("<u2").byteswap())
    assert ok
    return header + png.tobytes()


def _camera_info_record(p: FlirParams, raw: np.ndarray) -> bytes:
    rec = bytearray(1024)

    def put(offset: int, fmt: str, *values: float) -> None:
        struct.pack_into("<" + fmt, rec, offset, *values)

    k = 273.15
    put(32, "6f", p.emissivity, p.object_distance_m, p.reflected_c + k, p.atmospheric_c + k,
        p.ir_window_c + k, p.ir_window_transmission)  # fmt: skip
    put(60, "f", p.relative_humidity)
    put(88, "3f", p.r1, p.b, p.f)
    put(112, "5f", p.alpha1, p.alpha2, p.beta1, p.beta2, p.x)
    put(132, "2f", 150.0 + k, -20.0 + k)  # camera range max, min
    put(776, "if", p.o, p.r2)
    put(784, "2H", int(raw.min()), int(raw.max()))
    put(824, "2i", int(np.median(raw)), int(raw.max()) - int(raw.min()))
    return bytes(rec)


def _fff(records: list[tuple[int, int, bytes]]) -> bytes:
    """FFF container: header, directory (+ two free entries), records."""
    entries = len(records) + 2  # free entries (type 0) pad the directory, as cameras do
    directory_offset = 0x40
    offset = directory_offset + 32 * entries
    directory = bytearray()
    body = bytearray()
    for index, (rtype, subtype, data) in enumerate(records, start=1):
        directory += struct.pack(">HHIIIIIII", rtype, subtype, 0x64, index, offset + len(body),
                                 len(data), 0, 0, 0)  # fmt: skip
        body += data
    directory += bytes(32 * (entries - len(records)))
    counts = struct.pack(">IIII", 100, directory_offset, entries, len(records) + 1)
    header = b"FFF\x00" + b"thermokit test\x00\x00" + counts
    header = header.ljust(directory_offset, b"\x00")
    return header + bytes(directory) + bytes(body)


def _app1_segments(payload: bytes, chunk_size: int = 65000) -> bytes:
    chunks = [payload[i : i + chunk_size] for i in range(0, len(payload), chunk_size)] or [b""]
    out = bytearray()
    for n, chunk in enumerate(chunks):
        body = b"FLIR\x00\x01" + bytes([n, len(chunks) - 1]) + chunk
        out += b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body
    return bytes(out)


def write_rjpeg(
    path: Path,
    temperature_c: np.ndarray | None,
    params: FlirParams | None = None,
    *,
    make: str = "FLIR Systems AB",
    model: str = "thermokit test E4",
) -> np.ndarray | None:
    """Write a FLIR R-JPEG whose raw data encodes ``temperature_c``; returns the raw counts.

    ``temperature_c=None`` writes a FLIR JPEG whose FLIR segment has no raw-data record
    (an R-JPEG without thermal data). The visible JPEG is a grey rendering at twice the
    thermal resolution, with EXIF Make / Model.
    """
    p = params or FlirParams()
    if temperature_c is None:
        shape = (60, 80)
        raw = None
        records = [(32, 1, _camera_info_record(p, np.zeros((2, 2), np.uint16)))]
    else:
        shape = temperature_c.shape
        raw = np.clip(np.rint(raw_from_celsius(temperature_c, p)), 0, 65535).astype(np.uint16)
        records = [(1, 3, _raw_record(raw)), (32, 1, _camera_info_record(p, raw))]
    picture = np.linspace(0, 255, 2 * shape[1], dtype=np.uint8)[None].repeat(2 * shape[0], 0)
    exif = Image.Exif()
    exif[271], exif[272] = make, model
    buf = io.BytesIO()
    Image.fromarray(picture).convert("RGB").save(buf, "JPEG", quality=90, exif=exif)
    jpeg = buf.getvalue()
    # the FLIR segments go right after the EXIF APP1 segment, as in camera files
    split = 2
    while jpeg[split + 1] != 0xE1:  # skip APP0 (JFIF) up to the EXIF APP1 segment
        split += 2 + int.from_bytes(jpeg[split + 2 : split + 4], "big")
    split += 2 + int.from_bytes(jpeg[split + 2 : split + 4], "big")
    path.write_bytes(jpeg[:split] + _app1_segments(_fff(records)) + jpeg[split:])
    return raw
