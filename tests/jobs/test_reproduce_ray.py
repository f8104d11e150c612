"""``safeshield reproduce --ray``: the cells as Ray tasks give the sequential run's Table II, a
killed worker's cell is run again, and ``--resume`` after a failed Ray run runs only the
missing cells. Short: one letter, C0 and C1, a quick HSMM fit, a 4 s time limit."""

from __future__ import annotations

import json
import os
import sys

import pytest

from policies.jobs.experiments import reproduce as rep
from safeshield_env.errors import SafeShieldError

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

#: Fields of a cell that are wall-clock times (they differ between any two runs).
TIMINGS = ("verify_us", "predict_ms")


def _cfg() -> rep.ExperimentConfig:
    return rep.ExperimentConfig(
        letters=("C",),
        conditions=("C0", "C1"),
        time_limit=4.0,
        policy={"n_restarts": 1, "max_iter": 30},
    )


def _crashing(crash_condition, crash_marker, crashed_marker):
    """``run_cell`` whose worker dies (``os._exit``) on ``crash_condition`` while
    ``crash_marker`` exists, or only the first time if ``crash_marker`` is None; every crash
    touches ``crashed_marker``. A local function, so Ray pickles it by value into the workers."""
    run_cell = rep.run_cell

    def cell(cfg, letter, condition, seed_index=0, video=None):
        once = crash_marker is None and not crashed_marker.exists()
        always = crash_marker is not None and crash_marker.exists()
        if condition == crash_condition and (once or always):
            crashed_marker.touch()
            os._exit(1)
        return run_cell(cfg, letter, condition, seed_index, video=video)

    return cell


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The sequential run and a local Ray run in which C0's worker is killed once (so C0
    arrives after C1: the tables must still list the cells in the sequential order)."""
    pytest.importorskip("ray")
    base = tmp_path_factory.mktemp("ray")
    mp = pytest.MonkeyPatch()
    # one model cache for both runs (the fit is tested elsewhere); Ray's workers inherit it
    mp.setenv("SAFESHIELD_CACHE_DIR", str(base / "cache"))
    seq = rep.reproduce(_cfg(), base / "seq", progress=False)
    crashed = base / "crashed_once"
    mp.setattr(rep, "run_cell", _crashing("C0", None, crashed))
    par = rep.reproduce(_cfg(), base / "ray", progress=False, ray_address="local")
    mp.undo()
    yield base, seq, par, crashed


def test_ray_run_writes_the_sequential_table2(runs):
    base, seq, par, _ = runs
    assert (seq["cells_run"], par["cells_run"]) == (2, 2)
    assert (base / "ray" / "table2.csv").read_bytes() == (base / "seq" / "table2.csv").read_bytes()
    for name in ("C_C0_s0", "C_C1_s0"):
        a, b = (
            json.loads((base / r / "cells" / f"{name}.json").read_text()) for r in ("seq", "ray")
        )
        assert set(a) == set(b)
        assert {k: v for k, v in a.items() if k not in TIMINGS} == {
            k: v for k, v in b.items() if k not in TIMINGS
        }
        assert len(a["verify_us"]) == len(b["verify_us"])


def test_a_killed_worker_s_cell_is_run_again(runs):
    _, _, par, crashed = runs
    # the first attempt of C0 did die, and Ray's retry still finished the run
    assert crashed.exists() and par["cells_run"] == 2


def test_resume_after_a_failed_ray_run_runs_only_the_missing_cell(runs, monkeypatch):
    base = runs[0]
    out = base / "fault"
    monkeypatch.setenv("SAFESHIELD_CACHE_DIR", str(base / "cache"))
    crash, crashed = base / "crash_always", base / "crashed_always"
    crash.touch()
    monkeypatch.setattr(rep, "run_cell", _crashing("C1", crash, crashed))
    # every retry dies too: the run fails naming the cell, after saving the other one
    with pytest.raises(SafeShieldError, match="C C1 seed 0"):
        rep.reproduce(_cfg(), out, progress=False, ray_address="local")
    assert crashed.exists()
    assert sorted(p.name for p in (out / "cells").iterdir()) == ["C_C0_s0.json"]
    assert not (out / "table2.csv").exists()
    c0_written = (out / "cells" / "C_C0_s0.json").stat().st_mtime_ns
    crash.unlink()
    res = rep.reproduce(_cfg(), out, resume=True, progress=False, ray_address="local")
    assert (res["cells_run"], res["cells_skipped"]) == (1, 1)
    assert (out / "cells" / "C_C0_s0.json").stat().st_mtime_ns == c0_written
    assert (out / "table2.csv").read_bytes() == (base / "seq" / "table2.csv").read_bytes()


def test_ray_without_ray_installed_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes ``import ray`` raise ImportError
    with pytest.raises(SafeShieldError, match=r"pip install \.\[ray\]"):
        rep.reproduce(_cfg(), tmp_path, progress=False, ray_address="local")


def test_no_cluster_at_the_address_is_a_clear_error(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")

    def no_cluster(*args, **kwargs):
        raise ConnectionError("Could not find any running Ray instance.")

    monkeypatch.setattr(ray, "init", no_cluster)
    with pytest.raises(SafeShieldError, match="--ray-address auto: no Ray cluster.*ray start"):
        rep.reproduce(_cfg(), tmp_path, progress=False, ray_address="auto")


def test_tasks_start_with_one_cell_of_each_letter():
    from policies.jobs.parallel import _letters_interleaved

    jobs = [(letter, c, s, None) for s in (0, 1) for letter in "SM" for c in ("C0", "C1")]
    order = [jobs[i][:3] for i in _letters_interleaved(jobs)]
    assert sorted(order) == sorted(j[:3] for j in jobs)
    assert [j[0] for j in order] == list("SMSMSMSM")
    assert order[:2] == [("S", "C0", 0), ("M", "C0", 0)]
