"""The checked-in generated code is what ``proto/generate.py`` makes of the ``.proto`` files."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHECKED_IN = ROOT / "src" / "thermokit" / "transport" / "_pb"


def _generate_module():
    spec = importlib.util.spec_from_file_location(
        "_thermokit_proto_generate", ROOT / "proto" / "generate.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_regenerating_changes_nothing(tmp_path: Path) -> None:
    pytest.importorskip(
        "grpc_tools",
        reason="grpcio-tools (dev extra) is not installed: cannot regenerate the protobuf code",
    )
    generate = _generate_module()
    written = generate.generate(tmp_path)
    names = sorted(p.name for p in written)
    assert names == ["internal_pb2.py", "internal_pb2.pyi", "node_pb2.py", "node_pb2.pyi"]
    checked_in = sorted(p.name for p in CHECKED_IN.glob("*_pb2.py*"))
    assert checked_in == names, (
        "generated files were added or removed: run python proto/generate.py"
    )
    stale = [
        name for name in names if (tmp_path / name).read_bytes() != (CHECKED_IN / name).read_bytes()
    ]
    assert stale == [], (
        f"{stale} differ from what proto/generate.py makes of proto/: run "
        "`python proto/generate.py` and commit the result (with grpcio-tools 1.85.*)"
    )


def test_the_generated_module_is_the_schema() -> None:
    from thermokit.transport import pb

    assert pb.DESCRIPTOR.name == "thermokit/node/v1/node.proto"
    assert pb.DESCRIPTOR.package == "thermokit.node.v1"
    payloads = pb.Envelope.DESCRIPTOR.oneofs_by_name["payload"].fields
    assert [f.name for f in payloads] == [
        "ooi_batch",
        "event_batch",
        "health",
        "data_lost",
        "live_positions",
    ]


def test_field_numbers_are_the_published_ones() -> None:
    """Renumbering breaks every deployed node and central: these numbers never change."""
    from thermokit.transport import pb

    numbers = {f.name: f.number for f in pb.Envelope.DESCRIPTOR.fields}
    assert numbers == {
        "schema_version": 1,
        "node_id": 2,
        "boot_epoch": 3,
        "seq": 4,
        "sensor_time_s": 5,
        "wall_time_unix_ns": 6,
        "ooi_batch": 10,
        "event_batch": 11,
        "health": 12,
        "data_lost": 13,
        "live_positions": 14,
    }
    assert {f.name: f.number for f in pb.Ack.DESCRIPTOR.fields} == {
        "schema_version": 1,
        "node_id": 2,
        "central_time_unix_ns": 3,
        "acked": 10,
    }
    assert dict(pb.EventKind.items()) == {
        "EVENT_KIND_UNSPECIFIED": 0,
        "EVENT_KIND_ENTER": 1,
        "EVENT_KIND_LEAVE": 2,
        "EVENT_KIND_DWELL": 3,
        "EVENT_KIND_COUNT": 4,
        "EVENT_KIND_CROSS": 5,
        "EVENT_KIND_DATA_LOST": 6,
    }
    assert dict(pb.ObjectClass.items()) == {
        "OBJECT_CLASS_UNSPECIFIED": 0,
        "OBJECT_CLASS_PERSON": 1,
        "OBJECT_CLASS_CAR": 2,
        "OBJECT_CLASS_DEBRIS": 3,
        "OBJECT_CLASS_UNKNOWN": 4,
    }


def test_internal_field_numbers_are_the_published_ones() -> None:
    """Renumbering breaks a node whose processes restart one by one: fixed numbers too."""
    from thermokit.transport._pb import internal_pb2 as ipb

    assert ipb.DESCRIPTOR.name == "thermokit/node/v1/internal.proto"
    assert ipb.DESCRIPTOR.package == "thermokit.node.v1"
    assert {f.name: f.number for f in ipb.CameraObservations.DESCRIPTOR.fields} == {
        "schema_version": 1,
        "camera_id": 2,
        "frame_index": 3,
        "time_s": 4,
        "capture_monotonic_s": 5,
        "process_s": 6,
        "incarnation": 7,
        "observations": 10,
    }
    assert [f.name for f in ipb.Report.DESCRIPTOR.oneofs_by_name["body"].fields] == [
        "chain",
        "fusion",
    ]
    assert {f.name: f.number for f in ipb.Control.DESCRIPTOR.fields} == {
        "schema_version": 1,
        "stop": 10,
        "status": 11,
        "start": 12,
    }


@pytest.mark.parametrize("proto", ["node.proto", "internal.proto"])
def test_every_field_is_commented_and_named_with_a_unit(proto: str) -> None:
    """Each field of the .proto has a comment; floating-point fields carry a unit suffix."""
    text = (ROOT / "proto" / "thermokit" / "node" / "v1" / proto).read_text()
    lines = text.splitlines()
    field = re.compile(r"^\s+(?:optional |repeated )?([\w.<>, ]+?) (\w+) = \d+;")
    uncommented, unitless, seen = [], [], 0
    for i, line in enumerate(lines):
        m = field.match(line)
        if m is None:
            continue
        seen += 1
        if not lines[i - 1].strip().startswith("//"):
            uncommented.append(line.strip())
        kind, name = m.groups()
        unitless_ok = name in ("confidence", "cpu_percent", "double_value")
        if (
            kind == "double"
            and not unitless_ok
            and not re.search(r"_(m|s|c|m2|px|deg|m_per_s)$", name)
        ):
            unitless.append(name)
    assert seen > {"node.proto": 80, "internal.proto": 50}[proto]  # the pattern finds them
    assert uncommented == []
    assert unitless == []
