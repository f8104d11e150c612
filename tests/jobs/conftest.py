"""Every test in this folder is ``slow``: these run the jobs (training, sweeps, the reproduction,
benchmark runs, videos, the shipped agents), seconds to minutes each. ``make test-fast``
(``pytest -m "not slow"``) leaves them out; ``make test`` runs them. The jobs' fast tests (CLI
parsing, config files, report computations) are in ``tests/jobs_fast/``."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects by marker
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if HERE in item.path.resolve().parents:
            item.add_marker(pytest.mark.slow)
