"""``open_rgbd``: detect an RGB-D folder's layout and open it with the matching reader."""

from __future__ import annotations

from pathlib import Path

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera import PinholeCamera
from thermokit.mapping._readers import (
    _FRAME_RE,
    DEFAULT_FRAME_RATE,
    LAYOUTS,
    RGBDSequence,
    _open_frames,
    _open_redwood,
    _open_tum,
)
from thermokit.mapping._recording import open_recording_rgbd


# -- detection -------------------------------------------------------------------------------
def detect_layout(folder: str | Path) -> str:
    """Which of :data:`LAYOUTS` a folder holds.

    Raises
    ------
    ThermokitIOError
        The folder is missing or matches no layout (the message lists what each needs).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ThermokitIOError(f"{folder} is not a folder")
    if (folder / "recording.yaml").is_file():
        return "recording"
    if (folder / "depth.txt").is_file() or (folder / "associations.txt").is_file():
        return "tum"
    if any(_FRAME_RE.match(p.name) for p in folder.iterdir()):
        return "frames"
    if (folder / "depth").is_dir():
        return "redwood"
    raise ThermokitIOError(
        f"{folder} is no RGB-D layout thermokit reads: expected a thermokit recording "
        "(recording.yaml), TUM RGB-D (depth.txt / associations.txt), frame-XXXXXX.depth.png "
        "files, or depth/ + color/ folders (Redwood)"
    )


def open_rgbd(
    folder: str | Path,
    *,
    intrinsics: PinholeCamera | str | Path | None = None,
    depth_scale: float | None = None,
    frame_rate: float = DEFAULT_FRAME_RATE,
    layout: str | None = None,
    depth_camera: str = "depth",
    colour_camera: str | None = "rgb",
    colour_offset_s: float | None = None,
) -> RGBDSequence:
    """Open an RGB-D sequence in any of :data:`LAYOUTS`.

    Parameters
    ----------
    folder : str or Path
    intrinsics : PinholeCamera, a file (Open3D JSON, thermokit YAML, 3×3 text) or None
        None: the intrinsics shipped with the data (Redwood JSON, ``camera-intrinsics.txt``,
        TUM's published values for ``freiburg1/2/3`` folders, a recording's
        ``groundtruth/cameras/<depth>.yaml``).
    depth_scale : float or None
        PNG units per metre; None = the layout's (TUM 5000, others 1000, a recording's own).
    frame_rate : float
        Frames per second for layouts without timestamps.
    layout : str or None
        Force a layout instead of detecting it.
    depth_camera, colour_camera : str
        Camera ids in a recording (``colour_camera=None``: depth only).
    colour_offset_s : float or None
        Recording only: added to colour timestamps to put them on the depth clock (None: from
        ``groundtruth/time.yaml`` when present, else 0).

    Examples
    --------
    >>> seq = open_rgbd("../shared/data/rgbd/livingroom1_micro")  # doctest: +SKIP
    >>> seq.layout, len(seq), seq.camera.resolution_wh  # doctest: +SKIP
    ('redwood', 211, (640, 480))
    """
    folder = Path(folder)
    if not frame_rate > 0:
        raise InvalidInputError(f"frame_rate must be > 0, got {frame_rate}")
    if depth_scale is not None and not depth_scale > 0:
        raise InvalidInputError(f"depth_scale must be > 0 (PNG units per metre), got {depth_scale}")
    kind = detect_layout(folder) if layout is None else layout
    if kind not in LAYOUTS:
        raise InvalidInputError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    if kind == "tum":
        return _open_tum(folder, intrinsics, depth_scale)
    if kind == "frames":
        return _open_frames(folder, intrinsics, depth_scale, frame_rate)
    if kind == "redwood":
        return _open_redwood(folder, intrinsics, depth_scale, frame_rate)
    return open_recording_rgbd(
        folder,
        intrinsics=intrinsics,
        depth_camera=depth_camera,
        colour_camera=colour_camera,
        colour_offset_s=colour_offset_s,
    )
