"""The result of an intrinsic calibration: :class:`IntrinsicsResult`.

Its own module so that both the solver (:mod:`._intrinsics`, which makes it) and the
uncertainty maps (:mod:`._uncertainty`, which read it, and which the solver uses) import it
one way, without a circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from thermokit.boards import BoardSpec
from thermokit.calib._detection import BoardDetection, Rejection
from thermokit.camera import PinholeCamera, save

#: the key of the intrinsics' covariance in a camera calibration file
COVARIANCE_KEY = "intrinsics_covariance"


@dataclass(frozen=True, eq=False)
class IntrinsicsResult:
    """A calibrated camera and everything needed to judge it.

    Attributes
    ----------
    camera : the calibrated camera (K, distortion, resolution).
    model : ``radtan5``, ``rational8`` or ``fisheye``.
    board : the board used.
    rms_px : RMS reprojection error over all points used, pixels (OpenCV's definition:
        ``sqrt(Σ |uv − uv_reprojected|² / N)``).
    views : the views used, in input order (circle boards: centres corrected for the
        perspective and lens bias, see the module docstring).
    per_view_rms_px : (V,) float64 RMS reprojection error of each used view, pixels.
    cam_from_board : (V,) list of (4, 4) float64 board poses (board → camera frame).
    point_masks : (V,) list of (N,) bool, the points of each view that were used.
    std : standard deviation of each intrinsic parameter (``fx``, ``fy``, ``cx``, ``cy`` in
        pixels, distortion coefficients dimensionless).
    rejected : frames that gave no usable view, and views dropped as outliers, with reasons.
    coverage : fraction of the image's 8 × 6 cells that hold at least one used point.
    warnings : why the result may be unreliable (empty when it is not).
    view_sigma_px : (V,) float64 each view's point-location noise as estimated by the
        weighted refinement, pixels (None without it).
    covariance : (P, P) float64 covariance of the intrinsic parameters in the order of
        ``std`` (board poses marginalised; None when not computed) — see
        :func:`projection_uncertainty_px`.
    """

    camera: PinholeCamera
    model: str
    board: BoardSpec
    rms_px: float
    views: list[BoardDetection]
    per_view_rms_px: np.ndarray
    cam_from_board: list[np.ndarray]
    point_masks: list[np.ndarray]
    std: dict[str, float]
    rejected: list[Rejection] = field(default_factory=list)
    coverage: float = 0.0
    warnings: list[str] = field(default_factory=list)
    view_sigma_px: np.ndarray | None = None
    covariance: np.ndarray | None = None

    @property
    def reliable(self) -> bool:
        """No warnings."""
        return not self.warnings

    def metadata(self) -> dict[str, float | int | str]:
        """Scalars for the calibration file."""
        return {
            "model": self.model,
            "board": str(self.board),
            "rms_px": self.rms_px,
            "views_used": len(self.views),
            "views_rejected": len(self.rejected),
            "coverage": self.coverage,
            "reliable": self.reliable,
            **{f"std_{k}": v for k, v in self.std.items()},
        }

    def save(self, path: str | Path, *, camera_id: str | None = None) -> Path:
        """Write the camera as thermokit calibration YAML with the metadata above.

        When computed, the parameters' covariance is written too (``intrinsics_covariance``, in
        the order of :attr:`std`; :func:`load_intrinsics` reads it back, so that
        ``thermokit calibrate rig --intrinsics`` can refine the intrinsics under it).
        """
        meta: dict[str, float | int | str] = dict(self.metadata())
        matrices = {}
        if self.covariance is not None and np.all(np.isfinite(self.covariance)):
            matrices[COVARIANCE_KEY] = self.covariance
            meta["covariance_order"] = ",".join(self.std)
        return save(self.camera, path, camera_id=camera_id, metadata=meta, matrices=matrices)
