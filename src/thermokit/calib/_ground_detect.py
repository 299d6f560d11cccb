"""Ground calibration targets in one undistorted image: hot buckets (thermal), painted marks.

Both kinds are compact blobs that stand out from the ground around them, so one detector
serves them, on a *contrast image* made per camera kind:

- thermal: °C as they are (a bucket is tens of kelvin above the ground);
- ``hdr`` (16-bit linear grey) and ``color`` (sRGB, its green channel — the channel whose
  transversal chromatic aberration scale is 1, so the marks' edges are not smeared by it):
  the natural logarithm of the linear irradiance. A painted mark reflects a fixed fraction
  more light than the asphalt around it, so in the log image its contrast is the same in
  sun, shade or under a lamp, and one threshold serves a 10⁴:1 scene. A plain threshold on
  the linear image would find the sunlit asphalt and miss the mark in the shade.

Detection:

1. the image is reduced (``INTER_AREA``) until the largest expected target is ≤ 64 px
   (never so far that the smallest drops below 3 px); expected sizes come from the focal
   length, the targets' size in metres and the range of distances (``range_m``);
2. the local background is a grey opening with squares of 5, 9, 17, … px up to a bit more
   than the largest target: ``image − opening`` (white top-hat) leaves the compact blobs
   and removes the ground's slow variation, shadows and large warm objects' interiors;
3. at each scale, pixels above ``max(k_sigma · noise, min_contrast / 2)`` form candidates
   (noise: the local mean of the top-hat, so the noisy shade of an HDR scene gets its own
   threshold); a candidate is taken at the largest scale whose square holds it whole, and
   a far target merged with a large bright area (a wall, the sky's edge) there is cut out
   by a smaller square;
4. each candidate is measured at full resolution in a window: background = median of the
   window outside the candidate, plateau = 90th percentile inside; each pixel's coverage is
   ``clip((I − background) / (plateau − background), 0, 1)``; the sub-pixel centroid is the
   coverage-weighted mean (a symmetric blur moves it nowhere), the area the coverage sum;
5. gates: equivalent diameter within the expected range (± 30 %), second-moment axis ratio
   ≥ ``min_axis_ratio`` and fill (area over the moment ellipse's) 0.6 … 1.3 (compact, not a
   line or a ring; blobs under 6 px across are mostly blur and skip the fill gate),
   contrast ≥ ``min_contrast``, not touching the image border or the undistortion's empty
   corners. Everything rejected is returned with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from thermokit._errors import InvalidInputError

#: Default minimum contrast per camera kind: kelvin (thermal) or natural-log ratio (visible).
MIN_CONTRAST = {"thermal": 4.0, "hdr": 0.25, "color": 0.25}
_WORK_MAX_PX = 64.0
_WORK_MIN_PX = 3.0
_FILL_MIN_PX = 6.0  # smaller blobs are mostly blur: their fill says nothing


@dataclass(frozen=True)
class TargetRejection:
    """A candidate blob that failed a gate: its approximate centroid and why."""

    uv: tuple[float, float]
    reason: str


@dataclass(frozen=True)
class TargetDetections:
    """Targets found in one undistorted image (parallel arrays).

    Attributes
    ----------
    uv : (N, 2) float64, sub-pixel centroids, undistorted image pixels
    diameter_px : (N,) float64, equivalent diameter ``sqrt(4 · area / π)``, pixels
    contrast : (N,) float64, plateau − background (K for thermal, log ratio for visible)
    rejected : candidates that failed a gate, with reasons
    """

    uv: np.ndarray
    diameter_px: np.ndarray
    contrast: np.ndarray
    rejected: tuple[TargetRejection, ...] = ()

    def __len__(self) -> int:
        return len(self.uv)


def contrast_image(image: np.ndarray, kind: str) -> np.ndarray:
    """The float32 image the detector thresholds: °C (thermal) or log linear irradiance.

    Parameters
    ----------
    image : thermal (H, W) float °C; hdr (H, W) uint16 linear grey; color (H, W, 3) uint8 sRGB
    kind : ``thermal``, ``hdr`` or ``color``
    """
    arr = np.asarray(image)
    if kind == "thermal":
        if arr.ndim != 2:
            raise InvalidInputError(f"a thermal image must be (H, W) °C, got shape {arr.shape}")
        return arr.astype(np.float32)
    if kind == "hdr":
        if arr.ndim != 2 or arr.dtype != np.uint16:
            raise InvalidInputError(
                f"an hdr image must be (H, W) uint16 linear grey, got {arr.shape} {arr.dtype}"
            )
        return np.log(arr.astype(np.float32) + 1.0)
    if kind == "color":
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise InvalidInputError(
                f"a color image must be (H, W, 3) uint8 RGB, got {arr.shape} {arr.dtype}"
            )
        g = arr[:, :, 1].astype(np.float32) / 255.0
        lin = np.where(g <= 0.04045, g / 12.92, ((g + 0.055) / 1.055) ** 2.4)
        return np.log(lin + 1e-3).astype(np.float32)
    raise InvalidInputError(f"kind must be thermal, hdr or color, got {kind!r}")


def expected_diameter_px(
    focal_px: float, size_m: tuple[float, float], range_m: tuple[float, float]
) -> tuple[float, float]:
    """Smallest and largest expected target diameter in pixels (before the ± 30 % margin)."""
    return focal_px * size_m[0] / range_m[1], focal_px * size_m[1] / range_m[0]


def _candidates(
    img: np.ndarray, ok: np.ndarray, largest_px: float, k_sigma: float, floor: float
) -> tuple[list[tuple[int, int, int, int, np.ndarray]], list[tuple[int, int, int, int]]]:
    """Multi-scale white top-hat candidates: ``(x0, y0, w, h, mask)`` boxes, and the too-big.

    Square openings of 5, 9, 17, … px up to ``1.3 ×`` the largest target, largest first: a
    blob is taken at the largest scale whose square holds it (so a target is whole, not the
    rim fragments a too-small square leaves); one merged with a large bright area (a warm
    wall, the sky's edge) is too big there and is cut out by a smaller square. The
    threshold is ``k_sigma`` times the local mean top-hat (the noise there: the shade of a
    high-dynamic-range scene is noisier in the log image than the sun).
    """
    sizes = [5]
    while sizes[-1] < largest_px:
        sizes.append(2 * sizes[-1] - 1)
    taken = np.zeros(img.shape, bool)
    out: list[tuple[int, int, int, int, np.ndarray]] = []
    big: list[tuple[int, int, int, int]] = []
    h, w = img.shape
    for j, k in enumerate(sizes[::-1]):
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        tophat = img - cv2.morphologyEx(img, cv2.MORPH_OPEN, kernel)
        win = min(max(31, 4 * k) | 1, (min(h, w) // 2) | 1)
        noise = cv2.blur(np.where(ok, tophat, 0).astype(np.float32), (win, win))
        cover = cv2.blur(ok.astype(np.float32), (win, win))
        noise = noise / np.maximum(cover, 1e-3)
        cand = ((tophat > np.maximum(k_sigma * noise, floor)) & ok & ~taken).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(cand, connectivity=8)
        for lab in range(1, n):
            x0, y0, bw, bh, _area = (int(v) for v in stats[lab])
            if max(bw, bh) > k - 2:
                if j == 0:
                    big.append((x0, y0, bw, bh))
                continue
            mask = labels[y0 : y0 + bh, x0 : x0 + bw] == lab
            out.append((x0, y0, bw, bh, mask))
            taken[max(y0 - 2, 0) : y0 + bh + 2, max(x0 - 2, 0) : x0 + bw + 2] = True
    return out, big


def _grow(
    img: np.ndarray, invalid: np.ndarray, su0: int, sv0: int, seed: np.ndarray, limit_px: float
) -> tuple[int, int, np.ndarray, np.ndarray, float, float] | TargetRejection:
    """Grow a seed into its whole blob: the pixels above half its contrast connected to it.

    Returns ``(u0, v0, patch, blob mask uint8, background, contrast)`` of a window that holds
    the blob with a background ring, or the reason there is none.
    """
    h, w = img.shape
    sh, sw = seed.shape
    pad = 6 + int(0.5 * max(sh, sw))
    while True:
        u0, v0 = su0 - pad, sv0 - pad
        u1, v1 = su0 + sw + pad, sv0 + sh + pad
        centre = ((su0 + sw / 2.0), (sv0 + sh / 2.0))
        if u0 < 0 or v0 < 0 or u1 > w or v1 > h:
            return TargetRejection(centre, "touches the image border")
        if invalid[v0:v1, u0:u1].any():
            return TargetRejection(centre, "touches the undistorted image's empty corner")
        patch = img[v0:v1, u0:u1]
        inner = np.zeros(patch.shape, np.uint8)
        inner[pad : pad + sh, pad : pad + sw] = seed
        outside = ~cv2.dilate(inner, np.ones((9, 9), np.uint8)).astype(bool)
        bg = float(np.median(patch[outside]))
        c = float(np.percentile(patch[inner.astype(bool)], 90)) - bg
        half = ((patch - bg) > 0.5 * c).astype(np.uint8)
        _, lab = cv2.connectedComponents(half, connectivity=8)
        ids = np.unique(lab[(inner > 0) & (half > 0)])
        blob = np.isin(lab, ids[ids > 0]).astype(np.uint8)
        if not blob.any():
            return TargetRejection(centre, "no blob above half its contrast")
        edge = blob[0].any() or blob[-1].any() or blob[:, 0].any() or blob[:, -1].any()
        if not edge:
            ring = ~cv2.dilate(blob, np.ones((5, 5), np.uint8), iterations=2).astype(bool)
            if ring.sum() >= 8:
                bg = float(np.median(patch[ring]))
                c = float(np.percentile(patch[blob.astype(bool)], 90)) - bg
                return u0, v0, patch, blob, bg, c
        if 2 * pad + max(sh, sw) > limit_px:
            return TargetRejection(centre, "too large (no background around it)")
        pad *= 2


def find_targets(
    image: np.ndarray,
    kind: str,
    *,
    focal_px: float,
    size_m: tuple[float, float] = (0.3, 0.45),
    range_m: tuple[float, float] = (4.0, 80.0),
    polarity: str = "bright",
    min_contrast: float | None = None,
    k_sigma: float = 4.0,
    min_axis_ratio: float = 0.35,
    valid: np.ndarray | None = None,
) -> TargetDetections:
    """Find calibration targets (compact blobs brighter / darker than their surroundings).

    Parameters
    ----------
    image : an undistorted image (see :func:`contrast_image` for layouts per kind)
    kind : ``thermal``, ``hdr`` or ``color``
    focal_px : the undistorted image's focal length, pixels
    size_m : the target's smallest and largest apparent extent, metres (a 0.3 m bucket seen
        obliquely with its 0.3 m wall: 0.3 … 0.45)
    range_m : nearest and farthest distance of a target from the camera, metres
    polarity : ``bright`` (hot buckets, white paint) or ``dark``
    min_contrast : kelvin (thermal) or log ratio (visible); default :data:`MIN_CONTRAST`
    k_sigma : candidate threshold in multiples of the local mean top-hat (the noise)
    min_axis_ratio : smallest minor / major axis ratio (a flat mark seen at a low elevation
        is an ellipse: pass about the sine of the lowest elevation angle)
    valid : (H, W) bool, pixels with image content (the undistortion's empty corners False)

    Returns
    -------
    TargetDetections (sorted by decreasing contrast)

    Examples
    --------
    >>> import numpy as np
    >>> img = np.full((120, 160), 15.0, np.float32)
    >>> yy, xx = np.mgrid[:120, :160]
    >>> img[(xx - 60) ** 2 + (yy - 41) ** 2 <= 25] = 60.0
    >>> det = find_targets(img, "thermal", focal_px=100.0, size_m=(0.3, 0.45), range_m=(2, 20))
    >>> np.round(det.uv, 2).tolist(), np.round(det.contrast, 1).tolist()
    ([[60.0, 41.0]], [45.0])
    """
    if polarity not in ("bright", "dark"):
        raise InvalidInputError(f"polarity must be 'bright' or 'dark', got {polarity!r}")
    if not (0 < size_m[0] <= size_m[1]) or not (0 < range_m[0] < range_m[1]):
        raise InvalidInputError(
            f"size_m {size_m} and range_m {range_m} must be (smallest, largest) > 0 metres"
        )
    if not np.isfinite(focal_px) or focal_px <= 0:
        raise InvalidInputError(f"focal_px must be > 0 pixels, got {focal_px!r}")
    img = contrast_image(image, kind)
    if polarity == "dark":
        img = -img
    h, w = img.shape
    ok = np.isfinite(img) if valid is None else (np.asarray(valid, bool) & np.isfinite(img))
    if not ok.any():
        raise InvalidInputError("the image has no valid pixels")
    fill = float(np.median(img[ok]))
    img = np.where(ok, img, fill).astype(np.float32)
    min_c = MIN_CONTRAST[kind] if min_contrast is None else float(min_contrast)
    dmin, dmax = expected_diameter_px(focal_px, size_m, range_m)
    scale = min(1.0, max(_WORK_MAX_PX / dmax, _WORK_MIN_PX / max(dmin, 1e-6)))
    if scale < 1.0:
        ws, hs = max(round(w * scale), 8), max(round(h * scale), 8)
        small = cv2.resize(img, (ws, hs), interpolation=cv2.INTER_AREA)
        ok_small = cv2.resize(ok.astype(np.uint8), (ws, hs), interpolation=cv2.INTER_NEAREST) > 0
        sx, sy = w / ws, h / hs
    else:
        small, ok_small, sx, sy = img, ok, 1.0, 1.0
    comps, too_big = _candidates(small, ok_small, 1.3 * dmax * scale, k_sigma, 0.5 * min_c)
    invalid_full = ~ok
    uv, diam, contrast = [], [], []
    rejected = [
        TargetRejection(((x0 + bw / 2) * sx, (y0 + bh / 2) * sy),
                        f"too large ({max(bw * sx, bh * sy):.0f} px across)")
        for x0, y0, bw, bh in too_big
    ]  # fmt: skip
    lo_d, hi_d = 0.7 * dmin, 1.3 * dmax
    for x0, y0, bw, bh, comp_small in comps:
        # the seed at full resolution; the blob is grown from it at half its contrast
        su0, sv0 = int(np.floor(x0 * sx)), int(np.floor(y0 * sy))
        seed = cv2.resize(
            comp_small.astype(np.uint8),
            (max(round(bw * sx), 1), max(round(bh * sy), 1)),
            interpolation=cv2.INTER_NEAREST,
        )
        got = _grow(img, invalid_full, su0, sv0, seed, 3.0 * hi_d + 12)
        if isinstance(got, TargetRejection):
            rejected.append(got)
            continue
        u0, v0, patch, blob, bg, c = got
        v1, u1 = v0 + patch.shape[0], u0 + patch.shape[1]
        rough = ((u0 + u1 - 1) / 2.0, (v0 + v1 - 1) / 2.0)
        if c < min_c:
            rejected.append(TargetRejection(rough, f"contrast {c:.2f} < {min_c:g}"))
            continue
        grown = cv2.dilate(blob, np.ones((5, 5), np.uint8), iterations=1).astype(bool)
        cov = np.clip((patch - bg) / c, 0.0, 1.0) * grown
        area = float(cov.sum())
        vv, uu = np.mgrid[v0:v1, u0:u1]
        cu = float((cov * uu).sum() / area)
        cvv = float((cov * vv).sum() / area)
        d = float(np.sqrt(4.0 * area / np.pi))
        if d < lo_d:
            rejected.append(TargetRejection((cu, cvv), f"too small ({d:.1f} px < {lo_d:.1f} px)"))
            continue
        if d > hi_d:
            rejected.append(TargetRejection((cu, cvv), f"too large ({d:.1f} px > {hi_d:.1f} px)"))
            continue
        du, dv = uu - cu, vv - cvv
        cov2 = np.array(
            [[(cov * du * du).sum(), (cov * du * dv).sum()],
             [(cov * du * dv).sum(), (cov * dv * dv).sum()]]
        ) / area  # fmt: skip
        ev = np.linalg.eigvalsh(cov2)
        ratio = float(np.sqrt(max(ev[0], 0.0) / max(ev[1], 1e-12)))
        fill_ratio = area / (np.pi * 4.0 * np.sqrt(max(ev[0], 1e-12) * ev[1]))
        if ratio < min_axis_ratio:
            rejected.append(TargetRejection((cu, cvv), f"elongated (axis ratio {ratio:.2f})"))
            continue
        if d >= _FILL_MIN_PX and not 0.6 <= fill_ratio <= 1.3:
            rejected.append(
                TargetRejection((cu, cvv), f"not compact (fill {fill_ratio:.2f} of its ellipse)")
            )
            continue
        uv.append((cu, cvv))
        diam.append(d)
        contrast.append(c)
    order = np.argsort(-np.asarray(contrast, float), kind="stable")
    uv_a = np.asarray(uv, np.float64).reshape(-1, 2)[order]
    d_a = np.asarray(diam, np.float64)[order]
    keep: list[int] = []
    for i in range(len(uv_a)):  # two seeds grown into one blob: keep it once
        if all(np.hypot(*(uv_a[i] - uv_a[j])) > 0.5 * d_a[j] for j in keep):
            keep.append(i)
    return TargetDetections(
        uv_a[keep], d_a[keep], np.asarray(contrast, np.float64)[order][keep], tuple(rejected)
    )
