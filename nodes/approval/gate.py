"""The executor's approval hook: before a plan is carried out, its gate says yes ("") or why not.

``ApprovalGate.check(request) -> str``: "" lets the pick go on, anything else refuses it with that text as the
detail of reason ``not_approved``. Gates are chosen by the executor's ``approval`` parameter through ``GATES``
(name → factory taking the executor's ``Node``, so a gate may subscribe to approval messages): ``auto`` approves
every plan (simulation demos, the default pipeline). The operator gate (approval messages from an
operator identity, fresh, the object still where it was planned) registers itself here as ``operator``; a gate
may block in ``check`` while it waits for a person (the executor serves one request at a time).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from msgs.errors import GloveboxError
from msgs.execution import ExecuteRequest


class ApprovalGate(Protocol):
    def check(self, request: ExecuteRequest) -> str:
        """"" when ``request``'s plan may be carried out now, else why not."""
        ...


class AutoApproval:
    """Approves every plan."""

    def check(self, request: ExecuteRequest) -> str:
        return ""


def _operator_gate(node: Any) -> ApprovalGate:
    from nodes.approval.operator_gate import OperatorApproval  # docs/operator.md: fresh approval, object in place

    return OperatorApproval(node)


GATES: dict[str, Callable[[Any], ApprovalGate]] = {"auto": lambda node: AutoApproval(), "operator": _operator_gate}
"""Approval policy name → factory(node) of its gate."""


class UnknownApprovalPolicy(GloveboxError):
    """An ``approval`` policy that is not one of GATES."""

    def __init__(self, name: str) -> None:
        super().__init__(f"unknown approval policy {name!r}; expected one of {', '.join(GATES)}")
        self.name = name


def open_gate(name: str, node: Any) -> ApprovalGate:
    """The gate of policy ``name`` for ``node``."""
    factory = GATES.get(name)
    if factory is None:
        raise UnknownApprovalPolicy(name)
    return factory(node)
