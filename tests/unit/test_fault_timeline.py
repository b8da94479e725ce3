"""Injected faults travel from the bench to the flight record and onto the report's timeline."""

import json

import numpy as np

from sahrs.cli.main import main
from sahrs.io.record import read_record


def test_simulate_with_faults_writes_fault_column_and_report_shows_it(tmp_path, capsys):
    faults = tmp_path / "faults.json"
    faults.write_text(json.dumps([{"kind": "ins_step", "start_s": 20, "size": 3, "axis": "roll"}]))
    flight = tmp_path / "flight.csv"
    assert main(["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "40",
                 "--out", str(flight), "--faults", str(faults), "--quiet"]) == 0
    rec = read_record(flight)
    labels = rec.meta["fault"]
    t = rec.sensors.time_s
    assert set(labels[t < 19.9]) == {""} and set(labels[t > 20.1]) == {"ins_step"}
    # the INS really jumped by 3 deg in roll at the fault, the truth did not
    step = np.degrees(rec.ins.roll - rec.truth.roll)
    assert abs(np.median(step[t > 21]) - 3.0) < 0.1 and abs(np.median(step[t < 19])) < 0.1

    from sahrs.evaluation import plots
    from sahrs.evaluation.report import _fault_spans
    from sahrs.estimator import run_batch

    spans = _fault_spans(run_batch(rec.sensors), rec)
    assert len(spans) == 1 and spans[0][2] == "ins_step" and abs(spans[0][0] - 20.0) < 0.05
    assert plots.label_spans([0, 1, 2, 3], ["", "a", "a", ""]) == [(1.0, 2.0, "a")]


def test_simulate_rejects_bad_fault_file_before_flying(tmp_path, capsys):
    bad = tmp_path / "faults.json"
    bad.write_text("[{\"kind\": \"no_such_fault\", \"start_s\": 1}]")
    out = tmp_path / "flight.csv"
    code = main(["simulate", "--scenario", "level", "--seed", "1", "--duration-s", "10",
                 "--out", str(out), "--faults", str(bad), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("sahrs: error:") and err.count("\n") == 1
    assert not out.exists()
