"""The streaming health layer agrees with check_sensors; MonitoredEstimator cleans each frame."""

import dataclasses

import numpy as np
from conftest import deg

from sahrs.data import SensorData
from sahrs.monitor import SENSORS, check_sensors
from sahrs.monitor.consistency import G0
from sahrs.monitor.health_stream import MonitoredEstimator, StreamingHealth
from sahrs.rotation import dcm_from_euler

RATE = 10.0
N = int(240 * RATE)
T = np.arange(N) / RATE


def _faulty(rng):
    """A slow level turn with a stuck detector, magnetic spikes, a 3000 nT disturbance
    and a drifting pitot."""
    alpha0 = 3 * deg
    heading = 0.5 * deg * T
    C = dcm_from_euler(np.full(N, 20 * deg), np.zeros(N), heading)
    mag = np.einsum("nji,j->ni", C, np.array([15000.0, 1000.0, 48000.0])) + 30 * rng.standard_normal((N, 3))
    omega = np.tile([0.0, np.sin(20 * deg), np.cos(20 * deg)], (N, 1)) * 0.5 * deg + 0.3 * deg
    stuck = (T >= 30) & (T < 40)
    mag[stuck] = mag[np.flatnonzero(stuck)[0]]
    mag[[500, 520, 900]] += 8000.0
    mag[(T >= 120) & (T < 160), 0] += 3000.0
    tas = 200.0 + 0.3 * rng.standard_normal(N)
    d = (T >= 170) & (T < 210)
    tas[d] -= 1.0 * (T[d] - 170)
    n_b = np.tile([-np.sin(alpha0), 0.0, np.cos(alpha0)], (N, 1)) + 0.005 * rng.standard_normal((N, 3))
    nan = np.full(N, np.nan)
    return SensorData(
        time_s=T, gyro_b=omega, mag_b_nT=mag, tas_m_s=tas, alpha=alpha0 + 0.05 * deg * rng.standard_normal(N),
        beta=0.05 * deg * rng.standard_normal(N), baro_alt_m=3000 + rng.standard_normal(N),
        baro_alt_rate_m_s=0.5 * rng.standard_normal(N), load_factor_b=n_b, lat=nan, lon=nan, decimal_year=nan,
    )


def _frame(s, k):
    return dict(time_s=s.time_s[k], gyro_b=s.gyro_b[k], mag_b_nT=s.mag_b_nT[k], tas_m_s=s.tas_m_s[k],
                alpha=s.alpha[k], beta=s.beta[k], baro_alt_m=s.baro_alt_m[k],
                baro_alt_rate_m_s=s.baro_alt_rate_m_s[k], load_factor_b=s.load_factor_b[k])


def test_streaming_agrees_with_batch(rng):
    s = _faulty(rng)
    cleaned, h = check_sensors(s)
    assert {(e.sensor, e.kind) for e in h.events} >= {("mag", "stuck"), ("mag", "spike"), ("mag", "inconsistent"),
                                                      ("tas", "inconsistent")}
    sh = StreamingHealth(window_s=120.0)
    flags = {name: np.zeros(N, np.uint8) for name in SENSORS}
    tas = np.empty(N)
    for k in range(N):
        c, f = sh.check(**_frame(s, k))
        for name in SENSORS:
            flags[name][k] = f[name]
        tas[k] = c["tas_m_s"]
    for name in SENSORS:
        np.testing.assert_array_equal(flags[name], h.flags[name], err_msg=name)
    np.testing.assert_array_equal(tas, cleaned.tas_m_s)


def test_short_window_releases_a_long_hold_early(rng):
    """A verdict depends on the window only: a 40 s magnetic hold is forgotten by a 20 s window."""
    s = _faulty(rng)
    _, h = check_sensors(s)
    sh = StreamingHealth(window_s=20.0)
    f = np.array([sh.check(**_frame(s, k))[1]["mag"] for k in range(N)])
    held = (T >= 145) & (T < 160)
    assert (h.flags["mag"][held] != 0).all() and not (f[held] != 0).all()


def test_monitored_estimator_never_uses_a_removed_sample(rng):
    from sahrs.estimator import MEASUREMENTS, Status

    s = _faulty(rng)
    _, h = check_sensors(s)
    m = MonitoredEstimator(field_n_nT=(15000.0, 1000.0, 48000.0))
    used = np.zeros(N, bool)
    for k in range(N):
        fe, _ = m.step(**_frame(s, k))
        used[k] = fe.status[MEASUREMENTS.index("mag")] == Status.USED
    assert not used[h.removed["mag"]].any()
    assert used[(T > 60) & (T < 110)].any()
