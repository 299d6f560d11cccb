"""Live updates for open dashboards: the ingest thread publishes, SSE streams deliver.

The ingest loop calls :meth:`LiveHub.publish` right after a batch's commit (new events,
live positions, node health); each open ``GET /api/stream`` holds a bounded asyncio queue
on uvicorn's event loop, filled through ``loop.call_soon_threadsafe``, so that publishing
never blocks the ingest loop. A dashboard that cannot keep up (its queue is full) gets one
``resync`` message instead of the messages waiting, reloads its lists, and gets the
newer messages as usual.
"""

from __future__ import annotations

import asyncio
import json
import threading
from typing import Any

#: Messages a slow subscriber may have waiting before it is told to resync.
QUEUE_SIZE = 256

_CLOSE = None  # the sentinel that ends every stream when the service stops


def sse_message(kind: str, data: Any) -> str:
    """One Server-Sent Events message: ``event: KIND`` and its JSON ``data`` line."""
    return f"event: {kind}\ndata: {json.dumps(data, separators=(',', ':'))}\n\n"


class _Subscriber:
    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop
        self.queue: asyncio.Queue[str | None] = asyncio.Queue(QUEUE_SIZE + 2)
        self.resyncs = 0

    def put(self, message: str | None) -> None:  # runs on the subscriber's loop
        if message is not _CLOSE and self.queue.qsize() >= QUEUE_SIZE:
            # Too slow: drop what waits, tell the page to reload; newer messages follow.
            while not self.queue.empty():
                if self.queue.get_nowait() is _CLOSE:
                    message = _CLOSE
            self.resyncs += 1
            self.queue.put_nowait(sse_message("resync", {"reason": "too slow"}))
        self.queue.put_nowait(message)


class LiveHub:
    """Fan-out of live messages from one publishing thread to the open SSE streams."""

    def __init__(self) -> None:
        self._subs: set[_Subscriber] = set()
        self._lock = threading.Lock()
        self.closed = False
        self.published = 0

    @property
    def subscribers(self) -> int:
        """Open streams."""
        return len(self._subs)

    @property
    def active(self) -> bool:
        """True while at least one dashboard listens (publishers may skip work otherwise)."""
        return bool(self._subs)

    def subscribe(self) -> _Subscriber:
        """A new subscriber on the running event loop (call from the SSE route)."""
        sub = _Subscriber(asyncio.get_running_loop())
        with self._lock:
            if self.closed:
                sub.queue.put_nowait(_CLOSE)
            self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: _Subscriber) -> None:
        """Forget a subscriber (its stream ended)."""
        with self._lock:
            self._subs.discard(sub)

    def _send(self, message: str | None) -> None:
        with self._lock:
            subs = list(self._subs)
        for sub in subs:
            try:
                sub.loop.call_soon_threadsafe(sub.put, message)
            except RuntimeError:  # the loop closed: the server stopped
                self.unsubscribe(sub)

    def publish(self, kind: str, data: Any) -> None:
        """Send ``data`` (JSON-able) as an SSE message of type ``kind`` to every subscriber."""
        if not self._subs:
            return
        self.published += 1
        self._send(sse_message(kind, data))

    def close(self) -> None:
        """End every stream (the service stops)."""
        with self._lock:
            self.closed = True
        self._send(_CLOSE)
