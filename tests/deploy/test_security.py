"""The security suite: attacks on the secure deployment (``deploy.secure init``), real Zenoh
sessions through a real router on a loopback TLS port.

Witnesses stand for what must not be reached: the base (sim and ros2 subscribed to cmd_vel),
the tracker (subscribed to reid/init and reid/reacquired, answering tracker/init), re-id's enrol
queryable, the monitor (health, liveliness) and the recorder (every key). Each attacker sends
well-formed messages with its own sequence numbers; a positive control of the legitimate role
arrives afterwards, so an empty witness means "dropped", not "not yet routed".
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from deploy.secure.bundle import BundleRequest, make_bundle, service_config_path
from deploy.secure.roles import CLIENT_ROLES
from shared.codec import encode
from shared.schemas import EnrolRequest, Health
from shared.settings import free_tcp_port
from tests.deploy.secure_deployment import (
    KEYS,
    SecureDeployment,
    Witness,
    command,
    frame,
    init,
    start_deployment,
    wait_until,
    witnesses,
)

pytestmark = pytest.mark.integration

ATTACKERS = [role for role in CLIENT_ROLES if role != "motion"]
TRACKER_INITIALISERS = {"reid", "operator"}
FRAME_READERS = {"tracker", "reid", "motion", "recorder", "viewer", "operator"}   # motion: depth obstacles
CONTROLS = iter(range(900_000, 1_000_000))


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SecureDeployment]:
    deployment = start_deployment(tmp_path_factory.mktemp("secure"), free_tcp_port())
    assert deployment.router is not None
    with deployment.router:
        yield deployment


@pytest.fixture(scope="module")
def witness(deployment: SecureDeployment) -> Iterator[Witness]:
    witness = witnesses(deployment)
    time.sleep(0.3)  # the declarations reach the router
    yield witness
    witness.close()


def attack(session: zenoh.Session, seq: int) -> int:
    """Everything that could drive the base, initialise the tracker or fake a service; returns
    the number of replies the attacker got to its queries."""
    publisher = session.declare_publisher(KEYS.cmd_vel.key)
    for _ in range(3):
        publisher.put(command(seq))
        session.put(KEYS.cmd_vel.key, command(seq))
        session.put(KEYS.target_init.key, init(seq))
        session.put(KEYS.reacquired.key, init(seq))  # wrong type, but the router never looks
        session.put(KEYS.health("motion").key, encode(Health(
            stamp_ns=time.time_ns(), seq=seq, service="motion", state="running",
            frames_in=1, frames_out=1, dropped=0, rejected=0)))
        time.sleep(0.02)
    token = session.liveliness().declare_token(KEYS.alive("motion"))
    replies = [reply for key, payload in ((KEYS.tracker_init.key, init(seq, "operator")),
                                          (KEYS.enrol.key, encode(EnrolRequest(stamp_ns=1, seq=seq))))
               for reply in session.get(key, payload=payload, timeout=0.6) if reply.ok is not None]
    publisher.undeclare()
    time.sleep(0.2)
    token.undeclare()
    return len(replies)


def control(deployment: SecureDeployment, witness: Witness) -> None:
    """Motion's command and re-id's init arrive: the router routes, the attacker's did not."""
    seq = next(CONTROLS)
    with deployment.open("motion") as motion, deployment.open("reid") as reid:
        assert wait_until(lambda: (motion.put(KEYS.cmd_vel.key, command(seq)),
                                   reid.put(KEYS.target_init.key, init(seq)),
                                   seq in witness.seqs(KEYS.cmd_vel.key)
                                   and seq in witness.seqs(KEYS.target_init.key))[-1], 5)
        time.sleep(0.2)


def delivered(witness: Witness, seq: int) -> dict[str, int]:
    with witness.lock:
        return {key: seqs.count(seq) for key, seqs in witness.seen.items() if seq in seqs}


def test_without_credentials_nobody_gets_a_session(deployment: SecureDeployment) -> None:
    """(a) plain TCP to the TLS port; TLS with the CA but no certificate, user or password;
    a certificate but no password; a password but no certificate (mutual TLS)."""
    short = {"transport/unicast/open_timeout": 2000}
    attempts = {
        "plain tcp": deployment.config("viewer", **short, **{"connect/endpoints": [
            f"tcp/127.0.0.1:{deployment.port}"], "transport/link/protocols": ["tcp"]}),
        "tls, nothing else": deployment.config("viewer", **short, **{
            "transport/link/tls/connect_certificate": None, "transport/link/tls/connect_private_key": None,
            "transport/auth/usrpwd/user": None, "transport/auth/usrpwd/password": None}),
        "certificate, no password": deployment.config("motion", **short, **{
            "transport/auth/usrpwd/user": None, "transport/auth/usrpwd/password": None}),
        "password, no certificate": deployment.config("motion", **short, **{
            "transport/link/tls/connect_certificate": None, "transport/link/tls/connect_private_key": None}),
    }
    for what, config in attempts.items():
        with pytest.raises(zenoh.ZError):
            zenoh.open(config).close()
            pytest.fail(f"{what}: the router accepted the session")


def test_a_wrong_password_or_a_foreign_certificate_gets_no_session(
        deployment: SecureDeployment, tmp_path: Path) -> None:
    """(b) motion's certificate with a wrong password, an unknown user, the password of another
    role; motion's password with the certificate of another robot's CA."""
    other = make_bundle(BundleRequest(out=tmp_path / "robot2", robot_id="robot1"))
    foreign = tmp_path / "robot2" / "motion"
    for what, overrides in {
        "wrong password": {"transport/auth/usrpwd/password": "not-the-password"},
        "unknown user": {"transport/auth/usrpwd/user": "admin"},
        "viewer's password for motion": {"transport/auth/usrpwd/password": deployment.passwords["viewer"]},
        "another robot's password": {"transport/auth/usrpwd/password": other["motion"]},
        "another robot's certificate": {"transport/link/tls/connect_certificate": str(foreign / "motion.pem"),
                                        "transport/link/tls/connect_private_key": str(foreign / "motion-key.pem")},
    }.items():
        with pytest.raises(zenoh.ZError):
            deployment.open("motion", **{"transport/unicast/open_timeout": 2000}, **overrides).close()
            pytest.fail(f"{what}: the router accepted the session")


@pytest.mark.parametrize("role", ATTACKERS)
def test_no_credential_but_motions_drives_the_base_and_only_reid_and_operator_init_the_tracker(
        deployment: SecureDeployment, witness: Witness, role: str) -> None:
    """(c) and (d): every other role's own credential. Also: nobody fakes motion's health or
    liveliness (the healthcheck and the monitor trust those)."""
    seq = 1000 + ATTACKERS.index(role)
    tokens_before = len(witness.alive)
    with deployment.open(role) as session:
        replies = attack(session, seq)
    control(deployment, witness)
    got = delivered(witness, seq)
    assert KEYS.cmd_vel.key not in got, f"{role} delivered a command to the base: {got}"
    assert (KEYS.reacquired.key in got) == (role == "reid"), got
    assert KEYS.health("motion").key not in got, f"{role} faked motion's health: {got}"
    assert KEYS.alive("motion") not in witness.alive[tokens_before:], f"{role} faked motion's liveliness"
    initialised = {key for key in (KEYS.target_init.key, KEYS.tracker_init.key) if key in got}
    if role in TRACKER_INITIALISERS:
        assert initialised == {KEYS.target_init.key, KEYS.tracker_init.key}, got
    else:
        assert not initialised, f"{role} initialised the tracker: {got}"
    enrolled = KEYS.enrol.key in got
    assert enrolled == (role == "operator"), got
    assert replies == (role in TRACKER_INITIALISERS) + (role == "operator")


def test_motions_credential_drives_the_base_and_nothing_else(
        deployment: SecureDeployment, witness: Witness) -> None:
    """The positive case the suite stands on: motion's commands arrive, its other attacks do not."""
    with deployment.open("motion") as session:
        replies = attack(session, 2000)
    control(deployment, witness)
    got = delivered(witness, 2000)
    assert got.get(KEYS.cmd_vel.key, 0) >= 6 * 2, got  # 6 puts, to the sim and to the ros2 bridge
    assert set(got) == {KEYS.cmd_vel.key, KEYS.health("motion").key}, got  # and its own health
    assert KEYS.alive("motion") in witness.alive  # the liveliness witness sees a real token
    assert replies == 0


def test_the_viewer_reads_but_nothing_it_sends_gets_anywhere(
        deployment: SecureDeployment, witness: Witness) -> None:
    """(d) every topic and queryable of the robot, put and asked by the viewer: the recorder
    (which reads every key) and the queryables see none of it; the viewer does get the data."""
    topics = [name for name in dir(KEYS) if not name.startswith("_")]
    keys = {getattr(KEYS, name).key for name in topics if hasattr(getattr(KEYS, name, None), "schema")
            and "*" not in getattr(KEYS, name).key}
    keys |= {KEYS.health(name).key for name in CLIENT_ROLES if name != "viewer"}
    received: list[str] = []
    with deployment.open("viewer") as viewer, deployment.open("tracker") as tracker:
        viewer.declare_subscriber(KEYS.tracks.key, lambda sample: received.append(str(sample.key_expr)))
        for key in sorted(keys):
            viewer.put(key, command(3000))
        for key in (KEYS.tracker_init.key, KEYS.enrol.key):
            assert not [reply for reply in viewer.get(key, payload=init(3000), timeout=0.6) if reply.ok]
        assert wait_until(lambda: (tracker.put(KEYS.tracks.key, command(3001)), bool(received))[1], 5)
    control(deployment, witness)
    assert delivered(witness, 3000) == {}


def test_camera_frames_reach_only_the_roles_that_look_at_the_image(
        deployment: SecureDeployment, witness: Witness) -> None:
    """Every role subscribes to the frames (exactly and with a wildcard); a camera publishes from a
    session of its own (a session hands its own puts to its own subscribers, router or not)."""
    got: dict[str, int] = dict.fromkeys(CLIENT_ROLES, 0)
    sessions = {role: deployment.open(role) for role in CLIENT_ROLES}
    camera = deployment.open("camera")
    try:
        for role, session in sessions.items():
            def count(_sample: zenoh.Sample, role: str = role) -> None:
                got[role] += 1
            session.declare_subscriber(KEYS.frames.key, count)
            session.declare_subscriber("humanfollow/**", count)
        assert wait_until(lambda: (camera.put(KEYS.frames.key, frame(4000)),
                                   all(got[role] for role in FRAME_READERS))[1], 5)
        for _ in range(5):
            camera.put(KEYS.frames.key, frame(4000))
        time.sleep(0.5)
    finally:
        for session in (camera, *sessions.values()):
            session.close()
    assert {role for role, count in got.items() if count} == FRAME_READERS


def test_a_peer_cannot_bypass_the_router(deployment: SecureDeployment, witness: Witness) -> None:
    """(e) a peer, not a client: without credentials it gets no session; with the viewer's it
    listens on loopback for services to come to it, which none does (they are clients and know
    only the router), and what it sends is dropped by the router like the viewer's."""
    # a peer's session opens even when no connection does: what counts is that none does
    stranger = deployment.config("viewer", mode="peer", **{
        "transport/auth/usrpwd/user": None, "transport/auth/usrpwd/password": None,
        "transport/link/tls/connect_certificate": None, "transport/link/tls/connect_private_key": None})
    for what, config in {"no credentials": stranger,
                         "viewer certificate, wrong password": deployment.config(
                             "viewer", mode="peer", **{"transport/auth/usrpwd/password": "guess"})}.items():
        with zenoh.open(config) as peer:
            attack(peer, 5000)
            assert list(peer.info.routers_zid()) == [] and list(peer.info.peers_zid()) == [], what
    trap = free_tcp_port()
    with deployment.open("viewer", mode="peer", **{"listen/endpoints": [f"tcp/127.0.0.1:{trap}"],
                                                   "transport/link/protocols": ["tls", "tcp"],
                                                   "scouting/gossip/enabled": True}) as peer:
        attack(peer, 5000)
        time.sleep(1.0)
        assert list(peer.info.peers_zid()) == [], "a service connected to the attacker's peer"
        assert len(list(peer.info.routers_zid())) == 1
    control(deployment, witness)
    assert delivered(witness, 5000) == {}


def test_every_role_file_is_private_and_names_only_its_own_credential(deployment: SecureDeployment) -> None:
    for role in CLIENT_ROLES:
        path = service_config_path(deployment.bundle, role)
        assert path.stat().st_mode & 0o077 == 0, f"{path} is readable by others"
        text = path.read_text()
        config = json.loads(text[text.index("{"):])
        assert config["transport"]["auth"]["usrpwd"] == {"user": role, "password": deployment.passwords[role]}
        assert all(deployment.passwords[other] not in text for other in CLIENT_ROLES if other != role)


def test_every_allowed_flow_arrives_whole_through_the_acl(deployment: SecureDeployment) -> None:
    """The other side of least privilege: each role's declared publisher on each topic it may put
    reaches every role that reads it, the monitor's ``*/health`` and the recorder's ``**``
    included (a publisher not told of wildcard subscribers would drop its puts)."""
    from deploy.secure.roles import BY_NAME, key_of, readers_of

    readers = {role: deployment.open(role) for role in CLIENT_ROLES}
    got: dict[tuple[str, str], int] = {}
    try:
        for role, session in readers.items():
            for name in BY_NAME[role].reads:
                def count(sample: zenoh.Sample, role: str = role) -> None:
                    key = (role, str(sample.key_expr))
                    got[key] = got.get(key, 0) + 1
                session.declare_subscriber(key_of(KEYS, name), count)
        time.sleep(0.5)
        expected: dict[tuple[str, str], int] = {}
        for role in CLIENT_ROLES:
            topics = [(name, key_of(KEYS, name)) for name in BY_NAME[role].puts]
            topics.append(("all_health", KEYS.health(role).key))
            with deployment.open(role) as session:
                for name, key in topics:
                    publisher = session.declare_publisher(key)
                    for seq in range(5):
                        publisher.put(command(seq))
                    publisher.undeclare()
                    for reader in readers_of(name):
                        expected[(reader, key)] = expected.get((reader, key), 0) + 5
        assert wait_until(lambda: all(got.get(key, 0) >= count for key, count in expected.items()), 10)
    finally:
        for session in readers.values():
            session.close()
    missing = {key: (got.get(key, 0), count) for key, count in expected.items() if got.get(key, 0) < count}
    assert missing == {}
    assert set(got) == set(expected), f"delivered beyond the table: {set(got) - set(expected)}"
