"""Where a running node's results go: JSON lines, the local PUB socket, the central link.

Per fused frame set the fusion process writes its OOIs to ``oois.jsonl`` and its events to
``events.jsonl`` (the records of ``thermokit node replay``: :func:`thermokit.node.ooi_record`,
:func:`thermokit.fusion.event_record`; ``docs/node.md``), publishes an
``OoiBatch`` envelope (and an ``EventBatch`` when there are events) on the node's ZeroMQ PUB
socket, and — when the config has a ``central:`` section — hands the same payloads to
:class:`thermokit.transport.NodeLink` (on-disk outbox, CurveZMQ). Nothing here carries
pixels of an image: boxes are geometry (``node.proto``), thumbnails are never made.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import IO, Any

from thermokit.fusion import Ooi, event_record
from thermokit.node._replay import ooi_record
from thermokit.rules import Event
from thermokit.transport import (
    OBJECT_CLASS_TO_PROTO,
    MessageError,
    encode_envelope,
    event_to_proto,
    pb,
)


def _sendable(event: Event) -> Event:
    """The event without attributes that have no value (the protocol has no null)."""
    attrs = {k: v for k, v in event.attributes.items() if v is not None}
    return event if len(attrs) == len(event.attributes) else replace(event, attributes=attrs)


def ooi_to_proto(ooi: Ooi, observation_id: int) -> pb.Ooi:
    """The ``Ooi`` message of a fused OOI (``track_id`` = the OOI's stable id)."""
    msg = pb.Ooi(id=observation_id, track_id=ooi.id)
    msg.object_class = OBJECT_CLASS_TO_PROTO.get(ooi.cls, pb.OBJECT_CLASS_UNKNOWN)  # type: ignore[assignment]
    msg.position.x_m, msg.position.y_m, msg.position.z_m = (float(v) for v in ooi.xyz_m)
    if math.isfinite(ooi.lat_deg) and math.isfinite(ooi.lon_deg):
        alt = ooi.alt_m if math.isfinite(ooi.alt_m) else 0.0
        msg.wgs84.lat_deg, msg.wgs84.lon_deg, msg.wgs84.alt_m = ooi.lat_deg, ooi.lon_deg, alt
    vx, vy = ooi.velocity_mps
    if math.isfinite(vx) and math.isfinite(vy):
        msg.velocity.vx_m_per_s, msg.velocity.vy_m_per_s = vx, vy
    if math.isfinite(ooi.sigma_m) and ooi.sigma_m >= 0:
        var = float(ooi.sigma_m) ** 2
        msg.covariance.xx_m2, msg.covariance.yy_m2 = var, var
    if math.isfinite(ooi.area_m2) and ooi.area_m2 >= 0:
        msg.area_m2 = ooi.area_m2
    mean, lo, hi = ooi.temp_mean_c, ooi.temp_min_c, ooi.temp_max_c
    if all(math.isfinite(v) for v in (mean, lo, hi)) and -273.15 <= lo <= mean <= hi:
        msg.temperature.mean_c, msg.temperature.min_c, msg.temperature.max_c = mean, lo, hi
    # (inconsistent statistics are left out rather than refused by the central)
    for cam, box in ooi.boxes_px.items():
        x1, y1, x2, y2 = (float(v) for v in box)
        msg.boxes.add(
            camera_id=cam, x1_px=x1, y1_px=y1, x2_px=x2, y2_px=y2, estimated=cam in ooi.estimated
        )
    return msg


class NodeOutputs:
    """The fusion process's sinks: two JSON-lines files, the PUB socket, the central link.

    Parameters
    ----------
    out : Path
        Folder of ``oois.jsonl`` and ``events.jsonl`` (appended to: a restarted fusion
        process goes on writing the same files).
    node_id : str
    boot_epoch : int
        Numbers the published envelopes (with ``seq``); the outbox's epoch with a central.
    publish : zmq socket or None
        A bound PUB socket.
    link : thermokit.transport.NodeLink or None
    frame : str
        Name of the site frame in the messages.
    """

    def __init__(
        self,
        out: Path,
        node_id: str,
        boot_epoch: int,
        *,
        publish: Any = None,
        link: Any = None,
        frame: str = "site",
    ) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.out = out
        self._oois: IO[str] = (out / "oois.jsonl").open("a")
        self._events: IO[str] = (out / "events.jsonl").open("a")
        self.node_id, self.boot_epoch = node_id, boot_epoch
        self._pub, self._link, self.frame = publish, link, frame
        self._seq = 0
        self._ooi_id = 0
        self._last: dict[int, Ooi] = {}
        self.counts = dict.fromkeys(
            ("oois", "events", "published", "publish_errors", "unsendable"), 0
        )
        self.last_error = ""

    def _publish(self, payload: Any, t: float) -> None:
        try:
            if self._link is not None and not isinstance(payload, pb.LivePositions):
                self._link.send(payload, t)
            if self._pub is None:
                return
            data = encode_envelope(
                payload, node_id=self.node_id, boot_epoch=self.boot_epoch, seq=self._seq + 1,
                sensor_time_s=t,
            )  # fmt: skip
        except MessageError as exc:  # a value the protocol refuses: count, never crash
            self.counts["unsendable"] += 1
            self.last_error = f"a {type(payload).__name__} could not be sent: {exc}"
            return
        import zmq

        self._seq += 1
        try:
            self._pub.send(data, zmq.NOBLOCK)
            self.counts["published"] += 1
        except zmq.Again:  # PUB never blocks; a full pipe drops (ZeroMQ semantics)
            self.counts["publish_errors"] += 1

    def write(
        self, t: float, frame_index: int, oois: Sequence[Ooi], events: Sequence[Event]
    ) -> None:
        """Write and send the results of one fused frame set."""
        for ooi in oois:
            self._last[ooi.id] = ooi
            self._oois.write(json.dumps(ooi_record(ooi, self._thumbnails(ooi, frame_index))) + "\n")
        for ev in events:
            self._events.write(json.dumps(event_record(ev)) + "\n")
        self._oois.flush()
        if events:
            self._events.flush()
        batch = pb.OoiBatch(time_s=t, frame_index=frame_index, frame=self.frame)
        for ooi in oois:
            self._ooi_id += 1
            batch.oois.append(ooi_to_proto(ooi, self._ooi_id))
        self._publish(batch, t)
        if events:
            eb = pb.EventBatch()
            self._events_to_proto(eb, events)
            if eb.events:
                self._publish(eb, t)
        if self._link is not None and oois:
            self._live(t, oois)
        # drop OOIs of tracks not seen for a while (the map only serves events' altitude)
        if len(self._last) > 10_000:
            newest = sorted(self._last.values(), key=lambda o: o.t)[-5_000:]
            self._last = {o.id: o for o in newest}
        self.counts["oois"] += len(oois)
        self.counts["events"] += len(events)

    def _thumbnails(self, ooi: Ooi, frame_index: int) -> dict[str, str]:
        """Write the OOI's masked thumbnails (only present when the operator enabled them)."""
        names: dict[str, str] = {}
        if not ooi.thumbnails:
            return names
        import numpy as np

        from thermokit.io import write_image

        (self.out / "thumbnails").mkdir(exist_ok=True)
        for cam, img in ooi.thumbnails.items():
            name = f"thumbnails/{ooi.id}_{frame_index:06d}_{cam}.png"
            write_image(self.out / name, np.ascontiguousarray(img))
            names[cam] = name
        return names

    def _events_to_proto(self, eb: pb.EventBatch, events: Sequence[Event]) -> None:
        for ev in events:
            a = ev.attributes
            lat, lon = a.get("lat"), a.get("lon")
            wgs = None
            if ev.position_xy_m is not None and lat is not None and lon is not None:
                last = self._last.get(ev.track_id)
                alt = last.alt_m if last is not None and math.isfinite(last.alt_m) else 0.0
                wgs = (float(lat), float(lon), alt)  # type: ignore[arg-type]
            cls = a.get("class")
            try:
                known = cls if cls in OBJECT_CLASS_TO_PROTO else None
                eb.events.append(event_to_proto(_sendable(ev), wgs84=wgs, object_class=known))
            except MessageError as exc:  # counted, never a crash
                self.counts["unsendable"] += 1
                self.last_error = f"an event could not be sent: {exc}"

    def _live(self, t: float, oois: Sequence[Ooi]) -> None:
        live = pb.LivePositions(time_s=t, frame=self.frame)
        for ooi in oois:
            p = ooi_to_proto(ooi, 0)
            lp = live.positions.add(track_id=ooi.id, object_class=p.object_class)
            lp.position.CopyFrom(p.position)
            if p.HasField("wgs84"):
                lp.wgs84.CopyFrom(p.wgs84)
            if p.HasField("velocity"):
                lp.velocity.CopyFrom(p.velocity)
        try:
            self._link.send_live(live, t)
        except MessageError as exc:
            self.counts["unsendable"] += 1
            self.last_error = f"live positions could not be sent: {exc}"

    def health(self, health: pb.Health, t: float) -> None:
        """Send one ``Health`` report (PUB and the central link)."""
        self._publish(health, t)

    def close(self) -> None:
        """Flush and close the files."""
        for f in (self._oois, self._events):
            f.flush()
            f.close()
