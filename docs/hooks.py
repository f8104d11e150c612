"""mkdocs hook: pages hold markers ``<!-- generated: NAME -->`` that are replaced at build time
by tables generated from the code and the shipped configs, so the docs cannot drift from them.

=================  ========================================================================
``env-ids``        every registered ``SafeShield/*`` id: spaces, episode limit, entry point
``obs-layout``     every observation layout of :mod:`safeshield_env.envs.layout`
``shield-presets`` the presets under ``configs/shield`` (their settings and header comment)
``experiments``    the experiment configs under ``configs/experiments`` (scenarios)
``train-configs``  the train configs under ``configs/train``
``agents``         the shipped agents
=================  ========================================================================

``tests/test_docs.py`` checks that every marker is known and that the tables name every id,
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
    "shield_active": "1.0 while the shield executes a fail-safe stop, else 0.0 (last slot)",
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
    end = text.find(". ")
    return text if end < 0 else text[: end + 1]


def env_ids() -> str:
    import gymnasium as gym

    import safeshield_env  # noqa: F401  (registers the ids)

    rows = []
    for env_id in sorted(k for k in gym.registry if k.startswith("SafeShield/")):
        spec = gym.spec(env_id)
        env = gym.make(env_id, human_motion=None)
        try:
            obs, act = env.observation_space, env.action_space
        finally:
            env.close()
        rows.append(
            [f"`{env_id}`", f"`{obs}`", f"`{act}`", spec.max_episode_steps, f"`{spec.entry_point}`"]
        )
    return _table(["id", "observation space", "action space", "episode limit", "entry point"], rows)


def _layouts() -> dict[str, tuple[tuple[str, int], ...]]:
    """Every module-level layout (a tuple of ``(name, size)`` pairs) of the layout module."""
    from safeshield_env.envs import layout

    found = {}
    for name, value in vars(layout).items():
        if (
            isinstance(value, tuple)
            and value
            and all(isinstance(f, tuple) and len(f) == 2 for f in value)
            and all(isinstance(a, str) and isinstance(b, int) for a, b in value)
        ):
            found[name] = value
    return found


def obs_layout() -> str:
    parts = []
    for name, fields in _layouts().items():
        rows, i = [], 0
        for field, n in fields:
            rows.append([f"`{field}`", f"`obs[{i}:{i + n}]`", n, FIELD_MEANING.get(field, "")])
            i += n
        parts.append(
            f"`safeshield_env.envs.layout.{name}` ({i} values):\n\n"
            + _table(["field", "slice", "size", "meaning"], rows)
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
                cfg.robot_model,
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
        rows.append(
            [
                f"`{name}`",
                f"`{data.get('human_motion', 'embedded:cmu_62_07')}`",
                data.get("shield", "default"),
                _header_comment(path),
            ]
        )
    return _table(["experiment", "human", "shield preset", "about"], rows)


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
    "experiments": experiments,
    "train-configs": train_configs,
    "agents": agents,
}


def render(markdown: str) -> str:
    """``markdown`` with every marker replaced by its table (KeyError for an unknown one)."""
    return MARKER.sub(lambda m: GENERATORS[m.group(1)](), markdown)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 (mkdocs API)
    return render(markdown)
