"""Typed node parameters: each node declares its parameters once, as a ``NodeParams`` struct.

A node module sets ``PARAMS = <its NodeParams subclass>``; the fields are the allowed keys of its
``[nodes.<name>.params]`` table, with their types, defaults, units (in the name or the field's
docstring) and bounds (``msgspec.Meta`` constraints, or ``__post_init__`` raising ValueError).
``check_params`` turns a raw table into that struct or refuses it with one line naming the node, the
key, and the allowed keys (for a wrong type or value: what was expected). ``glovebox launch`` checks
every node this way before it starts any process; a node started on its own checks again at start.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Mapping
from typing import Any, TypeVar

import msgspec

from msgs.errors import GloveboxError

P = TypeVar("P", bound="NodeParams")


class NodeParams(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Base of every node's parameter struct (unknown keys refused, keyword-only, immutable)."""


class NoParams(NodeParams, frozen=True):
    """A node that takes no parameters."""


class ParameterError(GloveboxError):
    """A node parameter table with an unknown key, a value of the wrong type, or a value out of range."""

    def __init__(self, node: str, key: str, problem: str, allowed: list[str]) -> None:
        listed = ", ".join(allowed) or "none (this node takes no parameters)"
        super().__init__(f"node {node}: parameter {key!r} {problem} (allowed keys: {listed})")
        self.node, self.key, self.problem, self.allowed = node, key, problem, allowed


_AT_KEY = re.compile(r"\s*-\s*at `\$\.([A-Za-z0-9_]+)[^`]*`$")


def allowed_keys(kind: type[NodeParams]) -> list[str]:
    return sorted(kind.__struct_fields__)


def check_params(node: str, params: Mapping[str, Any], kind: type[P]) -> P:
    """``params`` as ``kind``, strictly (no string-to-number guessing; an int is accepted for a float);
    ParameterError naming ``node``, the key and the allowed keys otherwise."""
    allowed = allowed_keys(kind)
    for key in params:
        if key not in kind.__struct_fields__:
            raise ParameterError(node, key, "is not a parameter of this node", allowed)
    try:
        return msgspec.convert(dict(params), kind, strict=True)
    except msgspec.ValidationError as exc:
        text = str(exc)
        match = _AT_KEY.search(text)
        key = match.group(1) if match else "?"
        reason = _AT_KEY.sub("", text).replace("`", "")
        if key in params:
            reason = f"= {params[key]!r}: {reason[:1].lower()}{reason[1:]}"
        raise ParameterError(node, key, reason, allowed) from None


def params_type(module: str) -> type[NodeParams]:
    """The ``PARAMS`` struct that node module ``module`` declares (the module is imported; node modules
    keep their heavy imports inside ``main_loop``, so this is quick)."""
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise GloveboxError(f"cannot import node module {module}: {exc}") from None
    kind = getattr(mod, "PARAMS", None)
    if not (isinstance(kind, type) and issubclass(kind, NodeParams)):
        raise GloveboxError(f"node module {module} declares no PARAMS (a nodes.runtime.params.NodeParams struct)")
    return kind
