"""INS monitor, reversion and sensor health on synthetic data with a known answer."""

import dataclasses
import types

import numpy as np
import pytest
from conftest import deg

from sahrs.data import InsData, SensorData
from sahrs.errors import InputError
from sahrs.monitor import (
    Distrust,
    HealthFlag,
    InsMonitorSettings,
    MonitorStatus,
    Reason,
    Source,
    check_sensors,
    monitor_ins,
)
from sahrs.rotation import dcm_from_euler

RATE = 30.0
N = int(600 * RATE)
T = np.arange(N) / RATE


def _truth():
    roll = 30 * deg * np.sin(2 * np.pi * T / 120)
    pitch = 5 * deg * np.sin(2 * np.pi * T / 90)
    heading = np.cumsum(np.tan(roll) * 9.81 / 200 / RATE)
    return roll, pitch, heading


def _estimates(rng, err_deg=0.4, status=None):
    """SAHRS-like estimates: truth plus a slowly varying error of ~err_deg."""
    roll, pitch, heading = _truth()

    def slow():
        w = np.cumsum(rng.standard_normal(N))
        return (w - np.linspace(0, w[-1], N)) / np.sqrt(N) * err_deg * deg

    r, p, h = roll + slow(), pitch + slow(), heading + slow()
    return types.SimpleNamespace(
        time_s=T, roll=r, pitch=p, heading=h,
        roll_sigma=np.full(N, 0.3 * deg), pitch_sigma=np.full(N, 0.3 * deg), heading_sigma=np.full(N, 0.8 * deg),
        C_bn=dcm_from_euler(r, p, h), aligned=T > 2.0,
        status=np.zeros((N, 3), np.int8) if status is None else status, nis=np.ones((N, 3)),
    )


def _ins(rng, valid=None):
    roll, pitch, heading = _truth()
    n = lambda s: s * deg * rng.standard_normal(N)  # noqa: E731
    return InsData(roll + n(0.02), pitch + n(0.02), heading + n(0.05),
                   np.ones(N, bool) if valid is None else valid)


def test_no_alarm_when_both_agree(rng):
    for _ in range(5):
        m = monitor_ins(_estimates(rng), _ins(rng))
        assert m.events == ()
        assert (m.source == Source.INS).all() and not m.ins_failed.any()
        start = T[np.argmax(T > 2.0)] + InsMonitorSettings().start_s
        assert (m.status[T < start] == MonitorStatus.NOT_COMPARED).all()
        assert (m.status[T > start + 1] == MonitorStatus.OK).mean() > 0.99


@pytest.mark.parametrize("axis", ["roll", "pitch"])
@pytest.mark.parametrize("sign", [1, -1])
def test_step_detected_as_jump_and_reverted(rng, axis, sign):
    est = _estimates(rng)
    ins = _ins(rng)
    t0 = 300.0
    ins = dataclasses.replace(ins, **{axis: getattr(ins, axis) + sign * 3 * deg * (T >= t0)})
    m = monitor_ins(est, ins)
    alarm = m.alarms[0]
    assert alarm.kind == "alarm" and alarm.reason == Reason.JUMP and alarm.distrust == Distrust.INS
    assert 0 < alarm.time_s - t0 < 2.0
    assert np.isclose(m.first_failure_s, alarm.time_s)
    after = T >= alarm.time_s
    assert (m.source[after] == Source.SAHRS).all() and (m.source[~after] == Source.INS).all()
    # reversion: the displayed attitude is the SAHRS estimate itself, with no jump
    np.testing.assert_array_equal(m.display_roll[after], est.roll[after])
    np.testing.assert_array_equal(m.display_pitch[~after], ins.pitch[~after])
    assert np.max(np.abs(np.diff(est.roll))) < 1 * deg  # the SAHRS itself is smooth throughout
    # per-frame report: difference and threshold
    k = np.searchsorted(T, t0 + 5)
    assert abs(abs(getattr(m, "diff_" + axis)[k]) - 3 * deg) < 1.5 * deg
    assert np.isfinite(getattr(m, "threshold_" + axis)[k])


def test_freeze_detected_when_the_aircraft_turns(rng):
    est = _estimates(rng)
    roll, pitch, heading = _ins(rng).roll, _ins(rng).pitch, _ins(rng).heading
    t0 = 200.0
    i0 = np.searchsorted(T, t0)
    r, p, h = roll.copy(), pitch.copy(), heading.copy()
    r[i0:], p[i0:], h[i0:] = r[i0 - 1], p[i0 - 1], h[i0 - 1]
    m = monitor_ins(est, InsData(r, p, h, np.ones(N, bool)))
    a = m.alarms[0]
    assert a.reason == Reason.FROZEN and a.distrust == Distrust.INS
    # within 5 s of the true attitude having changed by more than 3 deg
    C = dcm_from_euler(*_truth())
    from sahrs.rotation import rotation_angle

    changed = T[(T >= t0) & (rotation_angle(C[i0 - 1], C) > 3 * deg)][0]
    assert a.time_s - changed < 5.0


def test_drift_detected_before_four_degrees(rng):
    est = _estimates(rng)
    ins = _ins(rng)
    t0 = 150.0
    ins = dataclasses.replace(ins, pitch=ins.pitch + np.maximum(T - t0, 0) / 60 * deg)
    m = monitor_ins(est, ins)
    a = m.alarms[0]
    assert a.reason == Reason.DRIFT and a.distrust == Distrust.INS
    assert (a.time_s - t0) / 60 < 4.0


def test_invalid_flag_switches_display_without_latch(rng):
    est = _estimates(rng)
    valid = ~((T >= 200) & (T < 210))
    m = monitor_ins(est, _ins(rng, valid))
    kinds = [e.kind for e in m.events]
    assert kinds == ["ins_invalid", "ins_valid"]
    assert (m.source[~valid] == Source.SAHRS).all() and (m.source[valid] == Source.INS).all()
    assert (m.status[~valid] == MonitorStatus.INS_INVALID).all()
    assert (m.reason[~valid] == Reason.INVALID_FLAG).all()


def test_sahrs_rejecting_its_measurements_is_distrusted(rng):
    status = np.zeros((N, 3), np.int8)
    status[T >= 280, 0] = 3  # magnetic measurements rejected by the chi-square gate
    est = _estimates(rng, status=status)
    ins = _ins(rng)
    # the SAHRS drifts off (it is the sick one), the INS is fine
    est.roll = est.roll + np.maximum(T - 290, 0) * 0.2 * deg
    est.C_bn = dcm_from_euler(est.roll, est.pitch, est.heading)
    m = monitor_ins(est, ins)
    a = m.alarms[0]
    assert a.distrust == Distrust.SAHRS and a.reason == Reason.SAHRS_REJECTING
    assert not m.ins_failed.any() and (m.source == Source.INS).all()


def test_unaligned_sahrs_is_not_compared(rng):
    est = _estimates(rng)
    est.aligned = np.zeros(N, bool)
    ins = _ins(rng)
    ins = dataclasses.replace(ins, roll=ins.roll + 10 * deg)
    m = monitor_ins(est, ins)
    assert m.alarms == ()
    assert (m.status == MonitorStatus.NOT_COMPARED).all()
    assert (m.reason == Reason.SAHRS_UNALIGNED).all()


def test_vertical_flight_uses_the_rotation_angle(rng):
    """Through a vertical climb Euler roll/heading are undefined: no false alarm there."""
    pitch = np.clip(T / 600 * 3 * np.pi / 2, 0, np.pi / 2 - 0.01) * (T > 100)
    roll = np.zeros(N)
    head = np.zeros(N)
    C = dcm_from_euler(roll, pitch, head)
    # SAHRS estimate off by a small body rotation; its Euler roll/heading swing wildly near 90 deg
    from sahrs.rotation import dcm_from_rotvec, euler_from_dcm

    C_est = C @ dcm_from_rotvec(np.array([0.5, 0.5, 0.0]) * deg)
    r, p, h = euler_from_dcm(C_est)
    est = types.SimpleNamespace(time_s=T, roll=r, pitch=p, heading=h, roll_sigma=np.full(N, 0.3 * deg),
                                pitch_sigma=np.full(N, 0.3 * deg), heading_sigma=np.full(N, deg), C_bn=C_est,
                                aligned=np.ones(N, bool), status=np.zeros((N, 3), np.int8), nis=np.ones((N, 3)))
    m = monitor_ins(est, InsData(roll, pitch, head, np.ones(N, bool)))
    assert m.alarms == ()
    vert = np.abs(pitch) > 60 * deg
    assert np.isnan(m.threshold_roll[vert]).all() and np.isfinite(m.threshold_attitude[vert & (T > 61)]).all()


def test_monitor_rejects_mismatched_lengths(rng):
    est = _estimates(rng)
    ins = _ins(rng)
    bad = InsData(ins.roll[:-1], ins.pitch[:-1], ins.heading[:-1], ins.valid[:-1])
    with pytest.raises(InputError, match="frames"):
        monitor_ins(est, bad)
    with pytest.raises(InputError, match="persist_fraction"):
        InsMonitorSettings(persist_fraction=0)


# ------------------------------------------------------------------ sensor health


def _sensors(rng):
    roll, pitch, heading = _truth()
    C = dcm_from_euler(roll, pitch, heading)
    field_n = np.array([15000.0, 1000.0, 48000.0])
    mag = np.einsum("nji,j->ni", C, field_n) + 30 * rng.standard_normal((N, 3))
    mag[1::3] = np.nan  # magnetic detector at 20 Hz
    omega = np.zeros((N, 3))
    omega[1:, 0] = np.diff(roll) * RATE
    omega[:, 2] = np.gradient(heading) * RATE
    omega += 1.0 * deg  # uncorrected gyro bias
    return SensorData(
        time_s=T, gyro_b=omega, mag_b_nT=mag, tas_m_s=200 + 0.3 * rng.standard_normal(N),
        alpha=3 * deg + 0.05 * deg * rng.standard_normal(N), beta=0.05 * deg * rng.standard_normal(N),
        baro_alt_m=3000 + rng.standard_normal(N), baro_alt_rate_m_s=rng.standard_normal(N),
        # level at alpha = 3 deg: the specific force along the airspeed balances (dV/dt = 0)
        load_factor_b=np.tile([-np.sin(3 * deg), 0, np.cos(3 * deg)], (N, 1)) + 0.01 * rng.standard_normal((N, 3)),
        lat=np.zeros(N), lon=np.zeros(N), decimal_year=np.full(N, 2026.5),
    )


def test_health_clean_flight_has_no_events(rng):
    s = _sensors(rng)
    cleaned, h = check_sensors(s)
    assert h.events == ()
    for name in ("mag_b_nT", "tas_m_s", "alpha", "load_factor_b"):
        np.testing.assert_array_equal(getattr(cleaned, name), getattr(s, name))


def test_health_flags_stuck_spikes_dropout_and_cleans(rng):
    s = _sensors(rng)
    mag = s.mag_b_nT.copy()
    stuck = (T >= 100) & (T < 160) & np.isfinite(mag[:, 0])
    mag[stuck] = mag[np.flatnonzero(stuck)[0]]
    spikes = np.flatnonzero((T > 200) & np.isfinite(mag[:, 0]))[::50][:8]
    mag[spikes] += 8000.0
    tas = s.tas_m_s.copy()
    tas[(T >= 50) & (T < 80)] = tas[np.searchsorted(T, 50)]
    alpha = s.alpha.copy()
    alpha[(T >= 250) & (T < 260)] = np.nan
    before = mag.copy()
    s2 = dataclasses.replace(s, mag_b_nT=mag, tas_m_s=tas, alpha=alpha)
    cleaned, h = check_sensors(s2)
    assert np.array_equal(before, s2.mag_b_nT, equal_nan=True)  # caller's arrays untouched
    kinds = {(e.sensor, e.kind) for e in h.events}
    assert kinds == {("mag", "stuck"), ("mag", "spike"), ("tas", "stuck"), ("alpha", "dropout")}
    # stuck magnetic output: flagged within 1 s (stuck_time_s) and removed to the end
    st = h.flagged("mag", HealthFlag.STUCK)
    assert T[st][0] - 100 <= 1.05 and T[st][-1] > 159.9
    assert np.isnan(cleaned.mag_b_nT[st]).all()
    assert h.flagged("mag", HealthFlag.SPIKE)[spikes].all() and np.isnan(cleaned.mag_b_nT[spikes]).all()
    assert h.flagged("mag", HealthFlag.SPIKE).sum() == spikes.size
    assert np.isnan(cleaned.tas_m_s[h.flagged("tas")]).all()
    assert np.isfinite(cleaned.tas_m_s[T > 81]).all()
    do = h.flagged("alpha", HealthFlag.DROPOUT)
    assert T[do][0] == pytest.approx(250.5, abs=0.05) and T[do][-1] < 260


def test_health_constant_channel_is_reported_not_removed(rng):
    s = dataclasses.replace(_sensors(rng), beta=np.zeros(N))
    cleaned, h = check_sensors(s)
    assert [(e.sensor, e.kind) for e in h.events] == [("beta", "constant")]
    np.testing.assert_array_equal(cleaned.beta, s.beta)


def test_health_zero_magnetic_vector_is_a_dropout(rng):
    s = _sensors(rng)
    mag = s.mag_b_nT.copy()
    mag[(T >= 300) & (T < 301) & np.isfinite(mag[:, 0])] = 0.0
    cleaned, h = check_sensors(dataclasses.replace(s, mag_b_nT=mag))
    z = (T >= 300) & (T < 301) & np.isfinite(mag[:, 0])
    assert np.isnan(cleaned.mag_b_nT[z]).all() and h.removed["mag"][z].all()


def _true_rates():
    """Body rates (interval averages) that integrate exactly into the synthetic truth."""
    from sahrs.rotation import rotvec_from_dcm

    C = dcm_from_euler(*_truth())
    w = np.zeros((N, 3))
    w[1:] = rotvec_from_dcm(np.swapaxes(C[:-1], -1, -2) @ C[1:]) * RATE
    return w


def test_a_sahrs_jump_is_blamed_on_the_sahrs_with_gyros(rng):
    est = _estimates(rng)
    est.gyro_bias_b = np.zeros((N, 3))
    # the SAHRS corrects itself by 4 deg in roll (a bad update); the INS is fine
    est.roll = est.roll + 4 * deg * (T >= 300)
    est.C_bn = dcm_from_euler(est.roll, est.pitch, est.heading)
    omega = _true_rates() + 0.02 * deg * rng.standard_normal((N, 3))
    m = monitor_ins(est, _ins(rng), omega_b=omega)
    assert m.alarms and all(a.distrust == Distrust.SAHRS for a in m.alarms)
    assert m.alarms[0].reason == Reason.SAHRS_CORRECTING
    assert not m.ins_failed.any() and (m.source == Source.INS).all()
    assert m.sahrs_correction[np.searchsorted(T, 305)] > 3.5 * deg
    # an INS step is still found against the gyros, with the same latency
    est2 = _estimates(rng)
    est2.gyro_bias_b = np.zeros((N, 3))
    ins = _ins(rng)
    ins = dataclasses.replace(ins, pitch=ins.pitch + 3 * deg * (T >= 300))
    m2 = monitor_ins(est2, ins, omega_b=omega)
    assert m2.alarms[0].reason == Reason.JUMP and 0 < m2.first_failure_s - 300 < 1.0


def test_without_latch_the_ins_comes_back(rng):
    est = _estimates(rng)
    ins = _ins(rng)
    ins = dataclasses.replace(ins, roll=ins.roll + 4 * deg * ((T >= 300) & (T < 320)))
    m = monitor_ins(est, ins, InsMonitorSettings(latch=False))
    assert m.ins_failed[np.searchsorted(T, 310)]
    assert not m.ins_failed[T > 330].any() and (m.source[T > 330] == Source.INS).all()
    latched = monitor_ins(est, ins)
    assert latched.ins_failed[T > 300.5].all()


def test_disagreement_from_the_start_is_the_sahrs_start_up(rng):
    est = _estimates(rng)
    est.roll = est.roll + 4 * deg * np.exp(-T / 400)  # SAHRS not converged when comparing begins
    est.C_bn = dcm_from_euler(est.roll, est.pitch, est.heading)
    m = monitor_ins(est, _ins(rng))
    assert m.alarms and m.alarms[0].reason == Reason.SAHRS_UNSETTLED
    assert m.alarms[0].distrust == Distrust.SAHRS and not m.ins_failed.any()
