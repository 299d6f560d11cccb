"""The ground-truth scene mesh of the ``room`` scenario, with true per-vertex temperatures.

Every visible surface of every part is triangulated on a regular grid of at most
:attr:`MeshSpec.resolution_m` edges (2–3 cm on walls and radiators, 1.5 cm around pipes);
faces that touch a wall or the floor are left out (``MeshSpec.skip_faces``). Each vertex
carries

- ``temperature``: the true physical surface temperature, °C (the part's material
  evaluated at the vertex, exactly what the thermal renderer shades with);
- ``emissivity`` and ``apparent_temperature`` = ε·T + (1 − ε)·T_reflected, °C: what an ideal
  thermal camera reads there;
- ``object_id``: the scene object (wall, radiator, pipe, …).
"""

from __future__ import annotations

import numpy as np

from thermokit.sim._objects import PosedPart, Scene
from thermokit.sim._room_scene import MeshSpec
from thermokit.sim._scene import Box, Cylinder, Rect, Sphere


def _grid(n_a: int, n_b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit-square grid: (V,) a, (V,) b in [0, 1] and (F, 3) triangles."""
    a, b = np.meshgrid(np.linspace(0.0, 1.0, n_a + 1), np.linspace(0.0, 1.0, n_b + 1))
    idx = np.arange((n_a + 1) * (n_b + 1)).reshape(n_b + 1, n_a + 1)
    v00, v10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    v01, v11 = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    return a.ravel(), b.ravel(), faces


def _steps(length: float, res: float) -> int:
    return max(1, int(np.ceil(length / res)))


def _rect(x0: float, y0: float, x1: float, y1: float, res: float) -> tuple[np.ndarray, np.ndarray]:
    a, b, f = _grid(_steps(x1 - x0, res), _steps(y1 - y0, res))
    return np.stack([x0 + a * (x1 - x0), y0 + b * (y1 - y0), np.zeros_like(a)], 1), f


def _box(box: Box, spec: MeshSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    out = []
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        for side, value in (("-", lo[axis]), ("+", hi[axis])):
            if f"{side}{'xyz'[axis]}" in spec.skip_faces:
                continue
            pts, f = _rect(lo[u], lo[v], hi[u], hi[v], spec.resolution_m)
            face = np.empty_like(pts)
            face[:, u], face[:, v], face[:, axis] = pts[:, 0], pts[:, 1], value
            out.append((face, f))
    return out


def _cylinder(cyl: Cylinder, spec: MeshSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    r, res = cyl.radius, spec.resolution_m
    n_around = max(12, _steps(2 * np.pi * r, res))
    a, b, f = _grid(n_around, _steps(cyl.z1 - cyl.z0, res))
    ang = 2 * np.pi * a
    side = np.stack([r * np.cos(ang), r * np.sin(ang), cyl.z0 + b * (cyl.z1 - cyl.z0)], 1)
    out = [(side, f)]
    for name, z in (("-z", cyl.z0), ("+z", cyl.z1)):
        if "caps" in spec.skip_faces or name in spec.skip_faces:
            continue
        rings = _steps(r, res)
        ra, rb, rf = _grid(n_around, rings)
        rad = r * rb
        out.append(
            (
                np.stack(
                    [
                        rad * np.cos(2 * np.pi * ra),
                        rad * np.sin(2 * np.pi * ra),
                        np.full_like(ra, z),
                    ],
                    1,
                ),
                rf,
            )
        )
    return out


def _sphere(sph: Sphere, spec: MeshSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    n = max(12, _steps(2 * np.pi * sph.radius, spec.resolution_m))
    a, b, f = _grid(n, n // 2)
    lon, lat = 2 * np.pi * a, np.pi * (b - 0.5)
    r = sph.radius
    return [
        (
            np.stack(
                [r * np.cos(lat) * np.cos(lon), r * np.cos(lat) * np.sin(lon), r * np.sin(lat)], 1
            ),
            f,
        )
    ]


def part_mesh(part: PosedPart, spec: MeshSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    """Local-frame (V, 3) vertices and (F, 3) triangles of a part's kept surfaces."""
    shape = part.shape
    if isinstance(shape, Rect):
        return [_rect(shape.x0, shape.y0, shape.x1, shape.y1, spec.resolution_m)]
    if isinstance(shape, Box):
        return _box(shape, spec)
    if isinstance(shape, Cylinder):
        return _cylinder(shape, spec)
    if isinstance(shape, Sphere):
        return _sphere(shape, spec)
    return []  # an infinite plane has no mesh


def scene_mesh(
    scene: Scene, meshing: list[MeshSpec], world_from_site: np.ndarray, t_s: float = 0.0
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The scene's surfaces at ``t_s`` as one triangle mesh in the ``world`` frame.

    Parameters
    ----------
    scene : the scene (site frame)
    meshing : one :class:`MeshSpec` per posed part (scene order)
    world_from_site : (4, 4) where the mesh is expressed (the first depth frame's camera)

    Returns
    -------
    vertices : (V, 3) float64, metres, world frame
    faces : (F, 3) int64
    properties : ``temperature``, ``apparent_temperature`` (°C), ``emissivity`` (float32) and
        ``object_id`` (int32), each (V,)
    """
    verts, faces, temps, emis, ids = [], [], [], [], []
    base = 0
    for part, spec in zip(scene.posed_parts(t_s), meshing, strict=True):
        if not spec.static:
            continue
        obj_id = scene.objects[part.object_index].object_id
        for local, tri in part_mesh(part, spec):
            p32 = local.astype(np.float32)
            t, e = part.material.evaluate(p32[:, 0], p32[:, 1], p32[:, 2])
            n = len(local)
            site = local @ part.world_from_local[:3, :3].T + part.world_from_local[:3, 3]
            verts.append(site)
            faces.append(tri + base)
            temps.append(np.broadcast_to(np.asarray(t, np.float32), (n,)))
            emis.append(np.broadcast_to(np.asarray(e, np.float32), (n,)))
            ids.append(np.full(n, obj_id, np.int32))
            base += n
    v_site = np.concatenate(verts)
    v_world = v_site @ world_from_site[:3, :3].T + world_from_site[:3, 3]
    temperature = np.concatenate(temps).astype(np.float32)
    emissivity = np.concatenate(emis).astype(np.float32)
    apparent = emissivity * temperature + (1.0 - emissivity) * np.float32(scene.reflected_c)
    props = {
        "temperature": temperature,
        "apparent_temperature": apparent.astype(np.float32),
        "emissivity": emissivity,
        "object_id": np.concatenate(ids),
    }
    return v_world, np.concatenate(faces), props
