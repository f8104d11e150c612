"""Atomic writes: the old file or the complete new one, never half; normal permissions."""

from __future__ import annotations

import os

import pytest

from safeshield_env.atomic import atomic_open


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "result.json"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_open(path) as f:
        f.write("half")
        raise RuntimeError("interrupted")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]  # no temporary left behind


def test_write_replaces_with_plain_permissions(tmp_path):
    path = tmp_path / "sub" / "table.csv"
    with atomic_open(path) as f:
        f.write("a,b\n")
    assert path.read_text() == "a,b\n"
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
