"""MOTChallenge metrics (HOTA, CLEAR MOT, identity) through ``trackeval``'s metric classes."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Collection, Iterable, Mapping, Sequence
from os import PathLike
from typing import Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.detect import Detections, read_mot_report
from thermokit.track._iou import iou_matrix

IgnoreRegions = Mapping[int, Detections | np.ndarray] | Iterable[tuple[int, Sequence[float]]]
_EPS = float(np.finfo(float).eps)
_REMOVAL_KEYS = (
    "pred_removed_zero_marked",
    "pred_removed_class",
    "pred_removed_dontcare",
    "gt_ignored_zero_marked",
    "gt_ignored_class",
)


def read_ignore_regions(path: str | PathLike[str]) -> dict[int, np.ndarray]:
    """Read a DontCare box file (MOTChallenge format, ``frame, id, x, y, w, h, conf, ...``).

    Every line must be usable: a skipped line would silently turn a region into false
    positives, so any malformed line is an error.

    Parameters
    ----------
    path : path-like
        Text file in MOTChallenge format; the id and conf columns are not used.

    Returns
    -------
    dict[int, numpy.ndarray]
        1-based frame -> (K, 4) float64 ``xyxy`` regions.

    Raises
    ------
    ThermokitIOError
        The file is missing, unreadable or has no usable line.
    InvalidInputError
        Some lines are malformed (the message names them).
    """
    frames, report = read_mot_report(path)
    if report.skipped:
        raise InvalidInputError(
            f"ignore-region file {report}: {'; '.join(report.examples)} "
            "(expected 'frame, id, x, y, w, h, conf' per line, 1-based frames, w, h > 0)"
        )
    return {f: d.xyxy.astype(np.float64) for f, d in frames.items()}


def evaluate_mot(
    gt: Mapping[int, Detections],
    pred: Mapping[int, Detections],
    *,
    num_frames: int | None = None,
    threshold: float = 0.5,
    zero_marked: Literal["ignore", "drop"] = "ignore",
    classes: Collection[int] | None = None,
    ignore_regions: IgnoreRegions | None = None,
) -> dict[str, float | int]:
    """HOTA, MOTA, MOTP, IDF1, ID switches, FP and FN of a tracking result.

    Built the way the MOTChallenge devkit (``trackeval.datasets.MotChallenge2DBox``) prepares
    a sequence: frames 1..``num_frames``, similarity = box IoU, ids relabelled contiguously,
    and per frame:

    1. predictions are matched to *all* ground-truth rows of the frame (Hungarian on IoU,
       pairs with IoU >= 0.5); a prediction matched to a row that is not a target is
       removed. Non-targets are rows of a class outside ``classes`` whatever their conf (the
       devkit's MOT16+ distractor rule) and, with ``zero_marked="ignore"``, rows with
       ``confidence == 0``;
    2. a prediction matched to no ground-truth row whose box lies at least half inside a
       DontCare region of the frame (intersection >= 50 % of the *prediction's* area, the
       devkit's crowd-ignore rule) is removed;
    3. only target rows (``confidence != 0``, class in ``classes``) are kept as ground truth.

    The metrics are ``trackeval.metrics.HOTA``, ``CLEAR`` and ``Identity`` run on that data.
    Without conf-0 rows, ``classes`` and regions (every MOT15 sequence but PETS09-S2L1) the
    numbers are the devkit's MOT15 ones; ``zero_marked="drop"`` reproduces trackeval's MOT15
    path on any file (conf-0 rows dropped, predictions on them counted as FP), and with
    ``classes=[1]`` its MOT17 path when every non-pedestrian class in the file is a devkit
    distractor (2, 7, 8, 12; the devkit counts predictions on e.g. cars as FP).

    Parameters
    ----------
    gt : Mapping[int, Detections]
        1-based frame -> ground truth (``tracker_id`` = object id, ``confidence`` 1 / 0).
    pred : Mapping[int, Detections]
        1-based frame -> tracker output (``tracker_id`` >= 0; rows with -1 are rejected).
    num_frames : int, optional
        Sequence length; default the last frame present in ``gt`` or ``pred``.
    threshold : float
        IoU for a CLEAR / identity match (devkit: 0.5). HOTA averages over 0.05..0.95.
    zero_marked : {"ignore", "drop"}
        Conf-0 ground truth: an ignore region that also removes the prediction matched to it
        (default), or only dropped (trackeval's MOT15 path, predictions on it are FP).
    classes : Collection[int], optional
        Ground-truth class ids (``gt[f].class_id``, MOT16+ column 8) that are targets; other
        classes are distractors. Default: no class filter (MOT15 has no class column).
    ignore_regions : Mapping[int, Detections | ndarray] or iterable of (frame, xyxy), optional
        DontCare regions per 1-based frame: Detections or (K, 4) xyxy arrays per frame (what
        :func:`read_ignore_regions` returns), or ``(frame, [x1, y1, x2, y2])`` pairs.

    Returns
    -------
    dict
        ``HOTA, DetA, AssA, MOTA, MOTP, IDF1, IDP, IDR, Recall, Precision`` in percent;
        ``IDSW, FP, FN, TP, MT, PT, ML, Frag, num_frames, num_gt_ids, num_gt_dets,
        num_pred_ids, num_pred_dets`` as counts (after the removals); ``pred_removed``
        (= ``pred_removed_zero_marked + pred_removed_class + pred_removed_dontcare``) and
        ``gt_ignored`` (= ``gt_ignored_zero_marked + gt_ignored_class``).

    Raises
    ------
    ThermokitError
        ``trackeval`` is not installed.
    InvalidInputError
        Bad frame numbers, untracked predictions, an id twice in one frame, bad ignore
        regions, or ``classes`` while no ground-truth row has a class id >= 1.
    """
    try:
        from trackeval.metrics import CLEAR, HOTA, Identity
    except ImportError as exc:  # pragma: no cover - trackeval is a dev dependency
        raise ThermokitError(
            "evaluate_mot needs trackeval: pip install --no-deps trackeval==1.3.0 plus "
            "tabulate (see requirements/no-deps.txt)"
        ) from exc
    if not 0.0 < threshold <= 1.0:
        raise InvalidInputError(f"threshold must be in (0, 1], got {threshold}")
    if zero_marked not in ("ignore", "drop"):
        raise InvalidInputError(f"zero_marked must be 'ignore' or 'drop', got {zero_marked!r}")
    targets = None if classes is None else np.array(sorted({int(c) for c in classes}), np.int64)
    if targets is not None and not any(np.any(d.class_id >= 1) for d in gt.values()):
        raise InvalidInputError(
            "classes= needs ground-truth class ids (MOT16+ column 8, read with "
            "class_column=True); no row has a class id >= 1"
        )
    regions = _region_boxes(ignore_regions)
    for name, frames in (("gt", gt), ("pred", pred)):
        for f, d in frames.items():
            if int(f) != f or f < 1:
                raise InvalidInputError(f"{name} frame numbers are integers >= 1, got {f!r}")
            if not isinstance(d, Detections):
                raise InvalidInputError(f"{name}[{f}] must be Detections, got {type(d)}")
    last = max([*gt, *pred], default=0)
    t_count = int(last if num_frames is None else num_frames)
    if t_count < last:
        raise InvalidInputError(f"num_frames = {t_count} but frames up to {last} are present")

    data, removed = _sequence_data(gt, pred, t_count, zero_marked == "ignore", targets, regions)
    quiet = {"PRINT_CONFIG": False, "THRESHOLD": float(threshold)}
    with contextlib.redirect_stdout(io.StringIO()):
        hota = HOTA().eval_sequence(data)
        clear = CLEAR(quiet).eval_sequence(data)
        ident = Identity(quiet).eval_sequence(data)
    pct = 100.0
    return {
        "HOTA": float(np.mean(hota["HOTA"])) * pct,
        "DetA": float(np.mean(hota["DetA"])) * pct,
        "AssA": float(np.mean(hota["AssA"])) * pct,
        "MOTA": float(clear["MOTA"]) * pct,
        "MOTP": float(clear["MOTP"]) * pct,
        "IDF1": float(ident["IDF1"]) * pct,
        "IDP": float(ident["IDP"]) * pct,
        "IDR": float(ident["IDR"]) * pct,
        "Recall": float(clear["CLR_Re"]) * pct,
        "Precision": float(clear["CLR_Pr"]) * pct,
        "IDSW": int(clear["IDSW"]),
        "FP": int(clear["CLR_FP"]),
        "FN": int(clear["CLR_FN"]),
        "TP": int(clear["CLR_TP"]),
        "MT": int(clear["MT"]),
        "PT": int(clear["PT"]),
        "ML": int(clear["ML"]),
        "Frag": int(clear["Frag"]),
        "num_frames": t_count,
        "num_gt_ids": int(data["num_gt_ids"]),
        "num_gt_dets": int(data["num_gt_dets"]),
        "num_pred_ids": int(data["num_tracker_ids"]),
        "num_pred_dets": int(data["num_tracker_dets"]),
        "pred_removed": sum(v for k, v in removed.items() if k.startswith("pred_")),
        "gt_ignored": sum(v for k, v in removed.items() if k.startswith("gt_")),
        **removed,
    }


def _region_boxes(regions: IgnoreRegions | None) -> dict[int, np.ndarray]:
    """DontCare regions as 1-based frame -> (K, 4) float64 xyxy, validated."""
    out: dict[int, list[np.ndarray]] = {}
    if regions is None:
        return {}
    if isinstance(regions, Mapping):
        items: Iterable = ((f, box) for f, d in regions.items() for box in _as_boxes(f, d))
    else:
        items = regions
    for item in items:
        try:
            frame, box = item
            arr = np.asarray(box, dtype=np.float64).reshape(4)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"ignore region {item!r} is not (frame, [x1, y1, x2, y2])"
            ) from exc
        if int(frame) != frame or frame < 1:
            raise InvalidInputError(f"ignore region frame must be an integer >= 1, got {frame!r}")
        if not np.all(np.isfinite(arr)) or arr[2] <= arr[0] or arr[3] <= arr[1]:
            raise InvalidInputError(
                f"ignore region box must be finite with x2 > x1, y2 > y1: {box}"
            )
        out.setdefault(int(frame), []).append(arr)
    return {f: np.stack(b) for f, b in out.items()}


def _as_boxes(frame: int, d: object) -> np.ndarray:
    """The xyxy rows of one frame's regions given as Detections or a (K, 4) array."""
    if isinstance(d, Detections):
        return d.xyxy.astype(np.float64)
    arr = np.asarray(d, dtype=np.float64) if isinstance(d, np.ndarray | list) else None
    if arr is None or arr.ndim != 2 or arr.shape[1] != 4:
        raise InvalidInputError(
            f"ignore_regions[{frame}] must be Detections or an (K, 4) xyxy array, got {d!r}"
        )
    return arr


def _inside_fraction(boxes: np.ndarray, regions: np.ndarray) -> np.ndarray:
    """(N, K) intersection area / area of each box (intersection over the box's own area)."""
    x1 = np.maximum(boxes[:, None, 0], regions[None, :, 0])
    y1 = np.maximum(boxes[:, None, 1], regions[None, :, 1])
    x2 = np.minimum(boxes[:, None, 2], regions[None, :, 2])
    y2 = np.minimum(boxes[:, None, 3], regions[None, :, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    return inter / np.maximum(area, _EPS)[:, None]


def _sequence_data(
    gt: Mapping[int, Detections],
    pred: Mapping[int, Detections],
    t_count: int,
    ignore_zero_marked: bool,
    targets: np.ndarray | None,
    regions: Mapping[int, np.ndarray],
) -> tuple[dict, dict[str, int]]:
    """Per-sequence data in trackeval's format (what ``get_preprocessed_seq_data`` returns)."""
    empty = Detections.empty()
    removed = dict.fromkeys(_REMOVAL_KEYS, 0)
    gt_ids, tr_ids, sims = [], [], []
    for t in range(1, t_count + 1):
        g_all = gt.get(t, empty)
        p = pred.get(t, empty)
        if np.any(p.tracker_id < 0):
            raise InvalidInputError(
                f"pred frame {t} has detections without a track id (-1): pass tracker output"
            )
        for name, ids in (("gt", g_all.tracker_id), ("pred", p.tracker_id)):
            if len(np.unique(ids)) != len(ids):
                raise InvalidInputError(f"{name} frame {t} has the same id twice")
        zero = g_all.confidence == 0
        off_class = (
            np.zeros(len(g_all), bool) if targets is None else ~np.isin(g_all.class_id, targets)
        )
        # devkit: a row of a distractor class is one whatever its conf; a conf-0 row of a
        # target class is an ignore region with "ignore", only dropped with "drop"
        zero_target = zero & ~off_class
        removable = off_class | zero_target if ignore_zero_marked else off_class
        g_box, p_box = g_all.xyxy.astype(np.float64), p.xyxy.astype(np.float64)
        region = regions.get(t)
        drop = np.zeros(len(p), bool)
        if len(p) and len(g_all) and (removable.any() or region is not None):
            # devkit step 2: Hungarian on IoU >= 0.5 against every gt row of the frame
            score = iou_matrix(g_box, p_box, None)
            score[score < 0.5 - _EPS] = 0.0
            rows, cols = linear_sum_assignment(-score)
            ok = score[rows, cols] > _EPS
            rows, cols = rows[ok], cols[ok]
            matched = np.zeros(len(p), bool)
            matched[cols] = True
            removed["pred_removed_zero_marked"] += int(np.sum(removable[rows] & ~off_class[rows]))
            removed["pred_removed_class"] += int(np.sum(off_class[rows]))
            drop[cols[removable[rows]]] = True
        else:
            matched = np.zeros(len(p), bool)
        if region is not None and len(p):
            # devkit step 3: unmatched predictions at least half inside a DontCare region
            inside = np.any(_inside_fraction(p_box, region) >= 0.5 - _EPS, axis=1)
            dontcare = inside & ~matched
            removed["pred_removed_dontcare"] += int(np.sum(dontcare))
            drop |= dontcare
        keep_gt = ~zero & ~off_class
        removed["gt_ignored_zero_marked"] += int(np.sum(zero_target))
        removed["gt_ignored_class"] += int(np.sum(off_class))
        g, p = g_all[keep_gt], p[~drop]
        gt_ids.append(g.tracker_id)
        tr_ids.append(p.tracker_id)
        sims.append(iou_matrix(g.xyxy.astype(np.float64), p.xyxy.astype(np.float64), None))
    gt_ids, n_gt = _relabel(gt_ids)
    tr_ids, n_tr = _relabel(tr_ids)
    return {
        "num_timesteps": t_count,
        "gt_ids": gt_ids,
        "tracker_ids": tr_ids,
        "similarity_scores": sims,
        "num_gt_ids": n_gt,
        "num_tracker_ids": n_tr,
        "num_gt_dets": int(sum(len(i) for i in gt_ids)),
        "num_tracker_dets": int(sum(len(i) for i in tr_ids)),
        "seq": "thermokit",
    }, removed


def _relabel(ids: list[np.ndarray]) -> tuple[list[np.ndarray], int]:
    """Map ids to 0..K-1 (trackeval indexes its count arrays with them)."""
    all_ids = np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
    return [np.searchsorted(all_ids, i).astype(int) for i in ids], len(all_ids)
