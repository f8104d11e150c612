"""The whole suite: every cell not yet done (its ``<out>/cells/<cell>.json`` missing) is run,
sequentially with a progress bar or as Ray tasks (``ray_address``), each written as it finishes,
then the report (``policies.jobs.benchmark.report.write_report``). An interrupted learner
continues from its latest checkpoint (``policies.jobs.rl.sweep.train_or_continue``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from policies.jobs.benchmark.cells import run_cell
from policies.jobs.benchmark.report import write_report
from policies.jobs.benchmark.suite import Suite
from safeshield_env.atomic import atomic_open


def run_suite(
    suite: Suite,
    out: str | Path,
    ray_address: str | None = None,
    page: str | Path | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the suite's missing cells into ``out`` and write the report; returns its rows."""
    out = Path(out)
    (out / "cells").mkdir(parents=True, exist_ok=True)
    cells = suite.cells()
    todo = [c for c in cells if not (out / "cells" / f"{c.name}.json").is_file()]
    bar = tqdm(
        total=len(cells),
        initial=len(cells) - len(todo),
        desc=f"benchmark {suite.name}",
        unit="cell",
        disable=not progress,
    )

    def done(k: int, result: dict[str, Any]) -> None:
        with atomic_open(out / "cells" / f"{todo[k].name}.json") as f:
            json.dump(result, f, allow_nan=False)
        bar.update(1)

    try:
        if ray_address is None:
            for k, c in enumerate(todo):
                bar.set_postfix_str(c.name)
                done(k, run_cell(suite, c, str(out)))
        else:
            from policies.jobs.parallel import run_tasks_ray

            run_tasks_ray(
                run_cell,
                [((suite, c, str(out)), {}) for c in todo],
                done,
                names=[c.name for c in todo],
                address=ray_address,
                job="benchmark",
            )
    finally:
        bar.close()
    return write_report(suite, out, page)


__all__ = ["run_suite"]
