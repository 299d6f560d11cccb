"""The ``Detections`` currency: boxes in pixels with parallel per-detection arrays."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from thermokit._check import check_array
from thermokit._errors import InvalidInputError

# The default ``data``: read-only, so sharing it between instances is safe.
_NO_DATA: Mapping[str, np.ndarray] = MappingProxyType({})


@dataclass(frozen=True, eq=False, init=False)
class Detections:
    """N detections in one image, as parallel arrays.

    Parameters
    ----------
    xyxy : (N, 4) float32, pixels
        ``x1, y1, x2, y2`` box corners (``uv`` convention: x = column, origin at the centre of
        the top-left pixel, so a blob covering columns ``a..b`` spans ``a - 0.5 .. b + 0.5``).
        ``x2 >= x1`` and ``y2 >= y1``. On a 360° panorama of width W, ``x1`` lies in
        ``[-0.5, W - 0.5)`` and ``x2`` may exceed the right edge: the box then continues from
        column 0 (it wraps).
    confidence : (N,) float32, optional
        Detector score in [0, 1] by convention; defaults to ones.
    class_id : (N,) int64, optional
        Class index; defaults to zeros.
    tracker_id : (N,) int64, optional
        Track identity, ``-1`` = not tracked; defaults to ``-1``.
    data : dict[str, (N, ...) array], optional
        Extra per-detection arrays, e.g. ``temperature_max_c`` (N,) float32 °C or
        ``ground_xy_m`` (N, 2) float64 metres.

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite boxes or scores, ``x2 < x1`` / ``y2 < y1``, or a ``data``
        array whose first dimension is not N.
    """

    # The optional arguments are filled in by ``__init__``: once built, every field is set.
    xyxy: np.ndarray
    confidence: np.ndarray
    class_id: np.ndarray
    tracker_id: np.ndarray
    data: dict[str, np.ndarray]

    def __init__(
        self,
        xyxy: np.ndarray,
        confidence: np.ndarray | None = None,
        class_id: np.ndarray | None = None,
        tracker_id: np.ndarray | None = None,
        data: Mapping[str, np.ndarray] = _NO_DATA,
    ) -> None:
        xyxy = check_array(xyxy, "xyxy", (None, 4), dtype=np.float32)
        n = xyxy.shape[0]
        if np.any(xyxy[:, 2] < xyxy[:, 0]) or np.any(xyxy[:, 3] < xyxy[:, 1]):
            bad = int(np.count_nonzero((xyxy[:, 2] < xyxy[:, 0]) | (xyxy[:, 3] < xyxy[:, 1])))
            raise InvalidInputError(
                f"xyxy has {bad} box(es) with x2 < x1 or y2 < y1: boxes are (x1, y1, x2, y2), "
                "not (x, y, w, h)"
            )
        conf = (
            np.ones(n, np.float32)
            if confidence is None
            else check_array(confidence, "confidence", (n,), dtype=np.float32)
        )
        cls = np.zeros(n, np.int64) if class_id is None else _int_array(class_id, "class_id", n)
        tid = (
            np.full(n, -1, np.int64)
            if tracker_id is None
            else _int_array(tracker_id, "tracker_id", n)
        )
        if not isinstance(data, Mapping):
            raise InvalidInputError(f"data must be a dict of arrays, got {type(data)}")
        columns: dict[str, np.ndarray] = {}
        for key, value in data.items():
            arr = np.asarray(value)
            if arr.ndim == 0 or arr.shape[0] != n:
                raise InvalidInputError(
                    f"data[{key!r}] must have shape (N, ...) with N = {n}, got {arr.shape}"
                )
            columns[str(key)] = arr
        object.__setattr__(self, "xyxy", xyxy)
        object.__setattr__(self, "confidence", conf)
        object.__setattr__(self, "class_id", cls)
        object.__setattr__(self, "tracker_id", tid)
        object.__setattr__(self, "data", columns)

    @classmethod
    def _trusted(
        cls,
        xyxy: np.ndarray,
        confidence: np.ndarray,
        class_id: np.ndarray,
        tracker_id: np.ndarray,
        data: dict[str, np.ndarray],
    ) -> Detections:
        """Build without validation (internal: arrays already have the right shape/dtype)."""
        obj = object.__new__(cls)
        object.__setattr__(obj, "xyxy", xyxy)
        object.__setattr__(obj, "confidence", confidence)
        object.__setattr__(obj, "class_id", class_id)
        object.__setattr__(obj, "tracker_id", tracker_id)
        object.__setattr__(obj, "data", data)
        return obj

    @classmethod
    def empty(
        cls, data_keys: Mapping[str, tuple[tuple[int, ...], np.dtype]] | None = None
    ) -> Detections:
        """No detections; ``data_keys`` maps key -> (trailing shape, dtype) for empty columns."""
        data = {}
        for key, (shape, dtype) in (data_keys or {}).items():
            data[key] = np.zeros((0, *shape), dtype)
        return cls._trusted(
            np.zeros((0, 4), np.float32),
            np.zeros(0, np.float32),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
            data,
        )

    @classmethod
    def merge(cls, items: Sequence[Detections]) -> Detections:
        """Concatenate several Detections (all must carry the same ``data`` keys)."""
        items = [d for d in items]
        if not items:
            return cls.empty()
        keys = set(items[0].data)
        for d in items[1:]:
            if set(d.data) != keys:
                raise InvalidInputError(
                    f"cannot merge Detections with different data keys: {sorted(keys)} vs "
                    f"{sorted(d.data)}; drop or add the missing keys first"
                )
        return cls._trusted(
            np.concatenate([d.xyxy for d in items]),
            np.concatenate([d.confidence for d in items]),
            np.concatenate([d.class_id for d in items]),
            np.concatenate([d.tracker_id for d in items]),
            {k: np.concatenate([d.data[k] for d in items]) for k in items[0].data},
        )

    def __len__(self) -> int:
        return int(self.xyxy.shape[0])

    def __getitem__(self, index: np.ndarray | Sequence[int] | slice | int) -> Detections:
        """Select by boolean mask (N,), integer index array, slice or a single integer."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        if not isinstance(index, slice):
            index = np.asarray(index)
            if index.dtype == bool:
                if index.shape != (len(self),):
                    raise InvalidInputError(
                        f"boolean mask must have shape ({len(self)},), got {index.shape}"
                    )
            elif index.size == 0:
                index = index.astype(np.intp)
            elif index.dtype.kind not in "iu":
                raise InvalidInputError(
                    f"index must be a boolean mask, integer indices or a slice, got {index.dtype}"
                )
        try:
            return Detections._trusted(
                self.xyxy[index],
                self.confidence[index],
                self.class_id[index],
                self.tracker_id[index],
                {k: v[index] for k, v in self.data.items()},
            )
        except IndexError as exc:
            raise InvalidInputError(f"index out of range for {len(self)} detections") from exc

    def with_tracker_id(self, tracker_id: np.ndarray) -> Detections:
        """A copy with ``tracker_id`` replaced: (N,) int."""
        return Detections._trusted(
            self.xyxy,
            self.confidence,
            self.class_id,
            _int_array(tracker_id, "tracker_id", len(self)),
            self.data,
        )

    @property
    def xywh(self) -> np.ndarray:
        """(N, 4) float32, pixels: top-left x, y, width, height (MOTChallenge layout)."""
        out = self.xyxy.copy()
        out[:, 2:] -= out[:, :2]
        return out

    def __repr__(self) -> str:
        return f"Detections(n={len(self)}, data={sorted(self.data)})"


def _int_array(value: object, name: str, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != (n,):
        raise InvalidInputError(f"{name} must have shape ({n},), got {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise InvalidInputError(f"{name} must hold integers, got non-integer values")
    elif arr.dtype.kind not in "iub" and n > 0:
        raise InvalidInputError(f"{name} must hold integers, got dtype {arr.dtype}")
    return arr.astype(np.int64)
