"""HeightMemory: a track's measured height and width, used when its feet are hidden."""

from __future__ import annotations

import numpy as np
import pytest

from tests.localize.test_localizer import VEHICLE_FROM_RIG
from tests.pano.conftest import rig, stitcher  # noqa: F401  (shared session fixtures)
from tests.tolerances import REMEMBERED_HEIGHT_REL, REMEMBERED_SIZE_REL
from thermokit import InvalidInputError
from thermokit.detect import Detections
from thermokit.geometry import invert_transform
from thermokit.localize import (
    HEIGHT_MEASURED,
    HEIGHT_PRIOR,
    HEIGHT_REMEMBERED,
    HeightMemory,
    Localizer,
)

RADIUS_M = 0.15
HEIGHT_M = 1.62  # well below the rig (1.85 m): the 1.7 m prior is badly off
RATE_HZ = 27.0


def _box(st, centre_xy, height_m: float) -> np.ndarray:
    """Exact box of a cylinder person (radius RADIUS_M) standing at ``centre_xy``, vehicle frame.

    Bottom: the nearest foot point; top: the head top above the centre; sides: the body's
    extremes across the line of sight (at chest height).
    """
    rig_from_vehicle = invert_transform(VEHICLE_FROM_RIG)
    c = np.array([centre_xy[0], centre_xy[1], 0.0])
    rig_xy = VEHICLE_FROM_RIG[:2, 3]
    towards = (c[:2] - rig_xy) / np.linalg.norm(c[:2] - rig_xy)
    across = np.array([-towards[1], towards[0], 0.0])
    pts = np.stack([
        c - RADIUS_M * np.r_[towards, 0.0],
        np.r_[c[:2], height_m],
        c + RADIUS_M * across + [0, 0, 1.2],
        c - RADIUS_M * across + [0, 0, 1.2],
    ])  # fmt: skip
    uv, ok = st.project(pts @ rig_from_vehicle[:3, :3].T + rig_from_vehicle[:3, 3])
    assert ok.all()
    return np.array([uv[2:, 0].min(), uv[1, 1], uv[2:, 0].max(), uv[0, 1]])


def _walk() -> np.ndarray:
    """Centres (K, 2): along the car's right side at y = −3.2 m, x from 7 m to 3 m."""
    return np.stack([np.linspace(7.0, 3.0, 60), np.full(60, -3.2)], axis=1)


@pytest.fixture(scope="module")
def scene(stitcher):  # noqa: F811
    """A localizer whose valid mask hides the feet of the person once x < 5 m (a car body)."""
    centres = _walk()
    boxes = np.array([_box(stitcher, c, HEIGHT_M) for c in centres])
    w = stitcher.camera.width
    hidden = centres[:, 0] < 5.0
    # an occluder below the row of the highest hidden foot, over the hidden boxes' columns
    floor = int(np.floor(boxes[hidden, 3].min())) - 2
    cols = np.arange(int(boxes[hidden, 0].min()) - 2, int(np.ceil(boxes[hidden, 2].max())) + 3)
    mask = stitcher.valid_mask.copy()
    mask[floor:, cols % w] = False
    loc = Localizer(stitcher.camera, VEHICLE_FROM_RIG, ray_model=stitcher, valid_mask=mask,
                    body_radius_m=RADIUS_M)  # fmt: skip
    # every box whose feet reach into the occluder loses its bottom there
    hidden = loc.localize(boxes)["fallback_height"]
    clipped = boxes.copy()
    clipped[hidden, 3] = floor - 1.0  # the visible part ends just above the occluder
    assert 10 < hidden.sum() < len(boxes) - 10 and not hidden[:10].any()
    return loc, centres, clipped, hidden


def _tracked(loc: Localizer, box: np.ndarray, tid: int) -> Detections:
    return loc.update(Detections(box[None].astype(np.float32), tracker_id=np.array([tid])))


@pytest.mark.parametrize(
    ("use_width", "tolerance"), [(False, REMEMBERED_HEIGHT_REL), (True, REMEMBERED_SIZE_REL)]
)
def test_remembered_height_when_the_feet_are_hidden(scene, use_width, tolerance) -> None:
    loc, centres, boxes, hidden = scene
    memory = HeightMemory(loc, use_width=use_width)
    rel = []
    for k, (c, box) in enumerate(zip(centres, boxes, strict=True)):
        out = memory.update(_tracked(loc, box, 4), k / RATE_HZ)
        src = out.data["height_source"][0]
        assert src == (HEIGHT_REMEMBERED if hidden[k] else HEIGHT_MEASURED)
        assert bool(out.data["fallback_height"][0]) == hidden[k]
        if hidden[k]:
            assert out.data["valid"][0]
            assert out.data["height_m"][0] == pytest.approx(HEIGHT_M, abs=0.01)
            rel.append(np.linalg.norm(out.data["ground_xy_m"][0] - c) / np.hypot(*c))
            assert np.isfinite(out.data["position_sigma_m"][0])
    assert hidden.sum() > 10 and max(rel) < tolerance
    h, h_sigma, width, _ = memory.estimate(4)
    assert h == pytest.approx(HEIGHT_M, abs=0.01) and width == pytest.approx(2 * RADIUS_M, rel=0.03)
    assert 0 < h_sigma < 0.05


def test_prior_only_for_tracks_never_seen_whole(scene) -> None:
    loc, centres, boxes, hidden = scene
    memory = HeightMemory(loc)
    first = int(np.argmax(hidden))
    errors = []
    for k in range(first, len(boxes)):  # this track starts with its feet already hidden
        out = memory.update(_tracked(loc, boxes[k], 9), k / RATE_HZ)
        assert out.data["height_source"][0] == HEIGHT_PRIOR
        if out.data["valid"][0]:
            c = centres[k]
            errors.append(np.linalg.norm(out.data["ground_xy_m"][0] - c) / np.hypot(*c))
    assert memory.estimate(9) is None
    # the 1.7 m prior is far off for a 1.62 m person (and the remembered height is not)
    assert not errors or np.median(errors) > 5 * REMEMBERED_HEIGHT_REL


def test_feet_hidden_by_an_unknown_object_found_from_the_width(stitcher) -> None:  # noqa: F811
    loc = Localizer(stitcher.camera, VEHICLE_FROM_RIG, ray_model=stitcher,
                    body_radius_m=RADIUS_M)  # fmt: skip
    memory = HeightMemory(loc)
    centres = np.stack([np.linspace(4.5, 4.0, 12), np.full(12, 2.5)], axis=1)
    for k, c in enumerate(centres[:8]):
        memory.update(_tracked(loc, _box(stitcher, c, 1.75), 2), k / RATE_HZ)
    # another object now hides the legs: the box ends at knee height, not at the feet
    rig_from_vehicle = invert_transform(VEHICLE_FROM_RIG)
    for k, c in enumerate(centres[8:], start=8):
        box = _box(stitcher, c, 1.75)
        rig_xy = VEHICLE_FROM_RIG[:2, 3]
        near = c - RADIUS_M * (c - rig_xy) / np.linalg.norm(c - rig_xy)
        knee = rig_from_vehicle @ np.r_[near, 0.5, 1.0]
        box[3] = stitcher.project(knee[None, :3])[0][0, 1]
        plain = _tracked(loc, box, 2)
        naive = np.linalg.norm(plain.data["ground_xy_m"][0] - c) / np.hypot(*c)
        out = memory.update(plain, k / RATE_HZ)
        assert out.data["feet_occluded"][0] and out.data["height_source"][0] == HEIGHT_REMEMBERED
        err = np.linalg.norm(out.data["ground_xy_m"][0] - c) / np.hypot(*c)
        assert naive > 0.3 and err < 0.03


def test_coasted_rows_are_not_remembered_and_untracked_pass(scene) -> None:
    loc, _, boxes, _ = scene
    memory = HeightMemory(loc, min_samples=2)
    d = loc.update(Detections(boxes[:1].astype(np.float32), tracker_id=np.array([5])))
    d.data["coasted"] = np.array([True])
    for k in range(4):
        memory.update(d, k / RATE_HZ)
    assert memory.estimate(5) is None
    untracked = loc.update(Detections(boxes[:2].astype(np.float32)))
    out = memory.update(untracked, 1.0)
    np.testing.assert_array_equal(out.data["ground_xy_m"], untracked.data["ground_xy_m"])
    assert memory.update(loc.update(Detections.empty()), 2.0).data["width_m"].shape == (0,)


def test_bad_input(scene) -> None:
    loc, _, boxes, _ = scene
    with pytest.raises(InvalidInputError, match="Localizer"):
        HeightMemory(object())  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="min_samples"):
        HeightMemory(loc, min_samples=10, window=5)
    with pytest.raises(InvalidInputError, match="occlusion_ratio"):
        HeightMemory(loc, occlusion_ratio=0.9)
    memory = HeightMemory(loc)
    plain = Detections(boxes[:1].astype(np.float32), tracker_id=np.array([1]))
    with pytest.raises(InvalidInputError, match=r"Localizer\.update first"):
        memory.update(plain, 0.0)
    with pytest.raises(InvalidInputError, match="finite"):
        memory.update(loc.update(plain), float("nan"))
    with pytest.raises(InvalidInputError, match="Detections"):
        memory.update(boxes, 0.0)  # type: ignore[arg-type]


def test_localize_with_given_heights_bad_input(scene) -> None:
    loc, _, boxes, hidden = scene
    b = boxes[hidden][:2]
    with pytest.raises(InvalidInputError, match="height_sigma_m is NaN"):
        loc.localize(b, height_m=[1.6, 1.7], height_sigma_m=[np.nan, 0.01])
    with pytest.raises(InvalidInputError, match="needs height_sigma_m"):
        loc.localize(b, height_m=[1.6, 1.7])
    with pytest.raises(InvalidInputError, match="without height_m"):
        loc.localize(b, height_sigma_m=[0.01, 0.01])
    with pytest.raises(InvalidInputError, match="not positive"):
        loc.localize(b, height_m=[-1.0, 1.7], height_sigma_m=[0.01, 0.01])
    with pytest.raises(InvalidInputError, match="shape"):
        loc.localize(b, height_m=[1.6], height_sigma_m=[0.01])
    with pytest.raises(InvalidInputError, match="feet_hidden"):
        loc.localize(b, feet_hidden=np.ones(3, bool))
    # NaN height = not known: the prior, and its σ may then be anything
    out = loc.localize(b, height_m=[np.nan, HEIGHT_M], height_sigma_m=[np.nan, 0.005])
    assert list(out["height_source"]) == [HEIGHT_PRIOR, HEIGHT_REMEMBERED]
    assert out["height_m"][1] == HEIGHT_M or not out["valid"][1]
