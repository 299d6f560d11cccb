"""Figure of a temporal calibration: the two streams' motion aligned, and the correlation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from thermokit.calib._temporal import MotionSignals, TimeOffset
from thermokit.calib._temporal_blob import BlobTrack


def plot_time_alignment(
    result: TimeOffset,
    track: BlobTrack,
    reference: BlobTrack,
    path: str | Path,
    *,
    names: tuple[str, str] = ("thermal", "reference"),
) -> Path:
    """PNG: standardised x and y of both streams after the shift, and the correlation curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sig = MotionSignals(track)
    t_ref = reference.timestamps_s
    shifted = sig(t_ref - result.offset_s)
    ok = sig.valid(t_ref - result.offset_s)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), constrained_layout=True)
    for ax, j, label in ((axes[0], 0, "x"), (axes[1], 1, "y")):
        a = reference.uv[:, j]
        b = shifted[:, j]
        za = (a - a[ok].mean()) / (a[ok].std() or 1.0)
        zb = (b - b[ok].mean()) / (b[ok].std() or 1.0)
        ax.plot(t_ref - t_ref[0], za, ".", ms=2, label=f"{names[1]} {label}")
        ax.plot(t_ref - t_ref[0], np.where(ok, zb, np.nan), "-", lw=0.8,  # gaps stay gaps
                label=f"{names[0]} {label}, shifted {result.offset_s * 1e3:+.2f} ms")  # fmt: skip
        ax.set_ylabel(f"{label} (standardised)")
        ax.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel(f"{names[1]} time − {t_ref[0]:.3f} s")
    axes[2].plot(result.lags_s * 1e3, result.correlation, lw=1)
    axes[2].axvline(result.offset_s * 1e3, color="r", lw=0.8)
    axes[2].set_xlabel("lag (ms)")
    axes[2].set_ylabel("normalised cross-correlation")
    axes[2].set_title(
        f"offset {result.offset_s * 1e3:+.3f} ± {result.sigma_s * 1e3:.3f} ms, "
        f"peak {result.peak_correlation:.3f}, second peak {result.second_peak_ratio:.0%}",
        fontsize=9,
    )
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
