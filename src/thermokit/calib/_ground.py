"""The ground calibration of a sensor node: per camera, per ground plane, a homography.

:class:`GroundCalibration` maps undistorted pixels to site metres and back through the
homography of the plane whose image outline holds the pixel; it is what
:func:`~thermokit.calib.calibrate_ground` returns and what ``ground.yaml`` stores
(``docs/ground-calibration.md``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from thermokit._check import check_points
from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.calib._ground_homography import project_h
from thermokit.calib._ground_targets import project_points

FORMAT = "thermokit-ground-calibration"
SCHEMA_VERSION = 1
#: A site point within this height of a plane's surface is "on" it (site_to_image).
ON_PLANE_M = 0.3


def _inside(polygon: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N,) bool: ``uv`` inside (or on the edge of) the polygon (even-odd rule)."""
    x, y = uv[:, 0][:, None], uv[:, 1][:, None]
    x0, y0 = polygon[:, 0][None], polygon[:, 1][None]
    x1, y1 = np.roll(polygon[:, 0], -1)[None], np.roll(polygon[:, 1], -1)[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
    return np.asarray(cross.sum(axis=1) % 2 == 1)


@dataclass(frozen=True, eq=False)
class PlaneCalibration:
    """One ground plane seen by one camera.

    Attributes
    ----------
    name : the plane's name (``lot``, ``ramp``, ``pavement``)
    polygon_uv : (M, 2) float64, its outline in the undistorted image, pixels
    site_from_px : (3, 3) float64, undistorted pixels → site x, y metres
    height : (3,) float64, the plane's height model ``z = a·x + b·y + c`` (metres)
    point_id : (N,) str, the matched surveyed points
    xyz_m : (N, 3) float64, their surveyed site positions
    uv : (N, 2) float64, their detected blob centres, pixels
    ground_uv : (N, 2) float64, the same moved to the target's ground point (what the
        homography maps; equal to ``uv`` for flat marks up to a perspective shift)
    inlier : (N,) bool, used by the fit (RANSAC)
    residual_m : (N,) float64, fitted position − surveyed, metres (3D)
    loo_m : (N,) float64, leave-one-out error, metres (NaN for outliers or < 5 inliers)
    """

    name: str
    polygon_uv: np.ndarray
    site_from_px: np.ndarray
    height: np.ndarray
    point_id: np.ndarray
    xyz_m: np.ndarray
    uv: np.ndarray
    ground_uv: np.ndarray
    inlier: np.ndarray
    residual_m: np.ndarray
    loo_m: np.ndarray

    @property
    def points_used(self) -> int:
        return int(self.inlier.sum())

    @property
    def rms_m(self) -> float:
        r = self.residual_m[self.inlier]
        return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")

    @property
    def loo_median_m(self) -> float:
        v = self.loo_m[np.isfinite(self.loo_m)]
        return float(np.median(v)) if len(v) else float("nan")

    def z_at(self, xy: np.ndarray) -> np.ndarray:
        """The plane's height (N,) at site ``xy`` (N, 2), metres."""
        return xy @ self.height[:2] + self.height[2]

    def to_dict(self) -> dict[str, Any]:
        return {
            "polygon_uv": np.round(self.polygon_uv, 3).tolist(),
            "site_from_px": self.site_from_px.tolist(),
            "height": {"z_m": "a*x_m + b*y_m + c", "abc": self.height.tolist()},
            "points_used": self.points_used,
            "rms_m": self.rms_m,
            "loo_median_m": self.loo_median_m,
            "points": [
                {
                    "id": str(pid), "xyz_m": xyz.tolist(), "uv": uv.tolist(),
                    "ground_uv": g.tolist(), "inlier": bool(inl), "residual_m": float(r),
                    "loo_m": None if not np.isfinite(lo) else float(lo),
                }
                for pid, xyz, uv, g, inl, r, lo in zip(
                    self.point_id, self.xyz_m, self.uv, self.ground_uv, self.inlier,
                    self.residual_m, self.loo_m, strict=True,
                )
            ],
        }  # fmt: skip

    @classmethod
    def from_dict(cls, name: str, d: Mapping[str, Any]) -> PlaneCalibration:
        pts = d.get("points") or []
        return cls(
            name,
            np.asarray(d["polygon_uv"], float).reshape(-1, 2),
            np.asarray(d["site_from_px"], float).reshape(3, 3),
            np.asarray(d["height"]["abc"], float).reshape(3),
            np.array([str(p["id"]) for p in pts], dtype=object),
            np.asarray([p["xyz_m"] for p in pts], float).reshape(-1, 3),
            np.asarray([p["uv"] for p in pts], float).reshape(-1, 2),
            np.asarray([p["ground_uv"] for p in pts], float).reshape(-1, 2),
            np.array([bool(p["inlier"]) for p in pts], bool),
            np.array([float(p["residual_m"]) for p in pts], float),
            np.array([np.nan if p.get("loo_m") is None else p["loo_m"] for p in pts], float),
        )


@dataclass(frozen=True, eq=False)
class CameraGround:
    """One camera's ground calibration.

    Attributes
    ----------
    camera : the camera id
    K : (3, 3) float64, intrinsics of its undistorted image
    resolution_wh : (width, height) of the undistorted image
    planes : plane name → :class:`PlaneCalibration`, in the outlines' order (the first
        outline that holds a pixel decides its plane)
    cam_from_site : (4, 4) float64, the camera pose estimated from all planes' targets
    missing : ``(point id, why)`` for the surveyed points of this camera's kind not found
    """

    camera: str
    K: np.ndarray
    resolution_wh: tuple[int, int]
    planes: dict[str, PlaneCalibration]
    cam_from_site: np.ndarray
    missing: tuple[tuple[str, str], ...] = field(default=())


class GroundCalibration:
    """Undistorted pixels ↔ site metres through per-plane homographies, for several cameras.

    Build with :func:`~thermokit.calib.calibrate_ground` or :meth:`load`; combine cameras
    with :meth:`merged`.

    Parameters
    ----------
    cameras : the cameras' calibrations
    site_anchor : the site frame's WGS84 anchor (``lat_deg``, ``lon_deg``, ``alt_m``), if known
    """

    def __init__(
        self, cameras: Iterable[CameraGround], site_anchor: Mapping[str, float] | None = None
    ) -> None:
        self._cams: dict[str, CameraGround] = {}
        for c in cameras:
            if c.camera in self._cams:
                raise InvalidInputError(f"camera {c.camera!r} is given twice")
            self._cams[c.camera] = c
        self.site_anchor = None if site_anchor is None else dict(site_anchor)
        #: camera id → picture of its fit, when :func:`calibrate_ground` drew one
        self.pictures: dict[str, Path] = {}

    # -- queries ---------------------------------------------------------------------------
    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self._cams)

    def camera(self, camera: str) -> CameraGround:
        """One camera's calibration (planes, pose, missing targets)."""
        if camera not in self._cams:
            raise InvalidInputError(
                f"no ground calibration for camera {camera!r} (calibrated: "
                f"{', '.join(self._cams) or 'none'}): run thermokit calibrate ground --camera "
                f"{camera}"
            )
        return self._cams[camera]

    def planes(self, camera: str) -> tuple[str, ...]:
        """The camera's calibrated planes, in outline order."""
        return tuple(self.camera(camera).planes)

    def plane(self, camera: str, plane: str) -> PlaneCalibration:
        """One plane of one camera."""
        planes = self.camera(camera).planes
        if plane not in planes:
            raise InvalidInputError(
                f"camera {camera!r} has no calibrated plane {plane!r} (planes: {', '.join(planes)})"
            )
        return planes[plane]

    def homography(self, camera: str, plane: str) -> np.ndarray:
        """(3, 3) float64: undistorted pixels → the plane's site x, y metres (z: its model)."""
        return self.plane(camera, plane).site_from_px.copy()

    def loo_error_m(self, camera: str, plane: str) -> np.ndarray:
        """Leave-one-out errors (N,) float64, metres, of the plane's inlier points."""
        p = self.plane(camera, plane)
        return p.loo_m[p.inlier].copy()

    def image_to_site(self, camera: str, pts_px: object) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted pixels → site points on the plane whose outline holds each pixel.

        Parameters
        ----------
        camera : camera id
        pts_px : (N, 2) float64, undistorted ``uv`` pixels

        Returns
        -------
        xyz_m : (N, 3) float64, site metres; NaN rows for pixels on no plane
        plane : (N,) str, the plane's name or ``""``
        """
        uv = check_points(pts_px, "pts_px", 2)
        cam = self.camera(camera)
        xyz = np.full((len(uv), 3), np.nan)
        names = np.full(len(uv), "", dtype=object)
        todo = np.ones(len(uv), bool)
        for name, p in cam.planes.items():
            sel = todo & _inside(p.polygon_uv, uv)
            if not sel.any():
                continue
            xy = project_h(p.site_from_px, uv[sel])
            xyz[sel] = np.c_[xy, p.z_at(xy)]
            names[sel] = name
            todo &= ~sel
        return xyz, names.astype(str)

    def site_to_image(self, camera: str, xyz_m: object) -> np.ndarray:
        """Site points → undistorted pixels (e.g. an object's ROI in a camera that missed it).

        A point within :data:`ON_PLANE_M` of a calibrated plane's surface whose image falls in
        that plane's outline is mapped by that plane's inverse homography (the exact inverse
        of :meth:`image_to_site`); any other point (above the ground, off every outline) by the
        camera pose estimated from all targets.

        Parameters
        ----------
        xyz_m : (N, 3) float64, site metres

        Returns
        -------
        uv : (N, 2) float64, undistorted pixels (NaN behind the camera)
        """
        xyz = check_points(xyz_m, "xyz_m", 3)
        cam = self.camera(camera)
        uv = project_points(cam.K, cam.cam_from_site, xyz)
        done = np.zeros(len(xyz), bool)
        for p in cam.planes.values():
            on = ~done & (np.abs(xyz[:, 2] - p.z_at(xyz[:, :2])) <= ON_PLANE_M)
            if not on.any():
                continue
            q = project_h(np.linalg.inv(p.site_from_px), xyz[on, :2])
            ok = np.isfinite(q).all(axis=1) & _inside(p.polygon_uv, np.nan_to_num(q, nan=-1e9))
            idx = np.flatnonzero(on)[ok]
            uv[idx] = q[ok]
            done[idx] = True
        return uv

    # -- combine, files --------------------------------------------------------------------
    def merged(self, *others: GroundCalibration) -> GroundCalibration:
        """One calibration holding this one's cameras and the others' (ids must differ)."""
        cams = list(self._cams.values())
        anchor = self.site_anchor
        for o in others:
            cams += list(o._cams.values())
            anchor = anchor or o.site_anchor
        return GroundCalibration(cams, anchor)

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"format": FORMAT, "schema_version": SCHEMA_VERSION}
        if self.site_anchor is not None:
            doc["site_anchor"] = {k: float(v) for k, v in self.site_anchor.items()}
        doc["cameras"] = {
            cid: {
                "resolution_wh": list(c.resolution_wh),
                "K": c.K.tolist(),
                "cam_from_site": c.cam_from_site.tolist(),
                "planes": {n: p.to_dict() for n, p in c.planes.items()},
                "missing": [{"id": i, "why": w} for i, w in c.missing],
            }
            for cid, c in self._cams.items()
        }
        return doc

    def save(self, path: str | Path) -> Path:
        """Write ``ground.yaml`` (all cameras in one file; format in docs/ground-calibration.md)."""
        out = Path(path)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(
                "# thermokit ground calibration: undistorted pixels -> site metres per plane\n"
                + yaml.safe_dump(self.to_dict(), sort_keys=False, allow_unicode=True),
                encoding="utf-8",
            )
        except OSError as exc:
            raise ThermokitIOError(f"cannot write {out}: {exc}") from exc
        return out

    @classmethod
    def load(cls, path: str | Path) -> GroundCalibration:
        """Read a ``ground.yaml`` written by :meth:`save`."""
        p = Path(path)
        try:
            doc = yaml.safe_load(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ThermokitIOError(
                f"{p} is missing: write it with thermokit calibrate ground SURVEY -o {p.name}"
            ) from None
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise ThermokitIOError(f"cannot read {p}: {exc}") from exc
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ThermokitIOError(f"{p} is not a ground calibration (needs format: {FORMAT})")
        if int(doc.get("schema_version", 0)) > SCHEMA_VERSION:
            raise ThermokitIOError(
                f"{p} has schema_version {doc['schema_version']}, newer than this thermokit "
                f"reads ({SCHEMA_VERSION}): upgrade thermokit"
            )
        cams = []
        try:
            for cid, c in (doc.get("cameras") or {}).items():
                planes = {n: PlaneCalibration.from_dict(n, d) for n, d in c["planes"].items()}
                cams.append(
                    CameraGround(
                        str(cid), np.asarray(c["K"], float).reshape(3, 3),
                        (int(c["resolution_wh"][0]), int(c["resolution_wh"][1])), planes,
                        np.asarray(c["cam_from_site"], float).reshape(4, 4),
                        tuple((str(m["id"]), str(m["why"])) for m in c.get("missing") or []),
                    )
                )  # fmt: skip
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ThermokitIOError(f"{p} is malformed ({type(exc).__name__}: {exc})") from None
        if not cams:
            raise ThermokitIOError(f"{p} holds no camera")
        return cls(cams, doc.get("site_anchor"))
