"""A pipeline ``Supervisor`` run in a background thread of a benchmark, so the benchmark can talk to its nodes
while it runs and stop it at the end."""

from __future__ import annotations

import threading
import time

from nodes.runtime.supervisor import Supervisor


class BackgroundSupervisor:
    """A Supervisor in a background thread (its log to a file), until it ends or is told to stop."""

    def __init__(self, supervisor: Supervisor) -> None:
        self.supervisor = supervisor
        self.code: int | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        self.code = self.supervisor.run()

    def wait_running(self, names: list[str], timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(self.supervisor.nodes[n].state == "running" for n in names):
                return
            if self.code is not None:
                break
            time.sleep(0.05)
        states = {n: self.supervisor.nodes[n].state for n in names}
        raise RuntimeError(f"pipeline did not come up: {states}")

    def stop(self, timeout_s: float = 60.0) -> int:
        self.supervisor.request_stop()
        return self.join(timeout_s)

    def join(self, timeout_s: float) -> int:
        self.thread.join(timeout_s)
        return self.code if self.code is not None else -1
