"""The paper experiment, short: one letter, a short time limit, a quick HSMM fit."""

from __future__ import annotations

import csv

import pytest

from policies.jobs.experiments.reproduce import (
    ExperimentConfig,
    load_experiment,
    reproduce,
    shape_deviation,
)
from safeshield_env.errors import ConfigError

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    mp = pytest.MonkeyPatch()
    mp.setenv("SAFESHIELD_CACHE_DIR", str(out / "cache"))
    cfg = ExperimentConfig(letters=("C",), time_limit=4.0, policy={"n_restarts": 1, "max_iter": 30})
    res = reproduce(cfg, out, progress=False)
    yield cfg, out, res
    mp.undo()


def test_no_contact_while_moving_under_the_shield(short_run):
    _, _, res = short_run
    rows = {r["condition"]: r for r in res["table2"]}
    assert set(rows) == {"C0", "C1", "C2", "C3"}
    assert all(rows[c]["contacts_while_moving"] == 0 for c in ("C1", "C2", "C3"))
    assert rows["C0"]["interventions"] == 0 and rows["C0"]["shape_dev_mean_m"] == 0.0


def test_tables_and_figures_are_well_formed(short_run):
    _, out, _ = short_run
    with open(out / "table2.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["condition"] for r in rows] == ["C0", "C1", "C2", "C3"]
    required = "letter condition stops interventions contacts_while_moving completed time_s"
    assert set(required.split()) | {"shape_dev_mean_m", "termination"} <= set(rows[0])
    ends = ("final_state_at_rest", "end_point_at_rest", "time_limit")
    assert all(r["termination"] in ends for r in rows)
    md = (out / "table2.md").read_text().splitlines()
    assert md[0].startswith("# Table II") and len(md) == 4 + 4
    with open(out / "table3.csv") as f:
        t3 = {r["step"]: r for r in csv.DictReader(f)}
    per = {f"prediction ({c})" for c in ("C0", "C1", "C2", "C3")}
    assert set(t3) == {"verification", "prediction"} | per and int(t3["verification"]["n"]) > 0
    assert sum(int(t3[k]["n"]) for k in per) == int(t3["prediction"]["n"])
    assert float(t3["verification"]["min"]) > 0
    for name in ("fig5_C.png", "distance_C.png"):
        assert (out / name).stat().st_size > 1000


def test_resume_skips_finished_cells(short_run):
    cfg, out, _ = short_run
    res = reproduce(cfg, out, resume=True, progress=False)
    assert (res["cells_run"], res["cells_skipped"]) == (0, 4)
    (out / "cells" / "C_C1_s0.json").unlink()
    res = reproduce(cfg, out, resume=True, progress=False)
    assert (res["cells_run"], res["cells_skipped"]) == (1, 3)


def test_shape_deviation_metric():
    import numpy as np

    ref = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    mean, mx = shape_deviation(np.array([[0.0, 0.1, 0], [1.0, 0.3, 0]]), ref)
    assert mean == pytest.approx(0.2) and mx == pytest.approx(0.3)


def test_bad_experiment_config_is_named(tmp_path):
    with pytest.raises(ConfigError, match="conditions"):
        load_experiment(None, conditions=["C9"])
    bad = tmp_path / "x.yaml"
    bad.write_text("letters: [M]\nbogus: 1\n")
    with pytest.raises(ConfigError, match="bogus"):
        load_experiment(str(bad))


def test_result_files_are_strict_json(short_run):
    import json

    _, out, _ = short_run

    def refuse(name):
        raise ValueError(f"non-strict JSON constant {name}")

    for path in [out / "summary.json", *sorted((out / "cells").glob("*.json"))]:
        json.loads(path.read_text(), parse_constant=refuse)  # NaN / Infinity would raise


def test_unknown_letter_fails_before_any_cell(tmp_path):
    from safeshield_env.errors import SafeShieldError

    with pytest.raises(SafeShieldError, match="'Q'"):
        reproduce(ExperimentConfig(letters=("Q",)), tmp_path, progress=False)
    assert not (tmp_path / "cells").exists()


def test_missing_recording_fails_before_any_cell_and_says_where_to_get_it(tmp_path):
    from safeshield_env.errors import MotionFileError

    cfg = load_experiment("coworker_sawing", human_motion=str(tmp_path / "absent.bvh"))
    with pytest.raises(MotionFileError, match="absent.bvh.*mocap.cs.cmu.edu"):
        reproduce(cfg, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
