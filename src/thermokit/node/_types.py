"""The node's currencies :class:`Observation` and :class:`Ooi`.

They are defined in :mod:`thermokit.fusion._types` (the fusion stage consumes one and makes
the other, and a capability below the node must not import the node) and re-exported here.
"""

from thermokit.fusion._types import OOI_CLASSES, Observation, Ooi

__all__ = ["OOI_CLASSES", "Observation", "Ooi"]
