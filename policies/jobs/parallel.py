"""Cells of ``safeshield reproduce``, ``sweep`` and ``benchmark`` as Ray tasks (``--ray``,
``--ray-address``).

Ray is an optional extra (``pip install .[ray]``) and imported only here, only when a Ray run
is asked for. Each cell is one task; the driver receives the cells as they finish and hands
them to a callback (which writes them), so an interrupted run keeps every finished cell. A
task whose worker dies (killed, out of memory, node lost) is run again by Ray up to
``max_retries`` times; an exception raised by the cell itself is not retried.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

from safeshield_env.errors import SafeShieldError

#: ``ray_address`` that starts a new local Ray instead of connecting to a running one.
LOCAL = "local"
INSTALL_HINT = "Ray is not installed: pip install .[ray] (or pip install 'ray>=2.9')"

#: One cell: (letter, condition, seed index, video path or None).
CellJob = tuple[str, str, int, Any]


def _import_ray():
    try:
        import ray
    except ImportError as e:
        raise SafeShieldError(f"--ray / --ray-address: {INSTALL_HINT}") from e
    return ray


def _local_cpus() -> int:
    # the CPUs this process may use (a container or taskset may allow fewer than the machine has)
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _letters_interleaved(jobs: Sequence[CellJob]) -> list[int]:
    """Job indices with every letter's first cell before any letter's second, and so on.

    Each task fits its letter's HSMM or loads it from the node's cache; in this order the
    tasks that start together fit different letters instead of the same one twice.
    """
    seen: Counter[str] = Counter()
    rank = []
    for i, (letter, *_) in enumerate(jobs):
        rank.append((seen[letter], i))
        seen[letter] += 1
    return [i for _, i in sorted(rank)]


def run_cells_ray(
    cfg: Any,
    jobs: Sequence[CellJob],
    on_result: Callable[[int, dict], None],
    cell_fn: Callable[..., dict],
    address: str = LOCAL,
    max_retries: int = 3,
) -> None:
    """Run ``cell_fn(cfg, letter, condition, seed_index, video=path)`` for every job as a Ray
    task and call ``on_result(job_index, cell)`` in the driver as each one finishes.

    Parameters
    ----------
    cfg : ExperimentConfig
        The experiment (sent to every task).
    jobs : sequence of (letter, condition, seed_index, video)
        The cells to run.
    on_result : callable
        Called with the job's index in ``jobs`` and the cell's dict, in finishing order.
    cell_fn : callable
        The cell function ([`policies.jobs.experiments.reproduce.run_cell`][]); it must be
        importable (or picklable) on every node.
    address : str
        ``"local"``: start a local Ray with this machine's CPUs; otherwise ``ray.init(address=)``
        of a running cluster (``"auto"``, ``"HOST:PORT"``, ``"ray://HOST:10001"``). If Ray is
        already initialised in this process it is used as it is.
    max_retries : int
        Times Ray runs a cell again whose worker died.

    Raises
    ------
    SafeShieldError
        Ray not installed, or some cells failed (named; the others were all handed to
        ``on_result`` first, so ``--resume`` runs only the failed ones).
    """
    run_tasks_ray(
        cell_fn,
        [((cfg, letter, cond, s), {"video": video}) for letter, cond, s, video in jobs],
        on_result,
        names=[f"{letter} {cond} seed {s}" for letter, cond, s, _ in jobs],
        order=_letters_interleaved(jobs),
        address=address,
        max_retries=max_retries,
        job="reproduce",
    )


def run_tasks_ray(
    fn: Callable[..., dict],
    calls: Sequence[tuple[tuple, dict]],
    on_result: Callable[[int, dict], None],
    names: Sequence[str],
    order: Sequence[int] | None = None,
    address: str = LOCAL,
    max_retries: int = 3,
    job: str = "sweep",
) -> None:
    """Run ``fn(*args, **kwargs)`` for every ``(args, kwargs)`` of ``calls`` as a Ray task (one
    CPU each, submitted in ``order``) and call ``on_result(index, result)`` in the driver as each
    finishes; the failed ones (by ``names``) are reported after all others were handed over.
    ``address`` and ``max_retries`` as in ``run_cells_ray``."""
    if not calls:
        return
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        if address == LOCAL:
            ray.init(num_cpus=_local_cpus(), include_dashboard=False, log_to_driver=False)
        else:
            try:
                ray.init(address=address, log_to_driver=False)
            except ConnectionError as e:
                raise SafeShieldError(
                    f"--ray-address {address}: no Ray cluster there ({e}); start one with "
                    "`ray start --head` (and `ray start --address=HEAD:6379` on the others)"
                ) from e
    try:
        task = ray.remote(fn).options(num_cpus=1, max_retries=max_retries)
        refs = {}
        for i in range(len(calls)) if order is None else order:
            args, kwargs = calls[i]
            refs[task.remote(*args, **kwargs)] = i
        failed: list[tuple[int, BaseException]] = []
        pending = list(refs)
        while pending:
            (ref,), pending = ray.wait(pending, num_returns=1)
            i = refs[ref]
            try:
                result = ray.get(ref)
            except Exception as e:  # the task's own error or its worker lost after the retries
                failed.append((i, e))
                continue
            on_result(i, result)
    finally:
        if started:
            ray.shutdown()
    if failed:
        which = ", ".join(names[i] for i, _ in failed)
        raise SafeShieldError(
            f"{job}: {len(failed)} cell(s) failed on Ray: {which}; the others are saved, "
            f"--resume runs only these. First error: {failed[0][1]}"
        ) from failed[0][1]
