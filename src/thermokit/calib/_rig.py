"""Extrinsic calibration of a camera rig (e.g. the 360° PanoTherm ring) from board views.

Input: synchronised *instants*, each a mapping camera id → view of the same board pose (a
:class:`BoardDetection`, or anything with ``image_points`` (N, 2) pixels in board order and a
``source`` label), the board, and each camera's intrinsics (fixed here).

1. **PnP per view**: every detection gives ``cam_from_board`` (``cv2.solvePnP`` with IPPE on
   the detection's undistorted, normalised coordinates — any lens model — refined by LM).
2. **Pairwise**: for each pair of cameras that saw the board at the same instants,
   ``cam_a_from_cam_b = cam_a_from_board · board_from_cam_b`` per instant, robustly averaged
   (outlier instants removed by their rotation / translation distance to the median).
3. **Initial rig**: a spanning tree of the pair graph (most shared views first) from the
   reference camera. **Loop closure before**: the rotation of the pairwise estimates
   composed around the ring ``cam0 → cam1 → … → cam0``.
4. **Joint optimisation**: all camera poses and all board poses at once (scipy
   ``least_squares``, robust ``soft_l1`` loss, sparse Jacobian via ``jac_sparsity``),
   minimising the reprojection error of every detection through each camera's full lens
   model; each detection is weighted by its own noise level (re-estimated from its
   residuals, two rounds). The joint solution describes every camera by one pose, so its
   composition around the ring is the identity *by construction*
   (:attr:`RigResult.loop_closure_after_rad` ≈ 1e-16 checks just that); how much each
   overlap had to give way to close the ring is :attr:`RigResult.edge_disagreement_rad`.
5. **Intrinsics with the rig** (``intrinsics=`` the per-camera :class:`IntrinsicsResult`,
   or an :class:`IntrinsicsPrior` from a saved calibration):
   every such camera's intrinsics join the optimisation, held to its own calibration by
   a Gaussian prior from that calibration (``(θ − θ₀)ᵀ Λ (θ − θ₀)``, Λ the information of
   its single-camera views with their poses marginalised). The overlap views — a board at
   the edges of two images at once, exactly where a single-camera calibration is least
   certain — then correct the intrinsics there, instead of the extrinsics absorbing their
   errors. The overlap views are usually among the calibration's own views too; Λ then
   comes from its *other* views only (:func:`intrinsics_information`), so that no view
   counts twice. Intrinsics calibrated from other views keep ``Λ = Σ⁻¹``.

Circle boards: before each reweighting round the measured centres are corrected for the
perspective and lens bias of a circle's image centroid, predicted from the current solution
(:mod:`._circle_bias`, as in the intrinsic calibration).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix, lil_matrix
from scipy.spatial.transform import Rotation

from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.calib._circle_bias import CIRCLE_KINDS, circle_centre_bias_px
from thermokit.calib._detection import Rejection
from thermokit.calib._intrinsics import IntrinsicsPrior
from thermokit.calib._intrinsics_result import IntrinsicsResult
from thermokit.calib._orient import board_symmetries
from thermokit.calib._uncertainty import intrinsics_information
from thermokit.calib._views import detect_instants  # noqa: F401  (re-exported)
from thermokit.camera import FisheyeDistortion, PinholeCamera, RadTanDistortion, Rig, save
from thermokit.geometry import invert_transform, rotation_angle_rad, transform_from

MIN_SHARED_VIEWS = 1
#: An overlap with fewer shared views gives a warning.
FEW_SHARED_VIEWS = 5
#: Board points closer than this (pixels) are near the detectors' limit: in such an overlap
#: many views are missed (on the simulated PanoTherm rig a 9 × 6 checkerboard, 2 px there, is
#: found by both cameras in 3–10 of 12 overlap views; a 5 × 4 one, ~3 px, in 11–13).
RESOLVED_SPACING_PX = 3.0
_PNP_MAX_RMS_PX = 2.0
_ROUNDS = 2
_SAME_VIEW_PX = 3.0  # larger than any circle-centre bias correction
_SIGMA_FLOOR_PX = 0.03
_LOSS_SCALE = 3.0  # soft_l1 scale, in units of each detection's σ
#: Prior eigenvalues are kept ≥ this × the largest (a direction no remaining view
#: constrains gets a negligible, not a singular, prior; the rig's views then decide it).
_PRIOR_MIN_EIGEN = 1e-12
#: A term fixed in the calibration (``--fix``) is held this many times more firmly than the
#: best-determined direction of the prior, and set back exactly to its value after the solve.
_FIXED_TERM_HOLD = 1e6


@dataclass(frozen=True)
class PairEstimate:
    """Pairwise estimate of one overlap: ``cam_a_from_cam_b`` from ``n_views`` instants."""

    cam_a: str
    cam_b: str
    cam_a_from_cam_b: np.ndarray
    n_views: int
    rotation_spread_deg: float  # RMS rotation distance of the instants to the average
    translation_spread_m: float


@dataclass(frozen=True, eq=False)
class RigResult:
    """A calibrated rig and how well it closes.

    Attributes
    ----------
    rig : cameras (intrinsics as given, or refined with the rig when ``intrinsics=`` was
        passed) and ``rig_from_cam``; the rig frame is the
        reference camera's frame unless ``rig_from_reference`` was given.
    reference : the camera whose frame defines the rig frame.
    pairs : the pairwise estimates, keyed ``(cam_a, cam_b)``.
    pair_views : shared instants per pair, keyed ``"cam_a+cam_b"`` (rig order).
    pairwise_from_pnp : per pair ``"cam_a+cam_b"``, the pairwise estimate ``cam_a_from_cam_b``
        (4, 4) from averaged PnP poses (before the joint step).
    ring : the cameras in ring order.
    loop_closure_before_rad : rotation angle of the pairwise estimates composed around the
        ring (None when an overlap of the ring has no shared views).
    loop_closure_after_rad : the same for the joint solution (identity by construction).
    edge_disagreement_rad : per ring edge ``"a+b"``, the rotation between the joint solution
        and that edge's own pairwise estimate (how much the overlap gave way).
    rms_px : RMS reprojection error of all detections after the joint optimisation, pixels.
    per_camera_rms_px : the same per camera.
    per_camera_views : detections per camera used in the joint optimisation.
    std_rotation_deg, std_translation_m : per camera, the standard deviation of its pose
        (rotation, translation) from the joint optimisation's Jacobian.
    instants : instants (board poses) used in the joint optimisation.
    rejected : detections dropped (failed PnP, outlier instants), with reasons.
    warnings : why the result may be unreliable.
    intrinsics : the intrinsic calibrations that the rig's intrinsics were refined under
        (the ``intrinsics=`` argument, per camera; empty when the intrinsics were fixed).
    """

    rig: Rig
    reference: str
    pairs: dict[tuple[str, str], PairEstimate]
    pair_views: dict[str, int]
    pairwise_from_pnp: dict[str, np.ndarray]
    ring: list[str]
    loop_closure_before_rad: float | None
    loop_closure_after_rad: float | None
    edge_disagreement_rad: dict[str, float]
    rms_px: float
    per_camera_rms_px: dict[str, float]
    per_camera_views: dict[str, int]
    std_rotation_deg: dict[str, float]
    std_translation_m: dict[str, float]
    instants: int
    rejected: list[Rejection] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    intrinsics: dict[str, IntrinsicsResult | IntrinsicsPrior] = field(default_factory=dict)

    @property
    def loop_closure_before_deg(self) -> float | None:
        b = self.loop_closure_before_rad
        return None if b is None else float(np.rad2deg(b))

    @property
    def loop_closure_after_deg(self) -> float | None:
        a = self.loop_closure_after_rad
        return None if a is None else float(np.rad2deg(a))

    def plan_axes(self) -> tuple[int, int]:
        """The rig frame's horizontal axes for a top-down view (:meth:`Rig.plan_axes`)."""
        return self.rig.plan_axes()

    def heading_deg(self) -> dict[str, float]:
        """Each camera's heading in the top-down plane, degrees.

        See :meth:`Rig.heading_deg`: about the reference camera's vertical in its frame, the
        vehicle's yaw otherwise.
        """
        return self.rig.heading_deg()

    def metadata(self) -> dict[str, float | int | str]:
        out: dict[str, float | int | str] = {
            "reference": self.reference,
            "rms_px": self.rms_px,
            "instants": self.instants,
            "reliable": not self.warnings,
        }
        if self.loop_closure_before_deg is not None:
            out["loop_closure_before_deg"] = self.loop_closure_before_deg
        if self.loop_closure_after_deg is not None:
            out["loop_closure_after_deg"] = self.loop_closure_after_deg
        return out

    def save(self, path: str | Path) -> Path:
        """Write the rig as thermokit calibration YAML (``thermokit.camera.load`` reads it)."""
        return save(self.rig, path, metadata=self.metadata())


# ------------------------------------------------------------------------------ helpers
def _normalised(camera: PinholeCamera, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rays, valid = camera.unproject(uv, return_valid=True)
    xy = np.where(valid[:, None], rays[:, :2] / np.where(valid, rays[:, 2], 1.0)[:, None], 0.0)
    return xy, valid


def _pnp(camera: PinholeCamera, obj: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, float]:
    """(cam_from_board (4, 4), RMS reprojection error px) — inf RMS when PnP fails."""
    xy, valid = _normalised(camera, uv)
    if valid.sum() < 4:
        return np.eye(4), np.inf
    o, p = obj[valid].astype(np.float64), xy[valid].astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(o, p, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return np.eye(4), np.inf
    rvec, tvec = cv2.solvePnPRefineLM(o, p, np.eye(3), None, rvec, tvec)
    pose = transform_from(Rotation.from_rotvec(rvec.ravel()), tvec.ravel())
    proj, ok2 = camera.project(obj @ pose[:3, :3].T + pose[:3, 3], return_valid=True)
    if not ok2.all():
        return pose, np.inf
    return pose, float(np.sqrt(np.mean(np.sum((proj - uv) ** 2, axis=1))))


def pnp_cam_from_board(
    camera: PinholeCamera, board: BoardSpec, image_points: np.ndarray
) -> np.ndarray | None:
    """Board pose from one view through any lens model.

    ``cv2.solvePnP`` (IPPE, planar) on the view's undistorted, normalised coordinates, refined
    by ``cv2.solvePnPRefineLM``.

    Parameters
    ----------
    camera : the calibrated camera.
    board : the board seen.
    image_points : (N, 2) float64 pixels in board order.

    Returns
    -------
    cam_from_board : (4, 4) float64, or None when the pose cannot be found or reprojects
        worse than 2 px RMS.
    """
    uv = np.asarray(image_points, dtype=np.float64)
    if uv.shape != (board.n_points, 2):
        raise InvalidInputError(
            f"image_points must have shape ({board.n_points}, 2) for {board}, got {uv.shape}"
        )
    pose, rms = _pnp(camera, board.object_points(), uv)
    return pose if rms <= _PNP_MAX_RMS_PX else None


def _average_transforms(mats: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Robust mean of rigid transforms: (mean (4, 4), inlier mask, rot spread °, trans m)."""
    rots = Rotation.from_matrix(np.array([m[:3, :3] for m in mats]))
    trans = np.array([m[:3, 3] for m in mats])
    keep = np.ones(len(mats), dtype=bool)
    for _ in range(3):
        centre = rots[keep].mean()
        t_med = np.median(trans[keep], axis=0)
        ang = (rots * centre.inv()).magnitude()
        dist = np.linalg.norm(trans - t_med, axis=1)
        a_lim = max(3.0 * 1.4826 * np.median(ang[keep]), np.deg2rad(0.05))
        d_lim = max(3.0 * 1.4826 * np.median(dist[keep]), 5e-4)
        new = (ang <= a_lim) & (dist <= d_lim)
        if new.sum() < max(2, len(mats) // 2) or np.array_equal(new, keep):
            break
        keep = new
    centre = rots[keep].mean()
    mean = transform_from(centre, trans[keep].mean(axis=0))
    ang = (rots[keep] * centre.inv()).magnitude()
    spread = np.linalg.norm(trans[keep] - trans[keep].mean(axis=0), axis=1)
    return (mean, keep, float(np.rad2deg(np.sqrt(np.mean(ang**2)))),
            float(np.sqrt(np.mean(spread**2))))  # fmt: skip


def loop_closure_rad(
    cam_from_cam: Mapping[tuple[str, str], np.ndarray], ring: Sequence[str]
) -> float | None:
    """Rotation angle (radians) of the chained relative rotations around ``ring``, or None.

    The chain is ``ring[0]_from_ring[1] · ring[1]_from_ring[2] · … · ring[-1]_from_ring[0]``;
    None when an edge is missing (``cam_from_cam[(a, b)]`` is ``a_from_b``).
    """
    total = np.eye(4)
    for k in range(len(ring)):
        a, b = ring[k], ring[(k + 1) % len(ring)]
        if (a, b) in cam_from_cam:
            step = cam_from_cam[(a, b)]
        elif (b, a) in cam_from_cam:
            step = invert_transform(cam_from_cam[(b, a)])
        else:
            return None
        total = total @ step
    return rotation_angle_rad(total)


def _pose_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation (rad) + translation (m, weighted 1 rad per 5 cm) between two transforms."""
    return (
        rotation_angle_rad(invert_transform(a) @ b)
        + float(np.linalg.norm(a[:3, 3] - b[:3, 3])) / 0.05
    )


def _agree_on_symmetry(spec: BoardSpec, poses: list[dict[str, np.ndarray]],
                       kept: list[dict[str, np.ndarray]], cameras: Mapping[str, PinholeCamera],
                       names: list[str]) -> int:  # fmt: skip
    """Relabel views so that all cameras of an instant agree on which point is which.

    A board that maps onto itself under a half turn (a symmetric circle grid, a mask board,
    OpenCV's 4×11 asymmetric grid, most checkerboards) is put in one order per camera by
    :func:`~thermokit.calib.canonical_order`, but when it is rolled by ≈ 90° in the image
    the two cameras of an overlap can pick different orders, and their relative pose is
    then off by ≈ 180°. Per pair of cameras, every view of the second camera is tried in
    each of the board's orientation-preserving symmetries; the relative pose supported by
    the most instants wins (on a tie, the one with the cameras closest together: a wrong
    label puts the second camera across the board's normal, typically a metre away), and
    each instant keeps the labelling closest to it. Changes
    ``poses`` / ``kept`` in place; returns the number of relabelled views.
    """
    perms = []
    obj = spec.object_points()
    for perm in board_symmetries(spec)[1:]:
        moved = obj[perm]  # a proper rotation of the board plane keeps it facing the camera
        a, b = obj[:, :2] - obj[:, :2].mean(0), moved[:, :2] - moved[:, :2].mean(0)
        if np.linalg.det(a.T @ b) > 0:
            perms.append(perm)
    if not perms:
        return 0
    order = {c: k for k, c in enumerate(names)}
    changed = 0
    by_pair: dict[tuple[str, str], list[int]] = {}
    for i, pose_i in enumerate(poses):
        ids = sorted(pose_i, key=order.__getitem__)
        for c in ids[1:]:
            by_pair.setdefault((ids[0], c), []).append(i)
    for (a, b), idx in by_pair.items():
        cands: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []
        for i in idx:
            uv = kept[i][b]
            options = [(uv, poses[i][b])]
            for perm in perms:
                relabelled = np.empty_like(uv)
                relabelled[perm] = uv
                pose, rms = _pnp(cameras[b], obj, relabelled)
                if rms <= _PNP_MAX_RMS_PX:
                    options.append((relabelled, pose))
            cands.append([(u, p, poses[i][a] @ invert_transform(p)) for u, p in options])
        flat = [rel for opts in cands for _, _, rel in opts]

        def support(rel: np.ndarray, cands: list = cands) -> int:  # wrong labels: ≈ π away
            return sum(min(_pose_distance(rel, r) for _, _, r in opts) < 0.3 for opts in cands)

        # most supported; ties (e.g. a single shared view) go to the closer pair of cameras —
        # a wrong label mirrors camera b across the board's normal, far from camera a
        best = max(flat, key=lambda rel: (support(rel), -float(np.linalg.norm(rel[:3, 3]))))
        for i, opts in zip(idx, cands, strict=True):
            k = int(np.argmin([_pose_distance(best, r) for _, _, r in opts]))
            if k:
                kept[i][b], poses[i][b] = opts[k][0], opts[k][1]
                changed += 1
    return changed


def _pose_vec(m: np.ndarray) -> np.ndarray:
    return np.r_[Rotation.from_matrix(m[:3, :3]).as_rotvec(), m[:3, 3]]


def _mats(vecs: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (len(vecs), 1, 1))
    out[:, :3, :3] = Rotation.from_rotvec(vecs[:, :3]).as_matrix()
    out[:, :3, 3] = vecs[:, 3:]
    return out


# ---------------------------------------------------------------------------- calibrate
def _check_inputs(views, cameras) -> list[dict]:
    if not cameras:
        raise InvalidInputError("calibrate_rig needs the cameras' intrinsics")
    out = []
    for k, inst in enumerate(views):
        if not isinstance(inst, Mapping):
            raise InvalidInputError(f"instant {k} is not a mapping camera id → BoardDetection")
        unknown = set(inst) - set(cameras)
        if unknown:
            raise InvalidInputError(
                f"instant {k} has views of cameras {sorted(unknown)} without intrinsics "
                f"(cameras: {list(cameras)})"
            )
        out.append(dict(inst))
    return out


def calibrate_rig(
    views: Sequence[Mapping[str, Any]],
    board: BoardSpec | str,
    cameras: Mapping[str, PinholeCamera],
    reference: str | None = None,
    *,
    ring: Sequence[str] | None = None,
    rig_from_reference: np.ndarray | None = None,
    min_shared_views: int = MIN_SHARED_VIEWS,
    intrinsics: Mapping[str, IntrinsicsResult | IntrinsicsPrior] | None = None,
    circle_bias: bool = True,
) -> RigResult:
    """Calibrate the extrinsics of a rig (see the module docstring).

    Parameters
    ----------
    views : instants, each a mapping camera id → view of the same board pose (instants seen
        by one camera only are ignored), e.g. from :func:`detect_instants`.
    board : the board (``BoardSpec`` or its text).
    cameras : camera id → calibrated camera (intrinsics, fixed); the order is the ring order.
    reference : camera whose frame is the rig frame (default: the first camera).
    ring : ring order for the loop closure (default: the order of ``cameras``).
    rig_from_reference : (4, 4) pose of the reference camera in the rig frame (default
        identity: the rig frame is the reference camera's).
    min_shared_views : fewest instants a pair needs to count as an overlap.
    intrinsics : camera id → that camera's intrinsic calibration with a covariance (an
        :class:`IntrinsicsResult`, or an :class:`IntrinsicsPrior` read from a file by
        :func:`load_intrinsics`): refine those cameras' intrinsics jointly, under a prior
        from their own calibration (step 5 of the module docstring); ``cameras`` must hold
        the same cameras. Default: the intrinsics are fixed.
    circle_bias : for circle boards, correct the centres for the perspective and lens bias of
        a circle's image centroid (see the module docstring); ``False`` when the points are
        exact projections of the centres, or the features are not flat disks.

    Returns
    -------
    RigResult

    Raises
    ------
    CalibrationError
        A camera shares no board views with the others, so its pose is unknown.
    InvalidInputError
        Views of cameras without intrinsics, or an unknown reference camera.
    """
    spec = board if isinstance(board, BoardSpec) else BoardSpec.parse(board)
    instants = _check_inputs(views, cameras)
    names = list(cameras)
    ring = list(ring) if ring is not None else names
    reference = reference or names[0]
    if reference not in cameras:
        raise InvalidInputError(f"reference camera {reference!r} is not one of {names}")
    obj = spec.object_points()
    rejected: list[Rejection] = []
    # 1. PnP per view
    poses: list[dict[str, np.ndarray]] = []
    kept: list[dict[str, np.ndarray]] = []  # image points per camera
    in_rig: dict[str, list[Any]] = {}  # camera id → its views in the joint optimisation
    for inst in instants:
        if len(inst) < 2:
            continue
        pose_i, uv_i = {}, {}
        for cid, view in inst.items():
            uv = np.asarray(view.image_points, dtype=np.float64)
            source = str(getattr(view, "source", cid))
            if uv.shape != (spec.n_points, 2):
                why = f"{len(uv)} points, the board {spec} has {spec.n_points}: another board?"
                if getattr(view, "ids", None) is not None:  # a partial ChArUco view
                    why = f"partial view ({len(uv)} of {spec.n_points} corners): not for the rig"
                rejected.append(Rejection(source, why))
                continue
            pose, rms = _pnp(cameras[cid], obj, uv)
            if rms <= _PNP_MAX_RMS_PX:
                pose_i[cid], uv_i[cid] = pose, uv
            else:
                rejected.append(Rejection(source, f"board pose (PnP) fails: RMS {rms:.2f} px"))
        if len(pose_i) >= 2:
            poses.append(pose_i)
            kept.append(uv_i)
            for cid in pose_i:
                in_rig.setdefault(cid, []).append(inst[cid])
    # 1b. one labelling of a symmetric board across the cameras of each instant
    _agree_on_symmetry(spec, poses, kept, cameras, names)
    # 2. pairwise averages
    pairs: dict[tuple[str, str], PairEstimate] = {}
    members: dict[tuple[str, str], list[int]] = {}
    for i, pose_i in enumerate(poses):
        ids = [c for c in names if c in pose_i]
        for a_idx, a in enumerate(ids):
            for b in ids[a_idx + 1 :]:
                members.setdefault((a, b), []).append(i)
    for (a, b), idx in members.items():
        if len(idx) < min_shared_views:
            continue
        rel = [poses[i][a] @ invert_transform(poses[i][b]) for i in idx]
        mean, _, rot_sp, tr_sp = _average_transforms(rel)
        pairs[(a, b)] = PairEstimate(a, b, mean, len(idx), rot_sp, tr_sp)
    # 3. spanning tree from the reference (pairs with most views first)
    ref_from = {reference: np.eye(4)}
    edges = sorted(pairs.values(), key=lambda p: -p.n_views)
    grown = True
    while grown:
        grown = False
        for p in edges:
            if p.cam_a in ref_from and p.cam_b not in ref_from:
                ref_from[p.cam_b] = ref_from[p.cam_a] @ p.cam_a_from_cam_b
                grown = True
            elif p.cam_b in ref_from and p.cam_a not in ref_from:
                ref_from[p.cam_a] = ref_from[p.cam_b] @ invert_transform(p.cam_a_from_cam_b)
                grown = True
    missing = [c for c in names if c not in ref_from]
    if missing:
        counts = {f"{a}+{b}": len(v) for (a, b), v in members.items()}
        raise CalibrationError(
            f"camera(s) {missing} share no board views with the rest of the rig (through "
            f"overlaps with ≥ {min_shared_views} views; views per pair: {counts or 'none'}): "
            "record the board in every overlap between neighbouring cameras, held still and "
            "fully visible in both"
        )
    before = loop_closure_rad({k: p.cam_a_from_cam_b for k, p in pairs.items()}, ring)
    # 4. joint optimisation
    priors = _priors(intrinsics or {}, cameras, in_rig)
    joint = _joint(kept, poses, spec, cameras, names, reference, ref_from, priors,
                   circle_bias and spec.kind in CIRCLE_KINDS)  # fmt: skip
    ref_from_cam = joint["ref_from_cam"]
    cameras = {**cameras, **joint["cameras"]}
    ring_edges = [(ring[k], ring[(k + 1) % len(ring)]) for k in range(len(ring))]
    rel_joint = {(a, b): invert_transform(ref_from_cam[a]) @ ref_from_cam[b] for a, b in ring_edges}
    after = loop_closure_rad(rel_joint, ring) if before is not None else None
    disagreement = {}
    for (a, b), rel in rel_joint.items():
        edge = pairs.get((a, b)) or pairs.get((b, a))
        if edge is None:
            continue
        direct = (edge.cam_a_from_cam_b if edge.cam_a == a
                  else invert_transform(edge.cam_a_from_cam_b))  # fmt: skip
        disagreement[f"{a}+{b}"] = rotation_angle_rad(invert_transform(direct) @ rel)
    top = np.eye(4) if rig_from_reference is None else np.asarray(rig_from_reference, float)
    rig = Rig({c: cameras[c] for c in names}, {c: top @ ref_from_cam[c] for c in names})
    warnings = []
    for a, b in ring_edges:
        edge = pairs.get((a, b)) or pairs.get((b, a))
        n = 0 if edge is None else edge.n_views
        if n < FEW_SHARED_VIEWS:
            warnings.append(_few_shared_warning(a, b, n, kept))
    if before is None and len(ring) > 2:
        warnings.append("the ring is not closed by board views: no loop-closure check")
    pair_views = {f"{a}+{b}": p.n_views for (a, b), p in pairs.items()}
    pairwise = {f"{a}+{b}": p.cam_a_from_cam_b for (a, b), p in pairs.items()}
    per_cam_views = {c: sum(c in inst for inst in kept) for c in names}
    return RigResult(
        rig, reference, pairs, pair_views, pairwise, ring, before, after, disagreement,
        joint["rms"], joint["per_camera_rms"], per_cam_views, joint["std_rot_deg"],
        joint["std_trans_m"], len(kept), rejected, warnings, dict(intrinsics or {}),
    )  # fmt: skip


def _few_shared_warning(a: str, b: str, n: int, kept: list[dict[str, np.ndarray]]) -> str:
    """The warning for an overlap with few shared views.

    When the board is small in that overlap (points closer than :data:`RESOLVED_SPACING_PX`),
    say so: such views are often missed, and a board with fewer, larger features is found more
    often.
    """
    msg = f"overlap {a}–{b} has only {n} shared board view(s)"
    spacing = [_nearest_spacing_px(inst[c]) for inst in kept if a in inst and b in inst
               for c in (a, b)]  # fmt: skip
    if spacing and float(np.median(spacing)) < RESOLVED_SPACING_PX:
        msg += (
            f"; the board points there are only {np.median(spacing):.1f} px apart: a board "
            f"with fewer, larger squares or circles (≥ {RESOLVED_SPACING_PX:.0f} px apart in "
            "the overlap) is found in more of its views"
        )
    return msg


def _nearest_spacing_px(uv: np.ndarray) -> float:
    """Smallest distance between two of a view's image points, pixels."""
    d = np.linalg.norm(uv[:, None] - uv[None], axis=2)
    d[np.diag_indices(len(uv))] = np.inf
    return float(d.min())


def _camera_params(camera: PinholeCamera) -> np.ndarray:
    return np.r_[camera.fx, camera.fy, camera.cx, camera.cy,
                 np.asarray(camera.distortion.coefficients, dtype=np.float64)]  # fmt: skip


def _soft_l1_then_linear(n_robust: int):
    """A ``least_squares`` loss: soft-L1 on the first ``n_robust`` residuals, squares on the rest.

    The first ``n_robust`` residuals are the detections; the rest are prior rows, kept as plain
    squares: a robust loss would weaken them exactly when they matter.
    """

    def loss(z: np.ndarray) -> np.ndarray:
        out = np.empty((3, len(z)))
        out[0], out[1], out[2] = z, 1.0, 0.0
        zr = z[:n_robust]
        t = 1.0 + zr
        out[0, :n_robust] = 2.0 * (np.sqrt(t) - 1.0)
        out[1, :n_robust] = t**-0.5
        out[2, :n_robust] = -0.5 * t**-1.5
        return out

    return loss


def _last_call(fn):
    """``fn`` remembering its last argument and result.

    ``least_squares`` evaluates the residuals and then the Jacobian at the same point; one call
    computes both.
    """
    last: list = [None, None]

    def call(x: np.ndarray):
        if last[0] is None or not np.array_equal(last[0], x):
            last[0], last[1] = np.array(x, copy=True), fn(x)
        return last[1]

    return call


def _k_dist(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, distortion coefficients) from ``theta`` = (fx, fy, cx, cy, coefficients…)."""
    k = np.array([[theta[0], 0.0, theta[2]], [0.0, theta[1], theta[3]], [0.0, 0.0, 1.0]])
    return k, np.asarray(theta[4:], dtype=np.float64)


def _with_params(camera: PinholeCamera, theta: np.ndarray) -> PinholeCamera:
    k, dist = _k_dist(theta)
    if isinstance(camera.distortion, (RadTanDistortion, FisheyeDistortion)):
        return PinholeCamera(k, camera.resolution_wh, type(camera.distortion)(dist))
    return PinholeCamera(k, camera.resolution_wh, camera.distortion)  # no coefficients


def _same_view(a: Any, b: Any) -> bool:
    """The same detection: the same object, or the same source and points.

    The points are compared up to the circle-centre bias correction an intrinsic calibration
    applies to its views.
    """
    if a is b:
        return True
    pa, pb = np.asarray(a.image_points), np.asarray(b.image_points)
    return bool(
        getattr(a, "source", None) == getattr(b, "source", None)
        and pa.shape == pb.shape
        and np.abs(pa - pb).max(initial=0.0) <= _SAME_VIEW_PX
    )


def _priors(
    intrinsics: Mapping[str, IntrinsicsResult | IntrinsicsPrior],
    cameras: Mapping[str, PinholeCamera],
    in_rig: Mapping[str, Sequence[Any]],
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per camera: (θ₀, W, fixed) with ``|W (θ − θ₀)|²`` the prior's ``(θ − θ₀)ᵀ Λ (θ − θ₀)``.

    ``fixed`` marks the terms held at zero in the calibration (zero rows of its covariance).

    Λ is the information of the calibration's views that are not in the rig (``in_rig``: camera
    id → its views in the joint optimisation), or ``Σ⁻¹`` when they all are not.
    """
    out = {}
    for cid, res in intrinsics.items():
        if cid not in cameras:
            raise InvalidInputError(f"intrinsics for {cid!r}, which is not one of the cameras")
        theta0 = _camera_params(res.camera)
        if not np.allclose(theta0, _camera_params(cameras[cid])):
            raise InvalidInputError(
                f"intrinsics[{cid!r}] is not the calibration of cameras[{cid!r}]: pass "
                "cameras={id: result.camera} for the same results"
            )
        cov = res.covariance
        if cov is None or cov.shape != (len(theta0), len(theta0)) or not np.all(np.isfinite(cov)):
            raise InvalidInputError(
                f"the intrinsic calibration of {cid!r} has no usable covariance: calibrate "
                "it with the default weighted refinement, or leave it out of intrinsics="
            )
        free = np.any(cov != 0, axis=0)  # terms fixed in the calibration: zero rows
        try:
            info = np.zeros_like(cov)
            info[np.ix_(free, free)] = np.linalg.inv(cov[np.ix_(free, free)])
        except np.linalg.LinAlgError:
            raise InvalidInputError(
                f"the covariance of {cid!r}'s intrinsics is singular: some parameter is not "
                "determined by its views; leave it out of intrinsics="
            ) from None
        shared = [
            k
            for k, view in enumerate(res.views)
            if any(_same_view(view, other) for other in in_rig.get(cid, ()))
        ]
        # those views must not count twice (a saved prior has no views to share)
        if shared and isinstance(res, IntrinsicsResult) and res.view_sigma_px is not None:
            info = intrinsics_information(res, exclude=shared)
        if not free.all():  # a fixed term stays put (and is set back exactly after the solve)
            best = np.linalg.eigvalsh(info[np.ix_(free, free)]).max() if free.any() else 1.0
            info[~free, :] = 0.0
            info[:, ~free] = 0.0
            info[~free, ~free] = _FIXED_TERM_HOLD * best
        lam, vec = np.linalg.eigh((info + info.T) / 2)
        lam = np.clip(lam, _PRIOR_MIN_EIGEN * max(float(lam.max()), 0.0), None)
        out[cid] = (theta0, np.sqrt(lam)[:, None] * vec.T, ~free)
    return out


def _joint(kept, poses, spec, cameras, names, reference, ref_from, priors, debias) -> dict:
    """Joint least squares over camera poses, board poses and the intrinsics of some cameras.

    The poses of all cameras but the reference; the intrinsics of the cameras in ``priors``.
    """
    obj_board = spec.object_points()
    free = [c for c in names if c != reference]
    n_cam = len(free)
    obs = []  # (instant, camera, image points)
    for i, inst in enumerate(kept):
        for cid, uv in inst.items():
            obs.append((i, cid, uv))
    # initial board poses in the reference frame: average over the cameras that saw it
    board0 = []
    for pose_i in poses:
        cands = [ref_from[c] @ pose_i[c] for c in pose_i]
        board0.append(_average_transforms(cands)[0] if len(cands) > 2 else cands[0])
    cam0 = [invert_transform(ref_from[c]) for c in free]  # cam_from_ref
    n_pose = 6 * n_cam + 6 * len(board0)
    intr_cols: dict[str, slice] = {}
    for cid, (theta0, *_) in priors.items():
        start = n_pose + sum(len(priors[c][0]) for c in intr_cols)
        intr_cols[cid] = slice(start, start + len(theta0))
    x0 = np.concatenate([np.concatenate([_pose_vec(m) for m in cam0]) if free else np.zeros(0),
                         np.concatenate([_pose_vec(m) for m in board0])]
                        + [priors[c][0] for c in intr_cols])  # fmt: skip
    cam_index = {c: k for k, c in enumerate(free)}
    sizes = np.array([2 * len(d) for _, _, d in obs])
    offsets = np.r_[0, np.cumsum(sizes)]
    n_prior_rows = sum(len(priors[c][0]) for c in intr_cols)
    sparsity = lil_matrix((offsets[-1] + n_prior_rows, len(x0)), dtype=int)
    for k, (i, cid, _) in enumerate(obs):
        rows = slice(offsets[k], offsets[k + 1])
        if cid in cam_index:
            c = cam_index[cid]
            sparsity[rows, 6 * c : 6 * c + 6] = 1
        sparsity[rows, 6 * n_cam + 6 * i : 6 * n_cam + 6 * i + 6] = 1
        if cid in intr_cols:
            sparsity[rows, intr_cols[cid]] = 1
    row = offsets[-1]
    for cols in intr_cols.values():
        n = cols.stop - cols.start
        sparsity[row : row + n, cols] = 1
        row += n

    def camera_at(x: np.ndarray, cid: str) -> PinholeCamera:
        if cid in intr_cols:
            return _with_params(cameras[cid], x[intr_cols[cid]])
        return cameras[cid]

    def prior_residuals(x: np.ndarray) -> np.ndarray:
        parts = [priors[c][1] @ (x[cols] - priors[c][0]) for c, cols in intr_cols.items()]
        return np.concatenate(parts) if parts else np.zeros(0)

    by_camera: dict[str, list[int]] = {}
    for k, (_, cid, _) in enumerate(obs):
        by_camera.setdefault(cid, []).append(k)
    obj = [obj_board] * len(obs)
    raw = [uv for _, _, uv in obs]
    img = list(raw)  # the centres the residuals use (circle boards: bias-corrected)

    def pose_mats(x: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """(cam_from_ref of every camera, ref_from_board of the instants) at ``x``.

        The reference's cam_from_ref is the identity.
        """
        cams = _mats(x[: 6 * n_cam].reshape(-1, 6)) if n_cam else np.zeros((0, 4, 4))
        cam_from_ref = {c: cams[cam_index[c]] if c in cam_index else np.eye(4) for c in names}
        return cam_from_ref, _mats(x[6 * n_cam : n_pose].reshape(-1, 6))

    def residuals_raw(x: np.ndarray) -> list[np.ndarray]:
        cams, boards = pose_mats(x)
        out: list[np.ndarray] = [np.zeros(0)] * len(obs)
        for cid, ks in by_camera.items():
            pts, splits = [], []
            for k in ks:
                m = cams[cid] @ boards[obs[k][0]]
                pts.append(obj[k] @ m[:3, :3].T + m[:3, 3])
                splits.append(len(obj[k]))
            uv, valid = camera_at(x, cid).project(np.concatenate(pts), return_valid=True)
            uv = np.where(valid[:, None], uv, 1e4)  # behind the lens: a large, finite residual
            for k, part in zip(ks, np.split(uv, np.cumsum(splits)[:-1]), strict=True):
                out[k] = (part - img[k]).ravel()
        return out

    analytic = all(
        isinstance(cameras[c], PinholeCamera)
        and isinstance(cameras[c].distortion, RadTanDistortion)
        for c in by_camera
    )
    obj64 = np.ascontiguousarray(obj_board, dtype=np.float64)
    fixed_k = {c: (np.asarray(cameras[c].K, dtype=np.float64),
                   np.asarray(cameras[c].distortion.coefficients, dtype=np.float64))
               for c in by_camera}  # fmt: skip

    def residuals_and_jacobian(x: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, csr_matrix]:
        """Scaled residuals and their analytic Jacobian — radial-tangential cameras only.

        OpenCV's projection derivatives chained through ``cv2.composeRT``.
        """
        res, data, rows, cols = [], [], [], []
        for k, (i, cid, _) in enumerate(obs):
            uv_obs = img[k]
            rb, tb = (
                x[6 * n_cam + 6 * i : 6 * n_cam + 6 * i + 3],
                x[6 * n_cam + 6 * i + 3 : 6 * n_cam + 6 * i + 6],
            )
            kmat, dist = fixed_k[cid] if cid not in intr_cols else _k_dist(x[intr_cols[cid]])
            if cid in cam_index:
                c = cam_index[cid]
                rc, tc = x[6 * c : 6 * c + 3], x[6 * c + 3 : 6 * c + 6]
                r3, t3, dr3dr1, dr3dt1, dr3dr2, dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2 = (
                    cv2.composeRT(rb, tb, rc, tc)
                )
            else:
                r3, t3 = rb, tb
            uv, jac = cv2.projectPoints(obj64, r3, t3, kmat, dist)
            w = 1.0 / scale[offsets[k]]
            res.append((uv.reshape(-1, 2) - uv_obs).ravel() * w)
            j_r, j_t = jac[:, :3], jac[:, 3:6]
            blocks = []
            if cid in cam_index:
                d_board = np.hstack([j_r @ dr3dr1 + j_t @ dt3dr1, j_r @ dr3dt1 + j_t @ dt3dt1])
                d_cam = np.hstack([j_r @ dr3dr2 + j_t @ dt3dr2, j_r @ dr3dt2 + j_t @ dt3dt2])
                blocks.append((d_cam, 6 * cam_index[cid]))
            else:
                d_board = jac[:, :6]
            blocks.append((d_board, 6 * n_cam + 6 * i))
            if cid in intr_cols:
                n_par = intr_cols[cid].stop - intr_cols[cid].start
                blocks.append((jac[:, 6 : 6 + n_par], intr_cols[cid].start))
            rr = np.arange(offsets[k], offsets[k + 1])
            for block, c0 in blocks:
                data.append((block * w).ravel())
                rows.append(np.repeat(rr, block.shape[1]))
                cols.append(np.tile(np.arange(c0, c0 + block.shape[1]), len(rr)))
        res.append(prior_residuals(x))
        row = offsets[-1]
        for cid, sl in intr_cols.items():
            wmat = priors[cid][1]
            rr = np.arange(row, row + wmat.shape[0])
            data.append(wmat.ravel())
            rows.append(np.repeat(rr, wmat.shape[1]))
            cols.append(np.tile(np.arange(sl.start, sl.stop), len(rr)))
            row += wmat.shape[0]
        jm = csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(row, len(x)))  # fmt: skip
        return np.concatenate(res), jm

    x = x0.copy()
    sigma = np.ones(len(obs))
    for round_ in range(_ROUNDS + 1):
        if round_ and debias:
            cams, boards = pose_mats(x)
            for k, (i, cid, _) in enumerate(obs):
                bias = circle_centre_bias_px(camera_at(x, cid), cams[cid] @ boards[i], spec)
                img[k] = raw[k] - bias
        res = residuals_raw(x)
        ssr = np.array([float(r @ r) for r in res])
        sigma = np.maximum(np.sqrt(ssr / np.maximum(sizes - 6, 1)), _SIGMA_FLOOR_PX)
        scale = np.repeat(sigma, sizes)

        def fun(xx: np.ndarray, scale: np.ndarray = scale) -> np.ndarray:
            return np.concatenate([np.concatenate(residuals_raw(xx)) / scale,
                                   prior_residuals(xx)])  # fmt: skip

        loss = _soft_l1_then_linear(offsets[-1])  # the prior rows are never down-weighted
        if analytic:
            both = _last_call(lambda xx, scale=scale: residuals_and_jacobian(xx, scale))
            fit = least_squares(lambda xx, f=both: f(xx)[0], x, jac=lambda xx, f=both: f(xx)[1],
                                method="trf", loss=loss, f_scale=_LOSS_SCALE, x_scale="jac",
                                ftol=1e-8, xtol=1e-8, max_nfev=100)  # fmt: skip
        else:
            fit = least_squares(fun, x, jac_sparsity=sparsity, method="trf", loss=loss,
                                f_scale=_LOSS_SCALE, x_scale="jac", ftol=1e-8, xtol=1e-8,
                                max_nfev=100)  # fmt: skip
        x = fit.x
    res = residuals_raw(x)
    all_res = np.concatenate(res)
    rms = float(np.sqrt(np.mean(all_res.reshape(-1, 2) ** 2) * 2))
    per_cam = {
        cid: float(np.sqrt(np.mean(np.concatenate([res[k] for k in ks]).reshape(-1, 2) ** 2) * 2))
        for cid, ks in by_camera.items()
    }
    std_rot, std_tr = {reference: 0.0}, {reference: 0.0}
    if n_cam:
        try:
            jm = fit.jac.toarray() if hasattr(fit.jac, "toarray") else np.asarray(fit.jac)
            r = fit.fun
            chi2 = float(r @ r) / max(len(r) - len(x), 1)
            cov = np.linalg.pinv(jm.T @ jm)[: 6 * n_cam, : 6 * n_cam] * chi2
            for c, k in cam_index.items():
                rot_block = cov[6 * k : 6 * k + 3, 6 * k : 6 * k + 3]
                tr_block = cov[6 * k + 3 : 6 * k + 6, 6 * k + 3 : 6 * k + 6]
                std_rot[c] = float(np.rad2deg(np.sqrt(np.trace(rot_block))))
                std_tr[c] = float(np.sqrt(np.trace(tr_block)))
        except (np.linalg.LinAlgError, ValueError):
            pass
    cams = pose_mats(x)[0]
    ref_from_cam = {reference: np.eye(4)}
    for c in cam_index:
        ref_from_cam[c] = invert_transform(cams[c])
    x = x.copy()
    for cid, cols in intr_cols.items():  # terms fixed in the calibration: exactly where they were
        theta0, _, fixed = priors[cid]
        x[cols] = np.where(fixed, theta0, x[cols])
    refined = {c: camera_at(x, c) for c in intr_cols}
    return {"ref_from_cam": ref_from_cam, "rms": rms, "per_camera_rms": per_cam,
            "std_rot_deg": std_rot, "std_trans_m": std_tr, "cameras": refined}  # fmt: skip
