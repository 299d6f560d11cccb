"""Shared test lenses (test-data module): OpenCV coefficient sets of every supported length."""

import numpy as np

from thermokit.camera import FisheyeDistortion, PinholeCamera, RadTanDistortion
from thermokit.sim import panotherm_camera

RADTAN_COEFFS = {
    5: (-0.4, 0.12, 0.001, -0.0005, -0.01),
    8: (-0.3, 0.08, 0.0008, -0.0004, -0.005, 0.05, 0.01, 0.002),
    12: (-0.35, 0.1, 0.001, -0.0005, -0.008, 0.0, 0.0, 0.0, 0.001, -0.0005, 0.0008, 0.0002),
    14: (-0.35, 0.1, 0.001, -0.0005, -0.008, 0.0, 0.0, 0.0, 0.001, -0.0005, 0.0008, 0.0002,
         0.01, -0.008),
}  # fmt: skip
FISHEYE_COEFFS = (0.05, -0.01, 0.003, -0.0005)


def radtan_camera(n: int) -> PinholeCamera:
    return PinholeCamera.from_hfov((320, 240), 100.0, RadTanDistortion(RADTAN_COEFFS[n]))


def fisheye_camera() -> PinholeCamera:
    return PinholeCamera.from_hfov((320, 240), 130.0, FisheyeDistortion(FISHEYE_COEFFS))


def all_cameras() -> dict[str, PinholeCamera]:
    cams = {f"radtan{n}": radtan_camera(n) for n in RADTAN_COEFFS}
    cams["fisheye"] = fisheye_camera()
    cams["panotherm"] = panotherm_camera()
    cams["ideal"] = PinholeCamera(np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]]), (320, 240))
    return cams
