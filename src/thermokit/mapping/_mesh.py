"""Triangle meshes from the TSDF: marching cubes, quadric decimation, clean-up."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.mapping._open3d import open3d


@dataclass(eq=False)
class Mesh:
    """A triangle mesh in the map (world) frame.

    Attributes
    ----------
    vertices_m : (N, 3) float64, metres, world frame
    triangles : (M, 3) int64 vertex indices
    colours_rgb : (N, 3) uint8 or None
    normals : (N, 3) float64 unit vertex normals or None
    properties : name → (N,) float per-vertex values (``temperature`` …)
    """

    vertices_m: np.ndarray
    triangles: np.ndarray
    colours_rgb: np.ndarray | None = None
    normals: np.ndarray | None = None
    properties: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.vertices_m = np.asarray(self.vertices_m, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        n = len(self.vertices_m)
        if len(self.triangles) and (self.triangles.min() < 0 or self.triangles.max() >= n):
            raise InvalidInputError(f"triangle indices must lie in [0, {n})")
        if self.colours_rgb is not None and np.shape(self.colours_rgb) != (n, 3):
            raise InvalidInputError(
                f"colours_rgb must be ({n}, 3), got {np.shape(self.colours_rgb)}"
            )

    @classmethod
    def from_ply(cls, path: str | Path) -> Mesh:
        """Read a PLY mesh as ``thermokit map`` writes it.

        Positions, triangles, ``red`` / ``green`` / ``blue`` colours, ``nx`` / ``ny`` / ``nz``
        normals, and every other vertex property as a float ``properties`` entry
        (``temperature`` …).

        Raises
        ------
        ThermokitIOError
            Missing, truncated or malformed file.
        """
        from thermokit.io import read_ply

        verts, tris, props = read_ply(path)
        rgb = None
        if all(k in props for k in ("red", "green", "blue")):
            rgb = np.stack([props.pop(k) for k in ("red", "green", "blue")], axis=1)
            rgb = np.clip(rgb, 0, 255).astype(np.uint8)
        normals = None
        if all(k in props for k in ("nx", "ny", "nz")):
            normals = np.stack([props.pop(k) for k in ("nx", "ny", "nz")], axis=1)
        props.pop("alpha", None)
        return cls(
            verts,
            tris,
            colours_rgb=rgb,
            normals=normals,
            properties={k: np.asarray(v, dtype=np.float64) for k, v in props.items()},
        )

    def __len__(self) -> int:
        return len(self.vertices_m)

    def to_legacy(self) -> Any:
        """An ``open3d.geometry.TriangleMesh`` (positions, triangles, colours, normals)."""
        o3d = open3d()

        m = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(self.vertices_m),
            o3d.utility.Vector3iVector(self.triangles.astype(np.int32)),
        )
        if self.colours_rgb is not None:
            m.vertex_colors = o3d.utility.Vector3dVector(
                self.colours_rgb.astype(np.float64) / 255.0
            )
        if self.normals is not None:
            m.vertex_normals = o3d.utility.Vector3dVector(self.normals)
        return m

    def surface_area_m2(self) -> float:
        """Total triangle area, square metres."""
        v = self.vertices_m[self.triangles]
        return float(
            0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum()
        )


def _from_legacy(m: Any) -> Mesh:
    m.compute_vertex_normals()
    colours = None
    if m.has_vertex_colors():
        colours = np.clip(np.rint(np.asarray(m.vertex_colors) * 255.0), 0, 255).astype(np.uint8)
    return Mesh(
        np.asarray(m.vertices).copy(),
        np.asarray(m.triangles).astype(np.int64),
        colours,
        np.asarray(m.vertex_normals).copy(),
    )


def extract_mesh(
    grid: Any, *, weight_threshold: float = 3.0, max_triangles: int | None = 400_000
) -> Mesh:
    """Marching cubes on a VoxelBlockGrid, then quadric decimation and clean-up.

    Parameters
    ----------
    grid : open3d.t.geometry.VoxelBlockGrid (with ``tsdf``, ``weight``, ``color``)
    weight_threshold : voxels observed fewer times than this are left out (noise, one-off
        glimpses).
    max_triangles : decimate (Open3D ``simplify_quadric_decimation``) to at most this many
        triangles; None: keep marching cubes' full resolution.

    Raises
    ------
    ThermokitError
        The TSDF holds no surface (nothing integrated, or every voxel under the threshold).
    """
    if max_triangles is not None and max_triangles < 4:
        raise InvalidInputError(f"max_triangles must be >= 4 or None, got {max_triangles}")
    mesh_t = grid.extract_triangle_mesh(weight_threshold=float(weight_threshold))
    legacy = mesh_t.to_legacy()
    if len(legacy.triangles) == 0:
        raise ThermokitError(
            "the TSDF holds no surface: nothing was integrated, or every voxel was seen fewer "
            f"than weight_threshold={weight_threshold} times (lower it: --weight-threshold)"
        )
    legacy.remove_degenerate_triangles()
    legacy.remove_duplicated_triangles()
    legacy.remove_duplicated_vertices()
    if max_triangles is not None and len(legacy.triangles) > max_triangles:
        legacy = legacy.simplify_quadric_decimation(target_number_of_triangles=int(max_triangles))
        legacy.remove_degenerate_triangles()
    legacy.remove_unreferenced_vertices()
    return _from_legacy(legacy)
