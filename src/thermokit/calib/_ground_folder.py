"""``calibrate_ground``: a survey folder (or one image) and its files → :class:`GroundCalibration`.

Finds each camera's survey frame, calibration, the site anchor, reads ``points.csv`` and
``planes.yaml`` and runs :func:`~thermokit.calib.calibrate_camera_ground` per camera.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.calib._ground import GroundCalibration
from thermokit.calib._ground_calibrate import TargetModel, calibrate_camera_ground, undistort
from thermokit.calib._ground_survey import read_planes, read_points
from thermokit.camera import PinholeCamera, load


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
