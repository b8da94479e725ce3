"""Consistency checks between measurement groups: airspeed against the accelerometers,
magnetic detector against the gyros (synthetic flights with a known answer)."""

import numpy as np
import pytest
from conftest import deg

from sahrs.data import SensorData
from sahrs.monitor import HealthFlag, check_sensors
from sahrs.monitor.consistency import G0, tas_consistency
from sahrs.rotation import dcm_from_euler

RATE = 30.0
N = int(300 * RATE)
T = np.arange(N) / RATE
ALPHA = 3 * deg


def _air(rng, accel_m_s2=None):
    """Level flight at angle of attack ALPHA: n_b = gravity in body axes / G0, so that the
    along-track specific force balances (dV/dt = 0), plus an optional true acceleration."""
    a = np.zeros(N) if accel_m_s2 is None else accel_m_s2
    v = 200.0 + np.concatenate(([0.0], np.cumsum(a[:-1]) / RATE))
    u_b = np.array([np.cos(ALPHA), 0.0, np.sin(ALPHA)])
    n_b = np.tile([-np.sin(ALPHA), 0.0, np.cos(ALPHA)], (N, 1)) - np.outer(a / G0, u_b)
    n_b += 0.005 * rng.standard_normal((N, 3))
    tas = v + 0.3 * rng.standard_normal(N)
    tas[1::2] = np.nan  # air data at 15 Hz
    alpha = ALPHA + 0.05 * deg * rng.standard_normal(N)
    beta = 0.05 * deg * rng.standard_normal(N)
    hdot = 0.5 * rng.standard_normal(N)
    return tas, alpha, beta, hdot, n_b


def test_tas_drift_flagged_and_released(rng):
    tas, alpha, beta, hdot, n_b = _air(rng)
    drift = (T >= 100) & (T < 160)
    tas[drift] -= 1.0 * (T[drift] - 100)  # pitot drifting 1 m/s per s for 60 s
    f = tas_consistency(T, tas, alpha, beta, hdot, n_b)
    assert not f[T < 100].any()
    first = T[f][0]
    assert 100 < first < 125  # a 16 m/s threshold over a 20 s window: ~18 s
    assert f[np.isfinite(tas) & (T > first) & (T < 160)].all()
    assert not f[T >= 161].any()  # back on the dead-reckoned airspeed: released


def test_true_acceleration_is_not_flagged(rng):
    """The same airspeed ramp, this time with the load factor that drives it."""
    a = np.where((T >= 100) & (T < 160), -1.0, 0.0)
    tas, alpha, beta, hdot, n_b = _air(rng, a)
    assert not tas_consistency(T, tas, alpha, beta, hdot, n_b).any()
    # the climb term: a climb at constant airspeed needs a forward specific force
    tas, alpha, beta, _, n_b = _air(rng)
    hdot = np.where((T >= 100) & (T < 160), 20.0, 0.0)
    assert tas_consistency(T, tas, alpha, beta, hdot, n_b).any()  # climb without thrust: inconsistent
    n_b = n_b - np.outer(hdot / 200.0, [np.cos(ALPHA), 0.0, np.sin(ALPHA)])
    assert not tas_consistency(T, tas, alpha, beta, hdot, n_b).any()


def test_tas_lasting_offset_released_after_a_window(rng):
    tas, alpha, beta, hdot, n_b = _air(rng)
    tas[T >= 100] += 40.0  # a lasting step (e.g. a wind change): the spike test's matter
    f = tas_consistency(T, tas, alpha, beta, hdot, n_b)
    assert f.any() and not f[T > 100 + 2 * 20.0].any()


def test_tas_check_needs_its_inputs(rng):
    tas, alpha, beta, hdot, n_b = _air(rng)
    tas[T >= 100] -= 1.0 * (T[T >= 100] - 100)
    assert not tas_consistency(T, tas, np.full(N, np.nan), beta, hdot, n_b).any()
    assert tas_consistency(T, tas, alpha, np.full(N, np.nan), hdot, n_b).any()  # no beta vane: b = 0


def _mag_flight(rng):
    heading = 0.5 * deg * T  # a slow turn
    C = dcm_from_euler(np.full(N, 20 * deg), np.zeros(N), heading)
    field_n = np.array([15000.0, 1000.0, 48000.0])
    mag = np.einsum("nji,j->ni", C, field_n) + 30 * rng.standard_normal((N, 3))
    mag[1::3] = np.nan  # 20 Hz
    omega = np.zeros((N, 3))
    omega[:, 1] = np.sin(20 * deg) * 0.5 * deg
    omega[:, 2] = np.cos(20 * deg) * 0.5 * deg
    omega += 0.3 * deg  # uncorrected gyro bias
    tas, alpha, beta, hdot, n_b = _air(rng)
    return SensorData(
        time_s=T, gyro_b=omega, mag_b_nT=mag, tas_m_s=tas, alpha=alpha, beta=beta,
        baro_alt_m=3000 + rng.standard_normal(N), baro_alt_rate_m_s=hdot, load_factor_b=n_b,
        lat=np.zeros(N), lon=np.zeros(N), decimal_year=np.full(N, 2026.5),
    )


def test_clean_flight_no_inconsistency(rng):
    _, h = check_sensors(_mag_flight(rng))
    assert not any(e.kind == "inconsistent" for e in h.events)


@pytest.mark.parametrize("size_nT", [3000.0, 2000.0])
def test_magnetic_disturbance_held_out_until_it_steps_back(rng, size_nT):
    import dataclasses

    s = _mag_flight(rng)
    mag = s.mag_b_nT.copy()
    on = (T >= 100) & (T < 160)
    mag[on, 0] += size_nT  # a body-fixed disturbance for 60 s
    cleaned, h = check_sensors(dataclasses.replace(s, mag_b_nT=mag))
    sample = np.isfinite(mag[:, 0])
    bad = h.flagged("mag", HealthFlag.INCONSISTENT) | h.flagged("mag", HealthFlag.SPIKE)
    assert bad[on & sample].all()
    assert not bad[~on & sample & (T > 161)].any()
    assert np.isnan(cleaned.mag_b_nT[on & sample]).all()
    assert [e.kind for e in h.events if e.sensor == "mag"] == ["spike", "inconsistent", "spike"]


def test_magnetic_step_that_stays_is_released_after_the_hold(rng):
    import dataclasses

    from sahrs.monitor import SensorHealthSettings

    s = _mag_flight(rng)
    mag = s.mag_b_nT.copy()
    mag[T >= 100, 0] += 3000.0
    _, h = check_sensors(dataclasses.replace(s, mag_b_nT=mag), SensorHealthSettings(mag_hold_max_s=60.0))
    f = h.flagged("mag", HealthFlag.INCONSISTENT)
    assert f[(T > 101) & (T < 160) & np.isfinite(mag[:, 0])].all()
    assert not f[T > 161].any()
    _, h = check_sensors(dataclasses.replace(s, mag_b_nT=mag), SensorHealthSettings(mag_hold_nT=0.0))
    assert not h.flagged("mag", HealthFlag.INCONSISTENT).any()  # switched off
