"""False-colour palettes for thermal images, and a labelled colour bar.

Built-in palettes (index 0 = coldest, 255 = hottest; linear RGB interpolation between
anchor colours):

=============  ======================================================================
``ironbow``    FLIR-like: black, deep blue (32, 0, 140), purple (120, 0, 160), magenta
               (190, 30, 130), red (230, 70, 40), orange (250, 140, 0), yellow
               (255, 215, 40), white; anchors at 0, .15, .30, .45, .60, .75, .90, 1.
               Luminance rises strictly from cold to hot.
``white-hot``  black -> white.
``black-hot``  white -> black.
``rainbow``    blue, cyan, green, yellow, red at 0, .25, .5, .75, 1.
=============  ======================================================================

Any other name is looked up among matplotlib's colormaps (matplotlib is imported only then).
Images at the API boundary are RGB.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from thermokit._check import check_image
from thermokit._errors import InvalidInputError
from thermokit.thermal._agc import _agc_checked, _check_clahe, _check_method, _check_percentiles
from thermokit.thermal._agc import check_range as _check_range

_ANCHORS: dict[str, tuple[tuple[float, tuple[int, int, int]], ...]] = {
    "ironbow": (
        (0.00, (0, 0, 0)),
        (0.15, (32, 0, 140)),
        (0.30, (120, 0, 160)),
        (0.45, (190, 30, 130)),
        (0.60, (230, 70, 40)),
        (0.75, (250, 140, 0)),
        (0.90, (255, 215, 40)),
        (1.00, (255, 255, 255)),
    ),
    "white-hot": ((0.0, (0, 0, 0)), (1.0, (255, 255, 255))),
    "black-hot": ((0.0, (255, 255, 255)), (1.0, (0, 0, 0))),
    "rainbow": (
        (0.00, (0, 0, 255)),
        (0.25, (0, 255, 255)),
        (0.50, (0, 255, 0)),
        (0.75, (255, 255, 0)),
        (1.00, (255, 0, 0)),
    ),
}
PALETTES = tuple(_ANCHORS)

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_TEXT_RGB = (255, 255, 255)


def _lut_from_anchors(anchors: tuple[tuple[float, tuple[int, int, int]], ...]) -> np.ndarray:
    positions = np.array([p for p, _ in anchors])
    colours = np.array([c for _, c in anchors], dtype=np.float64)
    x = np.linspace(0.0, 1.0, 256)
    channels = [np.interp(x, positions, colours[:, c]) for c in range(3)]
    return np.rint(np.stack(channels, axis=1)).astype(np.uint8)


def _matplotlib_lut(name: str) -> np.ndarray | None:
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        return None
    if name not in matplotlib.colormaps:
        return None
    rgba = matplotlib.colormaps[name](np.linspace(0.0, 1.0, 256))
    return np.rint(rgba[:, :3] * 255.0).astype(np.uint8)


def palette_lut(name: str) -> np.ndarray:
    """The 256-entry colour table of a palette.

    Parameters
    ----------
    name : str
        One of :data:`PALETTES` (``ironbow``, ``white-hot``, ``black-hot``, ``rainbow``) or
        any matplotlib colormap name (``inferno``, ``viridis_r``, ...).

    Returns
    -------
    (256, 3) uint8 RGB
        Row i is the colour of grey level i (0 = cold).
    """
    if not isinstance(name, str):
        raise InvalidInputError(f"palette name must be a string, got {name!r}")
    return _named_lut(name).copy()


@functools.lru_cache(maxsize=64)
def _named_lut(name: str) -> np.ndarray:
    """The (256, 3) table of a palette name, built once.

    Read-only; unknown names raise and are not cached.
    """
    lut = _lut_from_anchors(_ANCHORS[name]) if name in _ANCHORS else _matplotlib_lut(name)
    if lut is None:
        raise InvalidInputError(
            f"unknown palette {name!r}: use one of {', '.join(PALETTES)} "
            "or a matplotlib colormap name (e.g. inferno, magma, viridis, gray)"
        )
    lut.flags.writeable = False
    return lut


def _lut(palette: str | np.ndarray) -> np.ndarray:
    """The (256, 3) uint8 table of a palette name or table (read-only when named)."""
    if isinstance(palette, str):
        return _named_lut(palette)
    lut = np.asarray(palette)
    if lut.shape != (256, 3) or lut.dtype != np.uint8:
        raise InvalidInputError(
            "palette must be a name or a (256, 3) uint8 RGB table, "
            f"got shape {lut.shape} dtype {lut.dtype}"
        )
    return lut


def _apply_lut(image_u8: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """``lut[image_u8]`` (H, W, 3), ~10× faster than numpy's fancy indexing.

    ``cv2.applyColorMap`` with a user table is a plain 256-entry lookup into that table (its
    channel order is kept: RGB in, RGB out); it wants one contiguous channel.
    """
    if image_u8.ndim == 3:
        image_u8 = image_u8[:, :, 0]
    table = np.ascontiguousarray(lut).reshape(256, 1, 3)
    return cv2.applyColorMap(np.ascontiguousarray(image_u8), table)


def apply_palette(image_u8: np.ndarray, palette: str | np.ndarray = "ironbow") -> np.ndarray:
    """Colour an 8-bit image.

    Parameters
    ----------
    image_u8 : (H, W) uint8, grey levels (e.g. from :func:`agc`)
    palette : str or (256, 3) uint8 RGB
        A palette name (see :func:`palette_lut`) or a colour table.

    Returns
    -------
    (H, W, 3) uint8 RGB
    """
    image_u8 = check_image(image_u8, "image_u8")
    if image_u8.dtype != np.uint8:
        raise InvalidInputError(
            f"image_u8 must be uint8, got {image_u8.dtype}: map it to 8 bit with agc() or use "
            "colorize()"
        )
    return _apply_lut(image_u8, _lut(palette))


def colorize(
    image: np.ndarray,
    palette: str | np.ndarray = "ironbow",
    range_: tuple[float, float] | None = None,
    method: str = "percentile",
    *,
    low_pct: float = 1.0,
    high_pct: float = 99.0,
) -> np.ndarray:
    """AGC (:func:`agc`) then palette (:func:`apply_palette`).

    Parameters
    ----------
    image : (H, W) uint8, uint16 or float32/64, image units (grey levels, counts or °C)
    palette : str or (256, 3) uint8 RGB
    range_ : (lo, hi) or None
        Fixed range in the image's units; None = per-frame range of ``method``.
    method : {"minmax", "percentile", "histeq", "clahe"}
    low_pct, high_pct : float
        Percentiles for ``percentile`` / ``clahe``.

    Returns
    -------
    (H, W, 3) uint8 RGB
        Non-finite pixels get the palette's coldest colour.
    """
    image = check_image(image)
    _check_method(method)
    low_pct, high_pct = _check_percentiles(low_pct, high_pct)
    fixed = None if range_ is None else _check_range(range_)
    lut = _lut(palette)
    clip_limit, tile_grid = _check_clahe(2.0, 8)
    u8, _ = _agc_checked(image, method, low_pct, high_pct, fixed, clip_limit, tile_grid)
    return _apply_lut(u8, lut)


def _label_decimals(ticks: np.ndarray, step: float) -> int:
    """Fewest decimals (≤ 3) showing every tick to within 1 % of the tick step."""
    for decimals in range(4):
        if np.all(np.abs(np.round(ticks, decimals) - ticks) <= 0.01 * step):
            return decimals
    return 3


def _text_size(text: str, scale: float, thickness: int) -> tuple[int, int]:
    """(width, height) in pixels of ``text`` drawn by :func:`_put_text` ("°" included)."""
    width = 0
    height = 0
    for i, part in enumerate(text.split("°")):
        if i > 0:
            width += _degree_width(scale)
        if part:
            (w, h), _ = cv2.getTextSize(part, _FONT, scale, thickness)
            width += w
            height = max(height, h)
    return width, height


def _degree_radius(scale: float) -> int:
    return max(2, round(4 * scale))


def _degree_width(scale: float) -> int:
    return 2 * _degree_radius(scale) + 3


def _put_text(
    img_rgb: np.ndarray, text: str, x: int, y_baseline: int, scale: float, thickness: int
) -> None:
    """cv2.putText with a drawn degree sign (Hershey fonts have none)."""
    _, cap_h = _text_size("0", scale, thickness)
    for i, part in enumerate(text.split("°")):
        if i > 0:
            r = _degree_radius(scale)
            cv2.circle(img_rgb, (x + r + 1, y_baseline - cap_h + r), r, _TEXT_RGB, 1, cv2.LINE_AA)
            x += _degree_width(scale)
        if part:
            cv2.putText(
                img_rgb, part, (x, y_baseline), _FONT, scale, _TEXT_RGB, thickness, cv2.LINE_AA
            )
            x += cv2.getTextSize(part, _FONT, scale, thickness)[0][0]


def colorbar(
    palette: str | np.ndarray,
    range_: tuple[float, float],
    height_px: int,
    width_px: int | None = None,
    n_ticks: int = 5,
    unit: str = "°C",
) -> np.ndarray:
    """A vertical colour bar (hot at the top) with tick labels, white on black.

    Parameters
    ----------
    palette : str or (256, 3) uint8 RGB
    range_ : (lo, hi)
        The values at the bottom and top of the bar, lo < hi, in ``unit`` (°C for
        temperature images, counts for raw images) — the range the image was mapped with.
    height_px : int
        Height of the bar image (≥ 32); use the image's height to place it beside it.
    width_px : int or None
        Width; None = just wide enough for the labels.
    n_ticks : int
        Number of labelled ticks (≥ 2), evenly spaced from lo to hi; fewer (down to 2) are
        drawn when the bar is too short for that many legible labels.
    unit : str
        Appended to each label ("°C" is drawn with a real degree sign; "" for none).

    Returns
    -------
    (height_px, W, 3) uint8 RGB
    """
    lo, hi = _check_range(range_)
    lut = _lut(palette)
    if isinstance(height_px, bool) or not isinstance(height_px, int | np.integer) or height_px < 32:
        raise InvalidInputError(f"height_px must be an int >= 32, got {height_px!r}")
    if isinstance(n_ticks, bool) or not isinstance(n_ticks, int | np.integer) or n_ticks < 2:
        raise InvalidInputError(f"n_ticks must be an int >= 2, got {n_ticks!r}")
    height_px, n_ticks = int(height_px), int(n_ticks)

    scale = min(max(height_px / 700.0, 0.35), 1.0)
    thickness = 1 if scale < 0.8 else 2
    text_h = _text_size("0", scale, thickness)[1]
    margin_y = text_h // 2 + 3
    top, bottom = margin_y, height_px - 1 - margin_y
    # As many ticks as asked for, or as fit with a 3-pixel gap between labels.
    n_ticks = max(2, min(n_ticks, (bottom - top) // (text_h + 3) + 1))

    ticks = np.linspace(lo, hi, n_ticks)
    step = (hi - lo) / (n_ticks - 1)
    decimals = _label_decimals(ticks, step)
    suffix = f" {unit}" if unit else ""
    # "+ 0.0" turns a rounded -0.0 into 0.0 so that no label reads "-0".
    labels = [f"{round(float(t), decimals) + 0.0:.{decimals}f}{suffix}" for t in ticks]
    sizes = [_text_size(label, scale, thickness) for label in labels]
    strip_x0, strip_w, tick_len = 4, max(10, round(height_px / 20)), 4
    label_x = strip_x0 + strip_w + tick_len + 3
    needed_w = label_x + max(w for w, _ in sizes) + 4
    width = needed_w if width_px is None else int(width_px)
    if width < needed_w:
        raise InvalidInputError(
            f"width_px={width_px} is too narrow for the labels: use width_px >= {needed_w} or None"
        )

    bar = np.zeros((height_px, width, 3), dtype=np.uint8)
    rows = np.arange(top, bottom + 1)
    levels = np.rint((bottom - rows) * 255.0 / (bottom - top)).astype(np.intp)
    bar[top : bottom + 1, strip_x0 : strip_x0 + strip_w] = lut[levels][:, None, :]
    for t, label in zip(ticks, labels, strict=True):
        row = round(bottom - (t - lo) / (hi - lo) * (bottom - top))
        x_tick = strip_x0 + strip_w
        cv2.line(bar, (x_tick, row), (x_tick + tick_len - 1, row), _TEXT_RGB, 1)
        _put_text(bar, label, label_x, row + text_h // 2, scale, thickness)
    return bar


def with_colorbar(rgb: np.ndarray, bar: np.ndarray) -> np.ndarray:
    """Put a colour bar to the right of an image.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 RGB
    bar : (H, Wb, 3) uint8 RGB, e.g. ``colorbar(..., height_px=H)``

    Returns
    -------
    (H, W + Wb, 3) uint8 RGB
    """
    rgb = check_image(rgb, "rgb", channels=(3,))
    bar = check_image(bar, "bar", channels=(3,))
    if rgb.dtype != np.uint8 or bar.dtype != np.uint8:
        raise InvalidInputError(f"rgb and bar must be uint8, got {rgb.dtype} and {bar.dtype}")
    if rgb.shape[0] != bar.shape[0]:
        raise InvalidInputError(
            f"bar height {bar.shape[0]} differs from image height {rgb.shape[0]}: "
            f"build it with colorbar(..., height_px={rgb.shape[0]})"
        )
    return np.concatenate([rgb, bar], axis=1)
