"""One camera's chain: frame → steps (see :mod:`thermokit.node._steps`) → :class:`Observation` s."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.fusion import Observation
from thermokit.io import ImageFrame
from thermokit.node._config import ConfigError, NodeConfig
from thermokit.node._resources import (
    camera_kind,
    camera_model,
    check_ground,
    load_ground,
    plane_mask,
    plane_polygons,
    site_anchor,
    survey_frame,
)
from thermokit.node._steps import (
    STEPS,
    ChainContext,
    Foreground,
    FrameState,
    GroundMapping,
    Stabilize,
    Step,
)

#: Why a frame was skipped (``stats["skipped_<reason>"]``).
SKIP_REASONS = ("type", "camera", "size", "dtype", "nonfinite", "error")
_KIND_LAYOUT = {"thermal": (2, "f"), "hdr": (2, "u"), "color": (3, "u")}


class CameraChain:
    """The steps of one camera in order; ``process(frame) -> list[Observation]``.

    Bad frames — not an :class:`~thermokit.io.ImageFrame`, another camera's, the wrong size or
    layout, NaN / inf in a thermal image, a step failing on garbage — are skipped: no
    observations, counted in :attr:`stats` (``skipped`` and ``skipped_<reason>``) and the
    last reason kept in :attr:`last_skip`. The chain goes on with the next frame.

    Attributes
    ----------
    camera, kind : str
    context : ChainContext
    steps : list of (name, step)
    stats : dict[str, int]
        ``frames`` (seen), ``processed``, ``skipped``, ``skipped_<reason>`` for
        :data:`SKIP_REASONS`, ``observations``, ``unlocated`` (blobs on no plane),
        ``stabilize_failed``.
    """

    def __init__(self, context: ChainContext, steps: Sequence[tuple[str, Step]]) -> None:
        self.context = context
        self.camera = context.camera
        self.kind = context.kind
        self.steps = list(steps)
        self.stats: dict[str, int] = {"frames": 0, "processed": 0, "skipped": 0}
        self.stats.update({f"skipped_{r}": 0 for r in SKIP_REASONS})
        self.stats.update({"observations": 0, "unlocated": 0, "stabilize_failed": 0, "ghosts": 0})
        self.last_skip = ""

    def _skip(self, reason: str, message: str) -> list[Observation]:
        self.stats["skipped"] += 1
        self.stats[f"skipped_{reason}"] += 1
        self.last_skip = message
        return []

    def _check(self, frame: object) -> str | None:
        if not isinstance(frame, ImageFrame):
            return "type"
        if frame.camera_id != self.camera:
            return "camera"
        img = frame.image
        if not isinstance(img, np.ndarray):
            return "type"
        ndim, dkind = _KIND_LAYOUT.get(self.kind, (img.ndim, img.dtype.kind))
        w, h = self.context.model.resolution_wh
        if img.shape[:2] != (h, w) or img.ndim != ndim or (ndim == 3 and img.shape[2] != 3):
            return "size"
        if img.dtype.kind != dkind and not (dkind == "f" and img.dtype.kind in "ui"):
            return "dtype"
        if img.dtype.kind == "f" and not np.isfinite(img).all():
            return "nonfinite"
        if not math.isfinite(float(frame.timestamp_s)):
            return "nonfinite"
        return None

    def prime(self, frame: ImageFrame) -> bool:
        """Make ``frame`` (the survey's) the stabiliser's reference and the initial background.

        The survey shows the empty site: objects present when the node starts (parked cars)
        are foreground from the first frame, and nothing they reveal when they leave is.
        Returns False (and changes nothing) when the frame does not fit the chain.
        """
        if self._check(frame) is not None:
            return False
        img = np.asarray(frame.image)
        state = FrameState(img.astype(np.float32) if self.kind == "thermal" else img, self.kind,
                           priming=True)  # fmt: skip
        for _, step in self.steps:
            state = step(state)
            if isinstance(step, Foreground):
                break
        return True

    def process(self, frame: ImageFrame) -> list[Observation]:
        """One frame → its observations (empty for a skipped frame; see the class docstring)."""
        self.stats["frames"] += 1
        reason = self._check(frame)
        if reason is not None:
            what = type(frame).__name__
            if isinstance(frame, ImageFrame):
                img = frame.image
                what = f"{frame.camera_id} #{frame.frame_index} {img.dtype} {img.shape}"
            return self._skip(reason, f"{reason}: {what}")
        img = frame.image
        if self.kind == "thermal" and img.dtype != np.float32:
            img = img.astype(np.float32)
        state = FrameState(img, self.kind)
        try:
            for _, step in self.steps:
                state = step(state)
        except (cv2.error, ValueError, FloatingPointError, ThermokitError) as exc:
            return self._skip("error", f"error in frame {frame.frame_index}: {exc}")
        self.stats["ghosts"] += state.ghosts
        if not state.stabilized_ok:
            self.stats["stabilize_failed"] += 1
        self.stats["processed"] += 1
        out = []
        for b in state.blobs:
            if not np.all(np.isfinite(b.xyz_m)):
                self.stats["unlocated"] += 1
            s = 1.0 / self.context.scale
            x0, y0, x1, y1 = b.box
            out.append(
                Observation(
                    camera=self.camera,
                    frame_index=int(frame.frame_index),
                    t=float(frame.timestamp_s),
                    box_px=(x0 * s - 0.5, y0 * s - 0.5, x1 * s - 0.5, y1 * s - 0.5),
                    ref_px=b.ref_px,
                    xyz_m=b.xyz_m,
                    plane=b.plane,
                    sigma_m=b.sigma_m,
                    area_m2=b.area_m2,
                    temp_mean_c=b.temps_c[0],
                    temp_min_c=b.temps_c[1],
                    temp_max_c=b.temps_c[2],
                    lat_deg=b.lla[0],
                    lon_deg=b.lla[1],
                    alt_m=b.lla[2],
                    view_xy=b.view_xy,
                    thumbnail=b.thumbnail,
                )
            )
        self.stats["observations"] += len(out)
        return out

    def __repr__(self) -> str:
        names = " → ".join(n for n, _ in self.steps)
        return f"CameraChain({self.camera!r}, {self.kind}, {names})"


def build_chain(
    cfg: NodeConfig,
    camera_id: str,
    recording_folder: str | Path | None,
    *,
    ground: Mapping[str, GroundMapping] | GroundMapping | None = None,
    prime: bool = True,
) -> CameraChain:
    """Build one camera's chain from the node config.

    Parameters
    ----------
    cfg : NodeConfig
    camera_id : a camera of ``cfg.cameras``
    recording_folder : the recording (calibration/, survey/, the anchor); None for a live
        node (paths in the config are then relative to the config file)
    ground : the ground calibration (camera id → mapping, or one mapping for all cameras);
        default: loaded as the config says (``ground.survey`` / ``ground.file``)
    prime : make the survey frame the stabiliser's reference when there is one (default)

    Raises
    ------
    ConfigError
        Camera not configured, bad step options.
    ThermokitIOError
        Missing calibration, survey or ground file.
    """
    folder = None if recording_folder is None else Path(recording_folder)
    if folder is not None and not folder.is_dir():
        raise InvalidInputError(f"recording folder {folder} does not exist")
    kind = camera_kind(cfg, camera_id, folder)
    if kind not in _KIND_LAYOUT:
        raise ConfigError(
            f"camera {camera_id!r} is a {kind} camera; a node chain takes thermal, hdr or color"
        )
    entry = cfg.cameras[camera_id]
    model, tca, _ = camera_model(cfg, camera_id, folder)
    needs_ground = any(name == "ground" for name, _ in entry["chain"])
    mapping: GroundMapping | None = None
    if needs_ground:
        if ground is None:
            ground = load_ground(cfg, folder, [camera_id])
        if isinstance(ground, Mapping):
            check_ground(ground, [camera_id])
            mapping = ground[camera_id]
        else:
            mapping = ground
    polygons = plane_polygons(cfg, camera_id, folder)
    ctx = ChainContext(
        camera=camera_id,
        kind=kind,
        model=model,
        scale=min(float(entry["scale"]), (entry.get("max_width_px") or 1e9) / model.width),
        tca_scale=tca,
        ground=mapping,
        anchor=site_anchor(cfg, folder),
        thumbnail_px=int(cfg.output.get("thumbnail_px", 32)),
    )
    ctx.plane_mask = plane_mask(polygons, ctx.work_wh, ctx.scale)
    steps: list[tuple[str, Step]] = []
    names = [n for n, _ in entry["chain"]]
    for name, opts in entry["chain"]:
        if name == "thumbnail" and not cfg.output.get("thumbnails", False):
            continue  # anonymised by design: no pixels unless output.thumbnails is true
        try:
            steps.append((name, STEPS[name](ctx, **dict(opts))))
        except TypeError as exc:
            raise ConfigError(f"cameras.{camera_id}.chain step {name}: {exc}") from exc
    if cfg.output.get("thumbnails", False) and "thumbnail" not in names:
        steps.append(("thumbnail", STEPS["thumbnail"](ctx)))
    chain = CameraChain(ctx, steps)
    if prime and any(isinstance(s, Stabilize | Foreground) for _, s in steps):
        ref = survey_frame(cfg, camera_id, folder)
        if ref is not None:
            chain.prime(ref)
    return chain


def chain_summary(chain: CameraChain) -> dict[str, Any]:
    """Stats of a chain for ``summary.json``."""
    return {"kind": chain.kind, **chain.stats, "last_skip": chain.last_skip}
