"""Ordered results from a process pool with a bounded look-ahead (the renderers' pools)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future
from typing import TypeVar

T = TypeVar("T")


def windowed_results(
    pool: Executor, fn: Callable[[int], T], wanted: Sequence[bool], window: int
) -> Iterator[T | None]:
    """``fn(k)`` for every k with ``wanted[k]``, in the order of k (None where not wanted).

    At most ``window`` calls are in flight, so a slow consumer (the parent writing frames)
    does not let finished results pile up in memory.
    """
    pending: deque[Future[T] | None] = deque()
    todo = iter(range(len(wanted)))
    for k in todo:  # fill the window
        pending.append(pool.submit(fn, k) if wanted[k] else None)
        if len(pending) >= window:
            break
    while pending:
        head = pending.popleft()
        nxt = next(todo, None)
        if nxt is not None:
            pending.append(pool.submit(fn, nxt) if wanted[nxt] else None)
        yield None if head is None else head.result()
