"""Calibration files: thermokit YAML (readable by ``cv2.FileStorage``), OpenCV's and ROS's.

A thermokit file starts with ``%YAML:1.0`` and uses the key names of OpenCV's calibration
sample (``camera_matrix``, ``distortion_coefficients``, ``image_width``, ``image_height``) plus
``distortion_model``, ``camera_model``, ``kind`` and ``schema_version``. Rig files list the
cameras, each with ``rig_from_cam``. Transform files (e.g. registration) hold one named
``dst_from_src`` matrix. See ``docs/calibration-files.md``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.camera._cylindrical import CylindricalCamera
from thermokit.camera._pinhole import PinholeCamera, make_distortion
from thermokit.camera._rig import Rig
from thermokit.geometry import check_transform

SCHEMA_VERSION = 1
#: keys of a camera file that an extra matrix may not take
_RESERVED_KEYS = frozenset({"camera_matrix", "distortion_coefficients", "distortion_model",
                            "camera_model", "image_width", "image_height", "rig_from_cam",
                            "metadata", "cameras", "kind", "camera_id",
                            "schema_version"})  # fmt: skip
_ROS_FROM_MODEL = {4: "plumb_bob", 5: "plumb_bob", 8: "rational_polynomial"}
_MODEL_FROM_ROS = {
    "plumb_bob": "radtan",
    "rational_polynomial": "radtan",
    "equidistant": "fisheye",
    "fisheye": "fisheye",
    "radtan": "radtan",
    "none": "none",
}


# ----------------------------------------------------------------------------- reading
class _Loader(yaml.SafeLoader):
    """PyYAML loader that understands OpenCV's ``!!opencv-matrix`` tag."""


def _opencv_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> np.ndarray:
    m = loader.construct_mapping(node, deep=True)
    return _matrix_from_mapping(m, "opencv-matrix")


_Loader.add_constructor("tag:yaml.org,2002:opencv-matrix", _opencv_matrix)


def _matrix_from_mapping(m: Mapping[str, Any], key: str) -> np.ndarray:
    try:
        rows, cols = int(m["rows"]), int(m["cols"])
        data = np.array([float(v) for v in m["data"]], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise ThermokitIOError(
            f"'{key}' is not a matrix (needs rows, cols and numeric data): {exc}"
        ) from exc
    if rows * cols == 0 or len(data) % (rows * cols):
        raise ThermokitIOError(f"'{key}' has {len(data)} values for a {rows}×{cols} matrix")
    ch = len(data) // (rows * cols)
    return data.reshape(rows, cols) if ch == 1 else data.reshape(rows, cols, ch)


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ThermokitIOError(f"calibration file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ThermokitIOError(f"cannot read calibration file {path}: {exc}") from exc
    if text.startswith("%YAML:"):  # OpenCV's directive is not YAML 1.1
        text = text.split("\n", 1)[1] if "\n" in text else ""
    try:
        doc = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        raise ThermokitIOError(f"calibration file {path} is not valid YAML: {exc}") from exc
    except ThermokitIOError as exc:
        raise ThermokitIOError(f"calibration file {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise ThermokitIOError(
            f"calibration file {path} holds no key/value mapping: is it a calibration file?"
        )
    return doc


def _get(doc: Mapping[str, Any], *keys: str, where: str) -> Any:
    for k in keys:
        if k in doc:
            return doc[k]
    raise ThermokitIOError(
        f"{where} lacks '{keys[0]}' (a thermokit/OpenCV/ROS calibration file has camera_matrix, "
        "distortion_coefficients, image_width, image_height)"
    )


def _as_matrix(value: Any, key: str) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, Mapping):
        return _matrix_from_mapping(value, key)
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ThermokitIOError(f"'{key}' is not numeric: {exc}") from exc


def _camera_from_doc(doc: Mapping[str, Any], where: str) -> PinholeCamera | CylindricalCamera:
    try:
        width = int(_get(doc, "image_width", where=where))
        height = int(_get(doc, "image_height", where=where))
    except (TypeError, ValueError) as exc:
        raise ThermokitIOError(f"{where}: image_width/image_height must be integers") from exc
    model = str(doc.get("camera_model", "pinhole"))
    try:
        if model == "cylindrical":
            return CylindricalCamera(
                (width, height),
                focal_px=float(_get(doc, "focal_px", where=where)),
                cy=float(_get(doc, "cy", where=where)),
                azimuth_origin_rad=float(_get(doc, "azimuth_origin_rad", where=where)),
            )
        if model != "pinhole":
            raise ThermokitIOError(
                f"{where}: unknown camera_model {model!r} (expected pinhole or cylindrical)"
            )
        k = _as_matrix(_get(doc, "camera_matrix", "Camera_Matrix", where=where), "camera_matrix")
        if "distortion_coefficients" in doc or "Distortion_Coefficients" in doc:
            raw = _get(doc, "distortion_coefficients", "Distortion_Coefficients", where=where)
            dist = np.ravel(_as_matrix(raw, "distortion_coefficients"))
        else:
            dist = np.zeros(0)
        if "distortion_model" in doc:
            name = str(doc["distortion_model"])
            if name not in _MODEL_FROM_ROS:
                raise ThermokitIOError(
                    f"{where}: unknown distortion_model {name!r} "
                    f"(known: {', '.join(sorted(_MODEL_FROM_ROS))})"
                )
            kind = _MODEL_FROM_ROS[name]
        else:  # OpenCV's sample: radtan unless it says fisheye
            kind = "fisheye" if int(doc.get("fisheye_model", 0) or 0) else "radtan"
        return PinholeCamera(
            np.asarray(k).reshape(3, 3), (width, height), make_distortion(kind, dist)
        )
    except InvalidInputError as exc:
        raise ThermokitIOError(f"{where}: {exc}") from exc
    except ValueError as exc:
        raise ThermokitIOError(f"{where}: malformed camera entry: {exc}") from exc


def _check_schema(doc: Mapping[str, Any], where: str) -> None:
    if "schema_version" not in doc:
        return  # a file from OpenCV's sample or ROS
    try:
        version = int(doc["schema_version"])
    except (TypeError, ValueError):
        raise ThermokitIOError(f"{where}: schema_version must be an integer") from None
    if version > SCHEMA_VERSION:
        raise ThermokitIOError(
            f"{where} has schema_version {version}, newer than this thermokit reads "
            f"({SCHEMA_VERSION}): upgrade thermokit"
        )


def load(path: str | Path) -> PinholeCamera | CylindricalCamera | Rig:
    """Read a calibration file: a camera, or a :class:`Rig` when the file is a rig file.

    Reads thermokit files, files written by OpenCV's calibration sample (``camera_matrix`` /
    ``Camera_Matrix``, optional ``fisheye_model``) and ROS ``camera_info`` YAML.

    Raises
    ------
    ThermokitIOError
        Missing, unreadable or malformed file, with what is missing.

    Examples
    --------
    A camera written with :func:`save` reads back identical (floats are written exactly):

    >>> import tempfile
    >>> from pathlib import Path
    >>> from thermokit.camera import PinholeCamera, RadTanDistortion, load, save
    >>> lens = RadTanDistortion([-0.4, 0.12, 0.001, -0.0005, -0.01])
    >>> cam = PinholeCamera.from_hfov((320, 240), 105.0, lens)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     back = load(save(cam, Path(tmp) / "cam0.yaml"))
    >>> back.resolution_wh, back.distortion.kind, back == cam
    ((320, 240), 'radtan', True)
    """
    p = Path(path)
    doc = _read_yaml(p)
    _check_schema(doc, str(p))
    if doc.get("kind") == "rig" or "cameras" in doc:
        entries = doc.get("cameras")
        if not isinstance(entries, list) or not entries:
            raise ThermokitIOError(f"rig file {p} has no 'cameras' list")
        cameras, poses = {}, {}
        for i, entry in enumerate(entries):
            where = f"rig file {p}, camera #{i}"
            if not isinstance(entry, Mapping):
                raise ThermokitIOError(f"{where} is not a mapping")
            name = str(_get(entry, "camera_id", where=where))
            if name in cameras:
                raise ThermokitIOError(f"rig file {p} lists camera {name!r} twice")
            cameras[name] = _camera_from_doc(entry, f"{where} ({name})")
            try:
                poses[name] = check_transform(
                    _as_matrix(_get(entry, "rig_from_cam", where=where), "rig_from_cam"),
                    f"rig_from_cam of {name}",
                )
            except InvalidInputError as exc:
                raise ThermokitIOError(f"{where}: {exc}") from exc
        return Rig(cameras, poses)
    if doc.get("kind") == "transform":
        raise ThermokitIOError(f"{p} is a transform file: read it with load_transform()")
    return _camera_from_doc(doc, f"calibration file {p}")


def load_rig(path: str | Path, *, what: str = "the rig path") -> Rig:
    """Read a rig file (:func:`load`), refusing a single-camera file with what to do.

    Parameters
    ----------
    path : str or Path
        The rig calibration file (``kind: rig``).
    what : str
        How the user gave ``path`` (``"'rig:'"`` in a configuration, ``"--rig"`` on the
        command line), named in the error: "set {what} to the rig file …".

    Raises
    ------
    ThermokitIOError
        The file describes one camera, not a rig; or, from :func:`load`, it is missing,
        unreadable or malformed.
    """
    rig = load(path)
    if not isinstance(rig, Rig):
        raise ThermokitIOError(
            f"{path} describes one camera, not a rig: set {what} to the rig file (kind: rig) "
            "written by the rig calibration (or groundtruth/rig.yaml of a simulated recording)"
        )
    return rig


def load_transform(path: str | Path, name: str | None = None) -> np.ndarray:
    """Read a transform file (e.g. registration's ``vehicle_from_rig``): (4, 4) float64."""
    p = Path(path)
    doc = _read_yaml(p)
    _check_schema(doc, str(p))
    key = name or doc.get("transform")
    if not key or key not in doc:
        raise ThermokitIOError(f"{p} holds no transform {key!r} (keys: {', '.join(doc)})")
    try:
        return check_transform(_as_matrix(doc[key], key), key)
    except InvalidInputError as exc:
        raise ThermokitIOError(f"{p}: {exc}") from exc


# ----------------------------------------------------------------------------- writing
def _fmt(x: float | np.floating) -> str:
    v = float(x)
    if not np.isfinite(v):
        raise InvalidInputError(f"cannot write a non-finite value ({v}) to a calibration file")
    return repr(v)


def _matrix_lines(key: str, mat: np.ndarray, indent: str) -> list[str]:
    m = np.atleast_2d(np.asarray(mat, dtype=np.float64))
    data = ", ".join(_fmt(v) for v in m.ravel())
    return [
        f"{indent}{key}: !!opencv-matrix",
        f"{indent}   rows: {m.shape[0]}",
        f"{indent}   cols: {m.shape[1]}",
        f"{indent}   dt: d",
        f"{indent}   data: [ {data} ]",
    ]


def _quote(s: str) -> str:
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _camera_lines(camera: PinholeCamera | CylindricalCamera, indent: str) -> list[str]:
    w, h = camera.resolution_wh
    lines = [f"{indent}camera_model: {camera.model}", f"{indent}image_width: {w}",
             f"{indent}image_height: {h}"]  # fmt: skip
    if isinstance(camera, CylindricalCamera):
        lines += [
            f"{indent}focal_px: {_fmt(camera.focal_px)}",
            f"{indent}cy: {_fmt(camera.cy)}",
            f"{indent}azimuth_origin_rad: {_fmt(camera.azimuth_origin_rad)}",
        ]
        return lines
    lines.append(f"{indent}distortion_model: {camera.distortion.kind}")
    lines += _matrix_lines("camera_matrix", camera.K, indent)
    coeffs = camera.distortion.coefficients
    if len(coeffs):
        lines += _matrix_lines("distortion_coefficients", coeffs.reshape(1, -1), indent)
    return lines


def _metadata_lines(metadata: Mapping[str, Any] | None) -> list[str]:
    if not metadata:
        return []
    lines = ["metadata:"]
    for k, v in metadata.items():
        if isinstance(v, bool):
            v = int(v)
        if isinstance(v, int | float | np.floating | np.integer):
            val = str(int(v)) if isinstance(v, int | np.integer) else _fmt(v)
        else:
            val = _quote(str(v))
        lines.append(f"   {k}: {val}")
    return lines


def _write(path: Path, lines: list[str]) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        raise ThermokitIOError(f"cannot write {path}: {exc}") from exc


def save(
    obj: PinholeCamera | CylindricalCamera | Rig,
    path: str | Path,
    *,
    camera_id: str | None = None,
    metadata: Mapping[str, Any] | None = None,
    matrices: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write a camera or a rig as thermokit calibration YAML (``cv2.FileStorage`` reads it).

    ``metadata`` holds scalar extras (e.g. RMS reprojection error, number of views);
    ``matrices`` named extra matrices of a camera file (e.g. ``intrinsics_covariance``, read
    back with :func:`load_matrix`). The file is written atomically (temporary file, then
    rename).
    """
    p = Path(path)
    extra: list[str] = []
    for key, mat in (matrices or {}).items():
        if not re.fullmatch(r"[a-z][a-z0-9_]*", key) or key in _RESERVED_KEYS:
            raise InvalidInputError(
                f"matrix name {key!r}: use lower_case letters, digits and _ (not one of "
                f"{', '.join(sorted(_RESERVED_KEYS))})"
            )
        if isinstance(obj, Rig):
            raise InvalidInputError("extra matrices go in camera files, not rig files")
        extra += _matrix_lines(key, mat, "")
    head = ["%YAML:1.0", "---", f"schema_version: {SCHEMA_VERSION}"]
    if isinstance(obj, Rig):
        lines = [*head, "kind: rig", "cameras:"]
        for name in obj.names:
            lines += ["   -", f"      camera_id: {_quote(name)}"]
            lines += _camera_lines(obj.cameras[name], "      ")
            lines += _matrix_lines("rig_from_cam", obj.rig_from_cam[name], "      ")
    elif isinstance(obj, PinholeCamera | CylindricalCamera):
        lines = [*head, "kind: camera"]
        if camera_id:
            lines.append(f"camera_id: {_quote(camera_id)}")
        lines += _camera_lines(obj, "")
    else:
        raise InvalidInputError(f"save() takes a camera or a Rig, got {type(obj).__name__}")
    _write(p, lines + extra + _metadata_lines(metadata))
    return p


def load_matrix(path: str | Path, key: str) -> np.ndarray | None:
    """A named extra matrix of a camera file (see :func:`save`), or None.

    None when the file has none by that name (e.g. a calibration written by another tool).

    Raises
    ------
    ThermokitIOError
        Missing, unreadable or malformed file, or a ``key`` entry that is not a matrix.
    """
    p = Path(path)
    doc = _read_yaml(p)
    _check_schema(doc, str(p))
    if key not in doc:
        return None
    try:
        return _as_matrix(doc[key], key)
    except ThermokitIOError as exc:
        raise ThermokitIOError(f"{p}: {exc}") from None


def save_transform(
    path: str | Path,
    name: str,
    dst_from_src: np.ndarray,
    *,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write one named rigid transform (e.g. ``vehicle_from_rig``) as OpenCV-readable YAML."""
    if "_from_" not in name:
        raise InvalidInputError(f"transform names are dst_from_src, got {name!r}")
    mat = check_transform(dst_from_src, name)
    lines = ["%YAML:1.0", "---", f"schema_version: {SCHEMA_VERSION}", "kind: transform",
             f"transform: {name}", *_matrix_lines(name, mat, "")]  # fmt: skip
    p = Path(path)
    _write(p, lines + _metadata_lines(metadata))
    return p


def to_ros_camera_info(camera: PinholeCamera, camera_name: str = "camera") -> dict[str, Any]:
    """The ROS ``camera_info`` calibration dict (``camera_calibration_parsers`` layout)."""
    if not isinstance(camera, PinholeCamera):
        raise InvalidInputError("ROS camera_info describes pinhole cameras only")
    coeffs = camera.distortion.coefficients
    if camera.distortion.kind == "fisheye":
        model = "equidistant"
    elif camera.distortion.kind == "none":
        model, coeffs = "plumb_bob", np.zeros(5)
    elif len(coeffs) in _ROS_FROM_MODEL:
        model = _ROS_FROM_MODEL[len(coeffs)]
        coeffs = np.r_[coeffs, 0.0] if len(coeffs) == 4 else coeffs
    else:
        raise InvalidInputError(
            f"ROS camera_info has no model for {len(coeffs)} radtan coefficients "
            "(it knows plumb_bob = 5 and rational_polynomial = 8): recalibrate with radtan5 "
            "or rational8 to export"
        )
    proj = np.zeros((3, 4))
    proj[:, :3] = camera.K

    def mat(m: np.ndarray) -> dict[str, Any]:
        m2 = np.atleast_2d(m)
        return {"rows": m2.shape[0], "cols": m2.shape[1], "data": [float(v) for v in m2.ravel()]}

    return {
        "image_width": camera.width,
        "image_height": camera.height,
        "camera_name": camera_name,
        "camera_matrix": mat(camera.K),
        "distortion_model": model,
        "distortion_coefficients": mat(coeffs.reshape(1, -1)),
        "rectification_matrix": mat(np.eye(3)),
        "projection_matrix": mat(proj),
    }


def save_ros_camera_info(
    camera: PinholeCamera, path: str | Path, camera_name: str = "camera"
) -> Path:
    """Write :func:`to_ros_camera_info` as YAML (what ``camera_calibration_parsers`` reads)."""
    p = Path(path)
    text = yaml.safe_dump(to_ros_camera_info(camera, camera_name), sort_keys=False)
    _write(p, text.rstrip("\n").split("\n"))
    return p
