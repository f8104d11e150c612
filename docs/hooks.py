"""mkdocs hook: pages hold markers ``<!-- generated: NAME -->`` that are replaced at build time
by tables generated from the code and the shipped configs, so the docs cannot drift from them.

=================  ========================================================================
``env-ids``        every registered ``SafeShield/*`` id: spaces, episode length, entry point
``obs-layout``     every observation layout of :mod:`safeshield_env.envs.layout` (v0, v1, v2)
``shield-presets`` the presets under ``configs/shield`` (their settings and header comment)
``body-coverage``  per simulated body part: radius + hand against every preset's inflation
``robot-tracking`` ``control: dynamic``'s tracking bound and settle time per robot
``experiments``    the experiment configs under ``configs/experiments``
``scenarios``      the scenarios under ``configs/scenarios``: people, pools, bodies, jitter
``reach-params``   the reach parameters of ``configs/scenarios/reaching.yaml``
``train-configs``  the train configs under ``configs/train``
``agents``         the shipped agents
=================  ========================================================================

``tests/project/test_docs.py`` checks that every marker is known and that the tables name every id,
preset and config.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

MARKER = re.compile(r"<!-- generated: ([a-z-]+) -->")

#: What each slot of the observation holds, by field name (a field without an entry is listed
#: with its name only).
FIELD_MEANING = {
    "ee_pos": "measured end-effector position (m, world frame)",
    "ee_vel": "measured end-effector velocity (m/s)",
    "human_pos": "latest sensor measurement of shoulder, elbow, wrist (m; zeros without human)",
    "human_vel": "their finite-difference velocities (m/s)",
    "ref_pos": "the task reference: demonstration mean position now (m)",
    "ref_vel": "its velocity (m/s)",
    "phase": "reference phase in [0, 1]",
    "shield_active": "1.0 while the shield executes a fail-safe stop, else 0.0 (v0's last slot)",
    "cmd_pos": "commanded EE position of the double integrator (m; `env.plan_state()`)",
    "cmd_vel": "commanded EE velocity (m/s): where the next input starts",
    "joint_pos": "the arm's joint angles (rad): where the controller and the shield's link "
    "prediction start",
    "last_action": "the executed input / `a_max` (the shield's substitute when it intervened)",
    "failsafe_steps": "fail-safe inputs the shield has left (0 without a shield)",
    "measurement_age": "env time minus the human measurement's stamp (s; 0 without a human)",
    "time_left": "`max_episode_time` minus the env time (s)",
}

#: What the reach parameters of :class:`safeshield_env.human.reaching.ReachConfig` mean.
REACH_MEANING = {
    "first": "window (s) in which the first reach starts (uniform)",
    "pause_min": "shortest pause (s) between reaches",
    "pause_mean": "mean pause (s): `pause_min` + exponential of mean `pause_mean - pause_min`",
    "hold": "time (s) the hand stays at the target (uniform)",
    "targets_low": "wrist targets: low corner of the world box (m)",
    "targets_high": "wrist targets: high corner (m)",
    "speed": "peak wrist speed of every movement (m/s): log-normal, truncated",
    "min_duration": "shortest out or back movement (s)",
    "reach_fraction": "furthest shoulder-wrist distance, as a fraction of the arm's length",
    "horizon": "reaches are drawn up to this env time (s)",
    "max_speed": "speed bound (m/s) every arm keypoint keeps during a reach",
    "max_accel": "acceleration bound (m/s^2) every arm keypoint keeps during a reach",
}


def _table(head: list[str], rows: list[list[object]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _header_comment(path: Path) -> str:
    """The first sentence of the YAML file's leading comment block."""
    out = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        out.append(line.lstrip("#").strip())
    text = " ".join(x for x in out if x)
    # a sentence ends at ". " not after an abbreviation ("Fig. 5", "Sec. III-A")
    for m in re.finditer(r"\. ", text):
        if not re.search(r"\b(Fig|Sec|Eq|Tab|e\.g|i\.e|cf|vs)$", text[: m.start()]):
            return text[: m.start() + 1]
    return text


def env_ids() -> str:
    import gymnasium as gym

    from safeshield_env.envs.make import make_env  # registers the ids

    rows = []
    for env_id in sorted(k for k in gym.registry if k.startswith("SafeShield/")):
        spec = gym.spec(env_id)
        env = make_env(env_id=env_id, human_motion=None)
        try:
            obs, act = env.observation_space, env.action_space
            seconds = env.unwrapped.cfg.episode_time
        finally:
            env.close()
        if spec.max_episode_steps is not None:
            length = f"{spec.max_episode_steps} steps (`TimeLimit` of the registration)"
        else:
            length = f"{seconds:g} s (`max_episode_time`: the env truncates itself)"
        rows.append([f"`{env_id}`", f"`{obs}`", f"`{act}`", length, f"`{spec.entry_point}`"])
    return _table(["id", "observation space", "action space", "episode", "entry point"], rows)


def obs_layout() -> str:
    from safeshield_env.envs.layout import LAYOUTS

    parts = []
    for version, layout in LAYOUTS.items():
        rows = [
            [f"`{field}`", f"`obs[{sl.start}:{sl.stop}]`", sl.stop - sl.start,
             FIELD_MEANING.get(field, "")]
            for (field, _), sl in zip(layout.fields, layout.slices.values())
        ]  # fmt: skip
        parts.append(
            f"**v{version}** (the `-v{version}` ids, `safeshield_env.envs.layout.V{version}`, "
            f"{layout.size} values):\n\n" + _table(["field", "slice", "size", "meaning"], rows)
        )
    return "\n\n".join(parts)


def shield_presets() -> str:
    from safeshield_env.config import CONFIG_DIR, config_names
    from safeshield_env.shield.config import ShieldConfig

    rows = []
    for name in config_names("shield"):
        cfg = ShieldConfig.load(name)
        models = cfg.human_models
        models = ", ".join(models) if isinstance(models, tuple) else str(dict(models))
        rows.append(
            [
                f"`{name}`",
                cfg.model,
                cfg.robot_reach,
                models,
                f"{cfg.dy:g}",
                _header_comment(CONFIG_DIR / "shield" / f"{name}.yaml"),
            ]
        )
    head = ["preset", "human parts", "robot model", "human models", "dy (m)", "about"]
    return _table(head, rows)


def experiments() -> str:
    from safeshield_env.config import CONFIG_DIR, config_names, load_yaml

    rows = []
    for name in config_names("experiments"):
        path = CONFIG_DIR / "experiments" / f"{name}.yaml"
        data = load_yaml(path)
        env = data.get("env") or {}
        if env.get("scenario"):
            human = f"scenario `{env['scenario']}`, pool `{env.get('scenario_pool', 'train')}`"
        else:
            human = f"`{data.get('human_motion', 'embedded:cmu_62_07')}`"
        rows.append([f"`{name}`", human, data.get("shield", "default"), _header_comment(path)])
    return _table(["experiment", "human", "shield preset", "about"], rows)


def scenarios() -> str:
    from safeshield_env.config import CONFIG_DIR, config_names
    from safeshield_env.human.scenario import load_scenario_config

    rows = []
    for name in config_names("scenarios"):
        cfg = load_scenario_config(name)
        for i, person in enumerate(cfg.people):
            pools = "; ".join(
                f"{pool}: " + ", ".join(
                    f"`{b.motion}` ({b.placement.arm} arm"
                    + (f", x{b.placement.speed:g} speed" if b.placement.speed != 1.0 else "")
                    + ")"
                    for b in bodies
                )
                for pool, bodies in person.pools.items()
            )  # fmt: skip
            j = person.jitter
            jitter = (
                "none"
                if j is None
                else f"±{j.offset_xy:g} m in x, y; starts 0-{j.time_offset:g} s later"
            )
            rows.append([
                f"`{name}`" if i == 0 else "", cfg.description if i == 0 else "", i, pools,
                jitter, "yes" if person.reach is not None else "no",
            ])  # fmt: skip
    head = ["scenario", "who", "person", "bodies per pool", "jitter per reset", "reaches"]
    return _table(head, rows) + (
        f"\n\nFrom `{CONFIG_DIR.name}/scenarios/*.yaml`; each file's comments give the sources."
    )


def reach_params() -> str:
    import dataclasses

    from safeshield_env.human.scenario import load_scenario_config

    reach = load_scenario_config("reaching").people[0].reach
    rows = []
    for f in dataclasses.fields(reach):
        value = getattr(reach, f.name)
        if f.name == "speed":
            text = (f"median {value.median:g}, log-sd {value.sigma:g}, "
                    f"truncated to [{value.low:g}, {value.high:g}]")  # fmt: skip
            meaning = f"{REACH_MEANING['speed']}; source: {value.source}"
        else:
            text = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value:g}"
            meaning = REACH_MEANING.get(f.name, "")
        rows.append([f"`{f.name}`", text, meaning])
    return _table(["parameter", "value", "meaning"], rows)


def body_coverage() -> str:
    from safeshield_env.config import config_names
    from safeshield_env.human.body import PARTS
    from safeshield_env.shield.config import ShieldConfig
    from safeshield_env.shield.coverage import coverage_gaps, part_margins

    names = tuple(dict.fromkeys(k for p in PARTS for k in (p.a, p.b)))
    presets = {name: ShieldConfig.load(name) for name in config_names("shield")}
    margins = {name: part_margins(cfg, names) for name, cfg in presets.items()}
    inflation = {
        name: {p.name: getattr(cfg.inflation, p.inflation) for p in cfg.parts}
        for name, cfg in presets.items()
    }
    rows = []
    for part in PARTS:
        row = [f"`{part.name}`", f"{part.a} - {part.b}", f"{part.radius:g}", f"{part.extend:g}",
               f"{part.reach:g}"]  # fmt: skip
        for name in presets:
            if part.name in margins[name]:
                row.append(f"{inflation[name][part.name]:g} ({margins[name][part.name]:+.3g})")
            else:
                row.append("not modelled")
        rows.append(row)
    head = ["part", "keypoints", "radius (m)", "hand (m)", "radius + hand (m)"]
    head += [f"`{n}`: inflation (margin)" for n in presets]
    gaps = [
        f"- `{name}`: " + "; ".join(coverage_gaps(cfg, names))
        for name, cfg in presets.items()
        if coverage_gaps(cfg, names)
    ]
    return _table(head, rows) + (
        "\n\nWhat `UnprotectedWarning` says when the shield is built (a preset not listed protects "
        "every simulated part):\n\n" + ("\n".join(gaps) if gaps else "- nothing")
    )


def robot_tracking() -> str:
    from safeshield_env.robot.config import DYNAMIC_TRACKING

    rows = [
        [
            f"`{robot}`", f"{e.bound:g}", f"{e.settle_time:g}",
            f"{e.substeps} substeps at {e.control_rate_hz:g} Hz, pole {e.pole:g}; a_max <= "
            f"{e.a_max:g}, v_max <= {e.v_max:g}, a_brake <= {e.a_brake:g}, joint_force >= "
            f"{e.joint_force:g}, no payload",
        ]
        for robot, e in DYNAMIC_TRACKING.items()
    ]  # fmt: skip
    head = ["robot", "`tracking_bound` (m)", "`settle_time` (s)", "measured for (the envelope)"]
    return _table(head, rows)


def train_configs() -> str:
    from safeshield_env.config import CONFIG_DIR, config_names

    rows = []
    for name in config_names("train"):
        rows.append([f"`{name}`", _header_comment(CONFIG_DIR / "train" / f"{name}.yaml")])
    return _table(["train config", "about"], rows)


def agents() -> str:
    from policies.pretrained import PRETRAINED_DIR, PRETRAINED_PREFIX, shipped_agents

    rows = []
    for name in shipped_agents():
        cfg = PRETRAINED_DIR / f"{name}_config.yaml"
        rows.append([f"`{PRETRAINED_PREFIX}{name}`", _header_comment(cfg) if cfg.is_file() else ""])
    return _table(["agent", "about (its run config's header)"], rows)


GENERATORS: dict[str, Callable[[], str]] = {
    "env-ids": env_ids,
    "obs-layout": obs_layout,
    "shield-presets": shield_presets,
    "body-coverage": body_coverage,
    "robot-tracking": robot_tracking,
    "experiments": experiments,
    "scenarios": scenarios,
    "reach-params": reach_params,
    "train-configs": train_configs,
    "agents": agents,
}


def render(markdown: str) -> str:
    """``markdown`` with every marker replaced by its table (KeyError for an unknown one)."""
    return MARKER.sub(lambda m: GENERATORS[m.group(1)](), markdown)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 (mkdocs API)
    return render(markdown)
