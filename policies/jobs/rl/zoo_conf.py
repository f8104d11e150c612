"""Write a train config with its ``base:`` chain resolved, for rl_zoo3's ``--conf-file``.

The variants under ``configs/train`` state only what differs from their base (``base: td3``);
rl_zoo3 does not know ``base:``, so a variant is handed to it resolved::

    python -m policies.jobs.rl.zoo_conf td3_M_shield runs/td3_M_shield_zoo.yaml
    python -m rl_zoo3.train --algo td3 --env SafeShield/DrawLetterShielded-v1 \\
        --gym-packages safeshield_env --conf-file runs/td3_M_shield_zoo.yaml

The hyperparameters stay under the ``SafeShield/DrawLetter-v0`` key (the one block safeshield
reads, whatever ``env.env_id``); the written file also has them under ``env.env_id`` and its
shielded twin, the blocks the zoo reads for a v1 ``--env``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from policies.jobs.rl.config import read_train_yaml
from safeshield_env import ENV_ID, SHIELDED_ENV_ID, SHIELDED_IDS
from safeshield_env.atomic import atomic_open
from safeshield_env.config import config_path


def write_zoo_conf(config: str | Path, out: str | Path) -> Path:
    """Resolve ``config`` (a name under ``configs/train`` or a YAML path) and write it to ``out``.

    Parameters
    ----------
    config : str or Path
        The train config, e.g. ``"td3_M_shield"``.
    out : str or Path
        The YAML file to write (atomically); its folder must exist.

    Returns
    -------
    Path
        ``out``. Raises [`ConfigError`][safeshield_env.errors.ConfigError] naming the file when the
        config or a base in its chain is missing or malformed.
    """
    data = read_train_yaml(config_path("train", str(config)))
    # the zoo reads the block of its --env: the hyperparameters (kept under the v0 key) also
    # under env.env_id and its shielded twin
    env_id = (data.get("env") or {}).get("env_id")
    if env_id in SHIELDED_IDS and env_id != ENV_ID and ENV_ID in data:
        data[env_id] = data[ENV_ID]
        data[SHIELDED_IDS[env_id]] = data.get(SHIELDED_ENV_ID, data[ENV_ID])
    out = Path(out)
    with atomic_open(out, "w") as f:
        yaml.safe_dump(data, f, sort_keys=False)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m policies.jobs.rl.zoo_conf CONFIG OUT``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m policies.jobs.rl.zoo_conf CONFIG OUT.yaml", file=sys.stderr)
        return 2
    print(write_zoo_conf(args[0], args[1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
