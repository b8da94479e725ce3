"""Peer AHRS filters: frames and units right (static attitude), and the wings-level failure in turns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import deg
from test_evaluation import estimates_with

from sahrs.data import FlightRecord, SensorData, TruthData
from sahrs.evaluation import compare as cmp_mod
from sahrs.evaluation.compare import PEERS, accelerometer_from_load_factor, compare, peer_available, run_peer
from sahrs.rotation import dcm_from_euler, rotation_angle

G0 = 9.80665
INSTALLED = [p for p in PEERS if peer_available(p)]


def kinematic_record(roll, pitch, heading, gyro_b, load_factor_b, t, lat_deg=58.4, lon_deg=15.6, year=2026.4):
    """Sensors consistent with a given attitude history (mag from IGRF, no errors)."""
    from sahrs.igrf import field_ned

    n = len(t)
    lat = np.full(n, math.radians(lat_deg))
    lon = np.full(n, math.radians(lon_deg))
    f_n = field_ned(lat[0], lon[0], 5000.0, year)
    C = dcm_from_euler(roll, pitch, heading)
    mag = np.einsum("nji,j->ni", C, f_n)
    z = np.zeros(n)
    s = SensorData(time_s=t, gyro_b=gyro_b, mag_b_nT=mag, tas_m_s=z + 200.0, alpha=z, beta=z, baro_alt_m=z + 5000.0,
                   baro_alt_rate_m_s=z, load_factor_b=load_factor_b, lat=lat, lon=lon, decimal_year=z + year)
    return FlightRecord(s, truth=TruthData(roll=roll, pitch=pitch, heading=heading, segment=np.full(n, "calm", dtype=object)))


def static_record(roll_deg=20.0, pitch_deg=10.0, heading_deg=60.0, duration_s=60.0):
    t = np.arange(0.0, duration_s, 1 / 30)
    n = len(t)
    r, p, h = (np.full(n, math.radians(x)) for x in (roll_deg, pitch_deg, heading_deg))
    C = dcm_from_euler(r[0], p[0], h[0])
    n_b = C.T @ np.array([0.0, 0.0, 1.0])  # at rest the load factor is "up" = -(specific force)/g0
    return kinematic_record(r, p, h, np.zeros((n, 3)), np.tile(n_b, (n, 1)), t)


def turn_record(bank_deg=30.0, level_s=150.0, turn_s=300.0, V=200.0):
    """Level flight, then a sustained coordinated level turn."""
    t = np.arange(0.0, level_s + turn_s, 1 / 30)
    ramp = np.clip((t - level_s) / 5.0, 0, 1)
    roll = math.radians(bank_deg) * (3 * ramp**2 - 2 * ramp**3)
    psidot = G0 * np.tan(roll) / V
    heading = math.radians(20.0) + np.r_[0.0, np.cumsum((psidot[1:] + psidot[:-1]) / 2 * np.diff(t))]
    pitch = np.zeros_like(t)
    gyro = np.c_[np.gradient(roll, t), psidot * np.sin(roll), psidot * np.cos(roll)]
    lf = np.c_[np.zeros_like(t), np.zeros_like(t), 1 / np.cos(roll)]
    return kinematic_record(roll, pitch, heading, gyro, lf, t)


def test_accelerometer_is_specific_force():
    assert np.allclose(accelerometer_from_load_factor([0.0, 0.0, 1.0]), [0.0, 0.0, -G0])


@pytest.mark.parametrize("peer", INSTALLED)
def test_peer_frames_on_a_static_attitude(peer):
    """Each library's frame and unit conventions: a held attitude comes out right (true heading)."""
    for att in ((20.0, 10.0, 60.0), (-35.0, -5.0, 250.0)):
        rec = static_record(*att)
        est = run_peer(peer, rec.sensors)
        C_ref = dcm_from_euler(*(math.radians(a) for a in att))
        err = rotation_angle(C_ref, est.C_bn[-1])
        assert err < 0.5 * deg, f"{peer}: {math.degrees(err):.2f} deg off at {att}"


@pytest.mark.parametrize("peer", INSTALLED)
def test_peers_show_wings_level_in_a_sustained_turn(peer):
    rec = turn_record(bank_deg=30.0)
    est = run_peer(peer, rec.sensors)
    late = rec.sensors.time_s > 300.0  # 150 s into the turn
    roll_err = np.degrees(np.abs(est.roll[late] - rec.truth.roll[late]))
    assert np.median(roll_err) > 28.0, f"{peer}: median roll error {np.median(roll_err):.1f} deg"
    level = rec.sensors.time_s < 145.0
    assert np.degrees(np.abs(est.roll[level][-30:])).max() < 1.0  # and right in level flight


def test_compare_table_and_skipped_peer(monkeypatch):
    if not INSTALLED:
        pytest.skip("no peer AHRS library installed (pip install 'sahrs[peers]')")
    rec = turn_record(level_s=130.0, turn_s=300.0)
    real = cmp_mod.peer_available
    monkeypatch.setattr(cmp_mod, "peer_available", lambda name: False if name == "vqf" else real(name))
    est = estimates_with(rec, roll_err=0.1 * deg)  # stands in for sahrs: the table is what is tested
    c = compare(rec, estimates=est, peers=("imufusion", "vqf"), skip_s=100.0)
    assert list(c.results) == ["sahrs", "imufusion"]
    assert any("vqf skipped" in n for n in c.notes)
    assert c.results["sahrs"].segments["calm"].roll.max_deg == pytest.approx(0.1)
    assert c.results["imufusion"].segments["calm"].roll.max_deg > 20.0
    text = c.table()
    assert "imufusion" in text and "vqf skipped" in text
    d = c.to_dict()
    assert set(d["filters"]) == {"sahrs", "imufusion"}


def test_unknown_peer_is_a_user_error():
    from sahrs.errors import InputError

    rec = static_record(duration_s=5.0)
    with pytest.raises(InputError, match="unknown peer"):
        compare(rec, estimates=estimates_with(rec), peers=("kalman9000",))


@pytest.mark.parametrize("peer", INSTALLED)
def test_peer_tracks_a_yaw_rotation(peer):
    """Gyro signs and frames in motion: a steady 3 deg/s yaw at 5 deg pitch, gravity exact."""
    t = np.arange(0.0, 200.0, 1 / 30)
    n = len(t)
    pitch = np.full(n, math.radians(5.0))
    heading = math.radians(20.0) + math.radians(3.0) * t
    rate = math.radians(3.0)
    gyro = np.c_[-rate * np.sin(pitch), np.zeros(n), rate * np.cos(pitch)]  # body rates of a pure heading rate
    lf = np.tile([-math.sin(pitch[0]), 0.0, math.cos(pitch[0])], (n, 1))
    rec = kinematic_record(np.zeros(n), pitch, heading, gyro, lf, t)
    est = run_peer(peer, rec.sensors)
    late = t > 60.0
    err = rotation_angle(dcm_from_euler(np.zeros(n), pitch, heading)[late], est.C_bn[late])
    assert err.max() < 0.5 * deg, f"{peer}: {math.degrees(err.max()):.2f} deg"


def test_cli_peer_list_matches_the_library():
    from sahrs.cli.compare import PEER_NAMES

    assert PEER_NAMES == tuple(PEERS)
