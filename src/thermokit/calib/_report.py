"""Calibration reports: ``summary.md`` plus plots (matplotlib, Agg backend, no display).

Intrinsics: per-view RMS bar chart, coverage heat-map of the used points, distortion field
(distorted − undistorted pixel position over the image). Rig: top-down plot of the camera
poses and a per-camera RMS bar chart.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.calib._rig import RigResult
from thermokit.calib._uncertainty import uncertainty_grid
from thermokit.camera import PinholeCamera

if TYPE_CHECKING:  # imported for annotations only: the report reads the result's attributes
    from thermokit.calib._intrinsics_result import IntrinsicsResult

_COVERAGE_CELLS_WH = (16, 12)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def distortion_field_px(camera: PinholeCamera, step_px: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Distorted minus undistorted pixel position over a grid of the image.

    For each grid pixel ``uv`` (the distorted image), the undistorted position is
    ``K · (x/z, y/z)`` of its ray, i.e. where an ideal pinhole with the same ``K`` would see it.

    Returns
    -------
    uv : (M, 2) float64 pixels of the grid (u, v)
    delta_uv : (M, 2) float64 pixels, ``uv − uv_undistorted``; NaN outside the model
    """
    w, h = camera.resolution_wh
    uu, vv = np.meshgrid(
        np.arange(0, w, step_px, dtype=float), np.arange(0, h, step_px, dtype=float)
    )
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    rays, valid = camera.unproject(uv, return_valid=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = rays[:, :2] / rays[:, 2:3]
    und = np.stack([camera.fx * xy[:, 0] + camera.cx, camera.fy * xy[:, 1] + camera.cy], 1)
    delta = uv - und
    delta[~valid] = np.nan
    return uv, delta


def _intrinsics_summary(result: IntrinsicsResult) -> list[str]:
    cam = result.camera
    std = result.std
    lines = [
        "# Intrinsic calibration",
        "",
        f"- model: `{result.model}`, board: `{result.board}`, resolution "
        f"{cam.resolution_wh[0]}×{cam.resolution_wh[1]}",
        f"- RMS reprojection error: **{result.rms_px:.3f} px**",
        f"- views used: {len(result.views)}, rejected: {len(result.rejected)}",
        f"- fx = {cam.fx:.3f} ± {std.get('fx', float('nan')):.3f} px, "
        f"fy = {cam.fy:.3f} ± {std.get('fy', float('nan')):.3f} px",
        f"- cx = {cam.cx:.3f} ± {std.get('cx', float('nan')):.3f} px, "
        f"cy = {cam.cy:.3f} ± {std.get('cy', float('nan')):.3f} px",
        "- distortion: " + ", ".join(f"{c:+.5f}" for c in cam.distortion.coefficients)
        if hasattr(cam.distortion, "coefficients")
        else "- distortion: none",
        _uncertainty_line(result),
        "",
        "## Warnings",
        "",
    ]
    lines += [f"- {w}" for w in result.warnings] or ["- none"]
    lines += ["", "## Rejected views", ""]
    lines += [f"- `{r.source}`: {r.message}" for r in result.rejected] or ["- none"]
    lines += ["", "## Per-view RMS", "", "| view | RMS px |", "|---|---|"]
    lines += [
        f"| `{v.source}` | {e:.3f} |"
        for v, e in zip(result.views, result.per_view_rms_px, strict=True)
    ]
    plots = "`per_view_rms.png`, `coverage.png`, `distortion.png`"
    if result.covariance is not None:
        plots += ", `uncertainty.png`"
    lines += ["", f"Plots: {plots}."]
    return lines


def _uncertainty_line(result: IntrinsicsResult) -> str:
    if result.covariance is None:
        return "- projection uncertainty: not computed (no parameter covariance)"
    _, _, sigma = uncertainty_grid(result)
    return (
        f"- projection uncertainty (1σ, from the views): median {np.nanmedian(sigma):.2f} px, "
        f"worst {np.nanmax(sigma):.2f} px (`uncertainty.png`)"
    )


def _intrinsics_plots(result: IntrinsicsResult, folder: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 0.25 * len(result.views)), 3.5))
    ax.bar(np.arange(len(result.per_view_rms_px)), result.per_view_rms_px, color="tab:blue")
    ax.axhline(result.rms_px, color="k", ls="--", lw=1, label=f"overall {result.rms_px:.3f} px")
    ax.set_xlabel("view")
    ax.set_ylabel("RMS reprojection error (px)")
    ax.set_title("per-view reprojection error")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "per_view_rms.png", dpi=100)
    plt.close(fig)

    w, h = result.camera.resolution_wh
    gw, gh = _COVERAGE_CELLS_WH
    uv = (
        np.concatenate([v.image_points for v in result.views]) if result.views else np.empty((0, 2))
    )
    counts, _, _ = np.histogram2d(
        uv[:, 1], uv[:, 0], bins=(gh, gw), range=((-0.5, h - 0.5), (-0.5, w - 0.5))
    )
    fig, ax = plt.subplots(figsize=(6, 4.5))
    im = ax.imshow(counts, extent=(-0.5, w - 0.5, h - 0.5, -0.5), cmap="viridis")
    ax.plot(uv[:, 0], uv[:, 1], "w.", ms=1, alpha=0.5)
    fig.colorbar(im, ax=ax, label="points per cell")
    ax.set_title(f"coverage of the used board points ({len(result.views)} views)")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    fig.tight_layout()
    fig.savefig(folder / "coverage.png", dpi=100)
    plt.close(fig)

    grid, delta = distortion_field_px(result.camera)
    mag = np.linalg.norm(delta, axis=1)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    sc = ax.scatter(grid[:, 0], grid[:, 1], c=mag, cmap="magma", s=12)
    ax.quiver(grid[:, 0], grid[:, 1], -delta[:, 0], -delta[:, 1], angles="xy",
              scale_units="xy", scale=1.0, width=0.002)  # fmt: skip
    fig.colorbar(sc, ax=ax, label="|distorted − undistorted| (px)")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_title("distortion field (arrows: distorted → undistorted)")
    fig.tight_layout()
    fig.savefig(folder / "distortion.png", dpi=100)
    plt.close(fig)

    if result.covariance is not None:
        u, v, sigma = uncertainty_grid(result)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        step = (u[1] - u[0]) / 2 if len(u) > 1 else 0.5
        im = ax.imshow(sigma, extent=(u[0] - step, u[-1] + step, v[-1] + step, v[0] - step),
                       cmap="inferno", interpolation="nearest")  # fmt: skip
        pts = np.concatenate([x.image_points for x in result.views])
        ax.plot(pts[:, 0], pts[:, 1], "c.", ms=1, alpha=0.4)
        fig.colorbar(im, ax=ax, label="projection uncertainty, 1σ (px)")
        ax.set_title("where the calibration is (un)certain (dots: board points)")
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
        fig.tight_layout()
        fig.savefig(folder / "uncertainty.png", dpi=100)
        plt.close(fig)


def _rig_summary(result: RigResult) -> list[str]:
    def deg(v: float | None) -> str:
        return "n/a (ring not closed)" if v is None else f"{np.rad2deg(v):.4f}°"

    lines = [
        "# Rig calibration",
        "",
        f"- cameras: {', '.join(result.rig.names)}; instants used: {result.instants}",
        f"- RMS reprojection error (joint): **{result.rms_px:.3f} px**",
        f"- loop closure before / after the joint step: {deg(result.loop_closure_before_rad)} / "
        f"{deg(result.loop_closure_after_rad)}",
        "",
        "| camera | views | RMS px | heading ° | position m |",
        "|---|---|---|---|---|",
    ]
    heading = result.heading_deg()
    for c in result.rig.names:
        pos = result.rig.rig_from_cam[c][:3, 3]
        lines.append(
            f"| {c} | {result.per_camera_views.get(c, 0)} | "
            f"{result.per_camera_rms_px.get(c, float('nan')):.3f} | {heading[c]:.2f} | "
            f"{pos[0]:+.4f} {pos[1]:+.4f} {pos[2]:+.4f} |"
        )
    lines += ["", "Overlap views per pair: "
              + ", ".join(f"{k}: {v}" for k, v in result.pair_views.items()), ""]  # fmt: skip
    lines += ["## Warnings", ""] + ([f"- {w}" for w in result.warnings] or ["- none"])
    lines += ["", f"Rejected views: {len(result.rejected)}"]
    lines += [f"- `{r.source}`: {r.message}" for r in result.rejected[:200]]
    lines += ["", "Plots: `rig_top_down.png`, `rig_rms.png`."]
    return lines


def _rig_plots(result: RigResult, folder: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    poses = result.rig.rig_from_cam
    a, b = result.plan_axes()
    span = max(0.1, max(float(np.linalg.norm(p[:3, 3])) for p in poses.values()))
    for c, p in poses.items():
        o = p[:3, 3]
        z = p[:3, 2] * 0.6 * span
        ax.plot(o[a], o[b], "ko")
        ax.arrow(o[a], o[b], z[a], z[b], width=0.01 * span, color="tab:red")
        ax.annotate(c, (o[a], o[b]), textcoords="offset points", xytext=(4, 4))
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[a]} (m, rig frame)")
    ax.set_ylabel(f"{'xyz'[b]} (m, rig frame)")
    ax.set_title("camera poses, top-down (arrow: optical axis)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(folder / "rig_top_down.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.5))
    names = list(result.per_camera_rms_px)
    ax.bar(names, [result.per_camera_rms_px[c] for c in names], color="tab:blue")
    ax.set_ylabel("RMS reprojection error (px)")
    ax.set_title("per-camera RMS after the joint optimisation")
    fig.tight_layout()
    fig.savefig(folder / "rig_rms.png", dpi=100)
    plt.close(fig)


def write_report(result: IntrinsicsResult | RigResult, folder: str | Path) -> Path:
    """Write ``summary.md`` and the plots of a calibration result into ``folder``.

    Parameters
    ----------
    result : an :class:`IntrinsicsResult` or a :class:`RigResult`.
    folder : output folder (created).

    Returns
    -------
    the path of ``summary.md``

    Raises
    ------
    InvalidInputError
        ``result`` is neither result type.
    ThermokitIOError
        The folder cannot be written.
    """
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ThermokitIOError(f"cannot create the report folder {out}: {exc}") from exc
    if isinstance(result, RigResult):
        lines = _rig_summary(result)
        _rig_plots(result, out)
    elif all(hasattr(result, a) for a in ("camera", "per_view_rms_px", "views", "std")):
        lines = _intrinsics_summary(result)
        _intrinsics_plots(result, out)
    else:
        raise InvalidInputError(
            f"write_report takes an IntrinsicsResult or a RigResult, got {type(result).__name__}"
        )
    path = out / "summary.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
