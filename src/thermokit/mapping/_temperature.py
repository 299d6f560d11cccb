"""Per-vertex temperature: raycast every valid thermal frame against the mesh and fuse robustly.

For each thermal frame (NUC frames skipped: their image is frozen and not radiometrically
valid) a ray is cast through every ``stride``-th pixel with Open3D's ``RaycastingScene``: the
first triangle hit is what that pixel sees, so occlusion is respected. A hit whose incidence
angle (between the ray and the triangle normal) exceeds ``max_incidence_deg`` is ignored —
at grazing angles emissivity drops and one pixel smears over a long strip. Each hit feeds the
three corners of its triangle with its barycentric weights; the frame's hits of one vertex are
averaged into one observation weighted by ``barycentric · cos(incidence) / distance²``.
Across frames the observations of a vertex are fused robustly: weighted median, MAD,
observations further than ``outlier_k`` robust sigmas from the median rejected, weighted mean
of the rest. Count and spread (weighted standard deviation of the kept observations) are
kept per vertex.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.camera import PinholeCamera
from thermokit.mapping._mesh import Mesh
from thermokit.mapping._open3d import open3d

#: Largest incidence angle of a usable ray (issue #21).
MAX_INCIDENCE_DEG = 30.0
#: Robust-sigma multiple beyond which an observation is an outlier.
OUTLIER_K = 3.0
#: Floor of the robust sigma (K), so that a vertex with near-identical observations does not
#: reject the next one for a few hundredths of a kelvin.
MIN_SIGMA_K = 0.25


@dataclass(frozen=True, eq=False)
class ThermalView:
    """One thermal frame with its pose in the map.

    Parameters
    ----------
    temperature_c : (H, W) float32 °C
    world_from_cam : (4, 4) float64, thermal camera (OpenCV frame) to map world
    camera : PinholeCamera of the thermal camera (distortion included), size (W, H)
    nuc : True while a shutter / flat-field correction froze the image
    frame_index : the thermal camera's frame number
    timestamp_s : capture time on the map's (depth) clock
    """

    temperature_c: np.ndarray
    world_from_cam: np.ndarray
    camera: PinholeCamera
    nuc: bool = False
    frame_index: int = 0
    timestamp_s: float = 0.0

    def __post_init__(self) -> None:
        img = np.asarray(self.temperature_c)
        w, h = self.camera.resolution_wh
        if img.shape != (h, w):
            raise InvalidInputError(
                f"temperature image {img.shape} does not match the thermal camera ({h}, {w}): "
                "pass the intrinsics of this thermal camera"
            )
        pose = np.asarray(self.world_from_cam, dtype=np.float64)
        if pose.shape != (4, 4):
            raise InvalidInputError(f"world_from_cam must be (4, 4), got {pose.shape}")


@dataclass
class VertexTemperatures:
    """Fused temperature per mesh vertex.

    Attributes
    ----------
    temperature_c : (N,) float32 °C, NaN where never observed
    count : (N,) int32 observations kept (frames that saw the vertex, outliers removed)
    spread_c : (N,) float32, weighted standard deviation of the kept observations (K), NaN
        where unobserved
    frames_used, frames_skipped_nuc, frames_skipped_pose : frames counted by what happened
    rejected : observations rejected as outliers
    seconds : wall time of raycasting + fusion
    """

    temperature_c: np.ndarray
    count: np.ndarray
    spread_c: np.ndarray
    frames_used: int = 0
    frames_skipped_nuc: int = 0
    frames_skipped_pose: int = 0
    rejected: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def coverage(self) -> float:
        """Fraction of vertices with a temperature."""
        return float(np.mean(self.count > 0)) if len(self.count) else 0.0


class TemperatureProjector:
    """Accumulates thermal views on a mesh; :meth:`result` fuses them.

    Parameters
    ----------
    mesh : Mesh (vertices in the map frame)
    max_incidence_deg : rays hitting a surface more obliquely are ignored (None: no limit)
    skip_nuc : drop frames flagged ``nuc`` (False only for the ablation)
    stride : cast one ray every ``stride`` pixels in each direction
    outlier_k : robust sigmas beyond which an observation is rejected (None: plain weighted
        mean)
    """

    def __init__(
        self,
        mesh: Mesh,
        *,
        max_incidence_deg: float | None = MAX_INCIDENCE_DEG,
        skip_nuc: bool = True,
        stride: int = 2,
        outlier_k: float | None = OUTLIER_K,
    ) -> None:
        o3d = open3d()

        if len(mesh.triangles) == 0:
            raise InvalidInputError("the mesh has no triangles: nothing to project onto")
        if max_incidence_deg is not None and not 0 < max_incidence_deg <= 90:
            raise InvalidInputError(
                f"max_incidence_deg must be in (0, 90], got {max_incidence_deg}"
            )
        if isinstance(stride, bool) or int(stride) != stride or stride < 1:
            raise InvalidInputError(f"stride must be an int >= 1, got {stride!r}")
        if outlier_k is not None and not outlier_k > 0:
            raise InvalidInputError(f"outlier_k must be > 0 or None, got {outlier_k}")
        self.mesh = mesh
        self.cos_limit = (
            -1.0 if max_incidence_deg is None else float(np.cos(np.radians(max_incidence_deg)))
        )
        self.skip_nuc = skip_nuc
        self.stride = int(stride)
        self.outlier_k = outlier_k
        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(mesh.vertices_m.astype(np.float32)),
            o3d.core.Tensor(mesh.triangles.astype(np.uint32)),
        )
        self._ids: list[np.ndarray] = []
        self._temps: list[np.ndarray] = []
        self._weights: list[np.ndarray] = []
        self._rays_cache: dict[
            tuple[bytes, tuple[int, int], str], tuple[np.ndarray, np.ndarray, np.ndarray]
        ] = {}
        self.frames_used = 0
        self.frames_skipped_nuc = 0
        self.seconds = 0.0

    def _camera_rays(self, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = (camera.K.tobytes(), camera.resolution_wh, repr(camera.distortion))
        if key not in self._rays_cache:
            w, h = camera.resolution_wh
            s = self.stride
            rows, cols = np.mgrid[s // 2 : h : s, s // 2 : w : s]
            uv = np.stack([cols.ravel(), rows.ravel()], axis=1).astype(np.float64)
            rays, valid = camera.unproject(uv, return_valid=True)
            self._rays_cache[key] = (rays[valid], rows.ravel()[valid], cols.ravel()[valid])
        return self._rays_cache[key]

    def add(self, view: ThermalView) -> bool:
        """Project one thermal frame; returns False when it was skipped (NUC)."""
        if view.nuc and self.skip_nuc:
            self.frames_skipped_nuc += 1
            return False
        t0 = time.perf_counter()
        rays_cam, rows, cols = self._camera_rays(view.camera)
        rot, origin = view.world_from_cam[:3, :3], view.world_from_cam[:3, 3]
        dirs = rays_cam @ rot.T
        rays = np.empty((len(dirs), 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = dirs
        hit = self._scene.cast_rays(self._o3d.core.Tensor(rays))
        t_hit = hit["t_hit"].numpy()
        ok = np.isfinite(t_hit)
        prim = hit["primitive_ids"].numpy()[ok].astype(np.int64)
        normals = hit["primitive_normals"].numpy()[ok].astype(np.float64)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        bary = hit["primitive_uvs"].numpy()[ok]
        cos_inc = np.abs(np.einsum("ij,ij->i", normals, dirs[ok]))
        keep = cos_inc >= self.cos_limit
        temps = np.asarray(view.temperature_c, dtype=np.float32)[rows[ok], cols[ok]]
        keep &= np.isfinite(temps)
        prim, bary, cos_inc, temps, dist = (
            prim[keep],
            bary[keep],
            cos_inc[keep],
            temps[keep],
            t_hit[ok][keep],
        )
        w3 = np.stack([1.0 - bary[:, 0] - bary[:, 1], bary[:, 0], bary[:, 1]], axis=1)
        # Each hit feeds its triangle's three corners, by barycentric weight.
        vid = self.mesh.triangles[prim].reshape(-1)
        weight = (np.clip(w3, 0.0, 1.0) * (cos_inc / np.maximum(dist, 0.3) ** 2)[:, None]).reshape(
            -1
        )
        temps = np.repeat(temps, 3)
        nz = weight > 0
        vid, weight, temps = vid[nz], weight[nz], temps[nz]
        # One observation per vertex and frame: the frame's weighted mean.
        uniq, inv = np.unique(vid, return_inverse=True)
        wsum = np.bincount(inv, weight, len(uniq))
        tmean = np.bincount(inv, weight * temps, len(uniq)) / wsum
        self._ids.append(uniq.astype(np.int32))
        self._temps.append(tmean.astype(np.float32))
        self._weights.append(wsum.astype(np.float32))
        self.frames_used += 1
        self.seconds += time.perf_counter() - t0
        return True

    def result(self) -> VertexTemperatures:
        """Fuse the observations gathered so far."""
        t0 = time.perf_counter()
        n = len(self.mesh)
        temp = np.full(n, np.nan, dtype=np.float32)
        spread = np.full(n, np.nan, dtype=np.float32)
        count = np.zeros(n, dtype=np.int32)
        rejected = 0
        if self._ids:
            ids = np.concatenate(self._ids).astype(np.int64)
            t = np.concatenate(self._temps).astype(np.float64)
            w = np.concatenate(self._weights).astype(np.float64)
            keep = np.ones(len(ids), dtype=bool)
            if self.outlier_k is not None:
                med = _weighted_median(ids, t, w, n)
                dev = np.abs(t - med[ids])
                mad = _weighted_median(ids, dev, w, n)
                sigma = np.maximum(1.4826 * mad, MIN_SIGMA_K)
                keep = dev <= self.outlier_k * sigma[ids]
                rejected = int(np.count_nonzero(~keep))
            ids, t, w = ids[keep], t[keep], w[keep]
            wsum = np.bincount(ids, w, n)
            cnt = np.bincount(ids, minlength=n)
            seen = wsum > 0
            mean = np.zeros(n)
            mean[seen] = np.bincount(ids, w * t, n)[seen] / wsum[seen]
            var = np.zeros(n)
            var[seen] = np.bincount(ids, w * (t - mean[ids]) ** 2, n)[seen] / wsum[seen]
            temp[seen] = mean[seen]
            spread[seen] = np.sqrt(var[seen])
            count[:] = cnt
        self.seconds += time.perf_counter() - t0
        return VertexTemperatures(
            temp,
            count,
            spread,
            self.frames_used,
            self.frames_skipped_nuc,
            0,
            rejected,
            self.seconds,
        )


def _weighted_median(
    ids: np.ndarray, values: np.ndarray, weights: np.ndarray, n: int
) -> np.ndarray:
    """Per-group weighted median (lower median), groups given by ``ids`` in [0, n)."""
    order = np.lexsort((values, ids))
    ids_s, v_s, w_s = ids[order], values[order], weights[order]
    cw = np.cumsum(w_s)
    starts = np.searchsorted(ids_s, np.arange(n), side="left")
    ends = np.searchsorted(ids_s, np.arange(n), side="right")
    out = np.full(n, np.nan)
    has = ends > starts
    base = np.where(starts > 0, cw[np.maximum(starts - 1, 0)], 0.0)
    total = cw[np.maximum(ends - 1, 0)] - base
    half = base + 0.5 * total
    # First index in each group whose cumulative weight reaches half the group's weight.
    pos = np.searchsorted(cw, half[has], side="left")
    pos = np.clip(pos, starts[has], ends[has] - 1)
    out[has] = v_s[pos]
    return out


def project_temperatures(
    mesh: Mesh,
    views: Iterable[ThermalView],
    *,
    max_incidence_deg: float | None = MAX_INCIDENCE_DEG,
    skip_nuc: bool = True,
    stride: int = 2,
    outlier_k: float | None = OUTLIER_K,
    on_view: Callable[[ThermalView, bool], None] | None = None,
) -> VertexTemperatures:
    """Temperature per mesh vertex from posed thermal frames (see the module docstring).

    Parameters
    ----------
    mesh : Mesh in the map frame
    views : iterable of ThermalView
    max_incidence_deg, skip_nuc, stride, outlier_k : see :class:`TemperatureProjector`
    on_view : called after each view with (view, used)

    Returns
    -------
    VertexTemperatures
    """
    proj = TemperatureProjector(
        mesh,
        max_incidence_deg=max_incidence_deg,
        skip_nuc=skip_nuc,
        stride=stride,
        outlier_k=outlier_k,
    )
    for view in views:
        used = proj.add(view)
        if on_view is not None:
            on_view(view, used)
    return proj.result()
