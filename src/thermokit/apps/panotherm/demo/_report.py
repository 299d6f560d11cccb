"""The demo's ``report.html``: one self-contained page (PNG stills and plots embedded)."""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit.apps.panotherm.demo._evaluate import RunEvaluation
from thermokit.apps.panotherm.demo._types import DemoResult, DemoSettings

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;
max-width:1180px;color:#1d2330;background:#f6f7f9;line-height:1.45}
h1{margin-bottom:.1em} h2{margin-top:1.8em;border-bottom:2px solid #d9dde5;padding-bottom:.2em}
.sub{color:#5a6478;margin-top:0} table{border-collapse:collapse;margin:.6em 0 1em;
background:#fff;font-size:.92em} th,td{padding:.32em .75em;border:1px solid #dde1e8;
text-align:right} th{background:#eef1f5} td:first-child,th:first-child{text-align:left}
.kpi{display:flex;gap:1em;flex-wrap:wrap} .kpi div{background:#fff;border:1px solid #dde1e8;
border-radius:8px;padding:.6em 1em;min-width:9em} .kpi b{display:block;font-size:1.45em}
.kpi span{color:#5a6478;font-size:.85em} figure{margin:1em 0;background:#fff;padding:.6em;
border:1px solid #dde1e8;border-radius:8px} figcaption{color:#5a6478;font-size:.9em}
img{max-width:100%} .still{display:grid;grid-template-columns:2.2fr 1fr;gap:.6em;
align-items:center} .warn{color:#a4461b} code{background:#eef1f5;padding:0 .25em}
"""


def _png(rgb: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - imencode of a uint8 image does not fail
        return ""
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _figure_png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(v: object) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return "—" if not np.isfinite(v) else f"{v:.3g}" if abs(v) < 0.01 else f"{v:.2f}"
    return str(v)


def _plots(evaluation: RunEvaluation, result: DemoResult, output_ms: dict[str, float]) -> list:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    figures = []
    # identity timeline
    timeline = evaluation.identity_timeline()
    fig, ax = plt.subplots(figsize=(10.5, 0.45 * max(len(timeline), 3) + 1.0))
    cmap = plt.get_cmap("tab20")
    colours: dict[int, Any] = {}
    for row, (_oid, seq) in enumerate(sorted(timeline.items())):
        frames = np.array([f for f, _ in seq])
        ids = np.array([i for _, i in seq])
        start = 0
        for k in range(1, len(seq) + 1):
            if k == len(seq) or ids[k] != ids[start] or frames[k] != frames[k - 1] + 1:
                t0, t1 = frames[start] / 27.0, (frames[k - 1] + 1) / 27.0
                tid = int(ids[start])
                colour = "#d9dde5" if tid == 0 else colours.setdefault(tid, cmap(len(colours) % 20))
                ax.broken_barh([(t0, t1 - t0)], (row - 0.35, 0.7), color=colour)
                if tid and t1 - t0 > 0.6:
                    ax.text((t0 + t1) / 2, row, f"#{tid}", ha="center", va="center", fontsize=7)
                start = k
    ax.set_yticks(range(len(timeline)), [f"person {o}" for o in sorted(timeline)])
    ax.set_xlabel("time (s)")
    ax.set_title("Which track id followed each person (grey: not matched at IoU ≥ 0.5)")
    figures.append(("Identity over time", _figure_png(fig)))
    plt.close(fig)
    # localisation error vs distance
    samples = evaluation.localization_samples()
    if len(samples["distance_m"]):
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        src = samples["height_source"]
        track = samples["track_relative_error"]
        shown = np.where(np.isfinite(track), track, samples["relative_error"])
        for sel, label, c in (
            (src == 0, "feet visible", "#2b6cb0"),
            (src == 1, "feet hidden, remembered height / width", "#38a169"),
            (src == 2, "feet hidden, 1.7 m prior", "#dd6b20"),
        ):
            if sel.any():
                ax.scatter(
                    samples["distance_m"][sel],
                    100 * np.maximum(shown[sel], 1e-5),
                    s=5,
                    alpha=0.5,
                    label=label,
                    color=c,
                )
        ax.set_yscale("log")
        ax.set_xlabel("true distance (m)")
        ax.set_ylabel("position error (% of distance)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        figures.append(("Localisation error of tracked people", _figure_png(fig)))
        plt.close(fig)
    # time per frame set
    fig, ax = plt.subplots(figsize=(6.4, 1.6))
    parts = {**result.pipeline.stage_ms(), **{f"{k} (video)": v for k, v in output_ms.items()}}
    left = 0.0
    for k, (name, ms) in enumerate(parts.items()):
        ax.barh([0], [ms], left=left, color=plt.get_cmap("tab10")(k), label=f"{name} {ms:.2f}")
        left += ms
    ax.set_yticks([])
    ax.set_xlabel("milliseconds per frame set")
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.55))
    figures.append(("Time per frame set", _figure_png(fig)))
    plt.close(fig)
    return figures


def write_report(
    path: Path,
    result: DemoResult,
    stills: Sequence[tuple[str, np.ndarray, np.ndarray]],
    evaluation: RunEvaluation,
    output_ms: dict[str, float],
    settings: DemoSettings,
) -> Path:
    """Write ``report.html`` (self-contained) and return its path."""
    t = result.tracking
    loc = t.get("localization", {})
    cal = result.calibration
    reg = result.registration
    kpis = [
        (
            "calibration RMS",
            f"{max(r['rms_px'] for r in cal['intrinsics']):.3f} px",
            "worst camera, intrinsics",
        ),
        ("rig RMS", f"{cal['rig_rms_px']:.3f} px", "joint rig adjustment"),
        (
            "registration",
            f"{reg.get('max_translation_error_mm', float('nan')):.1f} mm / "
            f"{reg.get('max_rotation_error_deg', float('nan')):.2f}°",
            "worst camera vs truth",
        ),
        (
            "localisation",
            f"{loc.get('median_pct', float('nan')):.1f} % "
            f"(p90 {loc.get('p90_pct', float('nan')):.1f} %)",
            f"median error, 2–15 m, {loc.get('positions', '')}",
        ),
        ("IDF1 / HOTA", f"{t['IDF1']:.1f} / {t['HOTA']:.1f}", "people within 15 m"),
        ("seam crossings", f"{t['seam_crossings']} ({t['seam_id_switches']} id switches)", ""),
        (
            "zone alerts",
            f"{t['zone_alerts']['found']} of {t['zone_alerts']['entries']} entries",
            f"{t['zone_alerts']['false']} false of {t['zone_alerts']['alerts']} alerts",
        )
        if "zone_alerts" in t
        else ("zone alerts", f"{len(result.events)} events", ""),
        (
            "pipeline",
            f"{result.rates['pipeline_sets_per_s']:.0f} sets/s",
            f"{result.rates['with_video_sets_per_s']:.0f} with video",
        ),
    ]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>thermokit demo</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>thermokit demo — PanoTherm on a simulated car</h1>",
        f"<p class='sub'>seed {settings.seed}, {settings.views} calibration views per camera "
        f"+ {settings.overlap_views} per pair, {settings.duration_s:g} s drive; "
        f"{result.pipeline.frame_sets} frame sets; {result.wall_s:.0f} s before this report.</p>",
        "<div class='kpi'>"
        + "".join(
            f"<div><span>{html.escape(a)}</span><b>{html.escape(b)}</b>"
            f"<span>{html.escape(c)}</span></div>"
            for a, b, c in kpis
        )
        + "</div>",
        "<h2>What the pipeline saw</h2>",
    ]
    for title, pano, radar in stills:
        parts.append(
            f"<figure><div class='still'><img src='{_png(pano)}'><img src='{_png(radar)}'>"
            f"</div><figcaption>{html.escape(title)}</figcaption></figure>"
        )
    parts.append("<p>Videos: <code>panorama.mp4</code>, <code>radar.mp4</code>.</p>")
    parts.append("<h2>Calibration</h2>")
    parts.append(
        f"<p>{cal['frames']} frames of board <code>{html.escape(cal['board'])}</code>: "
        f"{cal['views_detected']} views detected, {cal['frames_rejected']} frames rejected "
        "(board not found or failed validation). Model difference: distance between the pixel "
        "and its reprojection through the true lens over the whole image.</p>"
    )
    parts.append(
        _table(
            (
                "camera",
                "views",
                "RMS px",
                "fx error px",
                "model diff median px",
                "model diff max px",
                "warnings",
            ),
            [
                (
                    r["camera"],
                    r["views"],
                    r["rms_px"],
                    r.get("fx_error_px"),
                    r.get("model_diff_median_px"),
                    r.get("model_diff_max_px"),
                    "; ".join(r["warnings"]) or "—",
                )
                for r in cal["intrinsics"]
            ],
        )
    )
    parts.append(
        _table(
            ("neighbour pair", "overlap views", "rotation error °", "translation error mm"),
            [
                (p["pair"], p["views"], p.get("rotation_error_deg"), p.get("translation_error_mm"))
                for p in cal["pairs"]
            ],
        )
    )
    loop = cal.get("loop_closure_deg")
    parts.append(
        f"<p>Rig RMS {cal['rig_rms_px']:.3f} px; ring loop closure "
        f"{_fmt(loop)}°. "
        + "".join(f"<span class='warn'>{html.escape(w)}. </span>" for w in cal["rig_warnings"])
        + "</p>"
    )
    parts.append("<h2>Registration (hood marker)</h2>")
    rows = [
        ("camera", reg["camera"]),
        ("frame sets", reg["views"]),
        ("rays", reg["rays"]),
        ("RMS residual °", reg["rms_residual_deg"]),
    ]
    for cam, (deg, mm) in reg.get("per_camera_errors", {}).items():
        rows.append((f"vehicle_from_{cam} error", f"{mm:.1f} mm, {deg:.3f}°"))
    parts.append(_table(("item", "value"), rows))
    parts.append("<h2>Tracking and localisation against ground truth</h2>")
    parts.append(
        "<p>Ground truth: the true people projected into this run's panorama through the "
        "true cameras (visible extent; cyclists and people beyond 15 m are ignore regions). "
        "IoU 0.5, trackeval metrics.</p>"
    )
    keys = ("HOTA", "DetA", "AssA", "MOTA", "IDF1", "Recall", "Precision", "IDSW", "FP", "FN")
    parts.append(
        _table(
            (*keys, "seam crossings", "seam id switches"),
            [[t[k] for k in keys] + [t["seam_crossings"], t["seam_id_switches"]]],
        )
    )
    parts.append(_table(("localisation (2–15 m)", "value"), [(k, v) for k, v in loc.items()]))
    for title, src in _plots(evaluation, result, output_ms):
        parts.append(
            f"<figure><img src='{src}'><figcaption>{html.escape(title)}</figcaption></figure>"
        )
    parts.append("<h2>Zone events</h2>")
    parts.append(
        _table(
            ("time s", "event", "zone", "track"),
            [(e["time_s"], e["kind"], e["zone"], f"#{e['track']}") for e in result.events],
        )
        if result.events
        else "<p>None.</p>"
    )
    parts.append("<h2>Timings</h2>")
    stage = result.pipeline.stage_ms()
    parts.append(
        _table(
            ("stage", "ms per frame set"),
            [*stage.items(), *[(f"{k} (video)", v) for k, v in output_ms.items()]],
        )
    )
    parts.append(_table(("demo step", "seconds"), list(result.stage_seconds.items())))
    s = result.sync
    parts.append("<h2>Frame synchronisation</h2>")
    parts.append(
        _table(
            ("camera", "frames", "dropped", "NUC", "missing sets"),
            [(c, s.received[c], s.dropped[c], s.nuc[c], s.missing[c]) for c in s.camera_ids],
        )
    )
    parts.append("<h2>Files</h2>")
    parts.append(_table(("output", "file"), [(k, str(v)) for k, v in result.files.items()]))
    parts.append("</body></html>")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
