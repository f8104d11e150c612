"""Learning curves from a run folder: Monitor CSVs (resumed ones too) and evaluations."""

from __future__ import annotations

import json

import numpy as np

from policies.jobs.rl import curves

HEAD = '#{"t_start": 0.0, "env_id": "SafeShield/DrawLetter-v0"}\nr,l,t,is_success\n'


def test_monitor_rows_of_a_resumed_run_keep_their_order(tmp_path):
    mon = tmp_path / "monitor"
    mon.mkdir()
    # env 0 and env 1; the resumed segment's clock starts again at 0
    (mon / "0.monitor.csv").write_text(HEAD + "-3,600,10,False\n-2,300,30,True\n-1,200,5,True\n")
    (mon / "1.monitor.csv").write_text(HEAD + "-4,600,20,False\n")
    steps, ret = curves.training_curve(tmp_path)
    np.testing.assert_array_equal(ret, [-3, -4, -2, -1])
    np.testing.assert_array_equal(steps, [600, 1200, 1500, 1700])


def test_rolling_mean_and_figure(tmp_path):
    np.testing.assert_allclose(curves.rolling_mean(np.arange(4.0), 2), [0, 0.5, 1.5, 2.5])
    run = tmp_path / "run"
    (run / "monitor").mkdir(parents=True)
    (run / "monitor" / "0.monitor.csv").write_text(HEAD + "-3,600,1,False\n-1,250,2,True\n")
    hist = [{"timesteps": 500, "return_mean": -2.0, "success_rate": 0.5}]
    (run / "evaluations.json").write_text(json.dumps(hist))
    out = curves.learning_curves({"PPO": run}, tmp_path / "c.png", "M")
    assert out.is_file() and out.stat().st_size > 0
