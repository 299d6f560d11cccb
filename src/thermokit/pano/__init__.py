"""360° panoramas: precomputed-table stitching of a rig and radiometric equalisation.

:class:`Stitcher` composes frame sets into :class:`Panorama` currency objects on a
:class:`~thermokit.camera.CylindricalCamera` (see :func:`panorama_camera_for_rig`);
:class:`RadiometricEqualizer` makes neighbouring cameras agree at the seams;
:class:`SeamRadiusProfile` turns tracked people (column, distance) into a per-column projection
radius for ``Stitcher.compose(..., radius_by_column=...)`` (parallax-aware seams).
"""

from thermokit.pano._equalize import Equalization, RadiometricEqualizer
from thermokit.pano._panorama import DEFAULT_PROJECTION_RADIUS_M, Panorama, panorama_camera_for_rig
from thermokit.pano._seams import ProfileRayModel, SeamRadiusProfile
from thermokit.pano._stitcher import Stitcher

__all__ = [
    "DEFAULT_PROJECTION_RADIUS_M",
    "Equalization",
    "Panorama",
    "ProfileRayModel",
    "RadiometricEqualizer",
    "SeamRadiusProfile",
    "Stitcher",
    "panorama_camera_for_rig",
]
