"""Ground mappings built from the simulator's true camera poses (tests' stand-in for a survey).

:class:`PoseGround` answers ``image_to_site`` / ``site_to_image`` like
``thermokit.calib.GroundCalibration`` does, from each camera's ideal pinhole ``K`` and true
``world_from_cam``, by intersecting viewing rays with the ground planes ``z = a·x + b·y + c``
(each plane optionally limited to an xy box). Truth for the chain's tests, not the code
under test.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


class PoseGround:
    def __init__(
        self,
        cameras: Mapping[str, tuple[np.ndarray, np.ndarray]],
        planes: Sequence[
            tuple[str, tuple[float, float, float], tuple[float, float, float, float] | None]
        ] = (("lot", (0.0, 0.0, 0.0), None),),
    ) -> None:
        self.cams = {
            c: (np.asarray(k, float), np.asarray(t, float)) for c, (k, t) in cameras.items()
        }
        self.plane_defs = list(planes)

    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self.cams)

    def planes(self, camera: str) -> tuple[str, ...]:
        return tuple(p[0] for p in self.plane_defs)

    def image_to_site(self, camera: str, pts_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k, wfc = self.cams[camera]
        uv = np.asarray(pts_px, float).reshape(-1, 2)
        rays_cam = np.linalg.solve(k, np.c_[uv, np.ones(len(uv))].T).T
        d = rays_cam @ wfc[:3, :3].T
        o = wfc[:3, 3]
        out = np.full((len(uv), 3), np.nan)
        names = np.array([""] * len(uv), dtype=object)
        for name, (a, b, c), box in self.plane_defs:
            # o_z + s d_z = a (o_x + s d_x) + b (o_y + s d_y) + c
            den = d[:, 2] - a * d[:, 0] - b * d[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (a * o[0] + b * o[1] + c - o[2]) / den
            p = o[None] + s[:, None] * d
            ok = (s > 0) & np.isnan(out[:, 0])
            if box is not None:
                ok &= (
                    (p[:, 0] >= box[0])
                    & (p[:, 0] <= box[2])
                    & (p[:, 1] >= box[1])
                    & (p[:, 1] <= box[3])
                )
            out[ok] = p[ok]
            names[ok] = name
        return out, names.astype(str)

    def site_to_image(self, camera: str, xyz_m: np.ndarray) -> np.ndarray:
        k, wfc = self.cams[camera]
        p = np.asarray(xyz_m, float).reshape(-1, 3)
        cfw = np.linalg.inv(wfc)
        pc = p @ cfw[:3, :3].T + cfw[:3, 3]
        uv = pc @ k.T
        return uv[:, :2] / uv[:, 2:3]


def parking_truth_ground(folder: object) -> PoseGround:
    """The simulated parking head's true ground mapping (nominal pose = the survey's).

    Cameras from ``calibration/<cam>.yaml`` (ideal K), poses from the simulator's head
    geometry, planes: pavement (z = 0.15 m in its box), ramp (sloping up to the road), lot
    (z = 0 elsewhere).
    """
    from pathlib import Path

    from thermokit.camera import load
    from thermokit.sim._parking_scene import (
        PAVEMENT_XY,
        PAVEMENT_Z_M,
        RAMP_HALF_WIDTH_M,
        RAMP_RISE_M,
        RAMP_X,
        head_from_cam,
        world_from_head_nominal,
    )

    root = Path(str(folder))
    cams = {}
    for cid in ("thermal", "hdr", "color"):
        p = root / "calibration" / f"{cid}.yaml"
        if p.is_file():
            cam = load(p)
            cams[cid] = (cam.K, world_from_head_nominal() @ head_from_cam(cid))  # type: ignore[union-attr]
    slope = RAMP_RISE_M / (RAMP_X[1] - RAMP_X[0])
    planes = [
        ("pavement", (0.0, 0.0, PAVEMENT_Z_M), PAVEMENT_XY),
        (
            "ramp",
            (slope, 0.0, -slope * RAMP_X[0]),
            (RAMP_X[0], -RAMP_HALF_WIDTH_M, RAMP_X[1], RAMP_HALF_WIDTH_M),
        ),
        ("lot", (0.0, 0.0, 0.0), None),
    ]
    return PoseGround(cams, planes)
