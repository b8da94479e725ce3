"""Atomic outputs: complete or absent, never partial; previous file kept on failure."""

import os
import stat

import pytest

from sahrs.errors import InputError
from sahrs.io.atomic import atomic_dir, atomic_write


def test_success_replaces_and_has_usual_mode(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with atomic_write(target) as fh:
        fh.write("new")
    assert target.read_text() == "new"
    mode = stat.S_IMODE(os.stat(target).st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # as open() would create it, not mkstemp's 0600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_failure_keeps_previous_and_leaves_nothing(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(target) as fh:
            fh.write("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_missing_folder_is_a_user_error(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        with atomic_write(tmp_path / "nope" / "x.txt") as fh:
            fh.write("x")


def test_atomic_dir(tmp_path):
    target = tmp_path / "report"
    with atomic_dir(target) as d:
        (d / "a.html").write_text("1")
    with pytest.raises(ValueError):
        with atomic_dir(target) as d:
            (d / "a.html").write_text("2")
            raise ValueError
    assert (target / "a.html").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
