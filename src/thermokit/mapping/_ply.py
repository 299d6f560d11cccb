"""Binary PLY triangle meshes with named float vertex properties (numpy only).

Open3D's mesh writers drop custom vertex attributes (``temperature``), so the map's PLY is
written here; the reader reads what this writer and common tools write (binary little /
big endian and ASCII; vertex properties of any scalar type; faces as lists).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import ThermokitIOError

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


def write_ply(
    path: str | Path,
    vertices_m: np.ndarray,
    triangles: np.ndarray,
    *,
    colours_rgb: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    properties: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write a binary little-endian PLY mesh.

    Parameters
    ----------
    vertices_m : (N, 3) float, metres (written as float32 x, y, z)
    triangles : (M, 3) int vertex indices
    colours_rgb : (N, 3) uint8 or None (``red green blue``)
    normals : (N, 3) float or None (``nx ny nz``)
    properties : name → (N,) float arrays, written as float32 vertex properties
    """
    path = Path(path)
    v = np.asarray(vertices_m, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    fields: list[tuple[str, str]] = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    cols: list[np.ndarray] = [v[:, 0], v[:, 1], v[:, 2]]
    if normals is not None:
        nn = np.asarray(normals, dtype=np.float64).reshape(n, 3)
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
        cols += [nn[:, 0], nn[:, 1], nn[:, 2]]
    if colours_rgb is not None:
        c = np.asarray(colours_rgb, dtype=np.uint8).reshape(n, 3)
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        cols += [c[:, 0], c[:, 1], c[:, 2]]
    for name, values in (properties or {}).items():
        arr = np.asarray(values, dtype=np.float32).reshape(-1)
        if len(arr) != n:
            raise ThermokitIOError(f"property {name!r} has {len(arr)} values for {n} vertices")
        fields.append((name, "<f4"))
        cols.append(arr)
    vert = np.empty(n, dtype=fields)
    for (name, _), col in zip(fields, cols, strict=True):
        vert[name] = col
    face = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = f
    ply_type = {"<f4": "float", "u1": "uchar"}
    header = [
        "ply",
        "format binary_little_endian 1.0",
        "comment thermokit mapping",
        f"element vertex {n}",
    ]
    header += [f"property {ply_type[t]} {name}" for name, t in fields]
    header += [f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())
    return path


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Read a PLY triangle mesh.

    Returns
    -------
    vertices_m : (N, 3) float64
    triangles : (M, 3) int64 (polygons with more corners are fanned into triangles)
    properties : every other vertex property by name, (N,) float64 (``red`` … included)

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
    return v, {
        k: np.asarray(c, dtype=np.float64) for k, c in cols.items() if k not in {"x", "y", "z"}
    }
