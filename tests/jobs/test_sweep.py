"""``safeshield sweep``: every cell trained and evaluated, its row saved; resume skips finished
cells and continues an interrupted one from its checkpoint; a Ray run writes the same table."""

from __future__ import annotations

import csv

import pytest

from policies.jobs.cli import main as cli_main
from policies.jobs.rl import sweep as rl_sweep
from policies.jobs.rl import train as rl_train
from policies.jobs.rl.sweep import SweepCell, sweep, sweep_cells
from safeshield_env.errors import SafeShieldError
from tests.jobs.test_train_evaluate import InterruptAt, write_config

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

STEPS = 256


@pytest.fixture()
def tiny(tmp_path):
    # no human: the sweep machinery is tested, not the shield (test_rl covers that)
    return write_config(
        tmp_path / "tiny.yaml",
        "ppo",
        {"n_timesteps": STEPS},
        shield={"enabled": False},
        train={"checkpoint_freq": 128},
        env={"human_motion": None},
    )


def _table(out):
    with open(out / "sweep.csv") as f:
        return list(csv.DictReader(f))


def test_sweep_trains_evaluates_and_resume_skips_finished_cells(tiny, tmp_path, monkeypatch):
    out = tmp_path / "sw"
    cells = sweep_cells(["ppo"], [str(tiny)], [False], [0, 1])
    assert [c.name for c in cells] == ["ppo_tiny_noshield_s0", "ppo_tiny_noshield_s1"]
    rows = sweep(cells, out, eval_episodes=1)
    assert [r["name"] for r in rows] == [c.name for c in cells]
    table = _table(out)
    assert [r["seed"] for r in table] == ["0", "1"]
    assert all(int(r["timesteps"]) == STEPS and r["eval_success"] != "" for r in table)
    assert (out / "sweep.md").read_text().startswith("# Sweep")
    for c in cells:
        assert (out / "runs" / c.name / "final_model.zip").is_file()
        assert (out / "cells" / f"{c.name}.json").is_file()
    with pytest.raises(SafeShieldError, match="--resume"):
        sweep(cells, out, eval_episodes=1)
    monkeypatch.setattr(rl_sweep, "run_sweep_cell", lambda *a: pytest.fail("ran again"))
    again = sweep(cells, out, eval_episodes=1, resume=True)
    assert again == rows and _table(out) == table


def test_interrupted_cell_continues_from_its_checkpoint(tiny, tmp_path):
    out = tmp_path / "sw"
    cell = SweepCell("ppo", str(tiny), False, 0)
    run = out / "runs" / cell.name
    with pytest.raises(KeyboardInterrupt):  # the worker stopped mid-training
        rl_train.train("ppo", tiny, shield=False, seed=0, out=run, callbacks=[InterruptAt(128)])
    (row,) = sweep([cell], out, eval_episodes=1, resume=True)
    assert row["resumed"] and row["timesteps"] == STEPS
    # a cell interrupted before its first checkpoint starts again
    other = SweepCell("ppo", str(tiny), False, 1)
    (out / "runs" / other.name).mkdir(parents=True)
    (row,) = sweep([other], out, eval_episodes=1, resume=True)
    assert not row["resumed"] and row["timesteps"] == STEPS


def test_ray_sweep_writes_the_same_table(tiny, tmp_path):
    pytest.importorskip("ray")
    cells = sweep_cells(["ppo"], [str(tiny)], [False], [0, 1])
    seq = sweep(cells, tmp_path / "seq", eval_episodes=1)
    par = sweep(cells, tmp_path / "ray", eval_episodes=1, ray_address="local")
    drop = {"wall_s"}  # the only wall-clock figure
    assert [{k: v for k, v in r.items() if k not in drop} for r in par] == [
        {k: v for k, v in r.items() if k not in drop} for r in seq
    ]


def test_cli_errors_name_the_flag(capsys, tmp_path):
    assert cli_main(["sweep", "--algos", "dqn", "--out", str(tmp_path)]) == 2
    assert "--algos" in capsys.readouterr().err
    assert cli_main(["sweep", "--seeds", "a,b", "--out", str(tmp_path)]) == 2
    assert "--seeds" in capsys.readouterr().err
