"""Scenarios: who shares the workspace with the robot, drawn per episode from named pools.

A scenario (``configs/scenarios/<name>.yaml``, selected with the env's ``scenario=``) lists the
people of the scene. Each person has named pools of bodies (a motion spec and its placement),
e.g. ``train`` and ``test``, so that a benchmark can evaluate beside people a policy never
trained beside; optionally a placement jitter; and optionally reaches
([`ReachConfig`][safeshield_env.human.reaching.ReachConfig]): the recorded body then reaches into
the robot's workspace at random times. At every env reset
[`Scenario.draw`][safeshield_env.human.scenario.Scenario.draw] picks each person's body from the
chosen pool, jitters its placement, and returns one
[`MotionSource`][safeshield_env.contracts.MotionSource] (a
[`Scene`][safeshield_env.human.scene.Scene] for several people), all from the env's ``np_random``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from safeshield_env.config import config_path, from_mapping, load_yaml, merge, require
from safeshield_env.contracts import MotionSource
from safeshield_env.errors import ConfigError
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.loaders.cleaning import HumanFilterConfig
from safeshield_env.human.motion import HumanMotion, HumanPlacement, PlacementJitter, place
from safeshield_env.human.reaching import ReachConfig, ReachingMotion
from safeshield_env.human.scene import Scene


@dataclass(frozen=True)
class Body:
    """One recorded body of a pool: a motion spec
    ([`load_motion`][safeshield_env.human.load_motion]) and where it is played back."""

    motion: str
    placement: HumanPlacement = field(default_factory=HumanPlacement)


@dataclass(frozen=True)
class PersonSlot:
    """One person of a scenario.

    Attributes
    ----------
    pools : mapping of pool name to tuple of Body
        The bodies this person is drawn from, per pool (``train``, ``test``, ...).
    jitter : PlacementJitter or None
        Per-episode shift of the drawn body's placement (and later start in its clip).
    reach : ReachConfig or None
        Reaches into the robot's workspace; None: the body plays as recorded.
    """

    pools: dict[str, tuple[Body, ...]]
    jitter: PlacementJitter | None = None
    reach: ReachConfig | None = None

    def __post_init__(self) -> None:
        require(len(self.pools) > 0, "pools", "needs at least one pool")
        for name, bodies in self.pools.items():
            require(len(bodies) > 0, f"pools.{name}", "needs at least one body")


@dataclass(frozen=True)
class ScenarioConfig:
    """A scenario file: a description and its people (person 0 is the observed one)."""

    people: tuple[PersonSlot, ...]
    description: str = ""

    def __post_init__(self) -> None:
        require(len(self.people) > 0, "people", "needs at least one person")
        names = set(self.people[0].pools)
        for i, slot in enumerate(self.people):
            require(
                set(slot.pools) == names,
                f"people[{i}].pools",
                f"every person needs the same pools {sorted(names)}, got {sorted(slot.pools)}",
            )

    @property
    def pools(self) -> tuple[str, ...]:
        """The pool names (every person has the same)."""
        return tuple(self.people[0].pools)


def load_scenario_config(name: str | Path) -> ScenarioConfig:
    """``configs/scenarios/<name>.yaml`` (or a YAML path), validated.

    A person may give ``reach_from: <scenario>``: its ``reach`` is then that scenario's first
    person's, with the person's own ``reach`` keys (if any) overriding it, so that the
    recorded statistics the reaches are drawn from are stated in one file.
    """
    path = config_path("scenarios", name)
    data = load_yaml(path)
    people = data.get("people")
    if isinstance(people, list):
        data = dict(data, people=[_resolve_reach(p, path) for p in people])
    return from_mapping(ScenarioConfig, data, f"scenario {Path(path).stem}")


def _resolve_reach(person: Any, path: Path) -> Any:
    if not isinstance(person, Mapping) or "reach_from" not in person:
        return person
    person = dict(person)
    source = person.pop("reach_from")
    base = load_yaml(config_path("scenarios", source)).get("people") or [{}]
    reach = base[0].get("reach") if isinstance(base[0], Mapping) else None
    if not isinstance(reach, Mapping):
        raise ConfigError(f"{path}: reach_from {source!r}: that scenario's person 0 has no reach")
    person["reach"] = merge(reach, person.get("reach") or {})
    return person


class Scenario:
    """A loaded scenario: draws the scene of every episode.

    Parameters
    ----------
    config : ScenarioConfig or str or Path
        The scenario, or its name under ``configs/scenarios`` or a YAML path.
    pool : str
        The pool to draw bodies from (``train``, ``test``, ...; ``all``: the union).
    cleaning : HumanFilterConfig or None
        Cleaning of recorded files (the env's ``human_filter``).
    """

    def __init__(
        self,
        config: ScenarioConfig | str | Path,
        pool: str = "train",
        cleaning: HumanFilterConfig | None = None,
    ):
        self.config = config if isinstance(config, ScenarioConfig) else load_scenario_config(config)
        if pool != "all" and pool not in self.config.pools:
            raise ConfigError(
                f"scenario_pool: {pool!r} is not one of {list(self.config.pools) + ['all']}"
            )
        self.pool = pool
        self.cleaning = cleaning
        self._raw: dict[str, HumanMotion] = {}

    def bodies(self, person: int) -> tuple[Body, ...]:
        """The bodies person ``person`` is drawn from in this scenario's pool."""
        pools = self.config.people[person].pools
        if self.pool == "all":
            return tuple(b for bodies in pools.values() for b in bodies)
        return pools[self.pool]

    def _load(self, spec: str) -> HumanMotion:
        if spec not in self._raw:
            self._raw[spec] = load_motion(spec, cleaning=self.cleaning)
        return self._raw[spec]

    def person(self, index: int, body: Body, rng: np.random.Generator | None) -> MotionSource:
        """Person ``index`` as ``body``, its placement jittered by ``rng`` (None: as given)."""
        slot = self.config.people[index]
        placement = body.placement
        if slot.jitter is not None and rng is not None:
            placement = slot.jitter.apply(placement, rng)
        motion = place(self._load(body.motion), placement)
        return motion if slot.reach is None else ReachingMotion(motion, slot.reach)

    def candidates(self) -> list[tuple[int, Body, MotionSource]]:
        """Every body the pool can draw, per person: ``(person index, body, motion placed as
        given)``, for checking them all ahead (jitter and reaches are not applied)."""
        return [
            (i, body, place(self._load(body.motion), body.placement))
            for i in self._slots()
            for body in self.bodies(i)
        ]

    def first(self) -> MotionSource:
        """The scene of every person's first body, unjittered (no randomness): what the env
        builds its body and shield from before the first reset."""
        return self._scene([self.person(i, self.bodies(i)[0], None) for i in self._slots()])

    def draw(self, rng: np.random.Generator) -> MotionSource:
        """One episode's scene: per person a body drawn from the pool, jittered, from ``rng``."""
        people = []
        for i in self._slots():
            bodies = self.bodies(i)
            body = bodies[int(rng.integers(len(bodies)))]
            people.append(self.person(i, body, rng))
        return self._scene(people)

    def _slots(self) -> range:
        return range(len(self.config.people))

    @staticmethod
    def _scene(people: list[MotionSource]) -> MotionSource:
        return people[0] if len(people) == 1 else Scene(people)
