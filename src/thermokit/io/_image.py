"""Single images on disk: 8/16-bit grey and 8-bit RGB PNG / TIFF via OpenCV."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError

_SIXTEEN_BIT_SUFFIXES = (".png", ".tif", ".tiff")


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as it is stored (no scaling, no conversion of bit depth).

    Parameters
    ----------
    path : str or Path
        An 8- or 16-bit single-channel image (PNG, TIFF, or any format OpenCV decodes to
        those), or an 8-bit 3-channel colour image.

    Returns
    -------
    (H, W) uint8 or uint16, or (H, W, 3) uint8 RGB
        Raw values as stored (e.g. uint16 raw counts); colour images are RGB.

    Raises
    ------
    ThermokitIOError
        The file is missing, not decodable (corrupt / truncated / not an image), or of an
        unsupported layout (float or 32-bit values, alpha channel, 16-bit colour).
    """
    path = Path(path)
    image = _decode(path)
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8:
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    layout = f"{image.shape[2]} channels" if image.ndim == 3 else f"shape {image.shape}"
    raise ThermokitIOError(
        f"{path} has {layout} of {image.dtype}, not supported: expected single-channel 8/16-bit "
        "or 3-channel 8-bit; drop the alpha channel / convert to grey first"
    )


def _truncated_jpeg(path: Path) -> bool:
    """A JPEG file without its end-of-image marker (libjpeg decodes those with grey fill)."""
    with path.open("rb") as f:
        if f.read(2) != b"\xff\xd8":
            return False
        f.seek(max(0, path.stat().st_size - 64))
        tail = f.read().rstrip(b"\x00\r\n ")
    return not tail.endswith(b"\xff\xd9")


def _decode(path: Path) -> np.ndarray:
    """The file's 8/16-bit integer pixels as OpenCV decodes them (BGR / BGRA order).

    One channel is returned as (H, W). Raises :class:`ThermokitIOError` for a missing,
    undecodable (corrupt / truncated) file or non-integer values.
    """
    if not path.is_file():
        what = "is a directory, not an image file" if path.is_dir() else "does not exist"
        raise ThermokitIOError(f"{path} {what}: check the path (and the shell's glob)")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or _truncated_jpeg(path):
        raise ThermokitIOError(
            f"{path} could not be decoded: it is corrupt, truncated or not an image; "
            "re-export or re-copy it"
        )
    if image.dtype not in (np.uint8, np.uint16):
        raise ThermokitIOError(
            f"{path} stores {image.dtype} values, not supported: save 8- or 16-bit integer "
            "images (e.g. raw counts as uint16 PNG)"
        )
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    return image


def write_image(path: str | Path, image: np.ndarray) -> Path:
    """Write an image, creating missing parent folders.

    Parameters
    ----------
    path : str or Path
        Target file; the suffix picks the format (uint16 needs .png, .tif or .tiff).
    image : (H, W) uint8 or uint16, or (H, W, 3) uint8 RGB

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    InvalidInputError
        ``image`` has an unsupported dtype or shape.
    ThermokitIOError
        The format cannot store it, or OpenCV failed to write the file.
    """
    path = Path(path)
    arr = np.asarray(image)
    grey = arr.ndim == 2 and arr.dtype in (np.uint8, np.uint16)
    rgb = arr.ndim == 3 and arr.shape[2] == 3 and arr.dtype == np.uint8
    if not (grey or rgb) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidInputError(
            "image must be (H, W) uint8/uint16 or (H, W, 3) uint8 RGB, non-empty; "
            f"got shape {arr.shape} dtype {arr.dtype}"
        )
    if arr.dtype == np.uint16 and path.suffix.lower() not in _SIXTEEN_BIT_SUFFIXES:
        raise ThermokitIOError(
            f"{path}: {path.suffix or 'no suffix'} cannot store 16-bit values; "
            f"use one of {', '.join(_SIXTEEN_BIT_SUFFIXES)}"
        )
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ThermokitIOError(f"cannot create folder {path.parent}: {exc}") from exc
    data = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR) if rgb else np.ascontiguousarray(arr)
    try:
        ok = cv2.imwrite(str(path), data)
    except cv2.error as exc:
        raise ThermokitIOError(
            f"OpenCV cannot write {path}: {getattr(exc, 'err', exc)}; use a .png or .tif suffix"
        ) from exc
    if not ok:
        raise ThermokitIOError(
            f"OpenCV failed to write {path}: check the suffix (.png, .tif) and that the folder "
            "is writable"
        )
    return path
