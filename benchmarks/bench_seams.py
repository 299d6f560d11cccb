"""Parallax-aware seams: misalignment of a pole / person across the overlaps, per distance.

Claim (issue 23, item 4), in this run: a pole at 2, 5 and 15 m from the rig axis, anywhere in
an overlap strip, is placed by the two cameras of that overlap ≤ 1 px apart when the
panorama is composed with the per-column projection radius of
:class:`thermokit.pano.SeamRadiusProfile` (from the pole's true column and distance), against
the baseline of the fixed 5 m projection radius (the stitcher's default) on the same frames.

Method: ``thermokit.sim`` renders each camera of the (seeded, ground-truth) PanoTherm rig
seeing one object — a 0.24 m wide, 2 m tall pole at 30 °C, or a 1.75 m person — standing on
the ground at a known position in front of a uniform 0 °C background; each camera of the
overlap is stitched *alone* (the other cameras missing), and per panorama row the column
centroid of the object's contrast in a window around its true column is taken in both
contributions; the misalignment is the mean of ``|u_A − u_B|`` over the rows where both
cameras see the object whole (each row's contrast mass ≥ 75 % of that camera's fullest row
and the two within 10 %): near a strip's edge one camera's image border cuts the object —
the blend then takes it from the other camera, and no radius changes that. Positions with
fewer than 3 such rows are skipped (``positions`` counts those measured; a 2 m person at 30
/ 70 % of a strip is mostly cut). Positions: 3 per overlap strip (30 %, 50 %, 70 % of its
width), 4 strips, 3 held-out rig seeds (mounting errors); also with the profile's distance
off by ±5 % (the localiser's error). The person's silhouettes in the two cameras differ
slightly (each sees another side); the target is stated for both. Cost: compose time with a
one-person profile vs without, uint8 and float32, one core.

Writes ``benchmarks/results/bench_seams.json``. Run: ``python -m benchmarks.bench_seams``
"""

from __future__ import annotations

import cv2
import numpy as np

from benchmarks._common import median_time_s, write_result
from thermokit.camera import Rig
from thermokit.pano import SeamRadiusProfile, Stitcher
from thermokit.sim import (
    Cylinder,
    Material,
    Part,
    Renderer,
    Scene,
    SceneObject,
    Sky,
    Stationary,
    panotherm_rig,
    panotherm_vehicle_from_rig,
    person,
)

DISTANCES_M = (2.0, 5.0, 15.0)
FRACTIONS = (0.3, 0.5, 0.7)
RIG_SEEDS = (2, 3, 4)  # held out: rig seed 1 (and the tests' seed) were used while developing
POLE_RADIUS_M = 0.12
TARGET_PX = 1.0
_WHOLE = 0.75  # a row counts when its contrast mass is ≥ 75 % of the fullest row
_BALANCED = 0.9  # … and the two cameras' masses in it agree within 10 %
_MIN_ROWS = 3  # fewer such rows: the position is skipped (counted in the figures)


def object_scene(kind: str, xy_vehicle: tuple[float, float]) -> Scene:
    """One pole or person on a uniform 0 °C background (no ground, sky 0 °C)."""
    scene = Scene(sky=Sky(0.0, 0.0), reflected_c=0.0)
    where = Stationary(float(xy_vehicle[0]), float(xy_vehicle[1]))
    if kind == "pole":
        parts = (Part(Cylinder(POLE_RADIUS_M, 0.0, 2.0), Material(30.0, 1.0)),)
        scene.add(SceneObject(1, "pole", parts, where, 2.0))
    else:
        scene.add(person(1, where, height_m=1.75))
    return scene


def contribution_columns(
    image: np.ndarray, valid: np.ndarray, u0: float, half_px: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per row: column centroid of the contrast in ``u0 ± half_px`` (cyclic), and row weight."""
    w = image.shape[1]
    cols = np.arange(int(np.floor(u0)) - half_px, int(np.floor(u0)) + half_px + 1)
    patch = np.where(valid[:, np.mod(cols, w)], image[:, np.mod(cols, w)], 0.0)
    sig = np.clip(patch.astype(np.float64), 0.0, None)
    mass = sig.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        centre = (sig * cols[None, :]).sum(axis=1) / mass
    return centre, mass


def misalignment_px(
    stitcher: Stitcher,
    frames: dict[str, np.ndarray],
    pair: tuple[str, str],
    u_true: float,
    half_px: int,
    radius_by_column: np.ndarray | None,
) -> float:
    """Mean over rows of |centroid(A alone) − centroid(B alone)| near ``u_true``, pixels."""
    centres = []
    masses = []
    for name in pair:
        pano = stitcher.compose({name: frames[name]}, radius_by_column=radius_by_column)
        c, m = contribution_columns(pano.image, pano.valid_mask, u_true, half_px)
        centres.append(c)
        masses.append(m)
    # rows where both cameras see the object whole (not cut by an image border): each
    # near its fullest row, and the two within 10 % of each other
    ma, mb = masses
    with np.errstate(divide="ignore", invalid="ignore"):
        balance = np.minimum(ma, mb) / np.maximum(ma, mb)
    rows = (ma >= _WHOLE * ma.max()) & (mb >= _WHOLE * mb.max()) & (balance >= _BALANCED)
    if rows.sum() < _MIN_ROWS:
        return float("nan")
    return float(np.mean(np.abs(centres[0][rows] - centres[1][rows])))


def seam_positions(stitcher: Stitcher) -> list[tuple[tuple[str, str], float]]:
    """(camera pair, panorama column) at 30 / 50 / 70 % of every two-camera overlap strip."""
    out = []
    for strip in stitcher._strips:
        if len(strip.cams) != 2:
            continue
        pair = (stitcher.names[strip.cams[0]], stitcher.names[strip.cams[1]])
        for frac in FRACTIONS:
            out.append((pair, strip.c0 + frac * (strip.c1 - strip.c0)))
    return out


def render_pair(
    rig: Rig, renderers: dict[str, Renderer], pair: tuple[str, str], scene: Scene
) -> dict[str, np.ndarray]:
    vehicle_from_rig = panotherm_vehicle_from_rig()
    return {
        name: renderers[name].render(scene, vehicle_from_rig @ rig.rig_from_cam[name]).temperature_c
        for name in pair
    }


def measure(kind: str) -> dict[str, dict[str, list[float]]]:
    """Misalignments (px) per distance and configuration over all seeds and positions."""
    res: dict[str, dict[str, list[float]]] = {}
    for seed in RIG_SEEDS:
        rig = panotherm_rig(np.random.default_rng(seed))
        stitcher = Stitcher(rig)
        profile = SeamRadiusProfile(stitcher)
        renderers = {n: Renderer(rig[n], supersample=4) for n in rig.names}
        rig_z = panotherm_vehicle_from_rig()[:3, 3]
        for pair, u in seam_positions(stitcher):
            az = float(stitcher.camera.azimuth_from_u(np.array([u]))[0])
            for d in DISTANCES_M:
                xy = (rig_z[0] + d * np.cos(az), rig_z[1] + d * np.sin(az))
                frames = render_pair(rig, renderers, pair, object_scene(kind, xy))
                half = int(np.ceil(0.45 / d * stitcher.camera.focal_px)) + 6
                row = res.setdefault(f"{d:g}m", {})
                configs = {
                    "fixed_5m": None,
                    "profile": profile.target([u], [d]),
                    "profile_distance_plus_5pct": profile.target([u], [1.05 * d]),
                    "profile_distance_minus_5pct": profile.target([u], [0.95 * d]),
                }
                for key, inv in configs.items():
                    radius = None if inv is None else 1.0 / inv
                    row.setdefault(key, []).append(
                        misalignment_px(stitcher, frames, pair, u, half, radius)
                    )
    return res


def summarise(res: dict[str, dict[str, list[float]]]) -> dict[str, dict[str, dict[str, float]]]:
    out: dict[str, dict[str, dict[str, float]]] = {}
    for dist, configs in res.items():
        out[dist] = {}
        for key, vals in configs.items():
            v = np.asarray(vals)
            v = v[np.isfinite(v)]
            out[dist][key] = {
                "max_px": float(v.max()),
                "mean_px": float(v.mean()),
                "positions": len(v),
                "skipped": len(vals) - len(v),
            }
    return out


def cost() -> dict[str, float]:
    """Compose time without / with a one-person (2 m, in an overlap) profile, one core."""
    rig = panotherm_rig(np.random.default_rng(RIG_SEEDS[0]))
    stitcher = Stitcher(rig)
    rng = np.random.default_rng(0)
    f32 = {
        n: cv2.GaussianBlur(rng.normal(20, 5, (240, 320)).astype(np.float32), (0, 0), 2)
        for n in rig.names
    }
    f8 = {n: np.clip(v * 6, 0, 255).astype(np.uint8) for n, v in f32.items()}
    u = float(np.mean(stitcher.overlap_columns()[0]))
    radius = SeamRadiusProfile(stitcher).update([u], [2.0], 0.0)
    out8 = np.empty((stitcher.camera.height, stitcher.camera.width), np.uint8)
    outf = np.empty(out8.shape, np.float32)
    t = {
        "uint8_ms": median_time_s(lambda: stitcher.compose(f8, out=out8), runs=9, inner=100),
        "uint8_profile_ms": median_time_s(
            lambda: stitcher.compose(f8, out=out8, radius_by_column=radius), runs=9, inner=50
        ),
        "float32_ms": median_time_s(lambda: stitcher.compose(f32, out=outf), runs=9, inner=100),
        "float32_profile_ms": median_time_s(
            lambda: stitcher.compose(f32, out=outf, radius_by_column=radius), runs=9, inner=50
        ),
    }
    res = {k: 1000 * v for k, v in t.items()}
    res["profile_columns"] = float(np.count_nonzero(np.abs(radius - 5.0) > 1e-3))
    return res


def main() -> None:
    cv2.setNumThreads(1)
    figures = {}
    for kind in ("pole", "person"):
        figures[kind] = summarise(measure(kind))
        for dist, configs in figures[kind].items():
            for key, s in configs.items():
                print(
                    f"  {kind:6s} {dist:>4s} {key:28s} max {s['max_px']:6.2f} px, "
                    f"mean {s['mean_px']:5.2f} px ({s['positions']} positions)"
                )
    costs = cost()
    for k, v in costs.items():
        print(f"  cost {k:22s} {v:8.3f}")
    passed = {
        kind: all(figures[kind][f"{d:g}m"]["profile"]["max_px"] <= TARGET_PX for d in DISTANCES_M)
        for kind in figures
    }
    print(f"  target: misalignment ≤ {TARGET_PX} px at 2 / 5 / 15 m with the profile: {passed}")
    write_result(
        "bench_seams",
        {
            "rig_seeds": list(RIG_SEEDS),
            "positions_per_strip": list(FRACTIONS),
            "baseline": "fixed 5 m projection radius (Stitcher default)",
            "misalignment": figures,
            "cost": costs,
            "opencv_threads": 1,
            "target_max_px": TARGET_PX,
            "target_met": passed,
        },
    )


if __name__ == "__main__":
    main()
