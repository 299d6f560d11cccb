"""The cylindrical panorama camera (docs/conventions.md, Panorama).

Column ``u`` ↦ azimuth about the rig's z axis, wrapping at ``W``; row ``v`` ↦ height on the
unit cylinder. The azimuth ``θ = atan2(y, x)`` (rig frame: x forward, y left, z up) *decreases*
as ``u`` grows, ``θ(u) = azimuth_origin_rad − 2π u / W``, so that, as on any photograph, what is
to the right in the picture is to the right of the viewer (clockwise seen from above). With the
default origin π the rear is at column 0 (the wrap seam) and forward at column W/2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import numpy as np

from thermokit._check import check_points, check_positive, check_resolution
from thermokit._errors import InvalidInputError
from thermokit.camera._grid import pixel_grid


@dataclass(frozen=True, init=False)
class CylindricalCamera:
    """A 360° cylindrical panorama.

    Parameters
    ----------
    resolution_wh : (width, height) pixels; width covers the full 2π.
    focal_px : pixels per unit height on the unit cylinder (default ``W / 2π``: the same
        angular resolution at the horizon vertically as horizontally).
    cy : row of the horizon (height 0), default ``(H − 1) / 2``.
    azimuth_origin_rad : azimuth ``atan2(y, x)`` of column 0, default π (rear).
    """

    # The defaults (``None``) are resolved in ``__init__``: once built, both are floats.
    resolution_wh: tuple[int, int]
    focal_px: float
    cy: float
    azimuth_origin_rad: float

    def __init__(
        self,
        resolution_wh: tuple[int, int],
        focal_px: float | None = None,
        cy: float | None = None,
        azimuth_origin_rad: float = float(np.pi),
    ) -> None:
        w, h = check_resolution(resolution_wh)
        object.__setattr__(self, "resolution_wh", (w, h))
        f = w / (2 * np.pi) if focal_px is None else check_positive(focal_px, "focal_px")
        object.__setattr__(self, "focal_px", float(f))
        object.__setattr__(self, "cy", float((h - 1) / 2 if cy is None else cy))
        if not np.isfinite(azimuth_origin_rad):
            raise InvalidInputError("azimuth_origin_rad must be finite")
        object.__setattr__(self, "azimuth_origin_rad", float(azimuth_origin_rad))

    @property
    def model(self) -> str:
        return "cylindrical"

    @property
    def width(self) -> int:
        return self.resolution_wh[0]

    @property
    def height(self) -> int:
        return self.resolution_wh[1]

    @property
    def px_per_rad(self) -> float:
        """Horizontal angular resolution, pixels per radian of azimuth."""
        return self.width / (2 * np.pi)

    def azimuth_from_u(self, u: np.ndarray) -> np.ndarray:
        """Azimuth ``atan2(y, x)`` in the rig frame, radians wrapped to (−π, π]."""
        theta = self.azimuth_origin_rad - 2 * np.pi * np.asarray(u, dtype=np.float64) / self.width
        return np.angle(np.exp(1j * theta))

    def u_from_azimuth(self, azimuth_rad: np.ndarray) -> np.ndarray:
        """Column in [0, W) for an azimuth (radians, any range)."""
        az = np.asarray(azimuth_rad, dtype=np.float64)
        return self.wrap_u((self.azimuth_origin_rad - az) * self.width / (2 * np.pi))

    def wrap_u(self, u: np.ndarray) -> np.ndarray:
        """Columns wrapped to [0, W) (``np.mod`` alone can return W for tiny negatives)."""
        out = np.mod(np.asarray(u, dtype=np.float64), self.width)
        return np.where(out >= self.width, out - self.width, out)

    @overload
    def project(
        self, points_rig: object, *, return_valid: Literal[False] = False
    ) -> np.ndarray: ...
    @overload
    def project(
        self, points_rig: object, *, return_valid: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def project(
        self, points_rig: object, *, return_valid: bool
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def project(
        self, points_rig: object, *, return_valid: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Rig-frame points (N, 3) → panorama pixels (N, 2) with ``u`` in [0, W).

        Points on the z axis (no azimuth) are invalid (NaN); without ``return_valid`` they raise.
        """
        pts = check_points(points_rig, "points_rig", 3)
        rho = np.hypot(pts[:, 0], pts[:, 1])
        valid = rho > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            v = self.cy - self.focal_px * pts[:, 2] / rho
        uv = np.stack([self.u_from_azimuth(np.arctan2(pts[:, 1], pts[:, 0])), v], axis=1)
        uv[~valid] = np.nan
        if not return_valid:
            if not np.all(valid):
                raise InvalidInputError(
                    f"{int(np.count_nonzero(~valid))} point(s) lie on the cylinder axis and have "
                    "no azimuth (pass return_valid=True to get a mask instead)"
                )
            return uv
        return uv, valid

    @overload
    def unproject(self, uv: object, *, return_valid: Literal[False] = False) -> np.ndarray: ...
    @overload
    def unproject(
        self, uv: object, *, return_valid: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def unproject(
        self, uv: object, *, return_valid: bool
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def unproject(
        self, uv: object, *, return_valid: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Panorama pixels (N, 2) → unit rays (N, 3) in the rig frame; any ``u`` (cyclic)."""
        pix = check_points(uv, "uv", 2)
        theta = self.azimuth_from_u(pix[:, 0])
        height = (self.cy - pix[:, 1]) / self.focal_px
        rays = np.stack([np.cos(theta), np.sin(theta), height], axis=1)
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        if return_valid:
            return rays, np.ones(len(rays), dtype=bool)
        return rays

    def pixel_grid(self) -> np.ndarray:
        """All pixel centres, (H·W, 2) float64 ``uv`` in row-major order."""
        return pixel_grid(self.resolution_wh)

    def cyclic_du(self, u_a: np.ndarray, u_b: np.ndarray) -> np.ndarray:
        """Signed shortest column difference ``u_b − u_a`` on the cylinder, in (−W/2, W/2]."""
        d = np.mod(np.asarray(u_b, dtype=np.float64) - u_a + self.width / 2, self.width)
        return d - self.width / 2
