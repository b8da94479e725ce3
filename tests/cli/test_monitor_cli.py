"""`sahrs monitor` end to end on a short kinematic flight with injected faults."""

import dataclasses
import json

import numpy as np
import pytest

from sahrs.cli.main import main

TEXT = ("monitor_status", "source", "distrust", "reason", "fault", "event")


@pytest.fixture(scope="module")
def flight_csv(tmp_path_factory):
    from sahrs.bench.simulate import simulate
    from sahrs.io.record import write_record

    rec = simulate("tour", 2, duration_s=240, sensors="triplex")
    path = tmp_path_factory.mktemp("mon") / "flight.csv"
    write_record(path, rec)
    return path


def test_monitor_cli_reports_faults_and_alarms(flight_csv, tmp_path, capsys):
    from sahrs.io.table import read_table

    faults = tmp_path / "faults.json"
    faults.write_text(json.dumps([
        {"kind": "ins_step", "start_s": 150, "size": 3, "axis": "pitch"},
        {"kind": "gyro_hardover", "start_s": 100, "channel": 3, "axis": "z", "size": 20},
        {"kind": "mag_stuck", "start_s": 200, "duration_s": 20},
    ]))
    out = tmp_path / "monitor.csv"
    assert main(["monitor", str(flight_csv), "--out", str(out), "--faults", str(faults)]) == 0
    text = capsys.readouterr().out
    assert "INS declared FAILED (jump)" in text
    assert "gyro channel 3 isolated" in text
    assert "mag stuck" in text
    t = read_table(out, strings=TEXT)
    time_s = t["time_s"]
    assert t.n_rows == time_s.size and np.all(np.diff(time_s) > 0)
    failed = time_s[t["ins_failed"] == 1]
    assert 150 < failed[0] < 152
    src = np.asarray(t["source"])
    assert (src[time_s >= failed[0]] == "sahrs").all() and (src[time_s < 150] == "ins").all()
    assert (t["gyro_excluded"][time_s > 101] == 3).all() and (t["gyro_excluded"][time_s < 100] == 0).all()
    assert int(t["health_mag"][(time_s > 202) & (time_s < 219)].max()) & 1
    fault = np.asarray(t["fault"])
    assert fault[np.searchsorted(time_s, 160)] == "ins_step+gyro_hardover3"
    assert fault[0] == ""
    ev = np.asarray(t["event"])
    assert any("FAILED" in e for e in ev)
    for col in ("diff_roll_deg", "threshold_pitch_deg", "jump_deg", "display_roll_deg", "sahrs_heading_deg"):
        assert col in t


def test_monitor_cli_user_errors(flight_csv, tmp_path, capsys):
    out = tmp_path / "m.csv"
    bad = tmp_path / "bad.json"
    bad.write_text('[{"kind": "ins_melt", "start_s": 1}]')
    assert main(["monitor", str(flight_csv), "--out", str(out), "--faults", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "unknown fault kind 'ins_melt'" in err and "Traceback" not in err
    assert not out.exists()
    assert main(["monitor", str(tmp_path / "nope.csv"), "--out", str(out)]) == 2
    assert not out.exists()
    assert main(["monitor", str(flight_csv), "--out", str(tmp_path / "no" / "dir" / "m.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_monitor_cli_with_existing_estimates(flight_csv, tmp_path, capsys):
    """`--estimates`: the estimator is not run again; same alarms as running it."""
    from sahrs.estimator import run_batch
    from sahrs.io.estimates import write_estimates
    from sahrs.io.record import read_record
    from sahrs.io.table import read_table
    from sahrs.monitor import check_sensors, vote_gyros

    rec = read_record(flight_csv)

    s = dataclasses.replace(rec.sensors, gyro_b=vote_gyros(rec.sensors.gyro_channels_b, time_s=rec.sensors.time_s).rate_b)
    s, _ = check_sensors(s)
    est_csv = tmp_path / "est.csv"
    write_estimates(est_csv, run_batch(s))
    faults = tmp_path / "f.json"
    faults.write_text('[{"kind": "ins_step", "start_s": 170, "size": -4, "axis": "roll"}]')
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["monitor", str(flight_csv), "--out", str(a), "--faults", str(faults), "--quiet"]) == 0
    assert main(["monitor", str(flight_csv), "--out", str(b), "--faults", str(faults), "--quiet",
                 "--estimates", str(est_csv)]) == 0
    out = capsys.readouterr().out
    assert out.count("INS declared failed") == 2
    ta = read_table(a, strings=TEXT)
    tb = read_table(b, strings=TEXT)
    t = ta["time_s"]
    fa, fb = t[ta["ins_failed"] == 1][0], t[tb["ins_failed"] == 1][0]
    assert abs(fa - fb) < 0.5  # estimates file rounding only
    # estimates of another flight length are refused
    short = tmp_path / "short.csv"
    from sahrs.io.estimates import read_estimates

    e = read_estimates(est_csv)
    e2 = e.rows(slice(0, -10))
    write_estimates(short, e2)
    assert main(["monitor", str(flight_csv), "--out", str(tmp_path / "c.csv"), "--estimates", str(short)]) == 2
    assert "do not match" in capsys.readouterr().err


def test_monitor_cli_passes_a_fault_column_on(flight_csv, tmp_path, capsys):
    """A record that carries a `fault` text column (a simulated faulty flight)."""
    from sahrs.bench.faults import Fault, apply_faults
    from sahrs.io.record import read_record, write_record
    from sahrs.io.table import read_table, write_table

    rec = apply_faults(read_record(flight_csv), [Fault("mag_dropout", 120, 10)])
    plain = tmp_path / "plain.csv"
    write_record(plain, rec)
    cols = dict(read_table(plain, strings=("segment", "fault")))
    cols["fault"] = rec.meta["fault"]
    faulty = tmp_path / "faulty.csv"
    write_table(faulty, cols)
    out = tmp_path / "m.csv"
    assert main(["monitor", str(faulty), "--out", str(out), "--quiet"]) == 0
    t = read_table(out, strings=TEXT)
    f = np.asarray(t["fault"])
    assert (f[(t["time_s"] >= 120) & (t["time_s"] < 130)] == "mag_dropout").all() and f[0] == ""
