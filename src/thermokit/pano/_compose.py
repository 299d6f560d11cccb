"""Composition: one frame set → the panorama image, through the :mod:`._tables`.

With every camera present (uint8 or float32 frames of one size) the frames are copied into a
preallocated stack (plus two zero rows that unseen pixels read, so ``cv2.remap`` never takes
its slow border path) and the panorama is two remaps — the whole image (cores, and each
strip's left camera) straight into the output, and the strips' right cameras in one wide
table — and an in-place ``cv2.blendLinear`` of the overlap strips only
(:func:`compose_stacked`). Otherwise
(a camera missing, uint16 counts) each core run is remapped straight into its columns and
each strip per camera into a small buffer before blending, renormalised over the cameras
present: a missing camera leaves its sector zero and never raises (:func:`compose_runs`).
Profile-dependent columns (a projection radius per column) are in :mod:`._radii`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import cv2
import numpy as np

from thermokit._check import check_rig_cameras
from thermokit._errors import InvalidInputError
from thermokit.camera import Rig
from thermokit.pano._tables import StitchTables, _StackedTables, _StripRun
from thermokit.thermal import FrameSet, ThermalFrame

FrameInput = FrameSet | Mapping[str, ThermalFrame | np.ndarray | None]


def images_from_frames(
    rig: Rig, names: tuple[str, ...], frames: FrameInput
) -> tuple[list[np.ndarray | None], int, float]:
    """Validated per-camera images in rig order (None = missing), frame-set index and time.

    Raises
    ------
    InvalidInputError
        Not a frame set / mapping, a camera not in the rig, a frame of the wrong size or
        dtype, or mixed dtypes.
    """
    index, timestamp_s = 0, 0.0
    if isinstance(frames, FrameSet):
        index, timestamp_s = frames.index, frames.timestamp_s
        frames = frames.frames
    if not isinstance(frames, Mapping):
        raise InvalidInputError(
            "frames must be a FrameSet or a dict {camera_id: ThermalFrame | array | None}, "
            f"got {type(frames).__name__}"
        )
    check_rig_cameras(frames, names, "frame set")
    images: list[np.ndarray | None] = []
    dtype = None
    for name in names:
        item = frames.get(name)
        if item is None:
            images.append(None)
            continue
        if isinstance(item, ThermalFrame):
            img = item.celsius() if item.is_celsius or item.radiometry is not None else item.image
        elif isinstance(item, np.ndarray):
            img = item
        else:
            raise InvalidInputError(
                f"frame of camera {name!r} must be a ThermalFrame, an array or None, "
                f"got {type(item).__name__}"
            )
        cam = rig[name]
        if img.shape != (cam.height, cam.width):
            raise InvalidInputError(
                f"frame of camera {name!r} has shape {img.shape}, the rig camera is "
                f"(H, W) = ({cam.height}, {cam.width}): check the rig file matches the "
                "recording (resolution / camera order)"
            )
        if img.dtype == np.float64:
            img = img.astype(np.float32)
        if img.dtype not in (np.uint8, np.uint16, np.float32):
            raise InvalidInputError(
                f"frame of camera {name!r} is {img.dtype}: use uint8 (AGC), uint16 "
                "(counts) or float32 (°C)"
            )
        if dtype is not None and img.dtype != dtype:
            raise InvalidInputError(
                f"frames mix dtypes ({dtype} and {img.dtype} for {name!r}): convert all "
                "cameras to the same representation (°C or the same AGC) first"
            )
        dtype = img.dtype
        images.append(img)
    return images, index, timestamp_s


def compose_runs(
    tables: StitchTables,
    images: list[np.ndarray | None],
    dtype: np.dtype,
    out: np.ndarray,
    interp: int,
    strip_buffers: Callable[[int, np.dtype], list[np.ndarray]],
) -> np.ndarray:
    """Any cameras present, any dtype: core runs remapped in place, strips blended.

    Writes into ``out`` ((H, W) of ``dtype``) and returns it. ``strip_buffers(s, dtype)``
    gives scratch images (H, strip width) for strip ``s``, one per strip camera. This is also
    the reference the stacked path is tested against.
    """
    border = cv2.BORDER_CONSTANT
    blendable = dtype in (np.uint8, np.float32)
    for run in tables.cores:
        img = images[run.cam]
        view = out[:, run.c0 : run.c1]
        if img is None:
            view.fill(0)
        else:
            cv2.remap(img, run.map1, run.map2, interp, dst=view, borderMode=border)
    for c0, c1 in tables.gaps:
        out[:, c0:c1] = 0
    for s, strip in enumerate(tables.strips):
        view = out[:, strip.c0 : strip.c1]
        # strip slot j -> frame of its camera, for the cameras present
        frame_of = {j: frame for j, k in enumerate(strip.cams) if (frame := images[k]) is not None}
        here = list(frame_of)
        if not here:
            view.fill(0)
        elif len(here) == 1:
            j = here[0]
            cv2.remap(
                frame_of[j], strip.far1[j], strip.far2[j], interp, dst=view, borderMode=border
            )
        else:
            bufs = strip_buffers(s, dtype)
            for j in here:
                cv2.remap(
                    frame_of[j],
                    strip.map1[j],
                    strip.map2[j],
                    interp,
                    dst=bufs[j],
                    borderMode=border,
                )
            if len(here) == 2 and blendable:
                a, b = here
                cv2.blendLinear(bufs[a], bufs[b], strip.weight[a], strip.weight[b], dst=view)
            else:
                _blend_renormalised(view, bufs, strip, here, dtype)
    return out


def _blend_renormalised(
    view: np.ndarray, bufs: list[np.ndarray], strip: _StripRun, here: list[int], dtype: np.dtype
) -> None:
    """Weighted mean over the strip cameras present (float64), rounded for integer dtypes."""
    acc = np.zeros(view.shape, np.float64)
    total = np.zeros(view.shape, np.float64)
    for j in here:
        acc += bufs[j] * strip.weight[j].astype(np.float64)
        total += strip.weight[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        val = np.where(total > 0, acc / total, 0.0)
    if dtype.kind in "ui":
        val = np.clip(np.rint(val), 0, np.iinfo(dtype).max)
    view[...] = val.astype(dtype)


def compose_stacked(
    stacked: _StackedTables,
    strips: list[_StripRun],
    images: list[np.ndarray],
    dtype: np.dtype,
    interp: int,
    out: np.ndarray,
) -> np.ndarray:
    """All cameras present (uint8 or float32): 2 remaps of the stacked frames, strips blended.

    Writes the panorama into ``out`` ((H, W) of ``dtype``) and returns it. No allocation per
    call: the stack and the right-side scratch are preallocated once per dtype; core
    columns are remapped straight from their camera into ``out``, and only the overlap
    strips are blended (in place, ``cv2.blendLinear``); float tables (see
    :class:`~._tables._StackedTables`).
    """
    bufs = stacked.buffers.get(dtype)
    if bufs is None:
        cam_h, cam_w = images[0].shape
        stack = np.zeros((stacked.stack_rows, cam_w), dtype)
        right = np.empty(stacked.right[0].shape, dtype)
        bufs = stacked.buffers[dtype] = (stack, right)
    stack, right = bufs
    cam_h = images[0].shape[0]
    for k, img in enumerate(images):
        stack[k * cam_h : (k + 1) * cam_h] = img
    (m1, m2), (r1, r2) = stacked.main, stacked.right
    cv2.remap(stack, m1, m2, interp, dst=out, borderMode=cv2.BORDER_CONSTANT)
    cv2.remap(stack, r1, r2, interp, dst=right, borderMode=cv2.BORDER_REPLICATE)
    offsets = stacked.offsets
    for i, strip in enumerate(strips):
        view = out[:, strip.c0 : strip.c1]
        lw, rw = stacked.weights[i]
        cv2.blendLinear(view, right[:, offsets[i] : offsets[i + 1]], lw, rw, dst=view)
    return out
