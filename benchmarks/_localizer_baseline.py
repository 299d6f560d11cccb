"""The Localizer as it was before the metric-tracks pass: a frozen copy.

The baseline of benchmarks/bench_panotherm_metric.py (one ray call per derivative, no ray
cache).

Boxes in a 360° panorama → positions on the ground in metres (vehicle frame).

Per box: the bottom-centre pixel's viewing ray meets the ground plane z = 0 at the person's
nearest foot point; the person's centre is ``body_radius_m`` further along the horizontal
viewing direction. The height is the top-centre ray intersected with the vertical plane
through the centre that faces the rig. When the feet are hidden (the box touches the lower
valid edge of the panorama or an occluder such as the roof), the top ray is intersected with
the horizontal plane ``z = person_height_m`` instead (``fallback_height``), and the result is
limited to where the box's bottom ray meets the ground (the hidden feet lie below that ray).
With a rig only ``h_rig − person_height_m`` above the assumed head plane this fallback is
ill-conditioned: its distance scales as ``(h_rig − h_assumed) / (h_rig − h_true)``, which
``position_sigma_m`` carries through ``person_height_sigma_m``. The uncertainty
propagates ±``pixel_sigma_px`` on the used pixel (and, for the fallback, ±
``person_height_sigma_m`` on the assumed height) through this geometry.

Nothing is returned without a flag: rays that never meet the ground (at or above the
horizon), positions beyond ``max_distance_m``, estimates whose uncertainty exceeds
``max_relative_sigma`` of their distance, and boxes outside the panorama get
``valid = False``, NaN values and a ``localization_status`` code.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from thermokit._check import check_array, check_positive
from thermokit._errors import InvalidInputError
from thermokit.camera import CylindricalCamera
from thermokit.detect import Detections
from thermokit.geometry import check_transform

#: ``data["localization_status"]`` codes.
STATUS_OK = 0
STATUS_OUTSIDE = 1  # the box is not inside the panorama
STATUS_NO_GROUND = 2  # the ray never meets the ground / head plane (at or above the horizon)
STATUS_TOO_FAR = 3  # beyond max_distance_m
STATUS_UNCERTAIN = 4  # position_sigma_m > max_relative_sigma · distance

_DATA_KEYS = (
    "ground_xy_m",
    "distance_m",
    "heading_rad",
    "height_m",
    "fallback_height",
    "position_sigma_m",
    "position_cov_m2",
    "valid",
    "localization_status",
)


class RayModel(Protocol):
    """How panorama pixels were formed: :class:`thermokit.pano.Stitcher` is one."""

    camera: CylindricalCamera

    def rays(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 2) pixels → origins (N, 3), unit directions (N, 3) in the rig frame, (N,) seen."""
        ...


class Localizer:
    """A stage: ``update(detections) -> detections`` with metric positions in ``data``.

    Parameters
    ----------
    panorama_camera : CylindricalCamera
        The panorama the boxes are in.
    vehicle_from_rig : (4, 4) float64
        Registration of the rig on the vehicle (ground plane z = 0, x forward, y left, z up).
    ray_model : RayModel, optional
        The stitcher that formed the panorama: rays start at the source camera's centre and
        pass through the projection cylinder (exact for off-axis cameras). Default: rays
        from the rig origin through the panorama's cylinder (a stitch at infinity).
    valid_mask : (H, W) bool, optional
        Pixels where the ground can be seen (the panorama's validity, minus roof / car
        body); the feet are hidden when the box's bottom touches an invalid pixel below it.
        Default: the whole panorama is valid (only its bottom edge hides feet).
    person_height_m : float
        Assumed height when the feet are hidden, metres.
    person_height_sigma_m : float
        1σ spread of people's heights around it, metres (enters ``position_sigma_m``).
    body_radius_m : float
        Horizontal distance from the lowest visible foot point to the person's centre.
    pixel_sigma_px : float
        1σ pixel noise of box edges.
    feet_margin_px : float
        A bottom edge within this many pixels of the invalid area means hidden feet.
    max_distance_m : float
        Farther positions are flagged (near-horizon rays are ill-conditioned).
    max_relative_sigma : float
        Estimates with ``position_sigma_m > max_relative_sigma · distance_m`` are flagged.

    Notes
    -----
    Adds to ``data``: ``ground_xy_m`` (N, 2) float64 metres, ``distance_m`` (N,) metres
    from the vehicle origin, ``heading_rad`` (N,) ``atan2(y, x)`` (0 = forward, + = left),
    ``height_m`` (N,) metres, ``fallback_height`` (N,) bool, ``position_sigma_m`` (N,)
    metres (√trace of the covariance), ``position_cov_m2`` (N, 2, 2), ``valid`` (N,) bool and
    ``localization_status`` (N,) int8 (``STATUS_*``). Invalid rows hold NaN.
    """

    def __init__(
        self,
        panorama_camera: CylindricalCamera,
        vehicle_from_rig: np.ndarray,
        *,
        ray_model: RayModel | None = None,
        valid_mask: np.ndarray | None = None,
        person_height_m: float = 1.7,
        person_height_sigma_m: float = 0.07,
        body_radius_m: float = 0.15,
        pixel_sigma_px: float = 0.5,
        feet_margin_px: float = 1.5,
        max_distance_m: float = 60.0,
        max_relative_sigma: float = 0.5,
    ) -> None:
        if not isinstance(panorama_camera, CylindricalCamera):
            raise InvalidInputError(
                f"panorama_camera must be a CylindricalCamera, got {type(panorama_camera).__name__}"
            )
        self.camera = panorama_camera
        self.vehicle_from_rig = check_transform(vehicle_from_rig, "vehicle_from_rig").copy()
        if ray_model is not None:
            if not hasattr(ray_model, "rays"):
                raise InvalidInputError("ray_model must have a rays(uv) method (e.g. a Stitcher)")
            if getattr(ray_model, "camera", panorama_camera) != panorama_camera:
                raise InvalidInputError(
                    "ray_model.camera differs from panorama_camera: pass the stitcher that "
                    "made these panoramas"
                )
        self.ray_model = ray_model
        w, h = panorama_camera.resolution_wh
        if valid_mask is None:
            mask = np.ones((h, w), bool)
        else:
            mask = np.asarray(valid_mask)
            if mask.shape != (h, w) or mask.dtype != bool:
                raise InvalidInputError(
                    f"valid_mask must be a ({h}, {w}) bool array, got {mask.shape} {mask.dtype}"
                )
        # per column: first invalid row below the horizon (h when none)
        below = np.arange(h)[:, None] > panorama_camera.cy
        blocked = below & ~mask
        self._floor_row = np.where(blocked.any(axis=0), np.argmax(blocked, axis=0), h)
        self.person_height_m = check_positive(person_height_m, "person_height_m")
        self.person_height_sigma_m = float(person_height_sigma_m)
        if not np.isfinite(self.person_height_sigma_m) or self.person_height_sigma_m < 0:
            raise InvalidInputError("person_height_sigma_m must be finite and >= 0")
        self.body_radius_m = float(body_radius_m)
        if not np.isfinite(self.body_radius_m) or self.body_radius_m < 0:
            raise InvalidInputError("body_radius_m must be finite and >= 0")
        self.pixel_sigma_px = check_positive(pixel_sigma_px, "pixel_sigma_px")
        self.feet_margin_px = float(feet_margin_px)
        self.max_distance_m = check_positive(max_distance_m, "max_distance_m")
        self.max_relative_sigma = check_positive(max_relative_sigma, "max_relative_sigma")

    # -- rays ----------------------------------------------------------------------------
    def rays_vehicle(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Panorama pixels (N, 2) → ray origins (N, 3) and unit directions (N, 3), vehicle."""
        if self.ray_model is not None:
            origins, dirs, _ = self.ray_model.rays(uv)
        else:
            dirs = self.camera.unproject(uv)
            origins = np.zeros_like(dirs)
        rot, t = self.vehicle_from_rig[:3, :3], self.vehicle_from_rig[:3, 3]
        return origins @ rot.T + t, dirs @ rot.T

    def _ground(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Person centre on the ground from the bottom-centre pixel: xy (N, 2), origin, ok."""
        o, d = self.rays_vehicle(uv)
        down = d[:, 2] < -1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(down, -o[:, 2] / d[:, 2], np.nan)
        ok = down & (s > 0) & (o[:, 2] > 0)
        foot = o[:, :2] + s[:, None] * d[:, :2]
        horiz = d[:, :2] / np.maximum(np.linalg.norm(d[:, :2], axis=1, keepdims=True), 1e-12)
        centre = foot + self.body_radius_m * horiz
        centre[~ok] = np.nan
        return centre, o, ok

    def _head(self, uv: np.ndarray, height_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre xy (N, 2) where the top ray meets the plane z = height_m, and ok (N,)."""
        o, d = self.rays_vehicle(uv)
        dz = d[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (height_m - o[:, 2]) / dz
        ok = (np.abs(dz) > 1e-9) & (s > 0)
        xy = o[:, :2] + s[:, None] * d[:, :2]
        xy[~ok] = np.nan
        return xy, ok

    def _height(self, uv_top: np.ndarray, centre_xy: np.ndarray) -> np.ndarray:
        """Height (N,) where the top ray meets the vertical plane through the centre."""
        o, d = self.rays_vehicle(uv_top)
        normal = centre_xy - o[:, :2]
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        denom = np.sum(normal * d[:, :2], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.sum(normal * (centre_xy - o[:, :2]), axis=1) / denom
        z = o[:, 2] + s * d[:, 2]
        return np.where((denom > 1e-9) & (s > 0), z, np.nan)

    # -- boxes ---------------------------------------------------------------------------
    def _feet_hidden(self, xyxy: np.ndarray) -> np.ndarray:
        w, h = self.camera.resolution_wh
        x1, x2, y2 = xyxy[:, 0], xyxy[:, 2], xyxy[:, 3]
        hidden = y2 + self.feet_margin_px >= h - 0.5
        centre = (x1 + x2) / 2
        quarter = (x2 - x1) / 4
        for frac in (-1.0, 0.0, 1.0):
            col = np.mod(np.rint(centre + frac * quarter).astype(np.int64), w)
            hidden |= y2 + self.feet_margin_px >= self._floor_row[col] - 0.5
        return hidden

    def localize(self, xyxy: object) -> dict[str, np.ndarray]:
        """The metric columns for boxes in panorama pixels.

        Parameters
        ----------
        xyxy : (N, 4) float pixels (x1, y1, x2, y2); x2 may exceed W (box wraps).

        Returns
        -------
        dict with the ``data`` columns listed in the class notes.
        """
        boxes = check_array(xyxy, "xyxy", (None, 4)).astype(np.float64)
        n = len(boxes)
        w, h = self.camera.resolution_wh
        x1, y1, x2, y2 = boxes.T
        inside = (
            (x1 >= -0.5 - 1e-6) & (x1 < w - 0.5) & (x2 >= x1) & (x2 - x1 <= w)
            & (y1 >= -0.5 - 1e-6) & (y2 <= h - 0.5 + 1e-6) & (y2 >= y1)
        )  # fmt: skip
        status = np.where(inside, STATUS_OK, STATUS_OUTSIDE).astype(np.int8)
        u = np.mod((x1 + x2) / 2, w)
        uv_bottom = np.stack([u, y2], axis=1)
        uv_top = np.stack([u, y1], axis=1)
        hidden = self._feet_hidden(boxes) & inside
        xy = np.full((n, 2), np.nan)
        height = np.full(n, np.nan)
        cov = np.full((n, 2, 2), np.nan)
        ok = np.zeros(n, bool)
        sig = self.pixel_sigma_px
        step = np.array([[0.5, 0.0], [0.0, 0.5]])
        visible = inside & ~hidden
        if visible.any():
            c, _, ok_v = self._ground(uv_bottom[visible])
            jac = np.zeros((len(c), 2, 2))
            ok_j = ok_v.copy()
            for k in range(2):
                cp, _, okp = self._ground(uv_bottom[visible] + step[k])
                cm, _, okm = self._ground(uv_bottom[visible] - step[k])
                jac[:, :, k] = (cp - cm) / (2 * step[k, k])
                ok_j &= okp & okm
            cv = sig**2 * jac @ jac.transpose(0, 2, 1)
            cv[~ok_j] = np.inf
            idx = np.nonzero(visible)[0]
            xy[idx], cov[idx], ok[idx] = c, cv, ok_v
            hgt = self._height(uv_top[visible], np.nan_to_num(c))
            height[idx] = np.where(ok_v, hgt, np.nan)
        if hidden.any():
            hp = self.person_height_m
            c, ok_h = self._head(uv_top[hidden], hp)
            jac = np.zeros((len(c), 2, 3))
            ok_j = ok_h.copy()
            for k in range(2):
                cp, okp = self._head(uv_top[hidden] + step[k], hp)
                cm, okm = self._head(uv_top[hidden] - step[k], hp)
                jac[:, :, k] = (cp - cm) / (2 * step[k, k])
                ok_j &= okp & okm
            dh = 0.01
            cp, okp = self._head(uv_top[hidden], hp + dh)
            cm, okm = self._head(uv_top[hidden], hp - dh)
            jac[:, :, 2] = (cp - cm) / (2 * dh)
            ok_j &= okp & okm
            scale = np.diag([sig**2, sig**2, self.person_height_sigma_m**2])
            cv = jac @ scale @ jac.transpose(0, 2, 1)
            cv[~ok_j] = np.inf
            # the hidden feet lie below the box's bottom ray: the person stands no farther
            # than where that ray meets the ground (plus the body radius)
            bound, origin, ok_b = self._ground(uv_bottom[hidden])
            reach = np.linalg.norm(bound - origin[:, :2], axis=1)
            rel = c - origin[:, :2]
            dist_h = np.linalg.norm(rel, axis=1)
            clamp = ok_h & ok_b & (dist_h > reach)
            c[clamp] = origin[clamp, :2] + rel[clamp] * (reach[clamp] / dist_h[clamp])[:, None]
            idx = np.nonzero(hidden)[0]
            xy[idx], cov[idx], ok[idx] = c, cv, ok_h
            height[idx] = np.where(ok_h, hp, np.nan)
        status[inside & ~ok] = STATUS_NO_GROUND
        dist = np.hypot(xy[:, 0], xy[:, 1])
        with np.errstate(invalid="ignore"):
            sigma = np.sqrt(np.trace(cov, axis1=1, axis2=2))
            far = ok & ~(dist <= self.max_distance_m)
            status[far] = STATUS_TOO_FAR
            unsure = ok & ~far & ~(sigma <= self.max_relative_sigma * dist)
        status[unsure] = STATUS_UNCERTAIN
        valid = status == STATUS_OK
        xy[~valid] = np.nan
        dist[~valid] = np.nan
        height[~valid] = np.nan
        sigma = np.where(valid, sigma, np.nan)
        cov[~valid] = np.nan
        return {
            "ground_xy_m": xy,
            "distance_m": dist,
            "heading_rad": np.where(valid, np.arctan2(xy[:, 1], xy[:, 0]), np.nan),
            "height_m": height,
            "fallback_height": hidden,
            "position_sigma_m": sigma,
            "position_cov_m2": cov,
            "valid": valid,
            "localization_status": status,
        }

    def update(self, detections: Detections) -> Detections:
        """Return ``detections`` with the metric columns added to ``data`` (see notes)."""
        if not isinstance(detections, Detections):
            raise InvalidInputError(
                f"update() takes thermokit.detect.Detections, got {type(detections).__name__}"
            )
        cols = self.localize(detections.xyxy)
        data = {k: v for k, v in detections.data.items() if k not in _DATA_KEYS}
        data.update(cols)
        return Detections(
            detections.xyxy,
            detections.confidence,
            detections.class_id,
            detections.tracker_id,
            data,
        )
