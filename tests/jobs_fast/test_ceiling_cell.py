"""Condition CE of ``safeshield reproduce``: the ceiling's cell has a run's figures and
trajectories (so every table and figure takes it), is never slower than a run of the same
placement that keeps the reference's speed, and touches nobody."""

from __future__ import annotations

import numpy as np
import pytest

from policies.jobs.experiments.reproduce import (
    KNOWN_CONDITIONS,
    ceiling_cell,
    load_experiment,
    run_cell,
    table2,
)


@pytest.fixture(scope="module")
def cells():
    cfg = load_experiment("default", letters=["S"])
    assert "CE" in KNOWN_CONDITIONS and "CE" in cfg.conditions
    return cfg, run_cell(cfg, "S", "C1", 0), run_cell(cfg, "S", "CE", 0)


def test_the_ceiling_cell_has_a_run_s_fields(cells):
    cfg, c1, ce = cells
    assert set(ce) == set(c1)
    n = ce["steps"]
    assert len(ce["ee"]) == n + 1 and len(ce["t"]) == len(ce["distance"]) == n
    assert len(ce["intervened"]) == len(ce["stopped"]) == n and not any(ce["intervened"])
    assert ce["interventions"] == ce["contacts_while_moving"] == 0
    assert ce["completed"] and ce["progress"] == 1.0
    assert ce["time_s"] == pytest.approx(ce["t"][-1], abs=1 / 60 + 1e-9)


def test_the_ceiling_keeps_clear_and_draws_the_letter(cells):
    cfg, c1, ce = cells
    assert ce["min_distance_m"] is None or ce["min_distance_m"] >= 0.0
    ee = np.asarray(ce["ee"])
    assert np.linalg.norm(ee[-1] - np.asarray(c1["ee"])[-1]) < 0.03  # both end at the letter's end
    rows = {r["condition"]: r for r in table2([c1, ce])}
    assert rows["CE"]["time_s"] <= rows["C1"]["time_s"] + 1e-9


def test_direct_call_is_run_cell(cells):
    cfg, _, ce = cells
    again = ceiling_cell(cfg, "S", 0)
    assert again["time_s"] == ce["time_s"] and again["ee"] == ce["ee"]
