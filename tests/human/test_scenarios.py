"""Scenarios (``scenario=``): people drawn per reset from named pools; the reaching co-worker;
several people, every one sensed and shielded. The full measurement of what the scenarios do to
an unshielded and a shielded PD tracker is ``benchmarks/shared_workspace.py``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from policies.jobs.experiments.reproduce import load_experiment, run_cell
from policies.jobs.experiments.workspace import run_pd
from policies.replanning import true_future
from policies.scripted import TrackingController
from safeshield_env.config import config_names, config_path, from_mapping, load_yaml
from safeshield_env.envs.config import make_config
from safeshield_env.envs.make import make_env
from safeshield_env.errors import ConfigError
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import (
    ARM,
    KEYPOINTS,
    HumanMotion,
    HumanPlacement,
    keypoint_class,
    place,
)
from safeshield_env.human.reaching import ReachingMotion
from safeshield_env.human.scenario import Body, Scenario, ScenarioConfig, load_scenario_config
from safeshield_env.human.scene import Scene
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.human_check import exceedances
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.verifier_kernels import pack_human
from safeshield_env.shield.wrapper import shield_of

SCENARIOS = ("beside", "reaching", "placed", "two_people")
#: The env's default cleaning of recorded files (the embedded BVH has marker glitches).
CLEANING = make_config().human.filter
REACHING = ("reaching", "two_people")


def test_scenarios_are_shipped():
    assert set(SCENARIOS) <= set(config_names("scenarios"))


#: The one recording in both pools of a scenario (docs/scenarios.md): the test pool plays it with
#: the other arm tracked, at another place.
SHARED_RECORDINGS = {"embedded:cmu_62_07"}


def _yaml_pools(name: str) -> list[dict[str, tuple[Body, ...]]]:
    """Each person's pools as the scenario file states them (read here, not by ``Scenario``)."""
    people = load_yaml(config_path("scenarios", name))["people"]
    return [
        {
            pool: tuple(
                Body(b["motion"], from_mapping(HumanPlacement, b.get("placement", {})))
                for b in bodies
            )
            for pool, bodies in person["pools"].items()
        }
        for person in people
    ]


def _recordings(name: str, pool: str) -> set[str]:
    """The motion specs of every person's ``pool`` bodies in scenario ``name``."""
    return {b.motion for p in load_scenario_config(name).people for b in p.pools[pool]}


@pytest.mark.parametrize("name", SCENARIOS)
def test_test_pool_holds_out_arm_and_placement_or_recording(name):
    """What the test pool holds out, exactly as docs/scenarios.md states it: the only recording
    in both pools of a scenario is the embedded CMU clip, and a test body playing it tracks the
    other arm, at another place, than every train body of that person playing it (in `beside`
    also from another part of the clip); every other test recording is in none of the
    scenario's train pools. (Not other people: the CMU subject is in every pool.)"""
    cfg = load_scenario_config(name)
    assert set(cfg.pools) >= {"train", "test"}
    assert _recordings(name, "train") & _recordings(name, "test") == SHARED_RECORDINGS
    for person in cfg.people:
        train, test = person.pools["train"], person.pools["test"]
        assert train and test and not set(train) & set(test)
        for t in test:
            for r in train:
                if t.motion != r.motion:
                    continue
                assert t.placement.arm != r.placement.arm, (name, t, r)
                gap = np.subtract(t.placement.offset, r.placement.offset)[:2]
                assert np.linalg.norm(gap) > 0.1, (name, t, r)
                if person.jitter is None:  # `beside`: a fixed, other window of the clip
                    assert abs(t.placement.time_offset - r.placement.time_offset) > 2.0


def test_held_out_deepmimic_clips():
    """The DeepMimic test clips docs/scenarios.md names: `punch` is in no train pool of any
    scenario; `dance_b` (the reaching co-workers' test clip) is in `placed`'s train pool."""
    train = {n: _recordings(n, "train") for n in SCENARIOS}
    test = {n: _recordings(n, "test") for n in SCENARIOS}
    assert {n: t - SHARED_RECORDINGS for n, t in test.items()} == {
        "beside": set(),
        "placed": {"deepmimic:punch"},
        "reaching": {"deepmimic:dance_b"},
        "two_people": {"deepmimic:dance_b"},
    }
    assert {n for n, t in train.items() if "deepmimic:punch" in t} == set()
    assert {n for n, t in train.items() if "deepmimic:dance_b" in t} == {"placed"}


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("pool", ["train", "test", "all"])
def test_pool_bodies_are_the_files(name, pool):
    """``Scenario(name, pool)`` draws from exactly the bodies the file lists under ``pool``
    (``all``: every pool's, in order), not another pool's."""
    stated = _yaml_pools(name)
    scen = Scenario(name, pool)
    for i, pools in enumerate(stated):
        want = sum(pools.values(), ()) if pool == "all" else pools[pool]
        assert scen.bodies(i) == want, (name, pool, i)
    if pool != "all":
        other = "test" if pool == "train" else "train"
        assert scen.bodies(0) != Scenario(name, other).bodies(0)


def _unjittered(name: str) -> ScenarioConfig:
    """The scenario with no placement jitter and no reaches: a draw is then exactly a body of
    the pool, placed as the file says."""
    cfg = load_scenario_config(name)
    people = tuple(dataclasses.replace(p, jitter=None, reach=None) for p in cfg.people)
    return dataclasses.replace(cfg, people=people)


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("pool", ["train", "test"])
def test_draws_are_the_pools_bodies_placed(name, pool):
    """Every draw is, person by person, one of the file's ``pool`` bodies played where the file
    places it (compared by the keypoints' paths, which tell the CMU bodies of the two pools
    apart), every body of the pool is drawn, and none of the other pool's."""
    other = "test" if pool == "train" else "train"
    stated = _yaml_pools(name)
    scen = Scenario(_unjittered(name), pool, cleaning=CLEANING)
    t = np.linspace(0.0, 6.0, 25)

    def path(body: Body) -> np.ndarray:
        return place(load_motion(body.motion, cleaning=CLEANING), body.placement).positions_many(t)

    rng = np.random.default_rng(0)
    seen: list[set[int]] = [set() for _ in stated]
    for _ in range(12):
        scene = scen.draw(rng)
        people = scene.people if isinstance(scene, Scene) else (scene,)
        for i, person in enumerate(people):
            got = person.positions_many(t)
            mine = [
                k for k, b in enumerate(stated[i][pool]) if np.allclose(got, path(b), atol=1e-9)
            ]
            assert len(mine) == 1, (name, pool, i)
            assert not any(np.allclose(got, path(b), atol=1e-9) for b in stated[i][other])
            seen[i].add(mine[0])
    assert all(s == set(range(len(p[pool]))) for s, p in zip(seen, stated))


@pytest.mark.parametrize("pool", ["train", "test"])
def test_env_scenario_pool_plays_the_pools_body(pool):
    """End to end: ``scenario="beside"`` (no jitter, one body per pool) with ``scenario_pool``
    plays exactly that pool's body from the file."""
    (body,) = _yaml_pools("beside")[0][pool]
    want = place(load_motion(body.motion, cleaning=CLEANING), body.placement)
    env = make_env(letter="M", scenario="beside", scenario_pool=pool)
    try:
        env.reset(seed=5)
        t = np.linspace(0.0, 8.0, 49)
        np.testing.assert_allclose(
            env.unwrapped.motion.positions_many(t), want.positions_many(t), rtol=0, atol=1e-12
        )
    finally:
        env.close()


def test_unknown_pool_is_named():
    with pytest.raises(ConfigError, match="scenario_pool"):
        Scenario("reaching", "validation")


def test_beside_train_is_the_default_co_worker():
    default, beside = make_env(letter="M"), make_env(letter="M", scenario="beside")
    try:
        default.reset(seed=1)
        beside.reset(seed=1)
        t = np.linspace(0.0, 8.0, 97)
        np.testing.assert_array_equal(
            beside.unwrapped.motion.positions_many(t), default.unwrapped.motion.positions_many(t)
        )
    finally:
        default.close()
        beside.close()


@pytest.mark.parametrize("name", SCENARIOS)
def test_recorded_bodies_inside_default_shield(name):
    """Every body of every pool, as recorded, is inside the default shield's bounds."""
    shield = ShieldConfig.load("default")
    scen = Scenario(name, "all")
    for i in range(len(scen.config.people)):
        for body in scen.bodies(i):
            motion = place(load_motion(body.motion, cleaning=CLEANING), body.placement)
            assert exceedances(shield, motion) == [], (name, body)


def _arm_stats(motion: ReachingMotion, t_end: float, step: float = 1.0 / 960.0):
    t = np.arange(0.0, t_end, step)
    p = motion.positions_many(t)
    v = np.diff(p, axis=0) / step
    a = np.diff(v, axis=0) / step
    return t, p, np.linalg.norm(v, axis=-1), np.linalg.norm(a, axis=-1)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(REACHING))
def test_reaching_inside_default_shield_bounds(seed, name):
    """Over random episodes: every keypoint within the default shield's speed and acceleration
    bounds, bone lengths constant, and the wrist reaching its targets."""
    shield = ShieldConfig.load("default")
    bounds = shield.bounds()
    rng = np.random.default_rng(seed)
    scene = Scenario(name, "all", cleaning=CLEANING).draw(rng)
    people = scene.people if isinstance(scene, Scene) else (scene,)
    for person in people:
        assert isinstance(person, ReachingMotion)
        person.on_env_reset(None, rng)
        assert len(person.events) > 0
        t, p, speed, acc = _arm_stats(person, 12.0)
        for j, n in enumerate(person.names):
            b = bounds[keypoint_class(n)]
            assert speed[:, j].max() <= b["v_max"], n
            assert acc[:, j].max() <= b["a_max"], n
        i_s, i_e, i_w = (person.names.index(n) for n in ("shoulder", "elbow", "wrist"))
        upper = np.linalg.norm(p[:, i_e] - p[:, i_s], axis=-1)
        fore = np.linalg.norm(p[:, i_w] - p[:, i_e], axis=-1)
        assert np.ptp(upper) < 1e-9 and np.ptp(fore) < 1e-9
        # at the middle of every hold the wrist is at the target, or as near as the arm allows
        for (_, s1, s2, _), target in zip(person.events, person.targets):
            if s2 > 12.0:
                break
            w = person.positions(0.5 * (s1 + s2), ("shoulder", "wrist"))
            reach = 0.95 * (upper[0] + fore[0])
            d_target = np.linalg.norm(target - w[0])
            if d_target < 0.85 * reach:
                np.testing.assert_allclose(w[1], target, atol=1e-9)
            else:
                assert np.linalg.norm(w[1] - w[0]) >= 0.85 * reach - 1e-9


@pytest.mark.slow  # three shielded episodes with two people (~14 s): `make test` only
def test_same_seed_same_episode():
    def episode(seed):
        env = make_env(letter="M", scenario="two_people")
        try:
            pd = TrackingController(env.unwrapped.robot_config.a_max)
            obs, _ = env.reset(seed=seed)
            out = [obs]
            for _ in range(40):
                obs, *_ = env.step(pd(obs))
                out.append(obs)
            m = env.unwrapped.measurement
            return np.array(out), m.pos.copy()
        finally:
            env.close()

    a, ma = episode(3)
    b, mb = episode(3)
    c, mc = episode(4)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ma, mb)
    assert not np.array_equal(ma, mc)


def test_two_people_both_sensed_and_shielded():
    env = make_env(shield=True, letter="M", scenario="two_people")
    try:
        env.reset(seed=0)
        base = env.unwrapped
        names = base.measurement.names
        assert set(KEYPOINTS) <= set(names)
        assert {f"p1/{n}" for n in KEYPOINTS} <= set(names)
        sh = shield_of(env)
        assert sh.shield_config.people == ("", "p1/")
        assert {"forearm", "p1/forearm", "p1/torso"} <= set(sh.verifier.parts)
        assert {"forearm", "p1/forearm", "p1/torso"} <= {p.name for p in base.human.parts}
    finally:
        env.close()


def _standing(offset, t_end=30.0) -> HumanMotion:
    """The embedded clip's first pose, standing still at ``offset`` (facing -x)."""
    raw = load_motion("embedded:cmu_62_07")
    m = place(raw, HumanPlacement(offset=offset, yaw_deg=180.0, arm="left", loop=False))
    t = np.linspace(0.0, t_end, 31)
    return HumanMotion(t, {n: np.repeat(a[:1], t.size, 0) for n, a in m.keypoints.items()})


def _walking_in(env_ref: np.ndarray, dt: float) -> HumanMotion:
    """A person who walks in (minimum-jerk, 2 s) until the wrist is on the letter's path at
    its 1.5 s point, and stays."""
    far = _standing((1.9, 0.0, -0.45))
    goal = env_ref[int(1.5 / dt), :3] + np.array([0.06, 0.0, 0.0])
    shift = goal - far.keypoints["wrist"][0]
    t = np.linspace(0.0, 30.0, 601)
    s = np.clip(t / 2.0, 0.0, 1.0)
    s = s**3 * (10 - 15 * s + 6 * s**2)
    kps = {n: a[0] + s[:, None] * shift for n, a in far.keypoints.items()}
    return HumanMotion(t, kps, source="walks in")


@pytest.mark.slow  # ~4-6 s per setting; two people are in `make test-fast` (the test above)
@pytest.mark.parametrize("shielded", [False, True])
def test_only_the_second_person_walks_into_the_robot(shielded):
    """Person 0 stands far away; person 1 walks onto the letter's path. Unshielded the PD
    tracker hits person 1; shielded it stops, with no contact."""
    probe = make_env(letter="M", human_motion=None)
    ref, dt = probe.unwrapped.ref, probe.unwrapped.dt
    probe.close()
    scene = Scene([_standing((3.0, 1.5, -0.45)), _walking_in(ref, dt)])
    env = make_env(shield=shielded, letter="M", motion=scene, terminate_on_collision=False)
    try:
        pd = TrackingController(env.unwrapped.robot_config.a_max)
        obs, _ = env.reset(seed=0)
        cost = interventions = 0
        for _ in range(300):
            obs, _, terminated, truncated, info = env.step(pd(obs))
            cost += info["cost"]
            interventions += info.get("shield", {}).get("intervened", False)
            if terminated or truncated:
                break
        if shielded:
            assert cost == 0 and interventions > 0
        else:
            assert cost > 0
    finally:
        env.close()


@pytest.mark.slow  # episodes of the PD tracker against the co-worker (~3 s): `make test` only
def test_pd_tracker_reaching_small():
    """The benchmark in small: unshielded the PD tracker touches the reaching co-worker,
    shielded it never does."""
    free = run_pd("reaching", "panda", shield=False, episodes=4, seed=0)
    safe = run_pd("reaching", "panda", shield=True, episodes=3, seed=0)
    assert free.contact_episodes > 0
    assert safe.contact_episodes == 0


@pytest.mark.parametrize("people", [("",), ("", "p1/"), ("", "p1/", "p2/")])
def test_verifier_scratch_holds_every_part(people):
    """The kernel writes 3 models x 2 corners x 3 coordinates of every part's box behind the
    joint states (20 per joint); a buffer of 6 per part overran it from 9 parts on."""
    occ = HumanOccupancy(ShieldConfig.load("default", people=people))
    _, hi, hw = pack_human(occ)
    nj, np_ = int(hi[0]), int(hi[1])
    assert np_ == 6 * len(people)
    assert hw.size >= 20 * nj + 18 * np_


def test_true_future_is_what_the_sensor_will_measure():
    """The non-causal reference's oracle gives exactly the measurements the (noise-free)
    sensor takes later."""
    env = make_env(letter="M", scenario="reaching")
    try:
        base = env.unwrapped
        env.reset(seed=2)
        oracle = true_future(base, ARM, 1.0 / base.sensor_config.rate_hz)
        ahead = np.array([1, 5, 20, 45]) * base.dt
        future = oracle(ahead)
        got = {}
        for k in range(1, 46):
            env.step(np.zeros(3, np.float32))
            got[k] = base.measurement
        for t, m in zip(ahead, future):
            real = got[int(round(t / base.dt))]
            rows = [real.index(n) for n in ARM]
            np.testing.assert_allclose(m.pos, real.pos[rows], atol=1e-12)
            np.testing.assert_allclose(m.vel, real.vel[rows], atol=1e-9)
    finally:
        env.close()


@pytest.mark.slow  # two reproduction cells (a job's run, ~9 s): `make test` only
def test_reproduce_cells_on_a_scenario():
    """C1 and the non-causal C3 run on a scenario's people (drawn per seed index) with no
    contact while moving."""
    cfg = load_experiment("reaching", letters=["C"], seeds=1, time_limit=3.0)
    for cond in ("C1", "C3nc"):
        cell = run_cell(cfg, "C", cond, 0)
        assert cell["contacts_while_moving"] == 0
        assert np.isfinite(cell["min_distance_m"])
