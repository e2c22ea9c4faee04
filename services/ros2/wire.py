"""The ROS 2 side of the bridge on a Zenoh session, in either wire mode.

``rmw_zenoh``: every publisher puts on its rmw_zenoh data key with the attachment, every
subscriber listens with ``*`` in the hash segment and drops samples without a valid attachment
(as rmw_zenoh's own subscriptions do), and the node, its publishers and subscriptions declare
liveliness tokens, so ``ros2 node list`` / ``ros2 topic list`` / ``ros2 topic echo`` see them.
``bridge``: zenoh-bridge-ros2dds routes the topic name as the key, CDR only.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable

import zenoh

from services.ros2 import names
from services.ros2.cdr import hash_segment
from services.ros2.rejects import RejectTally, RosInputError
from services.ros2.settings import Ros2Settings
from shared.bus import wait_for_matching
from shared.delivery import Closer, guarded


class RosPublisher:
    """One ROS topic out; ``put`` takes CDR bytes and adds the attachment where the wire wants one."""

    def __init__(self, session: zenoh.Session, key: str, gid: bytes | None, reliable: bool) -> None:
        self.key = key
        self._gid = gid
        self._sequence = itertools.count(1)
        self._lock = threading.Lock()
        congestion = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
        self._publisher = session.declare_publisher(key, congestion_control=congestion, express=True)
        self.sent = 0

    def put(self, payload: bytes, wall_ns: int | None = None) -> None:
        attachment = None
        with self._lock:  # sequence numbers in the order of the puts
            if self._gid is not None:
                attachment = names.Attachment(next(self._sequence), wall_ns or time.time_ns(), self._gid).encode()
            self._publisher.put(payload, attachment=attachment)
            self.sent += 1

    def wait_for_subscribers(self, timeout: float) -> bool:
        return wait_for_matching(self._publisher, timeout)

    def close(self) -> None:
        self._publisher.undeclare()


class RosWire:
    """Declares ROS publishers and subscriptions on ``session`` following ``settings.wire``."""

    def __init__(self, session: zenoh.Session, settings: Ros2Settings, rejects: RejectTally) -> None:
        self.session = session
        self.settings = settings
        self.rejects = rejects
        self.rmw = settings.wire == "rmw_zenoh"
        self.identity = names.NodeIdentity(zid=str(session.info.zid()), domain_id=settings.domain_id,
                                           node_name=settings.node_name, namespace=settings.namespace)
        self._entity_ids = itertools.count(1)
        self._closers: list[Callable[[], None]] = []
        if self.rmw:
            self._token(self.identity.node_token())

    def topic(self, name: str) -> str:
        return names.fully_qualified(name, self.settings.namespace)

    def _token(self, key: str) -> None:
        token = self.session.liveliness().declare_token(key)
        self._closers.append(token.undeclare)

    def _entity(self, kind: names.EntityKind, topic: str, msgtype: str) -> str:
        token = self.identity.entity_token(next(self._entity_ids), kind, topic, msgtype,
                                           hash_segment(msgtype, self.settings.distro),
                                           self.settings.qos_depth, self.settings.qos_reliability)
        self._token(token)
        return token

    def publisher(self, name: str, msgtype: str, *, reliable: bool | None = None) -> RosPublisher:
        topic = self.topic(name)
        reliable = self.settings.qos_reliability == "reliable" if reliable is None else reliable
        if self.rmw:
            key = names.rmw_data_key(self.settings.domain_id, topic, msgtype,
                                     hash_segment(msgtype, self.settings.distro))
            publisher = RosPublisher(self.session, key, names.gid_of(self._entity("MP", topic, msgtype)), reliable)
        else:
            publisher = RosPublisher(self.session, names.bridge_key(topic), None, reliable)
        self._closers.append(publisher.close)
        return publisher

    def subscribe(self, name: str, msgtype: str, callback: Callable[[bytes], None]) -> Closer:
        """``callback(cdr_payload)`` for every valid sample of the topic, until closed."""
        topic = self.topic(name)
        if self.rmw:
            key = names.rmw_subscription_key(self.settings.domain_id, topic, msgtype)
            self._entity("MS", topic, msgtype)
        else:
            key = names.bridge_key(topic)

        def on_sample(sample: zenoh.Sample) -> None:
            if self.rmw:
                raw = sample.attachment
                try:
                    names.Attachment.decode(None if raw is None else raw.to_bytes())
                except names.WireError as error:
                    self.rejects.reject(topic, RosInputError("bad-attachment", str(error)))
                    return
            callback(sample.payload.to_bytes())

        subscriber = self.session.declare_subscriber(key, guarded(on_sample, key))
        handle = Closer(subscriber.undeclare)
        self._closers.append(handle.close)
        return handle

    def close(self) -> None:
        for close in reversed(self._closers):
            close()
        self._closers.clear()

    def __enter__(self) -> RosWire:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
