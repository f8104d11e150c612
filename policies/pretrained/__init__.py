"""The agents shipped with the package: ``<algo>_<letter>.zip`` (an SB3 model) with its
``_vecnormalize.pkl`` statistics and ``_config.yaml`` run config beside it.

Name one as ``pretrained:<name>`` wherever a model path is taken (``safeshield evaluate
--model pretrained:ppo_M``); ``safeshield list`` prints them. This module needs no torch.
"""

from __future__ import annotations

from pathlib import Path

from safeshield_env.errors import SafeShieldError

#: The folder of the shipped agents, inside the installed package.
PRETRAINED_DIR = Path(__file__).resolve().parent
#: Prefix of a shipped agent's name in place of a path: ``pretrained:ppo_M``.
PRETRAINED_PREFIX = "pretrained:"


def shipped_agents() -> list[str]:
    """Names of the shipped agents (``ppo_M``, ...), sorted."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.zip"))


def model_path(path: str | Path) -> Path:
    """The file of ``path``: ``pretrained:<name>`` is ``<name>.zip`` of the shipped agents,
    anything else a path.

    Raises
    ------
    SafeShieldError
        ``pretrained:<name>`` with a name that is not shipped (the message lists those that are).
    """
    s = str(path)
    if s.startswith(PRETRAINED_PREFIX):
        name = s[len(PRETRAINED_PREFIX) :]
        if name not in shipped_agents():
            known = ", ".join(PRETRAINED_PREFIX + n for n in shipped_agents())
            raise SafeShieldError(f"--model: no shipped agent {s!r}; shipped: {known}")
        return PRETRAINED_DIR / f"{name}.zip"
    return Path(path)
