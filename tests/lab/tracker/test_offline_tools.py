"""The offline tools: the synthetic distractor scene and the replay evaluation of a recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lab.tracker.replay_eval import main as replay_main
from lab.tracker.results_io import read_messages
from lab.tracker.scenes import DistractorScene, SceneSettings
from shared.codec import encode
from shared.keys import Keys
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.schemas import Box, CameraIntrinsics, GroundTruth, RGBDFrame, TargetTrack
from tests.services.tracker.synthetic import HEIGHT, WIDTH, scene, target_box


def test_distractor_scene_covers_then_uncovers_the_target() -> None:
    s = DistractorScene(SceneSettings(distractor_stop=10))
    assert s.visible_fraction(0) == 1.0
    assert s.visible_fraction(s.arrive + 2) < 0.5  # standing in front (the target sways +-6 px)
    assert s.visible_fraction(s.leave + 40) == 1.0
    rgb, depth = s.frame(s.arrive + 2)
    _, y, _, h = (int(v) for v in s.target_box(s.arrive + 2))
    assert rgb.shape == (240, 320, 3) and depth.dtype == np.uint16
    assert depth[y + h // 2, s.cover_x + 20] == 1200  # the distractor is nearer than the target
    assert s.frame(5)[1][y + h // 2, int(s.target_box(5)[0]) + 20] == 2000
    assert np.array_equal(s.frame(7)[0], DistractorScene(SceneSettings(distractor_stop=10)).frame(7)[0])


def test_replay_eval_over_a_small_recording(tmp_path: Path, capsys) -> None:
    keys = Keys("robot1")
    intrinsics = CameraIntrinsics(fx=300.0, fy=300.0, cx=WIDTH / 2, cy=HEIGHT / 2, width=WIDTH, height=HEIGHT)
    writer = RecordingWriter(WriterSettings(path=tmp_path / "rec.mcap"))
    for i in range(16):
        depth = np.full((HEIGHT, WIDTH), 4000, np.uint16)
        x, y, w, h = (int(v) for v in target_box(i))
        depth[y:y + h, x:x + w] = 2000
        frame = RGBDFrame(stamp_ns=i * 33_333_333, seq=i, intrinsics=intrinsics, rgb=scene(i), depth=depth)
        truth = GroundTruth(stamp_ns=frame.stamp_ns, seq=i, frame_seq=i, target_box=Box(x=x, y=y, w=w, h=h),
                            visible_fraction=1.0, target_distance_m=2.1)
        for key, message in ((keys.frames.key, frame), (keys.ground_truth.key, truth)):
            writer.write(key, encode(message), message.type, message.stamp_ns, message.stamp_ns)
    writer.close()
    assert replay_main([str(tmp_path / "rec.mcap"), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "=== rec_hc_on: 16 frames" in out and "=== rec_hc_off: 16 frames" in out
    assert "median -0.100 m" in out  # the torso surface at 2.0 m, the truth's body axis at 2.1 m
    tracks = read_messages(tmp_path / "rec_hc_on.jsonl", TargetTrack)
    assert len(tracks) == 16 and all(t.pl == 0 for t in tracks)
    assert all(t.depth_m == 2.0 for t in tracks)
    assert (tmp_path / "rec_hc_on.png").stat().st_size > 10_000
