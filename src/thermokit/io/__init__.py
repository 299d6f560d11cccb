"""Reading and writing thermal data on disk."""

from thermokit.io._flir import FlirMetadata, has_flir_segment, read_flir_rjpeg
from thermokit.io._frames import (
    IMAGE_SUFFIXES,
    SKIP_REASONS,
    VIDEO_SUFFIXES,
    FrameSequence,
    InputFrame,
    nothing_readable_error,
    open_frames,
)
from thermokit.io._image import read_image, write_image
from thermokit.io._ply import read_ply, write_ply
from thermokit.io._recording import DEFAULT_DEPTH_SCALE, KINDS, GroundTruth, ImageFrame, Recording
from thermokit.io._thermal_image import (
    KNOWN_PALETTES,
    PALETTE_MAX_MEDIAN_ERROR,
    PALETTE_MAX_P90_ERROR,
    ImageInfo,
    describe_conversions,
    grey_from_rgb,
    read_thermal_image,
)
from thermokit.io._vehicle import (
    VEHICLE_FILE,
    VehicleSignals,
    read_vehicle_signals,
    write_vehicle_signals,
)

__all__ = [
    "DEFAULT_DEPTH_SCALE",
    "IMAGE_SUFFIXES",
    "KINDS",
    "KNOWN_PALETTES",
    "PALETTE_MAX_MEDIAN_ERROR",
    "PALETTE_MAX_P90_ERROR",
    "SKIP_REASONS",
    "VEHICLE_FILE",
    "VIDEO_SUFFIXES",
    "FlirMetadata",
    "FrameSequence",
    "GroundTruth",
    "ImageFrame",
    "ImageInfo",
    "InputFrame",
    "Recording",
    "VehicleSignals",
    "describe_conversions",
    "grey_from_rgb",
    "has_flir_segment",
    "nothing_readable_error",
    "open_frames",
    "read_flir_rjpeg",
    "read_image",
    "read_ply",
    "read_thermal_image",
    "read_vehicle_signals",
    "write_image",
    "write_ply",
    "write_vehicle_signals",
]
