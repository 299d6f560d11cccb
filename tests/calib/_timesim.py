"""Synthetic data for temporal calibration.

A hot bright blob in random cyclic motion seen by two cameras with their own
clocks (capture instants, latency, positive delivery jitter).

Used by tests/calib/test_temporal*.py, tests/cli/test_calibrate_time*.py and
benchmarks/bench_time_offset.py until ``thermokit sim room`` provides the same truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BASELINE = 0.05


@dataclass
class Stream:
    """One camera's frames: images, the true capture times and the reported timestamps."""

    capture_s: np.ndarray
    reported_s: np.ndarray
    images: list[np.ndarray]
    frame_indices: np.ndarray


def target_path(rng: np.random.Generator, duration_s: float, periodic: bool = False):
    """A function t → (N, 3) target position in the rig frame (camera axes, metres).

    Random cyclic motion: a sum of a few sinusoids per axis with random frequencies
    (0.25–1.2 Hz) and phases; ``periodic`` uses one exact frequency on both axes (the
    ambiguous case).
    """
    if periodic:
        freqs = np.full((3, 1), 1.0)
        amps = np.array([[0.25], [0.18], [0.0]])
        phases = np.array([[0.0], [np.pi / 2], [0.0]])
    else:
        freqs = rng.uniform(0.25, 1.2, size=(3, 4))
        amps = rng.uniform(0.04, 0.12, size=(3, 4)) * np.array([[1.0], [0.8], [0.5]])
        phases = rng.uniform(0, 2 * np.pi, size=(3, 4))

    def pos(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)[:, None, None]
        s = np.sum(amps * np.sin(2 * np.pi * freqs * t + phases), axis=2)
        return s + np.array([0.0, 0.0, 1.5])

    return pos


def render_stream(
    pos,
    *,
    rng: np.random.Generator,
    rate_hz: float,
    duration_s: float,
    latency_s: float,
    jitter_s: float,
    size_wh: tuple[int, int],
    focal_px: float,
    baseline_m: float = 0.0,
    sigma_m: float = 0.02,
    rgb: bool = False,
    noise: float = 0.01,
    drop_fraction: float = 0.0,
    missing_fraction: float = 0.0,
    hot_static: bool = True,
) -> Stream:
    """Render a Gaussian blob (σ ``sigma_m`` at the target) at each capture instant.

    Reported timestamp = capture + ``latency_s`` + exponential jitter of mean ``jitter_s``;
    ``drop_fraction`` of the frames are lost (gaps in frame index); ``missing_fraction`` are
    rendered without the blob (target occluded).
    """
    w, h = size_wh
    cx, cy = (w - 1) / 2, (h - 1) / 2
    t0 = rng.uniform(0, 1.0 / rate_hz)
    capture = t0 + np.arange(int(duration_s * rate_hz)) / rate_hz
    idx = np.arange(len(capture))
    keep = rng.random(len(capture)) >= drop_fraction
    capture, idx = capture[keep], idx[keep]
    reported = (
        capture + latency_s + rng.exponential(jitter_s, len(capture))
        if jitter_s > 0
        else (capture + latency_s)
    )
    p = pos(capture)
    p[:, 0] -= baseline_m
    u = focal_px * p[:, 0] / p[:, 2] + cx
    v = focal_px * p[:, 1] / p[:, 2] + cy
    s_px = focal_px * sigma_m / p[:, 2]
    cols = np.arange(w)[None, :]
    rows = np.arange(h)[:, None]
    static = np.zeros((h, w))
    if hot_static:  # a radiator: a hot static rectangle the blob detector must ignore
        static[int(0.7 * h) : int(0.85 * h), int(0.05 * w) : int(0.3 * w)] = 1.4
    images = []
    missing = rng.random(len(capture)) < missing_fraction
    for k in range(len(capture)):
        img = 0.2 + 0.1 * rows / h + static + rng.normal(0, noise, (h, w))
        if not missing[k]:  # the blob, evaluated in a ±6σ window only
            r = int(6 * s_px[k]) + 2
            c0, c1 = max(int(u[k]) - r, 0), min(int(u[k]) + r, w)
            r0, r1 = max(int(v[k]) - r, 0), min(int(v[k]) + r, h)
            img[r0:r1, c0:c1] += np.exp(
                -((cols[:, c0:c1] - u[k]) ** 2 + (rows[r0:r1] - v[k]) ** 2) / (2 * s_px[k] ** 2)
            )
        if rgb:
            grey = np.clip(img * 160.0, 0, 255)
            images.append(np.repeat(grey[:, :, None], 3, axis=2).astype(np.uint8))
        else:
            images.append((20.0 + 15.0 * img).astype(np.float32))  # °C
    return Stream(capture, reported, images, idx)


@dataclass
class Pair:
    thermal: Stream
    rgb: Stream
    true_offset_s: float  # t_rgb_reported - t_thermal_reported for the same instant (latency only)


def make_pair(
    seed: int,
    *,
    duration_s: float = 20.0,
    thermal_latency_s: float = 0.0,
    rgb_latency_s: float = 0.0,
    jitter_s: float = 0.0,
    periodic: bool = False,
    drop_fraction: float = 0.0,
    missing_fraction: float = 0.0,
) -> Pair:
    """Thermal (25 Hz, 160×120 °C) and RGB (30 Hz, 320×240 uint8) streams of one target."""
    rng = np.random.default_rng(seed)
    pos = target_path(rng, duration_s, periodic)
    th = render_stream(
        pos, rng=rng, rate_hz=25.0, duration_s=duration_s, latency_s=thermal_latency_s,
        jitter_s=jitter_s, size_wh=(160, 120), focal_px=140.0, baseline_m=BASELINE,
        drop_fraction=drop_fraction, missing_fraction=missing_fraction,
    )  # fmt: skip
    rgb = render_stream(
        pos, rng=rng, rate_hz=30.0, duration_s=duration_s, latency_s=rgb_latency_s,
        jitter_s=jitter_s, size_wh=(320, 240), focal_px=280.0, rgb=True,
        drop_fraction=drop_fraction, missing_fraction=missing_fraction,
    )  # fmt: skip
    return Pair(th, rgb, rgb_latency_s - thermal_latency_s)
