"""Stitcher: geometry against forward-rendered frames, blending, missing / bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests import tolerances as tol
from tests.pano._synth import coordinate_frames, scene_frames, smooth_scene_c
from thermokit import CalibrationError, InvalidInputError
from thermokit.camera import CylindricalCamera, Rig
from thermokit.pano import Panorama, Stitcher, panorama_camera_for_rig
from thermokit.thermal import FrameSet, ThermalFrame


def _camera_centre_u(stitcher: Stitcher, rig: Rig, name: str) -> float:
    axis = rig.rig_from_cam[name][:3, 2]
    return float(stitcher.camera.u_from_azimuth(np.arctan2(axis[1], axis[0])))


# ----------------------------------------------------------------------------- panorama
def test_default_panorama_width_rows_and_horizon(rig, stitcher) -> None:
    cam = stitcher.camera
    hfov = np.deg2rad(rig["cam0"].fov_deg()[0])
    expected_w = 2 * np.pi * (rig["cam0"].width / 2) / np.tan(hfov / 2)
    assert abs(cam.width - expected_w) <= 4 and 760 <= cam.width <= 790
    assert cam.focal_px == pytest.approx(cam.width / (2 * np.pi))
    # the top row is seen everywhere, the bottom row only in places (ragged footprints)
    assert stitcher.valid_mask[0].all()
    assert 0 < stitcher.valid_mask[-1].mean() < 0.5
    # a 1.8 m person at 15 m (rig 1.85 m up, level) is inside the rows
    for z in (1.8 - 1.85, -1.85):
        v = cam.cy - cam.focal_px * z / 15.0
        assert 0 <= v <= cam.height - 1


def test_bottom_row_reaches_the_lowest_ray_of_the_cameras(rig, stitcher) -> None:
    # forward: every camera pixel's ray elevation; the lowest must be inside the panorama
    # (cylinder of radius R from the camera's centre, as the stitch projects it)
    r = stitcher.projection_radius_m
    lowest = np.inf
    for name in rig.names:
        cam = rig[name]
        pose = rig.rig_from_cam[name]
        u = np.linspace(-0.5, cam.width - 0.5, 161)
        uv = np.stack([u, np.full_like(u, cam.height - 0.5)], 1)  # the image's bottom edge
        d = cam.unproject(uv) @ pose[:3, :3].T
        c = pose[:3, 3]
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2 * (c[0] * d[:, 0] + c[1] * d[:, 1])
        s = (-b + np.sqrt(b * b - 4 * a * (c[0] ** 2 + c[1] ** 2 - r * r))) / (2 * a)
        lowest = min(lowest, float(((c + s[:, None] * d)[:, 2] / r).min()))
    v_lowest = stitcher.camera.cy - stitcher.camera.focal_px * lowest
    assert stitcher.camera.height - 1.5 <= v_lowest <= stitcher.camera.height - 0.5


def test_rig_without_full_circle_raises_or_marks_the_gap(rig) -> None:
    three = Rig(
        {n: rig[n] for n in ("cam0", "cam1", "cam3")},
        {n: rig.rig_from_cam[n] for n in ("cam0", "cam1", "cam3")},
    )
    with pytest.raises(CalibrationError, match="do not cover 360"):
        Stitcher(three)
    st = Stitcher(three, require_full_circle=False)
    rear = st.camera.u_from_azimuth(np.pi)
    col = int(np.rint(rear)) % st.camera.width
    assert not st.valid_mask[:, col].any()
    pano = st.compose({n: np.full((240, 320), 100, np.uint8) for n in st.names})
    assert np.all(pano.image[:, col] == 0)


# ----------------------------------------------------------------------------- geometry
def test_stitched_coordinates_match_forward_projection(rig, stitcher) -> None:
    frames = coordinate_frames(rig, stitcher.camera, stitcher.projection_radius_m)
    w, h = stitcher.camera.resolution_wh
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    for k, name in enumerate(stitcher.names):
        # this camera alone: the others are missing (exercises the renormalised strips)
        pu = stitcher.compose({name: frames[name][0]})
        pv = stitcher.compose({name: frames[name][1]})
        inner = stitcher._dist[k] >= 1.0  # ≥ 1 source px inside the image
        du = stitcher.camera.cyclic_du(np.full(uu.shape, _camera_centre_u(stitcher, rig, name)), uu)
        assert inner.sum() > 20_000
        assert np.abs(pu.image - du)[inner].max() < tol.STITCH_COORD_PX
        assert np.abs(pv.image - vv)[inner].max() < tol.STITCH_COORD_PX
        assert not pu.valid_mask[stitcher.source_camera == -1].any()


def _blob_frames(rig: Rig, points_rig: np.ndarray, sigma_px: float = 1.2) -> dict:
    """Per camera a float32 image with a Gaussian blob at each visible point (forward)."""
    out = {}
    for name in rig.names:
        cam = rig[name]
        cam_from_rig = rig.cam_from_rig(name)
        uv, ok = cam.project(points_rig @ cam_from_rig[:3, :3].T + cam_from_rig[:3, 3],
                             return_valid=True)  # fmt: skip
        ok &= cam.in_image(np.nan_to_num(uv, nan=-1e9), margin_px=6)
        img = np.zeros((cam.height, cam.width), np.float32)
        yy, xx = np.mgrid[0 : cam.height, 0 : cam.width]
        for (u, v), good in zip(uv, ok, strict=True):
            if good:
                img += np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sigma_px**2))
        out[name] = (img, ok)
    return out


def _centroids(stitcher: Stitcher, image: np.ndarray, uv_guess: np.ndarray) -> np.ndarray:
    out = []
    w = stitcher.camera.width
    for u0, v0 in uv_guess:
        cols = np.mod(np.arange(int(u0) - 8, int(u0) + 9), w)
        rows = np.arange(max(0, int(v0) - 8), min(stitcher.camera.height, int(v0) + 9))
        patch = image[np.ix_(rows, cols)].astype(np.float64)
        uu = np.arange(int(u0) - 8, int(u0) + 9)
        out.append(
            [(patch.sum(0) * uu).sum() / patch.sum(), (patch.sum(1) * rows).sum() / patch.sum()]
        )
    return np.array(out)


def _overlap_points(stitcher: Stitcher, rig: Rig, distance_m: float) -> np.ndarray:
    """Points at a horizontal distance from the rig axis, in the middle of each overlap."""
    pts = []
    for strip in stitcher._strips:
        u = (strip.c0 + strip.c1) / 2
        az = float(stitcher.camera.azimuth_from_u(np.array([u]))[0])
        for z in (-1.6, -0.7, 0.2):  # ≥ 20 px apart: the blobs' centroids stay separate
            pts.append([distance_m * np.cos(az), distance_m * np.sin(az), z])
    return np.array(pts)


@pytest.mark.parametrize("radius", [5.0, None])
def test_seam_misalignment_of_points_5m_away(rig, stitcher, radius) -> None:
    st = stitcher if radius == 5.0 else Stitcher(rig, stitcher.camera, projection_radius_m=radius)
    pts = _overlap_points(st, rig, 5.0)
    blobs = _blob_frames(rig, pts)
    guess, _ = st.project(pts)
    seen = {n: blobs[n][1] for n in rig.names}
    misalign = []
    for strip in st._strips:
        a, b = (st.names[k] for k in strip.cams[:2])
        both = seen[a] & seen[b]
        ca = _centroids(st, st.compose({a: blobs[a][0]}).image, guess[both])
        cb = _centroids(st, st.compose({b: blobs[b][0]}).image, guess[both])
        misalign.append(np.hypot(*(ca - cb).T))
    misalign = np.concatenate(misalign)
    assert len(misalign) >= 6
    if radius == 5.0:
        assert misalign.max() <= tol.SEAM_5M_PX
    else:  # a cylinder at infinity ignores the 8 cm camera offsets: visibly misaligned
        assert misalign.max() > 2 * tol.SEAM_5M_PX


def test_project_and_rays_agree_with_the_stitched_image(rig, stitcher) -> None:
    # off the projection cylinder only in single-camera sectors: in an overlap a point at
    # another distance is ghosted by the parallax of the two cameras
    pts = np.array([[4.0, 1.0, -1.0], [-6.0, 2.0, 0.2], [0.5, -3.0, -1.2], [3.54, -3.54, -1.8]])
    uv, ok = stitcher.project(pts)
    assert ok.all()
    pano = stitcher.compose({n: img for n, (img, _) in _blob_frames(rig, pts).items()})
    assert np.abs(_centroids(stitcher, pano.image, uv) - uv).max() < 0.1
    origins, dirs, seen = stitcher.rays(uv)
    assert seen.all()
    to_point = pts - origins
    off_ray = np.linalg.norm(np.cross(to_point, dirs), axis=1)
    assert off_ray.max() < 1e-9 * 10
    assert np.all(np.sum(to_point * dirs, axis=1) > 0)


def test_panorama_from_camera_inverts_the_tables(rig, stitcher) -> None:
    rng = np.random.default_rng(1)
    for name in rig.names:
        uv_cam = rng.uniform([20, 20], [300, 220], (50, 2))
        uv_pano, ok = stitcher.panorama_from_camera(name, uv_cam)
        assert ok.all()
        mx, my, _ = stitcher.maps(name)
        back = np.stack(
            [cv2.remap(m, uv_pano[:, :1].astype(np.float32), uv_pano[:, 1:].astype(np.float32),
                       cv2.INTER_LINEAR)[:, 0] for m in (mx, my)], 1,
        )  # fmt: skip
        assert np.abs(back - uv_cam).max() < 0.02


# ----------------------------------------------------------------------------- images
def test_float_scene_stitch_with_blending(rig, stitcher) -> None:
    frames = scene_frames(rig, stitcher.projection_radius_m)
    pano = stitcher.compose(frames)
    assert pano.image.dtype == np.float32 and pano.valid_mask is stitcher.valid_mask
    cam = stitcher.camera
    uv = cam.pixel_grid()
    truth = smooth_scene_c(cam.azimuth_from_u(uv[:, 0]), (cam.cy - uv[:, 1]) / cam.focal_px)
    truth = truth.reshape(pano.image.shape)
    inner = (stitcher._dist >= 1.0).any(axis=0)
    assert np.abs(pano.image - truth)[inner].max() < tol.STITCH_SCENE_C
    assert np.all(pano.image[~pano.valid_mask] == 0)


def test_uint8_and_uint16_frames_keep_their_dtype(rig, stitcher) -> None:
    frames = scene_frames(rig, stitcher.projection_radius_m)
    ref = stitcher.compose(frames).image
    u8 = stitcher.compose({n: np.clip(f * 5, 0, 255).astype(np.uint8) for n, f in frames.items()})
    u16 = stitcher.compose({n: (f * 100).astype(np.uint16) for n, f in frames.items()})
    assert u8.image.dtype == np.uint8 and u16.image.dtype == np.uint16
    inner = (stitcher._dist >= 1.0).any(axis=0)
    assert np.abs(u8.image / 5.0 - ref)[inner].max() < 0.3
    assert np.abs(u16.image / 100.0 - ref)[inner].max() < 0.03


def test_missing_camera_leaves_its_sector_invalid(rig, stitcher) -> None:
    frames = scene_frames(rig, stitcher.projection_radius_m)
    full = stitcher.compose(frames)
    frames["cam1"] = None
    pano = stitcher.compose(frames)
    k = stitcher.names.index("cam1")
    only_cam1 = (stitcher._dist[k] > 0) & ((stitcher._dist > 0).sum(axis=0) == 1)
    assert only_cam1.sum() > 10_000
    assert not pano.valid_mask[only_cam1].any() and np.all(pano.image[only_cam1] == 0)
    assert not np.any(pano.source_camera == k)
    untouched = stitcher._dist[k] == 0
    # (the full set takes the stacked-frame strip path: 1/32-px map steps may round apart)
    np.testing.assert_allclose(
        pano.image[untouched], full.image[untouched], atol=tol.STITCH_SCENE_C, rtol=0
    )
    # in cam1's overlaps the neighbour now carries the pixel alone, at full weight
    shared = (stitcher._dist[k] > 0) & ~only_cam1 & pano.valid_mask
    inner = (stitcher._dist >= 1.0).sum(axis=0) >= 1
    assert np.abs(pano.image - full.image)[shared & inner].max() < 10 * tol.STITCH_SCENE_C


def test_no_camera_present_gives_an_empty_panorama(stitcher) -> None:
    pano = stitcher.compose({n: None for n in stitcher.names})
    assert not pano.valid_mask.any() and np.all(pano.image == 0)
    assert np.all(pano.source_camera == -1)


def test_source_camera_map_and_frame_set_metadata(rig, stitcher) -> None:
    imgs = scene_frames(rig, stitcher.projection_radius_m)
    frames = {n: ThermalFrame(imgs[n], None, n, 3, 10.0 + i * 1e-3) for i, n in enumerate(imgs)}
    pano = stitcher(FrameSet(frames, 7, 10.001))
    assert isinstance(pano, Panorama)
    assert (pano.index, pano.timestamp_s, pano.camera_ids) == (7, 10.001, tuple(rig.names))
    for core in stitcher._cores:
        sl = pano.source_camera[:, core.c0 : core.c1]
        assert np.all((sl == core.cam) | (sl == -1))
    weights = np.stack([stitcher.weights(n) for n in stitcher.names])
    assert np.allclose(weights.sum(axis=0)[pano.valid_mask], 1.0, atol=1e-5)


@pytest.mark.parametrize(
    ("frames", "match"),
    [
        ({"cam0": np.zeros((200, 320), np.float32)}, "shape"),
        ({"cam0": np.zeros((240, 320), np.int32)}, "uint8"),
        (
            {"cam0": np.zeros((240, 320), np.uint8), "cam1": np.zeros((240, 320), np.float32)},
            "mix",
        ),
        ({"cam9": np.zeros((240, 320), np.uint8)}, "not in the rig"),
        ({"cam0": [[0.0]]}, "ThermalFrame"),
        ([np.zeros((240, 320))], "FrameSet"),
    ],
)
def test_bad_frames_raise(stitcher, frames, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        stitcher.compose(frames)


def test_panorama_currency_validates() -> None:
    cam = CylindricalCamera((64, 16))
    img, mask = np.zeros((16, 64), np.uint8), np.ones((16, 64), bool)
    assert Panorama(img, mask, cam).coverage == 1.0
    with pytest.raises(InvalidInputError, match="shape"):
        Panorama(np.zeros((15, 64), np.uint8), mask, cam)
    with pytest.raises(InvalidInputError, match="valid_mask"):
        Panorama(img, mask.astype(np.uint8), cam)
    with pytest.raises(InvalidInputError, match="uint8"):
        Panorama(img.astype(np.int16), mask, cam)
    with pytest.raises(InvalidInputError, match="source_camera"):
        Panorama(img, mask, cam, np.zeros((16, 64), np.int32))


def test_stitcher_parameters_are_checked(rig) -> None:
    with pytest.raises(InvalidInputError, match="interpolation"):
        Stitcher(rig, interpolation="cubic-ish")
    with pytest.raises(InvalidInputError, match="projection_radius_m"):
        Stitcher(rig, projection_radius_m=-1.0)
    with pytest.raises(InvalidInputError, match="Rig"):
        Stitcher("rig.yaml")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="width_px"):
        panorama_camera_for_rig(rig, width_px=4)
