"""`sahrs monitor` end to end on a short kinematic flight with injected faults."""

import json

import numpy as np
import pytest

from sahrs.cli.main import main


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
    t = read_table(out, strings=("monitor_status", "source", "distrust", "reason", "fault", "event"))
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
