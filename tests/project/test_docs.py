"""The documentation site: every Python example in ``docs/`` runs, the generated tables name
everything shipped, the worked "shield your own env" example is safe, the results page is the
one ``safeshield reproduce`` wrote, and ``mkdocs build --strict`` succeeds."""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

DOCS = REPO / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
BLOCKS = [
    (page, i, code)
    for page in PAGES
    for i, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))
    if not code.lstrip().startswith("--8<--")  # an included file: tested on its own below
]


#: The packages whose examples import from their top level only (their ``_EXPORTS`` surface).
OUR_PACKAGES = ("safeshield_env", "policies")
#: Deep imports the docs' examples may keep, with the reason.
DEEP_IMPORT_EXCEPTIONS = {
    # a geometry helper of the worked example, deliberately not in the import surface
    "safeshield_env.geometry",
}
#: Python files the docs show (``--8<--`` includes), checked like the blocks.
INCLUDED = sorted((DOCS / "examples").glob("*.py"))
#: A Sphinx cross-reference role, which mkdocstrings-python shows raw.
RAW_ROLE = re.compile(r":(class|meth|func|mod|data|attr|exc|obj):`")


def deep_imports(code: str) -> list[str]:
    """Modules below ``safeshield_env`` / ``policies`` that ``code`` imports from (not allowed
    ones): examples use ``from safeshield_env import ...`` / ``from policies import ...``."""
    import ast

    found = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            root = name.split(".")[0]
            if root in OUR_PACKAGES and name != root and name not in DEEP_IMPORT_EXCEPTIONS:
                found.append(name)
    return found


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: Examples that run an agent for seconds: `make test` only.
SLOW_EXAMPLES = {"rl.md[0]"}


@pytest.mark.parametrize(
    ("page", "i", "code"),
    [
        pytest.param(
            p, i, c, id=f"{p.relative_to(DOCS)}[{i}]",
            marks=pytest.mark.slow if f"{p.relative_to(DOCS)}[{i}]" in SLOW_EXAMPLES else (),
        )
        for p, i, c in BLOCKS
    ],
)  # fmt: skip
def test_docs_example_runs(page, i, code, monkeypatch):
    monkeypatch.chdir(REPO)  # examples name files relative to the checkout's root
    exec(
        compile(code, f"{page.relative_to(REPO)}[python block {i}]", "exec"),
        {"__name__": "__doc__"},
    )


@pytest.mark.parametrize(
    ("name", "code"),
    [(f"{p.relative_to(DOCS)}[{i}]", c) for p, i, c in BLOCKS]
    + [(str(f.relative_to(DOCS)), f.read_text()) for f in INCLUDED],
)
def test_docs_examples_import_from_the_top_level(name, code):
    """The examples import what they use from ``safeshield_env`` and ``policies`` (the lazy import
    surface, ``_EXPORTS``), not from the modules that define it; the API pages and the prose say
    where a name lives."""
    assert not deep_imports(code), f"{name}: {deep_imports(code)}"


def test_no_raw_sphinx_roles_in_docstrings():
    """mkdocstrings-python renders Markdown, not reST: a ``:class:`x``` role shows raw on the API
    pages. Cross-references are autorefs links, ``[`Name`][dotted.path]``, or plain code for
    what the API pages do not render."""
    left = [
        f"{path.relative_to(REPO)}:{n}"
        for package in OUR_PACKAGES
        for path in sorted((REPO / package).rglob("*.py"))
        for n, line in enumerate(path.read_text().splitlines(), start=1)
        if RAW_ROLE.search(line)
    ]
    assert not left, f"{len(left)} raw roles, e.g. {left[:5]}"


def test_every_marker_is_generated_and_names_what_is_shipped():
    import gymnasium as gym

    from policies.pretrained import shipped_agents
    from safeshield_env.config import config_names

    hooks = _hooks()
    used = {m for page in PAGES for m in hooks.MARKER.findall(page.read_text())}
    assert used == set(hooks.GENERATORS)  # every table appears on a page, none is unknown
    text = {name: gen() for name, gen in hooks.GENERATORS.items()}
    for env_id in (k for k in gym.registry if k.startswith("SafeShield/")):
        assert f"`{env_id}`" in text["env-ids"]
    from safeshield_env.envs.layout import LAYOUTS
    from safeshield_env.human.body import PARTS
    from safeshield_env.robot.config import DYNAMIC_TRACKING

    for layout in LAYOUTS.values():  # every slot of v0 and v1
        for name, _ in layout.fields:
            assert f"`{name}`" in text["obs-layout"], name
    for part in PARTS:
        assert f"`{part.name}`" in text["body-coverage"], part.name
    for robot in DYNAMIC_TRACKING:
        assert f"`{robot}`" in text["robot-tracking"], robot
    assert "`targets_low`" in text["reach-params"] and "`speed`" in text["reach-params"]
    for kind, marker in (("shield", "shield-presets"), ("experiments", "experiments"),
                         ("train", "train-configs"), ("scenarios", "scenarios"),
                         ("shield", "body-coverage")):  # fmt: skip
        for name in config_names(kind):
            assert f"`{name}`" in text[marker], (kind, name)
    for name in shipped_agents():
        assert f"`pretrained:{name}`" in text["agents"]
    assert hooks.MARKER.search(hooks.render("x <!-- generated: agents --> y")) is None


def test_shield_your_own_env_example_is_safe():
    sys.path.insert(0, str(DOCS / "examples"))
    try:
        from point_env import go_to_goal, make_shielded_point_env
    finally:
        sys.path.remove(str(DOCS / "examples"))
    env = make_shielded_point_env()
    obs, _ = env.reset(seed=0)
    gaps, interventions, terminated = [], 0, False
    for _ in range(600):
        obs, _, terminated, _, info = env.step(go_to_goal(obs, env.unwrapped.goal))
        gaps.append(info["gap"])
        interventions += info["shield"]["intervened"]
        if terminated:
            break
    assert terminated, "the point robot did not reach its goal"
    assert interventions > 0, "the arm never came close: the example shows nothing"
    assert min(gaps) > 0, f"the ball touched the arm (gap {min(gaps):.3f} m)"
    # unshielded, the same controller flies into the arm: the example is not trivially safe
    raw = env.unwrapped
    obs, _ = raw.reset(seed=0)
    raw_gaps = []
    for _ in range(600):
        obs, _, terminated, _, info = raw.step(go_to_goal(obs, raw.goal))
        raw_gaps.append(info["gap"])
        if terminated:
            break
    assert min(raw_gaps) < 0


def test_results_page_is_reproduce_s_report():
    from policies.jobs.experiments.reproduce import REPORT_NAME  # noqa: F401  (the name it writes)

    page = DOCS / "results" / "default" / "index.md"
    text = page.read_text()
    assert text.startswith("<!-- written by `safeshield reproduce`")
    for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (page.parent / image).is_file(), image


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mkdocs") is None and importlib.util.find_spec("mkdocs") is None,
                    reason="mkdocs not installed (pip install '.[docs]')")  # fmt: skip
def test_mkdocs_builds_strict(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-4000:]
    assert (tmp_path / "site" / "env" / "index.html").is_file()


def test_train_configs_are_what_the_rl_page_says_rl_zoo3_reads():
    """A train config without ``base:`` holds its hyperparameters under the env id, in the zoo's
    format (what rl_zoo3 reads as ``--conf-file``); one with ``base:`` names a config that is
    shipped (the page tells the zoo user to give it that file)."""
    import yaml

    from safeshield_env import ENV_ID
    from safeshield_env.config import CONFIG_DIR, config_names

    for name in config_names("train"):
        data = yaml.safe_load((CONFIG_DIR / "train" / f"{name}.yaml").read_text())
        if "base" in data:
            assert Path(str(data["base"])).stem in config_names("train"), name
        else:
            block = data.get(ENV_ID)
            assert isinstance(block, dict) and "n_timesteps" in block, name
