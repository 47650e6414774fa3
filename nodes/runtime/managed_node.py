"""One node as the supervisor sees it: its pipeline-file table, its parameter overrides, its process
(the ``python -m`` command line, spawning it in its own process group, signalling that group) and its
state (waiting, starting, running, backoff, completed, failed, dead, stopping, stopped, disabled); and
the node table the supervisor prints."""

from __future__ import annotations

import collections
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterable
from typing import Any

from msgs.status import NodeStatus
from nodes.runtime.pipeline_file import NodeSpec


def toml_value(value: Any) -> str:
    """``value`` as a TOML literal for ``--param K=V`` (strings quoted, booleans lower-case, lists and
    tables inline: ``[1, 2]``, ``{ path = "a" }``; JSON's ``{"path": "a"}`` is not TOML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return json.dumps(value)


@dataclasses.dataclass
class ManagedNode:
    """The supervisor's view of one node."""

    spec: NodeSpec
    params: dict[str, Any]
    state: str = "waiting"  # waiting|starting|running|backoff|completed|failed|dead|stopping|stopped|disabled
    process: subprocess.Popen[str] | None = None
    restarts: int = 0  # in total, for the table
    recent_failures: int = 0  # since it last ran RESTART_RESET_S without failing: drives backoff and the cap
    started_at: float = 0.0
    started_ns: int = 0  # wall clock (ns) at the spawn of the current process: older statuses are not its own
    restart_at: float = 0.0
    exit_code: int | None = None
    killed: bool = False
    status: NodeStatus | None = None
    quiet_streak: int = 0
    lost_at: float | None = None
    stderr_tail: collections.deque[str] = dataclasses.field(default_factory=lambda: collections.deque(maxlen=20))

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process is not None else None

    def command(self, pipeline_path: str, namespace: str, router: str) -> list[str]:
        """``python -m <module> --name N --config FILE --namespace NS --connect ROUTER [--param K=V ...]``."""
        cmd = [sys.executable, "-m", self.spec.module, "--name", self.name, "--config", pipeline_path,
               "--namespace", namespace, "--connect", router]
        for key, value in self.params.items():
            cmd += ["--param", f"{key}={toml_value(value)}"]
        return cmd

    def spawn(self, command: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
        """Start the node's process in its own process group (``start_new_session``: a terminal's Ctrl-C
        reaches only the supervisor), output piped line by line, and reset what described the last one.
        Returns the process."""
        self.started_ns = time.time_ns()  # before the process exists: none of its statuses can be older
        self.process = process = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env=env,
            text=True,
            bufsize=1,
        )
        self.started_at = time.monotonic()
        self.exit_code = None
        self.killed = False
        self.lost_at = None
        self.status = None
        self.quiet_streak = 0
        return process

    def signal_group(self, sig: int) -> None:
        """Send ``sig`` to the node's process group (the node leads it), if its process still runs."""
        if self.process is None or self.process.poll() is not None:
            return
        try:
            os.killpg(self.process.pid, sig)
        except ProcessLookupError:
            pass


def node_table(nodes: Iterable[ManagedNode]) -> str:
    """The supervisor's node table: one row per node with its state, pid, restarts and the counters of
    its last NodeStatus (RX received, REJ rejected, PUB published, REP replied, PEND pending, then the
    node's own counters)."""
    rows: list[tuple[str, ...]] = [("NODE", "STATE", "PID", "RESTARTS", "RX", "REJ", "PUB", "REP", "PEND", "OTHER")]
    base = ("received", "rejected", "published", "replied", "pending")
    for node in nodes:
        c = node.status.counters if node.status is not None else {}
        other = " ".join(f"{k}={v}" for k, v in sorted(c.items()) if k not in base and v)
        counters = (str(c.get(k, "-")) for k in base)
        rows.append((node.name, node.state, str(node.pid or "-"), str(node.restarts), *counters, other))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in rows)
