"""``calibrate_ground``: survey images → targets → matches → per-plane homographies.

Per camera: undistort the survey image (``thermokit.camera`` maps), find the targets of the
camera's kind (buckets in thermal, marks in hdr / colour), split them by the installer's
plane outlines, match each plane's detections to its surveyed points (no order assumed),
fit one homography per plane, estimate the camera pose from all of them, move every blob
centre to its target's ground point with that pose (a bucket's blob is its silhouette, not
its base), refit, find the targets missed on the first pass, refit, and measure
leave-one-out errors in metres.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import (
    CalibrationError,
    InvalidInputError,
    PatternNotFoundError,
    ThermokitIOError,
)
from thermokit.calib._ground import CameraGround, GroundCalibration, PlaneCalibration
from thermokit.calib._ground_detect import TargetDetections, find_targets
from thermokit.calib._ground_homography import fit_height, fit_plane, loo_errors_m, project_h
from thermokit.calib._ground_match import assign_uv, match_plane, match_with_prior
from thermokit.calib._ground_survey import SitePoints, read_planes, read_points
from thermokit.calib._ground_targets import (
    pose_from_homography,
    project_points,
    refine_pose,
    target_offsets_px,
)
from thermokit.camera import PinholeCamera, load, undistortion_maps

TARGET_KIND = {"thermal": "bucket", "hdr": "mark", "color": "mark"}


@dataclass(frozen=True)
class TargetModel:
    """The targets' geometry (metres): buckets are vertical cylinders, marks flat discs."""

    bucket_radius_m: float = 0.15
    bucket_height_m: float = 0.3
    mark_size_m: float = 0.3

    def size_m(self, kind: str) -> tuple[float, float]:
        """Smallest / largest apparent extent of the camera kind's target, metres."""
        if kind == "thermal":
            d = 2 * self.bucket_radius_m
            return d, d + self.bucket_height_m
        return 0.35 * self.mark_size_m, self.mark_size_m


def undistort(image: np.ndarray, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """The undistorted image (same ``K`` and size) and its (H, W) bool valid mask."""
    arr = np.asarray(image)
    w, h = camera.resolution_wh
    if arr.shape[:2] != (h, w):
        raise InvalidInputError(
            f"the image is {arr.shape[1]}x{arr.shape[0]} but its calibration is {w}x{h}: pass "
            "the calibration of this camera (at this resolution)"
        )
    if camera.distortion.kind == "none":
        return arr, np.ones((h, w), bool)
    mx, my = undistortion_maps(camera)
    valid = mx >= 0
    src = arr.astype(np.float32) if arr.dtype.kind == "f" else arr
    out = cv2.remap(src, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out, valid


def _plane_matrix(cam_from_site: np.ndarray, height: np.ndarray) -> np.ndarray:
    """``[R·(1,0,a), R·(0,1,b), R·(0,0,c) + t]``: site x, y on ``z = ax + by + c`` → camera."""
    a_mat = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [height[0], height[1], height[2]]])
    m = cam_from_site[:3, :3] @ a_mat
    m[:, 2] += cam_from_site[:3, 3]
    return m


def _poly_distance(poly: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of points to a polygon, pixels (> 0 inside)."""
    contour = poly.astype(np.float32).reshape(-1, 1, 2)
    return np.array([cv2.pointPolygonTest(contour, (float(u), float(v)), True) for u, v in uv])


def _why_missing(
    pred: np.ndarray, wh: tuple[int, int], poly: np.ndarray, det: TargetDetections, gate: float
) -> str:
    if not np.all(np.isfinite(pred)):
        return "behind the camera"
    u, v = pred
    if not (0 <= u < wh[0] and 0 <= v < wh[1]):
        return f"outside the image (expected at {u:.0f}, {v:.0f} px)"
    if _poly_distance(poly, pred[None])[0] < -gate:
        return f"outside the plane's outline (expected at {u:.0f}, {v:.0f} px)"
    near = [r for r in det.rejected if np.hypot(r.uv[0] - u, r.uv[1] - v) <= max(gate, 8.0)]
    if near:
        return (
            f"not found at ({u:.0f}, {v:.0f}) px: a candidate there was rejected ({near[0].reason})"
        )
    return (
        f"not found at ({u:.0f}, {v:.0f}) px: nothing stands out there — check that the target "
        "is there, uncovered and (a bucket) hot, or remove it from points.csv"
    )


def calibrate_camera_ground(
    image: np.ndarray,
    kind: str,
    camera: PinholeCamera,
    points: SitePoints,
    polygons: Mapping[str, np.ndarray],
    *,
    camera_id: str = "camera",
    targets: TargetModel | None = None,
    range_m: tuple[float, float] = (4.0, 80.0),
    polarity: str = "bright",
    min_contrast: float | None = None,
    ransac_threshold_px: float = 2.0,
    rough_site_from_cam: np.ndarray | None = None,
    skip_bad_planes: bool = False,
    detections: TargetDetections | None = None,
) -> tuple[CameraGround, TargetDetections]:
    """Ground-calibrate one camera from one survey image (the work of :func:`calibrate_ground`).

    Parameters
    ----------
    image : the camera's survey image, as recorded (distorted): thermal (H, W) float °C,
        hdr (H, W) uint16, color (H, W, 3) uint8 RGB
    kind : ``thermal``, ``hdr`` or ``color`` (thermal cameras look for buckets, the others
        for marks; points of ``kind`` "" are candidates for both)
    camera : the camera's intrinsics + distortion (the undistorted image keeps its ``K``)
    points : the surveyed points (site metres)
    polygons : plane name → (M, 2) outline in the undistorted image, pixels
    targets : bucket / mark geometry
    range_m : nearest and farthest target distance (sets the detector's size gates)
    rough_site_from_cam : (4, 4) a rough camera pose in the site frame: matching starts
        from it (otherwise the search of :func:`~thermokit.calib._ground_match.match_plane`)
    skip_bad_planes : leave out a plane that cannot be calibrated instead of raising
    detections : skip the detector and use these (undistorted pixels)

    Returns
    -------
    (CameraGround, TargetDetections) — the calibration and what the detector found
    """
    if kind not in TARGET_KIND:
        raise InvalidInputError(f"kind must be thermal, hdr or color, got {kind!r}")
    tm = targets or TargetModel()
    k = camera.K
    wh = camera.resolution_wh
    if detections is None:
        undist, valid = undistort(image, camera)
        size = tm.size_m(kind)
        det = find_targets(
            undist, kind, focal_px=float(k[0, 0]), size_m=size, range_m=range_m,
            polarity=polarity, min_contrast=min_contrast, valid=valid,
            min_axis_ratio=0.35 if kind == "thermal" else 0.12,
        )  # fmt: skip
    else:
        det = detections
    want = TARGET_KIND[kind]
    noun = "bucket" if want == "bucket" else "mark"
    if len(det) == 0:
        reasons: dict[str, int] = {}
        for r in det.rejected:
            key = r.reason.split(" (")[0]
            reasons[key] = reasons.get(key, 0) + 1
        summary = ", ".join(f"{v} {k_}" for k_, v in reasons.items()) or "no candidate at all"
        raise PatternNotFoundError(
            f"no {noun} found in camera {camera_id!r} ({summary}): check that the {noun}s are "
            f"in view and stand out ({'hot' if want == 'bucket' else 'high-contrast paint'}), "
            "that --range covers their distances, or lower --min-contrast"
        )
    cand = points[(points.kind == want) | (points.kind == "")]
    if len(cand) == 0:
        raise CalibrationError(
            f"points.csv has no {want} point for camera {camera_id!r} (a {kind} camera): add "
            f"rows of kind {want}"
        )
    # matching radius: the blob's size, but a large blob (a warm box) gets no wider gate
    # than 1.5 × the typical target's
    gate = np.maximum(3.0, np.minimum(det.diameter_px, 1.5 * np.median(det.diameter_px)))
    if rough_site_from_cam is not None:
        rough_cam = np.linalg.inv(np.asarray(rough_site_from_cam, float))
    # -- 1. match per plane (flat targets) ---------------------------------------------------
    matches: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    heights: dict[str, np.ndarray] = {}
    problems: dict[str, str] = {}
    cands: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, poly in polygons.items():
        site_idx = np.flatnonzero((cand.plane == name) | (cand.plane == ""))
        named = np.flatnonzero(cand.plane == name)
        heights[name] = fit_height(cand.xyz_m[named]) if len(named) else np.zeros(3)
        det_idx = np.flatnonzero(_poly_distance(poly, det.uv) >= -gate)
        cands[name] = (det_idx, site_idx)
        if len(site_idx) < 4:
            problems[name] = (
                f"{len(site_idx)} surveyed {want} point(s) on it (needs ≥ 4 spread over the "
                "plane): survey more, or check the plane column of points.csv"
            )
            continue
        if len(det_idx) < 4:
            problems[name] = f"{len(det_idx)} {noun}(s) detected inside its outline (needs ≥ 4)"
            continue
        xy = cand.xyz_m[site_idx, :2]
        g: np.ndarray | None
        if rough_site_from_cam is not None:
            rough_g = k @ _plane_matrix(rough_cam, heights[name])
            pairs, g = match_with_prior(rough_g, xy, det.uv[det_idx], gate[det_idx])
        else:
            pairs, g = match_plane(det.uv[det_idx], gate[det_idx], xy, K=k, height=heights[name])
        if len(pairs) < 4 or g is None:
            problems[name] = (
                f"no consistent match of its {len(det_idx)} detections to its {len(site_idx)} "
                f"surveyed points (best: {len(pairs)} pairs)"
            )
            continue
        d_i, s_i = det_idx[pairs[:, 0]], site_idx[pairs[:, 1]]
        dist = np.linalg.norm(project_h(g, cand.xyz_m[s_i, :2]) - det.uv[d_i], axis=1) / gate[d_i]
        matches[name] = (d_i, s_i, dist)
    # a detection (or an unplaned point) claimed by two planes stays with the closer fit
    owner_d: dict[int, tuple[str, float]] = {}
    owner_s: dict[int, tuple[str, float]] = {}
    for name, (d_i, s_i, dist) in matches.items():
        for a, b, c in zip(d_i.tolist(), s_i.tolist(), dist.tolist(), strict=True):
            if a not in owner_d or c < owner_d[a][1]:
                owner_d[a] = (name, c)
            if b not in owner_s or c < owner_s[b][1]:
                owner_s[b] = (name, c)
    pairs_by_plane: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, (d_i, s_i, _) in matches.items():
        keep = np.array([owner_d[a][0] == name and owner_s[b][0] == name
                         for a, b in zip(d_i.tolist(), s_i.tolist(), strict=True)])  # fmt: skip
        pairs_by_plane[name] = (d_i[keep], s_i[keep])
    # -- 2. fit, pose, move blob centres to the ground points, refit -------------------------
    what = {n: f"camera {camera_id!r}, plane {n!r}" for n in polygons}
    fits: dict[str, Any] = {}

    def fit_all(ground_uv: dict[str, np.ndarray]) -> None:
        for name, (_d_i, s_i) in pairs_by_plane.items():
            if name in problems:
                continue
            try:
                fits[name] = fit_plane(
                    ground_uv[name], cand.xyz_m[s_i, :2],
                    ransac_threshold_px=ransac_threshold_px, what=what[name],
                )  # fmt: skip
            except CalibrationError as exc:
                problems[name] = str(exc).removeprefix(what[name] + ": ")
                fits.pop(name, None)

    ground = {n: det.uv[d] for n, (d, _) in pairs_by_plane.items()}
    fit_all(ground)
    if not fits:
        detail = "; ".join(f"{n}: {p}" for n, p in problems.items())
        raise CalibrationError(f"camera {camera_id!r}: no plane could be calibrated ({detail})")
    main = max(fits, key=lambda n: int(fits[n].inliers.sum()))
    pose = pose_from_homography(k, np.linalg.inv(fits[main].site_from_px), heights[main])

    def inlier_set(only: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The inlier targets of the planes that agree with the pose (or of one plane)."""
        xyz, uv = [], []
        for n, f in fits.items():
            if only is not None and n != only:
                continue
            _, s_i = pairs_by_plane[n]
            p_xyz, p_uv = cand.xyz_m[s_i][f.inliers], ground[n][f.inliers]
            if only is None and n != main:
                err = np.linalg.norm(project_points(k, pose, p_xyz) - p_uv, axis=1)
                if not np.median(err) <= 3.0 * ransac_threshold_px:
                    continue  # a plane whose match disagrees with the camera: not in the pose
            xyz.append(p_xyz)
            uv.append(p_uv)
        return np.concatenate(xyz), np.concatenate(uv)

    pose = refine_pose(k, pose, *inlier_set(main))
    # the other planes again, from the pose: one camera sees all planes, so a plane whose own
    # search found a wrong (or no) match is matched from the camera the main plane gave
    for name, (det_idx, site_idx) in cands.items():
        if name == main or len(site_idx) < 4 or len(det_idx) < 4:
            continue
        g_pose = k @ _plane_matrix(pose, heights[name])
        pr, _ = match_with_prior(g_pose, cand.xyz_m[site_idx, :2], det.uv[det_idx], gate[det_idx])
        old = len(pairs_by_plane.get(name, ((), ()))[0])
        if len(pr) >= 4 and len(pr) >= old - 1:
            pairs_by_plane[name] = (det_idx[pr[:, 0]], site_idx[pr[:, 1]])
            problems.pop(name, None)
            ground[name] = det.uv[pairs_by_plane[name][0]]
    plane_of = {n: np.tile(heights[n], (len(cand), 1)) for n in polygons}

    def offsets(name: str, s_i: np.ndarray) -> np.ndarray:
        return offsets_and_size(name, s_i)[0]

    def offsets_and_size(name: str, s_i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return target_offsets_px(
            k, pose, cand.xyz_m[s_i], cand.kind[s_i] if want == "mark" else
            np.full(len(s_i), "bucket", dtype=object), plane_of[name][s_i],
            bucket_radius_m=tm.bucket_radius_m, bucket_height_m=tm.bucket_height_m,
            mark_size_m=tm.mark_size_m,
        )  # fmt: skip

    for rnd in range(4):
        ground = {n: det.uv[d] - offsets(n, s) for n, (d, s) in pairs_by_plane.items()}
        fit_all(ground)
        if rnd == 2:  # -- 3. look again for the targets the first pass missed ---------------
            used = {int(a) for d, _ in pairs_by_plane.values() for a in d}
            for name, f in list(fits.items()):
                site_idx = np.flatnonzero((cand.plane == name) | (cand.plane == ""))
                claimed = {int(b) for n2, (_, s) in pairs_by_plane.items() if n2 != name
                           for b in s}  # fmt: skip
                site_idx = np.array([s for s in site_idx if s not in claimed], np.int64)
                free = np.array(
                    [j for j in np.flatnonzero(_poly_distance(polygons[name], det.uv) >= -gate)
                     if j not in used or j in set(pairs_by_plane[name][0].tolist())], np.int64
                )  # fmt: skip
                if len(site_idx) == 0 or len(free) == 0:
                    continue
                pred = project_h(np.linalg.inv(f.site_from_px), cand.xyz_m[site_idx, :2])
                off, exp_d = offsets_and_size(name, site_idx)
                ratio = det.diameter_px[free][None, :] / np.maximum(exp_d[:, None], 1.0)
                pr = assign_uv(pred + off, det.uv[free], gate[free],
                               allowed=(ratio > 0.5) & (ratio < 2.0))  # fmt: skip
                if len(pr) >= len(pairs_by_plane[name][0]):
                    pairs_by_plane[name] = (free[pr[:, 0]], site_idx[pr[:, 1]])
            ground = {n: det.uv[d] - offsets(n, s) for n, (d, s) in pairs_by_plane.items()}
            fit_all(ground)
        if not fits:
            break
        pose = refine_pose(k, pose, *inlier_set())
    bad = {n: p for n, p in problems.items() if n not in fits}
    if bad and not skip_bad_planes:
        n, p = next(iter(bad.items()))
        raise CalibrationError(
            f"camera {camera_id!r}, plane {n!r}: {p}; or pass skip_bad_planes=True "
            "(--skip-bad-planes) to calibrate the other planes without it"
        )
    if not fits:
        raise CalibrationError(f"camera {camera_id!r}: no plane could be calibrated ({bad})")
    # -- 4. errors, missing targets ------------------------------------------------------------
    planes: dict[str, PlaneCalibration] = {}
    missing: list[tuple[str, str]] = []
    for name in polygons:
        if name not in fits:
            for pid in cand.point_id[cand.plane == name]:
                missing.append((str(pid), f"plane {name!r} not calibrated: {bad.get(name, '')}"))
            continue
        f = fits[name]
        d_i, s_i = pairs_by_plane[name]
        g_uv = ground[name]
        xy = project_h(f.site_from_px, g_uv)
        hz = heights[name]
        fitted = np.c_[xy, xy @ hz[:2] + hz[2]]
        xyz = cand.xyz_m[s_i]
        loo = np.full(len(s_i), np.nan)
        loo[f.inliers] = loo_errors_m(g_uv[f.inliers], xyz[f.inliers, :2], xyz[f.inliers], hz)
        planes[name] = PlaneCalibration(
            name, np.asarray(polygons[name], float), f.site_from_px, hz,
            cand.point_id[s_i], xyz, det.uv[d_i], g_uv, f.inliers,
            np.linalg.norm(fitted - xyz, axis=1), loo,
        )  # fmt: skip
        for j in np.flatnonzero(~f.inliers):
            missing.append((
                str(cand.point_id[s_i[j]]),
                f"the blob matched at ({det.uv[d_i[j], 0]:.0f}, {det.uv[d_i[j], 1]:.0f}) px is "
                f"{planes[name].residual_m[j]:.2f} m off the plane's fit (an outlier, not used): "
                "check its surveyed position, or for another bright object beside it",
            ))  # fmt: skip
        matched = set(s_i.tolist())
        for s in np.flatnonzero(cand.plane == name):
            if s in matched:
                continue
            pred = project_h(np.linalg.inv(f.site_from_px), cand.xyz_m[s : s + 1, :2])[0]
            pred = pred + offsets(name, np.array([s]))[0]
            missing.append(
                (str(cand.point_id[s]), _why_missing(pred, wh, polygons[name], det,
                                                     float(np.median(gate))))
            )  # fmt: skip
    # keep the outlines' order; pose as refined
    return CameraGround(camera_id, k.copy(), wh, planes, pose, tuple(missing)), det


def _find_calibration(
    cid: str, survey: Path, rec: Any, calibration: Any, calibration_dir: Path | None
) -> PinholeCamera:
    if isinstance(calibration, PinholeCamera):
        return calibration
    if isinstance(calibration, Mapping):
        calibration = calibration.get(cid)
        if isinstance(calibration, PinholeCamera):
            return calibration
    cands: list[Path] = []
    if calibration is not None:
        cands.append(Path(calibration))
    else:
        if calibration_dir is not None:
            cands.append(Path(calibration_dir) / f"{cid}.yaml")
        ref = rec.config.get("calibration", {}).get(cid) if rec is not None else None
        if ref:
            cands.append(survey / ref)
        cands += [
            survey / "calibration" / f"{cid}.yaml",
            survey.parent / "calibration" / f"{cid}.yaml",
        ]
    for p in cands:
        if p.is_file():
            cam = load(p)
            if not isinstance(cam, PinholeCamera):
                raise ThermokitIOError(f"{p} is not a pinhole camera calibration")
            return cam
    raise ThermokitIOError(
        f"no calibration for camera {cid!r} (looked at {', '.join(str(p) for p in cands)}): "
        "pass --calibration-dir DIR holding CAMERA.yaml (thermokit calibrate intrinsics)"
    )


def _site_anchor(survey: Path, rec: Any) -> dict[str, float] | None:
    from thermokit.io import Recording

    if rec is not None and isinstance(rec.metadata.get("site_anchor"), dict):
        return dict(rec.metadata["site_anchor"])
    parent = survey.parent / "recording.yaml"
    if parent.is_file():
        try:
            meta = Recording.open(survey.parent).metadata
        except ThermokitIOError:
            return None
        if isinstance(meta.get("site_anchor"), dict):
            return dict(meta["site_anchor"])
    return None


def calibrate_ground(
    survey: str | Path,
    camera: str | Sequence[str] = "thermal",
    calibration: PinholeCamera | str | Path | Mapping[str, Any] | None = None,
    *,
    points: str | Path | None = None,
    planes: str | Path | None = None,
    calibration_dir: str | Path | None = None,
    kind: str | None = None,
    targets: TargetModel | None = None,
    range_m: tuple[float, float] = (4.0, 80.0),
    polarity: str = "bright",
    min_contrast: float | None = None,
    ransac_threshold_px: float = 2.0,
    rough_site_from_cam: np.ndarray | Mapping[str, np.ndarray] | None = None,
    skip_bad_planes: bool = False,
    picture_stem: str | Path | None = None,
) -> GroundCalibration:
    """Ground-plane calibration of one or more cameras from an installer's survey.

    Parameters
    ----------
    survey : a survey folder (a recording with one frame per camera, ``points.csv``,
        ``planes.yaml``) or one image file (then ``calibration``, ``points``, ``planes``
        and ``kind`` are needed)
    camera : camera id(s) to calibrate
    calibration : the camera's :class:`~thermokit.camera.PinholeCamera` or calibration YAML,
        or a mapping id → either; default: ``calibration_dir/<id>.yaml``, the survey
        recording's calibration reference, ``<survey>/calibration/<id>.yaml``,
        ``<survey>/../calibration/<id>.yaml``
    points, planes : default ``<survey>/points.csv``, ``<survey>/planes.yaml``
    kind : the image's kind for a single image (``thermal``, ``hdr``, ``color``)
    targets : bucket / mark geometry
    range_m : nearest / farthest target distance, metres
    rough_site_from_cam : a rough (4, 4) camera pose (or id → pose) to start matching from
    skip_bad_planes : leave out planes that cannot be calibrated instead of raising
    picture_stem : draw each camera's fit to ``<picture_stem>_<camera>.png``
        (listed in ``GroundCalibration.pictures``)

    Returns
    -------
    GroundCalibration

    Raises
    ------
    PatternNotFoundError
        No target found in a camera.
    CalibrationError
        A plane with < 4 matched or collinear points, a flipped homography, no match.
    ThermokitIOError
        Missing survey files or calibration.
    """
    from thermokit.io import Recording, read_image

    survey = Path(survey)
    cams = [camera] if isinstance(camera, str) else list(camera)
    folder = survey if survey.is_dir() else survey.parent
    rec = Recording.open(survey) if survey.is_dir() else None
    anchor = _site_anchor(folder, rec)
    pts = read_points(Path(points) if points else folder / "points.csv", anchor)
    polys = read_planes(Path(planes) if planes else folder / "planes.yaml")
    cal_dir = None if calibration_dir is None else Path(calibration_dir)
    out = []
    pictures: dict[str, Path] = {}
    for cid in cams:
        if cid not in polys:
            raise InvalidInputError(
                f"planes.yaml has no outlines for camera {cid!r} (it has: {', '.join(polys)}): "
                "draw the planes in this camera's undistorted image, or choose --camera"
            )
        model = _find_calibration(cid, folder, rec, calibration, cal_dir)
        if rec is not None:
            if cid not in rec.camera_ids:
                raise InvalidInputError(
                    f"the survey recording has no camera {cid!r} (cameras: "
                    f"{', '.join(rec.camera_ids)}): choose --camera"
                )
            ck = rec.kind(cid)
            frame = next(iter(rec.images(cid)), None)
            if frame is None:
                raise ThermokitIOError(f"the survey recording has no readable frame of {cid!r}")
            image = frame.image
        else:
            if kind is None:
                raise InvalidInputError(
                    "a single survey image needs its kind: --kind thermal|hdr|color"
                )
            ck = kind
            image = read_image(survey)
        prior = rough_site_from_cam
        if isinstance(prior, Mapping):
            prior = prior.get(cid)
        cg, det = calibrate_camera_ground(
            image, ck, model, pts, polys[cid], camera_id=cid, targets=targets, range_m=range_m,
            polarity=polarity, min_contrast=min_contrast,
            ransac_threshold_px=ransac_threshold_px, rough_site_from_cam=prior,
            skip_bad_planes=skip_bad_planes,
        )  # fmt: skip
        out.append(cg)
        if picture_stem is not None:
            from thermokit.calib._ground_plot import plot_ground_fit

            undist, _ = undistort(image, model)
            pictures[cid] = plot_ground_fit(cg, undist, ck, det, f"{picture_stem}_{cid}.png")
    result = GroundCalibration(out, anchor)
    result.pictures = pictures
    return result
