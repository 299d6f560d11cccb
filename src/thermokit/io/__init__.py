"""Reading and writing thermal data on disk."""

from thermokit.io._image import read_image, write_image

__all__ = [
    "read_image",
    "write_image",
]
