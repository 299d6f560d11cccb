import cv2
import numpy as np
import pytest
import yaml

from tests.lenses import all_cameras
from tests.tolerances import CALIB_FILE_ATOL
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.camera import (
    CylindricalCamera,
    PinholeCamera,
    Rig,
    load,
    load_matrix,
    load_rig,
    load_transform,
    save,
    save_ros_camera_info,
    save_transform,
    to_ros_camera_info,
)
from thermokit.sim import panotherm_rig, panotherm_vehicle_from_rig


@pytest.mark.parametrize("name", sorted(all_cameras()))
def test_opencv_reads_what_we_write(name, tmp_path):
    cam = all_cameras()[name]
    path = save(
        cam, tmp_path / "cam.yaml", camera_id="cam0", metadata={"rms_px": 0.12, "views": 25}
    )
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    assert np.array_equal(fs.getNode("camera_matrix").mat(), cam.K)
    coeffs = cam.distortion.coefficients
    if len(coeffs):
        assert np.array_equal(fs.getNode("distortion_coefficients").mat().ravel(), coeffs)
    assert int(fs.getNode("image_width").real()) == cam.width
    assert int(fs.getNode("image_height").real()) == cam.height
    assert fs.getNode("distortion_model").string() == cam.distortion.kind
    assert int(fs.getNode("schema_version").real()) == 1
    fs.release()
    back = load(path)
    assert back == cam


def test_reads_file_written_like_opencvs_calibration_sample(tmp_path):
    """OpenCV's samples/cpp/calibration.cpp writes these keys through cv2.FileStorage."""
    k = np.array([[412.5, 0, 161.2], [0, 411.9, 118.7], [0, 0, 1]])
    d = np.array([[-0.38], [0.11], [0.0012], [-0.0007], [-0.009]])
    path = str(tmp_path / "out_camera_data.yml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Sat Dec 12 10:00:00 2026")
    fs.write("nframes", 25)
    fs.write("image_width", 320)
    fs.write("image_height", 240)
    fs.write("board_width", 4)
    fs.write("board_height", 11)
    fs.write("square_size", 20.0)
    fs.write("flags", 0)
    fs.write("camera_matrix", k)
    fs.write("distortion_coefficients", d)
    fs.write("avg_reprojection_error", 0.21)
    fs.write("per_view_reprojection_errors", np.full((25, 1), 0.2, np.float32))
    fs.release()
    cam = load(path)
    assert isinstance(cam, PinholeCamera)
    assert np.allclose(cam.K, k, atol=CALIB_FILE_ATOL)
    assert np.allclose(cam.distortion.coefficients, d.ravel(), atol=CALIB_FILE_ATOL)
    assert cam.resolution_wh == (320, 240)
    assert cam.distortion.kind == "radtan"


def test_reads_opencv_tutorial_fisheye_file(tmp_path):
    """OpenCV's camera_calibration tutorial: Camera_Matrix, Distortion_Coefficients."""
    k = np.array([[200.0, 0, 160], [0, 200, 120], [0, 0, 1]])
    path = str(tmp_path / "tutorial.xml.yml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 320)
    fs.write("image_height", 240)
    fs.write("fisheye_model", 1)
    fs.write("Camera_Matrix", k)
    fs.write("Distortion_Coefficients", np.array([[0.05], [-0.01], [0.003], [-0.0005]]))
    fs.release()
    cam = load(path)
    assert cam.distortion.kind == "fisheye"
    assert np.allclose(cam.distortion.coefficients, [0.05, -0.01, 0.003, -0.0005])


def test_ros_camera_info_round_trip(tmp_path):
    cam = all_cameras()["radtan5"]
    path = save_ros_camera_info(cam, tmp_path / "ost.yaml", camera_name="thermal_front")
    doc = yaml.safe_load(path.read_text())
    assert doc["distortion_model"] == "plumb_bob"
    assert doc["camera_name"] == "thermal_front"
    assert doc["projection_matrix"]["data"][:3] == [cam.fx, 0.0, cam.cx]
    assert load(path) == cam
    fish = all_cameras()["fisheye"]
    assert to_ros_camera_info(fish)["distortion_model"] == "equidistant"
    assert load(save_ros_camera_info(fish, tmp_path / "fish.yaml")) == fish
    assert to_ros_camera_info(all_cameras()["radtan8"])["distortion_model"] == "rational_polynomial"
    with pytest.raises(InvalidInputError, match="no model for 14"):
        to_ros_camera_info(all_cameras()["radtan14"])


def test_ros_file_written_by_ros(tmp_path):
    text = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [430.15, 0, 311.71, 0, 430.60, 221.06, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.337, 0.1180, 0.00043, -0.00054, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [430.15, 0, 311.71, 0, 0, 430.60, 221.06, 0, 0, 0, 1, 0]
"""
    (tmp_path / "ros.yaml").write_text(text)
    cam = load(tmp_path / "ros.yaml")
    assert cam.fx == 430.15 and cam.cy == 221.06
    assert np.allclose(cam.distortion.coefficients, [-0.337, 0.118, 0.00043, -0.00054, 0])


def test_rig_file_round_trip_and_opencv_reads_it(rng, tmp_path):
    rig = panotherm_rig(rng)
    path = save(rig, tmp_path / "rig.yaml")
    back = load(path)
    assert isinstance(back, Rig) and back == rig
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    node = fs.getNode("cameras")
    assert node.size() == 4
    assert node.at(2).getNode("camera_id").string() == "cam2"
    assert np.array_equal(node.at(2).getNode("rig_from_cam").mat(), rig.rig_from_cam["cam2"])
    assert np.array_equal(node.at(2).getNode("camera_matrix").mat(), rig["cam2"].K)


def test_load_rig_reads_a_rig_and_refuses_a_camera_file(rng, tmp_path):
    rig = panotherm_rig(rng)
    assert load_rig(save(rig, tmp_path / "rig.yaml")) == rig
    cam_path = save(rig["cam0"], tmp_path / "cam0.yaml", camera_id="cam0")
    refused = r"cam0\.yaml describes one camera, not a rig: set --rig to the rig file \(kind: rig\)"
    with pytest.raises(ThermokitIOError, match=refused):
        load_rig(cam_path, what="--rig")
    with pytest.raises(ThermokitIOError, match=r"not a rig: set the rig path to the rig file"):
        load_rig(cam_path)


def test_load_rig_missing_and_transform_files(tmp_path):
    with pytest.raises(ThermokitIOError, match=r"calibration file .*nope\.yaml does not exist"):
        load_rig(tmp_path / "nope.yaml", what="'rig:'")
    p = save_transform(tmp_path / "reg.yaml", "vehicle_from_rig", panotherm_vehicle_from_rig())
    with pytest.raises(ThermokitIOError, match=r"reg\.yaml is a transform file"):
        load_rig(p)


def test_cylindrical_and_transform_files(tmp_path):
    pano = CylindricalCamera((770, 200), focal_px=110.0, cy=80.0, azimuth_origin_rad=0.1)
    assert load(save(pano, tmp_path / "pano.yaml")) == pano
    v_from_r = panotherm_vehicle_from_rig()
    p = save_transform(tmp_path / "registration.yaml", "vehicle_from_rig", v_from_r)
    assert np.array_equal(load_transform(p), v_from_r)
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    assert np.array_equal(fs.getNode("vehicle_from_rig").mat(), v_from_r)
    with pytest.raises(ThermokitIOError, match="transform file"):
        load(p)
    with pytest.raises(InvalidInputError, match="dst_from_src"):
        save_transform(tmp_path / "x.yaml", "registration", v_from_r)


BAD_FILES = {
    "missing_k": ("%YAML:1.0\n---\nimage_width: 320\nimage_height: 240\n", "lacks 'camera_matrix'"),
    "not_yaml": ("%YAML:1.0\n---\ncamera_matrix: [1, 2\n", "not valid YAML"),
    "scalar": ("42\n", "no key/value mapping"),
    "bad_matrix": (
        "%YAML:1.0\n---\nimage_width: 320\nimage_height: 240\ncamera_matrix: !!opencv-matrix\n"
        "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0. ]\n",
        "3 values for a 3×3",
    ),
    "newer_schema": (
        "%YAML:1.0\n---\nschema_version: 99\nimage_width: 1\nimage_height: 1\n",
        "newer than this thermokit",
    ),
    "bad_model": (
        "image_width: 10\nimage_height: 10\ndistortion_model: magic\ncamera_matrix:\n"
        "  rows: 3\n  cols: 3\n  data: [10, 0, 5, 0, 10, 5, 0, 0, 1]\n",
        "unknown distortion_model 'magic'",
    ),
    "skewed_k": (
        "image_width: 10\nimage_height: 10\ncamera_matrix:\n"
        "  rows: 3\n  cols: 3\n  data: [10, 1, 5, 0, 10, 5, 0, 0, 1]\n",
        "zero skew",
    ),
    "empty_rig": ("%YAML:1.0\n---\nkind: rig\ncameras: []\n", "no 'cameras' list"),
    "bad_width": ("image_width: wide\nimage_height: 10\n", "must be integers"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_malformed_files(case, tmp_path):
    text, message = BAD_FILES[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    with pytest.raises(ThermokitIOError, match=message):
        load(path)


def test_missing_file_and_truncated_rig(tmp_path, rng):
    with pytest.raises(ThermokitIOError, match="does not exist"):
        load(tmp_path / "nope.yaml")
    text = save(panotherm_rig(rng), tmp_path / "rig.yaml").read_text()
    (tmp_path / "cut.yaml").write_text(text[: len(text) // 2])
    with pytest.raises(ThermokitIOError):
        load(tmp_path / "cut.yaml")


def test_save_refuses_non_finite_and_unknown(tmp_path):
    with pytest.raises(InvalidInputError, match="takes a camera or a Rig"):
        save("camera", tmp_path / "x.yaml")
    with pytest.raises(InvalidInputError, match="non-finite"):
        save(all_cameras()["ideal"], tmp_path / "x.yaml", metadata={"rms": float("nan")})


def test_extra_matrices_round_trip_and_opencv_reads_them(rng, tmp_path):
    """A camera file can carry named matrices (e.g. the intrinsics' covariance).

    They read back bit-identical, OpenCV reads them too, and a file without one gives None.
    """
    cam = all_cameras()["ideal"]
    cov = rng.normal(size=(4, 4))
    cov = cov @ cov.T
    path = save(cam, tmp_path / "cam.yaml", matrices={"intrinsics_covariance": cov})
    np.testing.assert_array_equal(load_matrix(path, "intrinsics_covariance"), cov)
    assert load(path) == cam
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("intrinsics_covariance").mat(), cov)
    fs.release()
    assert load_matrix(save(cam, tmp_path / "plain.yaml"), "intrinsics_covariance") is None


def test_extra_matrices_refused_where_they_do_not_belong(tmp_path):
    cam = all_cameras()["ideal"]
    with pytest.raises(InvalidInputError, match="matrix name"):
        save(cam, tmp_path / "x.yaml", matrices={"camera_matrix": np.eye(3)})
    with pytest.raises(InvalidInputError, match="matrix name"):
        save(cam, tmp_path / "x.yaml", matrices={"Bad Name": np.eye(3)})
    rig = panotherm_rig()
    with pytest.raises(InvalidInputError, match="camera files"):
        save(rig, tmp_path / "rig.yaml", matrices={"extra": np.eye(3)})
    (tmp_path / "bad.yaml").write_text("%YAML:1.0\n---\ncamera_matrix: [1, 2]\nextra: hello\n")
    with pytest.raises(ThermokitIOError, match="extra"):
        load_matrix(tmp_path / "bad.yaml", "extra")
