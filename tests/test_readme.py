"""The README's Python examples run as written, and every ``safeshield ...`` command line in the
README and the docs parses with the real parser (flags that exist, values they accept)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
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
    exec(compile(BLOCKS[i], f"README.md[python block {i}]", "exec"), {"__name__": "__readme__"})


@pytest.mark.parametrize(("page", "line"), COMMANDS, ids=[c for _, c in COMMANDS])
def test_documented_command_lines_parse(page, line):
    from policies.cli import build_parser

    argv = shlex.split(line)[1:]
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse's way to refuse
        pytest.fail(f"{page.name}: `{line}` does not parse (exit {exc.code})")
