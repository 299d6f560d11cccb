"""Boxes in a 360° panorama → positions on the ground in metres (vehicle frame).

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

#: ``data["height_source"]`` codes: where the height behind a box's position came from.
HEIGHT_MEASURED = 0  # feet visible: measured (position from the ground plane)
HEIGHT_REMEMBERED = 1  # feet hidden: the height given per box (HeightMemory)
HEIGHT_PRIOR = 2  # feet hidden: person_height_m

#: Half-pixel steps of the central differences: centre, +u, −u, +v, −v.
_STEP = 0.5
_OFFSETS = np.array([[0.0, 0.0], [_STEP, 0.0], [-_STEP, 0.0], [0.0, _STEP], [0.0, -_STEP]])
#: Columns (in quarter box widths from the centre) whose floor decides whether feet are hidden.
_FEET_PROBES = np.array([-1.0, 0.0, 1.0])
#: The head plane must stay in front of the top ray within ± this height, metres.
_HEIGHT_STEP_M = 0.01

_DATA_KEYS = (
    "ground_xy_m",
    "distance_m",
    "heading_rad",
    "height_m",
    "fallback_height",
    "height_source",
    "position_sigma_m",
    "position_cov_m2",
    "valid",
    "localization_status",
)


class RayModel(Protocol):
    """How panorama pixels were formed: :class:`thermokit.pano.Stitcher` is one.

    A ray model whose rays change between panoramas (:class:`thermokit.pano.ProfileRayModel`:
    a per-column projection radius) also has ``fixed``, a ray model whose rays never change,
    and ``varying_columns``, (W,) bool or None: the columns where its rays currently differ
    from ``fixed``'s. The :class:`Localizer` caches ``fixed``'s rays and asks ``rays`` for
    the pixels in varying columns.
    """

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
    ``height_m`` (N,) metres, ``fallback_height`` (N,) bool (feet hidden), ``height_source``
    (N,) int8 (``HEIGHT_MEASURED`` feet visible, ``HEIGHT_REMEMBERED`` a height given per
    box, ``HEIGHT_PRIOR`` ``person_height_m``), ``position_sigma_m`` (N,)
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
        # the rays the lattice table caches: a changing ray model's fixed part
        self._table_model = getattr(ray_model, "fixed", ray_model)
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
        # Rays of the half-pixel lattice (detector boxes have pixel-edge corners, so box
        # centres and the ±half-pixel steps of the Jacobians fall on it), rig frame, filled
        # one lattice column at a time on first use: (2W, 2H + 3, 6) origin + direction.
        self._ray_table: np.ndarray | None = None
        self._column_ready = np.zeros(2 * w, bool)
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

    def _rays_cached(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`rays_vehicle`, from the half-pixel lattice table when every pixel is on it.

        Pixels in the ray model's ``varying_columns`` (a seam profile is active there) are
        not cached: their rays come from :meth:`rays_vehicle`.
        """
        w, h = self.camera.resolution_wh
        twice = 2.0 * uv
        node = np.rint(twice)
        iv = node[:, 1].astype(np.int64) + 2
        if (
            np.abs(twice - node).max(initial=0.0) > 1e-9
            or iv.min(initial=0) < 0
            or iv.max(initial=0) > 2 * h + 2
        ):
            return self.rays_vehicle(uv)
        iu = np.mod(node[:, 0].astype(np.int64), 2 * w)
        missing = ~self._column_ready[iu]
        if missing.any():
            self._fill_columns(np.unique(iu[missing]))
        table = self._ray_table[iu, iv]  # type: ignore[index]
        rot, t = self.vehicle_from_rig[:3, :3], self.vehicle_from_rig[:3, 3]
        origins, dirs = table[:, :3] @ rot.T + t, table[:, 3:] @ rot.T
        varying = getattr(self.ray_model, "varying_columns", None)
        if varying is not None:
            live = varying[np.mod(np.rint(uv[:, 0]).astype(np.int64), w)]  # the rays' column
            if live.any():
                origins[live], dirs[live] = self.rays_vehicle(uv[live])
        return origins, dirs

    def _fill_columns(self, columns: np.ndarray) -> None:
        w, h = self.camera.resolution_wh
        rows = 2 * h + 3
        if self._ray_table is None:
            self._ray_table = np.empty((2 * w, rows, 6))
        u = np.repeat(columns / 2.0, rows)
        v = np.tile((np.arange(rows) - 2) / 2.0, len(columns))
        uv = np.stack([u, v], axis=1)
        if self._table_model is not None:
            origins, dirs, _ = self._table_model.rays(uv)
        else:
            dirs = self.camera.unproject(uv)
            origins = np.zeros_like(dirs)
        self._ray_table[columns] = np.concatenate([origins, dirs], axis=1).reshape(-1, rows, 6)
        self._column_ready[columns] = True

    # -- boxes ---------------------------------------------------------------------------
    def _feet_hidden(self, xyxy: np.ndarray) -> np.ndarray:
        """(N,) bool: the box's bottom touches the panorama's lower edge or an occluder."""
        w, h = self.camera.resolution_wh
        x1, x2, y2 = xyxy[:, 0], xyxy[:, 2], xyxy[:, 3]
        bottom = y2 + self.feet_margin_px + 0.5
        centre = (x1 + x2) / 2
        cols = centre[:, None] + _FEET_PROBES[None, :] * ((x2 - x1) / 4)[:, None]
        cols = np.mod(np.rint(cols).astype(np.int64), w)
        floor = self._floor_row[cols].min(axis=1)
        return (bottom >= h) | (bottom >= floor)

    def localize(
        self,
        xyxy: object,
        *,
        height_m: object | None = None,
        height_sigma_m: object | None = None,
        feet_hidden: object | None = None,
    ) -> dict[str, np.ndarray]:
        """The metric columns for boxes in panorama pixels.

        Parameters
        ----------
        xyxy : (N, 4) float pixels (x1, y1, x2, y2); x2 may exceed W (box wraps).
        height_m : (N,) float, metres, optional
            A known height per box (e.g. remembered from earlier frames where the person's
            feet were visible, :class:`HeightMemory`), used instead of ``person_height_m``
            when the feet are hidden; NaN = not known (the prior is used). Boxes whose feet
            are visible are localised on the ground as always.
        height_sigma_m : (N,) float, metres, optional
            1σ of ``height_m`` (required with it; finite and ≥ 0 where ``height_m`` is given).
        feet_hidden : (N,) bool, optional
            Boxes known to have their feet hidden by something the valid mask does not know
            (another object, another person: :class:`HeightMemory` tells from the box's
            width); added to the boxes whose bottom touches the mask.

        Returns
        -------
        dict with the ``data`` columns listed in the class notes.

        Raises
        ------
        InvalidInputError
            ``xyxy`` not (N, 4) finite; ``height_m`` / ``height_sigma_m`` not (N,), a given
            height not positive, or its σ missing, NaN or negative.
        """
        boxes = check_array(xyxy, "xyxy", (None, 4)).astype(np.float64)
        n = len(boxes)
        assumed, assumed_sigma, given = self._assumed_heights(n, height_m, height_sigma_m)
        w, h = self.camera.resolution_wh
        x1, y1, x2, y2 = boxes.T
        inside = (
            (x1 >= -0.5 - 1e-6) & (x1 < w - 0.5) & (x2 >= x1) & (x2 - x1 <= w)
            & (y1 >= -0.5 - 1e-6) & (y2 <= h - 0.5 + 1e-6) & (y2 >= y1)
        )  # fmt: skip
        status = np.where(inside, STATUS_OK, STATUS_OUTSIDE).astype(np.int8)
        hidden = self._feet_hidden(boxes)
        if feet_hidden is not None:
            extra = np.asarray(feet_hidden)
            if extra.shape != (n,) or extra.dtype != bool:
                raise InvalidInputError(
                    f"feet_hidden must be a ({n},) bool array, got {extra.shape} {extra.dtype}"
                )
            hidden = hidden | extra
        hidden &= inside
        xy = np.full((n, 2), np.nan)
        height = np.full(n, np.nan)
        cov = np.full((n, 2, 2), np.nan)
        ok = np.zeros(n, bool)
        idx = np.flatnonzero(inside)
        if len(idx):
            xy[idx], height[idx], cov[idx], ok[idx] = self._solve(
                boxes[idx], hidden[idx], assumed[idx], assumed_sigma[idx]
            )
        status[inside & ~ok] = STATUS_NO_GROUND
        dist = np.hypot(xy[:, 0], xy[:, 1])
        with np.errstate(invalid="ignore"):
            sigma = np.sqrt(cov[:, 0, 0] + cov[:, 1, 1])
            far = ok & ~(dist <= self.max_distance_m)
            status[far] = STATUS_TOO_FAR
            unsure = ok & ~far & ~(sigma <= self.max_relative_sigma * dist)
        status[unsure] = STATUS_UNCERTAIN
        valid = status == STATUS_OK
        invalid = ~valid
        xy[invalid] = np.nan
        dist[invalid] = np.nan
        height[invalid] = np.nan
        sigma[invalid] = np.nan
        cov[invalid] = np.nan
        source = np.where(hidden, np.where(given, HEIGHT_REMEMBERED, HEIGHT_PRIOR), HEIGHT_MEASURED)
        return {
            "ground_xy_m": xy,
            "distance_m": dist,
            "heading_rad": np.where(valid, np.arctan2(xy[:, 1], xy[:, 0]), np.nan),
            "height_m": height,
            "fallback_height": hidden,
            "height_source": source.astype(np.int8),
            "position_sigma_m": sigma,
            "position_cov_m2": cov,
            "valid": valid,
            "localization_status": status,
        }

    def _assumed_heights(
        self, n: int, height_m: object | None, height_sigma_m: object | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per box: head-plane height, its σ and whether it was given (not the prior)."""
        prior = np.full(n, self.person_height_m)
        prior_sigma = np.full(n, self.person_height_sigma_m)
        if height_m is None:
            if height_sigma_m is not None:
                raise InvalidInputError("height_sigma_m was given without height_m: pass both")
            return prior, prior_sigma, np.zeros(n, bool)
        hm = check_array(height_m, "height_m", (n,), finite=False)
        if height_sigma_m is None:
            raise InvalidInputError(
                "height_m needs height_sigma_m (1σ per box, metres): pass both, e.g. "
                "HeightMemory's estimate and its spread"
            )
        hs = check_array(height_sigma_m, "height_sigma_m", (n,), finite=False)
        given = ~np.isnan(hm)
        with np.errstate(invalid="ignore"):
            bad_h = given & ~((hm > 0) & np.isfinite(hm))
            bad_s = given & ~(np.isfinite(hs) & (hs >= 0))
        if bad_h.any():
            raise InvalidInputError(
                f"height_m has {int(bad_h.sum())} value(s) that are not positive and finite: "
                "give a height in metres, or NaN to use person_height_m"
            )
        if bad_s.any():
            raise InvalidInputError(
                f"height_sigma_m is NaN, infinite or negative for {int(bad_s.sum())} given "
                "height(s): give a finite 1σ >= 0 in metres, or NaN height_m to use the prior"
            )
        return np.where(given, hm, prior), np.where(given, hs, prior_sigma), given

    def _solve(
        self, boxes: np.ndarray, hidden: np.ndarray, assumed: np.ndarray, assumed_sigma: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Boxes inside the panorama → centre xy (M, 2), height (M,), cov (M, 2, 2), ok (M,).

        All rays in one call: the bottom-centre and top-centre pixels and their ±half-pixel
        neighbours (the pixel Jacobians by central differences).
        """
        m = len(boxes)
        w = self.camera.width
        u = np.mod((boxes[:, 0] + boxes[:, 2]) / 2, w)
        base = np.empty((2, m, 1, 2))
        base[0, :, 0, 0] = base[1, :, 0, 0] = u
        base[0, :, 0, 1] = boxes[:, 3]
        base[1, :, 0, 1] = boxes[:, 1]
        o, d = self._rays_cached((base + _OFFSETS).reshape(-1, 2))
        o = o.reshape(2, m, 5, 3)
        d = d.reshape(2, m, 5, 3)
        sig2 = self.pixel_sigma_px**2
        with np.errstate(divide="ignore", invalid="ignore"):
            # feet visible: the bottom rays meet the ground (the person's nearest foot point)
            ob, db = o[0], d[0]
            down = db[..., 2] < -1e-9
            s = -ob[..., 2] / db[..., 2]
            ok_g = down & (s > 0) & (ob[..., 2] > 0)
            horiz = (
                db[..., :2]
                / np.maximum(np.sqrt(db[..., 0] ** 2 + db[..., 1] ** 2), 1e-12)[..., None]
            )
            ground = ob[..., :2] + s[..., None] * db[..., :2] + self.body_radius_m * horiz
            ground[~ok_g] = np.nan
            centre = ground[:, 0]
            jac = np.stack([ground[:, 1] - ground[:, 2], ground[:, 3] - ground[:, 4]], axis=2) / (
                2 * _STEP
            )  # (M, 2, 2): d centre / d (u, v)
            cov_v = sig2 * (jac @ jac.transpose(0, 2, 1))
            cov_v[~ok_g.all(axis=1)] = np.inf
            ok_v = ok_g[:, 0]
            # height: the top-centre ray meets the vertical plane through the centre
            ot, dt = o[1, :, 0], d[1, :, 0]
            c0 = np.where(ok_v[:, None], centre, 0.0)
            normal = c0 - ot[:, :2]
            normal /= np.maximum(np.sqrt(normal[:, 0] ** 2 + normal[:, 1] ** 2), 1e-12)[:, None]
            denom = np.sum(normal * dt[:, :2], axis=1)
            st = np.sum(normal * (c0 - ot[:, :2]), axis=1) / denom
            hgt = np.where((denom > 1e-9) & (st > 0) & ok_v, ot[:, 2] + st * dt[:, 2], np.nan)
            # feet hidden: the top rays meet the plane z = assumed height
            otz, dtz = o[1, ..., 2], d[1, ..., 2]
            sh = (assumed[:, None] - otz) / dtz
            ok_h = (np.abs(dtz) > 1e-9) & (sh > 0)
            head = o[1, ..., :2] + sh[..., None] * d[1, ..., :2]
            head[~ok_h] = np.nan
            jac_h = np.empty((m, 2, 3))
            jac_h[:, :, 0] = (head[:, 1] - head[:, 2]) / (2 * _STEP)
            jac_h[:, :, 1] = (head[:, 3] - head[:, 4]) / (2 * _STEP)
            jac_h[:, :, 2] = d[1, :, 0, :2] / dtz[:, :1]  # the head plane is linear in height
            ok_hj = ok_h.all(axis=1)
            for dh in (-_HEIGHT_STEP_M, _HEIGHT_STEP_M):  # the plane stays in front of the ray
                ok_hj &= (assumed + dh - otz[:, 0]) / dtz[:, 0] > 0
            scale = np.stack([np.full(m, sig2), np.full(m, sig2), assumed_sigma**2], axis=1)
            cov_h = (jac_h * scale[:, None, :]) @ jac_h.transpose(0, 2, 1)
            cov_h[~ok_hj] = np.inf
            c_h = head[:, 0]
            # the hidden feet lie below the box's bottom ray: the person stands no farther
            # than where that ray meets the ground (plus the body radius)
            origin = ob[:, 0, :2]
            reach = np.hypot(centre[:, 0] - origin[:, 0], centre[:, 1] - origin[:, 1])
            rel = c_h - origin
            dist_h = np.hypot(rel[:, 0], rel[:, 1])
            clamp = ok_h[:, 0] & ok_v & (dist_h > reach)
            c_h[clamp] = origin[clamp] + rel[clamp] * (reach[clamp] / dist_h[clamp])[:, None]
        hid = hidden[:, None]
        xy = np.where(hid, c_h, centre)
        cov = np.where(hid[:, :, None], cov_h, cov_v)
        ok = np.where(hidden, ok_h[:, 0], ok_v)
        height = np.where(hidden, np.where(ok, assumed, np.nan), hgt)
        return xy, height, cov, ok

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
