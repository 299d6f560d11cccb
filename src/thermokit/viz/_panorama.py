"""Detections drawn on a 360° panorama: wrapped boxes, labels, invalid sectors (RGB out)."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import numpy as np

from thermokit._check import check_image
from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.viz._style import text_size, track_rgb

_INVALID_KEEP = 0.3  # brightness kept in invalid sectors
_HATCH_RGB = (120, 120, 128)


def default_labels(detections: Detections) -> list[str]:
    """``#id`` (when tracked) and ``d.d m`` (when ``data["distance_m"]`` is present)."""
    dist = detections.data.get("distance_m")
    labels = []
    for i, tid in enumerate(detections.tracker_id):
        parts = [f"#{int(tid)}"] if tid >= 0 else []
        if dist is not None and np.isfinite(dist[i]):
            parts.append(f"{float(dist[i]):.1f} m")
        labels.append(" ".join(parts))
    return labels


def render_panorama(
    panorama_image_rgb: np.ndarray,
    detections: Detections | None = None,
    labels: Sequence[str] | None = None,
    invalid_mask: np.ndarray | None = None,
    *,
    thickness: int = 2,
) -> np.ndarray:
    """Overlay detections on a colourised 360° panorama.

    Parameters
    ----------
    panorama_image_rgb : (H, W, 3) uint8 RGB
        E.g. ``thermokit.thermal.colorize(panorama.image)`` (ironbow). Not modified.
    detections : Detections, optional
        Boxes in panorama pixels (``xyxy``; a box with ``x2`` past the right edge wraps and
        is drawn in two parts, open at the seam). Colour by ``tracker_id``.
    labels : sequence of str, optional
        One per detection (empty = no label); default :func:`default_labels`.
    invalid_mask : (H, W) bool, optional
        True where the panorama has no data: darkened and hatched.
    thickness : int
        Box line width, pixels.

    Returns
    -------
    (H, W, 3) uint8 RGB
        A new image.
    """
    img = check_image(panorama_image_rgb, "panorama_image_rgb", channels=(3,))
    if img.dtype != np.uint8:
        raise InvalidInputError(
            f"panorama_image_rgb must be uint8 RGB, got {img.dtype}: colourise it first "
            "(thermokit.thermal.colorize)"
        )
    h, w = img.shape[:2]
    out = np.ascontiguousarray(img).copy()
    if invalid_mask is not None:
        mask = np.asarray(invalid_mask)
        if mask.shape != (h, w) or mask.dtype != bool:
            raise InvalidInputError(
                f"invalid_mask must be (H, W) = ({h}, {w}) bool, got {mask.shape} {mask.dtype}"
            )
        _shade_invalid(out, mask)
    if detections is None or len(detections) == 0:
        return out
    if labels is None:
        labels = default_labels(detections)
    elif len(labels) != len(detections):
        raise InvalidInputError(
            f"labels must have one entry per detection ({len(detections)}), got {len(labels)}"
        )
    font = max(0.35, min(0.6, h / 480))
    for xyxy, tid, label in zip(detections.xyxy, detections.tracker_id, labels, strict=True):
        rgb = track_rgb(int(tid))
        parts = _box_parts(xyxy, w)
        for x0, x1, y0, y1, open_left, open_right in parts:
            _draw_part(out, x0, y0, x1, y1, rgb, thickness, open_left, open_right)
        if label:
            _draw_label(out, label, parts[0][0], parts[0][2], parts[0][3], rgb, font)
    return out


def _box_parts(xyxy: np.ndarray, width: int) -> list[tuple[int, int, int, int, bool, bool]]:
    """Inclusive pixel columns/rows of a box, split in two at the seam when it wraps."""
    col0 = round(float(xyxy[0]) + 0.5)
    col1 = round(float(xyxy[2]) - 0.5)
    row0 = round(float(xyxy[1]) + 0.5)
    row1 = round(float(xyxy[3]) - 0.5)
    col1 = max(col1, col0)
    span = min(col1 - col0, width - 1)
    col0 %= width
    col1 = col0 + span
    if col1 < width:
        return [(col0, col1, row0, row1, False, False)]
    return [
        (col0, width - 1, row0, row1, False, True),
        (0, col1 - width, row0, row1, True, False),
    ]


def _draw_part(
    img: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
    rgb: tuple[int, int, int],
    thickness: int,
    open_left: bool,
    open_right: bool,
) -> None:
    dark = (0, 0, 0)
    for colour, t in ((dark, thickness + 2), (rgb, thickness)):
        cv2.line(img, (x0, y0), (x1, y0), colour, t, cv2.LINE_8)
        cv2.line(img, (x0, y1), (x1, y1), colour, t, cv2.LINE_8)
        if not open_left:
            cv2.line(img, (x0, y0), (x0, y1), colour, t, cv2.LINE_8)
        if not open_right:
            cv2.line(img, (x1, y0), (x1, y1), colour, t, cv2.LINE_8)


def _draw_label(
    img: np.ndarray,
    label: str,
    x: int,
    row_top: int,
    row_bottom: int,
    rgb: tuple[int, int, int],
    font: float,
) -> None:
    h_img, w_img = img.shape[:2]
    tw, th, base = text_size(label, font)
    pad = 2
    box_h = th + base + 2 * pad
    top = row_top - 1 - box_h if row_top - 1 - box_h >= 0 else min(row_bottom + 2, h_img - box_h)
    x = min(max(x - 1, 0), max(w_img - tw - 2 * pad, 0))
    cv2.rectangle(img, (x, top), (x + tw + 2 * pad, top + box_h), rgb, -1)
    cv2.putText(img, label, (x + pad, top + pad + th), cv2.FONT_HERSHEY_SIMPLEX, font,
                (0, 0, 0), 1, cv2.LINE_AA)  # fmt: skip


def _shade_invalid(img: np.ndarray, mask: np.ndarray) -> None:
    """Darken and hatch ``img`` where ``mask`` (OpenCV masked copies: no boolean indexing)."""
    mask_u8 = mask.view(np.uint8)
    if not cv2.countNonZero(mask_u8):
        return
    cv2.copyTo(cv2.convertScaleAbs(img, alpha=_INVALID_KEEP), mask_u8, img)
    hatch, colour = _hatch(mask.shape)
    cv2.copyTo(colour, cv2.bitwise_and(hatch, mask_u8), img)


@functools.lru_cache(maxsize=8)
def _hatch(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) uint8 hatch-line mask and an (H, W, 3) image of the hatch colour (read-only)."""
    rows = np.arange(shape[0])[:, None]
    cols = np.arange(shape[1])[None, :]
    hatch = (((rows - cols) % 10) < 2).astype(np.uint8)
    colour = np.empty((*shape, 3), np.uint8)
    colour[:] = _HATCH_RGB
    hatch.flags.writeable = False
    colour.flags.writeable = False
    return hatch, colour
