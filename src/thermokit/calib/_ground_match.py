"""Which detection is which surveyed point: a robust search that never assumes an order.

Without a prior (:func:`match_plane`):

1. *bases*: 4-subsets of the strongest detections, most spread first (largest smallest
   triangle), no two sharing 3 detections;
2. for a basis, every 4-subset of the plane's surveyed points in every order whose
   *chirotope* (the orientations of its 4 triangles) is the mirror of the basis's — a
   camera above the plane sees it mirrored (u right, v down against x east, y north), and
   a homography keeps every triangle's orientation; this keeps ≤ 4 of the 24 orders;
3. with the intrinsics, the hypothesis must be a camera: ``K⁻¹ · G`` has the plane's two
   axes as columns, orthogonal and of equal length up to the plane's tilt (Gram matrix
   within 0.15 of the expected one, trace-normalised);
4. each hypothesis projects all surveyed points; its score is the number that land within
   their gate of a detection (gate = max(3 px, the detection's diameter));
5. the best one seeds nearest-neighbour assignment by the Hungarian method
   (:func:`scipy.optimize.linear_sum_assignment`), refit, assign again.

With a rough camera pose (:func:`match_with_prior`) step 5 starts from the pose's homography
with 4× wider gates.
"""

from __future__ import annotations

import contextlib
import itertools

import numpy as np
from scipy.optimize import linear_sum_assignment

from thermokit._errors import InvalidInputError
from thermokit.calib._ground_homography import homographies_from_4, project_h
from thermokit.geometry import fit_homography

_TRIPLES = np.array([(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)])
_PERMS = np.array(list(itertools.permutations(range(4))))
GRAM_TOLERANCE = 0.15
_POOL = 10
_CHUNK = 20000


def _orient(p: np.ndarray) -> np.ndarray:
    """Signs of the 4 triangles of (..., 4, 2) quadruples → (..., 4)."""
    a, b, c = p[..., _TRIPLES[:, 0], :], p[..., _TRIPLES[:, 1], :], p[..., _TRIPLES[:, 2], :]
    cross = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )
    return np.sign(cross)


def _min_triangle(p: np.ndarray) -> np.ndarray:
    a, b, c = p[..., _TRIPLES[:, 0], :], p[..., _TRIPLES[:, 1], :], p[..., _TRIPLES[:, 2], :]
    cross = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )
    return np.abs(cross).min(axis=-1)


def _gram_ok(gs: np.ndarray, k: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(B,) bool: ``K⁻¹ G`` columns 1, 2 are the tilted plane's axes of one rotation."""
    m = np.linalg.inv(k)[None] @ gs
    m1, m2 = m[:, :, 0], m[:, :, 1]
    obs = np.stack([(m1 * m1).sum(1), (m1 * m2).sum(1), (m2 * m2).sum(1)], axis=1)
    a, b = float(height[0]), float(height[1])
    exp = np.array([1 + a * a, a * b, 1 + b * b])
    with np.errstate(all="ignore"):
        obs = obs / (obs[:, 0] + obs[:, 2])[:, None]
    exp = exp / (exp[0] + exp[2])
    return np.nan_to_num(np.abs(obs - exp).max(axis=1), nan=np.inf) < GRAM_TOLERANCE


def _score(gs: np.ndarray, site_xy: np.ndarray, det_uv: np.ndarray, gate: np.ndarray) -> np.ndarray:
    """(B,) matched count minus a small mean-distance term (ties broken by closeness)."""
    hom = np.c_[site_xy, np.ones(len(site_xy))]
    with np.errstate(all="ignore"):
        q = np.einsum("bij,nj->bni", gs, hom)
        p = q[:, :, :2] / q[:, :, 2:3]  # (B, n, 2)
        d = np.linalg.norm(p[:, :, None, :] - det_uv[None, None], axis=3) / gate[None, None]
    d = np.nan_to_num(d, nan=np.inf)
    nearest = d.min(axis=2)  # (B, n)
    hit = nearest <= 1.0
    count = hit.sum(axis=1)
    mean = np.where(hit, nearest, 0).sum(axis=1) / np.maximum(count, 1)
    return count - 0.5 * mean


def assign(g: np.ndarray, site_xy: np.ndarray, det_uv: np.ndarray, gate: np.ndarray) -> np.ndarray:
    """Hungarian assignment of projected surveyed points to detections within their gates.

    Returns
    -------
    pairs : (M, 2) int, rows ``(detection index, site point index)``
    """
    with np.errstate(all="ignore"):
        p = project_h(g, site_xy)
    return assign_uv(p, det_uv, gate)


def assign_uv(
    pred_uv: np.ndarray, det_uv: np.ndarray, gate: np.ndarray, allowed: np.ndarray | None = None
) -> np.ndarray:
    """Hungarian assignment of predicted pixels (N, 2) to detections (M, 2) within gates (M,).

    ``allowed`` (N, M) bool forbids pairs (e.g. a blob of the wrong size for its range).

    Returns
    -------
    pairs : (P, 2) int, rows ``(detection index, predicted point index)``
    """
    with np.errstate(all="ignore"):
        d = np.linalg.norm(pred_uv[:, None, :] - det_uv[None], axis=2) / gate[None]
    d = np.nan_to_num(d, nan=np.inf)
    if allowed is not None:
        d = np.where(allowed, d, np.inf)
    if d.size == 0:
        return np.zeros((0, 2), np.int64)
    cost = np.where(d <= 1.0, d, 1e6)
    rows, cols = linear_sum_assignment(cost)
    keep = cost[rows, cols] <= 1.0
    return np.c_[cols[keep], rows[keep]].astype(np.int64).reshape(-1, 2)


def _iterate(
    g: np.ndarray, site_xy: np.ndarray, det_uv: np.ndarray, gate: np.ndarray, rounds: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    pairs = assign(g, site_xy, det_uv, gate)
    for _ in range(rounds):
        if len(pairs) < 4:
            break
        try:
            g_new, _ = fit_homography(site_xy[pairs[:, 1]], det_uv[pairs[:, 0]], method="dlt")
        except InvalidInputError:
            break
        new = assign(g_new, site_xy, det_uv, gate)
        if len(new) < len(pairs):
            break
        g, pairs = g_new, new
    return pairs, g


def match_with_prior(
    g_prior: np.ndarray, site_xy: np.ndarray, det_uv: np.ndarray, gate_px: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Match from a rough site → image homography (e.g. from a rough camera pose).

    Returns ``(pairs (M, 2) int [detection, site point], G (3, 3) site → pixels)``.
    """
    pairs = assign(g_prior, site_xy, det_uv, 4.0 * gate_px)
    g = g_prior
    if len(pairs) >= 4:
        with contextlib.suppress(InvalidInputError):
            g, _ = fit_homography(site_xy[pairs[:, 1]], det_uv[pairs[:, 0]], method="dlt")
    return _iterate(g, site_xy, det_uv, gate_px)


def match_plane(
    det_uv: np.ndarray,
    gate_px: np.ndarray,
    site_xy: np.ndarray,
    *,
    K: np.ndarray | None = None,
    height: np.ndarray | None = None,
    max_bases: int = 15,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Correspondences between one plane's detections and surveyed points, order unknown.

    Parameters
    ----------
    det_uv : (M, 2) float64, detections in the plane's outline (strongest first), pixels
    gate_px : (M,) float64, each detection's matching radius, pixels
    site_xy : (N, 2) float64, the plane's surveyed x, y, metres
    K : (3, 3) undistorted intrinsics (enables the camera-consistency prune)
    height : (3,) the plane's ``z = a·x + b·y + c`` (its tilt enters that prune)

    Returns
    -------
    pairs : (P, 2) int, ``(detection index, site point index)``; empty when nothing fits
    G : (3, 3) float64 site x, y → pixels, or None
    """
    m, n = len(det_uv), len(site_xy)
    if m < 4 or n < 4:
        return np.zeros((0, 2), np.int64), None
    h = np.zeros(3) if height is None else np.asarray(height, float)
    pool = min(m, _POOL)
    det_sets = np.array(list(itertools.combinations(range(pool), 4)))
    spread = _min_triangle(det_uv[det_sets])
    det_sets = det_sets[np.argsort(-spread, kind="stable")]
    site_sets = np.array(list(itertools.combinations(range(n), 4)))
    site_q = site_xy[site_sets][:, _PERMS]  # (C, 24, 4, 2)
    site_or = _orient(site_q)  # (C, 24, 4)
    tried: list[set[int]] = []
    best_score, best_g = -np.inf, None
    target = min(m, n)
    for basis in det_sets:
        if len(tried) >= max_bases:
            break
        bset = set(basis.tolist())
        if any(len(bset & t) >= 3 for t in tried):
            continue
        tried.append(bset)
        quad = det_uv[basis]
        want = -_orient(quad)
        if np.any(want == 0):
            continue
        ci, pi = np.nonzero(np.all(site_or == want, axis=2))
        if len(ci) == 0:
            continue
        for s in range(0, len(ci), _CHUNK):
            src = site_q[ci[s : s + _CHUNK], pi[s : s + _CHUNK]]
            gs = homographies_from_4(src, np.broadcast_to(quad, src.shape))
            good = np.all(np.isfinite(gs), axis=(1, 2))
            if K is not None:
                good &= _gram_ok(np.nan_to_num(gs), K, h)
            gs = gs[good]
            if len(gs) == 0:
                continue
            sc = _score(gs, site_xy, det_uv, gate_px)
            k = int(np.argmax(sc))
            if sc[k] > best_score:
                best_score, best_g = float(sc[k]), gs[k]
        if best_score >= target - 0.5:  # every point (or detection) explained: done
            break
    if best_g is None or best_score < 4 - 0.5:
        return np.zeros((0, 2), np.int64), None
    pairs, g = _iterate(best_g, site_xy, det_uv, gate_px)
    return pairs, g
