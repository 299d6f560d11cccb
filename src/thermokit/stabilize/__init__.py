"""Stabilisation of a shaking camera against a reference frame (sensor node, issue #19).

:class:`Stabilizer` maps every frame of a mast camera back onto a reference frame — one
ground plane's homography, or the camera's rotation for scenes far away — so that the
ground-plane calibration made on the reference stays right in the wind.
"""

from thermokit.stabilize._stabilizer import Stabilized, Stabilizer

__all__ = ["Stabilized", "Stabilizer"]
