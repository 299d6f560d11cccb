"""The pinhole camera: intrinsics ``K`` composed with a lens distortion model."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np

from thermokit._check import check_array, check_points, check_positive, check_resolution
from thermokit._errors import InvalidInputError
from thermokit.camera._fisheye import FisheyeDistortion
from thermokit.camera._grid import pixel_grid
from thermokit.camera._radtan import NoDistortion, RadTanDistortion

Distortion = NoDistortion | RadTanDistortion | FisheyeDistortion


def make_distortion(model: str, coefficients: object = ()) -> Distortion:
    """Build a distortion from its name (``none``, ``radtan``, ``fisheye``) and coefficients."""
    coeffs = np.ravel(np.asarray(coefficients, dtype=np.float64))
    if model == "none":
        if np.any(coeffs != 0):
            raise InvalidInputError("distortion model 'none' takes no non-zero coefficients")
        return NoDistortion()
    if model == "radtan":
        return RadTanDistortion(coeffs) if len(coeffs) else NoDistortion()
    if model == "fisheye":
        return FisheyeDistortion(coeffs)
    raise InvalidInputError(
        f"unknown distortion model {model!r}: use 'none', 'radtan' (OpenCV 4/5/8/12/14 "
        "coefficients) or 'fisheye' (Kannala–Brandt, 4 coefficients)"
    )


def _raise_invalid(valid: np.ndarray, what: str, hint: str) -> None:
    bad = int(np.count_nonzero(~valid))
    if bad:
        raise InvalidInputError(
            f"{bad} of {len(valid)} {what}; {hint} (pass return_valid=True to get a mask instead)"
        )


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """A perspective camera ``K ∘ distortion`` in the OpenCV camera frame (x right, y down, z fwd).

    Parameters
    ----------
    K : (3, 3) float64 intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels
        (zero skew), pixel centres at integer ``uv`` (OpenCV).
    resolution_wh : (width, height) in pixels.
    distortion : a distortion model (default: none).
    """

    K: np.ndarray
    resolution_wh: tuple[int, int]
    distortion: Distortion = field(default_factory=NoDistortion)

    def __post_init__(self) -> None:
        k = check_array(self.K, "K", (3, 3)).copy()
        if k[0, 1] != 0 or k[1, 0] != 0 or np.any(k[2] != (0, 0, 1)):
            raise InvalidInputError(
                f"K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (zero skew), got {k.tolist()}"
            )
        check_positive(k[0, 0], "fx")
        check_positive(k[1, 1], "fy")
        w, h = check_resolution(self.resolution_wh)
        k.flags.writeable = False
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "resolution_wh", (w, h))

    # -- constructors --------------------------------------------------------------------
    @classmethod
    def from_hfov(
        cls,
        resolution_wh: tuple[int, int],
        hfov_deg: float,
        distortion: Distortion | None = None,
        *,
        aspect: float = 1.0,
    ) -> PinholeCamera:
        """A centred camera whose horizontal field of view (edge to edge) is ``hfov_deg``.

        The focal length is chosen so the ray at ``hfov/2`` on the horizontal axis lands on the
        outer edge of the first/last pixel column, *through the distortion*.
        """
        dist = distortion if distortion is not None else NoDistortion()
        half = np.deg2rad(check_positive(hfov_deg, "hfov_deg")) / 2
        if half >= np.pi / 2:
            raise InvalidInputError("a pinhole/radtan/fisheye model here needs hfov_deg < 180")
        xd, valid = dist.distort(np.array([[np.tan(half), 0.0]]))
        if not valid[0]:
            raise InvalidInputError(
                f"the distortion folds before {hfov_deg / 2:.1f}° off-axis: it cannot describe "
                "a lens of this field of view"
            )
        w, h = resolution_wh
        fx = (w / 2) / xd[0, 0]
        k = np.array([[fx, 0, (w - 1) / 2], [0, fx * aspect, (h - 1) / 2], [0, 0, 1.0]])
        return cls(k, (w, h), dist)

    # -- properties ----------------------------------------------------------------------
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def model(self) -> str:
        return "pinhole"

    @property
    def width(self) -> int:
        return self.resolution_wh[0]

    @property
    def height(self) -> int:
        return self.resolution_wh[1]

    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view (edge to edge through the centre), degrees."""
        w, h = self.resolution_wh
        uv = np.array([[-0.5, self.cy], [w - 0.5, self.cy], [self.cx, -0.5], [self.cx, h - 0.5]])
        rays, valid = self.unproject(uv, return_valid=True)
        ang = np.arctan2(np.hypot(rays[:, 0], rays[:, 1]), rays[:, 2])
        ang = np.where(valid, ang, np.nan)
        return float(np.rad2deg(ang[0] + ang[1])), float(np.rad2deg(ang[2] + ang[3]))

    # -- projection ----------------------------------------------------------------------
    @overload
    def project(
        self, points_cam: object, *, return_valid: Literal[False] = False
    ) -> np.ndarray: ...
    @overload
    def project(
        self, points_cam: object, *, return_valid: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray]: ...
    @overload
    def project(
        self, points_cam: object, *, return_valid: bool
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]: ...
    def project(
        self, points_cam: object, *, return_valid: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Project camera-frame points to pixels.

        Parameters
        ----------
        points_cam : (N, 3) float64, camera frame (metres or unit rays — scale is irrelevant)
        return_valid : also return the validity mask instead of raising on invalid points.

        Returns
        -------
        uv : (N, 2) float64 pixels (column, row); NaN where invalid
        valid : (N,) bool, only with ``return_valid`` — in front of the camera and inside the
            distortion model's one-to-one region (pixels may still lie outside the image).

        Raises
        ------
        InvalidInputError
            Without ``return_valid``, when any point is behind the camera or outside the model.

        Examples
        --------
        >>> import numpy as np
        >>> from thermokit.camera import PinholeCamera
        >>> K = np.array([[200.0, 0.0, 159.5], [0.0, 200.0, 119.5], [0.0, 0.0, 1.0]])
        >>> cam = PinholeCamera(K, (320, 240))
        >>> cam.project(np.array([[0.0, 0.0, 2.0], [0.5, -0.25, 2.0]]))
        array([[159.5, 119.5],
               [209.5,  94.5]])
        >>> uv, valid = cam.project(np.array([[0.0, 0.0, -1.0]]), return_valid=True)
        >>> valid  # behind the camera: NaN and False instead of an error
        array([False])
        """
        pts = check_points(points_cam, "points_cam", 3)
        uv, valid = self._project(pts)
        if not return_valid:
            _raise_invalid(
                valid,
                "points are behind the camera or beyond the lens model's field of view",
                "only points with z > 0 inside the lens' field of view can be projected",
            )
            return uv
        return uv, valid

    def _project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = pts[:, 2]
        front = z > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = pts[:, :2] / np.where(front, z, 1.0)[:, None]
        xy_d, ok = self.distortion.distort(xy)
        valid = front & ok & np.all(np.isfinite(xy_d), axis=1)
        uv = np.empty_like(xy_d)
        uv[:, 0] = self.K[0, 0] * xy_d[:, 0] + self.K[0, 2]
        uv[:, 1] = self.K[1, 1] * xy_d[:, 1] + self.K[1, 2]
        uv[~valid] = np.nan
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
        """Pixels to unit viewing rays in the camera frame.

        Parameters
        ----------
        uv : (N, 2) float64 pixels (column, row)

        Returns
        -------
        rays_cam : (N, 3) float64 unit vectors, z > 0; NaN where invalid
        valid : (N,) bool, only with ``return_valid``

        Examples
        --------
        ``project`` and ``unproject`` are exact inverses, distortion included:

        >>> import numpy as np
        >>> from thermokit.camera import PinholeCamera, RadTanDistortion
        >>> lens = RadTanDistortion([-0.4, 0.12, 0.001, -0.0005, -0.01])
        >>> cam = PinholeCamera.from_hfov((320, 240), 105.0, lens)
        >>> uv = np.array([[0.0, 0.0], [159.5, 119.5], [300.0, 20.0]])
        >>> rays = cam.unproject(uv)
        >>> np.round(np.linalg.norm(rays, axis=1), 6)
        array([1., 1., 1.])
        >>> bool(np.allclose(cam.project(rays), uv, atol=1e-6))
        True
        """
        pix = check_points(uv, "uv", 2)
        rays, valid = self._unproject(pix)
        if not return_valid:
            _raise_invalid(
                valid,
                "pixels lie outside the lens model's one-to-one region",
                "check the calibration or mask those pixels",
            )
            return rays
        return rays, valid

    def _unproject(self, pix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy_d = np.empty_like(pix)
        xy_d[:, 0] = (pix[:, 0] - self.K[0, 2]) / self.K[0, 0]
        xy_d[:, 1] = (pix[:, 1] - self.K[1, 2]) / self.K[1, 1]
        xy, valid = self.distortion.undistort(xy_d)
        rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        rays[~valid] = np.nan
        return rays, valid

    # -- helpers -------------------------------------------------------------------------
    def pixel_grid(self) -> np.ndarray:
        """All pixel centres, (H·W, 2) float64 ``uv`` in row-major order."""
        return pixel_grid(self.resolution_wh)

    def in_image(self, uv: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel coordinates inside the image (pixel edges at −0.5 and W − 0.5)."""
        w, h = self.resolution_wh
        return (
            (uv[:, 0] >= -0.5 + margin_px)
            & (uv[:, 0] <= w - 0.5 - margin_px)
            & (uv[:, 1] >= -0.5 + margin_px)
            & (uv[:, 1] <= h - 0.5 - margin_px)
        )

    def __repr__(self) -> str:
        return (
            f"PinholeCamera(fx={self.fx:.3f}, fy={self.fy:.3f}, cx={self.cx:.3f}, "
            f"cy={self.cy:.3f}, resolution_wh={self.resolution_wh}, distortion={self.distortion})"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PinholeCamera):
            return NotImplemented
        return (
            self.resolution_wh == other.resolution_wh
            and np.array_equal(self.K, other.K)
            and self.distortion.kind == other.distortion.kind
            and np.array_equal(self.distortion.coefficients, other.distortion.coefficients)
        )

    # unhashable (equality compares arrays by value); typeshed types object.__hash__ as a
    # method, so the standard ``__hash__ = None`` idiom needs the ignore
    __hash__ = None  # type: ignore[assignment]
