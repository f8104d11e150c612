"""The ``safeshield`` command line: subcommands are wired, flags mean one thing everywhere, help
shows defaults, bad input is one line, exit 2."""

from __future__ import annotations

import argparse
import json

import pytest

from policies.jobs.cli import build_parser, main, parse_seeds, shipped
from safeshield_env import __version__
from tests.conftest import REPO


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    ap = build_parser()
    (sub,) = [a for a in ap._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_every_subcommand_is_registered():
    text = build_parser().format_help()
    for cmd in ("demo", "reproduce", "fit-hsmm", "train", "sweep", "evaluate", "list"):
        assert cmd in text


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"safeshield {__version__}"


def test_every_flag_has_help_and_its_default_is_shown():
    for name, p in _subparsers().items():
        text = p.format_help()
        for a in p._actions:
            if isinstance(a, argparse._HelpAction) or not a.option_strings:
                continue
            assert a.help, f"{name} {a.option_strings} has no help"
            if a.default not in (None, False) and a.default is not argparse.SUPPRESS:
                assert f"(default: {a.default})" in " ".join(text.split()), (name, a.dest)


def test_flag_names_mean_one_thing():
    """``--seeds`` a list, ``--seed`` an int, ``--shield`` a preset (or on), ``--letter`` /
    ``--letters`` one flag, ``--robot`` wherever an env is built."""
    env_jobs = {"demo", "reproduce", "train", "evaluate"}
    for name, p in _subparsers().items():
        flags = {s: a for a in p._actions for s in a.option_strings}
        if "--seeds" in flags:
            assert flags["--seeds"].type is None, name  # parsed by parse_seeds: a list
        if "--seed" in flags:
            assert flags["--seed"].type is int, name
        if "--shield" in flags:
            assert flags["--shield"].metavar == "PRESET", name
        if "--letter" in flags or "--letters" in flags:
            assert flags["--letter"] is flags["--letters"], name
        if name in env_jobs:
            assert {"--robot", "--shield", "--letter", "--human"} <= set(flags), name
    assert "--no-shield" in {
        s for a in _subparsers()["evaluate"]._actions for s in a.option_strings
    }


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0", [0]), ("0,1,2", [0, 1, 2]), ("0-4", [0, 1, 2, 3, 4]), ("3-4,0", [3, 4, 0])],
)
def test_seeds_are_lists_or_ranges(text, seeds):
    assert parse_seeds(text) == seeds


def test_list_names_what_is_shipped(capsys):
    assert main(["list", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    sections = " ".join(found)
    for word in ("env ids", "shield presets", "experiments", "train configs", "shipped agents"):
        assert word in sections
    assert "default" in found["shield presets (--shield PRESET)"]
    assert "SafeShield/DrawLetter-v0" in found["env ids"]
    assert "ppo" in found["train configs (train --config)"]
    assert found == shipped()
    assert main(["list"]) == 0 and "pretrained:" in capsys.readouterr().out


def test_fit_hsmm_caches_a_model(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("letter: C\nn_states: 6\nn_restarts: 1\nmax_iter: 20\n")
    assert (
        main(["fit-hsmm", "--letter", "C", "--config", str(cfg), "--cache-dir", str(tmp_path)]) == 0
    )
    assert list(tmp_path.glob("hsmm_C_*.npz"))
    assert "K=6" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["reproduce", "--config", "no_such_experiment"], "no_such_experiment"),
        (["reproduce", "--letters", "Q"], "'Q'"),
        (["reproduce", "--seeds", "a-b"], "--seeds"),
        (["demo", "--human", "deepmimic:nosuchclip"], "nosuchclip"),
        (["demo", "--letter", "S,M"], "one letter"),
        (["demo", "--shield", "no_such_preset", "--human", "none"], "no_such_preset"),
        (["evaluate", "--model", "pretrained:ppo_S"], "pretrained:ppo_M"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, needle, capsys, tmp_path):
    assert main(argv + ["--out", str(tmp_path / "out")] if argv[0] != "evaluate" else argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and err[0].startswith("safeshield: error:"), err
    assert "reproduce:" not in captured.err  # no progress bar before the error
    assert not (tmp_path / "out" / "cells").exists()


def test_evaluate_a_folder_without_a_model_names_it_and_what_was_looked_for(tmp_path, capsys):
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    assert main(["evaluate", "--model", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(run) in err[0], err
    assert "final_model.zip" in err[0] and "best_model.zip" in err[0]
    (run / "checkpoints" / "ckpt_000000128.zip").write_bytes(b"")
    assert main(["evaluate", "--model", str(run)]) == 2
    assert "ckpt_000000128.zip" in capsys.readouterr().err  # what to pass instead


def test_run_model_takes_the_final_model_else_the_best(tmp_path):
    from policies.jobs.rl.checkpoints import run_model

    (tmp_path / "best_model.zip").write_bytes(b"")
    assert run_model(tmp_path) == tmp_path / "best_model.zip"
    (tmp_path / "final_model.zip").write_bytes(b"")
    assert run_model(tmp_path) == tmp_path / "final_model.zip"


def test_python_m_policies_runs_the_cli():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "policies", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("usage: safeshield") and "evaluate" in out.stdout


def test_demo_writes_its_files(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--human", "none", "--letter", "C"]) == 0
    for name in ("frame.png", "paths.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text(), parse_constant=_refuse)
    assert (summary["shield"], summary["interventions"], summary["stops"]) == (None, 0, 0)


def test_demo_summary_has_the_shield_figures(tmp_path):
    argv = ["demo", "--out", str(tmp_path), "--letter", "C", "--shield", "default"]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text(), parse_constant=_refuse)
    assert summary["shield"] == "default"
    assert isinstance(summary["interventions"], int) and isinstance(summary["stops"], int)
    assert 0 <= summary["stops"] <= summary["interventions"] <= summary["steps"]


def test_shield_preset_names_what_was_asked_for():
    from policies.jobs.experiments.demo import shield_preset

    assert shield_preset(None) is None and shield_preset(False) is None
    assert shield_preset(True) == "default" and shield_preset("paper") == "paper"
    assert shield_preset({"config": {"dy": 0.1}}) == "custom"


def _refuse(name):
    raise ValueError(f"non-strict JSON constant {name}")


def test_ppo_s_known_hyperparameters_have_no_action_noise():
    from policies.jobs.rl.hyperparams import algo_kwargs
    from safeshield_env.errors import ConfigError

    for algo, noisy in (("ppo", False), ("td3", True)):
        with pytest.raises(ConfigError, match="unknown hyperparameter 'bogus'") as exc:
            algo_kwargs(algo, {"bogus": 1}, "cfg", n_envs=1)
        assert ("noise_std" in str(exc.value)) == noisy, (algo, str(exc.value))
