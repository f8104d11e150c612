"""The ``safeshield`` command line: subcommands are wired, bad input is one line, exit 2."""

from __future__ import annotations

import pytest

from policies.cli import build_parser, main


def test_every_subcommand_is_registered():
    text = build_parser().format_help()
    for cmd in ("demo", "reproduce", "fit-hsmm", "train", "evaluate"):
        assert cmd in text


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
        (["demo", "--human", "deepmimic:nosuchclip"], "nosuchclip"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, needle, capsys, tmp_path):
    assert main(argv + (["--out", str(tmp_path)] if argv[0] == "demo" else [])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and err[0].startswith("safeshield: error:")


def test_demo_writes_its_files(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--human", "none", "--letter", "C"]) == 0
    for name in ("frame.png", "paths.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
