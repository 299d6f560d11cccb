"""A projector-calibration session on disk: board poses, each under the full Gray-code sequence.

A session is a recording (``docs/recording-format.md``) with a colour camera (default id
``rgb``) whose frame ``pose · P + j`` is the capture of pattern ``j`` (of ``P``) at board pose
``pose``, optionally a depth camera (``depth``, frame index = pose), and metadata
``patterns`` (the pattern names: OpenCV's Gray-code sequence ``gray00`` … then ``white``,
``black``), ``board`` (``chess:COLSxROWS:PITCH``) and ``projector_resolution_wh``. The
recording's ``calibration`` map may name ``rgb_from_depth`` (the RGB-D camera's factory
extrinsics), relative to the session folder. ``thermokit sim workcell`` writes one to
``R/projector_calibration``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from thermokit._errors import CalibrationError, InvalidInputError, ThermokitIOError
from thermokit.boards import BoardSpec
from thermokit.camera import load_transform
from thermokit.io import Recording

SESSION_FOLDER = "projector_calibration"
#: A white capture whose pixels are this bright or brighter is saturated there.
SATURATED_DN = 250
#: Share of saturated pixels on the lit area above which a pose is refused.
MAX_SATURATED = 0.5
#: white − black needed on at least MIN_LIT of the image for a pose to count as lit.
MIN_CONTRAST_DN = 20
MIN_LIT = 0.01


def gray_code_names(resolution_wh: tuple[int, int]) -> list[str]:
    """The capture names of OpenCV's Gray-code sequence for a projector, then white, black."""
    w, h = resolution_wh
    n = cv2.structured_light.GrayCodePattern.create(int(w), int(h)).getNumberOfPatternImages()
    return [f"gray{k:02d}" for k in range(n)] + ["white", "black"]


@dataclass
class SessionPose:
    """One board pose: its captures as grey images and (optionally) its depth frame.

    Attributes
    ----------
    index : the pose number in the session
    patterns : (P − 2) (H, W) uint8 grey Gray-code captures, OpenCV's order
    white, black : (H, W) uint8 grey captures under full and no projector light
    depth_m : (h, w) float32 metres (NaN = no data) or None
    """

    index: int
    patterns: list[np.ndarray]
    white: np.ndarray
    black: np.ndarray
    depth_m: np.ndarray | None = None


@dataclass
class ProjectorSession:
    """A session read by :func:`open_session` (poses are loaded one at a time)."""

    folder: Path
    recording: Recording
    board: BoardSpec
    projector_wh: tuple[int, int]
    camera_id: str
    depth_id: str | None
    patterns: list[str]
    poses: list[int]
    rgb_from_depth: np.ndarray | None
    skipped: list[tuple[int, str]] = field(default_factory=list)

    def iter_poses(self) -> Iterator[SessionPose]:
        """Each pose with a complete, well-exposed capture set; others go to :attr:`skipped`."""
        n = len(self.patterns)
        rec = self.recording
        frames: dict[int, dict[int, np.ndarray]] = {}
        for f in rec.images(self.camera_id):
            frames.setdefault(f.frame_index // n, {})[f.frame_index % n] = f.image
        depth: dict[int, np.ndarray] = {}
        if self.depth_id is not None:
            depth = {f.frame_index: f.image for f in rec.images(self.depth_id)}
        for k in self.poses:
            got = frames.pop(k, {})
            if len(got) != n:
                self.skipped.append((k, f"{len(got)} captures, the sequence has {n}"))
                continue
            grey = [_grey(got[j]) for j in range(n)]
            white, black = grey[self.patterns.index("white")], grey[self.patterns.index("black")]
            problem = exposure_problem(white, black)
            if problem is not None:
                self.skipped.append((k, problem))
                continue
            pats = [g for j, g in enumerate(grey) if self.patterns[j] not in ("white", "black")]
            yield SessionPose(k, pats, white, black, depth.get(k))


def _grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else np.asarray(image)


def exposure_problem(white: np.ndarray, black: np.ndarray) -> str | None:
    """Why a pose's white / black captures are unusable (None = fine)."""
    diff = white.astype(np.int16) - black.astype(np.int16)
    lit = diff > MIN_CONTRAST_DN
    if lit.mean() < MIN_LIT:
        return (
            f"white and black captures differ by more than {MIN_CONTRAST_DN} grey levels on "
            f"{100 * lit.mean():.2f} % of the image (all dark: is the projector on, the "
            "exposure long enough?)"
        )
    sat = white >= SATURATED_DN
    if sat[lit].mean() > MAX_SATURATED or sat.mean() > MAX_SATURATED:
        return (
            f"the white capture is saturated on {100 * max(sat[lit].mean(), sat.mean()):.0f} % "
            "of the lit area (shorten the exposure or dim the projector)"
        )
    return None


def open_session(
    path: str | Path,
    *,
    camera_id: str = "rgb",
    depth_id: str | None = "depth",
    projector_wh: tuple[int, int] | None = None,
    board: BoardSpec | None = None,
) -> ProjectorSession:
    """Open a projector-calibration session (the folder, or ``R/projector_calibration``).

    Parameters
    ----------
    path : the session recording, or a recording holding one in ``projector_calibration/``
    camera_id, depth_id : the colour and depth cameras (``depth_id`` None or absent: no depth)
    projector_wh : the projector's resolution (default: the metadata's
        ``projector_resolution_wh``); must match the number of patterns
    board : the chessboard (default: the metadata's ``board``)

    Raises
    ------
    ThermokitIOError
        No session at ``path``.
    InvalidInputError
        The metadata lack the patterns, board or resolution; the pattern list does not match
        the projector's resolution; the colour camera is missing.
    """
    folder = Path(path)
    inner = folder / SESSION_FOLDER
    if not (folder / "recording.yaml").is_file() and not (inner / "recording.yaml").is_file():
        raise ThermokitIOError(
            f"{folder} is not a recording (no recording.yaml, nor {SESSION_FOLDER}/recording.yaml)"
        )
    if (inner / "recording.yaml").is_file() and (
        not (folder / "recording.yaml").is_file()
        or "patterns" not in Recording.open(folder).metadata
    ):
        folder = inner
    rec = Recording.open(folder)
    md = rec.metadata
    if "patterns" not in md:
        raise InvalidInputError(
            f"{folder} holds no projector-calibration session (metadata 'patterns' missing): "
            f"give the session folder, or a recording with one in {SESSION_FOLDER}/ "
            "(thermokit sim workcell writes one)"
        )
    patterns = [str(p) for p in md["patterns"]]
    if projector_wh is None:
        if "projector_resolution_wh" not in md:
            raise InvalidInputError(
                f"{folder}: the metadata do not give projector_resolution_wh: pass "
                "--projector-size WxH"
            )
        res = md["projector_resolution_wh"]
        projector_wh = (int(res[0]), int(res[1]))
    want = gray_code_names(projector_wh)
    if patterns != want:
        raise InvalidInputError(
            f"a {projector_wh[0]}x{projector_wh[1]} projector's Gray code has {len(want)} "
            f"captures per pose ({len(want) - 2} patterns + white + black), the session lists "
            f"{len(patterns)} ({', '.join(patterns[:3])}, …): the projector resolution does not "
            "match the patterns — pass the resolution the patterns were made for "
            "(--projector-size WxH)"
        )
    if board is None:
        if "board" not in md:
            raise InvalidInputError(f"{folder}: the metadata do not name the board: pass --board")
        board = BoardSpec.parse(str(md["board"]))
    if board.kind != "chess":
        raise InvalidInputError(f"projector calibration needs a chessboard, got {board}")
    if camera_id not in rec.camera_ids or rec.kind(camera_id) != "color":
        raise InvalidInputError(
            f"{folder}: no colour camera {camera_id!r} (cameras: {', '.join(rec.camera_ids)}): "
            "pass --camera-id"
        )
    if depth_id is not None and depth_id not in rec.camera_ids:
        depth_id = None
    frames, _, _ = rec.index(camera_id)
    n_poses = int(md.get("poses", (int(frames.max()) // len(patterns) + 1) if len(frames) else 0))
    rgb_from_depth = None
    ref = rec.config.get("calibration", {}).get("rgb_from_depth")
    if ref is not None:
        rgb_from_depth = load_transform(folder / ref, "rgb_from_depth")
    return ProjectorSession(folder, rec, board, projector_wh, camera_id, depth_id, patterns,
                            list(range(n_poses)), rgb_from_depth)  # fmt: skip


def too_few_poses(n_used: int, minimum: int, skipped: list[tuple[int, str]]) -> CalibrationError:
    """The error for a session with fewer usable poses than ``minimum``."""
    why = "; ".join(f"pose {k}: {r}" for k, r in skipped[:6])
    return CalibrationError(
        f"{n_used} usable board poses, at least {minimum} needed ({len(skipped)} skipped"
        f"{': ' + why if why else ''}): capture more poses (>= 6, tilted 30–40°, across the "
        "projector's image)"
    )
