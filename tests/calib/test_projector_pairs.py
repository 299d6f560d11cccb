"""Projector calibration from 2D/3D pairs (the photo-sensor method), against the workcell truth."""

from __future__ import annotations

import numpy as np
import pytest

from tests import tolerances as tol
from thermokit import CalibrationError, InvalidInputError
from thermokit.calib import calibrate_from_pairs, read_pairs
from thermokit.geometry import invert_transform
from thermokit.sim import Workcell


def _pairs(n: int, rng: np.random.Generator, noise_px: float = 0.3, planar: bool = False):
    cell = Workcell(0, 0.1)
    proj = cell.cameras["projector"]
    p_from_d = invert_transform(cell.rig.rig_from_cam["projector"])
    uv = rng.uniform([40, 40], [1880, 1160], (n, 2))
    z = np.full(n, 1.3) if planar else rng.uniform(0.9, 1.9, n)
    rays = proj.unproject(uv)
    pts_p = rays / rays[:, 2:] * z[:, None]
    d_from_p = invert_transform(p_from_d)
    pts_d = pts_p @ d_from_p[:3, :3].T + d_from_p[:3, 3]
    seen = proj.project(pts_p) + rng.normal(0.0, noise_px, (n, 2))
    return seen, pts_d, proj, p_from_d


def _angle_deg(m: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(m[:3, :3]) - 1) / 2, -1, 1))))


def test_pairs_recover_the_projector(rng, tmp_path) -> None:
    uv, xyz, truth, p_from_d = _pairs(40, rng)
    csv = tmp_path / "pairs.csv"
    rows = ["u_px,v_px,x_m,y_m,z_m,sensor"] + [
        ",".join(repr(float(a)) for a in (*p, *q)) + f",s{k}"
        for k, (p, q) in enumerate(zip(uv, xyz, strict=True))
    ]
    csv.write_text("\n".join(rows) + "\n")
    uv2, xyz2 = read_pairs(csv)
    assert np.array_equal(uv2, uv) and np.array_equal(xyz2, xyz)
    res = calibrate_from_pairs(uv2, xyz2, (1920, 1200))
    assert res.projector.K[0, 0] == pytest.approx(truth.K[0, 0], rel=tol.PROJECTOR_PAIRS_FOCAL_REL)
    assert res.projector.K[1, 1] == pytest.approx(truth.K[1, 1], rel=tol.PROJECTOR_PAIRS_FOCAL_REL)
    err = res.projector_from_depth @ invert_transform(p_from_d)
    assert _angle_deg(err) < tol.PROJECTOR_PAIRS_ROTATION_DEG
    assert np.linalg.norm(err[:3, 3]) < tol.PROJECTOR_PAIRS_TRANSLATION_M
    # σ 0.3 px per axis: RMS of the 2D error ≈ 0.42 px, less the fitted parameters' share
    assert 0.25 < res.rms_px < 0.5
    assert len(res.residuals_px) == 40


def test_pairs_bad_input(rng, tmp_path) -> None:
    uv, xyz, _, _ = _pairs(40, rng)
    with pytest.raises(InvalidInputError, match="at least 12"):
        calibrate_from_pairs(uv[:8], xyz[:8], (1920, 1200))
    with pytest.raises(InvalidInputError, match="outside the 1280x800 image"):
        calibrate_from_pairs(uv, xyz, (1280, 800))
    with pytest.raises(InvalidInputError, match=r"\(N, 2\)"):
        calibrate_from_pairs(uv, xyz[:, :2], (1920, 1200))
    flat_uv, flat_xyz, _, _ = _pairs(30, rng, planar=True)
    with pytest.raises(CalibrationError, match="one plane"):
        calibrate_from_pairs(flat_uv, flat_xyz, (1920, 1200))
    bad = tmp_path / "bad.csv"
    bad.write_text("u,v,x_m,y_m,z_m\n1,2,3,4,5\n")
    with pytest.raises(InvalidInputError, match="lacks columns u_px, v_px"):
        read_pairs(bad)
    bad.write_text("u_px,v_px,x_m,y_m,z_m\n1,2,3,x,5\n")
    with pytest.raises(InvalidInputError, match="not a number"):
        read_pairs(bad)
    bad.write_text("u_px,v_px,x_m,y_m,z_m\n")
    with pytest.raises(InvalidInputError, match="no pairs"):
        read_pairs(bad)
