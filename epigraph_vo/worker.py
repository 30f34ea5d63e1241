"""A daemon thread fed through a bounded queue: the node's frame worker and the BA worker.

``take`` decides what one wake-up processes: the oldest item (``take_oldest``: every frame in
order) or everything queued at once (``take_all``: BA solves the newest window and skips stale
ones). With ``maxlen`` the oldest queued item is dropped when a new one arrives.
"""
from __future__ import annotations

import collections
import logging
import threading
from typing import Callable

log = logging.getLogger(__name__)


def take_oldest(queue: collections.deque) -> list:
    return [queue.popleft()]


def take_all(queue: collections.deque) -> list:
    items = list(queue)
    queue.clear()
    return items


class Worker:
    """Runs ``handle(items)`` on its own thread whenever ``put`` has queued something."""

    def __init__(self, name: str, handle: Callable[[list], None], take=take_oldest,
                 maxlen: int | None = None):
        self._handle, self._take = handle, take
        self._queue: collections.deque = collections.deque(maxlen=maxlen)
        self._wake = threading.Condition()
        self._running = True
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, item) -> bool:
        """Queue ``item``; False when that pushed the oldest queued item out."""
        with self._wake:
            dropped = self._queue.maxlen is not None and len(self._queue) == self._queue.maxlen
            self._queue.append(item)
            self._wake.notify()
        return not dropped

    def peek(self):
        """The item the next wake-up takes first (the oldest queued), or None; it stays queued."""
        with self._wake:
            return self._queue[0] if self._queue else None

    def clear(self) -> None:
        with self._wake:
            self._queue.clear()

    def close(self, timeout: float = 10.0) -> None:
        with self._wake:
            self._running = False
            self._wake.notify_all()
        self._thread.join(timeout=timeout)

    def _run(self) -> None:
        while True:
            with self._wake:
                while self._running and not self._queue:
                    self._wake.wait(timeout=0.5)
                if not self._running:
                    return
                items = self._take(self._queue)
            try:
                self._handle(items)
            except Exception:  # noqa: BLE001 - one bad item must not stop the worker
                log.exception("%s: an item failed; the worker goes on", self._thread.name)
