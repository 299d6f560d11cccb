"""Reading and writing thermal data on disk."""

from thermokit.io._flir import FlirMetadata, has_flir_segment, read_flir_rjpeg
from thermokit.io._image import read_image, write_image
from thermokit.io._recording import GroundTruth, Recording
from thermokit.io._thermal_image import (
    KNOWN_PALETTES,
    PALETTE_MAX_MEDIAN_ERROR,
    PALETTE_MAX_P90_ERROR,
    ImageInfo,
    describe_conversions,
    grey_from_rgb,
    read_thermal_image,
)

__all__ = [
    "KNOWN_PALETTES",
    "PALETTE_MAX_MEDIAN_ERROR",
    "PALETTE_MAX_P90_ERROR",
    "FlirMetadata",
    "GroundTruth",
    "ImageInfo",
    "Recording",
    "describe_conversions",
    "grey_from_rgb",
    "has_flir_segment",
    "read_flir_rjpeg",
    "read_image",
    "read_thermal_image",
    "write_image",
]
