"""sahrs.bench.simulate and the ``sahrs simulate`` command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import deg

import sahrs.bench
from sahrs.bench.simulate import SCENARIOS, simulate
from sahrs.cli.main import main
from sahrs.errors import InputError
from sahrs.io.record import read_record


def test_simulate_kinematic_is_seeded_and_complete():
    a = simulate("tour", 5, duration_s=30.0)
    b = simulate("tour", 5, duration_s=30.0)
    c = simulate("tour", 6, duration_s=30.0)
    assert sahrs.bench.simulate is simulate
    assert len(a) == 901 and a.ins is not None and a.truth is not None
    assert np.array_equal(a.sensors.gyro_b, b.sensors.gyro_b)
    assert not np.allclose(a.truth.heading, c.truth.heading)  # the seed draws the start heading too
    assert a.meta["scenario"] == "tour" and a.meta["seed"] == 5
    assert a.meta["trajectory"]["ranges"]["all"]["tas_m_s"][0] > 100


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"scenario": "barrel"}, "unknown scenario 'barrel'"),
        ({"sensors": "nope"}, "unknown sensor preset 'nope'"),
        ({"date": "2026-13-01"}, "date '2026-13-01'"),
        ({"date": "1850-01-01"}, "date '1850-01-01'"),
        ({"duration_s": 0.0}, "duration must be > 0"),
        ({"lat_deg": 95.0}, "latitude 95.0 deg outside"),
    ],
)
def test_simulate_errors(kwargs, message):
    args = {"scenario": "level", "seed": 1, **kwargs}
    with pytest.raises(InputError, match=message.replace("(", r"\(")):
        simulate(args.pop("scenario"), args.pop("seed"), **args)


def test_cli_writes_record_and_meta(tmp_path, capsys):
    out = tmp_path / "flight.csv"
    rc = main(["simulate", "--scenario", "turn", "--seed", "3", "--out", str(out), "--duration-s", "20",
               "--sensors", "uncalibrated", "--lat-deg", "60", "--lon-deg", "20", "--date", "2026-03-01"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "turn, seed 3, sensors uncalibrated: 20.0 s, 601 rows" in text and "bank <=" in text and "wrote" in text
    rec = read_record(out)
    assert len(rec) == 601 and rec.ins is not None and rec.truth is not None
    assert np.allclose(rec.sensors.lat[0], 60 * deg, atol=0.01 * deg)
    meta = json.loads((tmp_path / "flight.meta.json").read_text())
    assert meta["sensors"]["name"] == "uncalibrated" and len(meta["true_calibration"]) == 12
    assert meta["date"] == "2026-03-01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight.csv", "flight.meta.json"]


def test_cli_sensor_file_and_no_meta(tmp_path, capsys):
    cfg = tmp_path / "s.json"
    cfg.write_text(json.dumps({"base": "ideal", "name": "mine"}))
    out = tmp_path / "f.csv"
    assert main(["simulate", "--scenario", "level", "--seed", "1", "--out", str(out), "--duration-s", "2",
                 "--sensors", str(cfg), "--no-meta", "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "s.json"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--scenario", "barrel"], "unknown scenario 'barrel'"),
        (["--scenario", "level", "--sensors", "{bad}.json"], "no such file"),
        (["--scenario", "level", "--date", "yesterday"], "date 'yesterday'"),
        (["--scenario", "level", "--duration-s", "-5"], "duration must be > 0"),
        (["--scenario", "level", "--lat-deg", "-91"], "latitude -91.0 deg outside"),
    ],
)
def test_cli_errors_exit_2_and_write_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "flight.csv"
    rc = main(["simulate", "--seed", "1", "--out", str(out), *extra])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("sahrs: error: ") and message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_cli_missing_output_folder(tmp_path, capsys):
    rc = main(["simulate", "--scenario", "level", "--seed", "1", "--out", str(tmp_path / "no" / "f.csv")])
    assert rc == 2 and "output folder does not exist" in capsys.readouterr().err


def test_cli_bad_sensor_key(tmp_path, capsys):
    cfg = tmp_path / "s.json"
    cfg.write_text(json.dumps({"gyro": {"bias": 1}}))
    rc = main(["simulate", "--scenario", "level", "--seed", "1", "--out", str(tmp_path / "f.csv"), "--sensors", str(cfg)])
    assert rc == 2 and "unknown key 'gyro.bias'" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_cli_random_sensor_family(tmp_path, capsys):
    from sahrs.bench.family import draw_member

    out = tmp_path / "fam.csv"
    rc = main(["simulate", "--scenario", "turn", "--seed", "5", "--out", str(out), "--duration-s", "20",
               "--sensors", "random"])
    assert rc == 0
    assert "turn, seed 5, sensors random:5: 20.0 s" in capsys.readouterr().out
    member = draw_member(5)
    rec = read_record(out)
    assert np.allclose(rec.sensors.lat[0], member.lat_deg * deg, atol=0.01 * deg)  # the member's place
    meta = json.loads((tmp_path / "fam.meta.json").read_text())
    assert meta["family"]["gyro_bias_deg_s"] == list(member.config.gyro.bias_deg_s)
    assert meta["sensors"]["own_clock"] is True
    assert meta["drawn"]["gyro"][0]["bias_deg_s"] == pytest.approx(member.config.gyro.bias_deg_s, rel=1e-12)
    # the same seed writes the same file
    again = tmp_path / "again.csv"
    assert main(["simulate", "--scenario", "turn", "--seed", "5", "--out", str(again), "--duration-s", "20",
                 "--sensors", "random", "--quiet", "--no-meta"]) == 0
    assert again.read_bytes() == out.read_bytes()


def test_scenario_list():
    assert SCENARIOS[:4] == ("calm", "hard", "mixed", "long")
    assert "hard-start" in SCENARIOS
    assert {"level", "turn", "climb", "roll", "ground-swing", "tour"} <= set(SCENARIOS)


def test_cli_jsbsim_short_calm(tmp_path, capsys):
    pytest.importorskip("jsbsim", reason="JSBSim (the sim extra) not installed")
    out = tmp_path / "calm.csv"
    assert main(["simulate", "--scenario", "calm", "--seed", "2", "--out", str(out), "--duration-s", "20"]) == 0
    text = capsys.readouterr().out
    assert "calm, seed 2, sensors default: 20.0 s, 601 rows" in text
    rec = read_record(out)
    assert set(rec.truth.segment) <= {"calm", "hard"}
    # gyros = truth inertial rate + errors of ~1 deg/s: the voted rate is close to the truth's derivative
    assert np.nanmax(np.abs(rec.sensors.gyro_b - rec.truth.gyro_bias_b)) < 0.5
