"""The package layout: no import cycles, ``safeshield_env`` never imports ``policies``, and the
CLI's fast-start choice lists match the library's."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import REPO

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
        for node in _runtime_nodes(ast.parse(path.read_text())):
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


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node except those under ``if TYPE_CHECKING:`` (imports for annotations only)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return [n for n in ast.walk(tree) if id(n) not in skip]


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
    # a package's __init__ importing nothing of its own is what keeps `policies.jobs.rl.x` acyclic
    assert _cycle(sub) is None, " -> ".join(_cycle(sub) or [])


def test_safeshield_env_never_imports_policies():
    graph = _import_graph()
    wrong = {m: sorted(d for d in ds if d.startswith("policies")) for m, ds in graph.items()}
    wrong = {m: ds for m, ds in wrong.items() if m.startswith("safeshield_env") and ds}
    assert not wrong


#: The jobs: what runs agents (CLI, train/evaluate/sweep, reproduce/demo, benchmark suites, Ray).
JOBS = "policies.jobs"
#: Modules outside the jobs that may import them: entry points that only start the CLI.
JOB_ENTRY_POINTS = ("policies.__main__",)


def _in_jobs(module: str) -> bool:
    return module == JOBS or module.startswith(JOBS + ".")


def _jobs_imports(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """Module outside :data:`JOBS` (and not an entry point) -> the job modules it imports."""
    wrong = {
        m: sorted(d for d in ds if _in_jobs(d))
        for m, ds in graph.items()
        if not _in_jobs(m) and m not in JOB_ENTRY_POINTS
    }
    return {m: ds for m, ds in wrong.items() if ds}


def test_the_jobs_scan_finds_an_agent_importing_a_job():
    graph = {
        "policies.mpc": {"policies.jobs.rl.config"},
        "policies.jobs.cli": {"policies.mpc", "policies.jobs.rl"},
        "policies.jobsite": {"policies.mpc"},
        "policies.__main__": {"policies.jobs.cli"},
    }
    assert _jobs_imports(graph) == {"policies.mpc": ["policies.jobs.rl.config"]}


def test_agents_never_import_the_jobs():
    """Agents (and safeshield_env) never import ``policies.jobs``, lazy imports included: the
    jobs run agents, never the reverse."""
    assert _jobs_imports(_import_graph()) == {}


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_cli_choices_match_the_library():
    from policies.jobs import cli
    from policies.jobs.rl.evaluate import POLICIES
    from policies.jobs.rl.hyperparams import ALGOS
    from safeshield_env.task.letters import LETTERS

    assert cli.EVAL_POLICIES == POLICIES
    assert tuple(cli.LETTERS) == tuple(LETTERS)
    assert set(ALGOS) == set(cli.ALGO_NAMES)


@pytest.mark.parametrize(
    "module",
    [
        "policies",
        "policies.learners",
        "policies.jobs",
        "policies.jobs.rl",
        "policies.jobs.experiments",
        "policies.jobs.benchmark",
        "policies.__main__",
    ],
)
def test_package_inits_import_nothing_heavy(module):
    # `safeshield --help` builds every subcommand's parser: it must not pull torch
    import subprocess
    import sys

    code = f"import sys, {module}, policies.jobs.cli; print('torch' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_no_import_cycle_anywhere():
    graph = _import_graph()
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def _pybullet_imports(source: str) -> list[int]:
    """Lines that import pybullet (or pybullet_data, pybullet_utils, ...), lazy imports too."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or ""]
        if any(n.split(".")[0].startswith("pybullet") for n in names):
            lines.append(node.lineno)
    return lines


def test_pybullet_is_imported_only_under_sim():
    """The one door to PyBullet: no module outside ``safeshield_env/sim`` imports it."""
    offenders = []
    for folder in ("safeshield_env", "policies", "benchmarks"):
        for path in (REPO / folder).rglob("*.py"):
            rel = path.relative_to(REPO).as_posix()
            if not rel.startswith("safeshield_env/sim/"):
                offenders += [f"{rel}:{n}" for n in _pybullet_imports(path.read_text())]
    assert offenders == []


def test_the_scan_finds_lazy_and_aliased_imports():
    src = "import numpy\ndef f():\n    import pybullet as p\n    from pybullet_data import x\n"
    assert _pybullet_imports(src) == [3, 4]
    assert _pybullet_imports("import numpy\nfrom .pybullet import x\n") == []


#: Modules that are a package's internals: only modules of the same package import them.
INTERNAL_MODULES = ("safeshield_env.shield.verifier_kernels",)


def _package_of(module: str) -> str:
    """The package ``module`` belongs to (itself for a package)."""
    return (
        module
        if (REPO / module.replace(".", "/") / "__init__.py").is_file()
        else (module.rpartition(".")[0])
    )


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_imports(sources: dict[str, str] | None = None) -> list[str]:
    """``module:line target`` of every import, anywhere in a file, of another package's
    private (``_``-prefixed) name or module, or of a module in :data:`INTERNAL_MODULES` from
    outside its package. ``sources``: ``{module name: source}`` (default: the project's)."""
    if sources is None:
        sources = {
            _module_name(p): p.read_text() for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")
        }
    offenders = []
    for name, source in sources.items():
        package = _package_of(name)
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Import):
                pairs = [(a.name, None) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                pairs = [(base, a.name) for a in node.names]
            else:
                continue
            for module, member in pairs:
                if module.split(".")[0] not in PACKAGES:
                    continue
                parts = module.split(".")
                if member is not None and _private(member):
                    owner = _package_of(module)  # a private name (or module) of this package
                elif any(_private(x) for x in parts):
                    first = next(i for i, x in enumerate(parts) if _private(x))
                    owner = ".".join(parts[:first])
                elif module in INTERNAL_MODULES:
                    owner = _package_of(module)
                else:
                    continue
                if not (package == owner or package.startswith(owner + ".")):
                    target = module + (f".{member}" if member else "")
                    offenders.append(f"{name}:{node.lineno} {target}")
    return offenders


def test_the_private_import_scan_finds_what_it_should():
    found = _private_imports(
        {
            "policies.a": "from safeshield_env.robot._jit import jit\n"
            "from safeshield_env.shield.verifier import _load_config\n"
            "def f():\n    import safeshield_env.shield.verifier_kernels\n",
            "safeshield_env.shield.b": "from safeshield_env.shield.verifier_kernels import OK\n"
            "from safeshield_env.shield.verifier import _load_config\n"
            "from safeshield_env.robot.model import __doc__\n",
        }
    )
    assert found == [
        "policies.a:1 safeshield_env.robot._jit.jit",
        "policies.a:2 safeshield_env.shield.verifier._load_config",
        "policies.a:4 safeshield_env.shield.verifier_kernels",
    ]


def test_no_import_of_another_package_s_private_names_or_kernel_internals():
    assert _private_imports() == []


def test_cli_robots_match_the_robot_specs():
    from policies.jobs import cli
    from safeshield_env.robot.config import ROBOT_SPECS

    assert set(cli.ROBOTS) == set(ROBOT_SPECS)


# the env's simulation objects: policies/ reads the scene through the env's public methods
# (planning_context, render_frame, human_distance, human_segments), never through these.
_SIM_ATTRS = ("sim", "arm", "human")


def _sim_accesses(source: str) -> list[int]:
    """Lines reading ``<x>.sim`` at all, or through ``<x>.arm.<y>`` / ``<x>.human.<y>`` (not
    the env config's ``human`` section, ``<x>.cfg.human.<y>``)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Attribute):
            continue
        inner = node.value
        config = isinstance(inner, ast.Attribute) and (
            isinstance(inner.value, ast.Attribute) and inner.value.attr == "cfg"
        )
        if node.attr == "sim" or (
            isinstance(inner, ast.Attribute) and inner.attr in _SIM_ATTRS and not config
        ):
            lines.append(node.lineno)
    return sorted(set(lines))


def test_the_sim_access_scan_finds_chains():
    src = "a = env.unwrapped.sim\nb = base.arm.workspace\nc = base.human.segments[0]\n"
    assert _sim_accesses(src) == [1, 2, 3]
    assert _sim_accesses("m = base.cfg.human.motion\n") == []  # the config's section
    assert _sim_accesses("from safeshield_env.sim.camera import Camera\nx = env.dt\n") == []


def test_policies_never_reach_into_the_envs_simulation():
    found = [
        f"{p.relative_to(REPO)}:{line}"
        for p in sorted((REPO / "policies").rglob("*.py"))
        for line in _sim_accesses(p.read_text())
    ]
    assert found == [], f"policies/ reads the env's sim objects: {found}"
