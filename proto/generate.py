"""Regenerate the Python code of the node protocol: ``python proto/generate.py``.

Runs ``grpc_tools.protoc`` (the ``dev`` extra pins ``grpcio-tools`` to one minor release, so
that the output is reproducible) on every ``.proto`` file under ``proto/`` and writes the
messages (``*_pb2.py``) and their type stubs (``*_pb2.pyi``) into
``src/thermokit/transport/_pb/``. The check that the checked-in files match is
``tests/transport/test_generated.py``; the protocol is described in ``docs/protocol.md``.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROTO_ROOT = ROOT / "proto"
#: Where the generated modules live (a private package of the transport capability).
OUT = ROOT / "src" / "thermokit" / "transport" / "_pb"


def proto_files(proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Every ``.proto`` file under ``proto_root``, sorted."""
    return sorted(proto_root.rglob("*.proto"))


def generate(out: Path, proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Generate ``*_pb2.py`` / ``*_pb2.pyi`` for every ``.proto`` into the flat folder ``out``.

    The files are compiled with ``proto_root`` as the import root, so each keeps its full
    name (``thermokit/node/v1/node.proto``) in protobuf's descriptor pool; the outputs are
    then moved into ``out`` (one flat folder: the schema is one file without imports).
    Returns the written files.
    """
    try:
        from grpc_tools import protoc
    except ImportError as exc:  # pragma: no cover - the dev extra installs it
        raise SystemExit(
            "grpc_tools is not installed: pip install -e '.[dev]' (grpcio-tools)"
        ) from exc
    files = proto_files(proto_root)
    if not files:
        raise SystemExit(f"no .proto files under {proto_root}")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        args = [
            "grpc_tools.protoc",
            f"-I{proto_root}",
            f"--python_out={tmp}",
            f"--pyi_out={tmp}",
            *(str(f.relative_to(proto_root)) for f in files),
        ]
        code = protoc.main(args)
        if code != 0:
            raise SystemExit(f"protoc failed (exit {code}): {' '.join(args)}")
        for f in files:
            stem = f.relative_to(proto_root).with_suffix("")
            for suffix in ("_pb2.py", "_pb2.pyi"):
                src = Path(tmp) / f"{stem}{suffix}"
                dst = out / src.name
                shutil.copyfile(src, dst)
                written.append(dst)
    return written


def main() -> int:
    """Regenerate into ``src/thermokit/transport/_pb`` and list the written files."""
    for path in generate(OUT):
        print(path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
