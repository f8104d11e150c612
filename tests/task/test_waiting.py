"""A task that waits (``DrawLetter-v2``): the reference's clock holds while the robot is held
back, follows a robot that drew ahead, and "the reference is over" is the clock's; the
observation carries the progress."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from safeshield_env import DRAW_LETTER_V1_ID, DRAW_LETTER_V2_ID
from safeshield_env.envs.config import RewardConfig
from safeshield_env.envs.layout import V1, V2
from safeshield_env.task.base import TaskStep
from safeshield_env.task.draw_letter import FOLLOW_WINDOW, WAIT_DISTANCE, DrawLetter
from tests.episodes import episode, pd


@pytest.fixture(scope="module")
def letter():
    env = gym.make(DRAW_LETTER_V1_ID, letter="M", human_motion=None)
    demos, dt = env.unwrapped.demos, env.unwrapped.dt
    env.close()
    return demos, dt


def _task(letter, waits=True):
    demos, dt = letter
    return DrawLetter(demos, dt, RewardConfig(), 0.03, 0.04, waits=waits)


def _step(task, k, ee):
    """Step ``k`` (env time ``k dt``) with the measured EE at ``ee``, as the env calls it: the
    observation's reference first, then the update."""
    ref, _ = task.reference_at(k * task.dt)
    z, ee = np.zeros(3), np.asarray(ee, float)
    task.update(TaskStep(k * task.dt, task.dt, ee, z, ee, z, z))
    return ref


def test_clock_is_env_time_for_a_robot_on_the_reference(letter):
    task = _task(letter)
    task.reset(np.random.default_rng(0))
    for k in range(1, len(task.ref) + 5):
        ref = _step(task, k, task.ref[min(k, len(task.ref) - 1), :3])
        assert task.clock == pytest.approx(k * task.dt)
    assert ref[3:].tolist() == [0.0, 0.0, 0.0]


def test_clock_holds_for_a_held_robot_and_resumes(letter):
    """The EE stays at the start: the clock runs until the next point is WAIT_DISTANCE away,
    then holds, with the reference at rest; once the EE is back on it, it runs again."""
    task = _task(letter)
    task.reset(np.random.default_rng(0))
    start = task.ref[0, :3]
    for k in range(1, 200):
        ref = _step(task, k, start)
    held = task.clock
    assert held < 199 * task.dt
    assert np.linalg.norm(task.ref[task.clock_steps + 1, :3] - start) > WAIT_DISTANCE
    assert np.linalg.norm(task.ref[task.clock_steps, :3] - start) <= WAIT_DISTANCE + 1e-9
    assert ref[3:].tolist() == [0.0, 0.0, 0.0]  # a held reference is at rest
    assert not task._over(TaskStep(10.0, task.dt, start, start, start, start, start))
    _step(task, 200, task.ref[task.clock_steps, :3])
    _step(task, 201, task.ref[task.clock_steps, :3])
    assert task.clock > held


def test_clock_follows_a_robot_that_drew_ahead(letter):
    """After a wait, a robot that hurries ahead of the held clock takes it along (one window per
    step), but never past env time: the demonstration's timing stays the fastest."""
    task = _task(letter)
    task.reset(np.random.default_rng(0))
    start = task.ref[0, :3]
    for k in range(1, 101):  # held at the start: the clock waits
        _step(task, k, start)
    c = task.clock_steps
    assert c < 100
    # a sample 3 cm along the path beyond the clock, within the window
    i = int(np.argmax(task._arc > task._arc[c] + 0.03))
    assert c + 2 < i < c + FOLLOW_WINDOW
    _step(task, 101, task.ref[i, :3])
    _step(task, 102, task.ref[i, :3])
    assert task.clock_steps == i
    far = task.ref[task.clock_steps + FOLLOW_WINDOW + 10, :3]
    before = task.clock_steps
    _step(task, 103, far)
    _step(task, 104, far)
    assert task.clock_steps - before <= FOLLOW_WINDOW + 1  # one window per step


def test_clock_never_runs_ahead_of_env_time(letter):
    task = _task(letter)
    task.reset(np.random.default_rng(0))
    for k in range(1, 40):  # the EE far ahead along the letter from the first step
        _step(task, k, task.ref[min(4 * k, len(task.ref) - 1), :3])
        assert task.clock_steps <= k


def test_v1_clock_is_not_touched(letter):
    task = _task(letter, waits=False)
    task.reset(np.random.default_rng(0))
    for k in range(1, 100):
        _step(task, k, task.ref[0, :3])
    ref, phase = task.reference_at(99 * task.dt)
    assert np.array_equal(ref, task.ref[99]) and "reference_time" not in task.info()


def test_v2_env_observes_progress_and_draws_like_v1_alone():
    """Alone, the PD tracker draws M in v2 as in v1 (the clock never waits for it), and the
    observation's progress slot is info's."""
    env = gym.make(DRAW_LETTER_V2_ID, letter="M", human_motion=None)
    assert env.observation_space.shape == (V2.size,) == (V1.size + 1,)
    obs, infos, _, term, _ = episode(env, pd)
    env.close()
    assert term and infos[-1]["is_success"]
    assert obs[V2.slices["progress"]][0] == pytest.approx(infos[-1]["progress"], abs=1e-6)
    assert infos[-1]["progress"] > 0.99
    times = [(i["reference_time"], i["time"]) for i in infos[1:]]
    assert all(c == pytest.approx(t) for c, t in times)


def test_v2_is_draw_letter_only():
    from safeshield_env.errors import ConfigError

    with pytest.raises(ConfigError, match="version"):
        gym.make("SafeShield/Reach-v1", version=2)
