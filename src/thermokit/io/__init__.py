"""Reading and writing thermal data on disk."""

from thermokit.io._image import read_image, write_image
from thermokit.io._recording import GroundTruth, Recording

__all__ = [
    "GroundTruth",
    "Recording",
    "read_image",
    "write_image",
]
