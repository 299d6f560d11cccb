"""Kannala–Brandt (OpenCV ``cv2.fisheye``) distortion on normalised coordinates.

``θ = atan(r)``, ``θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)``, ``(xd, yd) = (θd / r) (x, y)``.
"""

from __future__ import annotations

import numpy as np

from thermokit._check import check_array
from thermokit._errors import InvalidInputError

_THETA_SEARCH_MAX = np.pi / 2


class FisheyeDistortion:
    """Equidistant fisheye with four polynomial coefficients ``k1 k2 k3 k4`` (OpenCV order)."""

    kind = "fisheye"

    def __init__(self, coefficients: object) -> None:
        c = check_array(
            np.ravel(np.asarray(coefficients, dtype=np.float64)), "coefficients", (None,)
        )
        if len(c) != 4:
            raise InvalidInputError(
                f"fisheye distortion takes 4 coefficients (k1..k4), got {len(c)}"
            )
        self.coefficients = c.copy()
        theta = np.linspace(0.0, _THETA_SEARCH_MAX, 100_001)[:-1]
        dtd = np.diff(self._theta_d(theta))
        bad = np.nonzero(dtd <= 0)[0]
        stop = int(bad[0]) if len(bad) else len(theta) - 1
        if stop < 1:
            raise InvalidInputError("fisheye coefficients fold the image at the optical centre")
        self.max_theta = float(theta[stop])
        self.max_radius = float(np.tan(self.max_theta))

    def _theta_d(self, theta: np.ndarray) -> np.ndarray:
        k1, k2, k3, k4 = self.coefficients
        t2 = theta * theta
        return theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))

    def _dtheta_d(self, theta: np.ndarray) -> np.ndarray:
        k1, k2, k3, k4 = self.coefficients
        t2 = theta * theta
        return 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))

    def distort(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted normalised (N, 2) → distorted normalised (N, 2), validity (N,)."""
        r = np.hypot(xy[:, 0], xy[:, 1])
        theta = np.arctan(r)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(r > 1e-12, self._theta_d(theta) / r, 1.0)
        return xy * scale[:, None], theta <= self.max_theta

    def undistort(self, xy_d: np.ndarray, *, iterations: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """Distorted normalised (N, 2) → undistorted normalised (N, 2), validity (N,)."""
        theta_d = np.hypot(xy_d[:, 0], xy_d[:, 1])
        theta = np.minimum(theta_d, self.max_theta)
        for _ in range(iterations):
            step = (self._theta_d(theta) - theta_d) / self._dtheta_d(theta)
            theta = theta - step
            if np.all(np.abs(step) < 1e-15):
                break
        valid = (
            np.isfinite(theta)
            & (theta >= 0)
            & (theta <= self.max_theta)
            & (np.abs(self._theta_d(theta) - theta_d) < 1e-10)
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(theta_d > 1e-12, np.tan(theta) / theta_d, 1.0)
        return xy_d * scale[:, None], valid

    def __repr__(self) -> str:
        return f"FisheyeDistortion({np.array2string(self.coefficients, precision=6)})"
