"""The package layout: no import cycles, ``safeshield_env`` never imports ``policies``, and the
CLI's fast-start choice lists match the library's."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("safeshield_env", "policies")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _import_graph() -> dict[str, set[str]]:
    """Module -> project modules it imports (anywhere in the file, lazy imports included)."""
    files = {_module_name(p): p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        deps: set[str] = set()
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            deps.update(t for t in targets if t in files and t != name)
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if d not in state and (found := visit(d)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_policies_has_no_import_cycle():
    graph = _import_graph()
    sub = {m: {d for d in ds if d.startswith("policies")} for m, ds in graph.items()}
    sub = {m: ds for m, ds in sub.items() if m.startswith("policies")}
    # a package's __init__ importing nothing of its own is what keeps `policies.rl.x` acyclic
    assert _cycle(sub) is None, " -> ".join(_cycle(sub) or [])


def test_safeshield_env_never_imports_policies():
    graph = _import_graph()
    wrong = {m: sorted(d for d in ds if d.startswith("policies")) for m, ds in graph.items()}
    wrong = {m: ds for m, ds in wrong.items() if m.startswith("safeshield_env") and ds}
    assert not wrong


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_cli_choices_match_the_library():
    from policies import cli
    from policies.rl.evaluate import POLICIES
    from policies.rl.hyperparams import ALGOS
    from safeshield_env.task.letters import LETTERS

    assert cli.EVAL_POLICIES == POLICIES
    assert tuple(cli.LETTERS) == tuple(LETTERS)
    assert set(ALGOS) == set(cli.ALGO_NAMES)


@pytest.mark.parametrize("module", ["policies.rl", "policies.experiments", "policies"])
def test_package_inits_import_nothing_heavy(module):
    # `safeshield --help` builds every subcommand's parser: it must not pull torch
    import subprocess
    import sys

    code = f"import sys, {module}, policies.cli; print('torch' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
