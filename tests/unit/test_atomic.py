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


def test_atomic_write_refuses_a_folder_and_an_unwritable_place(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match="is a folder"):
        with atomic_write(tmp_path / "d") as fh:
            fh.write("x")
    with pytest.raises(InputError, match="cannot write in the output folder /proc"):
        with atomic_write("/proc/sahrs-test.txt") as fh:
            fh.write("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_atomic_dir_replaces_only_its_own_folders(tmp_path):
    from sahrs.io.atomic import MARKER

    target = tmp_path / "report"
    target.mkdir()  # empty: fine
    with atomic_dir(target) as d:
        (d / "a.html").write_text("1")
    assert (target / MARKER).is_file()
    with atomic_dir(target) as d:  # ours: replaced
        (d / "a.html").write_text("2")
    assert (target / "a.html").read_text() == "2"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years")
    with pytest.raises(InputError, match="did not write"):
        with atomic_dir(mine) as d:
            pass
    (tmp_path / "file.txt").write_text("keep")
    with pytest.raises(InputError, match="is an existing file"):
        with atomic_dir(tmp_path / "file.txt") as d:
            pass
    assert (mine / "thesis.tex").read_text() == "years" and (tmp_path / "file.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt", "mine", "report"]


def test_check_output_refuses_inputs(tmp_path):
    from sahrs.io.atomic import check_output, check_output_dir

    src = tmp_path / "in.csv"
    src.write_text("x")
    assert check_output(tmp_path / "out.csv", inputs=(src, None)) == tmp_path / "out.csv"
    with pytest.raises(InputError, match="--out .* is also an input"):
        check_output(tmp_path / "." / "in.csv", inputs=(src,))
    link = tmp_path / "link.csv"
    link.symlink_to(src)
    with pytest.raises(InputError, match="--plot .* is also an input"):
        check_output(link, inputs=(src,), option="--plot")
    from sahrs.io.atomic import MARKER

    ours = tmp_path / "report"
    ours.mkdir()
    (ours / MARKER).write_text("")
    (ours / "est.csv").write_text("x")
    assert check_output_dir(ours) == ours
    with pytest.raises(InputError, match="contains .*est.csv, an input"):
        check_output_dir(ours, inputs=(ours / "est.csv",))
    with pytest.raises(InputError, match="output folder does not exist"):
        check_output(tmp_path / "no" / "x.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv", "link.csv", "report"]  # the probes left nothing
