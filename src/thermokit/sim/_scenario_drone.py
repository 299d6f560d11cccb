"""Small fast people seen from a moving, rolling camera (a drone): images + ground truth.

An image-level scenario (no 3-D scene): a flat, textured warm ground seen straight down at
a constant ground resolution; the camera flies a curved path and turns about its optical
axis, so the ground moves by a known similarity map between frames (``warps``). People are
warm upright blobs of about 10 × 20 px that walk on the ground at their own speed. It is the
case where IoU association fails: at a low frame rate the camera moves a box by more than
its width between frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from thermokit._errors import InvalidInputError


@dataclass(eq=False)
class DroneSequence:
    """Frames and ground truth of :func:`drone_sequence`.

    Attributes
    ----------
    frames : list of (H, W) float32 °C images, frame 1 first
    gt_boxes : 1-based frame -> (n, 4) float32 ``xyxy`` of the people in view (clipped to the
        image); frames without anyone in view are absent
    gt_ids : 1-based frame -> (n,) int person ids (≥ 1) of those boxes, same order
    warps : frame (2..n) -> true (3, 3) map from the previous frame's pixels to this one's
        (ground points)
    frame_rate : frames per second
    """

    frames: list[np.ndarray]
    gt_boxes: dict[int, np.ndarray]
    gt_ids: dict[int, np.ndarray]
    warps: dict[int, np.ndarray]
    frame_rate: float


def _image_from_world(theta: float, centre: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    out = np.eye(3)
    out[:2, :2] = rot
    out[:2, 2] = np.array([size[0] / 2.0, size[1] / 2.0]) - rot @ centre
    return out


def _ground(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Warm ground (°C): smooth variations, fields, roads and roofs with sharp edges."""
    h, w = shape
    ground = np.full(shape, 15.0, np.float32)
    for sigma, amp in ((60.0, 4.0), (12.0, 2.0), (3.0, 1.0)):
        noise = rng.normal(0.0, 1.0, (h // 4 + 1, w // 4 + 1)).astype(np.float32)
        small = np.asarray(cv2.GaussianBlur(noise, (0, 0), sigma / 4), np.float32)
        small /= max(float(small.std()), 1e-6)
        ground += amp * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)[:h, :w]
    for _ in range(int(h * w / 4000)):  # roofs, cars, paths: corners for the flow
        x, y = rng.uniform(0, w), rng.uniform(0, h)
        a, b = rng.uniform(4, 40, 2)
        cv2.rectangle(
            ground,
            (int(x), int(y)),
            (int(x + a), int(y + b)),
            float(rng.uniform(5, 28)),
            thickness=-1 if rng.random() < 0.7 else 2,
        )
    return cv2.GaussianBlur(ground, (0, 0), 0.7)


def drone_sequence(
    *,
    num_frames: int = 100,
    size: tuple[int, int] = (640, 512),
    people: int = 20,
    frame_rate: float = 5.0,
    person_px: tuple[float, float] = (10.0, 20.0),
    speed_px: float = 18.0,
    turn_deg: float = 2.0,
    walk_px: float = 3.0,
    noise_c: float = 0.15,
    seed: int = 0,
) -> DroneSequence:
    """Simulate a drone's thermal view of people walking on flat ground.

    Parameters
    ----------
    num_frames : int
        Frames to render.
    size : (width, height)
        Image size in pixels.
    people : int
        People in view on average (spread over the whole flown area).
    frame_rate : float
        Frames per second (only recorded: motions below are per frame).
    person_px : (width, height)
        Mean box size of a person in pixels (each person ±15 %).
    speed_px : float
        Camera speed over the ground in pixels per frame (along a curved path).
    turn_deg : float
        Mean rotation of the camera about its optical axis per frame (it also swings).
    walk_px : float
        Walking speed of the people in pixels per frame (own motion, random turns).
    noise_c : float
        Sensor noise (°C, Gaussian).
    seed : int
        Random seed.

    Returns
    -------
    DroneSequence
    """
    w, h = (int(size[0]), int(size[1]))
    if num_frames < 2 or w < 64 or h < 64 or people < 1 or frame_rate <= 0:
        raise InvalidInputError(
            "drone_sequence needs num_frames >= 2, a size of at least 64 x 64, people >= 1 "
            f"and frame_rate > 0; got {num_frames}, {size}, {people}, {frame_rate}"
        )
    rng = np.random.default_rng(seed)
    t = np.arange(num_frames, dtype=np.float64)
    heading = 0.6 * np.sin(2 * np.pi * t / max(num_frames, 40))  # curved flight path
    step = speed_px * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    path = np.cumsum(step, axis=0)
    theta = np.deg2rad(turn_deg) * t + 0.15 * np.sin(2 * np.pi * t / 30.0)
    margin = 0.6 * np.hypot(w, h) + 40
    lo, hi = path.min(axis=0) - margin, path.max(axis=0) + margin
    world_wh = np.ceil(hi - lo).astype(int)
    path -= lo
    ground = _ground((int(world_wh[1]), int(world_wh[0])), rng)
    area = float(world_wh[0] * world_wh[1])
    n_people = max(round(people * area / (w * h)), people)
    pos = rng.uniform([0, 0], world_wh, (n_people, 2))
    walk_dir = rng.uniform(0, 2 * np.pi, n_people)
    walk_speed = walk_px * rng.uniform(0.5, 1.5, n_people)
    box_wh = np.asarray(person_px, float) * rng.uniform(0.85, 1.15, (n_people, 1))
    body_c = rng.uniform(29.0, 34.0, n_people)

    frames: list[np.ndarray] = []
    gt_boxes: dict[int, np.ndarray] = {}
    gt_ids: dict[int, np.ndarray] = {}
    warps: dict[int, np.ndarray] = {}
    prev_m = None
    for f in range(num_frames):
        m = _image_from_world(float(theta[f]), path[f], (w, h))
        if prev_m is not None:
            warps[f + 1] = m @ np.linalg.inv(prev_m)
        prev_m = m
        img = np.asarray(
            cv2.warpAffine(ground, m[:2].astype(np.float64), (w, h), flags=cv2.INTER_LINEAR),
            np.float32,
        )
        centre = pos @ m[:2, :2].T + m[:2, 2]
        half = box_wh / 2
        x1y1, x2y2 = centre - half, centre + half
        boxes = np.concatenate([np.maximum(x1y1, 0), np.minimum(x2y2, [w, h])], axis=1)
        vis_area = np.prod(np.clip(boxes[:, 2:] - boxes[:, :2], 0, None), axis=1)
        seen = vis_area >= 0.5 * np.prod(box_wh, axis=1)
        for i in np.flatnonzero(seen):  # warm upright bodies, a hotter head
            cx, cy = (float(v) for v in centre[i])
            bw, bh = (float(v) for v in box_wh[i])
            cv2.ellipse(
                img,
                (round(cx * 16), round(cy * 16)),
                (int(bw * 8), int(bh * 8)),
                0,
                0,
                360,
                float(body_c[i]),
                -1,
                cv2.LINE_AA,
                4,
            )
            cv2.circle(
                img,
                (round(cx * 16), round((cy - 0.3 * bh) * 16)),
                int(bw * 0.3 * 16),
                float(body_c[i] + 1.5),
                -1,
                cv2.LINE_AA,
                4,
            )
        img += rng.normal(0.0, noise_c, img.shape).astype(np.float32)
        frames.append(img.astype(np.float32))
        ids = np.flatnonzero(seen)
        if ids.size:
            gt_boxes[f + 1] = boxes[ids].astype(np.float32)
            gt_ids[f + 1] = (ids + 1).astype(np.int64)
        # walk: random turns, wrap around the world's edges
        walk_dir += rng.normal(0.0, 0.15, n_people)
        pos += walk_speed[:, None] * np.stack([np.cos(walk_dir), np.sin(walk_dir)], axis=1)
        pos %= world_wh
    return DroneSequence(frames, gt_boxes, gt_ids, warps, float(frame_rate))
