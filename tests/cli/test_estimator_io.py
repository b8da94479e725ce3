"""Estimates file, settings file and the ``sahrs run`` command."""

import json
import re

import numpy as np
import pytest

from sahrs.errors import InputError
from sahrs.estimator import Settings, run_batch


@pytest.fixture(scope="module")
def record_file(tmp_path_factory):
    from sahrs.bench.simulate import simulate
    from sahrs.io.record import write_record

    rec = simulate("tour", 5, duration_s=60.0)
    path = tmp_path_factory.mktemp("run") / "flight.csv"
    write_record(path, rec)
    return path, rec


def test_estimates_roundtrip(tmp_path, record_file):
    from sahrs.io.estimates import read_estimates, write_estimates

    _, rec = record_file
    est = run_batch(rec.sensors)
    path = tmp_path / "est.csv"
    write_estimates(path, est)
    back = read_estimates(path)
    assert len(back) == len(est)
    a = est.aligned
    assert np.allclose(back.roll[a], est.roll[a], atol=1e-6)
    assert np.allclose(np.cos(back.heading[a] - est.heading[a]), 1.0)
    assert np.array_equal(back.status, est.status) and np.array_equal(back.aligned, est.aligned)
    assert np.allclose(back.C_bn[a], est.C_bn[a], atol=1e-5)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:4] == ["time_s", "roll_deg", "pitch_deg", "heading_deg"]
    h = np.genfromtxt(path, delimiter=",", names=True)["heading_deg"]
    assert np.nanmin(h) >= 0 and np.nanmax(h) < 360


def test_settings_file(tmp_path):
    from sahrs.io.settings import load_settings, save_settings

    p = tmp_path / "s.json"
    p.write_text(json.dumps({"_comment": "tuning", "chi2_mag": 30, "gyro_sampling": "instantaneous"}))
    s = load_settings(p)
    assert s.chi2_mag == 30.0 and s.gyro_sampling == "instantaneous" and s.block_s == Settings().block_s
    save_settings(tmp_path / "all.json", s)
    assert load_settings(tmp_path / "all.json") == s
    for doc, msg in [
        ({"chi2_magg": 3}, "unknown key 'chi2_magg'"),
        ({"block_s": "1"}, "must be a number"),
        ({"block_s": -1}, "block_s"),
        ({"init_iterations": 2.5}, "integer"),
        ([1, 2], "JSON object"),
    ]:
        p.write_text(json.dumps(doc))
        with pytest.raises(InputError, match=msg):
            load_settings(p)
    p.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_settings(p)
    with pytest.raises(InputError, match="no such file"):
        load_settings(tmp_path / "missing.json")


def test_cli_run(tmp_path, record_file, capsys):
    from sahrs.cli.main import main

    path, rec = record_file
    out = tmp_path / "est.csv"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == len(rec) + 2  # the record's fingerprint, the header, one row per record row
    assert lines[0].startswith("# record_fingerprint: ") and lines[1].startswith("time_s,")
    # the summary says what the integrity supervisor did
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out)]) == 0
    assert re.search(r"integrity: 0 gaps, 0 re-alignments after a gap, 0 after a divergence, \d+ air-data error resets",
                     capsys.readouterr().err)
    # user errors: one line, exit 2, no output file
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,gyro_x_deg_s\n0,1\n")
    out2 = tmp_path / "never.csv"
    assert main(["run", str(bad), "--out", str(out2)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sahrs: error:") and "gyro_y_deg_s" in err and not out2.exists()
    sfile = tmp_path / "s.json"
    sfile.write_text('{"bogus": 1}')
    assert main(["run", str(path), "--out", str(out2), "--settings", str(sfile)]) == 2
    assert not out2.exists()
    assert main(["run", str(path), "--out", str(out2), "--calibration", str(tmp_path / "nocal.json")]) == 2
    assert not out2.exists()


def test_cli_run_without_a_sensor_group_announces_it_and_widens_the_sigmas(tmp_path, record_file, capsys):
    """A record without magnetometer columns: flagged on stderr (even with --quiet), heading sigma
    inf, roll sigma the widened one of sahrs.estimator.missing; the estimates as the API gives them."""
    from sahrs.cli.main import main
    from sahrs.estimator.missing import run_with_missing_groups
    from sahrs.io.estimates import read_estimates
    from sahrs.io.record import read_record

    path, _ = record_file
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [j for j, c in enumerate(header) if not c.startswith("mag_")]
    no_mag = tmp_path / "no-mag.csv"
    no_mag.write_text("\n".join(",".join(line.split(",")[j] for j in keep) for line in lines) + "\n")
    out = tmp_path / "est.csv"
    assert main(["run", str(no_mag), "--out", str(out), "--quiet", "--no-health"]) == 0
    err = capsys.readouterr().err
    assert "warning: no magnetometer in the record" in err and "heading is not observed (sigma inf)" in err
    est = read_estimates(out)
    api, absent = run_with_missing_groups(read_record(no_mag).sensors)
    assert absent == ("magnetometer",)
    ok = est.aligned
    assert ok.any() and np.all(np.isinf(est.heading_sigma[ok]))
    assert np.allclose(est.roll_sigma[ok], api.roll_sigma[ok], atol=np.radians(1e-4))
    raw = run_batch(read_record(no_mag).sensors)
    assert np.all(api.roll_sigma[ok] > raw.roll_sigma[ok])


def test_cli_run_writes_block_by_block_the_file_of_the_whole_record(tmp_path, record_file, monkeypatch, capsys):
    """sahrs run writes the estimates as the estimator makes them: in small blocks, the file
    is the one of the whole record's estimates; an error in a later block leaves no file."""
    from sahrs.cli.main import main
    from sahrs.estimator import driver, ekf
    from sahrs.io.estimates import record_fingerprint, write_estimates
    from sahrs.io.record import read_record
    from sahrs.monitor.pipeline import clean_sensors

    path, _ = record_file
    sensors = read_record(path).sensors
    whole = tmp_path / "whole.csv"
    write_estimates(whole, run_batch(clean_sensors(sensors)[0]), fingerprint=record_fingerprint(sensors))
    monkeypatch.setattr(driver, "_BATCH_FRAMES", 333)
    out = tmp_path / "blocks.csv"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    assert out.read_bytes() == whole.read_bytes()
    calls = []
    run_frames = ekf.run_frames

    def failing(*args):
        calls.append(1)
        if len(calls) == 3:
            from sahrs.errors import InputError

            raise InputError("the third block fails")
        return run_frames(*args)

    monkeypatch.setattr(ekf, "run_frames", failing)
    before = sorted(p.name for p in tmp_path.iterdir())
    never = tmp_path / "never.csv"
    assert main(["run", str(path), "--out", str(never), "--quiet"]) == 2
    assert "the third block fails" in capsys.readouterr().err
    assert not never.exists() and sorted(p.name for p in tmp_path.iterdir()) == before


def test_cli_run_pads_the_rows_before_a_switch_on_block_by_block(record_file, monkeypatch):
    """The rows before the estimator was switched on (in-flight start) get rows without an
    estimate: block by block, the rows of Estimates.padded_before."""
    import dataclasses

    import sahrs.io.table as table
    from sahrs.cli.run import _padded
    from sahrs.estimator import driver, run_batch_blocks

    monkeypatch.setattr(driver, "_BATCH_FRAMES", 300)
    monkeypatch.setattr(table, "BLOCK_ROWS", 400)
    _, rec = record_file
    s = rec.sensors
    k = 1000  # switched on at row k
    tail = dataclasses.replace(s, **{f.name: getattr(s, f.name)[k:] for f in dataclasses.fields(s)
                                     if isinstance(getattr(s, f.name), np.ndarray)})
    want = run_batch(tail).padded_before(s.time_s)
    got = list(_padded(run_batch_blocks(tail), s.time_s, len(tail)))
    assert [len(b) for b in got] == [400, 400, 200] + [300] * ((len(tail) - 1) // 300) + [(len(tail) - 1) % 300 + 1]
    for f in dataclasses.fields(want):
        np.testing.assert_array_equal(np.concatenate([getattr(b, f.name) for b in got]), getattr(want, f.name),
                                      err_msg=f.name)
