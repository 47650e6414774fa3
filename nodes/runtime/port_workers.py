"""Port workers: between Zenoh's delivery threads and a node's handlers, one worker thread per port
(subscription or service), so a slow handler never stalls Zenoh's I/O and one port's items are handled
in order.

``FifoWorker`` is a worker fed by a FIFO queue: it hands on every item in order (nothing dropped:
queries, objects, recordings). ``LatestValueWorker`` is a worker fed by a one-item slot: it keeps only the
newest item while the handler is busy (a stage slower than its input, where a stale frame is worth less
than the current one); each replaced item is reported to ``on_drop``.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any


class FifoWorker:
    """A worker thread handing every queued item to ``handle`` in order; ``stop`` finishes what is queued."""

    _STOP = object()

    def __init__(self, name: str, handle: Callable[[Any], None], maxsize: int = 0) -> None:
        self.queue: queue.Queue[Any] = queue.Queue(maxsize)
        self._handle = handle
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def put(self, item: Any) -> None:
        self.queue.put(item)

    def _run(self) -> None:
        while True:
            item = self.queue.get()
            if item is self._STOP:
                return
            self._handle(item)

    def stop(self, timeout_s: float = 5.0) -> None:
        self.queue.put(self._STOP)
        self.thread.join(timeout_s)


class LatestValueWorker:
    """A worker thread fed by a one-item slot: a new item replaces one not yet handled, and ``on_drop()``
    is called for the replaced one."""

    def __init__(self, name: str, handle: Callable[[Any], None], on_drop: Callable[[], None]) -> None:
        self._cond = threading.Condition()
        self._item: Any = None
        self._has = False
        self._stopped = False
        self._handle = handle
        self._on_drop = on_drop
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def put(self, item: Any) -> None:
        with self._cond:
            if self._has:
                self._on_drop()
            self._item, self._has = item, True
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._has and not self._stopped:
                    self._cond.wait()
                if self._stopped and not self._has:
                    return
                item, self._item, self._has = self._item, None, False
            self._handle(item)

    def stop(self, timeout_s: float = 5.0) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify()
        self.thread.join(timeout_s)
