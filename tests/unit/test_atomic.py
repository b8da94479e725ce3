"""The calibration store under kills and concurrency; temporary files; output names.

``save_calibration`` must leave, whatever happens to the writer, a valid calibration
file, a valid ``.prev`` holding the file the last completed store replaced, and (after
the next store) no temporary file.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sahrs.calibration.model import Calibration
from sahrs.errors import CalibrationError, InputError
from sahrs.io.atomic import atomic_write, check_output, locked, remove_stale_temps
from sahrs.io.calfile import load_calibration, previous_path, save_calibration

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _cal(i: int) -> Calibration:
    return Calibration(np.r_[float(i), np.zeros(11)], Calibration.identity().covariance, kind="identity",
                       provenance={"writer": "test", "i": i})


def _temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith((".tmp", ".old")))


def _child(code: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


STORE_LOOP = """
import sys, numpy as np
from sahrs.calibration.model import Calibration
from sahrs.io.calfile import save_calibration
path, tag = sys.argv[1] if len(sys.argv) > 1 else {path!r}, {tag!r}
cov = Calibration.identity().covariance
print("ready", flush=True)
for i in range({n}):
    save_calibration(path, Calibration(np.r_[float(i), np.zeros(11)], cov, kind="identity",
                                       provenance={{"writer": tag, "i": i}}))
print("done", flush=True)
"""


def test_sigkill_at_random_points_leaves_a_valid_file_and_the_next_store_cleans(tmp_path):
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(-1))
    rng = np.random.default_rng(20261222)
    orphans = 0
    for trial in range(12):
        child = _child(STORE_LOOP.format(path=str(path), tag=f"k{trial}", n=100_000))
        assert child.stdout.readline().strip() == "ready"
        time.sleep(float(rng.uniform(0.0, 0.25)))
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        assert child.returncode == -signal.SIGKILL
        # whatever the kill hit: both files are whole, valid calibrations
        cur, prev = load_calibration(path), load_calibration(previous_path(path))
        assert cur.kind == prev.kind == "identity"
        seen = path.read_bytes()
        orphans += len(_temps(tmp_path))
        # the next store removes what the killed writer left
        save_calibration(path, _cal(trial))
        assert _temps(tmp_path) == []
        assert load_calibration(path).provenance["i"] == trial
        assert previous_path(path).read_bytes() == seen
    # the kills landed inside writes at least once (else the test proved nothing about cleaning)
    assert orphans >= 1


def test_two_stores_at_once_are_serialized(tmp_path):
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(-1))
    n = 40
    kids = [_child(STORE_LOOP.format(path=str(path), tag=tag, n=n)) for tag in ("A", "B")]
    for kid in kids:
        out, err = kid.communicate(timeout=120)
        assert kid.returncode == 0, err
    assert _temps(tmp_path) == []
    cur = load_calibration(path)
    prev = load_calibration(previous_path(path))
    assert cur.provenance["i"] == n - 1
    # .prev is the file the last store replaced: a whole calibration of the same history
    assert prev.provenance != cur.provenance
    assert prev.provenance["writer"] in ("A", "B") and 0 <= prev.provenance["i"] < n


def test_a_store_refuses_when_another_stored_meanwhile(tmp_path):
    """Two calibrations computed from the same file: the second store is refused, .prev stays right."""
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(0))
    original = path.read_bytes()
    save_calibration(path, _cal(1), expected=original, expect_current=True)
    with pytest.raises(CalibrationError, match="another process stored a calibration there"):
        save_calibration(path, _cal(2), expected=original, expect_current=True)
    assert load_calibration(path).provenance["i"] == 1
    assert previous_path(path).read_bytes() == original
    assert _temps(tmp_path) == []


def test_two_calibrate_runs_from_the_same_file(tmp_path):
    """Both read the original at their start and store at once: one wins, .prev is the original."""
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(0))
    original = path.read_bytes()
    code = """
import sys, numpy as np
from pathlib import Path
from sahrs.calibration.model import Calibration
from sahrs.errors import CalibrationError
from sahrs.io.calfile import save_calibration
path, tag = Path(sys.argv[1]), sys.argv[2]
seen = path.read_bytes()
print("read", flush=True)
sys.stdin.readline()  # both have read the original: store at once
try:
    save_calibration(path, Calibration(np.r_[7.0, np.zeros(11)], Calibration.identity().covariance, kind="identity",
                     provenance={"writer": tag}), expected=seen, expect_current=True)
    print("stored")
except CalibrationError:
    print("refused")
"""
    env = {**os.environ, "PYTHONPATH": SRC}
    kids = [subprocess.Popen([sys.executable, "-c", code, str(path), tag], env=env, stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True) for tag in ("A", "B")]
    for k in kids:
        assert k.stdout.readline().strip() == "read"
    for k in kids:
        k.stdin.write("go\n")
        k.stdin.flush()
    outs = sorted(k.communicate(timeout=60)[0].strip() for k in kids)
    assert outs == ["refused", "stored"]
    assert previous_path(path).read_bytes() == original
    assert _temps(tmp_path) == []


def test_stale_temps_are_removed_live_ones_kept(tmp_path):
    target = tmp_path / "out.csv"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    stale = tmp_path / f".out.csv.{dead_pid}.abc123.tmp"
    live = tmp_path / f".out.csv.{os.getpid()}.def456.tmp"
    other = tmp_path / f".other.csv.{dead_pid}.x.tmp"
    for p in (stale, live, other):
        p.write_text("partial")
    removed = remove_stale_temps(target)
    assert removed == [stale]
    assert live.exists() and other.exists()
    with atomic_write(target) as fh:
        fh.write("x\n")
    assert target.read_text() == "x\n"


def test_a_failed_write_leaves_no_temp(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError):
        with atomic_write(target) as fh:
            fh.write("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_lock_serializes(tmp_path):
    code = f"""
import time
from sahrs.io.atomic import locked
with locked({str(tmp_path / 'cal.json')!r}):
    print("held", flush=True)
    time.sleep(1.0)
"""
    kid = _child(code)
    assert kid.stdout.readline().strip() == "held"
    t0 = time.monotonic()
    with locked(tmp_path / "cal.json"):
        waited = time.monotonic() - t0
    kid.wait(timeout=30)
    assert waited > 0.3, "the lock did not wait for the other holder"


@pytest.mark.parametrize("name", ["nosuchdir/", "sub/"])
def test_output_name_ending_in_a_separator_is_refused(tmp_path, name):
    os.chdir(tmp_path)
    with pytest.raises(InputError, match="names a folder; give a file name"):
        check_output(name)
    with pytest.raises(InputError, match="names a folder; give a file name"):
        with atomic_write(name) as fh:
            fh.write("x")
    assert list(tmp_path.iterdir()) == []


def test_sigterm_leaves_no_temporary_file(tmp_path):
    """The CLI turns SIGTERM into an exception: the writer removes its temporary file itself."""
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(-1))
    rng = np.random.default_rng(7)
    loop = STORE_LOOP.format(path=str(path), tag="term", n=100_000).replace(
        'print("ready", flush=True)', 'from sahrs.cli.main import _terminate_as_exit\n_terminate_as_exit()\n'
                                      'print("ready", flush=True)')
    for _ in range(6):
        child = _child(loop)
        assert child.stdout.readline().strip() == "ready"
        time.sleep(float(rng.uniform(0.0, 0.2)))
        child.send_signal(signal.SIGTERM)
        child.wait(timeout=30)
        assert child.returncode == 128 + signal.SIGTERM
        assert _temps(tmp_path) == []
        load_calibration(path)
        load_calibration(previous_path(path))
