"""MOTChallenge metrics (HOTA, CLEAR MOT, identity) through ``trackeval``'s metric classes."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Mapping

import numpy as np

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.detect import Detections
from thermokit.track._iou import iou_matrix


def evaluate_mot(
    gt: Mapping[int, Detections],
    pred: Mapping[int, Detections],
    *,
    num_frames: int | None = None,
    threshold: float = 0.5,
) -> dict[str, float | int]:
    """HOTA, MOTA, MOTP, IDF1, ID switches, FP and FN of a tracking result.

    Built the way the MOTChallenge devkit (``trackeval.datasets.MotChallenge2DBox`` with
    ``BENCHMARK="MOT15"``) prepares a sequence: frames 1..``num_frames``, similarity = box IoU,
    ground-truth rows with ``confidence == 0`` (zero-marked: "ignore") removed, ids relabelled
    contiguously; no class filtering and no distractor matching (MOT15 ground truth has no
    classes; for MOT16+ files, filter distractor classes before calling). The metrics are
    ``trackeval.metrics.HOTA``, ``CLEAR`` and ``Identity`` run on that data.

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

    Returns
    -------
    dict
        ``HOTA, DetA, AssA, MOTA, MOTP, IDF1, IDP, IDR, Recall, Precision`` in percent;
        ``IDSW, FP, FN, TP, MT, PT, ML, Frag, num_frames, num_gt_ids, num_gt_dets,
        num_pred_ids, num_pred_dets`` as counts.

    Raises
    ------
    ThermokitError
        ``trackeval`` is not installed.
    InvalidInputError
        Bad frame numbers, untracked predictions or an id twice in one frame.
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

    data = _sequence_data(gt, pred, t_count)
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
    }


def _sequence_data(
    gt: Mapping[int, Detections], pred: Mapping[int, Detections], t_count: int
) -> dict:
    """Per-sequence data in trackeval's format (what ``get_preprocessed_seq_data`` returns)."""
    empty = Detections.empty()
    gt_ids, tr_ids, sims = [], [], []
    for t in range(1, t_count + 1):
        g = gt.get(t, empty)
        g = g[g.confidence != 0]  # zero-marked ground truth is ignored (MOT15 devkit)
        p = pred.get(t, empty)
        if np.any(p.tracker_id < 0):
            raise InvalidInputError(
                f"pred frame {t} has detections without a track id (-1): pass tracker output"
            )
        for name, ids in (("gt", g.tracker_id), ("pred", p.tracker_id)):
            if len(np.unique(ids)) != len(ids):
                raise InvalidInputError(f"{name} frame {t} has the same id twice")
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
    }


def _relabel(ids: list[np.ndarray]) -> tuple[list[np.ndarray], int]:
    """Map ids to 0..K-1 (trackeval indexes its count arrays with them)."""
    all_ids = np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
    return [np.searchsorted(all_ids, i).astype(int) for i in ids], len(all_ids)
