"""The PanoTherm pipeline's default stages and panorama (what a configuration leaves open)."""

from __future__ import annotations

from thermokit.camera import CylindricalCamera, Rig
from thermokit.detect import BlobConfig, HotSpotDetector
from thermokit.pano import panorama_camera_for_rig
from thermokit.track import BYTETRACK_REFERENCE, ByteTrack


def default_detector() -> HotSpotDetector:
    """The hot-spot detector PanoTherm uses when none is configured.

    Window 20–40 °C, 5 °C above the background median: outdoors the legs (trousers) of a
    person appear at 20–27 °C, so the window of bare skin (24 °C and up) keeps only heads and
    torsos, whose boxes end well above the feet the localiser needs. No opening (the legs of
    people 10–15 m away are 2–3 px wide in a 776-px panorama and a 3 px opening erases them;
    on the simulated drive a 2 px opening costs 0.6 IDF1 points), a 3 px closing; blobs
    under 8 px or 5 rows are dropped (noise). A head seen over a parked car is 5–7 rows
    high at 6 m: it is kept (with 8 rows it was not detected at all; simulated drives,
    seeds 4–6: IDF1 +1.0).
    """
    return HotSpotDetector(
        window_c=(20.0, 40.0),
        delta_c=5.0,
        wrap=True,
        blob=BlobConfig(open_px=1, close_px=3, min_area_px=8, min_height_px=5),
    )


def default_tracker(width_px: float, frame_rate_hz: float = 27.0) -> ByteTrack:
    """ByteTrack across the seam (``wrap_width``) with a looser first association.

    ``match_thresh`` 0.9 instead of the reference 0.8: people 10–15 m away are 4–8 px wide
    in the panorama, where a one-pixel step of the box costs a large part of its IoU (on the
    simulated drive: IDF1 +4 points, no more false matches). Every other setting is given
    explicitly as the reference constants (:data:`thermokit.track.BYTETRACK_REFERENCE`, with
    detection boxes as output), on which PanoTherm was tuned: a change of the library's
    defaults does not change PanoTherm's output.
    """
    settings = {**BYTETRACK_REFERENCE, "match_thresh": 0.9}  # tuned on these constants
    return ByteTrack(wrap_width=float(width_px), frame_rate=frame_rate_hz, **settings)


def panorama_camera_from_config(
    rig: Rig,
    width: int | None,
    rows: int | None,
    projection_radius_m: float | None,
    *,
    require_full_circle: bool = True,
) -> CylindricalCamera:
    """The rig's default panorama at ``width`` columns and ``rows`` rows.

    As :func:`~thermokit.pano.panorama_camera_for_rig` makes it, cropped or padded to ``rows``
    rows keeping the horizon's relative position (the vertical focal length stays
    ``width / 2π``). None = the rig's own width (the cameras' angular resolution) / the rows
    its cameras see.
    """
    natural = panorama_camera_for_rig(
        rig,
        width_px=width,
        projection_radius_m=projection_radius_m,
        require_full_circle=require_full_circle,
    )
    if rows is None or rows == natural.height:
        return natural
    cy = natural.cy * rows / natural.height
    return CylindricalCamera((natural.width, rows), focal_px=natural.focal_px, cy=cy)
