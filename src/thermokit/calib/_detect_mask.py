"""Mask boards (``mask``): a plate with ``cols × rows`` square holes in front of a background.

The background is warm (or cold). Thermal cameras see this board best, because the holes need
no heating.

1. ``cv2.MSER.create`` finds stable bright regions (holes bright in the 8-bit image; cold
   holes are found on the inverted preprocessing). MSER finds the same regions, dark and
   bright, in an image and in its inverse, so one call serves both polarities
   (:func:`mser_regions`).
2. Each region's convex hull must be filled, convex and fit a quadrilateral
   (``cv2.approxPolyDP``); regions holding several holes (a small board's whole plate, two
   holes the blur has joined) are dropped, then nested MSER duplicates are merged.
3. The quadrilaterals' centres are ordered into the ``cols × rows`` hole grid by
   ``cv2.findCirclesGrid`` on the centre points (symmetric grid, no blob detector).
4. Hole ``(a, b)`` has corners ``(2b, 2a)``, ``(2b, 2a+1)``, ``(2b+1, 2a+1)``,
   ``(2b+1, 2a)`` of the ``2·cols × 2·rows`` corner grid (row-major); their first estimate
   comes from a local homography of the neighbouring hole centres (a 3-px hole's hull
   vertices are off by up to its size).
5. Sub-pixel corners: a blurred-quadrilateral model (four side lines, plate and hole
   levels, a Gaussian blur, corners of any angle) is fitted to each hole's pixels of the
   original frame, the second time with the blur shared by all holes and the sides of large
   holes free to bend (a parabola each: the lens's distortion); each corner is the
   intersection of its two sides.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.special import ndtr

from thermokit.boards import BoardSpec
from thermokit.calib._detect_circles import grid_from_candidates
from thermokit.calib._validate import GridRejected, lattice_continues

_FILL_MIN = 0.8
_MERGE_FRACTION = 0.35
_MAX_CORNER_SHIFT_PX = 4.0
#: corners closer than this to the image's edge (the pixel area's border) are not measured
_MIN_INSET_PX = 1.0
_LM_ITERATIONS = 20
_N_PARAMS = 15
#: the first pass fits straight sides, levels and the blur
_LINES_FREE = np.arange(_N_PARAMS) < 11
#: the second pass fits the sides (curved, on holes of at least :data:`_CURVED_MIN_SIDE_PX`)
#: and levels; the blur σ is the first pass's median (one lens)
_SECOND_FREE = np.arange(_N_PARAMS) != 10
_CURVED_MIN_SIDE_PX = 5.0
_CORNER_NEWTON_STEPS = 4


def _quad(hull: np.ndarray) -> np.ndarray | None:
    """4 vertices (4, 2) of a convex hull (approxPolyDP with growing tolerance), or None."""
    perimeter = cv2.arcLength(hull, True)
    for frac in (0.02, 0.04, 0.06, 0.08, 0.1, 0.13, 0.16):
        poly = cv2.approxPolyDP(hull, frac * perimeter, True)
        if len(poly) == 4:
            return poly.reshape(4, 2).astype(np.float64)
        if len(poly) < 4:
            return None
    return None


def _drop_containers(
    quads: list[tuple[np.ndarray, np.ndarray, float]],
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Drop the regions that hold several holes (``(quad, centre, hull area)`` each).

    A small, distant board is one bright, filled, convex quadrilateral too (the plate with
    its holes against a cold background), and so are two holes the blur has joined. Such a
    region holds the centres of two or more smaller candidates away from its own centre;
    the nested MSER levels of one hole only hold candidates near it. Left in, a container
    would absorb the holes near its centre as "nested duplicates".
    """
    if len(quads) < 3:
        return quads
    poly = np.array([q for q, _, _ in quads])  # (K, 4, 2)
    centres = np.array([c for _, c, _ in quads])
    areas = np.array([a for _, _, a in quads])
    edge = np.roll(poly, -1, axis=1) - poly  # (K, 4, 2)
    rel = centres[None, :, None, :] - poly[:, None, :, :]  # (K quads, K points, 4, 2)
    cross = edge[:, None, :, 0] * rel[..., 1] - edge[:, None, :, 1] * rel[..., 0]
    inside = np.all(cross >= 0, axis=2) | np.all(cross <= 0, axis=2)
    far = (
        np.linalg.norm(centres[None] - centres[:, None], axis=2)
        > _MERGE_FRACTION * np.sqrt(areas)[:, None]
    )
    smaller = areas[None, :] < areas[:, None]
    held = (inside & far & smaller).sum(axis=1)
    return [q for q, n in zip(quads, held, strict=True) if n < 2]


def mser_regions(u8: np.ndarray) -> tuple[np.ndarray, ...]:
    """The MSER regions of an 8-bit frame, dark and bright ((K, 2) int32 (u, v) pixels each).

    The same set for ``u8`` and ``255 − u8`` (in another order; :func:`_candidates` does not
    depend on the order).
    """
    h, w = u8.shape
    area = float(w * h)
    mser = cv2.MSER.create(delta=4, min_area=max(6, int(2e-5 * area)), max_area=int(0.02 * area))
    regions, _ = mser.detectRegions(u8)
    return tuple(np.asarray(r) for r in regions)


def _candidates(u8: np.ndarray, regions: tuple[np.ndarray, ...] | None = None) -> list[np.ndarray]:
    """Quadrilaterals (4, 2) of bright, filled, convex MSER regions (duplicates merged).

    ``regions``: :func:`mser_regions` of ``u8`` or of ``255 − u8`` (computed when None).
    """
    h, w = u8.shape
    if regions is None:
        regions = mser_regions(u8)
    quads: list[tuple[np.ndarray, np.ndarray, float]] = []
    mean_all = float(u8.mean())
    for pts in regions:
        hull = cv2.convexHull(pts.reshape(-1, 1, 2))
        hull_area = cv2.contourArea(hull)
        if hull_area < 4 or len(pts) < _FILL_MIN * hull_area:
            continue
        x, y, bw, bh = cv2.boundingRect(hull)
        x0, y0 = max(x - 2, 0), max(y - 2, 0)
        x1, y1 = min(x + bw + 2, w), min(y + bh + 2, h)
        inside = float(u8[pts[:, 1], pts[:, 0]].mean())
        box = u8[y0:y1, x0:x1].astype(np.float64)
        outside = (box.sum() - inside * len(pts)) / max(box.size - len(pts), 1)
        if inside <= outside or inside < mean_all * 0.5:
            continue
        quad = _quad(hull)
        if quad is None or cv2.contourArea(quad.astype(np.float32)) < 0.6 * hull_area:
            continue
        quads.append((quad, quad.mean(axis=0), hull_area))
    quads = _drop_containers(quads)
    merged: list[tuple[np.ndarray, np.ndarray, float]] = []
    # largest first; equal areas by position, so that the result does not depend on the
    # order MSER lists the regions in
    for quad, centre, a in sorted(quads, key=lambda q: (-q[2], q[1][1], q[1][0])):
        # nested MSER levels of one hole: keep the largest (closest to the plate's edge)
        limit = _MERGE_FRACTION
        if all(np.linalg.norm(centre - c2) >= limit * np.sqrt(a2) for _, c2, a2 in merged):
            merged.append((quad, centre, a))
    return [q for q, _, _ in merged]


def _order_holes(quads: list[np.ndarray], board: BoardSpec) -> list[np.ndarray] | None:
    if len(quads) < board.cols * board.rows:
        return None
    centres = np.array([q.mean(axis=0) for q in quads])
    grid = grid_from_candidates(centres, (board.cols, board.rows), cv2.CALIB_CB_SYMMETRIC_GRID)
    if grid is None:
        return None
    idx = [int(np.argmin(np.linalg.norm(centres - g, axis=1))) for g in grid]
    if len(set(idx)) != len(idx):
        return None
    others = np.delete(centres, idx, axis=0)
    reason = lattice_continues(grid.reshape(board.rows, board.cols, 2), others, asymmetric=False)
    if reason is not None:
        raise GridRejected(reason.replace("further features", "further holes"))
    return [quads[i] for i in idx]


def _assign_corners(holes: list[np.ndarray], board: BoardSpec) -> np.ndarray | None:
    """(2·rows, 2·cols, 2) corner grid from holes in grid order (row-major, ``a`` fastest).

    A hole's vertices are expressed in the local grid axes (towards the next hole in its row
    and in its column), sorted by angle, and the cyclic order closest to the ideal square
    ``(−1, −1), (1, −1), (1, 1), (−1, 1)`` gives top-left, top-right, bottom-right,
    bottom-left. None when the local axes are degenerate.
    """
    cols, rows = board.cols, board.rows
    centres = np.array([q.mean(axis=0) for q in holes]).reshape(rows, cols, 2)
    corners = np.empty((2 * rows, 2 * cols, 2))
    slots = ((0, 0), (0, 1), (1, 1), (1, 0))
    ideal = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    for b in range(rows):
        for a in range(cols):
            quad = holes[b * cols + a]
            c = centres[b, a]
            ex = centres[b, min(a + 1, cols - 1)] - centres[b, max(a - 1, 0)]
            ey = centres[min(b + 1, rows - 1), a] - centres[max(b - 1, 0), a]
            if cols == 1 or rows == 1:  # a single row / column: complete the frame
                ortho = np.array([[0.0, -1.0], [1.0, 0.0]])
                ex = ex if cols > 1 else -ortho @ ey if rows > 1 else quad[1] - quad[0]
                ey = ey if rows > 1 else ortho @ ex
            frame = np.stack([ex, ey], axis=1)
            if abs(np.linalg.det(frame)) < 1e-9:
                return None
            ab = np.linalg.solve(frame, (quad - c).T).T  # (4, 2) vertex coords (α, β)
            ab /= np.abs(ab).mean(axis=0, keepdims=True) + 1e-12
            order = np.argsort(np.arctan2(ab[:, 1], ab[:, 0]))
            shifts = [np.roll(order, -r) for r in range(4)]
            best = min(shifts, key=lambda o: float(((ab[o] - ideal) ** 2).sum()))
            for (di, dj), v in zip(slots, best, strict=True):
                corners[2 * b + di, 2 * a + dj] = quad[v]
    return corners


def _corners_from_centres(centres: np.ndarray) -> np.ndarray | None:
    """(2·rows, 2·cols, 2) corner grid from the hole centres (rows, cols, 2) in grid order.

    Each hole's corners are its neighbourhood's local homography (board → image, fitted to
    the centres of the holes up to one step away) applied to the hole's corners: on a mask
    board the holes are as wide as the plate between them, so hole ``(a, b)`` spans
    ``[2a, 2a + 1] × [2b, 2b + 1]`` in pitch units and its centre is at ``(2a + ½, 2b + ½)``.
    Far better than the vertices of a 3-px MSER region's hull, and exact up to the lens
    distortion's curvature across three holes. None when a neighbourhood is degenerate.
    """
    rows, cols = centres.shape[:2]
    corners = np.empty((2 * rows, 2 * cols, 2))
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    for b in range(rows):
        for a in range(cols):
            b0, b1 = max(b - 1, 0), min(b + 2, rows)
            a0, a1 = max(a - 1, 0), min(a + 2, cols)
            bb, aa = np.mgrid[b0:b1, a0:a1]
            src = np.stack([2 * aa.ravel() + 0.5, 2 * bb.ravel() + 0.5], axis=1)
            dst = centres[b0:b1, a0:a1].reshape(-1, 2)
            hom, _ = cv2.findHomography(src, dst, 0)
            if hom is None:
                return None
            pts = cv2.perspectiveTransform((unit + np.array([2.0 * a, 2.0 * b]))[None], hom)[0]
            corners[2 * b : 2 * b + 2, 2 * a : 2 * a + 2] = pts.reshape(2, 2, 2)
    return corners


def _hole_windows(image: np.ndarray, quads: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pixel centres (M, 2) and values (M,) of each hole dilated by a margin.

    The margin (40 % of the shortest side, 1 … 2.5 px) keeps the neighbouring holes — one
    side length away on a mask board — out of the window, also when the board is rotated.
    """
    h, w = image.shape
    theta, c = _lines_from_quads(quads)
    out = []
    for k, quad in enumerate(quads):
        side = np.linalg.norm(quad - np.roll(quad, 1, axis=0), axis=1).min()
        margin = float(np.clip(0.4 * side, 1.0, 2.5))
        x0, y0 = np.floor(quad.min(axis=0) - margin).astype(int)
        x1, y1 = np.ceil(quad.max(axis=0) + margin).astype(int)
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
        yy, xx = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
        xy = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(np.float64)
        d = xy @ np.stack([np.cos(theta[k]), np.sin(theta[k])]) - c[k]
        keep = d.min(axis=1) >= -margin
        out.append((xy[keep], image[y0 : y1 + 1, x0 : x1 + 1].ravel()[keep].astype(np.float64)))
    return out


def _lines_from_quads(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Side lines ``n_k · x = c_k`` (inward unit normals) of (K, 4, 2) quads: (K, 4), (K, 4)."""
    p, q = quads, np.roll(quads, -1, axis=1)
    d = q - p
    theta = np.arctan2(d[..., 0], -d[..., 1])  # normal (cos θ, sin θ) = (−d_y, d_x) / |d|
    n = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    flip = ((quads.mean(axis=1, keepdims=True) - p) * n).sum(axis=-1) < 0
    theta = np.where(flip, theta + np.pi, theta)
    n = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return theta, (n * p).sum(axis=-1)


def _corners_from_lines(theta: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(K, 4, 2) corners: corner k is where side k − 1 meets side k."""
    n = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    a = np.stack([np.roll(n, 1, axis=1), n], axis=-2)  # (K, 4, 2, 2)
    rhs = np.stack([np.roll(c, 1, axis=1), c], axis=-1)
    return np.linalg.solve(a, rhs[..., None])[..., 0]


def _corners_from_sides(params: np.ndarray) -> np.ndarray:
    """(K, 4, 2) corners where the (possibly curved) sides ``k − 1`` and ``k`` meet.

    The line intersection, then Newton steps on the two side equations.
    """
    theta, c, kappa = params[:, :4], params[:, 4:8], params[:, 11:15]
    p = _corners_from_lines(theta, c)
    if not np.any(kappa):
        return p
    n = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (K, 4, 2)
    tang = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    pairs = [np.roll(n, 1, axis=1), n], [np.roll(tang, 1, axis=1), tang]
    cc, kk = np.stack([np.roll(c, 1, axis=1), c], -1), np.stack([np.roll(kappa, 1, axis=1),
                                                                 kappa], -1)  # fmt: skip
    nn, tt = np.stack(pairs[0], axis=-2), np.stack(pairs[1], axis=-2)  # (K, 4, 2 sides, 2)
    for _ in range(_CORNER_NEWTON_STEPS):
        t = np.einsum("kcsi,kci->kcs", tt, p)
        f = np.einsum("kcsi,kci->kcs", nn, p) - cc + kk * t**2
        grad = nn + 2 * (kk * t)[..., None] * tt
        p = p - np.linalg.solve(grad, f[..., None])[..., 0]
    return p


#: Gauss–Legendre nodes for the bivariate normal CDF (:func:`_bivariate_cdf`): 8 give it
#: to 1e-5 for |ρ| ≤ 0.95, 1e-10 for |ρ| ≤ 0.7 (corners of 45–135°)
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
#: beyond a² + b² of this, ``Φ₂(a, b; ρ)`` differs from ``Φ(a) Φ(b)`` by < 1e-7 (|ρ| ≤ 0.95):
#: only pixels within ~5 σ of a corner need the integral
_CORNER_REACH_SQ = 60.0
#: |correlation| of two sides' distances is |cos| of the angle between them; beyond this
#: (corners sharper than ~18° or flatter than ~162°) the hole is no plausible quadrilateral
_MAX_SIDE_CORRELATION = 0.95


def _bivariate_density(a: np.ndarray, b: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Standard bivariate normal density at (a, b) with correlation ``rho``."""
    s = 1.0 - rho * rho
    return np.exp(-(a * a - 2 * rho * a * b + b * b) / (2 * s)) / (2 * np.pi * np.sqrt(s))


def _bivariate_cdf(a: np.ndarray, b: np.ndarray, rho: np.ndarray, near: np.ndarray) -> np.ndarray:
    """``P(X < a, Y < b)`` for standard normals with correlation ``rho`` (|rho| ≤ 0.95).

    ``Φ(a) Φ(b) + ∫₀^ρ φ₂(a, b; r) dr`` (Plackett's identity), the integral by Gauss–Legendre
    quadrature where it is not negligible (``near``: ``a² + b²`` below
    :data:`_CORNER_REACH_SQ`).
    """
    out = ndtr(a) * ndtr(b)
    an, bn, rn = a[near], b[near], rho[near]
    r = rn[:, None] * (1.0 + _GL_NODES) / 2
    dens = _bivariate_density(an[:, None], bn[:, None], r)
    out[near] += rn / 2 * (dens * _GL_WEIGHTS).sum(axis=1)
    return out


def _model(
    params: np.ndarray,
    xy: np.ndarray,
    hole: np.ndarray,
    jacobian: bool = False,
    exact_corners: bool = True,
):
    """Blurred quadrilaterals ``lo + (hi − lo) · P`` and their Jacobian.

    ``P`` is the probability that a Gaussian (σ) around the pixel falls inside the four
    sides: with ``d_k`` the signed distance to side ``k`` (positive inside) and
    ``z_k = d_k / σ``, ``P = 1 − Σ_k Φ(−z_k) + Σ_k Φ₂(−z_{k−1}, −z_k; n_{k−1}·n_k)``. The
    pairwise terms are the corners' outsides, where two sides' distances, jointly normal
    with correlation ``n_{k−1}·n_k``, are both negative; what the sum leaves out (outside
    three sides, or two opposite ones) lies far beyond σ on a convex hole. This is exact for
    any corner angle; the product ``Π Φ(z_k)`` it replaces is exact only for right angles,
    and an oblique board's holes have corners of 60–120°: on noise-free simulated views
    the product model's corners were 0.04–0.13 px off.

    Parameters
    ----------
    params : (K, 15) per hole: side normals θ_1…θ_4, offsets c_1…c_4, lo, hi, log σ, side
        curvatures κ_1…κ_4 (``d_k = n_k · x − c_k + κ_k t_k²``, ``n_k = (cos θ_k, sin θ_k)``,
        ``t_k = (−sin θ_k, cos θ_k) · x`` along the side, positive inside: a wide lens bends
        the sides of a large hole).
    xy : (M, 2) pixel centres relative to their hole's centre; hole : (M,) hole index.
    exact_corners : False for the product ``Π Φ(z_k)`` (4× cheaper; the first pass, which
        only needs the blur and the sides roughly).

    Returns
    -------
    model : (M,) and, with ``jacobian``, (M, 15) derivatives w.r.t. the hole's parameters.
    """
    theta, c, kappa = params[hole, :4], params[hole, 4:8], params[hole, 11:15]
    # a diverging first-pass fit may send log σ far out: keep exp finite
    lo, hi, sigma = params[hole, 8], params[hole, 9], np.exp(np.clip(params[hole, 10], -20, 20))
    cos, sin = np.cos(theta), np.sin(theta)
    normal = cos * xy[:, :1] + sin * xy[:, 1:2]  # (M, 4)
    t = -sin * xy[:, :1] + cos * xy[:, 1:2]
    d = normal - c + kappa * t * t
    z = d / sigma[:, None]
    if exact_corners:
        p, dp_dz, dp_dtheta = _exact_corners(z, theta, jacobian)
    else:
        cdf = ndtr(z)
        p = cdf.prod(axis=1)
        if jacobian:
            others = np.stack([np.prod(np.delete(cdf, k, axis=1), axis=1) for k in range(4)], 1)
            dp_dz = others * np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi)
        dp_dtheta = 0.0
    model = lo + (hi - lo) * p
    if not jacobian:
        return model
    span = (hi - lo)[:, None]
    common = span * dp_dz / sigma[:, None]  # ∂model/∂d_k
    jac = np.empty((len(xy), _N_PARAMS))
    jac[:, :4] = common * (t - 2 * kappa * t * normal) + span * dp_dtheta
    jac[:, 4:8] = -common
    jac[:, 8] = 1.0 - p
    jac[:, 9] = p
    jac[:, 10] = -(common * d).sum(axis=1)
    jac[:, 11:15] = common * t * t
    return model, jac


def _exact_corners(z: np.ndarray, theta: np.ndarray, jacobian: bool):
    """``P`` of :func:`_model` (M,) and, with ``jacobian``, its derivatives.

    The derivatives are ``∂P/∂z`` and ``∂P/∂θ`` through the corners' correlations (M, 4) each
    (else None, None).
    """
    turn = np.roll(theta, 1, axis=1) - theta  # corner k: from side k − 1 to side k
    rho_raw = np.cos(turn)
    rho = np.clip(rho_raw, -_MAX_SIDE_CORRELATION, _MAX_SIDE_CORRELATION)
    a, b = -np.roll(z, 1, axis=1), -z  # corner k's two outside distances
    near = a * a + b * b < _CORNER_REACH_SQ
    p = 1.0 - ndtr(-z).sum(axis=1) + _bivariate_cdf(a, b, rho, near).sum(axis=1)
    if not jacobian:
        return p, None, None
    root = np.sqrt(1.0 - rho * rho)
    dens_a = np.exp(-0.5 * a * a) / np.sqrt(2 * np.pi) * ndtr((b - rho * a) / root)
    dens_b = np.exp(-0.5 * b * b) / np.sqrt(2 * np.pi) * ndtr((a - rho * b) / root)
    # ∂P/∂z_k: side k's own term, corner k (z_k as its b), corner k + 1 (z_k as its a)
    dp_dz = np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi) - dens_b - np.roll(dens_a, -1, axis=1)
    # ∂P/∂ρ_k = φ₂ at corner k; ρ_k = cos(θ_{k−1} − θ_k)
    dp_drho = np.zeros_like(rho)
    near &= np.abs(rho_raw) < _MAX_SIDE_CORRELATION
    dp_drho[near] = _bivariate_density(a[near], b[near], rho[near])
    g = dp_drho * -np.sin(turn)  # ∂P/∂θ_{k−1} through corner k; ∂P/∂θ_k is −g
    dp_dtheta = np.roll(g, -1, axis=1) - g
    return p, dp_dz, dp_dtheta


def _fit(
    params: np.ndarray,
    xy: np.ndarray,
    values: np.ndarray,
    hole: np.ndarray,
    free: np.ndarray = _LINES_FREE,
    exact_corners: bool = True,
) -> np.ndarray:
    """Levenberg–Marquardt on every hole at once (holes are independent fits).

    ``free`` : (15,) or (K, 15) bool, the parameters fitted (per hole when 2-D; the others
    keep their value in ``params``); ``exact_corners`` : see :func:`_model`.
    """
    k_holes = len(params)
    free = np.broadcast_to(free, params.shape)
    fi = np.nonzero(free.any(axis=0))[0]
    fixed = ~free[:, fi]  # (K, F)
    starts = np.r_[0, np.cumsum(np.bincount(hole, minlength=k_holes))[:-1]]

    def per_hole(x: np.ndarray) -> np.ndarray:
        return np.add.reduceat(x, starts, axis=0)

    model = _model(params, xy, hole, exact_corners=exact_corners)
    cost = per_hole((model - values) ** 2)
    lam = np.full(k_holes, 1e-3)
    for _ in range(_LM_ITERATIONS):
        model, jac = _model(params, xy, hole, jacobian=True, exact_corners=exact_corners)
        jac = jac[:, fi] * ~fixed[hole]
        r = model - values
        jtj = per_hole(jac[:, :, None] * jac[:, None, :])
        jtr = per_hole(jac * r[:, None])
        diag = np.einsum("kii->ki", jtj)
        damped = jtj + (lam[:, None] * np.maximum(diag, 1e-12) + fixed)[:, :, None] * np.eye(
            len(fi)
        )
        step = np.zeros_like(params)
        step[:, fi] = -np.linalg.solve(damped, jtr[..., None])[..., 0]
        trial = params + step
        new_cost = per_hole((_model(trial, xy, hole, exact_corners=exact_corners) - values) ** 2)
        better = new_cost < cost
        params = np.where(better[:, None], trial, params)
        cost = np.where(better, new_cost, cost)
        lam = np.where(better, lam / 3, lam * 4)
        if np.all(np.abs(step[:, :8]).max(axis=1) < 1e-4):
            break
    return params


def refine_hole_corners(image: np.ndarray, corners: np.ndarray) -> np.ndarray | None:
    """Sub-pixel hole corners by fitting a blurred-quadrilateral model to each hole's pixels.

    Parameters
    ----------
    image : (H, W) the original frame (any dtype; used as float).
    corners : (2·rows, 2·cols, 2) approximate corner grid, pixels.

    Returns
    -------
    (2·rows, 2·cols, 2) float64 refined corners, or None when a fit does not converge to a
    plausible hole (a corner moving more than :data:`_MAX_CORNER_SHIFT_PX`) or a corner
    lies within :data:`_MIN_INSET_PX` of the image's edge (a hole the edge cuts).
    """
    img = np.asarray(image, dtype=np.float64)
    slots = ((0, 0), (0, 1), (1, 1), (1, 0))
    n_rows, n_cols = corners.shape[0] // 2, corners.shape[1] // 2
    cells = [(b, a) for b in range(n_rows) for a in range(n_cols)]
    quads = np.array([[corners[2 * b + i, 2 * a + j] for i, j in slots] for b, a in cells])
    centres = quads.mean(axis=1)
    windows = _hole_windows(img, quads)
    hole = np.concatenate([np.full(len(w[1]), k) for k, w in enumerate(windows)])
    xy = np.concatenate([w[0] for w in windows]) - centres[hole]
    values = np.concatenate([w[1] for w in windows])
    theta, c = _lines_from_quads(quads - centres[:, None, :])
    levels = np.array([np.percentile(w[1], [10, 90]) for w in windows])
    start = np.c_[theta, c, levels, np.full(len(quads), np.log(0.8)), np.zeros((len(quads), 4))]
    # the blur is the lens's, the same for every hole of the board; fitted per hole, it
    # trades off against the hole's size on 3-px holes, so the sides are fitted again with
    # the median blur (the first pass's bad fits do not move the median); that pass lets
    # the sides of large holes bend (the lens's distortion: a straight side fitted to a
    # bent edge moves the corners, up to −0.25 px radially at the image corners) and models
    # the corners exactly (the first pass's product of edge profiles is 4× cheaper and close
    # enough for the blur and a start)
    first = _fit(start, xy, values, hole, exact_corners=False)
    start[:, 10] = np.median(first[:, 10])
    side = np.linalg.norm(quads - np.roll(quads, 1, axis=1), axis=2).min(axis=1)
    free = np.tile(_SECOND_FREE, (len(quads), 1))
    free[side < _CURVED_MIN_SIDE_PX, 11:] = False
    fitted = _fit(start, xy, values, hole, free)
    refined = _corners_from_sides(fitted) + centres[:, None, :]
    if not np.all(np.isfinite(refined)) or np.abs(refined - quads).max() > _MAX_CORNER_SHIFT_PX:
        return None
    # a hole cut by the image border is fitted to its visible part: its outer corners are
    # extrapolated (seen: 2.4 px off), so every corner's blurred edges must be in the image
    h, w = img.shape
    inner = np.array([w, h]) - 0.5 - _MIN_INSET_PX
    if refined.min() < _MIN_INSET_PX - 0.5 or np.any(refined > inner):
        return None
    out = np.empty_like(corners)
    for k, quad in enumerate(refined):
        b, a = divmod(k, n_cols)
        for v, (i, j) in enumerate(slots):
            out[2 * b + i, 2 * a + j] = quad[v]
    return out


def find_mask_corners(
    u8: np.ndarray,
    image: np.ndarray,
    board: BoardSpec,
    regions: tuple[np.ndarray, ...] | None = None,
) -> tuple[np.ndarray, str] | None:
    """Find the hole corners of a mask board whose holes are bright in ``u8``.

    Parameters
    ----------
    u8 : (H, W) uint8, holes bright.
    image : (H, W) the original frame, for the sub-pixel edges.
    board : a ``mask`` board.
    regions : :func:`mser_regions` of ``u8`` or of its inverse (computed when None).

    Returns
    -------
    ((N, 2) float64 corner pixels, row-major over the 2·cols × 2·rows grid, ``"mser"``) or None.
    """
    holes = _order_holes(_candidates(u8, regions), board)
    if holes is None:
        return None
    if board.cols > 1 and board.rows > 1:
        centres = np.array([q.mean(axis=0) for q in holes]).reshape(board.rows, board.cols, 2)
        corners = _corners_from_centres(centres)
    else:  # one row or column of holes: no local homography, the hulls' vertices
        corners = _assign_corners(holes, board)
    if corners is None:
        return None
    refined = refine_hole_corners(image, corners)
    if refined is None:
        return None
    return refined.reshape(-1, 2), "mser"
