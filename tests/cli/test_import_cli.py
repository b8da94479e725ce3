"""``sahrs import``, ``sahrs run`` choosing a profile, and the examples of docs/real-flights.md."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED

from sahrs.cli.main import main

REPO = Path(__file__).resolve().parents[2]


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_import_seaplane_map_then_run_chooses_profile(capsys, tmp_path, flightlogs):
    from sahrs.io.estimates import read_estimates
    from sahrs.io.record import read_record

    rec_path = tmp_path / "flight.csv"
    code, _, err = run_cli(capsys, "import", flightlogs / "mit-seaway-flight3", "--map",
                           REPO / "docs" / "maps" / "mit-seaway-flight3.json", "--out", rec_path)  # fmt: skip
    assert code == 0, err
    assert "sahrs import: column-map" in err and "with magnetometer, airspeed, reference attitude" in err
    rec = read_record(rec_path)
    assert abs(rec.sensors.time_s[-1] - rec.sensors.time_s[0] - 974.0) < 0.1
    assert np.nanmax(rec.sensors.tas_m_s) > 15 and rec.ins is not None
    est_path = tmp_path / "est.csv"
    code, _, err = run_cli(capsys, "run", rec_path, "--out", est_path)
    assert code == 0, err
    assert "sahrs run: profile small-uav" in err and "chosen from the data: airspeed" in err
    assert "ASSUMED in-flight start" in err
    est = read_estimates(est_path)
    assert len(est.time_s) == len(rec)
    from sahrs.evaluation import evaluate

    first = int(np.flatnonzero(np.isfinite(est.roll))[0])
    assert first > 0 and not est.aligned[:first].any()  # no estimate before the switch-on
    fin = np.isfinite(est.roll[first:])
    assert fin.all(), "no NaN estimate after the first"
    # against the autopilot's attitude, from 45 s after the switch-on (the targets)
    figs = evaluate(est, rec, skip_s=float(est.time_s[first] - est.time_s[0]) + 45.0).figures()
    assert figs["all.rms.roll"] <= 3.0 and figs["all.rms.pitch"] <= 3.0 and figs["all.rms.heading"] <= 8.0, figs
    code, _, err = run_cli(capsys, "run", rec_path, "--out", est_path, "--profile", "fighter")
    assert code == 0 and "profile fighter (the estimator's defaults" in err and ", given" in err


def test_import_errors_are_one_line(capsys, tmp_path, flightlogs):
    bad = tmp_path / "map.json"
    bad.write_text('{"date": "2023-05-03", "columns": {"gyro_x": {"column": "x", "unit": "rad/s"}}, "colour": 3}')
    out = tmp_path / "f.csv"
    code, _, err = run_cli(capsys, "import", flightlogs / "mit-seaway-flight3", "--map", bad, "--out", out)
    assert code == 2 and "unknown key 'colour'" in err and err.count("\n") == 1 and not out.exists()
    code, _, err = run_cli(capsys, "import", tmp_path, "--out", out)
    assert code == 2 and "folder is not a PX4 text log" in err and not out.exists()
    code, _, err = run_cli(capsys, "import", flightlogs / "mit-seaway-flight3", "--format", "ulog", "--map", bad,
                           "--out", out)  # fmt: skip
    assert code == 2 and "exclude each other" in err


# --------------------------------------------------------------------------- docs examples

_DOC = REPO / "docs" / "real-flights.md"


def _examples():
    """``$ sahrs ...`` lines of the docs' example blocks and the output line shown after each."""
    lines = _DOC.read_text(encoding="utf-8").splitlines()
    out = []
    for i, line in enumerate(lines):
        if line.startswith("$ sahrs "):
            expect = lines[i + 1].strip() if i + 1 < len(lines) and not lines[i + 1].startswith("```") else ""
            out.append((line[2:], expect))
    return out


EXAMPLES = _examples()


@pytest.mark.acceptance
@pytest.mark.parametrize("command, expect", EXAMPLES, ids=[c.split()[2].split("/")[-1] for c, _ in EXAMPLES])
def test_docs_example_runs(capsys, tmp_path, command, expect):
    if not (SHARED / "flightlogs").is_dir():
        pytest.skip(f"shared data not found at {SHARED}")
    argv = [a.replace("../shared", str(SHARED)).replace("docs/maps", str(REPO / "docs" / "maps"))
            for a in shlex.split(command)[1:]]  # fmt: skip
    argv = [str(tmp_path / Path(a).name) if a.endswith((".csv", ".png")) and "shared" not in a else a for a in argv]
    code, out, err = run_cli(capsys, *argv)
    text = out + err
    if expect.startswith("sahrs: error:"):
        assert code == 2 and expect.split("error: ", 1)[1].split(":")[-1].strip()[:30] in text
    else:
        assert code == 0, err
        assert re.sub(r"\s+", " ", expect)[:40] in re.sub(r"\s+", " ", text), (expect, text[:400])


def test_docs_have_one_example_per_format_and_a_column_map():
    cmds = " ".join(c for c, _ in EXAMPLES)
    for needle in (".ulg", ".BIN", "--map", ".mat", "px4-fixedwing-2014", "onspeed"):
        assert needle in cmds, needle
