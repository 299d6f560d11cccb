"""The fusion stage: association across cameras, stable ids, classes, parked cars, rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.node.synth import mast
from tests.node.truth import PoseGround
from thermokit import ThermokitError
from thermokit.fusion import (
    Fusion,
    FusionConfig,
    Observation,
    RuleSet,
    SiteAnchor,
    classify,
    event_record,
)

LOT = {"zones": [{"name": "lot", "polygon": [[10, -5], [20, -5], [20, 5], [10, 5]]}],
       "enter_frames": 2, "leave_frames": 2, "startup_s": 0.3}  # fmt: skip


BOX = (100.0, 80.0, 110.0, 120.0)


def obs(
    cam: str, k: int, x: float, y: float, sigma: float = 0.1, area: float = 1.2,
    temp: float = float("nan"), box: tuple = BOX,
) -> Observation:  # fmt: skip
    return Observation(
        cam, k, 0.1 * k, box, (105.0, 120.0), (x, y, 0.0), "lot", sigma,
        area_m2=area, temp_mean_c=temp, temp_min_c=temp - 2, temp_max_c=temp + 2,
    )  # fmt: skip


def walk(fusion: Fusion, n: int, start: tuple[float, float], v: tuple[float, float],
         cams: tuple[str, ...] = ("thermal", "hdr"), k0: int = 0, **kw: float) -> list:  # fmt: skip
    out = []
    rng = np.random.default_rng(k0)
    for k in range(k0, k0 + n):
        x, y = start[0] + v[0] * 0.1 * (k - k0), start[1] + v[1] * 0.1 * (k - k0)
        o = {c: [obs(c, k, x + rng.normal(0, 0.05), y + rng.normal(0, 0.05), **kw)] for c in cams}
        out.append(fusion.update(0.1 * k, o))
    return out


def test_two_cameras_one_object_one_stable_id_and_an_arrive() -> None:
    anchor = SiteAnchor(48.0, 11.0, 500.0)
    f = Fusion(["thermal", "hdr"], FusionConfig(), RuleSet.from_dict(LOT, anchor), anchor)
    out = walk(f, 40, (6.0, 0.0), (1.3, 0.0), temp=31.0)
    ids = {o.id for oois, _ in out for o in oois}
    assert len(ids) == 1  # both cameras' observations are one object, tracked with one id
    last = out[-1][0][0]
    assert last.cls == "person" and set(last.cameras) == {"thermal", "hdr"}
    assert last.xyz_m[0] == pytest.approx(6.0 + 1.3 * 3.9, abs=0.25)
    assert last.velocity_mps[0] == pytest.approx(1.3, abs=0.3)
    assert last.sigma_m < 0.1 and math.isfinite(last.lat_deg)
    events = [e for _, evs in out for e in evs]
    assert [(e.attributes["type"], e.rule, e.attributes["class"]) for e in events] == [
        ("arrive", "lot", "person")
    ]
    # truth: x = 6 + 0.13 k crosses 10 m at k = 30.8 → t = 3.08 s
    assert events[0].time_s == pytest.approx(3.08, abs=0.25)
    rec = event_record(events[0])
    assert set(rec) >= {"t", "type", "class", "zone", "id", "lat", "lon"} and rec["id"] == last.id


def test_far_apart_observations_are_two_objects_and_gating_uses_sigma() -> None:
    f = Fusion(["thermal", "hdr"])
    f.update(0.0, {"thermal": [obs("thermal", 0, 12, 0)], "hdr": [obs("hdr", 0, 12, 4)]})
    assert f.stats["observations"] == 2
    objs = f._associate({"thermal": [obs("thermal", 0, 12, 0)], "hdr": [obs("hdr", 0, 12, 4)]})
    assert len(objs) == 2
    near = f._associate({"thermal": [obs("thermal", 0, 12, 0)], "hdr": [obs("hdr", 0, 12.3, 0)]})
    assert len(near) == 1 and near[0].sigma < 0.1
    tight = Fusion(["thermal", "hdr"], FusionConfig(model_sigma_m=0.01))
    apart = tight._associate({"thermal": [obs("thermal", 0, 12, 0, sigma=0.02)],
                              "hdr": [obs("hdr", 0, 12.3, 0, sigma=0.02)]})  # fmt: skip
    assert len(apart) == 2  # 0.3 m apart is 10 σ for two 2 cm observations


def test_a_track_that_ends_inside_leaves_dated_when_last_seen() -> None:
    f = Fusion(["thermal"], FusionConfig(max_misses=5), RuleSet.from_dict(LOT, None))
    out = walk(f, 50, (8.0, 0.0), (1.0, 0.0), cams=("thermal",), temp=31.0)
    # the person vanishes at k = 50 (t = 4.9 s last seen) inside the lot
    for k in range(50, 90):  # coast 0.5 s + 2 s waiting to be re-acquired + leave_frames
        out.append(f.update(0.1 * k, {"thermal": []}))
    kinds = [(e.attributes["type"], round(e.time_s, 2)) for _, evs in out for e in evs]
    assert kinds[0][0] == "arrive" and kinds[-1] == ("leave", 4.9)
    assert out[-1][0] == []  # the person is gone


def test_a_parked_car_stays_when_its_detections_stop_and_keeps_its_id() -> None:
    f = Fusion(["thermal"], FusionConfig(max_misses=3), RuleSet.from_dict(LOT, None))
    out = walk(f, 60, (6.0, 0.0), (2.0, 0.0), cams=("thermal",), area=9.0)
    out += walk(f, 20, (6.0 + 2.0 * 5.9, 0.0), (0.0, 0.0), cams=("thermal",), k0=60, area=9.0)
    car_id = out[-1][0][0].id
    for k in range(80, 120):  # absorbed into the background: no detections
        out.append(f.update(0.1 * k, {"thermal": []}))
    assert [o.id for o in out[-1][0]] == [car_id] and out[-1][0][0].cls == "car"
    out += walk(f, 30, (17.8, 0.0), (0.0, 3.0), cams=("thermal",), k0=120, area=9.0)  # drives off
    assert {o.id for o in out[-1][0]} == {car_id}
    types = [e.attributes["type"] for _, evs in out for e in evs]
    assert types == ["arrive", "leave"]  # no leave while parked; one when it drives out


def test_startup_objects_produce_no_arrive_and_positions_fire_at() -> None:
    anchor = SiteAnchor(48.0, 11.0, 500.0)
    lat, lon, _ = anchor.to_wgs84([[15.0, 2.0, 0.0]])
    gate = {"name": "gate", "lat_deg": float(lat[0]), "lon_deg": float(lon[0]), "radius_m": 1.0}
    rules = dict(LOT, positions=[gate])
    f = Fusion(["thermal"], FusionConfig(), RuleSet.from_dict(rules, anchor), anchor)
    out = walk(f, 45, (12.0, 2.0), (1.2, 0.0), cams=("thermal",), temp=31.0)
    types = [(e.attributes["type"], e.rule) for _, evs in out for e in evs]
    assert ("arrive", "lot") not in types  # present from the start
    assert ("at", "gate") in types and ("gone", "gate") in types


def test_estimated_box_for_the_camera_that_missed() -> None:
    cam, wfc = mast()
    wfc2 = wfc.copy()
    wfc2[1, 3] = 0.45  # a second camera 45 cm aside
    g = PoseGround({"thermal": (cam.K, wfc), "hdr": (cam.K, wfc2)})
    f = Fusion(["thermal", "hdr"], ground={"thermal": g, "hdr": g})
    foot = np.array([[14.0, 0.0, 0.0]])
    uv = g.site_to_image("thermal", foot)[0]
    box = (uv[0] - 5, uv[1] - 30, uv[0] + 5, uv[1])
    o = Observation(
        "thermal", 0, 0.0, box, (uv[0], uv[1]), (14.0, 0.0, 0.0), "lot", 0.1, area_m2=1.0
    )
    for k in range(4):
        oois, _ = f.update(0.1 * k, {"thermal": [o]})
    assert oois[0].estimated == ("hdr",)
    est = np.array(oois[0].boxes_px["hdr"])
    want = g.site_to_image("hdr", foot)[0]
    assert 0.5 * (est[0] + est[2]) == pytest.approx(want[0], abs=1.0)
    assert est[3] == pytest.approx(want[1], abs=1.0) and est[3] - est[1] == pytest.approx(30, abs=2)


def test_classify_rule_and_errors() -> None:
    c = FusionConfig()
    assert classify(9.0, 0.0, float("nan"), c) == "car"
    assert classify(1.0, 4.0, 30.0, c) == "car"  # too fast for a person
    assert classify(1.0, 1.0, 31.0, c) == "person"
    assert classify(1.0, 1.0, float("nan"), c) == "unknown"  # no thermal camera saw it
    assert classify(1.0, 0.0, 12.0, c) == "debris"  # ambient, small
    assert classify(0.05, 0.0, 31.0, c) == "debris"
    assert classify(float("nan"), 0.0, 31.0, c) == "unknown"
    f = Fusion(["thermal"])
    with pytest.raises(ThermokitError, match="unknown camera"):
        f.update(0.0, {"color": []})
    with pytest.raises(ThermokitError, match="finite"):
        f.update(float("nan"), {})
    with pytest.raises(ThermokitError, match="at least one camera"):
        Fusion([])


def test_a_person_may_appear_inside_a_car_may_not() -> None:
    f = Fusion(["thermal"], FusionConfig(), RuleSet.from_dict(LOT, None))
    for k in range(10):  # an empty lot first: nothing present at start-up
        f.update(0.1 * k, {"thermal": []})
    out = walk(f, 25, (15.0, 0.0), (0.0, 0.0), cams=("thermal",), k0=10, area=9.0)  # a car
    out += walk(f, 25, (12.0, 2.0), (0.0, 0.5), cams=("thermal",), k0=35, temp=31.0)  # a person
    types = [(e.attributes["type"], e.attributes["class"]) for _, evs in out for e in evs]
    assert ("arrive", "person") in types and ("arrive", "car") not in types
    person = [e for _, evs in out for e in evs if e.attributes["class"] == "person"]
    assert person[0].time_s == pytest.approx(3.5, abs=0.05)  # dated by its first report…
    # … once it is min_age_s old (judged at ~3.5 + confirm + 1 s)


def test_with_host_classes_people_appear_only_at_cars() -> None:
    rules = dict(LOT, host_classes=["car"], host_gate_m=3.0)
    f = Fusion(["thermal"], FusionConfig(), RuleSet.from_dict(rules, None))
    for k in range(10):
        f.update(0.1 * k, {"thermal": []})

    def frame(k: int, people: list[tuple[float, float]]) -> list:
        car = obs("thermal", k, 15.0, 0.0, area=9.0)
        return [car] + [obs("thermal", k, x, y, temp=31.0) for x, y in people]

    out = [f.update(0.1 * k, {"thermal": frame(k, [])}) for k in range(10, 30)]
    # a person in the open (> 3.5 m from the car) and one getting out of it (1.5 m away),
    # both walking off
    out += [f.update(0.1 * k, {"thermal": frame(k, [(15.0, -3.5 - 0.1 * (k - 30)),
                                                    (15.0, 1.5 + 0.12 * (k - 30))])})
            for k in range(30, 60)]  # fmt: skip
    arrivals = [e for _, evs in out for e in evs if e.attributes["type"] == "arrive"]
    assert len(arrivals) == 1 and arrivals[0].attributes["class"] == "person"
    assert arrivals[0].time_s == pytest.approx(3.0, abs=0.05)  # dated by its first detection
    assert 1.0 < arrivals[0].position_xy_m[1] < 4.0
