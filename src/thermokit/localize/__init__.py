"""Metric localisation: boxes in a 360° panorama → ground positions in the vehicle frame.

:class:`Localizer` is a stage (``update(detections) -> detections``) that adds
``ground_xy_m``, ``distance_m``, ``heading_rad``, ``height_m``, ``fallback_height``,
``height_source``, ``position_sigma_m``, ``position_cov_m2``, ``valid`` and
``localization_status`` to ``Detections.data``. :class:`HeightMemory`, a stage after
tracking, localises boxes whose feet are hidden from the height and width each track had
while its feet were visible.
"""

from thermokit.localize._localizer import (
    HEIGHT_MEASURED,
    HEIGHT_PRIOR,
    HEIGHT_REMEMBERED,
    STATUS_NO_GROUND,
    STATUS_OK,
    STATUS_OUTSIDE,
    STATUS_TOO_FAR,
    STATUS_UNCERTAIN,
    Localizer,
    RayModel,
)
from thermokit.localize._memory import HeightMemory

__all__ = [
    "HEIGHT_MEASURED",
    "HEIGHT_PRIOR",
    "HEIGHT_REMEMBERED",
    "STATUS_NO_GROUND",
    "STATUS_OK",
    "STATUS_OUTSIDE",
    "STATUS_TOO_FAR",
    "STATUS_UNCERTAIN",
    "HeightMemory",
    "Localizer",
    "RayModel",
]
