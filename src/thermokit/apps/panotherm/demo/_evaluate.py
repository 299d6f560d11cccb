"""How well a PanoTherm run did against a simulated recording's ground truth.

Ground-truth panorama boxes (:class:`GroundTruthBoxes`) are where the true objects appear in
the run's panorama: the recording's scenario is rebuilt from its metadata (name, seed,
duration; checked against the recording's ground-truth rig and ``tracks.csv``), every surface
sample of each evaluated object is projected into each camera at that frame's true capture
time with the true camera model (``groundtruth``), and the camera pixels are mapped into the
panorama with the run's own :meth:`~thermokit.pano.Stitcher.panorama_from_camera` — the
stitch's forward map — keeping a sample only where its camera is the one the panorama shows
at that pixel (``source_camera``). Samples landing on the vehicle's own body are hidden, so
the boxes are the extent not hidden by the car (other occlusions are kept, as in MOTChallenge
ground truth). Working through camera pixels keeps the boxes independent of the rig frame the
calibration chose.

Objects of the evaluated classes nearer than ``max_distance_m`` to the vehicle are evaluated;
the others are *ignore regions*: a prediction that overlaps only them is removed before
scoring (as the MOTChallenge devkit does with distractors), and they count neither as hits
nor as misses.

Metrics: :func:`thermokit.track.evaluate_mot` (HOTA / CLEAR / identity, IoU 0.5); seam
crossings (a ground-truth box whose centre passes column 0 ↔ W) and whether the matched track
id is the same before and after; localisation error of matched tracks against the true ground
position, as a fraction of the true distance — of the filtered track position and of the
per-frame position, split by where the height came from (measured, remembered, prior).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from thermokit._errors import InvalidInputError
from thermokit.detect import Detections
from thermokit.geometry import invert_transform
from thermokit.io import Recording
from thermokit.pano import Stitcher
from thermokit.rules import Zone
from thermokit.sim import blindspot_scenario, make_renderers
from thermokit.thermal import FrameSet
from thermokit.track import box_iou, evaluate_mot

#: Simulated object classes a people detector should find.
PEOPLE_CLASSES = ("person", "static_person")
#: Classes whose boxes are ignore regions: a cyclist's box holds the bicycle, of which a
#: hot-spot detector finds only the rider.
IGNORED_CLASSES = ("cyclist",)
_MIN_SAMPLES = 8  # visible surface samples for an object to have a box
_OCCLUSION_TOLERANCE_M = 0.02  # a sample is visible if nothing is hit this much before it
#: A zone alert matches a true entry of the same zone at most this far apart in time, s.
ALERT_MATCH_WINDOW_S = 1.0
_MATCH_IOU = 0.5
_SEAM_WINDOW = 15  # frame sets searched before / after a seam crossing for a matched id


class GroundTruthBoxes:
    """Ground-truth boxes of a simulated recording's people, in a run's panorama.

    Parameters
    ----------
    recording : Recording
        Written by :func:`thermokit.sim.simulate` (metadata ``scenario``, ``seed``,
        ``duration_s``; ``groundtruth/``).
    stitcher : Stitcher
        The stitcher of the run being evaluated (its rig may be a calibrated one).
    classes : sequence of str
        Simulated classes evaluated (default :data:`PEOPLE_CLASSES`).
    ignored_classes : sequence of str
        Classes that are ignore regions wherever they are (default :data:`IGNORED_CLASSES`).
    max_distance_m : float
        Objects farther from the vehicle origin are ignore regions, metres.

    Raises
    ------
    InvalidInputError
        The recording is not a simulated vehicle scenario, or rebuilding its scenario does
        not reproduce its ground truth (made by another thermokit version).
    """

    def __init__(
        self,
        recording: Recording,
        stitcher: Stitcher,
        *,
        classes: Sequence[str] = PEOPLE_CLASSES,
        ignored_classes: Sequence[str] = IGNORED_CLASSES,
        max_distance_m: float = 15.0,
    ) -> None:
        md = recording.metadata
        if md.get("scenario") not in ("blindspot",) or "seed" not in md:
            raise InvalidInputError(
                f"recording {recording.folder} is not a simulated vehicle scenario (metadata "
                "scenario: blindspot, seed): ground-truth boxes need `thermokit sim blindspot`"
            )
        scenario = blindspot_scenario(
            int(md["seed"]), md.get("duration_s", 20.0), drive=md.get("drive", "straight")
        )
        gt = recording.groundtruth
        truth_rig, captures = gt.rig, gt.table("capture_times")
        if truth_rig is None or captures is None or scenario.world_from_vehicle is None:
            raise InvalidInputError(
                f"recording {recording.folder} lacks groundtruth/rig.yaml or capture_times.csv"
            )
        if not _same_rig(truth_rig, scenario.rig):
            raise InvalidInputError(
                f"rebuilding scenario {md['scenario']!r} (seed {md['seed']}) does not give the "
                f"rig of {recording.folder}: was it written by another thermokit version?"
            )
        unknown = sorted(set(stitcher.names) - set(truth_rig.names))
        if unknown:
            raise InvalidInputError(f"stitcher cameras {unknown} are not in the recording")
        self.scenario = scenario
        self.stitcher = stitcher
        self.max_distance_m = float(max_distance_m)
        self._capture = {
            (str(c), int(i)): float(t)
            for c, i, t in zip(
                captures["camera_id"],
                captures["frame_index"],
                captures["capture_time_s"],
                strict=True,
            )
        }
        wanted = tuple(classes) + tuple(ignored_classes)
        self._objects = [o for o in scenario.scene.objects if o.tracked and o.class_name in wanted]
        self._evaluated = np.array([o.class_name in tuple(classes) for o in self._objects])
        self._samples = [
            [(p.object_from_part, _thinned(p.shape.surface_samples())) for p in o.parts]
            for o in self._objects
        ]
        index = {id(o): k for k, o in enumerate(scenario.scene.objects)}
        self._scene_index = np.array([index[id(o)] for o in self._objects], dtype=np.int32)
        self._renderers = make_renderers(scenario)
        _check_tracks(gt.tracks, scenario, self._objects)

    def position_xy_m(self, index: int, time_s: float) -> np.ndarray:
        """(2,) true ground position of evaluated object ``index``, metres, vehicle frame."""
        vehicle_from_object = invert_transform(
            self.scenario.world_from_vehicle(time_s)  # type: ignore[misc]
        ) @ self._objects[index].world_from_object(time_s)
        return vehicle_from_object[:2, 3].copy()

    def zone_entries(
        self, zones: Sequence[Zone], times_s: Sequence[float]
    ) -> list[tuple[float, str, int]]:
        """True entries of the evaluated people into ``zones`` at the times given.

        A person enters a zone at the first of ``times_s`` (sorted) at which their true ground
        position is inside it after being outside (or not yet sampled); a re-entry within
        :data:`ALERT_MATCH_WINDOW_S` of leaving counts as the same stay (a path along an edge).

        Returns
        -------
        list of (time_s, zone name, object id), in time order.
        """
        times = np.sort(np.asarray(times_s, dtype=np.float64))
        out: list[tuple[float, str, int]] = []
        for i, obj in enumerate(self._objects):
            if not self._evaluated[i]:
                continue
            active = [t for t in times if obj.is_active(float(t))]
            if not active:
                continue
            xy = np.array([self.position_xy_m(i, float(t)) for t in active])
            for zone in zones:
                inside = zone.contains(xy)
                left_at = -np.inf
                for t, now, before in zip(active, inside, np.r_[False, inside[:-1]], strict=True):
                    if now and not before and t - left_at > ALERT_MATCH_WINDOW_S:
                        out.append((float(t), zone.name, int(obj.object_id)))
                    if before and not now:
                        left_at = float(t)
        return sorted(out)

    def for_frame_set(
        self,
        frame_set: FrameSet,
        source_camera: np.ndarray | None = None,
        radius_by_column: np.ndarray | None = None,
    ) -> Detections:
        """The ground truth of one frame set, in panorama pixels.

        Parameters
        ----------
        frame_set : FrameSet
            As processed by the run (its frames' ``frame_index`` give the capture times).
        source_camera : (H, W) int8, optional
            The panorama's source-camera map for this frame set (``Panorama.source_camera``;
            default: the stitcher's with every camera present).
        radius_by_column : (W,) float, metres, optional
            The seam profile the panorama was stitched with (``PipelineResult.
            radius_by_column``): camera pixels are mapped through that geometry (the ray
            meets the cylinder of its column's radius). Default: the stitcher's radius.

        Returns
        -------
        Detections
            ``xyxy`` (x1 in [−0.5, W − 0.5), x2 may pass W), ``tracker_id`` = object id,
            ``confidence`` 1 (evaluated) or 0 (ignore region); ``data["ground_xy_m"]``
            (N, 2) float64, metres, vehicle frame, and ``data["distance_m"]`` (N,).
        """
        return self.for_views(frame_set, [(source_camera, radius_by_column)])[0]

    def for_views(
        self,
        frame_set: FrameSet,
        views: Sequence[tuple[np.ndarray | None, np.ndarray | None]],
    ) -> list[Detections]:
        """:meth:`for_frame_set` for several panoramas of one frame set at once.

        ``views``: ``(source_camera, radius_by_column)`` per panorama (e.g. runs with and
        without a seam profile); the visibility of the samples is ray-cast once.
        """
        return [
            self._boxes(frame_set, points, times)
            for points, times in self._view_points(frame_set, views)
        ]

    def _view_points(
        self,
        frame_set: FrameSet,
        views: Sequence[tuple[np.ndarray | None, np.ndarray | None]],
    ) -> list[tuple[dict[int, list[np.ndarray]], list[float]]]:
        st = self.stitcher
        w, h = st.camera.resolution_wh
        out: list[tuple[dict[int, list[np.ndarray]], list[float]]] = [({}, []) for _ in views]
        times: list[float] = []
        for k, cam in enumerate(st.names):
            frame = frame_set.frames.get(cam)
            t = None if frame is None else self._capture.get((cam, int(frame.frame_index)))
            if t is None:
                continue
            times.append(t)
            world_from_cam = self.scenario.world_from_cam(cam, t)
            cam_from_world = invert_transform(world_from_cam)
            model = self.scenario.rig[cam]
            chunks, owner = [], []
            for i, obj in enumerate(self._objects):
                if not obj.is_active(t):
                    continue
                pose = cam_from_world @ obj.world_from_object(t)
                pc = np.concatenate(
                    [s @ (pose @ f)[:3, :3].T + (pose @ f)[:3, 3] for f, s in self._samples[i]]
                )
                chunks.append(pc)
                owner.append(np.full(len(pc), i))
            if not chunks:
                continue
            pc, who = np.concatenate(chunks), np.concatenate(owner)
            uv, ok = model.project(pc, return_valid=True)
            ok &= model.in_image(np.nan_to_num(uv, nan=-1e9))  # type: ignore[union-attr]
            pc, who, uv = pc[ok], who[ok], uv[ok]
            if not len(pc):
                continue
            dist = np.linalg.norm(pc, axis=1)
            depth, hit = self._renderers[cam].cast(
                self.scenario.scene, world_from_cam, pc / dist[:, None], t
            )
            scene_index = self._scene_index[who]
            seen = (hit == scene_index) | (depth >= dist - _OCCLUSION_TOLERANCE_M)
            uv_p0, ok_p = st.panorama_from_camera(cam, uv[seen])
            who = who[seen][ok_p]
            uv_p0, uv_c = uv_p0[ok_p], uv[seen][ok_p]
            for (source_camera, radius), (points, _) in zip(views, out, strict=True):
                source = st.source_camera if source_camera is None else source_camera
                uv_p = uv_p0 if radius is None else _profiled_uv(st, cam, uv_c, uv_p0, radius)
                col = np.mod(np.rint(uv_p[:, 0]).astype(np.int64), w)
                row = np.rint(uv_p[:, 1]).astype(np.int64)
                inside = (row >= 0) & (row < h)
                inside[inside] = source[row[inside], col[inside]] == k
                for i in np.unique(who[inside]):
                    points.setdefault(int(i), []).append(uv_p[inside & (who == i)])
        for _, view_times in out:
            view_times.extend(times)
        return out

    def _boxes(
        self, frame_set: FrameSet, points: dict[int, list[np.ndarray]], times: list[float]
    ) -> Detections:
        st = self.stitcher
        w = st.camera.width
        rows, ids, xy, evaluated = [], [], [], []
        t_set = float(np.mean(times)) if times else frame_set.timestamp_s
        for i, chunks in points.items():
            uv = np.concatenate(chunks)
            if len(uv) < _MIN_SAMPLES:
                continue
            du = st.camera.cyclic_du(np.full(len(uv), uv[0, 0]), uv[:, 0])
            x1 = uv[0, 0] + du.min()
            x1 -= np.floor((x1 + 0.5) / w) * w  # x1 in [-0.5, W - 0.5)
            rows.append([x1, uv[:, 1].min(), x1 + np.ptp(du), uv[:, 1].max()])
            ids.append(self._objects[i].object_id)
            xy.append(self.position_xy_m(i, t_set))
            evaluated.append(self._evaluated[i])
        xyxy = np.array(rows, dtype=np.float32).reshape(-1, 4)
        ground = np.array(xy, dtype=np.float64).reshape(-1, 2)
        dist = np.hypot(ground[:, 0], ground[:, 1])
        return Detections(
            xyxy,
            ((dist <= self.max_distance_m) & np.array(evaluated, bool)).astype(np.float32),
            None,
            np.array(ids, dtype=np.int64),
            {"ground_xy_m": ground, "distance_m": dist},
        )


def _profiled_uv(
    st: Stitcher, cam: str, uv_cam: np.ndarray, uv_p: np.ndarray, radius_by_column: np.ndarray
) -> np.ndarray:
    """Camera pixels → panorama pixels through a seam profile (per-column radius).

    The ray of each camera pixel meets the cylinder of radius ``R(u)`` at the column ``u`` it
    lands in; solved by fixed-point iteration from ``uv_p`` (the stitcher's radius).
    """
    rays, ok = st.rig[cam].unproject(uv_cam, return_valid=True)
    rig_from_cam = st.rig.rig_from_cam[cam]
    d = np.where(ok[:, None], rays, 0.0) @ rig_from_cam[:3, :3].T
    c = rig_from_cam[:3, 3]
    cam_p, w = st.camera, st.camera.width
    out = uv_p.copy()
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (c[0] * d[:, 0] + c[1] * d[:, 1])
    for _ in range(4):
        radius = radius_by_column[np.mod(np.rint(out[:, 0]).astype(np.int64), w)]
        finite = np.isfinite(radius)
        cc = c[0] ** 2 + c[1] ** 2 - np.where(finite, radius, 1.0) ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (-b + np.sqrt(np.maximum(b * b - 4 * a * cc, 0.0))) / (2 * np.where(a > 0, a, 1))
        pts = np.where(finite[:, None], c + s[:, None] * d, d)
        rho = np.hypot(pts[:, 0], pts[:, 1])
        u = cam_p.u_from_azimuth(np.arctan2(pts[:, 1], pts[:, 0]))
        v = cam_p.cy - cam_p.focal_px * pts[:, 2] / np.where(rho > 0, rho, 1.0)
        out = np.where((ok & (a > 1e-12))[:, None], np.stack([u, v], axis=1), out)
    return out


def score_zone_alerts(
    alerts: Sequence[tuple[float, str]],
    entries: Sequence[tuple[float, str]],
    window_s: float = ALERT_MATCH_WINDOW_S,
) -> dict[str, int]:
    """Match zone alerts (``enter`` events) to true entries, one to one.

    An alert and an entry match when they name the same zone and are at most ``window_s``
    apart; among the candidates the closest pairs in time are matched first.

    Parameters
    ----------
    alerts : (time_s, zone) of each ``enter`` event the run reported
    entries : (time_s, zone) of each true entry (e.g. :meth:`GroundTruthBoxes.zone_entries`)
    window_s : largest time difference of a match, s

    Returns
    -------
    dict
        ``alerts``, ``entries``, ``found`` (entries matched by an alert) and ``false``
        (alerts matching no entry).

    Examples
    --------
    >>> score_zone_alerts([(1.1, "left"), (5.0, "left"), (2.0, "right")], [(1.0, "left")])
    {'alerts': 3, 'entries': 1, 'found': 1, 'false': 2}
    """
    pairs = sorted(
        (abs(ta - te), a, e)
        for a, (ta, za) in enumerate(alerts)
        for e, (te, ze) in enumerate(entries)
        if za == ze and abs(ta - te) <= window_s
    )
    used_a: set[int] = set()
    used_e: set[int] = set()
    for _, a, e in pairs:
        if a not in used_a and e not in used_e:
            used_a.add(a)
            used_e.add(e)
    return {
        "alerts": len(alerts),
        "entries": len(entries),
        "found": len(used_e),
        "false": len(alerts) - len(used_a),
    }


def _thinned(samples: np.ndarray) -> np.ndarray:
    """Every second surface sample of a densely sampled shape.

    A cylinder's 48 azimuths → 24: its silhouette edge moves by < 1 % of the radius; the ray
    casting halves.
    """
    return samples[::2] if len(samples) > 100 else samples


def _same_rig(a: object, b: object) -> bool:
    try:
        return all(
            np.allclose(a.rig_from_cam[c], b.rig_from_cam[c], atol=1e-9)  # type: ignore[attr-defined]
            for c in b.names  # type: ignore[attr-defined]
        ) and list(a.names) == list(b.names)  # type: ignore[attr-defined]
    except (KeyError, AttributeError):
        return False


def _check_tracks(tracks: dict | None, scenario: object, objects: list) -> None:
    """The rebuilt trajectories must reproduce ``tracks.csv`` (a few rows, 1 mm)."""
    if tracks is None or len(tracks["time_s"]) == 0:
        return
    by_id = {o.object_id: o for o in objects}
    rows = np.flatnonzero(np.isin(tracks["object_id"], list(by_id)))[::97][:20]
    for r in rows:
        obj = by_id[int(tracks["object_id"][r])]
        x, y = obj.trajectory.state(float(tracks["time_s"][r]))[:2]
        if np.hypot(x - tracks["x_m"][r], y - tracks["y_m"][r]) > 1e-3:
            raise InvalidInputError(
                "rebuilding the recording's scenario does not reproduce groundtruth/tracks.csv: "
                "was it written by another thermokit version?"
            )


def _match(gt: Detections, pred: Detections, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching at IoU ≥ 0.5 on the cylinder: matched gt rows, pred rows."""
    if len(gt) == 0 or len(pred) == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    iou = box_iou(gt.xyxy, pred.xyxy, wrap_width=width)
    rows, cols = linear_sum_assignment(-iou)
    ok = iou[rows, cols] >= _MATCH_IOU
    return rows[ok], cols[ok]


def _covered(a: np.ndarray, b: np.ndarray, width: float) -> np.ndarray:
    """(N, M): fraction of each box of ``a`` inside each box of ``b`` (on the cylinder)."""
    iou = box_iou(a, b, wrap_width=width)
    area_a = np.maximum((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]), 1e-12).astype(np.float64)
    area_b = ((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])).astype(np.float64)
    inter = iou * (area_a[:, None] + area_b[None, :]) / (1.0 + iou)
    return inter / area_a[:, None]


def _aligned(pred: Detections, gt: Detections, width: float) -> Detections:
    """``pred`` with each box shifted by ±W to the copy nearest its best ground-truth box.

    This lets the planar IoU of the MOT metrics see the overlap across the seam.
    """
    if len(pred) == 0 or len(gt) == 0:
        return pred
    iou = box_iou(pred.xyxy, gt.xyxy, wrap_width=width)
    best = np.argmax(iou, axis=1)
    has = iou[np.arange(len(pred)), best] > 0
    g = gt.xyxy[best]
    shift = np.round(((g[:, 0] + g[:, 2]) - (pred.xyxy[:, 0] + pred.xyxy[:, 2])) / (2 * width))
    xyxy = pred.xyxy.copy()
    xyxy[:, [0, 2]] += (np.where(has, shift, 0.0) * width)[:, None].astype(np.float32)
    return Detections(xyxy, pred.confidence, pred.class_id, pred.tracker_id, pred.data)


@dataclass
class RunEvaluation:
    """Accumulates a run frame set by frame set; :meth:`summary` gives the numbers.

    Parameters
    ----------
    width : float
        Panorama width W, pixels.
    localization_range_m : (float, float)
        True distances over which localisation errors are collected, metres.
    """

    width: float
    localization_range_m: tuple[float, float] = (2.0, 15.0)
    gt: dict[int, Detections] = field(default_factory=dict)
    pred: dict[int, Detections] = field(default_factory=dict)
    _matches: dict[int, dict[int, int]] = field(default_factory=dict)
    _centres: dict[int, list[tuple[int, float, float]]] = field(default_factory=dict)
    # (measured error, feet hidden, true distance, height source, filtered-track error)
    _errors: list[tuple[float, bool, float, int, float]] = field(default_factory=list)

    def add(self, frame: int, gt: Detections, pred: Detections) -> None:
        """One frame set: ground truth and the tracked detections.

        Ground truth from :meth:`GroundTruthBoxes.for_frame_set`; tracked detections have
        ``tracker_id`` ≥ 0 (``data`` of the Localizer when present). ``frame`` is 1-based and
        increasing.
        """
        ignore = gt[gt.confidence == 0]
        keep = gt[gt.confidence != 0]
        pred = pred[pred.tracker_id >= 0]
        if len(pred) and len(ignore):
            on_ignore = _covered(pred.xyxy, ignore.xyxy, self.width).max(axis=1)
            on_kept = (
                box_iou(pred.xyxy, keep.xyxy, wrap_width=self.width).max(axis=1)
                if len(keep)
                else np.zeros(len(pred))
            )
            pred = pred[~((on_ignore >= _MATCH_IOU) & (on_kept < _MATCH_IOU))]
        pred = _aligned(pred, keep, self.width)
        self.gt[frame] = keep
        self.pred[frame] = pred
        rows, cols = _match(keep, pred, self.width)
        self._matches[frame] = {
            int(keep.tracker_id[r]): int(pred.tracker_id[c])
            for r, c in zip(rows, cols, strict=True)
        }
        for i, oid in enumerate(keep.tracker_id):
            x1, x2 = float(keep.xyxy[i, 0]), float(keep.xyxy[i, 2])
            cx = (0.5 * (x1 + x2)) % self.width
            self._centres.setdefault(int(oid), []).append((frame, cx, x2 - x1))
        lo, hi = self.localization_range_m
        xy_pred = pred.data.get("ground_xy_m")
        if xy_pred is None:
            return
        n = len(pred)
        fallback = pred.data.get("fallback_height", np.zeros(n, bool))
        source = pred.data.get("height_source", np.where(fallback, 2, 0))
        track_xy = pred.data.get("track_xy_m", np.full((n, 2), np.nan))
        for r, c in zip(rows, cols, strict=True):
            dist = float(keep.data["distance_m"][r])
            if lo <= dist <= hi and np.all(np.isfinite(xy_pred[c])):
                truth = keep.data["ground_xy_m"][r]
                err = float(np.linalg.norm(xy_pred[c] - truth))
                err_t = float(np.linalg.norm(track_xy[c] - truth))  # NaN without a filter
                self._errors.append(
                    (err / dist, bool(fallback[c]), dist, int(source[c]), err_t / dist)
                )

    def seam_crossings(self) -> tuple[int, int]:
        """(seam passages with a matched track on both sides, of which the id changed).

        A passage is a run of frame sets in which a ground-truth box touches the seam (its
        centre within its own width + 2 px of column 0) and its centre crosses column 0 ↔ W;
        the track matched before the run starts is compared with the one matched after it
        ends (within 15 frame sets).
        """
        crossings = switched = 0
        w = self.width

        def near(entry: tuple[int, float, float]) -> bool:
            _, cx, width = entry
            return min(cx, w - cx) <= width + 2.0

        def matched(oid: int, frames: range) -> int | None:
            ids = (self._matches.get(f, {}).get(oid) for f in frames)
            return next((i for i in ids if i is not None), None)

        for oid, seq in self._centres.items():
            for k in range(len(seq) - 1):
                (f0, c0, _), (f1, c1, _) = seq[k], seq[k + 1]
                if f1 - f0 > 3 or abs(c1 - c0) < w / 2:
                    continue  # not a passage through column 0 / W
                start, end = k, k + 1
                while start > 0 and near(seq[start - 1]) and seq[start][0] - seq[start - 1][0] <= 3:
                    start -= 1
                while (
                    end < len(seq) - 1 and near(seq[end + 1]) and seq[end + 1][0] - seq[end][0] <= 3
                ):
                    end += 1
                first, last = seq[start][0], seq[end][0]
                b = matched(oid, range(first - 1, first - 1 - _SEAM_WINDOW, -1))
                a = matched(oid, range(last + 1, last + 1 + _SEAM_WINDOW))
                if a is None or b is None:
                    continue
                crossings += 1
                switched += int(a != b)
        return crossings, switched

    def localization_samples(self) -> dict[str, np.ndarray]:
        """Per matched track and frame set in range: relative errors, true distance, flags.

        ``relative_error`` (N,) of the per-frame position (the Localizer's, from memory
        where the feet were hidden), ``track_relative_error`` (N,) of the filtered track
        position (NaN without a filter), both fractions of the distance; ``distance_m``
        (N,) true distance; ``fallback`` (N,) bool feet hidden; ``height_source`` (N,) int
        (``thermokit.localize.HEIGHT_*``).
        """
        e = np.array(self._errors, dtype=np.float64).reshape(-1, 5)
        return {
            "relative_error": e[:, 0],
            "fallback": e[:, 1].astype(bool),
            "distance_m": e[:, 2],
            "height_source": e[:, 3].astype(np.int64),
            "track_relative_error": e[:, 4],
        }

    def identity_timeline(self) -> dict[int, list[tuple[int, int]]]:
        """Ground-truth id → (frame, matched track id or 0) for every frame it is evaluated."""
        out: dict[int, list[tuple[int, int]]] = {}
        for frame in sorted(self.gt):
            matched = self._matches.get(frame, {})
            for oid in self.gt[frame].tracker_id:
                out.setdefault(int(oid), []).append((frame, matched.get(int(oid), 0)))
        return out

    def localization_errors(self) -> dict[str, float | int | str]:
        """Distance-relative ground-position errors of matched tracks, in percent.

        The headline (``median_pct``, ``mean_pct``, ``p90_pct``) is of the position a track
        reports: its filtered position where the run filters tracks (``positions`` says
        which), else the per-frame one. ``measured_*`` are of the per-frame positions;
        ``*_remembered`` / ``*_prior`` of the boxes whose feet were hidden and that used a
        remembered height / the prior; ``*_feet_visible`` of the others.
        """
        if not self._errors:
            return {"n": 0}
        s = self.localization_samples()
        measured = 100.0 * s["relative_error"]
        track = 100.0 * s["track_relative_error"]
        filtered = bool(np.isfinite(track).any())
        rel = np.where(np.isfinite(track), track, measured) if filtered else measured
        fb, src = s["fallback"], s["height_source"]

        def stats(values: np.ndarray, suffix: str) -> dict[str, float | int]:
            if not values.size:
                return {f"n{suffix}": 0}
            return {
                f"n{suffix}": int(values.size),
                f"median_pct{suffix}": float(np.median(values)),
                f"p90_pct{suffix}": float(np.percentile(values, 90)),
            }

        out: dict[str, float | int | str] = {
            "n": int(rel.size),
            "positions": "filtered tracks" if filtered else "per-frame measurements",
            "median_pct": float(np.median(rel)),
            "mean_pct": float(np.mean(rel)),
            "p90_pct": float(np.percentile(rel, 90)),
            "n_fallback": int(fb.sum()),
        }
        if (~fb).any():
            out["median_pct_feet_visible"] = float(np.median(rel[~fb]))
        if fb.any():
            out["median_pct_fallback"] = float(np.median(rel[fb]))
        out.update(stats(rel[src == 1], "_remembered"))
        out.update(stats(rel[src == 2], "_prior"))
        out["measured_median_pct"] = float(np.median(measured))
        out["measured_mean_pct"] = float(np.mean(measured))
        out["measured_p90_pct"] = float(np.percentile(measured, 90))
        return out

    def summary(self, num_frames: int | None = None) -> dict[str, object]:
        """MOT metrics (``evaluate_mot``), seam crossings and localisation errors."""
        metrics: dict[str, object] = dict(evaluate_mot(self.gt, self.pred, num_frames=num_frames))
        crossings, switched = self.seam_crossings()
        metrics["seam_crossings"] = crossings
        metrics["seam_id_switches"] = switched
        metrics["localization"] = self.localization_errors()
        return metrics
