"""``sahrs calibrate``: output, decision, exit status, files (in flight and ground)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from unit.test_calibration import synth_flight, synth_swing

from sahrs.cli.main import main
from sahrs.io.calfile import load_calibration, save_calibration
from sahrs.io.record import write_record


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    good, p = synth_flight(0)
    short, _ = synth_flight(1, duration_s=120, params=p)
    swing, ps = synth_swing(2)
    paths = {}
    for name, rec in (("good", good), ("short", short), ("swing", swing)):
        paths[name] = d / f"{name}.csv"
        write_record(paths[name], rec)
    return paths, p


# the synthetic flights use a constant reference field, not IGRF along the track
FIELD = ["--field-ned-nt", 15500, 900, 48500]


def run(args, capsys):
    if args[0] == "calibrate" and "--ground" not in args and "--field-ned-nt" not in args:
        args = list(args) + FIELD
    capsys.readouterr()
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_inflight_stored(records, tmp_path, capsys):
    paths, p = records
    out = tmp_path / "cal.json"
    code, text, err = run(["calibrate", paths["good"], "--out", out], capsys)
    assert code == 0, text + err
    assert "x1_bias_x" in text and "+-" in text
    assert "before (raw)" in text and "after" in text
    assert "decision: STORED" in text
    cal = load_calibration(out)
    assert cal.kind == "inflight" and cal.provenance["flight"] == "good.csv"
    sig = np.sqrt(np.diag(cal.covariance))
    assert np.all(np.abs(cal.params - p) < 3.5 * sig)


def test_refused_keeps_file_and_exits_3(records, tmp_path, capsys):
    paths, p = records
    out = tmp_path / "cal.json"
    assert run(["calibrate", paths["good"], "--out", out], capsys)[0] == 0
    before = out.read_bytes()
    code, text, err = run(["calibrate", paths["short"], "--out", out], capsys)
    assert code == 3
    assert "decision: NOT STORED" in text and "flight too short: 120 s < 600 s" in text
    assert "unchanged" in text
    assert out.read_bytes() == before
    assert "with previous" in text  # --out was the previous calibration


def test_second_good_flight_keeps_previous_file(records, tmp_path, capsys):
    paths, p = records
    out = tmp_path / "cal.json"
    run(["calibrate", paths["good"], "--out", out], capsys)
    first = out.read_bytes()
    code, text, err = run(["calibrate", paths["good"], "--out", out], capsys)
    assert code == 0 and "previous kept as" in text
    assert (tmp_path / "cal.json.prev").read_bytes() == first


def test_explicit_previous(records, tmp_path, capsys):
    paths, p = records
    prev = tmp_path / "old.json"
    run(["calibrate", paths["good"], "--out", prev], capsys)
    out = tmp_path / "new.json"
    code, text, err = run(["calibrate", paths["short"], "--out", out, "--previous", prev], capsys)
    assert code == 3 and not out.exists()
    assert "previous calibration" in text


def test_corrupt_previous_is_user_error(records, tmp_path, capsys):
    paths, p = records
    out = tmp_path / "cal.json"
    out.write_text("{ not json")
    code, text, err = run(["calibrate", paths["good"], "--out", out], capsys)
    assert code == 2
    assert err.startswith("sahrs: error: calibration file") and "not valid JSON" in err
    assert "Traceback" not in err
    assert out.read_text() == "{ not json"


def test_record_without_ins_is_user_error(tmp_path, capsys):
    from sahrs.data import FlightRecord

    rec, p = synth_flight(3, duration_s=60)
    path = tmp_path / "noins.csv"
    write_record(path, FlightRecord(rec.sensors))
    code, text, err = run(["calibrate", path, "--out", tmp_path / "c.json"], capsys)
    assert code == 2 and "no INS attitude" in err
    assert not (tmp_path / "c.json").exists()


def test_missing_record_is_user_error(tmp_path, capsys):
    code, text, err = run(["calibrate", tmp_path / "none.csv", "--out", tmp_path / "c.json"], capsys)
    assert code == 2 and err.startswith("sahrs: error:")


@pytest.mark.parametrize("dof", [4, 9])
def test_ground(records, tmp_path, capsys, dof):
    paths, p = records
    out = tmp_path / "ground.json"
    code, text, err = run(["calibrate", "--ground", paths["swing"], "--out", out, "--dof", dof], capsys)
    assert code == 0, text + err
    assert f"ground calibration ({dof} degrees of freedom)" in text
    assert "decision: STORED" in text
    doc = json.loads(out.read_text())
    assert doc["kind"] == "ground" and doc["provenance"]["dof"] == dof


def test_ground_with_surveyed_field(records, tmp_path, capsys):
    paths, p = records
    out = tmp_path / "ground.json"
    code, text, err = run(
        ["calibrate", "--ground", paths["swing"], "--out", out, "--field-ned-nt", 15500, 900, 48500], capsys
    )
    assert code == 0 and "against surveyed field" in text
    assert load_calibration(out).provenance["reference"] == "surveyed field"


def test_help_lists_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["calibrate", "--help"])
    assert "Exit status 0 stored, 3 refused" in " ".join(capsys.readouterr().out.split())


def test_save_then_cli_previous_roundtrip(records, tmp_path, capsys):
    from sahrs.calibration import Calibration

    out = tmp_path / "c.json"
    save_calibration(out, Calibration.identity())
    paths, p = records
    code, text, err = run(["calibrate", paths["good"], "--out", out], capsys)
    assert code == 0
    assert load_calibration(tmp_path / "c.json.prev").kind == "identity"


def test_plot(records, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    paths, p = records
    for args, name in (([paths["good"]], "f.png"), (["--ground", paths["swing"]], "g.png")):
        png = tmp_path / name
        code, text, err = run(["calibrate", *args, "--out", tmp_path / f"{name}.json", "--plot", png], capsys)
        assert code == 0, text + err
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
