"""The paper's experiment on demonstrations from files: any letters, generated or handwritten."""

from __future__ import annotations

import csv
import json

import pytest

from policies.jobs.cli import main
from policies.jobs.experiments.reproduce import ExperimentConfig, reproduce
from tests.conftest import write_letters_file

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

#: A quick HSMM fit (the tests check the experiment, not the model's quality).
QUICK_POLICY = {"n_restarts": 1, "max_iter": 30}
CONDS = ("C0", "C1", "C3")


def _check_cells(out, letters):
    cells = [json.loads(p.read_text()) for p in sorted((out / "cells").glob("*.json"))]
    assert sorted((c["letter"], c["condition"]) for c in cells) == sorted(
        (letter, cond) for letter in letters for cond in CONDS
    )
    for c in cells:
        assert c["completed"], (c["letter"], c["condition"], c["termination"])
        assert c["contacts_while_moving"] == 0
    return cells


def test_reproduce_on_two_letters_of_a_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SAFESHIELD_CACHE_DIR", str(tmp_path / "cache"))
    demos = write_letters_file(tmp_path / "letters.npz")
    exp = tmp_path / "quick.yaml"
    exp.write_text(f"conditions: {json.dumps(list(CONDS))}\npolicy: {json.dumps(QUICK_POLICY)}\n")
    out = tmp_path / "out"
    argv = ["reproduce", "--config", str(exp), "--demos", str(demos), "--letters", "A,G"]
    assert main(argv + ["--out", str(out)]) == 0
    cells = _check_cells(out, ("A", "G"))
    assert any(c["interventions"] > 0 for c in cells if c["condition"] != "C0")  # the human near
    with open(out / "table2.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["letter"], r["condition"]) for r in rows] == [
        (letter, cond) for letter in ("A", "G") for cond in CONDS
    ]
    assert (out / "fig5_A.png").is_file() and (out / "fig5_G.png").is_file()


def test_reproduce_on_the_shared_handwriting(shared_data, tmp_path, monkeypatch):
    monkeypatch.setenv("SAFESHIELD_CACHE_DIR", str(tmp_path / "cache"))
    path = shared_data / "letters" / "pbdlib_2Dletters_SMC.npz"
    cfg = ExperimentConfig(
        letters=("C",), conditions=CONDS, env={"demos": str(path)}, policy=QUICK_POLICY
    )
    reproduce(cfg, tmp_path, progress=False)
    _check_cells(tmp_path, ("C",))


def test_letters_of_the_file_are_the_default_and_unknown_ones_are_named(tmp_path, capsys):
    demos = write_letters_file(tmp_path / "letters.npz")
    argv = ["reproduce", "--demos", str(demos), "--letters", "Q", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "'Q_x' missing" in err and "['A', 'G']" in err


@pytest.mark.parametrize("letters", ["S,M,C", "M"])
def test_letters_flag_without_demos_keeps_the_generated_letters(letters, monkeypatch):
    seen = {}

    def fake(cfg, out, resume=False, progress=True, video=False, ray_address=None, seeds=None):
        seen["letters"], seen["env"] = cfg.letters, cfg.env
        raise SystemExit(0)

    monkeypatch.setattr("policies.jobs.experiments.reproduce.reproduce", fake)
    with pytest.raises(SystemExit):
        main(["reproduce", "--letters", letters])
    assert seen["letters"] == tuple(letters.split(",")) and "demos" not in seen["env"]
