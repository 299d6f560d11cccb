"""The currencies of the sensor node: what a camera chain and the fusion stage hand on.

Defined here, re-exported by :mod:`thermokit.node`.

A camera chain turns one frame into :class:`Observation` s (one per foreground object, in
site metres, never pixels of the image content beyond the box); the fusion stage turns the
observations of one frame set into :class:`Ooi` s (fused, tracked objects of interest) and
rule events. Both are plain frozen dataclasses so that the runtime can serialise them into
the node's protobuf messages and the replay can write them as JSON lines.

Frames: positions are metres in the **site frame** (local east-north-up at the site's
geodetic anchor, z up; the node's config names the anchor); pixel boxes are in the camera's
undistorted, stabilised image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Classes an object of interest can have (``unknown``: seen, not classified).
OOI_CLASSES = ("person", "car", "debris", "unknown")


@dataclass(frozen=True)
class Observation:
    """One foreground object seen by one camera in one frame.

    Attributes
    ----------
    camera : the camera id (``thermal``, ``hdr``, ``color``, …)
    frame_index, t : the frame's index and time, seconds on the recording's / sensor clock
    box_px : ``(x0, y0, x1, y1)`` in the undistorted, stabilised image, pixels
    ref_px : the image point localised on the ground (bottom-centre of the box, or a better
        footprint point), pixels
    xyz_m : the reference point on the ground plane in site metres; NaNs when it lies on no
        calibrated plane
    plane : name of the ground plane the point was mapped through (``""`` when none)
    sigma_m : 1-σ position uncertainty in metres (from the pixel error through the
        homography), finite and > 0 when ``xyz_m`` is finite
    area_m2 : the blob's footprint area on the ground, square metres (NaN when unknown)
    height_m : the blob's estimated height above the ground, metres (NaN when unknown)
    temp_mean_c, temp_max_c, temp_min_c : temperatures over the blob (thermal cameras only;
        NaN otherwise)
    lat_deg, lon_deg, alt_m : WGS84 of ``xyz_m`` through the site anchor (NaN when the chain
        has no anchor or the point is on no plane)
    view_xy : unit vector on the ground (site x, y) pointing away from the camera at the
        reference point (the direction in which the image row decreases), or None
    thumbnail : (h, w) or (h, w, 3) uint8, the box downscaled and masked by the foreground
        (pixels outside the object are 0) — only when the operator enabled thumbnails;
        None by default (the node's output then holds no pixels)
    """

    camera: str
    frame_index: int
    t: float
    box_px: tuple[float, float, float, float]
    ref_px: tuple[float, float]
    xyz_m: tuple[float, float, float]
    plane: str
    sigma_m: float
    area_m2: float = float("nan")
    height_m: float = float("nan")
    temp_mean_c: float = float("nan")
    temp_max_c: float = float("nan")
    temp_min_c: float = float("nan")
    lat_deg: float = float("nan")
    lon_deg: float = float("nan")
    alt_m: float = float("nan")
    view_xy: tuple[float, float] | None = None
    thumbnail: np.ndarray | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Ooi:
    """A fused, tracked object of interest at one frame set.

    Attributes
    ----------
    id : stable track id (≥ 1) for the object's life
    t : time of the frame set, seconds
    cls : one of :data:`OOI_CLASSES`
    xyz_m : filtered position, site metres
    velocity_mps : ``(vx, vy)`` metres per second in the site frame
    sigma_m : 1-σ position uncertainty, metres
    lat_deg, lon_deg, alt_m : WGS84 of ``xyz_m`` through the site anchor
    area_m2, height_m, temp_mean_c, temp_min_c, temp_max_c : fused attributes (NaN unknown)
    boxes_px : camera id → box in that camera; cameras that missed the object get the box
        estimated through the common ground frame, listed in ``estimated``
    estimated : camera ids whose box is an estimate, not a detection
    cameras : camera ids that detected the object in this frame set (empty: coasting)
    last_seen_t : time of the last frame set in which a camera detected it, seconds
    thumbnails : camera id → masked thumbnail (only when thumbnails are enabled)
    """

    id: int
    t: float
    cls: str
    xyz_m: tuple[float, float, float]
    velocity_mps: tuple[float, float]
    sigma_m: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    area_m2: float = float("nan")
    height_m: float = float("nan")
    temp_mean_c: float = float("nan")
    temp_min_c: float = float("nan")
    temp_max_c: float = float("nan")
    boxes_px: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    estimated: tuple[str, ...] = ()
    cameras: tuple[str, ...] = ()
    last_seen_t: float = float("nan")
    thumbnails: dict[str, np.ndarray] = field(default_factory=dict, repr=False, compare=False)
