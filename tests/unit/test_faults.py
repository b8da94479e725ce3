"""Fault injection by configuration (sahrs.bench.faults)."""

import json

import numpy as np
import pytest
from conftest import deg

from sahrs.bench.faults import FAULT_KINDS, Fault, apply_faults, fault_labels, faults_from_json, load_faults
from sahrs.data import FlightRecord, InsData, SensorData, TruthData
from sahrs.errors import InputError

N = 3000
T = np.arange(N) / 30.0


def _record(rng, channels=True):
    mag = np.tile([15000.0, 1000.0, 48000.0], (N, 1)) + 30 * rng.standard_normal((N, 3))
    mag[1::3] = np.nan
    gyro = 0.1 * rng.standard_normal((N, 3))
    ch = gyro[:, None, :] + 0.01 * rng.standard_normal((N, 3, 3)) if channels else None
    s = SensorData(
        time_s=T, gyro_b=gyro, mag_b_nT=mag, tas_m_s=200 + rng.standard_normal(N),
        alpha=0.05 + 0.001 * rng.standard_normal(N), beta=0.001 * rng.standard_normal(N),
        baro_alt_m=3000 + rng.standard_normal(N), baro_alt_rate_m_s=rng.standard_normal(N),
        load_factor_b=np.tile([0, 0, 1.0], (N, 1)), lat=np.zeros(N), lon=np.zeros(N),
        decimal_year=np.full(N, 2026.5), gyro_channels_b=ch,
    )
    roll = 0.3 * np.sin(T / 10)
    pitch = 0.05 * np.cos(T / 7)
    head = np.mod(T / 20, 2 * np.pi)
    ins = InsData(roll + 1e-4 * rng.standard_normal(N), pitch, head, np.ones(N, bool))
    truth = TruthData(roll, pitch, head)
    return FlightRecord(s, ins, truth, meta={"source": "test"})


def test_every_kind_has_a_default_and_the_config_round_trips(tmp_path):
    faults = [Fault(kind, start_s=10.0, duration_s=5.0) for kind in FAULT_KINDS]
    text = json.dumps([f.to_dict() for f in faults])
    p = tmp_path / "faults.json"
    p.write_text(text)
    assert load_faults(p) == tuple(faults)
    assert faults_from_json({"faults": json.loads(text)}) == tuple(faults)


def test_ins_faults(rng):
    rec = _record(rng)
    before = rec.ins.pitch.copy()
    cfg = [{"kind": "ins_step", "start_s": 20, "duration_s": 10, "size": 3, "axis": "pitch"},
           {"kind": "ins_drift", "start_s": 40, "size": 1, "axis": "roll"},
           {"kind": "ins_invalid", "start_s": 60, "duration_s": 2},
           {"kind": "ins_freeze", "start_s": 80}]
    out = apply_faults(rec, cfg)
    dp = out.ins.pitch - rec.ins.pitch
    on = (T >= 20) & (T < 30)
    np.testing.assert_allclose(dp[on], 3 * deg)
    assert np.all(dp[~on & (T < 80)] == 0)
    dr = out.ins.roll - rec.ins.roll
    k = (T >= 40) & (T < 80)
    np.testing.assert_allclose(dr[k], (T[k] - 40) / 60 * deg, atol=1e-12)
    assert not out.ins.valid[(T >= 60) & (T < 62)].any() and out.ins.valid[T < 60].all()
    frozen = T >= 80
    assert np.ptp(out.ins.heading[frozen]) == 0 and np.ptp(out.ins.roll[frozen]) == 0
    assert out.truth is rec.truth
    np.testing.assert_array_equal(rec.ins.pitch, before)  # input untouched
    assert out.meta["fault"][np.searchsorted(T, 25)] == "ins_step"
    assert out.meta["fault"][np.searchsorted(T, 61)] == "ins_drift+ins_invalid"
    assert out.meta["fault"][5] == ""
    assert [f["kind"] for f in out.meta["faults"]] == ["ins_step", "ins_drift", "ins_invalid", "ins_freeze"]


def test_gyro_channel_faults(rng):
    rec = _record(rng)
    out = apply_faults(rec, [Fault("gyro_hardover", 10, channel=2, axis="x", size=20),
                             Fault("gyro_drift", 30, channel=3, axis="all", size=0.5),
                             Fault("gyro_noise", 50, duration_s=10, channel=1, size=5, seed=3)])
    d = out.sensors.gyro_channels_b - rec.sensors.gyro_channels_b
    np.testing.assert_allclose(d[T >= 10, 1, 0], 20 * deg)
    assert np.all(d[:, 1, 1:] == 0)
    np.testing.assert_allclose(d[T >= 30, 2, 2], 0.5 * deg * (T[T >= 30] - 30), atol=1e-12)
    noise = d[(T >= 50) & (T < 60), 0]
    assert 4 * deg < noise.std() < 6 * deg
    np.testing.assert_allclose(out.sensors.gyro_b, out.sensors.gyro_channels_b.mean(axis=1))
    with pytest.raises(InputError, match="redundant gyro channels"):
        apply_faults(_record(rng, channels=False), [Fault("gyro_hardover", 10)])


def test_magnetic_and_air_data_faults(rng):
    rec = _record(rng)
    out = apply_faults(rec, [Fault("mag_stuck", 10, 10), Fault("mag_spikes", 30, 10, size=10000, rate_hz=2),
                             Fault("mag_dropout", 50, 5), Fault("mag_disturbance", 60, 5, axis="d", size=3000),
                             Fault("pitot_blocked", 10, 10), Fault("pitot_blocked", 30, 10, size=-1.0),
                             Fault("alpha_stuck", 50, 10), Fault("airdata_dropout", 70, 5)])
    m = out.sensors.mag_b_nT
    stuck = (T >= 10) & (T < 20) & np.isfinite(m[:, 0])
    assert (m[stuck] == m[np.flatnonzero(stuck)[0]]).all()
    assert np.isnan(m[(T >= 10) & (T < 20) & np.isnan(rec.sensors.mag_b_nT[:, 0])]).all()  # sampling kept
    jumps = np.linalg.norm(m - rec.sensors.mag_b_nT, axis=1)
    sp = (T >= 30) & (T < 40) & (jumps > 1)
    assert 10 < sp.sum() < 35 and np.allclose(jumps[sp], 10000)
    assert np.isnan(m[(T >= 50) & (T < 55)]).all()
    # NED-fixed disturbance: rotated into body axes with the true attitude
    k = np.flatnonzero((T >= 60) & (T < 65) & np.isfinite(m[:, 0]))
    dv = m[k] - rec.sensors.mag_b_nT[k]
    np.testing.assert_allclose(np.linalg.norm(dv, axis=1), 3000)
    tas = out.sensors.tas_m_s
    assert np.ptp(tas[(T >= 10) & (T < 20)]) == 0
    k = (T >= 30) & (T < 40)
    np.testing.assert_allclose(np.diff(tas[k]), -1.0 / 30, atol=1e-9)
    assert np.ptp(out.sensors.alpha[(T >= 50) & (T < 60)]) == 0
    for name in ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s"):
        assert np.isnan(getattr(out.sensors, name)[(T >= 70) & (T < 75)]).all()


def test_fault_labels_and_bad_configurations():
    labels = fault_labels(T[:5], [Fault("ins_step", 0.05), Fault("gyro_hardover", 0.1, channel=3)])
    assert labels[0] == "" and labels[4] == "ins_step+gyro_hardover3"
    with pytest.raises(InputError, match="unknown fault kind"):
        Fault("ins_explode", 0)
    with pytest.raises(InputError, match="unknown key"):
        Fault.from_dict({"kind": "ins_step", "start_s": 1, "sise": 3})
    with pytest.raises(InputError, match="axis"):
        Fault("ins_step", 0, axis="yaw")
    with pytest.raises(InputError, match="kind"):
        faults_from_json([{"start_s": 3}])


def test_bad_fault_file(tmp_path):
    p = tmp_path / "f.json"
    p.write_text("[{")
    with pytest.raises(InputError, match="not valid JSON"):
        load_faults(p)
    with pytest.raises(InputError, match="f.json"):
        load_faults(tmp_path / "f.json")
    with pytest.raises(InputError, match="missing.json"):
        load_faults(tmp_path / "missing.json")
