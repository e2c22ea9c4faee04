"""Body re-identification in the re-id service: found back-turned at PL 2 and after a restart from
the stored gallery, refused for a look-alike and when a face says no, refreshed at PL 0; the
decision travels in ``Reacquired`` and Health."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from services.reid.body import describe
from services.reid.core import ReidCore
from services.reid.faces import EMBEDDING_DIM, Face
from services.reid.gallery import Gallery, load_gallery, save_gallery
from services.reid.people import find_people
from services.reid.service import ReidService
from services.reid.settings import ReidSettings
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, PersonLost, Reacquired, RGBDFrame, TargetInit, TargetTrack
from shared.settings import BusSettings
from tests.services.reid.people_studio import PeopleStudio, Placed, depth_m, looks

STEP_S = 1 / 6
"""One search per frame (the search rate)."""
SETTINGS = ReidSettings()
UNIT = np.eye(EMBEDDING_DIM, dtype=np.float32)


class FakeFaces:
    """A face pipeline that finds the faces it is told to (with the embeddings it is told to)."""

    recognizer_sha256 = "fake"

    def __init__(self) -> None:
        self.faces: list[tuple[Face, np.ndarray]] = []

    def warm_up(self) -> None:
        pass

    def detect(self, rgb: np.ndarray) -> list[Face]:
        return [face for face, _ in self.faces]

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray:
        return next(e for f, e in self.faces if f is face)


@pytest.fixture(scope="module")
def studio() -> PeopleStudio:
    return PeopleStudio(seed=5)


@pytest.fixture(scope="module")
def stored(studio: PeopleStudio) -> Gallery:
    """A gallery as enrolment leaves it: her face, and her body seen front-on at 1.8-2.4 m."""
    vectors = []
    for x in (1.8, 2.1, 2.4):
        frame = studio.frame([(looks("distractor", "target"), x, 0.0, 180.0)])
        (segment,) = find_people(depth_m(frame), frame.rgb, frame.intrinsics, SETTINGS.mount, SETTINGS.body.people)
        vectors.append(describe(segment, SETTINGS.body.look).vector())
    return Gallery("her", UNIT[:2], "fake", body_looks=np.stack(vectors), body_anchors=3)


@dataclass
class Rig:
    bus: MemoryBus
    service: ReidService
    core: ReidCore
    faces: FakeFaces
    studio: PeopleStudio
    now: float = 100.0
    seq: int = 0

    def __post_init__(self) -> None:
        keys = self.bus.keys
        self.frames = self.bus.publisher(keys.frames)
        self.tracks = self.bus.publisher(keys.tracks)
        self.reacquired = self.bus.queue(keys.reacquired)
        self.inits = self.bus.queue(keys.target_init)

    def step(self, people: list[Placed], pl: PersonLost | None, box: Box | None = None, lag: int = 0) -> RGBDFrame:
        """A frame, and the tracker's answer (``pl``) about the frame ``lag`` frames before it."""
        self.seq += 1
        frame = self.studio.frame(people, seq=self.seq, gait=1.0 + self.seq)
        if pl is not None:
            tracked = self.seq - lag
            self.tracks.put(TargetTrack(stamp_ns=tracked * 33_333_333, seq=self.seq, frame_seq=tracked, track_id=1,
                                        box=box or Box(x=300, y=150, w=40, h=80), center=(320.0, 190.0),
                                        depth_m=-1.0 if box is None else 3.2, psr=5.0, psr_aver=6.0, pl=pl,
                                        learned=pl == 0, latency_ms=5.0))
        self.frames.put(frame)
        self.service.poll(timeout=0.0)
        self.now += STEP_S
        return frame


@contextmanager
def rig(tmp_path: Path, gallery: Gallery | None, studio: PeopleStudio) -> Iterator[Rig]:
    settings = SETTINGS.model_copy(update={"gallery_path": tmp_path / "gallery.npz"})
    faces = FakeFaces()
    core = ReidCore(settings, faces, gallery)
    bus = MemoryBus()
    state = Rig(bus, None, core, faces, studio)  # type: ignore[arg-type]  # the service needs the clock below
    with ServiceRuntime("reid", BusSettings(), bus=bus, handle_signals=False) as rt, \
            ReidService(rt, core, settings, lambda: state.now) as service:
        state.service = service
        state.__post_init__()
        yield state


BACK_TURNED: Placed = (looks("distractor", "target"), 3.2, -0.4, 10.0)
LOOKALIKE: Placed = (looks("distractor", "lookalike"), 2.6, -0.6, -20.0)


def test_back_turned_at_pl_two_she_is_reacquired_by_her_body(tmp_path: Path, stored: Gallery,
                                                             studio: PeopleStudio) -> None:
    with rig(tmp_path, stored, studio) as r:
        for _ in range(6):
            r.step([BACK_TURNED], pl=2)
            found: list[Reacquired] = r.reacquired.drain()
            if found:
                break
        assert len(found) == 1, f"no body match: {r.core.body.last_decision}"
        message = found[0]
        assert message.cue == "body" and message.body_score is not None and message.body_score >= 0.9
        assert message.body_margin == pytest.approx(message.body_score - max(message.body_next_best or 0.0,
                                                                              message.body_risk or 0.0))
        assert "accepted" in message.reason and "3 matches in a row" in message.reason
        # her upper body, 3.2 m away: head top just below the image centre (the camera looks 10 deg up),
        # down to her hips ~0.75 m lower (~135 px)
        assert 300 < message.box.center[0] < 420 and 235 < message.box.y < 275 and 110 < message.box.h < 190
        assert "body accepted" in r.service.rt.health().detail


def test_a_look_alike_alone_is_never_taken_for_her(tmp_path: Path, stored: Gallery, studio: PeopleStudio) -> None:
    with rig(tmp_path, stored, studio) as r:
        for _ in range(8):
            r.step([LOOKALIKE], pl=2)
        assert r.reacquired.drain() == [] and r.inits.drain() == []
        decision = r.core.body.last_decision
        assert decision is not None and not decision.accepted and "score below" in decision.reason
        assert "body refused" in r.service.rt.health().detail


def _face_on_her_head(studio: PeopleStudio, landmarks: np.ndarray, size: float = 44.0) -> tuple[Face, np.ndarray]:
    """A face that is not hers (UNIT[5]), ``size`` px wide, on the back-turned target's head, with these
    landmarks."""
    frame = studio.frame([BACK_TURNED])
    (segment,) = find_people(depth_m(frame), frame.rgb, frame.intrinsics, SETTINGS.mount, SETTINGS.body.people)
    x, y, w, h = segment.head_box
    return Face((x + w * 0.2, y + h * 0.2, size, size), landmarks, 0.9), UNIT[5]


def test_a_face_that_is_not_hers_vetoes_the_body_and_raises_the_risk(tmp_path: Path, stored: Gallery,
                                                                     studio: PeopleStudio) -> None:
    with rig(tmp_path, stored, studio) as r:
        r.faces.faces = [_face_on_her_head(studio, np.zeros((5, 2)))]
        for _ in range(6):
            r.step([BACK_TURNED], pl=2)
        assert r.reacquired.drain() == []
        decision = r.core.body.last_decision
        assert decision is not None and "a face on it is not the enrolled one" in decision.reason
        assert r.core.body.gallery.risk > 0.9   # whoever wears this look now needs more than it


PROFILE = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 5.0], [0.0, 10.0], [10.0, 10.0]])  # nose 1.5 eyes off


@pytest.mark.parametrize(("landmarks", "size"), [(PROFILE, 44.0), (np.zeros((5, 2)), 30.0)],
                         ids=["near-profile", "too-small-for-a-verdict"])
def test_a_face_that_says_too_little_vetoes_nothing_and_leaves_the_risk(
        tmp_path: Path, stored: Gallery, studio: PeopleStudio, landmarks: np.ndarray, size: float) -> None:
    """Her own face turned sideways scores low, and so may a 30 px one (the face search matches from
    20 px); neither may veto her body, nor set the risk to her score."""
    with rig(tmp_path, stored, studio) as r:
        r.faces.faces = [_face_on_her_head(studio, landmarks, size)]
        risk_before = r.core.body.gallery.risk
        for _ in range(6):
            r.step([BACK_TURNED], pl=2)
        decision = r.core.body.last_decision
        assert decision is not None and "a face on it is not the enrolled one" not in decision.reason
        assert r.core.body.gallery.risk == risk_before


def test_after_a_restart_the_stored_gallery_finds_her_by_her_body(tmp_path: Path, stored: Gallery,
                                                                  studio: PeopleStudio) -> None:
    path = tmp_path / "stored.npz"
    save_gallery(stored, path)
    again = load_gallery(path, "fake")
    assert again.body_looks is not None and again.body_looks.shape == stored.body_looks.shape  # type: ignore[union-attr]
    assert again.body_anchors == 3
    with rig(tmp_path, again, studio) as r:   # re-id restarted: no tracker reports yet
        inits: list[TargetInit] = []
        for _ in range(20):
            r.step([BACK_TURNED], pl=None)
            inits += r.inits.drain()
            if inits:
                break
        assert len(inits) == 1 and inits[0].source == "reid" and 300 < inits[0].box.center[0] < 420


def test_her_look_is_refreshed_only_while_the_tracker_is_sure(tmp_path: Path, stored: Gallery,
                                                              studio: PeopleStudio) -> None:
    with rig(tmp_path, stored, studio) as r:
        frame = studio.frame([BACK_TURNED])
        (segment,) = find_people(depth_m(frame), frame.rgb, frame.intrinsics, SETTINGS.mount, SETTINGS.body.people)
        bx, by, bw, bh = segment.box
        box = Box(x=bx - 5, y=by - 5, w=bw + 10, h=bh + 10)
        before = len(r.core.body.gallery)
        for _ in range(8):
            r.step([BACK_TURNED], pl=1, box=box)        # not sure: nothing learned
        assert len(r.core.body.gallery) == before
        # PL 0 and learning: one look a second, of the frame the track is about; re-id reads frames
        # only once a look is due, so each comes when the track of such a frame does (lag frames later)
        for _ in range(15):
            r.step([BACK_TURNED, (looks("group_stop", "bystander_b"), 2.6, -1.1, 180.0)], pl=0, box=box, lag=2)
        assert len(r.core.body.gallery) == before + 3   # due at 0, 1 and 2 s
        assert 0.05 < r.core.body.gallery.risk < 0.6     # the bystander beside her, in other clothes
        stored_now = load_gallery(tmp_path / "gallery.npz", "fake")
        assert stored_now.body_looks is not None and len(stored_now.body_looks) == before + 1
        # stored with the first new look (then at most every body_save_s): its risk is no newer
        assert 0.0 <= stored_now.body_risk <= r.core.body.gallery.risk


def test_a_restarted_tracker_gets_her_back_by_her_body(tmp_path: Path, stored: Gallery,
                                                       studio: PeopleStudio) -> None:
    """The tracker was SIGKILLed while she walked away (no face): its new process gets a target."""
    with rig(tmp_path, stored, studio) as r:
        for _ in range(3):
            r.step([BACK_TURNED], pl=0)
        r.service._on_alive("tracker", False)   # the launcher's restart, as re-id sees it
        r.service._on_alive("tracker", True)
        inits: list[TargetInit] = []
        for _ in range(8):
            r.step([BACK_TURNED], pl=None)
            inits += r.inits.drain()
            if inits:
                break
        assert len(inits) == 1 and 300 < inits[0].box.center[0] < 420 and r.reacquired.drain() == []
