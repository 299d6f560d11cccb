"""Weighted refinement of an intrinsic calibration (bundle adjustment over all views).

``cv2.calibrateCamera`` weighs every point equally. On thermal data the views differ a lot
in how precisely their points are located: a board at 0.5 m has 8-px circles located to
0.02 px, the same board at 2 m, or at the edge of a 105° lens, has 2-px spots located to
0.1–0.3 px, with errors that are correlated within the view. Equal weights let the many
small, imprecise views pull the focal length and distortion. This refinement starts from
OpenCV's solution and minimises ``Σ_v Σ_i |r_vi|² / σ_v²`` over the intrinsics and all
board poses, where ``σ_v`` is each view's own noise level, re-estimated from its residuals
(variance-component estimation, two rounds). Projections and analytic Jacobians come from
``cv2.projectPoints`` / ``cv2.fisheye.projectPoints``. Each view's residuals depend on the
intrinsics and its own pose only, so every Levenberg–Marquardt step is solved exactly by
eliminating the 6 × 6 pose blocks (Schur complement, the classic bundle-adjustment
structure): a (4 + D)-square system per step, milliseconds for 100 views. Exact steps
matter here: the focal length and the distortion form a long, flat valley, in which
scipy's ``least_squares`` with LSMR's inexact steps on the sparse Jacobian stalled (still
0.2 % off in focal length after 500 evaluations on a 34-view checkerboard calibration).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import csr_matrix

#: Floor of the per-view noise estimate, pixels (keeps a perfect view from dominating).
SIGMA_FLOOR_PX = 0.02
_MAX_ITERATIONS = 100
_COST_RTOL = 1e-12  # converged when an accepted step lowers the cost by less than this
_ROUNDS = 2


@dataclass
class Refined:
    """Refined intrinsics and poses with their uncertainty."""

    k: np.ndarray  # (3, 3)
    dist: np.ndarray  # (D,)
    rvecs: list[np.ndarray]
    tvecs: list[np.ndarray]
    sigma_px: np.ndarray  # (V,) per-view noise estimates
    std_intrinsics: np.ndarray  # (4 + D,) fx, fy, cx, cy, dist…
    cov_intrinsics: np.ndarray  # (4 + D, 4 + D) their covariance (poses marginalised)


def _unpack(x: np.ndarray, n_dist: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = np.array([[x[0], 0.0, x[2]], [0.0, x[1], x[3]], [0.0, 0.0, 1.0]])
    dist = x[4 : 4 + n_dist]
    return k, dist, x[4 + n_dist :].reshape(-1, 6)


def _project(fisheye: bool, obj: np.ndarray, pose: np.ndarray, k: np.ndarray, dist: np.ndarray):
    """(N, 2) pixels and the (2N, 4 + D + 6) Jacobian in the order intrinsics, rvec, tvec."""
    if fisheye:
        uv, jac = cv2.fisheye.projectPoints(
            obj.reshape(1, -1, 3), pose[:3].reshape(1, 1, 3), pose[3:].reshape(1, 1, 3), k, dist
        )
        # fisheye columns: fx, fy, cx, cy, k1..k4, rvec, tvec, alpha
        return uv.reshape(-1, 2), np.hstack([jac[:, :8], jac[:, 8:14]])
    uv, jac = cv2.projectPoints(obj, pose[:3], pose[3:], k, dist)
    # pinhole columns: rvec, tvec, fx, fy, cx, cy, dist…
    return uv.reshape(-1, 2), np.hstack([jac[:, 6:], jac[:, :6]])


def refine_intrinsics(
    obj: list[np.ndarray],
    img: list[np.ndarray],
    k: np.ndarray,
    dist: np.ndarray,
    rvecs: list[np.ndarray],
    tvecs: list[np.ndarray],
    *,
    fisheye: bool,
    rounds: int = _ROUNDS,
    fixed: Sequence[int] = (),
) -> Refined:
    """Weighted bundle adjustment of a calibration (see the module docstring).

    Parameters
    ----------
    obj, img : per view, (N_v, 3) object points (metres, board frame) and (N_v, 2) pixels.
    k, dist : OpenCV's solution (zero skew); rvecs, tvecs : its board poses.
    fisheye : ``cv2.fisheye`` model (4 coefficients) instead of OpenCV's pinhole model.
    rounds : re-estimations of the per-view noise levels; 0 weighs every view equally (a
        plain bundle adjustment, OpenCV's cost).
    fixed : indices into ``fx, fy, cx, cy, dist…`` of parameters held at their value (e.g.
        a distortion term fixed with ``--fix``); their rows and columns of the covariance
        are zero.

    Returns
    -------
    Refined
    """
    n_dist = len(dist)
    n_int = 4 + n_dist
    n_views = len(obj)
    parts: list[np.ndarray] = [np.array([k[0, 0], k[1, 1], k[0, 2], k[1, 2]]), np.ravel(dist)]
    parts += [np.r_[np.ravel(r), np.ravel(t)] for r, t in zip(rvecs, tvecs, strict=True)]
    x0: np.ndarray = np.concatenate(parts).astype(np.float64)
    sizes = np.array([2 * len(o) for o in obj])
    offsets = np.r_[0, np.cumsum(sizes)]
    obj64 = [np.ascontiguousarray(o, dtype=np.float64) for o in obj]
    img64 = [np.asarray(i, dtype=np.float64) for i in img]
    held = np.array(sorted(set(fixed)), dtype=int)

    def evaluate(x: np.ndarray, jacobian: bool):
        kk, dd, poses = _unpack(x, n_dist)
        res, blocks = [], []
        for v in range(n_views):
            uv, jac = _project(fisheye, obj64[v], poses[v], kk, dd)
            jac[:, held] = 0.0  # a held parameter does not move
            res.append((uv - img64[v]).ravel())
            blocks.append(jac)
        return res, blocks

    def weighted(sigma: np.ndarray):
        def fun(x: np.ndarray) -> np.ndarray:
            res, _ = evaluate(x, False)
            return np.concatenate([r / s for r, s in zip(res, sigma, strict=True)])

        def jac(x: np.ndarray) -> csr_matrix:
            _, blocks = evaluate(x, True)
            data, rows, cols = [], [], []
            for v, block in enumerate(blocks):
                b = block / sigma[v]
                r0 = offsets[v]
                rr = np.arange(r0, r0 + sizes[v])
                cc = np.r_[np.arange(n_int), n_int + 6 * v + np.arange(6)]
                data.append(b.ravel())
                rows.append(np.repeat(rr, len(cc)))
                cols.append(np.tile(cc, len(rr)))
            return csr_matrix(
                (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                shape=(offsets[-1], len(x0)),
            )

        return fun, jac

    x = x0.copy()
    sigma = np.ones(n_views)
    for k_round in range(rounds + 1):
        if rounds > 0 or k_round > 0:
            res, _ = evaluate(x, False)
            ssr = np.array([float(r @ r) for r in res])
            dof = np.maximum(sizes - 6 - n_int / n_views, 1.0)
            sigma = np.maximum(np.sqrt(ssr / dof), SIGMA_FLOOR_PX)
        x = _levenberg_marquardt(x, sigma, evaluate, n_int, held)
    # uncertainty: (Jᵀ W J)⁻¹ with W from the final σ_v, scaled by the reduced χ²
    fun, jac = weighted(sigma)
    jm = jac(x).toarray()
    r = fun(x)
    chi2 = float(r @ r) / max(len(r) - len(x), 1)
    free = np.setdiff1d(np.arange(jm.shape[1]), held)
    n_free = int(np.sum(free < n_int))
    try:
        cov = np.zeros((n_int, n_int))
        part = np.linalg.inv(jm[:, free].T @ jm[:, free])[:n_free, :n_free] * chi2
        cov[np.ix_(free[:n_free], free[:n_free])] = part
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        cov = np.full((n_int, n_int), np.inf)
        std = np.full(n_int, np.inf)
    kk, dd, poses = _unpack(x, n_dist)
    return Refined(kk, dd.copy(), [p[:3].copy() for p in poses], [p[3:].copy() for p in poses],
                   sigma, std, cov)  # fmt: skip


def _levenberg_marquardt(
    x: np.ndarray, sigma: np.ndarray, evaluate, n_int: int, held: np.ndarray
) -> np.ndarray:
    """Minimise ``Σ_v |r_v(x)|² / σ_v²`` by Levenberg–Marquardt from ``x``.

    ``x`` = (intrinsics, 6 per view); Marquardt's diagonal damping, each step solved through
    the Schur complement of the pose blocks. ``evaluate(x, True)`` gives per view the residuals
    (2N,) and the Jacobian (2N, n_int + 6) in the order intrinsics, pose; the columns of
    the ``held`` intrinsics are zero, and their steps are zero.
    """

    def cost_of(res: list[np.ndarray]) -> float:
        return float(sum(float(r @ r) / s**2 for r, s in zip(res, sigma, strict=True)))

    res, blocks = evaluate(x, True)
    cost = cost_of(res)
    lam = 1e-3
    for _ in range(_MAX_ITERATIONS):
        u = np.zeros((n_int, n_int))
        g_c = np.zeros(n_int)
        w, v, g_p = [], [], []
        for r, b, s in zip(res, blocks, sigma, strict=True):
            jc, jp, rs = b[:, :n_int] / s, b[:, n_int:] / s, r / s
            u += jc.T @ jc
            g_c += jc.T @ rs
            w.append(jc.T @ jp)
            v.append(jp.T @ jp)
            g_p.append(jp.T @ rs)
        u[held, held] = 1.0  # zero columns: a unit diagonal keeps the step solvable (and 0)
        accepted = False
        while lam < 1e12:
            schur, rhs = u + lam * np.diag(np.diag(u)), -g_c.copy()
            v_inv = []
            try:
                for w_k, v_k, g_k in zip(w, v, g_p, strict=True):
                    vi = np.linalg.inv(v_k + lam * np.diag(np.diag(v_k)))
                    v_inv.append(vi)
                    schur -= w_k @ vi @ w_k.T
                    rhs += w_k @ (vi @ g_k)
                d_c = np.linalg.solve(schur, rhs)
            except np.linalg.LinAlgError:  # singular at this damping: damp more
                lam *= 10.0
                continue
            d_p = [vi @ (-g_k - w_k.T @ d_c) for vi, w_k, g_k in zip(v_inv, w, g_p, strict=True)]
            step = np.concatenate([d_c, *d_p])
            candidate = x + step
            new_res, new_blocks = evaluate(candidate, True)
            new_cost = cost_of(new_res)
            if np.isfinite(new_cost) and new_cost < cost:
                decrease = (cost - new_cost) / cost
                x, res, blocks, cost = candidate, new_res, new_blocks, new_cost
                lam = max(lam / 3.0, 1e-12)
                accepted = True
                break
            lam *= 4.0
        if not accepted or decrease < _COST_RTOL:
            break
    return x
