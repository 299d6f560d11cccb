"""Pictures of a run: radar view, panorama overlays, video files, Rerun recordings.

An interface layer: drawing only (OpenCV, RGB in and out), no maths beyond pixel mapping.

- :func:`render_radar` — top-down view of tracks, zones and blind sectors around the car.
- :func:`render_panorama` — detections (wrapped at the 360° seam) and invalid sectors on a
  colourised panorama; :func:`default_labels` gives ``#id d.d m`` labels.
- :class:`VideoWriter` — RGB frames to an ``mp4v`` video.
- :class:`RerunLogger` — a Rerun ``.rrd`` recording (optional extra ``viz``: rerun-sdk).
- :func:`track_rgb` — the overlay colour of a track id, the same in every view.
- PanoTherm: the render stages :class:`PanoramaView` and :class:`RadarView` and
  :class:`PanoThermPictures` (both views → MP4 / Rerun), which the CLI injects into
  :class:`thermokit.apps.panotherm.RunOutputs`; :func:`track_labels` (``#id d.d m``, ``*`` =
  fallback height).
"""

from thermokit.viz._panorama import default_labels, render_panorama
from thermokit.viz._panotherm import PanoramaView, PanoThermPictures, RadarView, track_labels
from thermokit.viz._radar import ZoneLike, radar_scale_px_per_m, render_radar
from thermokit.viz._rerun import RerunLogger
from thermokit.viz._style import TRACK_RGB, track_rgb
from thermokit.viz._video import VideoWriter

__all__ = [
    "TRACK_RGB",
    "PanoThermPictures",
    "PanoramaView",
    "RadarView",
    "RerunLogger",
    "VideoWriter",
    "ZoneLike",
    "default_labels",
    "radar_scale_px_per_m",
    "render_panorama",
    "render_radar",
    "track_labels",
    "track_rgb",
]
