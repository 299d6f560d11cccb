"""What a node finds in a recording: calibrations, ground calibration, site anchor, survey.

Everything comes from the recording (never from ``groundtruth/``, which is truth for scoring):
``calibration/<cam>.yaml`` (intrinsics, distortion, ``tca_scale``), ``survey/`` (the
installer's session: one frame per camera, ``points.csv``, ``planes.yaml``),
``recording.yaml`` ``metadata.site_anchor``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera import PinholeCamera, load
from thermokit.fusion import SiteAnchor
from thermokit.io import ImageFrame, Recording
from thermokit.node._config import ConfigError, NodeConfig
from thermokit.node._steps import GroundMapping


def _resolve(cfg: NodeConfig, folder: Path | None, rel: str, what: str) -> Path:
    p = Path(rel)
    if p.is_absolute():
        return p
    if folder is not None:
        return folder / p
    if cfg.path is not None:
        return cfg.path.parent / p
    raise ConfigError(f"{what} {rel!r} is relative but there is no recording folder to resolve it")


def camera_kind(cfg: NodeConfig, camera: str, folder: Path | None) -> str:
    """The camera's kind: the config's ``kind``, else the recording's."""
    entry = cfg.cameras.get(camera)
    if entry is None:
        raise ConfigError(
            f"camera {camera!r} is not configured (cameras: {', '.join(cfg.cameras)}): add it "
            "under cameras: in the node config"
        )
    if entry.get("kind"):
        return str(entry["kind"])
    if folder is not None and (folder / "recording.yaml").is_file():
        rec = Recording.open(folder)
        if camera in rec.camera_ids:
            return rec.kind(camera)
        raise ConfigError(
            f"camera {camera!r} of the node config is not in the recording {folder} "
            f"(cameras: {', '.join(rec.camera_ids)}): remove it from cameras: or fix its name"
        )
    raise ConfigError(f"cameras.{camera}.kind is needed without a recording (thermal, hdr, color)")


def camera_model(
    cfg: NodeConfig, camera: str, folder: Path | None
) -> tuple[PinholeCamera, dict[str, float] | None, Path]:
    """The camera's calibrated model, its ``tca_scale`` (or None) and the file it came from."""
    rel = cfg.cameras[camera].get("calibration") or f"calibration/{camera}.yaml"
    path = _resolve(cfg, folder, rel, f"cameras.{camera}.calibration")
    if not path.is_file():
        raise ThermokitIOError(
            f"no calibration for camera {camera!r}: {path} does not exist; put the lab "
            f"calibration in <recording>/calibration/{camera}.yaml or set "
            f"cameras.{camera}.calibration in the node config"
        )
    model = load(path)
    if not isinstance(model, PinholeCamera):
        raise ThermokitIOError(f"{path} is not a single pinhole camera calibration")
    from thermokit.camera._io import _read_yaml  # the OpenCV-flavoured YAML reader

    doc = _read_yaml(path)
    tca = doc.get("tca_scale") if isinstance(doc, Mapping) else None
    tca_scale = None
    if isinstance(tca, Mapping):
        tca_scale = {str(k): float(v) for k, v in tca.items()}
    return model, tca_scale, path


def site_anchor(cfg: NodeConfig, folder: Path | None) -> SiteAnchor | None:
    """The site anchor from the config, or the recording's ``metadata.site_anchor``."""
    if isinstance(cfg.anchor, Mapping):
        return SiteAnchor.from_dict(cfg.anchor, "site.anchor")
    if folder is None or not (folder / "recording.yaml").is_file():
        return None
    meta = Recording.open(folder).metadata
    doc = meta.get("site_anchor")
    if doc is None:
        return None
    return SiteAnchor.from_dict(doc, f"{folder}/recording.yaml metadata.site_anchor")


def survey_folder(cfg: NodeConfig, folder: Path | None) -> Path | None:
    """The survey folder when the config calibrates the ground from one."""
    if "survey" not in cfg.ground:
        return None
    return _resolve(cfg, folder, cfg.ground["survey"], "ground.survey")


def plane_polygons(cfg: NodeConfig, camera: str, folder: Path | None) -> dict[str, np.ndarray]:
    """Plane outlines of ``camera`` (undistorted full-size pixels) from ``survey/planes.yaml``."""
    survey = survey_folder(cfg, folder)
    if survey is None or not (survey / "planes.yaml").is_file():
        return {}
    doc = yaml.safe_load((survey / "planes.yaml").read_text()) or {}
    cams = doc.get("cameras", {}) if isinstance(doc, Mapping) else {}
    planes = cams.get(camera, {}) if isinstance(cams, Mapping) else {}
    out = {}
    for name, poly in (planes or {}).items():
        arr = np.asarray(poly, float)
        if arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 3:
            out[str(name)] = arr
    return out


def plane_mask(
    polygons: Mapping[str, np.ndarray], wh: tuple[int, int], scale: float
) -> np.ndarray | None:
    """(H, W) bool at the working size: inside any plane outline (None without outlines)."""
    if not polygons:
        return None
    mask = np.zeros((wh[1], wh[0]), np.uint8)
    for poly in polygons.values():
        pts = np.round((poly + 0.5) * scale - 0.5).astype(np.int32)
        cv2.fillPoly(mask, [pts], 1)
    return mask.astype(bool) if mask.any() else None


def survey_frame(cfg: NodeConfig, camera: str, folder: Path | None) -> ImageFrame | None:
    """The survey's frame of ``camera`` (primes the stabiliser), or None."""
    survey = survey_folder(cfg, folder)
    if survey is None or not (survey / "recording.yaml").is_file():
        return None
    rec = Recording.open(survey)
    if camera not in rec.camera_ids:
        return None
    return next(iter(rec.images(camera)), None)


def load_ground(
    cfg: NodeConfig, folder: Path | None, cameras: list[str]
) -> dict[str, GroundMapping]:
    """The ground calibration per camera: from ``ground.file`` or calibrated from the survey.

    Raises
    ------
    ThermokitIOError
        No survey folder / no ground file.
    ConfigError, CalibrationError
        What ``thermokit.calib.calibrate_ground`` raises (a plane with too few points …).
    """
    try:
        from thermokit.calib import GroundCalibration, calibrate_ground
    except ImportError as exc:  # pragma: no cover - until the ground calibration lands
        raise ThermokitIOError(
            "this thermokit has no ground calibration (thermokit.calib.calibrate_ground): "
            "update thermokit, or build the chain with ground= a mapping"
        ) from exc
    if "file" in cfg.ground:
        path = _resolve(cfg, folder, cfg.ground["file"], "ground.file")
        if not path.is_file():
            raise ThermokitIOError(
                f"ground calibration {path} not found: run `thermokit calibrate ground` and "
                "point ground.file at its output, or use ground: {survey: survey}"
            )
        gc: Any = GroundCalibration.load(path)
        missing = [c for c in cameras if c not in gc.cameras]
        if missing:
            raise ConfigError(
                f"ground calibration {path} has no camera {missing} (it has {list(gc.cameras)}): "
                "calibrate those cameras too, or remove them from cameras:"
            )
        return {c: gc for c in cameras}
    survey = survey_folder(cfg, folder)
    assert survey is not None
    if not survey.is_dir():
        raise ThermokitIOError(
            f"no survey at {survey}: the node calibrates the ground from the installer's survey "
            "session (<recording>/survey/); record one, or set ground: {file: ground.yaml} "
            "to a saved ground calibration"
        )
    models = {cam: camera_model(cfg, cam, folder)[0] for cam in cameras}
    gc = calibrate_ground(
        survey, camera=list(cameras), calibration=models, skip_bad_planes=cfg.skip_bad_planes
    )
    return {cam: gc for cam in cameras}


def check_ground(ground: Mapping[str, Any], cameras: list[str]) -> None:
    """Every camera has a mapping with ``image_to_site`` and ``site_to_image``."""
    for cam in cameras:
        g = ground.get(cam)
        if g is None or not hasattr(g, "image_to_site") or not hasattr(g, "site_to_image"):
            raise InvalidInputError(
                f"camera {cam!r} has no ground calibration (image_to_site / site_to_image): "
                "calibrate it (thermokit calibrate ground) or leave it out of cameras:"
            )
