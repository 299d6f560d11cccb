"""Binary PLY triangle meshes with named vertex properties (numpy only).

The simulator's truth meshes (``groundtruth/scene.ply``) and the map's meshes carry a
temperature per vertex, which Open3D's mesh writers drop; both are written here. The
reader reads what this writer and common tools write (binary little / big endian and ASCII;
vertex properties of any scalar type, kept in their type; faces as lists, polygons fanned
into triangles).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


_PLY_NAME = {"<f4": "float", "<i4": "int", "u1": "uchar"}


def write_ply(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    properties: Mapping[str, np.ndarray] | None = None,
    *,
    colours_rgb: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    comment: str | None = None,
) -> Path:
    """Write a triangle mesh as binary little-endian PLY.

    Parameters
    ----------
    vertices : (V, 3) float, metres (written as float32 x, y, z)
    faces : (F, 3) int vertex indices
    properties : name → (V,) array per vertex; integer arrays are written as int32, all
        others as float32 (e.g. ``temperature`` in °C)
    colours_rgb : (V, 3) uint8 (``red green blue``), optional
    normals : (V, 3) float (``nx ny nz``), optional
    comment : one line of ASCII for the header

    Raises
    ------
    InvalidInputError
        Arrays of the wrong shape, face indices outside the vertices, a multi-line comment.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidInputError(f"vertices must be (V, 3), got {v.shape}")
    n = len(v)
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= n)):
        raise InvalidInputError(f"faces must be (F, 3) indices into {n} vertices")
    fields: list[tuple[str, str]] = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    cols: list[np.ndarray] = [v[:, 0], v[:, 1], v[:, 2]]
    for name, arr, dt in (("n", normals, "<f4"), ("", colours_rgb, "u1")):
        if arr is None:
            continue
        a = np.asarray(arr)
        if a.shape != (n, 3):
            what = "normals" if name else "colours_rgb"
            raise InvalidInputError(f"{what} must be ({n}, 3), got {a.shape}")
        names = ("nx", "ny", "nz") if name else ("red", "green", "blue")
        fields += [(k, dt) for k in names]
        cols += [a[:, i] for i in range(3)]
    for name, values in (properties or {}).items():
        a = np.asarray(values)
        if a.shape != (n,):
            raise InvalidInputError(f"property {name!r} must be ({n},), got {a.shape}")
        fields.append((name, "<i4" if np.issubdtype(a.dtype, np.integer) else "<f4"))
        cols.append(a)
    vert = np.empty(n, np.dtype(fields))
    for (name, dt), c in zip(fields, cols, strict=True):
        vert[name] = np.asarray(c).astype(dt)
    face = np.empty(len(f), np.dtype([("n", "u1"), ("i", "<i4", (3,))]))
    face["n"] = 3
    face["i"] = f
    header = ["ply", "format binary_little_endian 1.0"]
    if comment:
        if not comment.isascii() or "\n" in comment:
            raise InvalidInputError(f"a PLY comment must be one line of ASCII, got {comment!r}")
        header.append(f"comment {comment}")
    header.append(f"element vertex {n}")
    header += [f"property {_PLY_NAME[dt]} {name}" for name, dt in fields]
    header += [f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        out.write(vert.tobytes())
        out.write(face.tobytes())
    return p


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Read a PLY triangle mesh.

    Returns
    -------
    vertices_m : (N, 3) float64
    triangles : (M, 3) int64 (polygons with more corners are fanned into triangles)
    properties : every other vertex property by name, (N,) in its stored type (``red`` …
        included; ASCII files: float64)

    Raises
    ------
    ThermokitIOError
        Missing, truncated or malformed file.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ThermokitIOError(f"cannot read {path}: {exc}") from exc
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ThermokitIOError(f"{path} is not a PLY file (no 'ply' magic / end_header)")
    body_start = data.index(b"\n", end) + 1
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    fmt = ""
    elements: list[tuple[str, int, list[tuple[str, str, str | None]]]] = []
    for line in lines:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property" and elements:
            if parts[1] == "list":
                elements[-1][2].append((parts[4], _TYPES[parts[3]], _TYPES[parts[2]]))
            else:
                elements[-1][2].append((parts[2], _TYPES[parts[1]], None))
    if fmt not in ("binary_little_endian", "binary_big_endian", "ascii"):
        raise ThermokitIOError(f"{path}: unsupported PLY format {fmt!r}")
    order = "<" if fmt == "binary_little_endian" else ">"
    vertices = np.zeros((0, 3))
    triangles = np.zeros((0, 3), dtype=np.int64)
    props: dict[str, np.ndarray] = {}
    arr: Any
    try:
        if fmt == "ascii":
            tokens = data[body_start:].split()
            pos = 0
            for name, count, fields in elements:
                if name == "vertex":
                    k = len(fields)
                    arr = np.array(tokens[pos : pos + k * count], dtype=np.float64).reshape(
                        count, k
                    )
                    pos += k * count
                    cols = {f[0]: arr[:, i] for i, f in enumerate(fields)}
                    vertices, props = _split_vertex(cols)
                elif name == "face":
                    tris = []
                    for _ in range(count):
                        m = int(tokens[pos])
                        idx = [int(t) for t in tokens[pos + 1 : pos + 1 + m]]
                        pos += 1 + m
                        tris += [(idx[0], idx[j], idx[j + 1]) for j in range(1, m - 1)]
                    triangles = np.array(tris, dtype=np.int64).reshape(-1, 3)
                else:
                    pos += len(fields) * count
        else:
            pos = body_start
            for name, count, fields in elements:
                if any(f[2] is not None for f in fields):
                    if len(fields) != 1:
                        raise ThermokitIOError(f"{path}: element {name} mixes lists and scalars")
                    _, item, count_t = fields[0]
                    assert count_t is not None
                    ct, it = np.dtype(order + count_t), np.dtype(order + item)
                    first = np.frombuffer(data, ct, 1, pos)[0] if count else 3
                    rec = np.dtype([("n", ct), ("i", it, (int(first),))])
                    arr = np.frombuffer(data, rec, count, pos)
                    if count and np.any(arr["n"] != first):
                        raise ThermokitIOError(f"{path}: faces of mixed sizes are not supported")
                    pos += rec.itemsize * count
                    if name == "face":
                        idx = arr["i"].astype(np.int64)
                        triangles = (
                            np.concatenate(
                                [idx[:, [0, j, j + 1]] for j in range(1, idx.shape[1] - 1)]
                            )
                            if idx.shape[1] >= 3
                            else np.zeros((0, 3), dtype=np.int64)
                        )
                else:
                    rec = np.dtype([(f[0], order + f[1]) for f in fields])
                    arr = np.frombuffer(data, rec, count, pos)
                    pos += rec.itemsize * count
                    if name == "vertex":
                        vertices, props = _split_vertex({f[0]: arr[f[0]] for f in fields})
    except (ValueError, IndexError) as exc:
        raise ThermokitIOError(f"{path} is truncated or malformed: {exc}") from exc
    return vertices, triangles, props


def _split_vertex(cols: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if not all(k in cols for k in "xyz"):
        raise ThermokitIOError("PLY vertex element has no x, y, z")
    v = np.stack([cols["x"], cols["y"], cols["z"]], axis=1).astype(np.float64)
    return v, {k: np.array(c) for k, c in cols.items() if k not in {"x", "y", "z"}}
