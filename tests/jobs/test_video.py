"""Episode videos: an MP4 with one frame per ``every`` control steps, headless."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from policies.jobs.experiments.video import episode_video
from policies.scripted import TrackingController
from safeshield_env.envs.make import make_env
from safeshield_env.errors import SafeShieldError
from safeshield_env.rollout import run_episodes

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow


def test_episode_video_writes_the_frames_it_rendered(tmp_path):
    env = make_env(shield=True, letter="C")
    path = tmp_path / "v" / "C.mp4"
    try:
        with episode_video(path, env, every=5, title="C test") as hook:
            run_episodes(
                env, TrackingController(10.0), seed=0, on_step=lambda s: hook(s) or s.t >= 20
            )
        frames = hook.frames
    finally:
        env.close()
    assert frames == 5  # t = 0, 5, 10, 15, 20 (the last step is also rendered)
    reader = imageio.get_reader(path)
    got = [f for f in reader]
    reader.close()
    assert len(got) == frames
    h, w = got[0].shape[:2]
    assert (w, h) == (640, 480)
    # a real scene, not a blank frame: the rendered robot and the drawn sets vary in colour
    assert float(np.std(np.asarray(got[-1], dtype=float))) > 5.0


def test_no_path_costs_nothing_and_bad_every_is_named(tmp_path):
    env = make_env(shield=False, letter="C", human_motion=None)
    try:
        with episode_video(None, env) as hook:
            assert hook is None
        with pytest.raises(SafeShieldError, match="every"):
            with episode_video(tmp_path / "x.mp4", env, every=0):
                pass
    finally:
        env.close()
