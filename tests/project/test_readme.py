"""The README's Python examples run as written, and every ``safeshield ...`` command line in the
README and the docs parses with the real parser (flags that exist, values they accept)."""

from __future__ import annotations

import re
import shlex
import warnings

import pytest

from tests.conftest import REPO

README = REPO / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
PAGES = [README, *sorted((REPO / "docs").rglob("*.md"))]


def _fenced(text: str, language: str) -> list[str]:
    """Lines inside fenced blocks of ``language`` ("" for a bare fence)."""
    out, inside = [], None
    for line in text.splitlines():
        if line.startswith("```"):
            inside = line[3:].strip() if inside is None else None
        elif inside == language:
            out.append(line)
    return out


COMMANDS = [
    (page, line.split("#")[0].strip())
    for page in PAGES
    for line in _fenced(page.read_text(), "")
    if line.startswith("safeshield ")
]


def test_readme_has_examples_and_stays_short():
    assert BLOCKS and COMMANDS
    assert len(README.read_text().splitlines()) <= 200


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_readme_example_runs(i, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        exec(compile(BLOCKS[i], f"README.md[python block {i}]", "exec"), {"__name__": "__readme__"})
    stale = [str(w.message) for w in seen if "out of date" in str(w.message)]
    assert not stale, stale  # Gymnasium's "The environment ... is out of date" warning


def test_readme_examples_use_v1_ids_and_the_import_surface():
    from tests.project.test_docs import deep_imports

    for i, code in enumerate(BLOCKS):
        assert not re.search(r"-v0\b", code), f"README python block {i} uses a v0 id"
        assert not deep_imports(code), f"README python block {i}: {deep_imports(code)}"


@pytest.mark.parametrize(("page", "line"), COMMANDS, ids=[c for _, c in COMMANDS])
def test_documented_command_lines_parse(page, line):
    from policies.jobs.cli import build_parser

    argv = shlex.split(line)[1:]
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse's way to refuse
        pytest.fail(f"{page.name}: `{line}` does not parse (exit {exc.code})")
