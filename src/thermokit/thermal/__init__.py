"""Thermal images: frames and frame sets, radiometry (counts <-> °C), AGC and palettes.

Currencies: :class:`ThermalFrame` ((H, W) float32 °C or uint16 raw counts + metadata) and
:class:`FrameSet` (one frame or None per rig camera); :class:`FrameInfo` is what a per-frame
stage may know of the frame set it is updated for (index, time, blind columns). Radiometric
models share one interface (:class:`Radiometry`) and each has its exact inverse. Display:
:func:`agc` / :class:`Agc` map to 8 bit, :func:`palette_lut` / :func:`apply_palette` /
:func:`colorize` give RGB, :func:`colorbar` / :func:`with_colorbar` add a labelled scale.
"""

from thermokit.thermal._agc import METHODS, Agc, agc, auto_range
from thermokit.thermal._frame import FrameInfo, FrameSet, ThermalFrame, require_frame_info
from thermokit.thermal._palette import (
    PALETTES,
    apply_palette,
    colorbar,
    colorize,
    palette_lut,
    with_colorbar,
)
from thermokit.thermal._radiometry import (
    LeptonRadiometry,
    LinearRadiometry,
    PlanckRadiometry,
    Radiometry,
    radiometry_from_dict,
)

__all__ = [
    "METHODS",
    "PALETTES",
    "Agc",
    "FrameInfo",
    "FrameSet",
    "LeptonRadiometry",
    "LinearRadiometry",
    "PlanckRadiometry",
    "Radiometry",
    "ThermalFrame",
    "agc",
    "apply_palette",
    "auto_range",
    "colorbar",
    "colorize",
    "palette_lut",
    "radiometry_from_dict",
    "require_frame_info",
    "with_colorbar",
]
