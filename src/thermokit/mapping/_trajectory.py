"""Camera trajectories: TUM and Redwood ``.log`` files, and the absolute trajectory error."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from thermokit._errors import InvalidInputError, ThermokitIOError


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Camera poses over time.

    Parameters
    ----------
    timestamps_s : (N,) float64, seconds, strictly increasing
    world_from_cam : (N, 4, 4) float64 rigid transforms, camera (OpenCV) to world
    frame_index : (N,) int64 or None
        The source frame number of each pose (None: 0 … N-1).
    """

    timestamps_s: np.ndarray
    world_from_cam: np.ndarray
    frame_index: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.timestamps_s, dtype=np.float64).reshape(-1)
        poses = np.asarray(self.world_from_cam, dtype=np.float64)
        if poses.shape != (len(t), 4, 4):
            raise InvalidInputError(
                f"world_from_cam must be ({len(t)}, 4, 4) for {len(t)} timestamps, got "
                f"{poses.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(poses))):
            raise InvalidInputError("a trajectory must be finite (timestamps and poses)")
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            raise InvalidInputError(
                "trajectory timestamps must increase strictly: sort the poses and drop duplicates"
            )
        idx = (
            np.arange(len(t), dtype=np.int64)
            if self.frame_index is None
            else np.asarray(self.frame_index, dtype=np.int64).reshape(-1)
        )
        if len(idx) != len(t):
            raise InvalidInputError(f"frame_index has {len(idx)} entries for {len(t)} poses")
        object.__setattr__(self, "timestamps_s", t)
        object.__setattr__(self, "world_from_cam", poses)
        object.__setattr__(self, "frame_index", idx)

    def __len__(self) -> int:
        return len(self.timestamps_s)

    @property
    def positions_m(self) -> np.ndarray:
        """(N, 3) float64 camera centres in the world frame, metres."""
        return self.world_from_cam[:, :3, 3].copy()

    def relative_to_first(self) -> Trajectory:
        """The same trajectory expressed in its first camera's frame (first pose = identity)."""
        if len(self) == 0:
            return self
        first_from_world = np.linalg.inv(self.world_from_cam[0])
        return Trajectory(
            self.timestamps_s, first_from_world @ self.world_from_cam, self.frame_index
        )

    def select(self, frame_index: np.ndarray) -> Trajectory:
        """The poses of the given source frame numbers (each must be present)."""
        frames = np.asarray(self.frame_index)
        lookup = {int(f): i for i, f in enumerate(frames)}
        missing = [int(f) for f in frame_index if int(f) not in lookup]
        if missing:
            raise InvalidInputError(
                f"{len(missing)} frame(s) have no pose (first: {missing[0]}): compare only "
                "frames both trajectories contain"
            )
        rows = np.array([lookup[int(f)] for f in frame_index], dtype=np.intp)
        return Trajectory(self.timestamps_s[rows], self.world_from_cam[rows], frames[rows])


def read_tum_trajectory(path: str | Path) -> Trajectory:
    """Read a TUM RGB-D trajectory file (``timestamp tx ty tz qx qy qz qw`` per line).

    Lines starting with ``#`` and blank lines are ignored. Rows are sorted by time; a duplicated
    timestamp keeps its first row.

    Raises
    ------
    ThermokitIOError
        Missing file, a line without 8 numbers, or a zero quaternion.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ThermokitIOError(f"cannot read trajectory {path}: {exc}") from exc
    rows = []
    for n, line in enumerate(lines, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.replace(",", " ").split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != 8:
            raise ThermokitIOError(
                f"{path}:{n}: expected 'timestamp tx ty tz qx qy qz qw' (8 numbers), got {text!r}"
            )
        rows.append(values)
    data = np.array(rows, dtype=np.float64).reshape(-1, 8)
    data = data[np.argsort(data[:, 0], kind="stable")]
    if len(data):
        keep = np.concatenate([[True], np.diff(data[:, 0]) > 0])
        data = data[keep]
    norms = np.linalg.norm(data[:, 4:8], axis=1)
    if np.any(norms < 1e-9):
        raise ThermokitIOError(f"{path}: a quaternion is zero; the file is corrupt")
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    if len(data):
        poses[:, :3, :3] = Rotation.from_quat(data[:, 4:8] / norms[:, None]).as_matrix()
        poses[:, :3, 3] = data[:, 1:4]
    return Trajectory(data[:, 0], poses)


def write_tum_trajectory(path: str | Path, trajectory: Trajectory) -> Path:
    """Write ``timestamp tx ty tz qx qy qz qw`` lines (world_from_cam, scalar-last quaternion)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["# timestamp tx ty tz qx qy qz qw (world_from_camera, metres)"]
    if len(trajectory):
        quats = Rotation.from_matrix(trajectory.world_from_cam[:, :3, :3]).as_quat()
        for t, pose, q in zip(
            trajectory.timestamps_s, trajectory.world_from_cam, quats, strict=True
        ):
            x, y, z = pose[:3, 3]
            lines.append(
                f"{t:.6f} {x:.6f} {y:.6f} {z:.6f} {q[0]:.8f} {q[1]:.8f} {q[2]:.8f} {q[3]:.8f}"
            )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_redwood_log(path: str | Path) -> list[np.ndarray]:
    """Read a Redwood / Open3D ``.log`` trajectory: per frame a line ``i j k`` and a 4×4 matrix.

    Returns
    -------
    list of (4, 4) float64 ``world_from_cam``, in file order.
    """
    path = Path(path)
    try:
        lines = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines()]
    except (OSError, UnicodeDecodeError) as exc:
        raise ThermokitIOError(f"cannot read trajectory {path}: {exc}") from exc
    lines = [ln for ln in lines if ln]
    if len(lines) % 5:
        raise ThermokitIOError(
            f"{path}: {len(lines)} non-empty lines, not a multiple of 5 (a header line and a "
            "4×4 matrix per frame)"
        )
    poses = []
    for k in range(0, len(lines), 5):
        try:
            mat = np.array([[float(v) for v in lines[k + r].split()] for r in range(1, 5)])
        except ValueError as exc:
            raise ThermokitIOError(f"{path}:{k + 2}: not a 4×4 matrix of numbers") from exc
        if mat.shape != (4, 4) or not np.all(np.isfinite(mat)):
            raise ThermokitIOError(f"{path}:{k + 2}: not a finite 4×4 matrix")
        poses.append(mat)
    return poses


def align_umeyama(source_m: np.ndarray, target_m: np.ndarray) -> np.ndarray:
    """The rigid ``target_from_source`` minimising the squared distances of matched points.

    Parameters
    ----------
    source_m, target_m : (N, 3) float64, metres, N ≥ 3 matched points

    Returns
    -------
    (4, 4) float64 rigid transform (no scale; Umeyama 1991 without the scale term).
    """
    src = np.asarray(source_m, dtype=np.float64)
    dst = np.asarray(target_m, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        raise InvalidInputError(
            f"need two (N, 3) arrays with N >= 3, got {src.shape} and {dst.shape}"
        )
    mu_s, mu_d = src.mean(0), dst.mean(0)
    cov = (dst - mu_d).T @ (src - mu_s)
    u, _, vt = np.linalg.svd(cov)
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt)) or 1.0
    rot = u @ d @ vt
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = mu_d - rot @ mu_s
    return out


def absolute_trajectory_error(
    estimate: Trajectory, reference: Trajectory, *, align: bool = False
) -> dict[str, float]:
    """ATE between two trajectories over the frames both contain (matched by ``frame_index``).

    Parameters
    ----------
    estimate, reference : Trajectory
    align : bool
        False (default): both trajectories are first expressed relative to the first common
        frame (no fitting — the harsher, drift-revealing number). True: the estimate is
        rigidly aligned to the reference (Umeyama), the usual TUM ``evaluate_ate`` figure.

    Returns
    -------
    dict with ``rmse_m``, ``mean_m``, ``median_m``, ``max_m`` and ``frames``.
    """
    common = np.intersect1d(np.asarray(estimate.frame_index), np.asarray(reference.frame_index))
    if len(common) < 2:
        raise InvalidInputError(
            f"the trajectories share {len(common)} frame(s); need at least 2 to compare"
        )
    est = estimate.select(common).relative_to_first()
    ref = reference.select(common).relative_to_first()
    p_est, p_ref = est.positions_m, ref.positions_m
    if align and len(common) >= 3:
        fit = align_umeyama(p_est, p_ref)
        p_est = p_est @ fit[:3, :3].T + fit[:3, 3]
    err = np.linalg.norm(p_est - p_ref, axis=1)
    return {
        "rmse_m": float(np.sqrt(np.mean(err**2))),
        "mean_m": float(np.mean(err)),
        "median_m": float(np.median(err)),
        "max_m": float(np.max(err)),
        "frames": len(common),
    }
