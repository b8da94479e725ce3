"""Bad input at the command line, as a user meets it: every subcommand, every kind of mistake.

The contract (README, docs/design.md): a user error gives ONE line ``sahrs: error: ...``
naming the problem (file, line, column, option), exit status 2, no traceback, and no
output left behind: the folder holds exactly what it held before (no partial file, no
temporary file) and no input is ever overwritten.

The files are tiny (a 30 s kinematic level flight); every case runs in-process through
:func:`sahrs.cli.main.main`.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sahrs.cli.main import main


UNWRITABLE = "/proc/sahrs-cannot-write-here"  # a folder nobody (not even root) can create files in


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A folder with a valid flight record, its estimates and a calibration file."""
    from conftest import simulated_flight

    from sahrs.calibration.model import Calibration
    from sahrs.estimator import run_batch
    from sahrs.io.calfile import save_calibration
    from sahrs.io.estimates import record_fingerprint, write_estimates
    from sahrs.io.record import read_record, write_record

    d = tmp_path_factory.mktemp("good")
    rec = simulated_flight("level", 1, duration_s=30.0)
    write_record(d / "flight.csv", rec)
    est = run_batch(rec.sensors)
    write_estimates(d / "est.csv", est, fingerprint=record_fingerprint(read_record(d / "flight.csv").sensors))
    write_estimates(d / "est-plain.csv", est)  # without the fingerprint line: the header is line 1
    save_calibration(d / "cal.json", Calibration.identity())
    return d


def _edit(src: Path, dst: Path, row: int, column: str, value: str) -> Path:
    """Copy a CSV, replacing one cell (row counted from 0 after the header)."""
    lines = src.read_text().splitlines()
    names = lines[0].split(",")
    cells = lines[row + 1].split(",")
    cells[names.index(column)] = value
    lines[row + 1] = ",".join(cells)
    dst.write_text("\n".join(lines) + "\n")
    return dst


def _drop(src: Path, dst: Path, column: str) -> Path:
    lines = [line.split(",") for line in src.read_text().splitlines()]
    k = lines[0].index(column)
    dst.write_text("\n".join(",".join(c for j, c in enumerate(cells) if j != k) for cells in lines) + "\n")
    return dst


def _scale(src: Path, dst: Path, columns, factor: float) -> Path:
    lines = [line.split(",") for line in src.read_text().splitlines()]
    idx = [lines[0].index(c) for c in columns]
    for cells in lines[1:]:
        for k in idx:
            if cells[k]:
                cells[k] = f"{float(cells[k]) * factor:.6f}"
    dst.write_text("\n".join(",".join(cells) for cells in lines) + "\n")
    return dst


@pytest.fixture(scope="module")
def bad(good, tmp_path_factory):
    """Broken inputs, by name -> path."""
    d = tmp_path_factory.mktemp("bad")
    flight, est = good / "flight.csv", good / "est-plain.csv"
    header = flight.read_text().splitlines()[0]
    (d / "empty.csv").write_text("")
    (d / "folder").mkdir()
    (d / "header.csv").write_text(header + "\n")
    files = {
        "missing": d / "does-not-exist.csv",
        "empty": d / "empty.csv",
        "folder": d / "folder",
        "header": d / "header.csv",
        "no_gyro_y": _drop(flight, d / "no_gyro_y.csv", "gyro_y_deg_s"),
        "text": _edit(flight, d / "text.csv", 4, "gyro_y_deg_s", "abc"),
        "nan_time": _edit(flight, d / "nan_time.csv", 9, "time_s", "nan"),
        "backwards": _edit(flight, d / "backwards.csv", 9, "time_s", "0.1"),
        "repeated": _edit(flight, d / "repeated.csv", 9, "time_s", flight.read_text().splitlines()[9].split(",")[0]),
        "alpha_400": _edit(flight, d / "alpha_400.csv", 2, "alpha_deg", "400"),
        "lat_200": _edit(flight, d / "lat_200.csv", 2, "lat_deg", "200"),
        "mag_uT": _scale(flight, d / "mag_uT.csv", ("mag_x_nT", "mag_y_nT", "mag_z_nT"), 1e-3),
        "mag_gauss": _scale(flight, d / "mag_gauss.csv", ("mag_x_nT", "mag_y_nT", "mag_z_nT"), 1e-5),
        "est_text": _edit(est, d / "est_text.csv", 5, "roll_deg", "x"),
        "est_no_roll": _drop(est, d / "est_no_roll.csv", "roll_deg"),
        "est_nan_time": _edit(est, d / "est_nan_time.csv", 5, "time_s", ""),
        "est_backwards": _edit(est, d / "est_backwards.csv", 5, "time_s", "0"),
        "est_roll_720": _edit(est, d / "est_roll_720.csv", 5, "roll_deg", "720"),
    }
    (d / "est_header_only.csv").write_text(est.read_text().splitlines()[0] + "\n")
    files["est_header_only"] = d / "est_header_only.csv"
    (d / "cal_corrupt.json").write_text('{"format": "sahrs-calibration", "schema_')
    (d / "cal_list.json").write_text("[1, 2]")
    (d / "sensors_unknown.json").write_text('{"gyro": {"bias_sigma": 1.0}}')
    (d / "sensors_corrupt.json").write_text('{"name": ')
    files.update(
        cal_corrupt=d / "cal_corrupt.json",
        cal_list=d / "cal_list.json",
        sensors_unknown=d / "sensors_unknown.json",
        sensors_corrupt=d / "sensors_corrupt.json",
    )
    return files


def _snapshot(*folders):
    """Names and contents of every file below the folders (to prove nothing changed)."""
    out = {}
    for folder in folders:
        for root, _, names in os.walk(folder):
            for name in names:
                p = Path(root, name)
                out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def user_error(argv, capsys, *watch, expect=()):
    """Run ``sahrs argv``; assert a one-line user error (exit 2) that leaves ``watch`` as it was."""
    before = _snapshot(*watch)
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    err = captured.err
    assert code == 2, f"exit {code}, stderr {err!r}"
    assert err.startswith("sahrs: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for word in (expect if isinstance(expect, (tuple, list)) else (expect,)):
        assert word in err, err
    assert _snapshot(*watch) == before, "a file was written, changed or left behind"
    return err


# --------------------------------------------------------------------------- flight records

RECORD_PROBLEMS = [
    ("missing", "no such file"),
    ("empty", "empty file (no header row)"),
    ("folder", "is a folder, not a file"),
    ("header", "no data rows after the header"),
    ("no_gyro_y", "missing required column 'gyro_y_deg_s'"),
    ("text", "line 6, column 'gyro_y_deg_s': not a number: 'abc'"),
    ("nan_time", "line 11 (data row 10), column 'time_s': time is empty or not finite"),
    ("backwards", "column 'time_s': time not strictly increasing"),
    ("repeated", "column 'time_s': time not strictly increasing"),
    ("alpha_400", "column 'alpha_deg': value 400 deg outside the physical range"),
    ("lat_200", "column 'lat_deg': value 200 deg outside the physical range"),
    ("mag_uT", "are they in microtesla? sahrs reads nT"),
    ("mag_gauss", "are they in gauss"),
]


def _record_commands(flight, out):
    return {
        "run": ["run", flight, "--out", out / "e.csv"],
        "calibrate": ["calibrate", flight, "--out", out / "c.json"],
        "evaluate": ["evaluate", "EST", "--reference", flight],
        "report": ["report", "EST", "--reference", flight, "--out", out / "report"],
        "compare": ["compare", flight, "--peers", "vqf", "--quiet"],
        "monitor": ["monitor", flight, "--out", out / "m.csv"],
    }


@pytest.mark.parametrize("command", ["run", "calibrate", "evaluate", "report", "compare", "monitor"])
@pytest.mark.parametrize("problem, message", RECORD_PROBLEMS, ids=[p for p, _ in RECORD_PROBLEMS])
def test_bad_flight_record(good, bad, tmp_path, capsys, command, problem, message):
    argv = _record_commands(bad[problem], tmp_path)[command]
    argv = [good / "est.csv" if a == "EST" else a for a in argv]
    err = user_error(argv, capsys, tmp_path, good, expect=message)
    if problem not in ("missing", "empty", "folder"):
        assert str(bad[problem]) in err  # names the file


def _without_ins(sensors, **change):
    """A flight record of ``sensors`` with ``change`` and no INS attitude nor truth columns."""
    import dataclasses

    from sahrs.data import FlightRecord

    return FlightRecord(sensors=dataclasses.replace(sensors, **change))


def _unit_mistakes_without_ins():
    import dataclasses

    import numpy as np
    from conftest import simulated_flight

    from unit.test_plausibility import _side_slipping_record

    s = simulated_flight("tour", 1).sensors
    no_mag = dataclasses.replace(s, mag_b_nT=np.full(s.mag_b_nT.shape, np.nan))
    slip = _side_slipping_record(np.random.default_rng(20261222))
    return {
        "altitude and rate in feet": (_without_ins(s, baro_alt_m=s.baro_alt_m * 3.28084,
                                                   baro_alt_rate_m_s=s.baro_alt_rate_m_s * 3.28084),
                                      "column baro_alt_rate_m_s: its climbs", "ft/s"),
        "TAS in knots, no magnetometer": (_without_ins(no_mag, tas_m_s=no_mag.tas_m_s * 1.943844),
                                          "column tas_m_s: the turn kinematics", "knots"),
        "beta in radians, large sideslip": (_without_ins(slip, beta=slip.beta / 57.29578),
                                            "column beta_deg: the side force", "radians"),
    }


@pytest.mark.parametrize("mistake", ["altitude and rate in feet", "TAS in knots, no magnetometer",
                                     "beta in radians, large sideslip"])
def test_unit_mistake_without_the_ins_attitude_is_one_line(tmp_path, capsys, mistake):
    """A record without INS columns: the physics checks refuse the column in one line, exit 2,
    no estimates written."""
    from sahrs.io.record import write_record

    record, what, unit = _unit_mistakes_without_ins()[mistake]
    flight = tmp_path / "in" / "flight.csv"
    flight.parent.mkdir()
    write_record(flight, record)
    out = tmp_path / "out"
    out.mkdir()
    user_error(["run", flight, "--out", out / "e.csv"], capsys, out, flight.parent, expect=(what, unit, str(flight)))
    assert not (out / "e.csv").exists()


# --------------------------------------------------------------------------- estimates files

ESTIMATES_PROBLEMS = [
    ("missing", "no such file"),
    ("empty", "empty file"),
    ("folder", "is a folder"),
    ("est_text", "line 7, column 'roll_deg': not a number: 'x'"),
    ("est_no_roll", "missing required column 'roll_deg'"),
    ("est_nan_time", "time_s"),
    ("est_backwards", "column 'time_s': time 0 s does not increase"),
    ("est_roll_720", "column 'roll_deg': 720 is outside -360..360"),
    ("est_header_only", "no data rows (header only)"),
]


@pytest.mark.parametrize("command", ["evaluate", "report", "compare"])
@pytest.mark.parametrize("problem, message", ESTIMATES_PROBLEMS, ids=[p for p, _ in ESTIMATES_PROBLEMS])
def test_bad_estimates(good, bad, tmp_path, capsys, command, problem, message):
    est, flight = bad[problem], good / "flight.csv"
    argv = {
        "evaluate": ["evaluate", est, "--reference", flight, "--skip-s", "0"],
        "report": ["report", est, "--reference", flight, "--skip-s", "0", "--out", tmp_path / "r"],
        "compare": ["compare", flight, "--estimates", est, "--skip-s", "0", "--peers", "vqf", "--quiet"],
    }[command]
    user_error(argv, capsys, tmp_path, good, expect=message)


def test_estimates_given_as_reference_and_the_other_way_round(good, tmp_path, capsys):
    user_error(["evaluate", good / "flight.csv", "--reference", good / "flight.csv"], capsys, good,
               expect="missing required columns 'roll_deg'")
    user_error(["evaluate", good / "est.csv", "--reference", good / "est.csv"], capsys, good,
               expect="missing required columns 'gyro_x_deg_s'")


# --------------------------------------------------------------------------- calibration files

@pytest.mark.parametrize("problem, message", [
    ("cal_corrupt", "not valid JSON (line 1, column"),
    ("cal_list", "not a JSON object"),
    ("missing", ": no such file"),
    ("folder", ": is a folder, not a file"),
])
@pytest.mark.parametrize("command", ["run", "calibrate-previous", "report", "compare", "campaign", "monitor"])
def test_bad_calibration_file(good, bad, tmp_path, capsys, command, problem, message):
    cal, flight, est = bad[problem], good / "flight.csv", good / "est.csv"
    argv = {
        "run": ["run", flight, "--out", tmp_path / "e.csv", "--calibration", cal],
        "calibrate-previous": ["calibrate", flight, "--out", tmp_path / "c.json", "--previous", cal],
        "report": ["report", est, "--reference", flight, "--out", tmp_path / "r", "--calibration", cal],
        "compare": ["compare", flight, "--calibration", cal, "--quiet"],
        "campaign": ["campaign", "--scenario", "level", "--runs", "1", "--calibration", cal, "--quiet"],
        "monitor": ["monitor", flight, "--out", tmp_path / "m.csv", "--calibration", cal],
    }[command]
    user_error(argv, capsys, tmp_path, good, bad["folder"].parent, expect=message)


def test_calibrate_refuses_a_corrupt_existing_out_and_keeps_it(good, bad, tmp_path, capsys):
    target = tmp_path / "cal.json"
    target.write_bytes(bad["cal_corrupt"].read_bytes())
    user_error(["calibrate", good / "flight.csv", "--out", target], capsys, tmp_path, expect="not valid JSON")


# --------------------------------------------------------------------------- output paths

def _writers(good, out):
    """Every command that writes, with its output path ``out``."""
    flight, est = good / "flight.csv", good / "est.csv"
    return {
        "simulate": ["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "5", "--out", out, "--quiet"],
        "run": ["run", flight, "--out", out, "--quiet"],
        "calibrate": ["calibrate", flight, "--out", out],
        "calibrate-plot": ["calibrate", flight, "--out", good.parent / "unused-cal.json", "--plot", out],
        "report": ["report", est, "--reference", flight, "--skip-s", "0", "--out", out],
        "compare-report": ["compare", flight, "--skip-s", "0", "--peers", "vqf", "--quiet", "--report", out],
        "campaign-json": ["campaign", "--scenario", "level", "--runs", "1", "--duration-s", "30", "--skip-s", "0",
                          "--quiet", "--json-out", out],
        "monitor": ["monitor", flight, "--out", out, "--quiet"],
        "igrf": ["igrf", "--points", "POINTS", "--out", out],
        "demo": ["demo", "--out", out, "--quiet", "--calm-s", "180", "--no-compare"],
    }


@pytest.fixture
def points(tmp_path):
    p = tmp_path / "points.csv"
    p.write_text("decimal_year,lat_deg,lon_deg,alt_m\n2026.5,58.4,15.6,1000\n")
    return p


WRITERS = ["simulate", "run", "calibrate", "calibrate-plot", "report", "compare-report", "campaign-json",
           "monitor", "igrf", "demo"]


@pytest.mark.parametrize("writer", WRITERS)
def test_output_folder_missing(good, tmp_path, points, capsys, writer):
    argv = [points if a == "POINTS" else a for a in _writers(good, tmp_path / "no" / "such" / "x.csv")[writer]]
    user_error(argv, capsys, tmp_path, good, expect="output folder does not exist")
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("writer", WRITERS)
def test_output_folder_unwritable(good, tmp_path, points, capsys, writer):
    argv = [points if a == "POINTS" else a for a in _writers(good, Path(UNWRITABLE) / "x.csv")[writer]]
    user_error(argv, capsys, tmp_path, good, expect="output folder")


FILE_WRITERS = ["simulate", "run", "calibrate", "calibrate-plot", "campaign-json", "monitor", "igrf"]


@pytest.mark.parametrize("writer", FILE_WRITERS)
def test_output_file_is_an_existing_folder(good, tmp_path, points, capsys, writer):
    (tmp_path / "a-folder").mkdir()
    (tmp_path / "a-folder" / "keep.txt").write_text("mine")
    argv = [points if a == "POINTS" else a for a in _writers(good, tmp_path / "a-folder")[writer]]
    user_error(argv, capsys, tmp_path, good, expect="is a folder")


@pytest.mark.parametrize("writer", ["report", "compare-report", "demo"])
def test_report_folder_never_replaces_a_file_or_a_users_folder(good, tmp_path, capsys, writer):
    (tmp_path / "notes.txt").write_text("precious")
    err = user_error(_writers(good, tmp_path / "notes.txt")[writer], capsys, tmp_path, good)
    assert "is an existing file, not a folder" in err
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    err = user_error(_writers(good, mine)[writer], capsys, tmp_path, good)
    assert "an existing folder that sahrs did not write" in err


def test_report_replaces_its_own_folder(good, tmp_path, capsys):
    out = tmp_path / "r"
    for _ in range(2):  # the second run replaces the first report
        assert main(["report", str(good / "est.csv"), "--reference", str(good / "flight.csv"), "--skip-s", "0",
                     "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"index.html", "evaluation.json", ".sahrs-output"}
    capsys.readouterr()


def test_report_refuses_to_replace_the_folder_holding_its_inputs(good, tmp_path, capsys):
    """`report demo/hard-estimates.csv --reference demo/hard-flight.csv --out demo` would delete them."""
    from sahrs.io.atomic import MARKER

    folder = tmp_path / "demo"
    folder.mkdir()
    (folder / MARKER).write_text("")
    for name in ("est.csv", "flight.csv"):
        (folder / name).write_bytes((good / name).read_bytes())
    user_error(["report", folder / "est.csv", "--reference", folder / "flight.csv", "--skip-s", "0", "--out", folder],
               capsys, tmp_path, expect="an input of this command")


# --------------------------------------------------------------------------- output equal to an input

SAME_AS_INPUT = {
    "calibrate --out": lambda g, c: ["calibrate", c, "--out", c],
    "calibrate --plot": lambda g, c: ["calibrate", c, "--out", g / "x.json", "--plot", c],
    "report --out": lambda g, c: ["report", g / "est.csv", "--reference", c, "--skip-s", "0", "--out", c],
    "compare --report": lambda g, c: ["compare", c, "--skip-s", "0", "--peers", "vqf", "--quiet", "--report", c],
    "simulate --sensors": lambda g, c: ["simulate", "--scenario", "level", "--seed", "1", "--sensors", g / "s.json",
                                        "--out", g / "s.json"],
    "igrf --points": lambda g, c: ["igrf", "--points", g / "points.csv", "--out", g / "points.csv"],
    "run --out": lambda g, c: ["run", c, "--out", c, "--quiet"],
    "monitor --out": lambda g, c: ["monitor", c, "--out", c, "--quiet"],
}


@pytest.mark.parametrize("argv", list(SAME_AS_INPUT.values()), ids=list(SAME_AS_INPUT))
def test_output_equal_to_an_input_is_refused(good, tmp_path, capsys, argv):
    flight = tmp_path / "flight.csv"
    flight.write_bytes((good / "flight.csv").read_bytes())
    (tmp_path / "s.json").write_text(json.dumps({"name": "mine"}))
    (tmp_path / "points.csv").write_text("decimal_year,lat_deg,lon_deg,alt_m\n2026.5,58.4,15.6,1000\n")
    err = user_error(argv(tmp_path, flight), capsys, tmp_path)
    assert "input" in err or "is an existing file" in err or "not valid JSON" in err


def test_replay_never_writes_over_the_log(tmp_path, capsys):
    log = tmp_path / "flight.csv"
    log.write_text("timeStamp,x\n1,2\n")
    for option in ("--out", "--record-out", "--plot"):
        user_error(["replay", log, option, log], capsys, tmp_path, expect="is also an input")
    user_error(["replay", log, "--out", tmp_path / "a.csv", "--record-out", tmp_path / "a.csv"], capsys, tmp_path,
               expect="name the same file")


# --------------------------------------------------------------------------- options

OPTION_PROBLEMS = [
    (["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "-5"], "duration must be > 0"),
    (["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "0"], "duration must be > 0"),
    (["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "nan"], "duration must be > 0"),
    (["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "inf"], "at most 86400 s"),
    (["simulate", "--scenario", "level", "--seed", "-1"], "seed must be an integer >= 0"),
    (["simulate", "--scenario", "loop", "--seed", "1"], "unknown scenario 'loop'"),
    (["simulate", "--scenario", "level", "--seed", "1", "--date", "2026-13-01"], "date '2026-13-01'"),
    (["simulate", "--scenario", "level", "--seed", "1", "--date", "1800-01-01"], "outside the span"),
    (["simulate", "--scenario", "level", "--seed", "1", "--date", "yesterday"], "date 'yesterday'"),
    (["simulate", "--scenario", "level", "--seed", "1", "--lat-deg", "95"], "latitude 95.0 deg outside"),
    (["simulate", "--scenario", "level", "--seed", "1", "--lat-deg", "89.99", "--duration-s", "30"], "reaches a pole"),
    (["simulate", "--scenario", "level", "--seed", "1", "--sensors", "fancy"], "unknown sensor preset 'fancy'"),
    (["simulate", "--scenario", "level", "--seed", "1", "--sensors", "BAD:sensors_unknown"],
     "unknown key 'gyro.bias_sigma'"),
    (["simulate", "--scenario", "level", "--seed", "1", "--sensors", "BAD:sensors_corrupt"], "not valid JSON"),
    (["simulate", "--scenario", "level", "--seed", "1", "--sensors", "BAD:folder"], "is a folder, not a file"),
    (["run", "FLIGHT", "--date", "2026-13-01"], "not a date"),
    (["run", "FLIGHT", "--date", "1800-01-01"], "outside the span of the geomagnetic model"),
    (["calibrate", "FLIGHT", "--dof", "9"], "--dof is for the ground calibration"),
    (["calibrate", "FLIGHT", "--field-ned-nt", "0", "0", "0"], "not a plausible geomagnetic field"),
    (["calibrate", "FLIGHT", "--field-ned-nt", "15.5", "0.9", "48.5"], "it looks like microtesla"),
    (["calibrate", "FLIGHT", "--field-ned-nt", "nan", "0", "0"], "--field-ned-nt must be three finite numbers"),
    (["calibrate", "FLIGHT", "--date", "1800-01-01"], "outside the span"),
    (["evaluate", "EST", "--reference", "FLIGHT", "--skip-s", "-5"], "--skip-s must be a finite number"),
    (["evaluate", "EST", "--reference", "FLIGHT", "--skip-s", "nan"], "--skip-s must be a finite number"),
    (["evaluate", "EST", "--reference", "FLIGHT", "--skip-s", "1e6"], "nothing to evaluate"),
    (["evaluate", "EST", "--reference", "FLIGHT", "--vertical-deg", "100"], "--vertical-deg must be in (0, 90]"),
    (["evaluate", "EST", "--reference", "FLIGHT", "--vertical-deg", "-1"], "--vertical-deg must be in (0, 90]"),
    (["evaluate", "EST", "--reference", "FLIGHT", "--date", "1800-01-01"], "outside the span"),
    (["report", "EST", "--reference", "FLIGHT", "--peers", "vqf"], "give --compare as well"),
    (["report", "EST", "--reference", "FLIGHT", "--compare", "--peers", "nosuch"], "unknown peer 'nosuch'"),
    (["compare", "FLIGHT", "--peers", "nosuch"], "unknown peer 'nosuch'"),
    (["compare", "FLIGHT", "--peers", ","], "names no peer"),
    (["compare", "FLIGHT", "--skip-s", "-1"], "--skip-s must be a finite number"),
    (["campaign", "--scenario", "level", "--runs", "0"], "--runs must be at least 1, not 0"),
    (["campaign", "--scenario", "level", "--runs", "-3"], "--runs must be at least 1"),
    (["campaign", "--scenario", "level", "--runs", "1", "--duration-s", "-30"], "--duration-s must be a finite number"),
    (["campaign", "--scenario", "level", "--runs", "1", "--duration-s", "nan"], "--duration-s must be a finite number"),
    (["campaign", "--scenario", "level", "--runs", "1", "--skip-s", "-1"], "--skip-s must be a finite number"),
    (["campaign", "--scenario", "level", "--runs", "1", "--duration-s", "30", "--skip-s", "100"], "leaves nothing"),
    (["campaign", "--scenario", "level", "--runs", "1", "--workers", "0"], "--workers must be at least 1"),
    (["campaign", "--scenario", "level", "--runs", "1", "--seed0", "-1"], "--seed0 must be >= 0"),
    (["campaign", "--scenario", "level", "--runs", "1", "--sensors", "fancy"], "unknown sensor preset 'fancy'"),
    (["campaign", "--scenario", "level", "--runs", "1", "--sensors", "BAD:sensors_unknown"], "unknown key"),
    (["campaign", "--scenario", "loop", "--runs", "1"], "unknown scenario 'loop'"),
    (["demo", "--calm-s", "10"], "--calm-s must be from 180 s"),
    (["demo", "--calm-s", "nan"], "--calm-s must be from 180 s"),
    (["demo", "--seed", "-1"], "--seed must be >= 0"),
    (["igrf", "--lat-deg", "95", "--lon-deg", "15", "--date", "2026-01-01"], "--lat-deg must be within -90..90"),
    (["igrf", "--lat-deg", "58", "--lon-deg", "15", "--date", "2026-13-01"], "not a date"),
    (["igrf", "--lat-deg", "58", "--lon-deg", "15", "--date", "1800-01-01"], "defined from 1900.0 to 2030.0"),
    (["igrf", "--points", "BAD:empty", "--out", "OUT:o.csv"], "empty file"),
    (["igrf", "--points", "BAD:folder", "--out", "OUT:o.csv"], "is a folder"),
    (["igrf", "--points", "FLIGHT", "--out", "OUT:o.csv"], "missing required column 'alt_m'"),
    (["replay", "BAD:missing"], "log not found"),
    (["replay", "BAD:empty"], "unrecognized log format"),
    (["replay", "BAD:folder"], "folder is not a PX4 text log"),
    (["replay", "BAD:empty", "--format", "ardupilot-mat"], "not a readable MATLAB .mat file"),
    (["replay", "BAD:empty", "--format", "onspeed-csv"], "missing column 'timeStamp'"),
    (["replay", "BAD:empty", "--vertical-deg", "100"], "must be in (0, 90]"),
    (["replay", "BAD:empty", "--skip-s", "-1"], "--skip-s must be >= 0"),
    (["replay", "BAD:empty", "--mag-fit", "none", "--calibration", "BAD:cal_list"], "exclude each other"),
    (["monitor", "FLIGHT", "--out", "OUT:m.csv", "--faults", "BAD:cal_list"], "fault"),
    (["monitor", "FLIGHT", "--out", "OUT:m.csv", "--estimates", "FLIGHT"], "missing required columns 'roll_deg'"),
]


@pytest.mark.parametrize("argv, message", OPTION_PROBLEMS, ids=[" ".join(a[:1] + a[-2:]) for a, _ in OPTION_PROBLEMS])
def test_bad_options(good, bad, tmp_path, capsys, argv, message):
    def resolve(a):
        if a == "FLIGHT":
            return good / "flight.csv"
        if a == "EST":
            return good / "est.csv"
        if a.startswith("BAD:"):
            return bad[a[4:]]
        if a.startswith("OUT:"):
            return tmp_path / a[4:]
        return a

    argv = [resolve(a) for a in argv]
    if argv[0] in ("simulate", "calibrate", "run") and "--out" not in argv:
        argv += ["--out", tmp_path / ("out.json" if argv[0] == "calibrate" else "out.csv")]
    if argv[0] == "demo":
        argv += ["--out", tmp_path / "demo", "--quiet"]
    if argv[0] == "campaign":
        argv += ["--quiet"]
    user_error(argv, capsys, tmp_path, good, expect=message)


def test_conflicting_igrf_options_are_one_line(capsys):
    """argparse's own errors (mutually exclusive options) also end in one ``sahrs: error:`` line, status 2."""
    with pytest.raises(SystemExit) as exc:
        main(["igrf", "--lat-deg", "58", "--lon-deg", "15", "--date", "2026-01-01", "--year", "2026"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == "sahrs: error: argument --year: not allowed with argument --date"


# --------------------------------------------------------------------------- --help stays light

CLI_MODULES = ["info", "igrf", "simulate", "run", "calibrate", "evaluate", "report", "compare", "campaign",
               "monitor",
               "replay", "demo"]


@pytest.mark.parametrize("name", CLI_MODULES)
def test_registering_a_subcommand_imports_no_heavy_module(name):
    """``sahrs --help`` builds every parser: no module may pull in numpy (~0.1 s) or more to do that."""
    code = (
        "import argparse, importlib, sys\n"
        f"m = importlib.import_module('sahrs.cli.{name}')\n"
        "m.register(argparse.ArgumentParser().add_subparsers())\n"
        "heavy = sorted(n for n in ('numpy', 'numba', 'scipy', 'matplotlib', 'jsbsim') if n in sys.modules)\n"
        "print(','.join(heavy))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "", f"sahrs.cli.{name} imports {res.stdout.strip()} when registering"


def test_replay_log_formats_match_the_readers():
    from sahrs.cli.replay import LOG_FORMATS, MAG_FITS
    from sahrs.evaluation import replay
    from sahrs.io.logs import FORMATS

    assert LOG_FORMATS == FORMATS == replay.LOG_FORMATS and MAG_FITS == replay.MAG_FITS


def test_campaign_where_every_run_fails_the_same_way_is_a_user_error(tmp_path, capsys):
    """JSBSim flights are at least 1 s long: each run would fail; that is the arguments' fault."""
    user_error(["campaign", "--scenario", "hard", "--runs", "2", "--duration-s", "0.5", "--skip-s", "0", "--workers", "1",
                "--quiet"], capsys, tmp_path, expect="every run failed: duration_s = 0.5 s is outside")


@pytest.mark.parametrize("ground", [False, True])
def test_calibrate_without_ins_columns(good, tmp_path, capsys, ground):
    lines = [line.split(",") for line in (good / "flight.csv").read_text().splitlines()]
    keep = [k for k, name in enumerate(lines[0]) if not name.startswith(("ins_", "true_", "segment"))]
    rec = tmp_path / "no-ins.csv"
    rec.write_text("\n".join(",".join(cells[k] for k in keep) for cells in lines) + "\n")
    argv = ["calibrate", rec, "--out", tmp_path / "c.json"] + (["--ground"] if ground else [])
    user_error(argv, capsys, tmp_path, expect="the record has no INS attitude (columns ins_roll_deg")


def test_report_on_a_reference_with_other_frames(good, tmp_path, capsys):
    """Estimates and reference on different time bases (a cut record): a report, not a traceback."""
    lines = (good / "flight.csv").read_text().splitlines()
    ref = tmp_path / "cut.csv"
    ref.write_text("\n".join(lines[:1] + lines[1::2]) + "\n")  # every other frame
    code = main(["report", str(good / "est.csv"), "--reference", str(ref), "--skip-s", "0", "--out", str(tmp_path / "r")])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "r" / "index.html").is_file()


@pytest.fixture(scope="module")
def maneuvering(tmp_path_factory):
    """A 30 s rolling flight (rotation the INS sees) as a file, and the same with gyros in rad/s."""
    from conftest import simulated_flight

    from sahrs.io.record import write_record

    d = tmp_path_factory.mktemp("roll")
    write_record(d / "roll.csv", simulated_flight("roll", 1, duration_s=30.0))
    _scale(d / "roll.csv", d / "roll-rad-s.csv", ("gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s"), 3.141592653589793 / 180)
    return d


@pytest.mark.parametrize("command", ["run", "calibrate", "compare", "monitor"])
def test_gyro_in_rad_s_is_detected_when_the_ins_shows_rotation(maneuvering, tmp_path, capsys, command):
    flight = maneuvering / "roll-rad-s.csv"
    argv = _record_commands(flight, tmp_path)[command]
    user_error(argv, capsys, tmp_path, maneuvering, expect=("columns gyro_*_deg_s", "are they in rad/s?"))


def test_gyro_in_deg_s_passes_the_unit_check(maneuvering):
    from sahrs.io.record import read_record

    rec = read_record(maneuvering / "roll.csv")  # the same flight in the right unit: no complaint
    assert len(rec) > 800


# --------------------------------------------------------------------------- hostile inputs and the environment


def test_cr_only_line_ends_are_read(good, tmp_path, capsys):
    text = (good / "flight.csv").read_text()
    (tmp_path / "cr.csv").write_text(text.replace("\n", "\r"), newline="")
    assert main(["run", str(tmp_path / "cr.csv"), "--out", str(tmp_path / "a.csv"), "--quiet"]) == 0
    assert main(["run", str(good / "flight.csv"), "--out", str(tmp_path / "b.csv"), "--quiet"]) == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


@pytest.mark.parametrize("command", ["run", "calibrate", "monitor"])
def test_symlink_loop_input_is_one_line(tmp_path, capsys, command):
    loop = tmp_path / "loop.csv"
    loop.symlink_to(loop)
    out = tmp_path / "out"
    out.mkdir()
    argv = {"run": ["run", loop, "--out", out / "e.csv"], "calibrate": ["calibrate", loop, "--out", out / "c.json"],
            "monitor": ["monitor", loop, "--out", out / "m.csv"]}[command]
    user_error(argv, capsys, out, expect="symbolic links")


def test_disk_full_is_one_line_and_leaves_nothing(good, tmp_path, capsys, monkeypatch):
    import errno

    import sahrs.io.atomic as atomic

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    user_error(["run", good / "flight.csv", "--out", tmp_path / "e.csv", "--quiet"], capsys, tmp_path,
               expect="no space left on device")


def test_deeply_nested_calibration_json_is_one_line(good, tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    out = tmp_path / "out"
    out.mkdir()
    user_error(["run", good / "flight.csv", "--out", out / "e.csv", "--calibration", deep], capsys, out,
               expect="nested too deeply")


def test_out_of_memory_is_one_line(good, tmp_path, capsys, monkeypatch):
    import numpy as np

    import sahrs.io.record as record

    def huge(*args, **kwargs):
        return np.empty(1 << 40)  # 8 TiB: numpy raises its _ArrayMemoryError, as a too-large input does

    monkeypatch.setattr(record, "read_record", huge)
    user_error(["run", good / "flight.csv", "--out", tmp_path / "e.csv"], capsys, tmp_path, expect="out of memory")


def test_out_ending_in_a_separator_is_refused(good, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    user_error(["run", good / "flight.csv", "--out", "nosuchdir/"], capsys, tmp_path, expect="names a folder")
    user_error(["calibrate", good / "flight.csv", "--out", "nosuchdir/"], capsys, tmp_path, expect="names a folder")


def _raisers():
    import csv
    import errno

    import numpy as np

    return [
        OSError(errno.ENOSPC, "No space left on device", "out.csv"),
        OSError(errno.EACCES, "Permission denied", "x"),
        OSError(errno.EIO, "Input/output error"),
        PermissionError(errno.EPERM, "Operation not permitted"),
        MemoryError(),
        RecursionError("maximum recursion depth exceeded"),
        csv.Error("new-line character seen in unquoted field"),
        RuntimeError("Symlink loop from '/tmp/x'"),
        UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"),
        ValueError("could not convert"),
        TypeError("unsupported operand"),
        KeyError("x"),
        IndexError("index 3 is out of bounds"),
        ZeroDivisionError("division by zero"),
        FloatingPointError("overflow"),
        np.linalg.LinAlgError("Singular matrix"),
        AssertionError("invariant\nover two lines"),
        NotImplementedError(),
        AttributeError("'NoneType' object has no attribute 'x'"),
    ]


@pytest.mark.parametrize("exc", _raisers(), ids=lambda e: type(e).__name__)
def test_no_exception_escapes_as_a_traceback(good, tmp_path, capsys, monkeypatch, exc):
    """Whatever a handler raises, the CLI prints one line and exits 2 (user/environment) or 70 (defect)."""
    import sahrs.cli.run as run

    def handler(args):
        raise exc

    monkeypatch.setattr(run, "handler", handler)
    monkeypatch.delenv("SAHRS_DEBUG", raising=False)
    code = main(["run", str(good / "flight.csv"), "--out", str(tmp_path / "e.csv")])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    import csv

    expected_user = isinstance(exc, (OSError, MemoryError, RecursionError, UnicodeError, csv.Error)) or (
        "Symlink loop" in str(exc))
    if expected_user:
        assert code == 2 and err.startswith("sahrs: error: "), (code, err)
    else:
        assert code == 70 and err.startswith("sahrs: internal error: "), (code, err)


def test_keyboard_interrupt_is_still_130(good, tmp_path, capsys, monkeypatch):
    import sahrs.cli.run as run

    def handler(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(run, "handler", handler)
    assert main(["run", str(good / "flight.csv"), "--out", str(tmp_path / "e.csv")]) == 130
    assert capsys.readouterr().err == "sahrs: interrupted\n"


def _edit_columns(src: Path, dst: Path, drop=(), scale=None) -> Path:
    """Copy a CSV with columns dropped or scaled; leading comment lines (the estimates' record
    fingerprint) kept as they are."""
    text = src.read_text().splitlines()
    comments = [line for line in text if line.startswith("#")]
    lines = [line.split(",") for line in text if not line.startswith("#")]
    keep = [j for j, c in enumerate(lines[0]) if c not in drop]
    if scale:
        for name, factor in scale.items():
            k = lines[0].index(name)
            for cells in lines[1:]:
                if cells[k]:
                    cells[k] = repr(float(cells[k]) * factor)
    dst.write_text("\n".join(comments + [",".join(cells[j] for j in keep) for cells in lines]) + "\n")
    return dst


def test_run_refuses_a_record_it_can_never_align(good, tmp_path, capsys):
    rec = _edit_columns(good / "flight.csv", tmp_path / "nz.csv", drop=("nx", "ny"))
    out = tmp_path / "out"
    out.mkdir()
    user_error(["run", rec, "--out", out / "e.csv"], capsys, out, expect="only nz: the estimator aligns its roll")


@pytest.mark.parametrize("drop, group", [
    (("mag_x_nT", "mag_y_nT", "mag_z_nT"), "no magnetometer"),
    (("tas_m_s", "alpha_deg", "beta_deg", "baro_alt_m", "baro_alt_rate_m_s"), "no air data"),
    (("lat_deg", "lon_deg"), "no position"),
])
def test_run_announces_a_missing_sensor_group(good, tmp_path, capsys, drop, group):
    rec = _edit_columns(good / "flight.csv", tmp_path / "part.csv", drop=drop)
    assert main(["run", str(rec), "--out", str(tmp_path / "e.csv"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"sahrs run: warning: {group} in the record" in err and "sigma" in err, err


def test_evaluate_refuses_estimates_that_do_not_cover_the_reference(good, tmp_path, capsys):
    lines = (good / "est.csv").read_text().splitlines()
    (tmp_path / "part.csv").write_text("\n".join(lines[: len(lines) // 3]) + "\n")
    user_error(["evaluate", tmp_path / "part.csv", "--reference", good / "flight.csv"], capsys, tmp_path,
               expect="of the reference's time span")
    ms = _edit_columns(good / "est.csv", tmp_path / "ms.csv", scale={"time_s": 1000.0})
    user_error(["evaluate", ms, "--reference", good / "flight.csv"], capsys, tmp_path)
    slow = tmp_path / "slow.csv"
    assert lines[0].startswith("# record_fingerprint:")
    slow.write_text("\n".join(lines[:2] + lines[2::20]) + "\n")
    user_error(["evaluate", slow, "--reference", good / "flight.csv"], capsys, tmp_path,
               expect="must come at the reference's rate")


def test_monitor_says_when_a_fault_never_fires(good, tmp_path, capsys):
    faults = tmp_path / "faults.json"
    faults.write_text('[{"kind": "mag_stuck", "start_s": 1000, "duration_s": 60}]')
    assert main(["monitor", str(good / "flight.csv"), "--faults", str(faults), "--out", str(tmp_path / "m.csv"),
                 "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning: fault mag_stuck (start_s 1000 s) never fires: the record spans 0-" in err, err


def test_evaluate_refuses_estimates_of_a_longer_record(good, tmp_path, capsys):
    from conftest import simulated_flight

    from sahrs.estimator import run_batch
    from sahrs.io.estimates import write_estimates

    write_estimates(tmp_path / "other.csv", run_batch(simulated_flight("level", 2, duration_s=45.0).sensors))
    user_error(["evaluate", tmp_path / "other.csv", "--reference", good / "flight.csv"], capsys, tmp_path,
               expect="estimates of another record")
