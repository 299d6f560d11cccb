"""The fixed set-up of a SAR station: three calibrated devices and their relative poses."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera import PinholeCamera, Rig, load, load_transform
from thermokit.geometry import check_transform


@dataclass(frozen=True, eq=False)
class SarSetup:
    """Depth camera, thermal camera and projector (an inverse pinhole), calibrated.

    The depth camera's frame is the reference: every point the pipeline handles is in it.

    Parameters
    ----------
    depth : PinholeCamera of the depth images (depth = z along its optical axis, metres).
    thermal : PinholeCamera of the thermal images (distortion included).
    projector : PinholeCamera whose pixels are the projector's (an inverse camera: a pixel
        lights the surface point that would project onto it).
    thermal_from_depth, projector_from_depth : (4, 4) float64 rigid transforms.
    """

    depth: PinholeCamera
    thermal: PinholeCamera
    projector: PinholeCamera
    thermal_from_depth: np.ndarray
    projector_from_depth: np.ndarray

    def __post_init__(self) -> None:
        for name in ("depth", "thermal", "projector"):
            cam = getattr(self, name)
            if not isinstance(cam, PinholeCamera):
                raise InvalidInputError(
                    f"the {name} camera must be a PinholeCamera (a calibration file with "
                    f"camera_matrix), got {type(cam).__name__}"
                )
        for name in ("thermal_from_depth", "projector_from_depth"):
            m = check_transform(getattr(self, name), name).copy()
            m.flags.writeable = False
            object.__setattr__(self, name, m)

    @classmethod
    def from_rig(
        cls,
        rig: Rig,
        *,
        depth: str = "depth",
        thermal: str = "thermal",
        projector: str = "projector",
    ) -> SarSetup:
        """The set-up from a rig holding the three devices (e.g. ``groundtruth/rig.yaml``)."""
        for name in (depth, thermal, projector):
            if name not in rig.cameras:
                raise InvalidInputError(
                    f"the rig has no camera {name!r} (cameras: {', '.join(rig.names)}): name "
                    "the devices (load_setup(ids=...); configuration: calibration: depth_id, "
                    "thermal_id, projector_id)"
                )
        return cls(
            _pinhole(rig[depth], depth),
            _pinhole(rig[thermal], thermal),
            _pinhole(rig[projector], projector),
            rig.cam_from_cam(thermal, depth),
            rig.cam_from_cam(projector, depth),
        )


def _pinhole(cam: object, name: str) -> PinholeCamera:
    if not isinstance(cam, PinholeCamera):
        raise InvalidInputError(f"the {name} camera must be a pinhole camera, got {cam!r}")
    return cam


def _load_camera(path: Path, name: str) -> PinholeCamera:
    cam = load(path)
    if not isinstance(cam, PinholeCamera):
        raise ThermokitIOError(
            f"{path} is not a single pinhole camera file ({type(cam).__name__}): give the "
            f"{name} calibration file (kind: camera, with camera_matrix)"
        )
    return cam


def load_setup(
    *,
    rig: str | Path | None = None,
    depth: str | Path | None = None,
    thermal: str | Path | None = None,
    projector: str | Path | None = None,
    thermal_from_depth: str | Path | None = None,
    projector_from_depth: str | Path | None = None,
    ids: tuple[str, str, str] = ("depth", "thermal", "projector"),
) -> SarSetup:
    """Read a set-up from calibration files.

    Either a rig file holding the three devices (``rig``; camera ids ``ids``), or three
    camera files plus the two transform files; camera / transform files given together with
    a rig replace the rig's entries (e.g. a newer projector calibration).

    Raises
    ------
    ThermokitIOError
        A file is missing or malformed, or neither a rig nor all five files are given.
    """
    cams: dict[str, PinholeCamera] = {}
    poses: dict[str, np.ndarray] = {}
    if rig is not None:
        loaded = load(rig)
        if not isinstance(loaded, Rig):
            raise ThermokitIOError(
                f"{rig} is a single camera, not a rig: set 'rig' to a rig file (kind: rig) "
                "such as groundtruth/rig.yaml of a simulated workcell"
            )
        base = SarSetup.from_rig(loaded, depth=ids[0], thermal=ids[1], projector=ids[2])
        cams = {"depth": base.depth, "thermal": base.thermal, "projector": base.projector}
        poses = {"thermal_from_depth": base.thermal_from_depth,
                 "projector_from_depth": base.projector_from_depth}  # fmt: skip
    for name, path in (("depth", depth), ("thermal", thermal), ("projector", projector)):
        if path is not None:
            cams[name] = _load_camera(Path(path), name)
    for name, path in (("thermal_from_depth", thermal_from_depth),
                       ("projector_from_depth", projector_from_depth)):  # fmt: skip
        if path is not None:
            poses[name] = load_transform(path, name)
    missing = [n for n in ("depth", "thermal", "projector") if n not in cams]
    missing += [n for n in ("thermal_from_depth", "projector_from_depth") if n not in poses]
    if missing:
        raise ThermokitIOError(
            f"the SAR set-up lacks {', '.join(missing)}: give a rig file (calibration: rig:) or "
            "the three camera files and the two transform files"
        )
    return SarSetup(cams["depth"], cams["thermal"], cams["projector"],
                    poses["thermal_from_depth"], poses["projector_from_depth"])  # fmt: skip
