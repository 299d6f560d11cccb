"""Picture of one camera's ground calibration (matplotlib, Agg backend, no display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from thermokit.calib._ground import CameraGround
from thermokit.calib._ground_detect import TargetDetections, contrast_image
from thermokit.calib._ground_homography import project_h

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def plot_ground_fit(
    cg: CameraGround,
    image: np.ndarray,
    kind: str,
    detections: TargetDetections,
    path: str | Path,
    *,
    arrow_scale: float = 20.0,
) -> Path:
    """PNG: the undistorted image, plane outlines, detections, surveyed points, residuals.

    Drawn per plane (one colour each): the outline; each matched target's detected blob
    centre (circle) and its ground point (dot); the surveyed point mapped into the image by
    the plane's homography (cross) with the residual arrow ground point → surveyed point
    magnified ``arrow_scale`` ×; outliers in red; rejected candidates as small grey x.
    The title gives per plane the points used, RMS and leave-one-out median in metres.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    img = contrast_image(image, kind)
    lo, hi = np.percentile(img[np.isfinite(img)], [1, 99.5])
    w, h = cg.resolution_wh
    fig_w = 11.0
    fig, ax = plt.subplots(figsize=(fig_w, fig_w * h / w + 0.9), constrained_layout=True)
    ax.imshow(img, cmap="gray", vmin=lo, vmax=hi, interpolation="nearest")
    if detections.rejected:
        r = np.array([x.uv for x in detections.rejected])
        ax.plot(r[:, 0], r[:, 1], "x", color="0.6", ms=3, lw=0.5, label="rejected candidate")
    lines = []
    for j, (name, p) in enumerate(cg.planes.items()):
        col = _COLOURS[j % len(_COLOURS)]
        poly = np.vstack([p.polygon_uv, p.polygon_uv[:1]])
        ax.plot(poly[:, 0], poly[:, 1], "-", color=col, lw=1.2)
        surveyed = project_h(np.linalg.inv(p.site_from_px), p.xyz_m[:, :2])
        for i in range(len(p.point_id)):
            c = col if p.inlier[i] else "red"
            ax.plot(*p.uv[i], "o", mfc="none", mec=c, ms=7, mew=1.0)
            ax.plot(*p.ground_uv[i], ".", color=c, ms=3)
            ax.plot(*surveyed[i], "+", color=c, ms=7, mew=1.0)
            d = (surveyed[i] - p.ground_uv[i]) * arrow_scale
            ax.annotate(
                "", xy=tuple(p.ground_uv[i] + d), xytext=tuple(p.ground_uv[i]),
                arrowprops={"arrowstyle": "->", "color": c, "lw": 0.8},
            )  # fmt: skip
            ax.text(p.uv[i, 0] + 4, p.uv[i, 1] - 4, str(p.point_id[i]), color=c, fontsize=6)
        lines.append(
            f"{name}: {p.points_used} pts, RMS {p.rms_m * 100:.1f} cm, "
            f"LOO median {p.loo_median_m * 100:.1f} cm"
        )
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(
        f"{cg.camera} ground calibration — " + "; ".join(lines)
        + f"\no blob centre · ground point + surveyed point, arrows ×{arrow_scale:g}; "
        f"{len(cg.missing)} surveyed target(s) not used",
        fontsize=8,
    )  # fmt: skip
    if detections.rejected:
        ax.legend(loc="lower right", fontsize=7)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
