"""Zenoh's access policy generated from a pipeline file's ports: who may say what on which key.

The router enforces it (``access_control`` in its Zenoh config) on every message crossing a client's
link, in both directions: *ingress* is what a client sends to the router, *egress* what the router
forwards to it. A client's identity is its TLS certificate's common name (``cert_common_names``).
``default_permission`` is ``deny``: what no rule allows is dropped (and the router logs the denial at
its ``zenoh::net::routing::interceptor::access_control`` target).

Per node of the pipeline (keys are ``<ns>/<port key>``):

====================  =====================================================================
port / duty           allowed messages
====================  =====================================================================
``outputs``           ingress ``put``
``inputs``            ingress ``declare_subscriber``; egress ``put`` (the samples delivered)
``serves``            ingress ``declare_queryable`` and ``reply``; egress ``query``; ingress ``put``
                      on its mirrors ``<ns>/rpc/request/<key>`` and ``<ns>/rpc/reply/<key>``
``calls``             ingress ``query``; egress ``reply``
status                ingress ``put`` on ``<ns>/status/<node>``
liveliness            ingress ``liveliness_token`` on ``<ns>/nodes/<node>``
declarations          egress ``declare_subscriber`` on ``<ns>/**``; egress ``declare_queryable``
                      on its ``calls``
====================  =====================================================================

The egress declarations are what a *declared* publisher needs (every node publishes through
``declare_publisher``): a Zenoh 1.x client publisher sends only once the router has told it that a
subscriber matches (writer-side filtering), so without them every publication is dropped at the
source, silently, while ``session.put`` still works. Zenoh matches a rule when its key *includes* the
declared key, so the recorder's ``<ns>/**`` and the supervisor's ``<ns>/status/*`` subscriptions need
``<ns>/**`` here; this tells a node which keys are subscribed, never what is published on them.

The recorder (a node whose ``inputs`` include ``**``, or the node named ``recorder``) may subscribe to
``<ns>/**``. ``operator`` (the people's tools: console, ``glovebox plan``, ``approve``, ``stop``) has
its node's ports when the pipeline has an ``operator`` node, and in any case may query every key the
node ``planner`` and the node ``executor`` serve and the proposal list, publish approvals, rejections,
"plan again" and the stop (``operator_command_keys``: the keys ``glovebox approve``/``reject``/``stop``
and the console use) and read every node's status and liveliness. The supervisor's own session is the
router: the policy does not apply to it. Anything else (another key, another message kind, a certificate
of no listed identity) is denied.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from msgs import keys
from msgs.errors import GloveboxError
from nodes.runtime.pipeline_file import PipelineError, load_pipeline
from nodes.security.certs import OPERATOR_IDENTITY, check_identity

PORT_KINDS = ("inputs", "outputs", "serves", "calls")
PLANNER_NODE = "planner"
RECORDER_NODE = "recorder"


EXECUTOR_NODE = "executor"


def approvals_key(ns: str) -> str:
    """Where the operator publishes grasp approvals (msgs.keys.operator_approvals)."""
    return keys.operator_approvals(ns)


def stop_key(ns: str) -> str:
    """Where the operator publishes a stop (msgs.keys.robot_stop: the robot node halts on it)."""
    return keys.robot_stop(ns)


def operator_command_keys(ns: str) -> list[str]:
    """What the people's tools publish: approvals, rejections, "plan this again", the stop and the release of a
    held trajectory (``glovebox release``)."""
    return [keys.operator_approvals(ns), keys.operator_rejections(ns), keys.operator_plan(ns), keys.robot_stop(ns),
            keys.robot_release(ns)]


class AclError(GloveboxError):
    """A pipeline file from which no access policy can be made."""


@dataclass
class PortGraph:
    """The parts of a pipeline file the policy depends on: namespace and each node's ports
    (port name -> key relative to the namespace)."""

    namespace: str
    nodes: dict[str, dict[str, dict[str, str]]] = field(default_factory=dict)


def read_port_graph(pipeline_path: str | Path) -> PortGraph:
    """Namespace and ports of a pipeline file, read by the pipeline loader (``load_pipeline``: the same
    strict decoding as ``glovebox launch``); AclError with the loader's reason for a bad file."""
    try:
        spec = load_pipeline(pipeline_path)
    except PipelineError as exc:
        raise AclError(str(exc)) from None
    graph = PortGraph(namespace=spec.namespace)
    for name, node in spec.nodes.items():
        check_identity(name)
        graph.nodes[name] = {kind: dict(getattr(node, kind)) for kind in PORT_KINDS}
    return graph


def _keys(ns: str, relative: list[str] | set[str]) -> list[str]:
    return sorted({f"{ns}/{k}" for k in relative})


class _Builder:
    def __init__(self) -> None:
        self.rules: list[dict] = []
        self.subjects: list[dict] = []
        self.policies: list[dict] = []

    def rule(self, identity: str, what: str, flow: str, messages: list[str], keys: list[str]) -> str | None:
        if not keys:
            return None
        for r in self.rules:  # the same grant twice (the operator node's own call of the planner) once
            if r["id"].startswith(f"{identity}:") and r["flows"] == [flow] and r["messages"] == messages \
                    and r["key_exprs"] == keys:
                return r["id"]
        rid = f"{identity}:{what}"
        self.rules.append({"id": rid, "permission": "allow", "flows": [flow], "messages": messages,
                           "key_exprs": keys})
        return rid

    def identity(self, identity: str, rule_ids: list[str | None]) -> None:
        ids = list(dict.fromkeys(r for r in rule_ids if r))
        if not ids:
            return
        sid = f"{identity}"
        self.subjects.append({"id": sid, "cert_common_names": [identity]})
        self.policies.append({"id": f"{identity}:policy", "rules": ids, "subjects": [sid]})


def _node_rules(b: _Builder, ns: str, name: str, ports: dict[str, dict[str, str]]) -> list[str | None]:
    outputs = set(ports["outputs"].values())
    inputs = set(ports["inputs"].values())
    serves = set(ports["serves"].values())
    calls = set(ports["calls"].values())
    if name == RECORDER_NODE:
        inputs.add("**")
    publish = outputs | {f"status/{name}"}
    for key in serves:
        publish |= {f"rpc/request/{key}", f"rpc/reply/{key}"}
    return [
        b.rule(name, "publish", "ingress", ["put"], _keys(ns, publish)),
        b.rule(name, "subscribe", "ingress", ["declare_subscriber"], _keys(ns, inputs)),
        b.rule(name, "receive", "egress", ["put"], _keys(ns, inputs)),
        b.rule(name, "serve", "ingress", ["declare_queryable", "reply"], _keys(ns, serves)),
        b.rule(name, "answer", "egress", ["query"], _keys(ns, serves)),
        b.rule(name, "call", "ingress", ["query"], _keys(ns, calls)),
        b.rule(name, "replies", "egress", ["reply"], _keys(ns, calls)),
        b.rule(name, "liveliness", "ingress", ["liveliness_token"], [f"{ns}/nodes/{name}"]),
        b.rule(name, "subscribers", "egress", ["declare_subscriber"], [f"{ns}/**"]),
        b.rule(name, "queryables", "egress", ["declare_queryable"], _keys(ns, calls)),
    ]


def generate(graph: PortGraph) -> dict:
    """The ``access_control`` section of the router's Zenoh config for ``graph`` (see the module
    docstring). Deterministic: the same graph gives the same dict, rules in node order."""
    ns = graph.namespace
    b = _Builder()
    for name, ports in graph.nodes.items():
        rules = _node_rules(b, ns, name, ports)
        if name == OPERATOR_IDENTITY:
            rules += _operator_rules(b, graph)
        b.identity(name, rules)
    if OPERATOR_IDENTITY not in graph.nodes:
        b.identity(OPERATOR_IDENTITY, _operator_rules(b, graph))
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": b.rules,
        "subjects": b.subjects,
        "policies": b.policies,
    }


def _operator_rules(b: _Builder, graph: PortGraph) -> list[str | None]:
    ns = graph.namespace
    services = set(graph.nodes.get(PLANNER_NODE, {}).get("serves", {}).values())
    services |= set(graph.nodes.get(EXECUTOR_NODE, {}).get("serves", {}).values())  # glovebox pick
    asked = _keys(ns, services) + [keys.operator_proposal_list(ns)]  # glovebox approve --list
    who = OPERATOR_IDENTITY
    return [
        b.rule(who, "ask-planner", "ingress", ["query"], asked),
        b.rule(who, "planner-replies", "egress", ["reply"], asked),
        b.rule(who, "command", "ingress", ["put"], operator_command_keys(ns)),
        b.rule(who, "watch-status", "ingress", ["declare_subscriber"], [f"{ns}/status/*"]),
        b.rule(who, "status", "egress", ["put"], [f"{ns}/status/*"]),
        b.rule(who, "watch-nodes", "ingress", ["declare_liveliness_subscriber", "liveliness_query"],
               [f"{ns}/nodes/*"]),
        b.rule(who, "nodes", "egress", ["liveliness_token"], [f"{ns}/nodes/*"]),
        b.rule(who, "subscribers", "egress", ["declare_subscriber"], [f"{ns}/**"]),
        b.rule(who, "planner-queryables", "egress", ["declare_queryable"], asked),
    ]


def policy_for_pipeline(pipeline_path: str | Path) -> dict:
    """``generate(read_port_graph(pipeline_path))``."""
    return generate(read_port_graph(pipeline_path))


def policy_json(policy: dict) -> str:
    """The policy as indented JSON (valid JSON5), as ``glovebox acl show`` prints it."""
    return json.dumps(policy, indent=2)


ACL_LOG_TARGET = "zenoh::net::routing::interceptor::access_control"
"""Zenoh's log target for access decisions; denials are written at trace level, so the router needs
``RUST_LOG=<its usual level>,zenoh::net::routing::interceptor::access_control=trace`` for them to show."""

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_DECISION = re.compile(r"(?P<cached>Using cached result: )?(?P<zid>[0-9a-f]+)(?: on (?P<subject>\S+))? is "
                       r"(?P<verdict>authorized|unauthorized) to (?P<action>.+?) on (?P<key>\S+)\s*$")
_CACHING = re.compile(r"caching permissions for `(?P<key>[^`]*)`")
_THREAD = re.compile(r"ThreadId\((\d+)\)")
_CN = re.compile(r"CertCommonName\(([^)]*)\)")


@dataclass(frozen=True)
class Denial:
    """One message the router's access control dropped: who (Zenoh id, certificate common name when
    known), what (e.g. "Put (ingress)") and on which key."""

    zid: str
    identity: str
    action: str
    key: str


class DenialLog:
    """Reads the router's access-control log lines (``ACL_LOG_TARGET`` at trace level) and keeps the
    real denials.

    Zenoh logs two kinds of decision lines. When it first sees a key on a link it precomputes the
    verdict of every message kind ("caching permissions for `KEY`" followed by one line per kind, on
    the same thread): those are not attempts and are skipped. An actual decision is then logged as
    "Using cached result: ZID is unauthorized to ..." (naming only the Zenoh id, mapped back to the
    common name seen in earlier lines of that link), or, for a message with no cached key (a query),
    in full as "ZID on ...CertCommonName(NAME)... is unauthorized to ...".
    """

    def __init__(self) -> None:
        self.names: dict[str, str] = {}
        self.denials: list[Denial] = []
        self._caching: dict[str, str] = {}

    def feed(self, line: str) -> Denial | None:
        line = _ANSI.sub("", line)
        thread = _THREAD.search(line)
        tid = thread.group(1) if thread else ""
        caching = _CACHING.search(line)
        if caching:
            self._caching[tid] = caching.group("key")
            return None
        match = _DECISION.search(line)
        if not match:
            return None
        zid, key = match.group("zid"), match.group("key")
        cn = _CN.search(match.group("subject") or "")
        if cn:
            self.names[zid] = cn.group(1)
        if not match.group("cached") and self._caching.get(tid) == key:
            return None  # a precomputed verdict, not an attempt
        self._caching.pop(tid, None)
        if match.group("verdict") != "unauthorized":
            return None
        denial = Denial(zid=zid, identity=self.names.get(zid, ""), action=match.group("action"), key=key)
        self.denials.append(denial)
        return denial
