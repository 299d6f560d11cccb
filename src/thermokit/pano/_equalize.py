"""Radiometric equalisation: per-camera gain and offset from co-located overlap pixels.

Each camera ``k`` gets ``value' = gain_k · value + offset_k``. Pairs ``(a_p, b_p)`` of values
that two cameras record for the same panorama pixel (sampled on a grid inside every overlap,
bilinear in the source images) give the residuals ``gain_a a_p + offset_a − gain_b b_p −
offset_b``; they are minimised with a robust loss (``scipy.optimize.least_squares``,
``soft_l1`` with the residuals' MAD as scale), alternated with dropping pairs beyond 4σ, so
that parallax and objects seen by one camera only (extreme values with leverage) do not bias
the fit. The gauge is either one reference camera (gain 1, offset 0) or, by default, mean
gain 1 and an unchanged mean level of the overlap samples over each connected group of
present cameras. 8-bit frames are mapped through a per-camera LUT (``cv2.LUT``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from thermokit._errors import InvalidInputError
from thermokit.pano._compose import FrameInput
from thermokit.pano._stitcher import Stitcher

_EDGE_PX = 1.0  # pairs at least this far (source px) inside both images
_MIN_PAIRS = 20  # an overlap with fewer usable pairs is ignored
_ROBUST_ROUNDS = 5  # robust fits, each on the pairs within 4σ of the previous one


@dataclass(frozen=True)
class Equalization:
    """Per-camera gain/offset and how well the seams agree.

    Attributes
    ----------
    camera_ids : tuple of str, the rig's order.
    gains, offsets : (n,) float64 — ``value' = gain · value + offset`` (image units).
    seam_mad_before, seam_mad_after : mean absolute difference of co-located overlap
        pixels of neighbouring cameras, image units (AGC levels or °C); NaN without pairs.
    n_pairs : number of co-located pairs used.
    """

    camera_ids: tuple[str, ...]
    gains: np.ndarray
    offsets: np.ndarray
    seam_mad_before: float
    seam_mad_after: float
    n_pairs: int

    def as_dict(self) -> dict[str, tuple[float, float]]:
        """Camera id → (gain, offset)."""
        return {
            c: (float(g), float(o))
            for c, g, o in zip(self.camera_ids, self.gains, self.offsets, strict=True)
        }


class RadiometricEqualizer:
    """Make neighbouring cameras of a stitcher agree at the seams.

    A stage: ``equalizer(frames) -> frames`` fits on the frame set (optionally smoothed over
    time) and returns the corrected images, ready for :meth:`Stitcher.compose`.

    Parameters
    ----------
    stitcher : the stitcher whose overlaps define the pairs.
    reference : camera id kept at gain 1, offset 0 (default: mean gain 1 and the mean level
        of the overlap samples unchanged).
    max_pairs_per_overlap : grid-subsampled pairs per overlap strip.
    smoothing : in [0, 1): exponential smoothing of gains/offsets between calls
        (0 = fit every frame set independently).

    Raises
    ------
    InvalidInputError
        Unknown reference camera, bad parameters.
    """

    def __init__(
        self,
        stitcher: Stitcher,
        *,
        reference: str | None = None,
        max_pairs_per_overlap: int = 1500,
        smoothing: float = 0.0,
    ) -> None:
        if not isinstance(stitcher, Stitcher):
            raise InvalidInputError(
                f"stitcher must be a thermokit.pano.Stitcher, got {type(stitcher).__name__}"
            )
        if reference is not None and reference not in stitcher.names:
            raise InvalidInputError(
                f"reference camera {reference!r} is not in the rig ({', '.join(stitcher.names)})"
            )
        if int(max_pairs_per_overlap) < _MIN_PAIRS:
            raise InvalidInputError(f"max_pairs_per_overlap must be >= {_MIN_PAIRS}")
        if not 0.0 <= float(smoothing) < 1.0:
            raise InvalidInputError(f"smoothing must be in [0, 1), got {smoothing}")
        self.stitcher = stitcher
        self.reference = reference
        self.smoothing = float(smoothing)
        self._state: Equalization | None = None
        self._build_pairs(int(max_pairs_per_overlap))

    def _build_pairs(self, max_pairs: int) -> None:
        st = self.stitcher
        n = len(st.names)
        maps = [st.maps(name) for name in st.names]
        dist = st._dist  # feather distance in source px, 0 where invalid
        pair_a: list[np.ndarray] = []
        pair_b: list[np.ndarray] = []
        coords: list[list[np.ndarray]] = [[] for _ in range(n)]
        counts = [0] * n
        index_a: list[np.ndarray] = []
        index_b: list[np.ndarray] = []
        for strip in st._strips:
            cams = strip.cams
            for i in range(len(cams)):
                for j in range(i + 1, len(cams)):
                    a, b = cams[i], cams[j]
                    sl = np.s_[:, strip.c0 : strip.c1]
                    both = (dist[a][sl] >= _EDGE_PX) & (dist[b][sl] >= _EDGE_PX)
                    rows, cols = np.nonzero(both)
                    if len(rows) < _MIN_PAIRS:
                        continue
                    step = max(1, int(np.ceil(len(rows) / max_pairs)))
                    rows, cols = rows[::step], cols[::step] + strip.c0
                    for k, lst_idx in ((a, index_a), (b, index_b)):
                        xy = np.stack([maps[k][0][rows, cols], maps[k][1][rows, cols]], 1)
                        coords[k].append(xy)
                        lst_idx.append(np.arange(counts[k], counts[k] + len(rows)))
                        counts[k] += len(rows)
                    pair_a.append(np.full(len(rows), a))
                    pair_b.append(np.full(len(rows), b))
        if not pair_a:
            raise InvalidInputError(
                "the stitcher's cameras have no overlap: radiometric equalisation needs "
                "overlapping neighbours"
            )
        self._pair_cam_a = np.concatenate(pair_a)
        self._pair_cam_b = np.concatenate(pair_b)
        self._pair_idx_a = np.concatenate(index_a)
        self._pair_idx_b = np.concatenate(index_b)
        self._sample_maps: list[np.ndarray | None] = []
        for k in range(n):
            if coords[k]:
                xy = np.concatenate(coords[k]).astype(np.float32)
                self._sample_maps.append(xy.reshape(1, -1, 2))
            else:
                self._sample_maps.append(None)

    # -- sampling ------------------------------------------------------------------------
    def _pairs(self, images: list[np.ndarray | None]) -> tuple[np.ndarray, ...]:
        """Values (a, b) and cameras (ka, kb) of the usable co-located pairs."""
        samples: list[np.ndarray | None] = []
        for k, img in enumerate(images):
            m = self._sample_maps[k]
            if img is None or m is None:
                samples.append(None)
                continue
            sampled = cv2.remap(
                img.astype(np.float32, copy=False), m, None, cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )  # fmt: skip
            samples.append(sampled.reshape(-1).astype(np.float64))
        ka, kb = self._pair_cam_a, self._pair_cam_b
        use = np.array(
            [samples[a] is not None and samples[b] is not None for a, b in zip(ka, kb, strict=True)]
        )
        if not use.any():
            return (np.zeros(0),) * 2 + (np.zeros(0, int),) * 2
        a_vals = np.zeros(len(ka))
        b_vals = np.zeros(len(ka))
        for k, vals in enumerate(samples):
            if vals is None:
                continue
            sel_a = use & (ka == k)
            a_vals[sel_a] = vals[self._pair_idx_a[sel_a]]
            sel_b = use & (kb == k)
            b_vals[sel_b] = vals[self._pair_idx_b[sel_b]]
        dtype = next(img.dtype for img in images if img is not None)
        if dtype.kind in "ui":  # saturated levels carry no affine information
            top = float(np.iinfo(dtype).max)
            use &= (a_vals > 0) & (a_vals < top) & (b_vals > 0) & (b_vals < top)
        return a_vals[use], b_vals[use], ka[use], kb[use]

    # -- fitting -------------------------------------------------------------------------
    def fit(self, frames: FrameInput) -> Equalization:
        """Estimate gains/offsets on one frame set (no smoothing, no state change).

        Returns
        -------
        Equalization; cameras that are missing or share no usable overlap keep gain 1,
        offset 0.
        """
        images, _, _ = self.stitcher._images(frames)
        n = len(images)
        a, b, ka, kb = self._pairs(images)
        gains, offsets = np.ones(n), np.zeros(n)
        ids = self.stitcher.names
        if len(a) < _MIN_PAIRS:
            mad = float(np.mean(np.abs(a - b))) if len(a) else float("nan")
            return Equalization(ids, gains, offsets, mad, mad, len(a))
        # connected groups of cameras linked by pairs
        parent = list(range(n))

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for i, j in set(zip(ka.tolist(), kb.tolist(), strict=True)):
            parent[find(i)] = find(j)
        linked = sorted(set(ka.tolist()) | set(kb.tolist()))
        groups: dict[int, list[int]] = {}
        for k in linked:
            groups.setdefault(find(k), []).append(k)
        # one camera per group is the reference (gain 1, offset 0); the rest are unknowns
        refs = {}
        for root, members in groups.items():
            ref = self.reference
            ref_k = ids.index(ref) if ref is not None else None
            refs[root] = ref_k if ref_k in members else members[0]
        # work on normalised values (v − mean) / std so gains and offsets are commensurate
        centre = float(np.mean(np.concatenate([a, b])))
        spread = float(np.std(np.concatenate([a, b]))) or 1.0
        a_raw, b_raw = a, b
        a, b = (a - centre) / spread, (b - centre) / spread
        unknown = [k for k in linked if k not in refs.values()]
        col = {k: i for i, k in enumerate(unknown)}
        nu = len(unknown)
        m = len(a)
        rows = np.arange(m)
        jac = np.zeros((m, 2 * nu))
        const = np.zeros(m)
        for k in linked:
            sel_a, sel_b = ka == k, kb == k
            if k in col:
                jac[rows[sel_a], col[k]] = a[sel_a]
                jac[rows[sel_a], nu + col[k]] = 1.0
                jac[rows[sel_b], col[k]] = -b[sel_b]
                jac[rows[sel_b], nu + col[k]] = -1.0
            else:  # reference: gain 1, offset 0
                const[sel_a] += a[sel_a]
                const[sel_b] -= b[sel_b]
        x: np.ndarray = np.zeros(0)
        if nu:
            x, *_ = np.linalg.lstsq(jac, -const, rcond=None)
            keep = np.ones(m, dtype=bool)
            for _ in range(_ROBUST_ROUNDS):
                # robust fit (soft L1) on the kept pairs, then pairs beyond 4σ (MAD) of the
                # fit are dropped: extreme values (a warm object in one view) have leverage
                # that even a robust loss does not remove
                jk, ck = jac[keep], const[keep]
                resid = jk @ x + ck
                scale = max(1.4826 * float(np.median(np.abs(resid - np.median(resid)))), 1e-9)
                x = least_squares(
                    lambda v, jk=jk, ck=ck: jk @ v + ck,
                    x,
                    jac=lambda v, jk=jk: jk,
                    loss="soft_l1",
                    f_scale=scale,
                    method="trf",
                    x_scale="jac",
                ).x
                resid = jac @ x + const
                sigma = 1.4826 * float(np.median(np.abs(resid[keep] - np.median(resid[keep]))))
                new_keep = np.abs(resid - np.median(resid[keep])) <= 4 * max(sigma, 1e-9)
                if new_keep.sum() < _MIN_PAIRS or np.array_equal(new_keep, keep):
                    break
                keep = new_keep
        for k, i in col.items():
            gains[k], offsets[k] = x[i], x[nu + i]
        # back to image units: g·(v − c)/s + o' in normalised units ↔ g·v + (c + s·o' − g·c)
        offsets = np.where(
            np.isin(np.arange(n), linked), centre + spread * offsets - gains * centre, 0.0
        )
        a, b = a_raw, b_raw
        if self.reference is None or ids.index(self.reference) not in linked:
            # re-gauge each group to mean gain 1 and an unchanged mean level of its overlap
            # samples (a common affine map of all the group's corrected images keeps them
            # in agreement)
            for members in groups.values():
                if self.reference is not None and ids.index(self.reference) in members:
                    continue
                alpha = 1.0 / float(np.mean(gains[members]))
                in_a, in_b = np.isin(ka, members), np.isin(kb, members)
                raw = np.concatenate([a[in_a], b[in_b]])
                fixed = np.concatenate(
                    [gains[ka[in_a]] * a[in_a] + offsets[ka[in_a]],
                     gains[kb[in_b]] * b[in_b] + offsets[kb[in_b]]]
                )  # fmt: skip
                beta = float(np.mean(raw)) - alpha * float(np.mean(fixed))
                gains[members] *= alpha
                offsets[members] = alpha * offsets[members] + beta
        before = float(np.mean(np.abs(a - b)))
        after = float(np.mean(np.abs(gains[ka] * a + offsets[ka] - gains[kb] * b - offsets[kb])))
        return Equalization(ids, gains.copy(), offsets.copy(), before, after, m)

    # -- applying ------------------------------------------------------------------------
    def apply(self, frames: FrameInput, equalization: Equalization) -> dict[str, np.ndarray | None]:
        """Corrected images (same dtype; integer images rounded and clipped) keyed by camera."""
        images, _, _ = self.stitcher._images(frames)
        out: dict[str, np.ndarray | None] = {}
        for name, img, g, o in zip(
            self.stitcher.names, images, equalization.gains, equalization.offsets, strict=True
        ):
            if img is None:
                out[name] = None
            elif img.dtype == np.uint8:
                lut = np.clip(np.rint(g * np.arange(256) + o), 0, 255).astype(np.uint8)
                out[name] = cv2.LUT(img, lut)
            elif img.dtype == np.uint16:
                val = np.rint(img.astype(np.float64) * g + o)
                out[name] = np.clip(val, 0, np.iinfo(np.uint16).max).astype(np.uint16)
            else:
                out[name] = (img * np.float32(g) + np.float32(o)).astype(np.float32)
        return out

    def __call__(self, frames: FrameInput) -> dict[str, np.ndarray | None]:
        """Fit (smoothed over calls when ``smoothing > 0``) and apply."""
        eq = self.fit(frames)
        if self._state is not None and self.smoothing > 0:
            s = self.smoothing
            eq = Equalization(
                eq.camera_ids,
                s * self._state.gains + (1 - s) * eq.gains,
                s * self._state.offsets + (1 - s) * eq.offsets,
                eq.seam_mad_before,
                eq.seam_mad_after,
                eq.n_pairs,
            )
        self._state = eq
        return self.apply(frames, eq)

    @property
    def last(self) -> Equalization | None:
        """The equalisation applied by the last call (None before the first)."""
        return self._state

    def seam_difference(self, frames: FrameInput) -> float:
        """Mean absolute difference of co-located overlap pixels (image units; NaN if none)."""
        images, _, _ = self.stitcher._images(frames)
        a, b, _, _ = self._pairs(images)
        return float(np.mean(np.abs(a - b))) if len(a) else float("nan")
