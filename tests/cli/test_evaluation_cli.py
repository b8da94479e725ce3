"""The commands as users run them: sahrs evaluate / report / compare on files, exit codes, errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from sahrs.cli.main import main



@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A short kinematic tour (calm and hard, truth and INS) and its estimates, as files."""
    from sahrs.bench import simulate
    from sahrs.estimator import run_batch
    from sahrs.io.estimates import record_fingerprint, write_estimates
    from sahrs.io.record import read_record, write_record

    d = tmp_path_factory.mktemp("cli")
    rec = simulate("tour", 3, duration_s=300.0)
    est = run_batch(rec.sensors)
    write_record(d / "flight.csv", rec)
    fingerprint = record_fingerprint(read_record(d / "flight.csv").sensors)
    write_estimates(d / "est.csv", est, fingerprint=fingerprint)
    bad = dataclasses.replace(est, roll=est.roll + np.radians(15.0))  # 15 deg off: fails the paper's 10 deg
    write_estimates(d / "bad.csv", bad, fingerprint=fingerprint)
    return d


def test_evaluate_prints_table_and_exit_status(files, capsys):
    code = main(["evaluate", str(files / "est.csv"), "--reference", str(files / "flight.csv")])
    out = capsys.readouterr().out
    assert "calm rms roll" in out and "paper requirements:" in out
    paper_ok = "paper requirements: PASS" in out
    assert code == (0 if paper_ok else 1)
    code = main(["evaluate", str(files / "bad.csv"), "--reference", str(files / "flight.csv")])
    out = capsys.readouterr().out
    assert code == 1 and "paper requirements: FAIL" in out


def test_evaluate_json_and_reference_kinds(files, capsys):
    for kind in ("truth", "ins"):
        code = main(["evaluate", str(files / "est.csv"), "--reference", str(files / "flight.csv"), "--json",
                     "--reference-kind", kind])
        d = json.loads(capsys.readouterr().out)
        assert d["reference_kind"] == kind
        assert code == (0 if d["paper_pass"] else 1)
        assert d["segments"]["calm"]["n"] > 0


def test_evaluate_user_errors_exit_2_without_traceback(files, capsys, tmp_path):
    code = main(["evaluate", str(tmp_path / "nope.csv"), "--reference", str(files / "flight.csv")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("sahrs: error:") and "Traceback" not in err and len(err.strip().splitlines()) == 1
    code = main(["evaluate", str(files / "est.csv"), "--reference", str(files / "flight.csv"), "--skip-s", "1e6"])
    err = capsys.readouterr().err
    assert code == 2 and "nothing to evaluate" in err


def test_report_command(files, capsys, tmp_path):
    pytest.importorskip("matplotlib")
    from sahrs.calibration import Calibration
    from sahrs.io.calfile import save_calibration

    cal = Calibration(np.r_[10.0, -5.0, 20.0, np.zeros(9)], np.eye(12) * 1e-6, kind="inflight", provenance={"flight": "test"})
    save_calibration(tmp_path / "cal.json", cal, keep_previous=False)
    out_dir = tmp_path / "rep"
    code = main(["report", str(files / "est.csv"), "--reference", str(files / "flight.csv"), "--out", str(out_dir),
                 "--calibration", str(tmp_path / "cal.json"), "--compare", "--peers", "imufusion"])
    out = capsys.readouterr().out
    assert code == 0 and "report written" in out
    html = (out_dir / "index.html").read_text()
    assert "magnetic detector calibration" in html and "imufusion" in html and "Heading: sahrs estimate" in html
    assert "INS cross-monitoring" in html  # the simulated record has INS columns
    assert json.loads((out_dir / "evaluation.json").read_text())["reference_kind"] == "truth"


def test_compare_command(files, capsys):
    code = main(["compare", str(files / "flight.csv"), "--estimates", str(files / "est.csv"), "--peers", "imufusion,vqf", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(d["filters"]) == {"sahrs", "imufusion", "vqf"}
    code = main(["compare", str(files / "flight.csv"), "--peers", "nosuchfilter"])
    assert code == 2 and "unknown peer" in capsys.readouterr().err


def test_evaluate_refuses_estimates_of_another_flight(files, capsys, tmp_path):
    """Estimates of another flight of the same length and rate: refused in one line by the fingerprint."""
    from sahrs.bench import simulate
    from sahrs.io.record import write_record

    other = simulate("tour", 4, duration_s=300.0)  # same scenario, length and time column; another seed
    write_record(tmp_path / "other.csv", other)
    for command in ("evaluate", "report"):
        extra = ["--out", str(tmp_path / "rep")] if command == "report" else []
        code = main([command, str(files / "est.csv"), "--reference", str(tmp_path / "other.csv"), *extra])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("sahrs: error:") and len(err.strip().splitlines()) == 1
        assert "computed from another flight record" in err
    assert not (tmp_path / "rep").exists()


def test_evaluate_accepts_estimates_without_fingerprint_with_a_warning(files, capsys, tmp_path):
    lines = (files / "est.csv").read_text().splitlines(keepends=True)
    assert lines[0].startswith("# record_fingerprint: ")
    old = tmp_path / "old.csv"
    old.write_text("".join(lines[1:]))
    code = main(["evaluate", str(old), "--reference", str(files / "flight.csv")])
    captured = capsys.readouterr()
    assert code in (0, 1) and "calm rms roll" in captured.out
    assert "warning:" in captured.err and "no record fingerprint" in captured.err


def test_compare_and_monitor_refuse_estimates_of_another_flight(files, capsys, tmp_path):
    from sahrs.bench import simulate
    from sahrs.io.record import write_record

    write_record(tmp_path / "other.csv", simulate("tour", 4, duration_s=300.0))
    for argv in (["compare", str(tmp_path / "other.csv"), "--estimates", str(files / "est.csv"), "--peers", "vqf",
                  "--quiet"],
                 ["monitor", str(tmp_path / "other.csv"), "--estimates", str(files / "est.csv"), "--out",
                  str(tmp_path / "m.csv")]):
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("sahrs: error:") and len(err.strip().splitlines()) == 1, err
        assert "computed from another flight record" in err
    assert not (tmp_path / "m.csv").exists()
