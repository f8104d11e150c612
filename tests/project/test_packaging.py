"""``pip install .`` gives a package that works on its own: a wheel built from the checkout,
installed into a throwaway environment, makes both registered envs and runs the CLI from a
directory outside the checkout (configs are found inside the installed package)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

SMOKE = """
import pathlib, sys
import gymnasium as gym
import numpy as np
import safeshield_env
from safeshield_env.config import CONFIG_DIR

here = pathlib.Path(safeshield_env.__file__).resolve()
assert "site-packages" in here.parts, here
assert not here.is_relative_to(pathlib.Path(sys.argv[1])), here
assert (CONFIG_DIR / "env" / "default.yaml").is_file(), CONFIG_DIR
for env_id in (safeshield_env.ENV_ID, safeshield_env.SHIELDED_ENV_ID):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == safeshield_env.MAX_EPISODE_STEPS
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.zeros(3, np.float32))
    assert obs.shape == env.observation_space.shape
    env.close()
from policies.jobs.rl.checkpoints import PRETRAINED_DIR, load_trained

assert "site-packages" in PRETRAINED_DIR.parts, PRETRAINED_DIR
for model in sorted(PRETRAINED_DIR.glob("*.zip")):  # each with its statistics and run config
    trained = load_trained(f"pretrained:{model.stem}")
    assert trained.vecnormalize is not None and trained.config is not None, model
print("ok")
"""


def _source_tree(dst: Path) -> Path:
    """The files a clone would have (tracked, or new and not ignored), copied so that the build
    leaves the checkout alone."""
    files = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    for name in filter(None, files):
        src = REPO / os.fsdecode(name)
        out = dst / os.fsdecode(name)
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            out.symlink_to(os.readlink(src))
        elif src.is_file():
            shutil.copy2(src, out)
    return dst


@pytest.mark.skipif(shutil.which("git") is None or not (REPO / ".git").exists(), reason="no git")
def test_the_wheel_works_outside_the_checkout(tmp_path):
    src = _source_tree(tmp_path / "src")
    wheels = tmp_path / "wheels"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(wheels), str(src)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = wheels.glob("safeshield_hrc-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {
        f"policies/pretrained/{p.name}"
        for p in (REPO / "policies/pretrained").iterdir()
        if p.suffix in (".zip", ".pkl", ".yaml", ".json")
    }
    assert shipped and shipped <= names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), "LICENSE not shipped"
    (meta,) = [n for n in names if n.endswith(".dist-info/METADATA")]
    metadata = zipfile.ZipFile(wheel).read(meta).decode()
    import safeshield_env

    assert f"Version: {safeshield_env.__version__}" in metadata
    requires = [line for line in metadata.splitlines() if line.startswith("Requires-Dist:")]
    heavy = [r for r in requires if r.split()[1].startswith(("torch", "stable", "tensorboard"))]
    assert heavy and all('extra == "rl"' in r for r in heavy), heavy  # only in [rl]

    # A throwaway environment: its own site-packages for the wheel; the project's dependencies
    # from this interpreter's site-packages through a .pth path line (which, unlike the
    # site-packages' own .pth files, does not bring the checkout's editable install along).
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    Path(site, "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index",
         "-q", str(wheel)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert install.returncode == 0, install.stderr[-3000:]

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    smoke = subprocess.run(
        [str(py), "-c", SMOKE, str(REPO)],
        cwd=outside, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert smoke.returncode == 0 and smoke.stdout.strip().endswith("ok"), smoke.stderr[-3000:]
    cli = subprocess.run(
        [str(venv / "bin" / "safeshield"), "--help"],
        cwd=outside, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert cli.returncode == 0, cli.stderr[-3000:]
    assert "reproduce" in cli.stdout and "train" in cli.stdout
    listing = subprocess.run(
        [str(venv / "bin" / "safeshield"), "list"],
        cwd=outside, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert listing.returncode == 0, listing.stderr[-3000:]
    assert "pretrained:ppo_M" in listing.stdout and "ppo" in listing.stdout
