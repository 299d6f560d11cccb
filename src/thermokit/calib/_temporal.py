"""Temporal calibration: the time offset between two cameras from a moving target's motion.

Both cameras watch one hot, bright target moved by hand in a random, cyclic way. Each
stream's blob centroid track (:func:`track_blob`) becomes three motion signals — x, y and
speed — each a smoothing spline over the stream's own timestamps, resampled on one fine time
grid. The normalised cross-correlation of the two streams' signals (masked where a stream has
a gap) peaks at the offset; a parabola through the three grid samples around the peak gives
it below the grid step. The uncertainty is the spread of the same estimate over independent
time segments; a second correlation peak almost as high as the first (regular, periodic
motion) is reported as an ambiguity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar

from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.calib._temporal_blob import BlobTrack

MIN_TRACK_FRAMES = 20
CHANNELS = ("x", "y", "speed")


@dataclass(frozen=True)
class TimeOffset:
    """Result of :func:`estimate_time_offset`.

    ``offset_s`` maps the first stream's clock onto the reference's:
    ``t_reference = t_stream + offset_s`` for the same instant.

    Attributes
    ----------
    offset_s, sigma_s : float, seconds — the offset and its 1-σ uncertainty (segment spread).
    peak_correlation : float — combined normalised cross-correlation at the peak (1 = identical).
    second_peak_ratio : float — highest other local maximum / the peak (0 when none).
    lags_s, correlation : (L,) float64 — the combined correlation curve searched.
    segment_offsets_s : (K,) float64 — the offset measured in each time segment.
    coarse_offset_s : float — the correlation peak before the fine fit.
    misfit : float — 1 − R² of the fine fit (the part of the reference's motion the aligned
        track does not explain; ~0 for a clean recording).
    outliers : int — reference frames left out of the fine fit (blob mistaken or clipped).
    overlap_s : float — time both streams cover once aligned.
    grid_step_s : float — resampling step.
    warnings : list of str — ambiguity, weak motion, few segments.
    """

    offset_s: float
    sigma_s: float
    peak_correlation: float
    second_peak_ratio: float
    lags_s: np.ndarray
    correlation: np.ndarray
    segment_offsets_s: np.ndarray
    coarse_offset_s: float
    misfit: float
    outliers: int
    overlap_s: float
    grid_step_s: float
    warnings: list[str] = field(default_factory=list)


class MotionSignals:
    """x, y and speed of a blob track as smoothing splines of time (one stream)."""

    def __init__(self, track: BlobTrack, *, max_gap_factor: float = 2.5) -> None:
        t = track.timestamps_s
        keep = np.concatenate([[True], np.diff(t) > 0])  # splines need strictly increasing t
        t = t[keep]
        uv = track.uv[keep]
        self.t = t
        dt = np.diff(t)
        self.period_s = float(np.median(dt))
        self.max_gap_s = max_gap_factor * self.period_s
        self._sx = CubicSpline(t, uv[:, 0])
        self._sy = CubicSpline(t, uv[:, 1])
        self._ss = CubicSpline(t, track.size_px[keep])
        self.uv = uv

    def valid(self, times: np.ndarray) -> np.ndarray:
        """True where ``times`` lie inside the track and not inside a gap of missing frames."""
        t = self.t
        j = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
        inside = (times >= t[0]) & (times <= t[-1])
        return inside & ((t[j] - t[j - 1]) <= self.max_gap_s)

    def __call__(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 3) float64: x px, y px, speed px/s."""
        x = self._sx(times)
        y = self._sy(times)
        speed = np.hypot(self._sx.derivative()(times), self._sy.derivative()(times))
        return np.column_stack([x, y, speed])

    def regressors(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 4): x, y, blob size (∝ 1 / distance, for parallax) and 1."""
        return np.column_stack(
            [self._sx(times), self._sy(times), self._ss(times), np.ones(len(times))]
        )


def _misfit(tau: float, t_b: np.ndarray, uv_b: np.ndarray, sig_a: MotionSignals) -> float:
    """1 − R² of the reference's raw centroids explained linearly by the track at t − τ."""
    times = t_b - tau
    ok = sig_a.valid(times)
    if ok.sum() < 8:
        return 1.0
    x = sig_a.regressors(times[ok])
    y = uv_b[ok]
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    resid = y - x @ coef
    return float(np.sum(resid**2) / np.sum((y - y.mean(axis=0)) ** 2))


def _inliers(tau: float, t_b: np.ndarray, uv_b: np.ndarray, sig_a: MotionSignals) -> np.ndarray:
    """Reference samples whose fit residual at τ is below 4 robust σ (mistaken blobs out)."""
    times = t_b - tau
    ok = sig_a.valid(times)
    keep = ok.copy()
    for _ in range(3):
        x = sig_a.regressors(times[keep])
        coef, *_ = np.linalg.lstsq(x, uv_b[keep], rcond=None)
        r = np.linalg.norm(uv_b[ok] - sig_a.regressors(times[ok]) @ coef, axis=1)
        scale = 1.4826 * float(np.median(r)) + 1e-9
        new = ok.copy()
        new[ok] = r < 4.0 * scale
        if np.array_equal(new, keep) or new.sum() < 8:
            break
        keep = new
    return keep


def _refine(
    tau0: float, half_width_s: float, t_b: np.ndarray, uv_b: np.ndarray, sig_a: MotionSignals
) -> float:
    res = minimize_scalar(
        _misfit, bounds=(tau0 - half_width_s, tau0 + half_width_s), method="bounded",
        args=(t_b, uv_b, sig_a), options={"xatol": 1e-7},
    )  # fmt: skip
    return float(res.x)


def _masked_ncc(b: np.ndarray, mb: np.ndarray, a: np.ndarray, ma: np.ndarray) -> np.ndarray:
    """NCC of b[n + k] with a[n] over the samples valid in both, for every lag k ('full')."""
    from scipy.signal import correlate  # scipy.signal is slow to import: only when used

    a0 = a * ma
    b0 = b * mb

    def c(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return correlate(p, q, mode="full", method="fft")

    n = c(mb, ma)
    s_ab = c(b0, a0)
    s_a = c(mb, a0)
    s_b = c(b0, ma)
    s_aa = c(mb, a0 * a)
    s_bb = c(b0 * b, ma)
    with np.errstate(divide="ignore", invalid="ignore"):
        nn = np.maximum(n, 1e-9)
        cov = s_ab - s_a * s_b / nn
        var = (s_aa - s_a**2 / nn) * (s_bb - s_b**2 / nn)
        out = cov / np.sqrt(np.maximum(var, 1e-300))
    out[n < 0.5] = np.nan
    return out, n  # type: ignore[return-value]


def _parabolic(c_m: float, c_0: float, c_p: float) -> float:
    """Sub-sample position (−0.5 … 0.5) of the vertex of the parabola through 3 samples."""
    den = c_m - 2.0 * c_0 + c_p
    if not den < 0:
        return 0.0
    return float(np.clip(0.5 * (c_m - c_p) / den, -0.5, 0.5))


def _standardise(sig: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.zeros_like(sig)
    for j in range(sig.shape[1]):
        v = sig[mask, j]
        s = float(v.std()) if len(v) else 0.0
        out[:, j] = (sig[:, j] - (float(v.mean()) if len(v) else 0.0)) / (s if s > 0 else 1.0)
    return out * mask[:, None]


def _combined_ncc(
    sb: np.ndarray, mb: np.ndarray, sa: np.ndarray, ma: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    curves = []
    n = np.zeros(0)
    for j in range(sb.shape[1]):
        cj, n = _masked_ncc(sb[:, j], mb.astype(np.float64), sa[:, j], ma.astype(np.float64))
        curves.append(cj)
    return np.mean(curves, axis=0), n


def estimate_time_offset(
    track: BlobTrack,
    reference: BlobTrack,
    *,
    max_offset_s: float = 0.5,
    grid_step_s: float = 1e-3,
    segments: int = 8,
    ambiguity_ratio: float = 0.9,
    min_correlation: float = 0.5,
) -> TimeOffset:
    """Time offset between two streams that watch the same moving blob.

    Parameters
    ----------
    track : the stream to correct (e.g. thermal), from :func:`track_blob`.
    reference : the reference stream (e.g. RGB), same target.
    max_offset_s : search ±this many seconds.
    grid_step_s : resampling step of the common grid (the peak is refined below it).
    segments : independent time segments for the uncertainty (≥ 2).
    ambiguity_ratio : warn when another correlation peak reaches this fraction of the best.
    min_correlation : below this peak correlation the streams do not see the same motion.

    Returns
    -------
    TimeOffset
        ``t_reference = t_track + offset_s``.

    Raises
    ------
    InvalidInputError
        Bad parameters, or a track with fewer than 20 frames.
    CalibrationError
        The streams do not overlap in time, the correlation is too weak, or the peak lies at
        the edge of the search range.

    Notes
    -----
    The cameras are assumed to see the target moving in the same image directions (a rigid
    rig with roughly parallel optical axes): x correlates with x, y with y.
    """
    if not (max_offset_s > 0 and grid_step_s > 0 and grid_step_s < max_offset_s):
        raise InvalidInputError(
            f"need 0 < grid_step_s < max_offset_s, got {grid_step_s} and {max_offset_s}"
        )
    if segments < 2:
        raise InvalidInputError(f"segments must be ≥ 2 for an uncertainty, got {segments}")
    for name, tr in (("track", track), ("reference", reference)):
        if len(tr) < MIN_TRACK_FRAMES:
            raise InvalidInputError(
                f"the {name} stream has the blob in only {len(tr)} of {tr.frames} frames "
                f"(need ≥ {MIN_TRACK_FRAMES}): record longer or check that the target is "
                "the hottest / brightest thing in view"
            )
    from scipy.signal import correlation_lags

    sig_a = MotionSignals(track)
    sig_b = MotionSignals(reference)
    t0 = min(sig_a.t[0], sig_b.t[0]) - max_offset_s
    t1 = max(sig_a.t[-1], sig_b.t[-1]) + max_offset_s
    grid = np.arange(t0, t1 + grid_step_s, grid_step_s)
    ma = sig_a.valid(grid)
    mb = sig_b.valid(grid)
    if ma.sum() < 3 or mb.sum() < 3:
        raise CalibrationError("a stream covers less than 3 grid samples: record longer")
    sa = _standardise(sig_a(grid), ma)
    sb = _standardise(sig_b(grid), mb)
    ncc, n_overlap = _combined_ncc(sb, mb, sa, ma)
    lags = correlation_lags(len(sb), len(sa), mode="full")
    min_overlap = 0.3 * min(ma.sum(), mb.sum())
    keep = (np.abs(lags) * grid_step_s <= max_offset_s) & (n_overlap >= min_overlap)
    if not keep.any():
        raise CalibrationError(
            "the two streams do not overlap in time within ±max_offset_s "
            f"({max_offset_s} s): raise max_offset_s or check the timestamps"
        )
    lags_k = lags[keep]
    curve = np.nan_to_num(ncc[keep], nan=-1.0)
    i = int(np.argmax(curve))
    peak = float(curve[i])
    if peak < min_correlation:
        raise CalibrationError(
            f"the two streams' motion signals do not match (peak correlation {peak:.2f} < "
            f"{min_correlation}): check that both cameras see the moving target"
        )
    if i == 0 or i == len(curve) - 1:
        raise CalibrationError(
            f"the correlation peaks at the edge of the search range (±{max_offset_s} s): "
            "raise max_offset_s"
        )
    k_peak = float(lags_k[i]) + _parabolic(curve[i - 1], curve[i], curve[i + 1])
    offset = k_peak * grid_step_s

    warnings: list[str] = []
    # Main lobe: contiguous region around the peak above half the peak.
    lo = i
    while lo > 0 and curve[lo - 1] > 0.5 * peak:
        lo -= 1
    hi = i
    while hi < len(curve) - 1 and curve[hi + 1] > 0.5 * peak:
        hi += 1
    interior = curve[1:-1]
    is_max = (interior >= curve[:-2]) & (interior >= curve[2:])
    maxima = np.flatnonzero(is_max) + 1
    others = [m for m in maxima if m < lo or m > hi]
    second = max((float(curve[m]) for m in others), default=0.0)
    ratio = max(second, 0.0) / peak
    if ratio >= ambiguity_ratio:
        m2 = max(others, key=lambda m: curve[m])
        warnings.append(
            f"ambiguous: a second correlation peak at {lags_k[m2] * grid_step_s * 1e3:+.1f} ms "
            f"reaches {ratio:.0%} of the best ({offset * 1e3:+.1f} ms); the motion is too "
            "regular — move the target less periodically (vary speed and direction)"
        )

    # Fine: the reference's raw centroids against the track's splines at t − τ, through a
    # linear map (x, y, blob size → x, y): scale, rotation and parallax between the cameras
    # are absorbed instead of biasing the peak.
    half = 4.0 * grid_step_s + 0.25 * min(sig_a.period_s, sig_b.period_s)
    coarse = offset
    inl = _inliers(coarse, sig_b.t, sig_b.uv, sig_a)
    offset = _refine(coarse, half, sig_b.t[inl], sig_b.uv[inl], sig_a)
    outliers = int(sig_a.valid(sig_b.t - coarse).sum() - inl.sum())
    # Uncertainty: the same estimate in independent time segments of the overlap.
    inside = inl & sig_a.valid(sig_b.t - offset)
    t_in = sig_b.t[inside]
    uv_in = sig_b.uv[inside]
    seg_offsets: list[float] = []
    if len(t_in) >= 8 * segments:
        for chunk in np.array_split(np.arange(len(t_in)), segments):
            seg_offsets.append(_refine(offset, half, t_in[chunk], uv_in[chunk], sig_a))
    segs = np.asarray(seg_offsets)
    if len(segs) >= 2:
        sigma = float(np.std(segs, ddof=1) / np.sqrt(len(segs)))
    else:
        sigma = float("nan")
        warnings.append("too little overlap to split into segments: no uncertainty")
    if len(segs) >= 2 and np.ptp(segs) > 5 * max(sig_a.period_s, sig_b.period_s):
        warnings.append(
            "the segments disagree by more than 5 frame periods: the motion is weak or the "
            "blob is mistaken in some frames"
        )
    overlap = float(t_in[-1] - t_in[0]) if len(t_in) > 1 else 0.0
    return TimeOffset(
        offset_s=float(offset),
        sigma_s=sigma,
        peak_correlation=peak,
        second_peak_ratio=float(ratio),
        lags_s=lags_k * grid_step_s,
        correlation=curve,
        segment_offsets_s=segs,
        coarse_offset_s=float(coarse),
        misfit=_misfit(offset, t_in, uv_in, sig_a),
        outliers=outliers,
        overlap_s=overlap,
        grid_step_s=grid_step_s,
        warnings=warnings,
    )


def integer_lag_offset(
    track: BlobTrack, reference: BlobTrack, *, max_offset_s: float = 0.5
) -> float:
    """Baseline: plain cross-correlation of the raw x, y signals at integer frame lags.

    The track's centroids are read at the reference's frame times (nearest frame, no
    splines) shifted by whole reference frame periods; the lag with the highest correlation
    times the period is the offset, so its resolution is one frame period.
    """
    tb = reference.timestamps_s
    period = float(np.median(np.diff(tb)))
    b = (reference.uv - reference.uv.mean(axis=0)) / reference.uv.std(axis=0)
    ta = track.timestamps_s
    best, best_k = -np.inf, 0
    max_lag = int(np.ceil(max_offset_s / period))
    for k in range(-max_lag, max_lag + 1):
        t_track = tb - k * period  # reference time t ↔ track time t − offset, offset = k·P
        inside = (t_track >= ta[0]) & (t_track <= ta[-1])
        if inside.sum() < MIN_TRACK_FRAMES:
            continue
        j = np.clip(np.searchsorted(ta, t_track[inside]), 1, len(ta) - 1)
        j -= (t_track[inside] - ta[j - 1]) < (ta[j] - t_track[inside])
        a = track.uv[j]
        a = (a - a.mean(axis=0)) / np.maximum(a.std(axis=0), 1e-12)
        bb = b[inside]
        bb = (bb - bb.mean(axis=0)) / np.maximum(bb.std(axis=0), 1e-12)
        c = float(np.mean(np.sum(a * bb, axis=1)))
        if c > best:
            best, best_k = c, k
    return float(best_k * period)
