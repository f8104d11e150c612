"""The train configs state only what differs from their base, and resolve as before.

Every ``configs/train`` variant is a ``base:`` + diff (the algorithm files ``ppo.yaml``,
``sac.yaml``, ``td3.yaml`` stay complete: they are rl_zoo3's ``--conf-file``). The resolved
configs must equal those of the full copies they replaced, read from git at
:data:`BEFORE_DEDUP` with the same reader (skipped where git or that commit is unavailable).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from policies.jobs.rl.config import read_train_yaml
from safeshield_env import ENV_ID, SHIELDED_ENV_ID, SHIELDED_IDS
from safeshield_env.config import load_yaml
from tests.conftest import REPO

ROOT = REPO
TRAIN = ROOT / "configs" / "train"
#: Last commit whose variants were full copies.
BEFORE_DEDUP = "7aa2406"
#: The complete files (rl_zoo3 reads them); every other config names a base.
COMPLETE = {"ppo.yaml", "sac.yaml", "td3.yaml"}
CONFIGS = sorted(p.name for p in TRAIN.glob("*.yaml"))


def _git_show(rev: str, rel: str) -> str | None:
    if shutil.which("git") is None:
        return None
    out = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:{rel}"], capture_output=True, text=True
    )
    return out.stdout if out.returncode == 0 else None


@pytest.fixture(scope="module")
def before_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The configs at :data:`BEFORE_DEDUP`, with ``base: name`` made a path into this folder
    (configs added since, e.g. ``ppolag.yaml``, are not there)."""
    if _git_show(BEFORE_DEDUP, "configs/train/ppo.yaml") is None:
        pytest.skip(f"git or commit {BEFORE_DEDUP} unavailable")
    out = tmp_path_factory.mktemp("before")
    for name in CONFIGS:
        text = _git_show(BEFORE_DEDUP, f"configs/train/{name}")
        if text is None:
            continue  # new since the dedup: nothing to compare with
        lines = [
            f"{ln}.yaml" if ln.startswith("base:") and not ln.rstrip().endswith(".yaml") else ln
            for ln in text.splitlines()
        ]
        (out / name).write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize("name", CONFIGS)
def test_config_resolves_as_before(name: str, before_dir: Path) -> None:
    resolved = read_train_yaml(TRAIN / name)
    if not (before_dir / name).is_file():  # added after the dedup: it must still resolve
        assert resolved
        return
    # env.env_id came later, on purpose (the move of the shipped configs to v1): not compared
    resolved.get("env", {}).pop("env_id", None)
    assert resolved == read_train_yaml(before_dir / name)


@pytest.mark.parametrize("name", CONFIGS)
def test_variants_name_a_base(name: str) -> None:
    data = load_yaml(TRAIN / name)
    if name in COMPLETE:
        assert "base" not in data, f"{name} is rl_zoo3's --conf-file: it must be complete"
    else:
        assert "base" in data, f"{name}: state only what differs (base: + diff)"


@pytest.mark.parametrize("name", [n for n in CONFIGS if n not in COMPLETE])
def test_zoo_conf_writes_the_resolved_config(name: str, tmp_path: Path) -> None:
    from policies.jobs.rl.zoo_conf import write_zoo_conf

    out = write_zoo_conf(name.removesuffix(".yaml"), tmp_path / "zoo.yaml")
    written = load_yaml(out)
    assert "base" not in written
    resolved = read_train_yaml(TRAIN / name)
    # the zoo reads the block of its --env: for a v1 config it is also under env.env_id
    env_id = resolved["env"].get("env_id", ENV_ID)
    if env_id != ENV_ID:
        assert written.pop(env_id) == resolved[ENV_ID]
        assert written.pop(SHIELDED_IDS[env_id]) == resolved.get(SHIELDED_ENV_ID, resolved[ENV_ID])
    assert written == resolved


def test_zoo_conf_names_a_missing_config(tmp_path: Path) -> None:
    from policies.jobs.rl.zoo_conf import main
    from safeshield_env.errors import ConfigError

    with pytest.raises(ConfigError, match="no_such_config"):
        main(["no_such_config", str(tmp_path / "x.yaml")])
