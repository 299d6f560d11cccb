"""A rig: named cameras, each with its pose ``rig_from_cam``."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera._cylindrical import CylindricalCamera
from thermokit.camera._pinhole import PinholeCamera
from thermokit.geometry import check_transform, invert_transform

Camera = PinholeCamera | CylindricalCamera


@dataclass(frozen=True, eq=False)
class Rig:
    """Named cameras with their poses in the rig frame.

    Parameters
    ----------
    cameras : mapping camera id → camera (insertion order is kept: it is the ring order of a
        360° rig).
    rig_from_cam : mapping camera id → (4, 4) float64 rigid transform (camera frame → rig).
    """

    cameras: Mapping[str, Camera]
    rig_from_cam: Mapping[str, np.ndarray]

    def __post_init__(self) -> None:
        if not self.cameras:
            raise InvalidInputError("a rig needs at least one camera")
        if set(self.cameras) != set(self.rig_from_cam):
            raise InvalidInputError(
                f"rig cameras {sorted(self.cameras)} and poses {sorted(self.rig_from_cam)} "
                "must name the same camera ids"
            )
        poses = {}
        for name in self.cameras:
            if not isinstance(name, str) or not name:
                raise InvalidInputError(f"camera ids must be non-empty strings, got {name!r}")
            pose = check_transform(self.rig_from_cam[name], f"rig_from_cam[{name!r}]").copy()
            pose.flags.writeable = False
            poses[name] = pose
        object.__setattr__(self, "cameras", dict(self.cameras))
        object.__setattr__(self, "rig_from_cam", poses)

    @property
    def names(self) -> list[str]:
        return list(self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[str]:
        return iter(self.cameras)

    def __getitem__(self, name: str) -> Camera:
        try:
            return self.cameras[name]
        except KeyError:
            raise InvalidInputError(
                f"camera {name!r} is not in the rig (cameras: {', '.join(self.names)})"
            ) from None

    def cam_from_rig(self, name: str) -> np.ndarray:
        self[name]
        return invert_transform(self.rig_from_cam[name])

    def cam_from_cam(self, dst: str, src: str) -> np.ndarray:
        """``dst_from_src`` between two cameras of the rig."""
        return self.cam_from_rig(dst) @ self.rig_from_cam[src]

    def yaw_deg(self) -> dict[str, float]:
        """Heading of each camera's optical axis in the rig's xy plane, degrees (atan2(y, x))."""
        out = {}
        for name, pose in self.rig_from_cam.items():
            axis = pose[:3, 2]
            out[name] = float(np.rad2deg(np.arctan2(axis[1], axis[0])))
        return out

    def plan_axes(self) -> tuple[int, int]:
        """The rig frame's horizontal axes (a, b) for a top-down view.

        x, z when the rig frame is one of its cameras' frames (x right, y down; a calibration's
        rig before registration), else x, y (a vehicle frame, z up).
        """
        if any(np.allclose(p, np.eye(4)) for p in self.rig_from_cam.values()):
            return 0, 2
        return 0, 1

    def heading_deg(self) -> dict[str, float]:
        """Each camera's optical axis as a heading in the top-down plane, degrees.

        In the plane of :meth:`plan_axes`: in a camera frame ``atan2(x, z)`` (0 = that camera's
        view, positive to its right), in a vehicle frame :meth:`yaw_deg`.
        """
        a, b = self.plan_axes()
        if b == 1:
            return self.yaw_deg()
        return {c: float(np.rad2deg(np.arctan2(p[a, 2], p[b, 2])))
                for c, p in self.rig_from_cam.items()}  # fmt: skip

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Rig):
            return NotImplemented
        return (
            self.names == other.names
            and all(self.cameras[n] == other.cameras[n] for n in self.names)
            and all(np.array_equal(self.rig_from_cam[n], other.rig_from_cam[n]) for n in self.names)
        )

    # unhashable (equality compares arrays by value); typeshed types object.__hash__ as a
    # method, so the standard ``__hash__ = None`` idiom needs the ignore
    __hash__ = None  # type: ignore[assignment]
