"""The node template: a service declares what it reads, writes and serves, and its settings, once.

    NODE = Node(
        name="motion", summary="follow the tracked person (TargetTrack -> VelocityCommand)",
        settings=MotionSettings, run=run,
        inputs=(Input("tracks", "latest"),), outputs=("cmd_vel",),
    )

    def main(argv=None) -> int:      # services/motion/__main__.py
        return run_node(NODE, argv)

From the declaration come: the command line (``--help`` lists every settings field with its
default, bounds and ``HF_<NODE>_<FIELD>`` variable, see ``shared.cli``), the bus flags, the
process life (``ServiceRuntime``: signals, liveliness, health), the dataflow that
``deploy.dataflow`` checks across launch profiles and prints for the README, and a guard on the
bus: a node that publishes, subscribes or serves a key it did not declare fails at once
(``UndeclaredKey``), in tests on the in-memory bus as in production. Topics are named by their
``shared.keys.Keys`` attribute (``"frames"``, ``"cmd_vel"`` ...), so a declaration cannot name a
key that does not exist.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, Literal, TypeVar

from pydantic import BaseModel

from shared.cli import FieldFlag, SettingsError, add_model_arguments, model_from_args
from shared.keys import Keys, Service, Topic
from shared.settings import add_bus_arguments, bus_settings_from_args

S = TypeVar("S", bound=BaseModel)

Delivery = Literal["latest", "queue", "callback"]
"""latest: only the newest message is kept (frames); queue: every message, in order; callback:
handled on the transport's thread."""

ANY_KEY = "*"
"""An input or output of ``ANY_KEY`` stands for keys chosen at run time (recorder, replay)."""


class UndeclaredKey(RuntimeError):
    """A node used a key its declaration does not list."""


@dataclass(frozen=True)
class Input:
    """A topic the node reads: a ``Keys`` attribute name (or ``ANY_KEY``) and how it is delivered."""

    topic: str
    delivery: Delivery = "queue"
    optional: bool = False
    """True when the node works without it (e.g. ground truth, used only when present)."""


ToolMain = Callable[[list[str]], int]


@dataclass(frozen=True)
class Node(Generic[S]):
    """A service: its name (folder, entry point, compose service), settings and dataflow."""

    name: str
    summary: str
    settings: type[S]
    run: Callable[[Any, S], int | None]
    """``run(runtime, settings)``: the service loop; returns the exit code (None = 0)."""
    inputs: tuple[Input, ...] = ()
    outputs: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()
    """Queryables it answers (``Keys`` attribute names of ``Service`` keys)."""
    calls: tuple[str, ...] = ()
    """Queryables it queries."""
    tools: Mapping[str, ToolMain] = field(default_factory=dict)
    """Sub-commands that do not join the bus (``sim watch``, ``reid export-gallery``)."""
    reads_liveliness: bool = False
    instance_name: str | None = None
    """A settings field whose value names this instance on the bus (several monitors at once)."""

    @property
    def env_prefix(self) -> str:
        return f"HF_{self.name.upper()}"

    def parser(self) -> tuple[argparse.ArgumentParser, list[FieldFlag]]:
        tools = f" (or: {', '.join(self.tools)} -h)" if self.tools else ""
        parser = argparse.ArgumentParser(prog=self.name, description=self.summary + tools)
        flags = add_model_arguments(parser, self.settings, self.env_prefix, title=self.name)
        add_bus_arguments(parser)
        return parser, flags

    def input_topics(self) -> tuple[str, ...]:
        return tuple(i.topic for i in self.inputs)

    def declared_keys(self, keys: Keys) -> tuple[set[str], set[str], set[str]]:
        """(keys it may subscribe to, keys it may publish on, keys it may serve or query)."""
        def key(name: str) -> str:
            value = getattr(keys, name)
            return value.key if isinstance(value, Topic | Service) else str(value)

        subs = {key(i.topic) for i in self.inputs if i.topic != ANY_KEY}
        pubs = {key(o) for o in self.outputs if o != ANY_KEY}
        queries = {key(s) for s in (*self.serves, *self.calls)}
        return subs, pubs, queries

    def check(self) -> None:
        """Every declared name is a key of ``Keys`` (raises ``ValueError`` naming the bad one)."""
        keys = Keys("check")
        for name in (*self.input_topics(), *self.outputs):
            if name != ANY_KEY and not isinstance(getattr(keys, name, None), Topic):
                raise ValueError(f"node {self.name}: {name!r} is not a topic of shared.keys.Keys")
        for name in (*self.serves, *self.calls):
            if not isinstance(getattr(keys, name, None), Service):
                raise ValueError(f"node {self.name}: {name!r} is not a queryable of shared.keys.Keys")


class DeclaredBus:
    """A bus that lets a node use only the keys it declared; everything else passes through."""

    def __init__(self, bus: Any, node: Node[Any]) -> None:
        self._bus = bus
        self._node = node
        self._subs, self._pubs, self._queries = node.declared_keys(bus.keys)
        self._delivery: dict[str, set[str]] = {}
        for i in node.inputs:
            if i.topic != ANY_KEY:
                self._delivery.setdefault(getattr(bus.keys, i.topic).key, set()).add(i.delivery)
        self._any_in = ANY_KEY in node.input_topics()
        self._any_out = ANY_KEY in node.outputs

    def __getattr__(self, name: str) -> Any:
        return getattr(self._bus, name)

    def _fail(self, what: str, key: str) -> None:
        raise UndeclaredKey(f"node {self._node.name} {what} {key!r}, which its declaration does not list")

    def _sub(self, topic: Topic[Any], delivery: Delivery) -> None:
        if not self._any_in and topic.key not in self._subs and not topic.key.endswith("/health"):
            self._fail("subscribes to", topic.key)
        declared = self._delivery.get(topic.key)
        if declared is not None and delivery not in declared:
            raise UndeclaredKey(f"node {self._node.name} reads {topic.key!r} as {delivery}, "
                                f"but its declaration says {' or '.join(sorted(declared))}")

    def publisher(self, topic: Topic[Any], **kwargs: Any) -> Any:
        own_health = topic.key.endswith("/health") and topic.schema.__name__ == "Health"
        if not self._any_out and topic.key not in self._pubs and not own_health:
            self._fail("publishes on", topic.key)
        return self._bus.publisher(topic, **kwargs)

    def put_raw(self, key: str, payload: bytes, **kwargs: Any) -> None:
        if not self._any_out and key not in self._pubs:
            self._fail("publishes on", key)
        self._bus.put_raw(key, payload, **kwargs)

    def latest(self, topic: Topic[Any], **kwargs: Any) -> Any:
        self._sub(topic, "latest")
        return self._bus.latest(topic, **kwargs)

    def queue(self, topic: Topic[Any], *args: Any, **kwargs: Any) -> Any:
        self._sub(topic, "queue")
        return self._bus.queue(topic, *args, **kwargs)

    def subscribe(self, topic: Topic[Any], callback: Any) -> Any:
        self._sub(topic, "callback")
        return self._bus.subscribe(topic, callback)

    def subscribe_raw(self, key_expr: str, callback: Any) -> Any:
        if not self._any_in and key_expr not in self._subs:
            self._fail("subscribes to", key_expr)
        return self._bus.subscribe_raw(key_expr, callback)

    def serve(self, service: Service[Any, Any], handler: Any) -> Any:
        if service.key not in self._queries:
            self._fail("serves", service.key)
        return self._bus.serve(service, handler)

    def request(self, service: Service[Any, Any], *args: Any, **kwargs: Any) -> Any:
        if service.key not in self._queries:
            self._fail("queries", service.key)
        return self._bus.request(service, *args, **kwargs)


def settings_of(node: Node[S], argv: Sequence[str], env: Mapping[str, str] | None = None) -> S:
    """The node's settings from a command line (flags, then ``HF_*`` variables, then defaults)."""
    parser, flags = node.parser()
    args = parser.parse_args(list(argv))
    try:
        return model_from_args(node.settings, flags, args, env)
    except SettingsError as error:
        parser.error(str(error))
        raise  # parser.error exits; this keeps type checkers content


def _relay(source: threading.Event, target: threading.Event) -> None:
    source.wait()
    target.set()


def run_node(node: Node[S], argv: Sequence[str] | None = None, *, env: Mapping[str, str] | None = None,
             bus: Any = None, stop: threading.Event | None = None) -> int:
    """The one runner of every service: parse, read settings once, run inside a ``ServiceRuntime``.

    ``bus`` (e.g. a ``MemoryBus``) and ``stop`` (set it to end the run) are for tests.
    """
    from shared.runtime import ServiceRuntime  # the runtime imports the bus; keep ``--help`` light

    arguments = list(sys.argv[1:] if argv is None else argv)
    if arguments[:1] and arguments[0] in node.tools:
        return node.tools[arguments[0]](arguments[1:])
    parser, flags = node.parser()
    args = parser.parse_args(arguments)
    try:
        settings = model_from_args(node.settings, flags, args, env)
        bus_settings = bus_settings_from_args(args, env)
    except (SettingsError, ValueError) as error:
        parser.error(str(error))
    name = str(getattr(settings, node.instance_name)) if node.instance_name else node.name
    with ServiceRuntime(name, bus_settings, bus=bus, node=node) as runtime:
        if stop is not None:
            threading.Thread(target=_relay, args=(stop, runtime.stopping), daemon=True).start()
        code = node.run(runtime, settings)
    logging.getLogger("humanfollow.node").debug("%s: exit %s", node.name, code)
    return 0 if code is None else int(code)
