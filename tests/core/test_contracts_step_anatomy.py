"""The shape of one shielded step: the shield and the env talk only through the step's action,
the observation and the :class:`~safeshield_env.contracts.ShieldableEnv` members (no call from
the env back into the shield, none from the shield into the env's internals), and the env's and
the wrapper's functions stay short enough to read."""

from __future__ import annotations

import ast
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env.contracts import ShieldableEnv
from tests.conftest import REPO

PKG = REPO / "safeshield_env"
#: Functions no longer than this many lines (def to last line, docstring included).
MAX_LINES = 40
SHORT = [
    *sorted((PKG / "envs").glob("*.py")),
    PKG / "shield" / "wrapper.py",
    PKG / "shield" / "shield.py",
]
#: What the shield may call on the env: the protocol's members (properties are calls too).
ALLOWED = {n for n in dir(ShieldableEnv) if not n.startswith("_")} | set(
    ShieldableEnv.__annotations__
)


def _long_functions(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    return [
        f"{path.name}:{n.name} ({n.end_lineno - n.lineno + 1} lines)"
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        and n.end_lineno - n.lineno + 1 > MAX_LINES
    ]


def test_env_and_shield_functions_are_short():
    assert [f for p in SHORT for f in _long_functions(p)] == []


def test_the_length_check_sees_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    (tmp_path / "m.py").write_text(f"def f():\n{body}\n")
    assert _long_functions(tmp_path / "m.py") == [f"m.py:f ({MAX_LINES + 1} lines)"]


def _side(path: str) -> str | None:
    """``shield`` or ``env`` for a project file of either side, else None."""
    rel = Path(path).resolve()
    try:
        parts = rel.relative_to(PKG).parts
    except ValueError:
        return None
    if parts[0] == "shield":
        return "shield"
    if parts[0] in ("envs", "sim", "task", "human"):
        return "env"
    return None


def _calls_of_one_step(env: gym.Env, action: np.ndarray) -> list[tuple[str, str, str]]:
    """``(caller side, callee side, callee name)`` of every call between project files."""
    calls: list[tuple[str, str, str]] = []

    def prof(frame, event, arg):
        if event != "call" or frame.f_back is None:
            return
        callee = _side(frame.f_code.co_filename)
        caller = _side(frame.f_back.f_code.co_filename)
        if callee and caller and callee != caller:
            calls.append((caller, callee, frame.f_code.co_name))

    sys.setprofile(prof)
    try:
        env.step(action)
    finally:
        sys.setprofile(None)
    return calls


def violations(calls: list[tuple[str, str, str]]) -> list[str]:
    """The calls that break the step's shape: env -> shield at all, shield -> env beyond the
    protocol (``step``, ``reset`` and ``__init__``s of the wrappers between are Gymnasium's)."""
    bad = []
    for caller, callee, name in calls:
        if caller == "env" and callee == "shield":
            bad.append(f"env calls the shield's {name}")
        elif caller == "shield" and callee == "env" and name not in ALLOWED | {"step"}:
            bad.append(f"the shield calls the env's {name}")
    return bad


def test_the_anatomy_check_flags_side_channels():
    assert violations([("shield", "env", "command_input")]) == [
        "the shield calls the env's command_input"
    ]
    flagged = violations([("env", "shield", "would_verify")])
    assert flagged == ["env calls the shield's would_verify"]
    assert violations([("shield", "env", "plan_state"), ("shield", "env", "measurement")]) == []


@pytest.mark.parametrize("kw", [{}, {"scenario": "reaching", "robot": {"control": "dynamic"}}])
def test_shield_and_env_meet_only_through_the_protocol(kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(safeshield_env.DRAW_LETTER_SHIELDED_V1_ID, **kw)
        env.reset(seed=0)
        a = np.array([0.3, 0.1, 0.0], np.float32)
        for _ in range(5):
            env.step(a)
        calls = _calls_of_one_step(env, a)
        env.close()
    assert any(c[:2] == ("shield", "env") for c in calls)  # the tracer saw the crossing
    assert violations(calls) == []
