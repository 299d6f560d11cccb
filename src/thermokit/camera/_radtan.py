"""OpenCV radial–tangential distortion (4, 5, 8, 12 or 14 coefficients) on normalised coords.

Coefficient order is OpenCV's: ``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [τx τy]]]]``.
Forward (``distort``) maps undistorted normalised image coordinates ``(x, y) = (X/Z, Y/Z)``
to distorted ones; ``undistort`` inverts it by Newton's method on the full model, seeded from
a monotone radial look-up table, so the round trip is exact to ~1e-12.
"""

from __future__ import annotations

import numpy as np

from thermokit._check import check_array
from thermokit._errors import InvalidInputError

_VALID_COUNTS = (4, 5, 8, 12, 14)
_R_SEARCH_MAX = 20.0  # undistorted radius searched for the fold (tan 87°)


def _tilt_matrix(tau_x: float, tau_y: float) -> np.ndarray:
    """OpenCV's tilted-sensor projection (``computeTiltProjectionMatrix``)."""
    cx, sx, cy, sy = np.cos(tau_x), np.sin(tau_x), np.cos(tau_y), np.sin(tau_y)
    rot_x = np.array([[1, 0, 0], [0, cx, sx], [0, -sx, cx]])
    rot_y = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    rot_xy = rot_y @ rot_x
    proj_z = np.array(
        [[rot_xy[2, 2], 0, -rot_xy[0, 2]], [0, rot_xy[2, 2], -rot_xy[1, 2]], [0, 0, 1]]
    )
    return proj_z @ rot_xy


class RadTanDistortion:
    """Brown–Conrady radial–tangential model with OpenCV's rational, thin-prism and tilt terms.

    Parameters
    ----------
    coefficients : (K,) float64 with K in {4, 5, 8, 12, 14}, OpenCV order.
    """

    kind = "radtan"

    def __init__(self, coefficients: object) -> None:
        c = check_array(
            np.ravel(np.asarray(coefficients, dtype=np.float64)), "coefficients", (None,)
        )
        if len(c) not in _VALID_COUNTS:
            raise InvalidInputError(
                f"radtan distortion takes 4, 5, 8, 12 or 14 coefficients (OpenCV order), "
                f"got {len(c)}"
            )
        self.coefficients = c.copy()
        full = np.zeros(14)
        full[: len(c)] = c
        (self._k1, self._k2, self._p1, self._p2, self._k3, self._k4, self._k5, self._k6,
         self._s1, self._s2, self._s3, self._s4, tau_x, tau_y) = full  # fmt: skip
        self._tilt = None
        if tau_x != 0 or tau_y != 0:
            self._tilt = _tilt_matrix(tau_x, tau_y)
            self._tilt_inv = np.linalg.inv(self._tilt)
        self._build_radial_table()

    # -- radial profile ------------------------------------------------------------------
    def _radial_gain(self, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        num = 1 + r2 * (self._k1 + r2 * (self._k2 + r2 * self._k3))
        den = 1 + r2 * (self._k4 + r2 * (self._k5 + r2 * self._k6))
        dnum = self._k1 + r2 * (2 * self._k2 + 3 * self._k3 * r2)
        dden = self._k4 + r2 * (2 * self._k5 + 3 * self._k6 * r2)
        return num / den, (dnum * den - num * dden) / (den * den)

    def _build_radial_table(self) -> None:
        """Largest undistorted radius where r·g(r²) still increases (the lens 'fold')."""
        r = np.linspace(0.0, _R_SEARCH_MAX, 200_001)
        g, _ = self._radial_gain(r * r)
        rd = r * g
        drd = np.diff(rd)
        bad = np.nonzero((drd <= 0) | ~np.isfinite(drd))[0]
        stop = int(bad[0]) if len(bad) else len(r) - 1
        if stop < 1:
            raise InvalidInputError(
                "distortion coefficients fold the image at the optical centre "
                "(r·g(r) decreases from r = 0): check their order and sign"
            )
        self.max_radius = float(r[stop])  # undistorted, normalised units
        self._table_r = r[: stop + 1]
        self._table_rd = rd[: stop + 1]

    # -- forward -------------------------------------------------------------------------
    def _forward(self, x: np.ndarray, y: np.ndarray, jacobian: bool = False):
        r2 = x * x + y * y
        g, dg = self._radial_gain(r2)
        p1, p2 = self._p1, self._p2
        sx = self._s1 + self._s2 * r2
        sy = self._s3 + self._s4 * r2
        xd = x * g + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + sx * r2
        yd = y * g + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + sy * r2
        if not jacobian:
            return xd, yd
        dsx = 2 * (self._s1 + 2 * self._s2 * r2)
        dsy = 2 * (self._s3 + 2 * self._s4 * r2)
        j11 = g + 2 * x * x * dg + 2 * p1 * y + 6 * p2 * x + dsx * x
        j12 = 2 * x * y * dg + 2 * p1 * x + 2 * p2 * y + dsx * y
        j21 = 2 * x * y * dg + 2 * p1 * x + 2 * p2 * y + dsy * x
        j22 = g + 2 * y * y * dg + 6 * p1 * y + 2 * p2 * x + dsy * y
        return xd, yd, j11, j12, j21, j22

    def distort(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted normalised (N, 2) → distorted normalised (N, 2) and validity (N,).

        Points beyond the fold radius (where the model stops being one-to-one) are invalid;
        their output is still the model's value, so callers may inspect it.
        """
        x, y = xy[:, 0], xy[:, 1]
        xd, yd = self._forward(x, y)
        valid = np.hypot(x, y) <= self.max_radius
        if self._tilt is not None:
            v = np.stack([xd, yd, np.ones_like(xd)], axis=1) @ self._tilt.T
            xd, yd = v[:, 0] / v[:, 2], v[:, 1] / v[:, 2]
        return np.stack([xd, yd], axis=1), valid

    # -- inverse -------------------------------------------------------------------------
    def undistort(self, xy_d: np.ndarray, *, iterations: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """Distorted normalised (N, 2) → undistorted normalised (N, 2) and validity (N,).

        Newton's method on the full model (radial, tangential, thin prism) after removing the
        tilt; seeded by inverting the radial profile with a monotone table. A point is valid
        when Newton converged inside the one-to-one region.
        """
        xd, yd = xy_d[:, 0].copy(), xy_d[:, 1].copy()
        if self._tilt is not None:
            v = np.stack([xd, yd, np.ones_like(xd)], axis=1) @ self._tilt_inv.T
            xd, yd = v[:, 0] / v[:, 2], v[:, 1] / v[:, 2]
        rd = np.hypot(xd, yd)
        r0 = np.interp(rd, self._table_rd, self._table_r)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(rd > 0, r0 / rd, 1.0)
        x, y = xd * scale, yd * scale
        for _ in range(iterations):
            fx, fy, j11, j12, j21, j22 = self._forward(x, y, jacobian=True)
            ex, ey = fx - xd, fy - yd
            det = j11 * j22 - j12 * j21
            with np.errstate(divide="ignore", invalid="ignore"):
                dx = (j22 * ex - j12 * ey) / det
                dy = (-j21 * ex + j11 * ey) / det
            x, y = x - dx, y - dy
            if np.all(np.abs(dx) + np.abs(dy) < 1e-15):
                break
        fx, fy = self._forward(x, y)
        resid = np.hypot(fx - xd, fy - yd)
        valid = np.isfinite(x) & np.isfinite(y) & (resid < 1e-10)
        valid &= np.hypot(x, y) <= self.max_radius
        return np.stack([x, y], axis=1), valid

    def __repr__(self) -> str:
        return f"RadTanDistortion({np.array2string(self.coefficients, precision=6)})"


class NoDistortion:
    """The identity distortion (an ideal pinhole)."""

    kind = "none"
    coefficients = np.zeros(0)
    max_radius = np.inf

    def distort(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return xy.copy(), np.ones(len(xy), dtype=bool)

    def undistort(self, xy_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return xy_d.copy(), np.ones(len(xy_d), dtype=bool)

    def __repr__(self) -> str:
        return "NoDistortion()"
