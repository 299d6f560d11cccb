"""Shared look of the views: overlay colours, fonts, outlined text (RGB throughout).

Thermal images use the ironbow palette (black → blue → purple → red → orange → yellow →
white), so overlays use *cool* bright colours that no ironbow pixel has: cyan, lime, azure,
spring green, mint. A track keeps its colour in every view (:func:`track_rgb`).
"""

from __future__ import annotations

import cv2
import numpy as np

FONT = cv2.FONT_HERSHEY_SIMPLEX

#: Track colours, RGB, cycled by tracker id.
TRACK_RGB: tuple[tuple[int, int, int], ...] = (
    (0, 235, 255),  # cyan
    (90, 255, 60),  # lime
    (70, 150, 255),  # azure
    (0, 255, 170),  # spring green
    (190, 255, 240),  # mint
    (150, 200, 255),  # light sky
)
#: Untracked detections (tracker id −1).
UNTRACKED_RGB = (235, 235, 235)
ALERT_RGB = (255, 60, 40)
TEXT_RGB = (235, 238, 245)
SHADOW_RGB = (0, 0, 0)


def track_rgb(tracker_id: int) -> tuple[int, int, int]:
    """The overlay colour of a track (RGB uint8 triple); −1 (untracked) is light grey."""
    if tracker_id < 0:
        return UNTRACKED_RGB
    return TRACK_RGB[int(tracker_id) % len(TRACK_RGB)]


def put_text(
    image: np.ndarray,
    text: str,
    org_xy: tuple[int, int],
    scale: float,
    rgb: tuple[int, int, int] = TEXT_RGB,
    thickness: int = 1,
) -> None:
    """Draw ``text`` with its baseline-left at ``org_xy`` (pixels), outlined in black."""
    cv2.putText(image, text, org_xy, FONT, scale, SHADOW_RGB, thickness + 2, cv2.LINE_AA)
    cv2.putText(image, text, org_xy, FONT, scale, rgb, thickness, cv2.LINE_AA)


def text_size(text: str, scale: float, thickness: int = 1) -> tuple[int, int, int]:
    """(width, height above baseline, baseline depth) of ``text`` in pixels."""
    (w, h), base = cv2.getTextSize(text, FONT, scale, thickness)
    return int(w), int(h), int(base)


def hatch_mask(height: int, width: int, spacing_px: int = 8) -> np.ndarray:
    """(H, W) bool, True on diagonal hatch lines every ``spacing_px`` pixels."""
    rows = np.arange(height)[:, None]
    cols = np.arange(width)[None, :]
    return ((rows + cols) % spacing_px) < 2
