"""The randomized sensor family (sahrs.bench.family) and the sensor options behind it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import deg

from sahrs.bench import simulate
from sahrs.bench.family import FAMILIES, RANDOM_RANGES, draw_member, is_family
from sahrs.bench.sensors import SensorConfig, _own_clock, sensor_config_from_dict, simulate_sensors
from sahrs.bench.kinematic import fly_kinematic
from sahrs.errors import InputError

R = RANDOM_RANGES


def _within(values, key):
    lo, hi = R[key]
    v = np.abs(np.atleast_1d(values))
    return bool(np.all((v >= lo - 1e-12) & (v <= hi + 1e-12)))


def test_members_lie_in_the_family_ranges():
    lats = []
    for seed in range(60):
        m = draw_member(seed)
        g, a, c = m.config.gyro, m.config.air, m.config
        assert _within(g.bias_deg_s, "gyro_bias_deg_s")
        assert _within(g.scale, "gyro_scale")
        assert np.all(np.abs(g.misalign_deg) <= R["gyro_misalign_deg"][1])
        assert _within(g.random_walk_deg_s_sqrt_s, "gyro_random_walk_deg_s_sqrt_s")
        assert _within(c.anomaly.rms_nT, "anomaly_rms_nT")
        assert _within(c.mag.noise_nT, "mag_noise_nT")
        assert _within(c.mag.rate_hz, "mag_rate_hz")
        assert _within([a.alpha_bias_deg, a.beta_bias_deg], "vane_bias_deg")
        assert _within(a.vane_lag_s, "vane_lag_s")
        assert _within(a.tas_scale, "pitot_scale")
        assert _within(a.baro_alt_bias_m, "baro_alt_bias_m")
        assert _within([a.baro_alt_lag_s, a.baro_rate_lag_s], "baro_lag_s")
        assert _within(a.rate_hz, "air_rate_hz")
        assert _within(c.load_factor.rate_hz, "load_factor_rate_hz")
        assert c.own_clock and c.gyro.channels == 1
        assert -60.0 <= m.lat_deg <= 70.0 and -180.0 <= m.lon_deg <= 180.0
        lats.append(m.lat_deg)
    lats = np.array(lats)
    north = (lats >= 40.0) & (lats <= 65.0)
    assert 0.3 < north.mean() < 0.95 and (~north).sum() >= 5  # the northern band and elsewhere
    assert (lats < 0).any()
    # signs are drawn: both signs occur for the biases
    b = np.array([draw_member(s).config.gyro.bias_deg_s for s in range(60)])
    assert (b > 0).any() and (b < 0).any()


def test_members_are_seeded():
    assert draw_member(7) == draw_member(7)
    assert draw_member(7).config.gyro.bias_deg_s != draw_member(8).config.gyro.bias_deg_s
    assert is_family("random") and not is_family("default") and "random" in FAMILIES
    with pytest.raises(InputError, match="unknown sensor family"):
        draw_member(1, "fancy")
    with pytest.raises(InputError, match="seed"):
        draw_member(-1)


def test_simulate_random_is_reproducible_and_flies_the_members_place():
    a = simulate("level", 3, duration_s=20.0, sensors="random")
    b = simulate("level", 3, duration_s=20.0, sensors="random")
    m = draw_member(3)
    for name in ("gyro_b", "mag_b_nT", "tas_m_s", "alpha", "baro_alt_m", "load_factor_b"):
        assert np.array_equal(getattr(a.sensors, name), getattr(b.sensors, name), equal_nan=True)
    assert a.meta["family"]["seed"] == 3 and a.meta["sensors"]["name"] == "random:3"
    assert math.isclose(math.degrees(a.sensors.lat[0]), m.lat_deg, abs_tol=0.01)
    # an explicit place wins over the member's
    c = simulate("level", 3, duration_s=5.0, sensors="random", lat_deg=10.0, lon_deg=20.0)
    assert math.isclose(math.degrees(c.sensors.lat[0]), 10.0, abs_tol=0.01)
    assert np.array_equal(c.meta["family"]["gyro_bias_deg_s"], a.meta["family"]["gyro_bias_deg_s"])


def test_the_sensors_carry_the_drawn_errors():
    seed = 11
    m = draw_member(seed)
    rec = simulate("level", seed, duration_s=120.0, sensors="random")
    drawn = rec.meta["drawn"]
    g = m.config.gyro
    assert np.allclose(drawn["gyro"][0]["bias_deg_s"], g.bias_deg_s, rtol=0, atol=1e-12)
    S = np.array(drawn["gyro"][0]["matrix"])
    assert np.allclose(np.diag(S), g.scale, rtol=0, atol=1e-12)
    off = [S[0, 1], S[0, 2], S[1, 2], S[1, 0], S[2, 0], S[2, 1]]
    assert np.allclose(off, np.radians(g.misalign_deg), rtol=0, atol=1e-12)
    # the true bias at the start: the fixed bias plus the (small) Gauss-Markov drift
    assert np.allclose(rec.truth.gyro_bias_b[0] / deg, g.bias_deg_s, atol=0.25)
    # level flight at 200 m/s, alpha 3 deg: the air data carry the pitot scale and vane bias
    a = m.config.air
    tas = rec.sensors.tas_m_s[np.isfinite(rec.sensors.tas_m_s)]
    expected_tas = 200.0 * (1.0 + a.tas_scale) + drawn["tas_bias_m_s"]
    assert abs(tas.mean() - expected_tas) < 0.1  # noise 0.5 m/s over >1000 samples
    alpha = rec.sensors.alpha[np.isfinite(rec.sensors.alpha)]
    assert abs(alpha.mean() / deg - (3.0 + a.alpha_bias_deg)) < 0.02
    assert drawn["alpha_bias_deg"] == pytest.approx(a.alpha_bias_deg)
    baro = rec.sensors.baro_alt_m[np.isfinite(rec.sensors.baro_alt_m)]
    alt = rec.meta["trajectory"]["ranges"]["all"]["alt_m"][0]  # level: constant
    assert abs(baro.mean() - (alt + a.baro_alt_bias_m)) < 0.5
    # sample rates: samples per second of each slower sensor (capped by the 30 Hz frame)
    for column, rate in ((rec.sensors.mag_b_nT[:, 0], m.config.mag.rate_hz),
                         (rec.sensors.tas_m_s, a.rate_hz),
                         (rec.sensors.load_factor_b[:, 2], m.config.load_factor.rate_hz)):
        per_s = np.isfinite(column).sum() / 120.0
        assert per_s == pytest.approx(min(rate, 30.0), abs=0.15)


def test_own_clock_holds_the_latest_sample_into_the_frame():
    t = np.arange(0, 301) / 30.0  # 10 s at 30 Hz
    frames, instants = _own_clock(t, 12.5, 0.031)
    assert np.all(np.diff(frames) > 0)
    assert np.allclose(np.diff(instants), 0.08)
    age = t[frames] - instants
    assert np.all(age >= -1e-12) and np.all(age < 1.0 / 30.0)  # up to one frame old
    # above the frame rate: one sample per frame, the latest of its interval
    frames, instants = _own_clock(t, 50.0, 0.005)
    assert frames.size == np.unique(frames).size == 300  # frame 0 has none: its interval is before t0
    assert np.all(t[frames] - instants < 0.02 + 1e-12)


def test_own_clock_samples_the_truth_at_the_sensor_instants():
    traj = fly_kinematic("climb", 0, duration_s=20.0)
    cfg = dataclasses.replace(SensorConfig.preset("ideal"), own_clock=True)
    cfg = dataclasses.replace(cfg, air=dataclasses.replace(cfg.air, rate_hz=20.0))
    rec = simulate_sensors(traj, cfg, 0)
    phase = rec.meta["drawn"]["sample_phase_s"]["air"]
    assert 0.0 <= phase < 0.05
    rows = np.flatnonzero(np.isfinite(rec.sensors.baro_alt_m))
    inst = traj.time_s[0] + phase + np.arange(rows.size) / 20.0
    # the baro altitude of an ideal sensor is the truth at the sample instant
    expected = np.interp(inst, traj.time_s, traj.alt_m)
    assert np.allclose(rec.sensors.baro_alt_m[rows], expected, atol=1e-6)
    assert not np.allclose(rec.sensors.baro_alt_m[rows], traj.alt_m[rows], atol=1e-3)  # not the frame's


def test_rate_random_walk_grows_with_the_square_root_of_time():
    k = 0.002  # deg/s per sqrt(s)
    cfg = SensorConfig.preset("ideal")
    cfg = dataclasses.replace(cfg, gyro=dataclasses.replace(cfg.gyro, random_walk_deg_s_sqrt_s=k))
    traj = fly_kinematic("level", 0, duration_s=600.0)
    rec = simulate_sensors(traj, cfg, 4)
    b = rec.truth.gyro_bias_b / deg
    steps = np.diff(b, axis=0)
    dt = 1.0 / 30.0
    assert np.std(steps) == pytest.approx(k * math.sqrt(dt), rel=0.02)
    assert np.all(b[0] == 0.0)


def test_fixed_values_in_json_and_their_checks():
    cfg = sensor_config_from_dict({"gyro": {"bias_deg_s": [1, -2, 0.5], "scale": [0.01, 0, 0]},
                                   "air": {"alpha_bias_deg": -0.7, "tas_scale": 0.02}, "own_clock": True})
    assert cfg.gyro.bias_deg_s == (1.0, -2.0, 0.5) and cfg.air.alpha_bias_deg == -0.7 and cfg.own_clock
    with pytest.raises(InputError, match="bias_deg_s must be 3 finite numbers"):
        sensor_config_from_dict({"gyro": {"bias_deg_s": [1, 2]}})
    with pytest.raises(InputError, match="need channels = 1"):
        sensor_config_from_dict({"gyro": {"bias_deg_s": [1, 2, 3], "channels": 3}})
    with pytest.raises(InputError, match="tas_scale"):
        sensor_config_from_dict({"air": {"tas_scale": 0.7}})


def test_defaults_do_not_change_with_the_new_options():
    # the fixed values equal to a draw give the same record as the draw itself
    traj = fly_kinematic("tour", 2, duration_s=60.0)
    base = SensorConfig.preset("default")
    a = simulate_sensors(traj, base, 9)
    drawn = a.meta["drawn"]
    fixed = dataclasses.replace(base, air=dataclasses.replace(
        base.air, alpha_bias_deg=drawn["alpha_bias_deg"], beta_bias_deg=drawn["beta_bias_deg"]))
    b = simulate_sensors(traj, fixed, 9)
    assert np.allclose(a.sensors.alpha, b.sensors.alpha, equal_nan=True, rtol=0, atol=1e-15)
    assert np.array_equal(a.sensors.gyro_b, b.sensors.gyro_b)
