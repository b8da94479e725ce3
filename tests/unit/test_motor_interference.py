"""Magnetic interference that follows the motor current: the bench's model, the flight
record's column, the replay's fit (k recovered, heading error reduced) and its printout."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from sahrs.bench import kinematic as K
from sahrs.bench.sensors import SensorConfig, simulate_sensors
from sahrs.cli.main import main
from sahrs.evaluation.replay import replay
from sahrs.io.record import read_record, write_record

DEG = math.pi / 180
K_TRUE = np.array([400.0, -250.0, 300.0])  # nT per A, body axes


def _plan(duration_s=420.0):
    """A small UAV at 18 m/s: four pairs of opposite 360-deg-ish turns and +-8 deg climbs and
    descents (the motor current follows the climb), so that the attitude-free fit sees many
    field directions and the current varies."""
    turns = tuple((30 + i * 90, 8.0, (1 if i % 2 == 0 else -1) * 18 * DEG) for i in range(4))
    turns += tuple((70 + i * 90, 8.0, -(1 if i % 2 == 0 else -1) * 18 * DEG) for i in range(4))
    climbs = tuple((20 + i * 60, 5.0, (8 if i % 2 == 0 else -8) * DEG) for i in range(6))
    return K.FlightPlan("uav-motor", duration_s, track=K.Channel(0.0, rate_steps=turns),
                        flight_path=K.Channel(0.0, steps=climbs), speed=K.Channel(18.0), alpha=K.Channel(4 * DEG),
                        alt_m=500.0)  # fmt: skip


def _config(current_a=10.0, k=tuple(K_TRUE)):
    base = SensorConfig.preset("default")
    mag = dataclasses.replace(base.mag, hard_iron_sigma_nT=2000.0, noise_nT=100.0, motor_current_a=current_a,
                              motor_k_nT_per_a=k)  # fmt: skip
    return dataclasses.replace(base, mag=mag)


@functools.lru_cache(maxsize=None)
def _flight(seed=3):
    return simulate_sensors(K.sample(_plan(), 30.0), _config(), seed=seed)


def _heading_rms_deg(result, truth):
    e = np.degrees(np.angle(np.exp(1j * (np.asarray(result.estimates.heading) - truth.heading))))
    c = np.asarray(result.counted, dtype=bool) & np.isfinite(e)
    return float(np.sqrt(np.mean(e[c] ** 2)))


def test_bench_motor_off_by_default_and_on_its_own_seed_stream():
    """No motor by default (no signal, readings unchanged); with a current but k = 0 the
    readings are those of the flight without a motor (the current draws its own stream)."""
    traj = K.sample(_plan(60.0), 30.0)
    plain = simulate_sensors(traj, "default", seed=1)
    assert "motor" not in plain.meta
    base = SensorConfig.preset("default")
    quiet = simulate_sensors(traj, dataclasses.replace(base, mag=dataclasses.replace(base.mag, motor_current_a=10.0)),
                             seed=1)  # fmt: skip
    np.testing.assert_array_equal(quiet.sensors.mag_b_nT, plain.sensors.mag_b_nT)
    current = quiet.meta["motor"]["values"]
    assert quiet.meta["motor"]["column"] == "motor_current_a"
    assert np.all(current >= 0) and 5.0 < np.median(current) < 15.0 and np.ptp(current) > 1.0


def test_bench_interference_is_k_times_the_current_deviation():
    """The reading of a flight with k differs from the same flight with k = 0 by k (I - I_mean)."""
    traj = K.sample(_plan(60.0), 30.0)
    with_k = simulate_sensors(traj, _config(), seed=2)
    without = simulate_sensors(traj, _config(k=(0.0, 0.0, 0.0)), seed=2)
    diff = with_k.sensors.mag_b_nT - without.sensors.mag_b_nT
    ok = np.all(np.isfinite(diff), axis=1)
    # the logged current is held between its 10 Hz samples: the true one differs by < 1 sample's change
    i_true = diff[ok] @ K_TRUE / (K_TRUE @ K_TRUE) + 10.0
    assert np.allclose(i_true, with_k.meta["motor"]["values"][ok], atol=0.5)
    np.testing.assert_allclose(diff[ok] / np.linalg.norm(diff[ok], axis=1)[:, None] * np.sign(diff[ok] @ K_TRUE)[:, None],
                               np.tile(K_TRUE / np.linalg.norm(K_TRUE), (ok.sum(), 1)), atol=1e-6)  # fmt: skip


def test_replay_recovers_k_and_reduces_the_heading_error():
    """The replay's attitude-free fit recovers k within 12 % and halves the heading error
    against the truth (the record's INS is not used for it)."""
    rec = _flight()
    on = replay(rec)
    off = replay(rec, motor_model=False)
    note = next(n for n in on.notes if "regressed out" in n)
    k_fit = np.array([float(v) for v in note.split("k = (")[1].split(")")[0].split(",")])
    assert np.linalg.norm(k_fit - K_TRUE) <= 0.12 * np.linalg.norm(K_TRUE), note
    h_on, h_off = _heading_rms_deg(on, rec.truth), _heading_rms_deg(off, rec.truth)
    assert h_on < 0.6 * h_off and h_on < 2.5, (h_on, h_off)
    assert any("interference correction:" in n for n in on.notes)


def test_record_carries_the_motor_signal(tmp_path):
    """``write_record`` writes ``meta["motor"]`` as its column; ``read_record`` reads it back
    (held), and ``throttle`` when there is no current."""
    rec = _flight()
    path = tmp_path / "flight.csv"
    write_record(path, rec)
    back = read_record(path)
    assert back.meta["motor"]["column"] == "motor_current_a"
    np.testing.assert_allclose(back.meta["motor"]["values"], rec.meta["motor"]["values"], atol=1e-3)
    header = "time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,throttle,decimal_year\n"
    (tmp_path / "t.csv").write_text(header + "0,0,0,0,0.5,2026.5\n0.1,0,0,0,,2026.5\n0.2,0,0,0,0.75,2026.5\n")
    thr = read_record(tmp_path / "t.csv").meta["motor"]
    assert thr["column"] == "throttle" and thr["label"] == "throttle (throttle)"
    np.testing.assert_array_equal(thr["values"], [0.5, 0.5, 0.75])
    (tmp_path / "bad.csv").write_text(header + "0,0,0,0,75,2026.5\n")
    from sahrs.errors import InputError

    with pytest.raises(InputError, match="throttle"):
        read_record(tmp_path / "bad.csv")


def test_replay_prints_the_motor_signal_and_k(tmp_path, capsys):
    """``sahrs import`` names the motor signal it wrote; ``sahrs replay`` prints the fitted k."""
    path = tmp_path / "flight.csv"
    write_record(path, _flight())
    assert main(["import", str(path), "--out", str(tmp_path / "again.csv")]) == 0
    assert "motor signal motor_current_a (A) written as column motor_current_a" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "again.csv")]) == 0
    out = capsys.readouterr().out
    assert "magnetic interference from motor_current_a (A) regressed out: k = (" in out
    assert "nT per A" in out
