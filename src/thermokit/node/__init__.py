"""The sensor node: per-camera chains → fused, tracked objects of interest → rule events.

Currencies: :class:`Observation` (one object in one camera's frame, site metres) and
:class:`Ooi` (a fused, tracked object). See ``docs/node.md``.
"""

from thermokit.node._types import OOI_CLASSES, Observation, Ooi

__all__ = ["OOI_CLASSES", "Observation", "Ooi"]
