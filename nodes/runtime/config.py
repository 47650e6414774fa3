"""A node's configuration: who it is, where it connects, the keys of its ports and its raw parameters,
from the pipeline file (``nodes.runtime.pipeline_file``) with command-line flags on top.

Ports come from the pipeline file only: the file is the one place that says who talks to whom, and a
port the node asks for that the file does not map is a ``PortError`` naming the node and the port.
Parameters stay a plain table here; each node checks them against its declared ``NodeParams`` struct
(``nodes.runtime.params``).
"""

from __future__ import annotations

import argparse
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from msgs import keys
from msgs.errors import GloveboxError
from nodes.runtime.pipeline_file import DEFAULT_ROUTER, NodeSpec, PipelineSpec, load_pipeline

DEFAULT_ENDPOINT = DEFAULT_ROUTER


_PORT_WORDS = {"inputs": "input", "outputs": "output", "serves": "served", "calls": "called"}


class PortError(GloveboxError):
    """A node asked for a port its ``[nodes.<name>]`` table does not map to a key."""

    def __init__(self, node: str, kind: str, port: str, known: dict[str, str]) -> None:
        listed = ", ".join(sorted(known)) or "none"
        super().__init__(
            f"node {node}: the pipeline file maps no {_PORT_WORDS.get(kind, kind)} port {port!r} "
            f"(its {kind}: {listed}); add it to [nodes.{node}] {kind}"
        )
        self.node, self.kind, self.port = node, kind, port


@dataclass
class NodeConfig:
    """Everything a node needs to start: identity, where to connect, its ports and parameters."""

    name: str
    namespace: str = keys.DEFAULT_NAMESPACE
    connect: list[str] = field(default_factory=lambda: [DEFAULT_ENDPOINT])
    listen: list[str] = field(default_factory=list)
    mode: str = "client"
    lease_ms: int = 2000
    status_period_s: float = 1.0
    connect_timeout_ms: int = 10000
    params: dict[str, Any] = field(default_factory=dict)
    """The raw parameter table (file, then ``--param``); a node reads its typed ``NodeParams`` instead."""
    inputs: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    serves: dict[str, str] = field(default_factory=dict)
    calls: dict[str, str] = field(default_factory=dict)
    log_level: str = "INFO"
    pipeline_dir: Path | None = None
    """Folder of the pipeline file: relative paths in parameters are taken from here."""
    secure: str = ""
    """Certificate folder of secure mode (mutual TLS as ``identity``); "" = plain TCP."""
    identity: str = ""
    """The certificate's common name this process connects as (a node: its name; people: ``operator``)."""

    def _key(self, kind: str, port: str) -> str:
        ports: dict[str, str] = getattr(self, kind)
        relative = ports.get(port)
        if not relative:
            raise PortError(self.name, kind, port, ports)
        return f"{self.namespace}/{relative}"

    def has_input(self, port: str) -> bool:
        """Whether the pipeline file maps input ``port`` (for nodes that take one of several inputs)."""
        return bool(self.inputs.get(port))

    def input_key(self, port: str) -> str:
        """The full key of input ``port`` (namespace / the file's relative key); PortError when unmapped."""
        return self._key("inputs", port)

    def output_key(self, port: str) -> str:
        return self._key("outputs", port)

    def serve_key(self, port: str) -> str:
        return self._key("serves", port)

    def call_key(self, port: str) -> str:
        return self._key("calls", port)


def add_common_args(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The flags every node and client takes: pipeline file, namespace, endpoints, parameters."""
    group = parser.add_argument_group("pipeline and Zenoh")
    group.add_argument("--config", metavar="PIPELINE.toml", help="pipeline file (default: the packaged one)")
    group.add_argument("--namespace", help="key namespace (default: the pipeline's, else 'glovebox')")
    group.add_argument(
        "--connect", action="append", metavar="ENDPOINT", help=f"router endpoint (default {DEFAULT_ENDPOINT})"
    )
    group.add_argument("--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on (peer/router)")
    group.add_argument("--mode", choices=["client", "peer"], default=None, help="Zenoh mode (default client)")
    group.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE", help="override a node parameter (TOML value)"
    )
    group.add_argument("--log-level", default=os.environ.get("GLOVEBOX_LOG", "INFO"), help="logging level")
    add_secure_args(group)
    return parser


def add_secure_args(group: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--secure DIR --identity NAME``: connect over mutual TLS with ``DIR/NAME.pem`` (docs/security.md)."""
    group.add_argument("--secure", metavar="DIR", help="certificate folder (glovebox certs init): connect over "
                       "mutual TLS (default: the pipeline file's `secure`, else plain TCP)")
    group.add_argument("--identity", metavar="NAME", help="identity (certificate) to connect as (default: a node's "
                       "own name; the people's commands: operator)")


def secure_connection(args: argparse.Namespace, spec: PipelineSpec, name: str,
                      connect: list[str]) -> tuple[str, str, list[str]]:
    """(certificate folder, identity, endpoints) from ``--secure``/``--identity`` or the file's ``secure``;
    ("", "", connect) in plain mode. Endpoints become ``tls/`` in secure mode."""
    from nodes.security.secure_mode import resolve_cert_dir, secure_endpoint

    flag = getattr(args, "secure", None)
    if not flag and not spec.secure:
        return "", "", connect
    cert_dir = resolve_cert_dir(flag, None) if flag else resolve_cert_dir(spec.secure, spec.path)
    identity = getattr(args, "identity", None) or (name if name in spec.nodes else OPERATOR)
    return cert_dir, identity, [secure_endpoint(e) for e in connect]


OPERATOR = "operator"
"""The identity of the people's commands (``glovebox plan``, ``record``, ``replay``) in secure mode."""


def parse_param(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as TOML (``3``, ``2.5``, ``true``, ``"text"``), else as a string."""
    if "=" not in text:
        raise GloveboxError(f"--param {text!r} must look like KEY=VALUE")
    name, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return name.strip(), value


def parse_overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    """``glovebox launch --set NODE.KEY=VALUE`` items as {node: {key: value}} (VALUE read as TOML)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        target, _, rest = item.partition(".")
        if not rest:
            raise GloveboxError(f"--set {item!r} must look like NODE.KEY=VALUE")
        key, value = parse_param(rest)
        out.setdefault(target, {})[key] = value
    return out


def set_param(params: dict[str, Any], key: str, value: Any) -> None:
    """``params[key] = value``; a dotted key (``file.path``) sets one value inside a sub-table and keeps the
    table's other keys (the sub-tables on the way are copied, never changed in place)."""
    *tables, leaf = key.split(".")
    target = params
    for table in tables:
        sub = target.get(table, {})
        if not isinstance(sub, dict):
            raise GloveboxError(f"--param {key}: {table!r} is {sub!r}, not a table")
        target[table] = target = dict(sub)
    target[leaf] = value


def merged_params(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with every (possibly dotted) override applied by ``set_param``; ``base`` is not changed."""
    params = dict(base)
    for key, value in overrides.items():
        set_param(params, key, value)
    return params


def config_from_args(args: argparse.Namespace, name: str, pipeline: PipelineSpec | None = None) -> NodeConfig:
    """Build ``name``'s NodeConfig: pipeline file first (the packaged default without ``--config``), then
    flags override it (``set_param``)."""
    spec = pipeline if pipeline is not None else load_pipeline(getattr(args, "config", None))
    node: NodeSpec | None = spec.nodes.get(name)
    params = dict(node.params) if node else {}
    for text in getattr(args, "param", []) or []:
        key, value = parse_param(text)
        set_param(params, key, value)
    connect = list(getattr(args, "connect", None) or [spec.router])
    secure, identity, connect = secure_connection(args, spec, name, connect)
    return NodeConfig(
        name=name,
        namespace=getattr(args, "namespace", None) or spec.namespace,
        connect=connect,
        listen=list(getattr(args, "listen", None) or []),
        mode=getattr(args, "mode", None) or "client",
        lease_ms=spec.lease_ms,
        status_period_s=spec.status_period_s,
        params=params,
        inputs=dict(node.inputs) if node else {},
        outputs=dict(node.outputs) if node else {},
        serves=dict(node.serves) if node else {},
        calls=dict(node.calls) if node else {},
        log_level=str(getattr(args, "log_level", "INFO") or "INFO"),
        pipeline_dir=spec.path.parent if spec.path is not None else None,
        secure=secure,
        identity=identity,
    )


def pipeline_for(args: argparse.Namespace, name: str) -> PipelineSpec:
    """The pipeline file; the node's own table is looked up under its --name, else under ``name``."""
    spec = load_pipeline(getattr(args, "config", None))
    if args.name not in spec.nodes and name in spec.nodes:
        spec.nodes[args.name] = spec.nodes[name]
    return spec
