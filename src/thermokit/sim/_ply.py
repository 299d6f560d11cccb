"""A small binary little-endian PLY writer and reader for triangle meshes with vertex scalars.

Vertices carry ``x, y, z`` (float32) and any number of extra per-vertex properties (float32
or int32, e.g. ``temperature`` in °C); faces are triangles (``uchar`` count, ``int``
indices). The format is the one Open3D, trimesh, MeshLab and CloudCompare read.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError

_PLY_TYPES = {
    np.dtype("<f4"): "float",
    np.dtype("<f8"): "double",
    np.dtype("<i4"): "int",
    np.dtype("<u1"): "uchar",
    np.dtype("<i2"): "short",
    np.dtype("<u2"): "ushort",
    np.dtype("<u4"): "uint",
    np.dtype("<i1"): "char",
}
_FROM_PLY = {
    "float": "<f4",
    "float32": "<f4",
    "double": "<f8",
    "float64": "<f8",
    "int": "<i4",
    "int32": "<i4",
    "uint": "<u4",
    "uint32": "<u4",
    "uchar": "<u1",
    "uint8": "<u1",
    "char": "<i1",
    "int8": "<i1",
    "short": "<i2",
    "int16": "<i2",
    "ushort": "<u2",
    "uint16": "<u2",
}


def write_ply(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    properties: Mapping[str, np.ndarray] | None = None,
    *,
    comment: str | None = None,
) -> Path:
    """Write a triangle mesh as binary little-endian PLY.

    Parameters
    ----------
    vertices : (V, 3) float, metres (written as float32)
    faces : (F, 3) int vertex indices
    properties : name → (V,) array per vertex; float arrays are written as float32,
        integer arrays as int32
    comment : one line for the header
    """
    v = np.asarray(vertices, np.float32)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidInputError(f"vertices must be (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= len(v))):
        raise InvalidInputError(f"faces must be (F, 3) indices into {len(v)} vertices")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    cols = [v[:, 0], v[:, 1], v[:, 2]]
    for name, values in (properties or {}).items():
        a = np.asarray(values)
        if a.shape != (len(v),):
            raise InvalidInputError(f"property {name!r} must be ({len(v)},), got {a.shape}")
        dt = "<i4" if np.issubdtype(a.dtype, np.integer) else "<f4"
        fields.append((name, dt))
        cols.append(a.astype(dt))
    vert = np.empty(len(v), np.dtype(fields))
    for (name, _), c in zip(fields, cols, strict=True):
        vert[name] = c
    face = np.empty(len(f), np.dtype([("n", "<u1"), ("i", "<i4", (3,))]))
    face["n"] = 3
    face["i"] = f
    header = ["ply", "format binary_little_endian 1.0"]
    if comment:
        if not comment.isascii() or "\n" in comment:
            raise InvalidInputError(f"a PLY comment must be one line of ASCII, got {comment!r}")
        header.append(f"comment {comment}")
    header.append(f"element vertex {len(v)}")
    header += [f"property {_PLY_TYPES[np.dtype(dt)]} {name}" for name, dt in fields]
    header += [f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        out.write(vert.tobytes())
        out.write(face.tobytes())
    return p


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Read a binary little-endian triangle PLY (as :func:`write_ply` writes it).

    Returns
    -------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    properties : every other vertex property by name, (V,)
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ThermokitIOError(f"cannot read {p}: {exc}") from exc
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply") or end < 0:
        raise ThermokitIOError(f"{p} is not a PLY file (no 'ply' … 'end_header')")
    lines = data[:end].decode("ascii", "replace").splitlines()
    if "format binary_little_endian 1.0" not in lines:
        raise ThermokitIOError(f"{p}: only binary_little_endian PLY is supported")
    elements: list[tuple[str, int, list[tuple[str, ...]]]] = []
    for line in lines:
        tok = line.split()
        if tok[:1] == ["element"]:
            elements.append((tok[1], int(tok[2]), []))
        elif tok[:1] == ["property"] and elements:
            elements[-1][2].append(tuple(tok[1:]))
    offset = end + len(b"end_header\n")
    vertices = np.zeros((0, 3))
    faces = np.zeros((0, 3), np.int64)
    props: dict[str, np.ndarray] = {}
    for name, count, fields in elements:
        if name == "vertex":
            dt = np.dtype([(f[1], _FROM_PLY[f[0]]) for f in fields])
            vert = np.frombuffer(data, dt, count, offset)
            offset += dt.itemsize * count
            vertices = np.stack([vert["x"], vert["y"], vert["z"]], 1).astype(np.float64)
            props = {n: np.array(vert[n]) for n in dt.names or () if n not in ("x", "y", "z")}
        elif name == "face":
            if len(fields) != 1 or fields[0][:3] != ("list", "uchar", "int"):
                raise ThermokitIOError(f"{p}: faces must be 'list uchar int vertex_indices'")
            dt = np.dtype([("n", "<u1"), ("i", "<i4", (3,))])
            face = np.frombuffer(data, dt, count, offset)
            if count and np.any(face["n"] != 3):
                raise ThermokitIOError(f"{p}: only triangle faces are supported")
            offset += dt.itemsize * count
            faces = face["i"].astype(np.int64)
        else:
            raise ThermokitIOError(f"{p}: unexpected element {name!r}")
    return vertices, faces, props
