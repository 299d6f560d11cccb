"""The probe: found / not found, spread, ring; pose CSV; the ZeroMQ source."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from tests.sar import _scene
from thermokit import InvalidInputError, ThermokitIOError
from thermokit.sar import Probe, SarProjection, ZmqProbeSource, read_probe_csv


@pytest.fixture(scope="module")
def plane():
    setup = _scene.small_setup()
    depth, thermal = _scene.plane_frames(setup)
    return setup, SarProjection(setup)(depth, thermal)


def test_probe_found_on_the_surface(plane) -> None:
    setup, frame = plane
    probe = Probe(setup.depth, setup.projector, setup.projector_from_depth, tolerance_m=0.02,
                  radius_m=0.05)  # fmt: skip
    # a point on the plane, 5 mm off it along the normal
    ray = setup.depth.unproject(np.array([[30.0, 22.0]]))[0]
    on = ray * _scene.PLANE_D / (ray @ _scene.PLANE_N)
    tip = on + 0.005 * _scene.PLANE_N
    r = probe.read(frame, tip)
    assert r.found and r.distance_m < 0.02
    assert r.n_points > 1
    truth = float(_scene.field_c(on[None])[0])
    assert abs(r.temperature_c - truth) < 0.5  # neighbourhood mean of a linear field
    assert r.spread_c > 0 and r.min_c < r.temperature_c < r.max_c
    assert "°C" in r.message
    ringed = probe.highlight(frame.image_rgb, r)
    changed = np.any(ringed != frame.image_rgb, axis=-1)
    assert changed.sum() > 20
    assert (ringed[changed] == 255).all(-1).any()  # the white ring


def test_probe_no_data_here(plane) -> None:
    setup, frame = plane
    probe = Probe(setup.depth, setup.projector, setup.projector_from_depth, tolerance_m=0.02)
    for tip in ([0.0, 0.0, 0.6], [5.0, 0.0, 1.3], [0.0, 0.0, -1.0]):  # in the air, outside, behind
        r = probe.read(frame, tip)
        assert not r.found and r.message == "no data here" and np.isnan(r.temperature_c)
        assert np.array_equal(probe.highlight(frame.image_rgb, r), frame.image_rgb)
    with pytest.raises(InvalidInputError, match="3 finite"):
        probe.read(frame, [0.0, np.nan, 1.0])
    with pytest.raises(InvalidInputError, match="tolerance_m"):
        Probe(setup.depth, setup.projector, setup.projector_from_depth, tolerance_m=0)


def test_probe_tracker_frame(plane) -> None:
    setup, frame = plane
    ray = setup.depth.unproject(np.array([[30.0, 22.0]]))[0]
    on = ray * _scene.PLANE_D / (ray @ _scene.PLANE_N)
    depth_from_tracker = np.eye(4)
    depth_from_tracker[:3, 3] = (1.0, 2.0, 3.0)
    probe = Probe(setup.depth, setup.projector, setup.projector_from_depth,
                  depth_from_tracker=depth_from_tracker)  # fmt: skip
    r = probe.read(frame, on - depth_from_tracker[:3, 3])
    assert r.found and r.distance_m < 1e-2


def test_read_probe_csv(tmp_path) -> None:
    p = tmp_path / "poses.csv"
    p.write_text("time_s,x_m,y_m,z_m,qx,qy,qz,qw\n0.5,0.1,0.2,1.5,0,0,0,1\n\n1.0,0,0,1,0,0,0,1\n")
    poses = read_probe_csv(p)
    assert [q.time_s for q in poses] == [0.5, 1.0] and poses[0].point == (0.1, 0.2, 1.5)
    p.write_text("time_s,x_m,y_m\n0,0,0\n")
    with pytest.raises(ThermokitIOError, match="lacks the column"):
        read_probe_csv(p)
    p.write_text("time_s,x_m,y_m,z_m\n0,0,zero,1\n")
    with pytest.raises(ThermokitIOError, match="line 2"):
        read_probe_csv(p)
    with pytest.raises(ThermokitIOError, match="does not exist"):
        read_probe_csv(tmp_path / "missing.csv")


def test_zmq_probe_source() -> None:
    zmq = pytest.importorskip("zmq")
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.setsockopt(zmq.LINGER, 0)
    pub.bind("inproc://probe-test")
    src = ZmqProbeSource("inproc://probe-test", context=ctx)
    try:
        got = None
        deadline = time.monotonic() + 5.0
        while got is None and time.monotonic() < deadline:  # slow joiner: resend until heard
            pub.send(b"not json")
            pub.send(json.dumps({"time_s": 1.5, "x_m": 0.1, "y_m": 0.2, "z_m": 1.4}).encode())
            got = src.poll(50)
        assert got is not None and got.time_s == 1.5 and got.point == (0.1, 0.2, 1.4)
        assert src.bad_messages >= 1
    finally:
        src.close()
        pub.close()
        ctx.term()
