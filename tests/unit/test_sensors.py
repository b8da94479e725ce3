"""sahrs.bench.sensors / anomaly: error models, presets, seeds, statistics."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import deg, nT

from sahrs.bench import kinematic as km
from sahrs.bench.anomaly import AnomalyConfig, CrustalAnomaly
from sahrs.bench.sensors import (
    PRESET_DIR,
    PRESETS,
    SensorConfig,
    _gauss_markov,
    _lag,
    load_sensor_config,
    sensor_config_from_dict,
    sensor_config_to_dict,
    simulate_sensors,
)
from sahrs.calibration.model import Calibration
from sahrs.errors import InputError
from sahrs.igrf import decimal_year_from_date, field_ned
from sahrs.io.record import read_record, write_record
from sahrs.rotation import dcm_from_euler, wrap_pi


@pytest.fixture(scope="module")
def tour():
    return km.sample(km.tour_plan(300.0, heading_deg=30.0))


def test_presets_load_and_default_matches_the_dataclass_defaults():
    assert set(PRESETS) == {p.stem for p in PRESET_DIR.glob("*.json")}
    for name in PRESETS:
        cfg = SensorConfig.preset(name)
        assert cfg.name == name and cfg.description
        assert load_sensor_config(name) == cfg
    d = SensorConfig.preset("default")
    assert dataclasses.replace(d, name="custom", description="") == SensorConfig()
    u = SensorConfig.preset("uncalibrated")
    assert u.mag.hard_iron_sigma_nT == 2000.0 and u.mag.scale_max == 0.05 and u.mag.misalign_max_deg == 2.0
    assert u.gyro == d.gyro and u.air == d.air
    assert SensorConfig.preset("triplex").gyro.channels == 3


def test_user_file_with_base_and_overrides(tmp_path):
    p = tmp_path / "mine.json"
    p.write_text(json.dumps({"base": "uncalibrated", "name": "mine", "gyro": {"bias_sigma_deg_s": 2, "range_deg_s": 400}}))
    cfg = load_sensor_config(str(p))
    assert cfg.name == "mine" and cfg.gyro.bias_sigma_deg_s == 2.0 and cfg.gyro.range_deg_s == 400.0
    assert cfg.mag == SensorConfig.preset("uncalibrated").mag
    # round trip through the preset format
    q = tmp_path / "full.json"
    q.write_text(json.dumps(sensor_config_to_dict(cfg)))
    assert load_sensor_config(q) == cfg


@pytest.mark.parametrize(
    "content, message",
    [
        ({"gyro": {"bias_sigma": 1.0}}, "unknown key 'gyro.bias_sigma'; known keys of 'gyro': bias_sigma_deg_s"),
        ({"gyros": {}}, "unknown key 'gyros'"),
        ({"gyro": {"noise_deg_s": "high"}}, "'gyro.noise_deg_s': must be a number, got 'high'"),
        ({"gyro": {"noise_deg_s": -1}}, "GyroConfig.noise_deg_s must be finite and >= 0"),
        ({"gyro": {"channels": 2}}, "GyroConfig.channels must be 1 or 3"),
        ({"gyro": {"channels": 3.0}}, "'gyro.channels': must be an integer"),
        ({"mag": {"rate_hz": 0}}, "MagConfig.rate_hz must be > 0"),
        ({"mag": {"noise_nT": None}}, "'mag.noise_nT': must not be null"),
        ({"air": {"baro_rate": 1}}, "'air.baro_rate': must be true or false"),
        ({"base": "fancy"}, "'base': unknown preset 'fancy'"),
        ([1, 2], "must be a JSON object"),
    ],
)
def test_bad_sensor_files(tmp_path, content, message):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(content))
    with pytest.raises(InputError) as err:
        load_sensor_config(p)
    assert message in str(err.value) and str(p) in str(err.value)


def test_bad_specs(tmp_path):
    with pytest.raises(InputError, match="unknown sensor preset 'fancy'"):
        load_sensor_config("fancy")
    with pytest.raises(InputError, match="no such file"):
        load_sensor_config(tmp_path / "none.json")
    (tmp_path / "broken.json").write_text("{\n 'a': 1}")
    with pytest.raises(InputError, match=r"not valid JSON \(line 2, column"):
        load_sensor_config(tmp_path / "broken.json")


def test_ideal_sensors_are_the_truth(tour):
    rec = simulate_sensors(tour, "ideal", 5, date="2026-06-01")
    s, tr = rec.sensors, tour
    assert np.array_equal(s.gyro_b, tr.omega_ib_b)
    # The detector reads IGRF (the authority: sahrs.igrf) in body axes, no anomaly.
    year = decimal_year_from_date("2026-06-01")
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    igrf_b = np.einsum("nji,nj->ni", C, field_ned(tr.lat, tr.lon, tr.alt_m, year))
    assert np.max(np.abs(s.mag_b_nT - igrf_b)) < 0.05 * nT  # 1 Hz interpolation of IGRF
    assert np.array_equal(s.mag_b_nT, rec.truth.field_b_nT)
    assert np.array_equal(s.load_factor_b, tr.load_factor_b)
    assert np.allclose(s.tas_m_s, tr.tas_m_s) and np.allclose(s.alpha, tr.alpha) and np.allclose(s.beta, tr.beta)
    assert np.allclose(s.baro_alt_m, tr.alt_m) and np.allclose(s.baro_alt_rate_m_s, tr.alt_rate_m_s)
    assert np.allclose(s.lat, tr.lat) and np.allclose(s.lon, tr.lon) and np.allclose(s.decimal_year, year)
    assert np.allclose(wrap_pi(rec.ins.roll - tr.roll), 0.0) and np.allclose(wrap_pi(rec.ins.heading - tr.heading), 0.0) and rec.ins.valid.all()
    assert np.array_equal(rec.truth.roll, tr.roll) and list(rec.truth.segment) == list(tr.segment)
    assert np.allclose(rec.truth.gyro_bias_b, 0.0)


def test_gyro_model(tour):
    rec = simulate_sensors(tour, "default", 11)
    g = SensorConfig().gyro
    S = np.array(rec.meta["drawn"]["gyro"][0]["matrix"])
    noise = rec.sensors.gyro_b - tour.omega_ib_b @ (np.eye(3) + S).T - rec.truth.gyro_bias_b
    assert np.allclose(noise.std(axis=0), g.noise_deg_s * deg, rtol=0.05)
    assert np.abs(noise.mean(axis=0)).max() < 5 * g.noise_deg_s * deg / math.sqrt(len(noise))
    bias0 = np.array(rec.meta["drawn"]["gyro"][0]["bias_deg_s"]) * deg
    drift = rec.truth.gyro_bias_b - bias0
    assert 0 < np.abs(drift).max() < 5 * g.drift_sigma_deg_s * deg
    assert np.abs(np.diag(S)).max() < 5 * g.scale_sigma


def test_gyro_bias_statistics():
    """Turn-on bias ~ N(0, 1 deg/s) per axis across flights (seeds)."""
    short = km.sample(km.level_plan(0.1))
    b = np.array([simulate_sensors(short, "default", s).meta["drawn"]["gyro"][0]["bias_deg_s"] for s in range(300)])
    assert abs(b.std() - 1.0) < 0.08 and abs(b.mean()) < 0.12


def test_gauss_markov_and_lag(rng):
    x = _gauss_markov(rng, 200_000, 2.0, 50.0, 1.0, dims=1)[:, 0]
    assert abs(x.std() - 2.0) < 0.15
    r = np.corrcoef(x[:-50], x[50:])[0, 1]
    assert abs(r - math.exp(-1.0)) < 0.05
    step = np.r_[0.0, np.ones(300)]
    y = _lag(step, 0.5, 0.01)
    t = np.arange(301) * 0.01
    assert np.allclose(y[1:], 1.0 - np.exp(-t[1:] / 0.5), atol=1e-12)


def test_magnetic_detector_model_and_true_calibration(tour):
    rec = simulate_sensors(tour, "uncalibrated", 4)
    d = rec.meta["drawn"]
    hard, D = np.array(d["mag_hard_iron_nT"]), np.array(d["mag_D"])
    cfg = SensorConfig.preset("uncalibrated").mag
    assert np.abs(np.diag(D)).max() <= cfg.scale_max and np.abs(D - np.diag(np.diag(D))).max() <= cfg.misalign_max_deg * deg
    ok = np.isfinite(rec.sensors.mag_b_nT[:, 0])
    raw, true = rec.sensors.mag_b_nT[ok], rec.truth.field_b_nT[ok]
    resid = raw - true @ (np.eye(3) + D).T - hard
    assert np.allclose(resid.std(axis=0), cfg.noise_nT, rtol=0.05)
    # The paper's calibration (§5) with the true parameters recovers the true field.
    cal = Calibration(np.array(rec.meta["true_calibration"]), np.eye(12), kind="inflight")
    err = cal.apply(raw) - true
    assert np.abs(err.mean(axis=0)).max() < 2 * nT and err.std() < 1.1 * cfg.noise_nT
    # uncalibrated errors are large: thousands of nT
    assert np.abs(raw - true).max() > 1000 * nT


def test_sample_rates_and_nan_between_samples(tour):
    rec = simulate_sensors(tour, "default", 1)
    s = rec.sensors
    n = len(s)
    assert abs(np.isfinite(s.mag_b_nT[:, 0]).sum() - n / 3) <= 1  # 10 Hz at 30 Hz
    assert abs(np.isfinite(s.tas_m_s).sum() - n / 2) <= 1  # 15 Hz
    assert np.array_equal(np.isfinite(s.tas_m_s), np.isfinite(s.alpha))
    assert np.isfinite(s.gyro_b).all() and np.isfinite(s.load_factor_b).all()
    assert np.isfinite(s.lat).all()
    assert len(np.unique(s.lat)) <= 302  # updated at 1 Hz, held in between


def test_seeds_and_independent_streams(tour):
    a = simulate_sensors(tour, "default", 3)
    b = simulate_sensors(tour, "default", 3)
    c = simulate_sensors(tour, "default", 4)
    for x, y in ((a.sensors.gyro_b, b.sensors.gyro_b), (a.sensors.mag_b_nT, b.sensors.mag_b_nT)):
        assert np.array_equal(x, y, equal_nan=True)
    assert not np.allclose(a.sensors.gyro_b, c.sensors.gyro_b)
    # Changing the detector leaves the gyro errors alone.
    cfg = SensorConfig.preset("default")
    other = dataclasses.replace(cfg, mag=dataclasses.replace(cfg.mag, noise_nT=1.0))
    d = simulate_sensors(tour, other, 3)
    assert np.array_equal(a.sensors.gyro_b, d.sensors.gyro_b)
    # unit_seed: the same installation errors on different flights.
    unit = dataclasses.replace(cfg, mag=dataclasses.replace(cfg.mag, unit_seed=42))
    e, f = simulate_sensors(tour, unit, 1), simulate_sensors(tour, unit, 2)
    assert e.meta["drawn"]["mag_D"] == f.meta["drawn"]["mag_D"] and e.meta["true_calibration"] == f.meta["true_calibration"]
    assert a.meta["drawn"]["mag_D"] != c.meta["drawn"]["mag_D"]


def test_triplex_channels_are_voted(tour):
    rec = simulate_sensors(tour, "triplex", 2)
    ch = rec.sensors.gyro_channels_b
    assert ch.shape == (len(tour), 3, 3)
    assert np.array_equal(rec.sensors.gyro_b, np.median(ch, axis=1))
    assert len({tuple(g["bias_deg_s"]) for g in rec.meta["drawn"]["gyro"]}) == 3


def test_ins_dropouts_and_air_data_bias(tour):
    cfg = sensor_config_from_dict({"ins": {"dropouts": 2, "dropout_s": 5.0}}, base=SensorConfig.preset("default"))
    rec = simulate_sensors(tour, cfg, 8)
    invalid = ~rec.ins.valid
    assert 5 * 30 <= invalid.sum() <= 2 * 5 * 30 + 2
    assert np.isnan(rec.ins.roll[invalid]).all() and np.isfinite(rec.ins.roll[~invalid]).all()
    ok = np.isfinite(rec.sensors.baro_alt_m)
    bias = rec.meta["drawn"]["baro_alt_bias_m"]
    # level, steady legs: lag does not matter; mean error is the drawn bias
    err = rec.sensors.baro_alt_m[ok] - tour.alt_m[ok]
    assert abs(np.median(err) - bias) < 1.0


def test_anomaly_is_a_potential_field(rng):
    an = CrustalAnomaly(AnomalyConfig(rms_nT=200.0), rng, 58.4 * deg, 15.6 * deg)
    lat = 58.4 * deg + rng.uniform(-0.5, 0.5, 20) * deg
    lon = 15.6 * deg + rng.uniform(-0.5, 0.5, 20) * deg
    alt = rng.uniform(500.0, 8000.0, 20)
    b = an.field_n(lat, lon, alt)
    R = 6371000.0
    h = 1.0
    dVdx = (an.potential(lat + h / R, lon, alt) - an.potential(lat - h / R, lon, alt)) / (2 * h)
    dVdy = (an.potential(lat, lon + h / (R * math.cos(58.4 * deg)), alt) - an.potential(lat, lon - h / (R * math.cos(58.4 * deg)), alt)) / (2 * h)
    dVdh = (an.potential(lat, lon, alt + h) - an.potential(lat, lon, alt - h)) / (2 * h)
    assert np.allclose(b, np.column_stack([-dVdx, -dVdy, dVdh]), atol=1e-4 * nT)
    # Laplace: d2V/dx2 + d2V/dy2 + d2V/dh2 = 0 (source-free air)
    H = 20.0
    V0 = an.potential(lat, lon, alt)
    lap = (
        an.potential(lat + H / R, lon, alt) + an.potential(lat - H / R, lon, alt)
        + an.potential(lat, lon + H / (R * math.cos(58.4 * deg)), alt) + an.potential(lat, lon - H / (R * math.cos(58.4 * deg)), alt)
        + an.potential(lat, lon, alt + H) + an.potential(lat, lon, alt - H) - 6 * V0
    ) / H**2
    assert np.abs(lap).max() < 1e-6 * np.abs(b).max()
    # rms of the vertical component at the reference altitude, over a wide area
    big_lat = 58.4 * deg + rng.uniform(-5, 5, 4000) * deg
    big_lon = 15.6 * deg + rng.uniform(-5, 5, 4000) * deg
    bd = an.field_n(big_lat, big_lon, np.full(4000, 2000.0))[:, 2]
    assert 140.0 < np.sqrt(np.mean(bd**2)) < 260.0
    # weaker with height
    assert np.sqrt(np.mean(an.field_n(big_lat, big_lon, np.full(4000, 8000.0))[:, 2] ** 2)) < 0.8 * np.sqrt(np.mean(bd**2))


def test_simulated_record_round_trips_through_the_file(tmp_path, tour):
    rec = simulate_sensors(tour, "triplex", 6)
    p = tmp_path / "sim.csv"
    write_record(p, rec)
    back = read_record(p)
    assert np.allclose(back.sensors.gyro_b, rec.sensors.gyro_b, atol=1e-6 * deg)
    assert np.allclose(back.sensors.gyro_channels_b, rec.sensors.gyro_channels_b, atol=1e-6 * deg)
    assert np.allclose(back.sensors.mag_b_nT, rec.sensors.mag_b_nT, atol=0.005, equal_nan=True)
    assert np.allclose(back.sensors.lat, rec.sensors.lat, atol=1e-7 * deg)
    assert np.allclose(back.truth.roll, rec.truth.roll, atol=1e-6 * deg)
    assert np.allclose(back.truth.field_b_nT, rec.truth.field_b_nT, atol=0.005)
    assert np.allclose(back.ins.pitch, rec.ins.pitch, atol=1e-5 * deg)


def test_true_field_is_igrf_plus_anomaly(tour):
    """The truth columns: IGRF-14 (sahrs.igrf) + the crustal anomaly, rotated to body axes."""
    from sahrs.bench.sensors import _rng

    rec = simulate_sensors(tour, "default", 9)
    an = CrustalAnomaly(SensorConfig().anomaly, _rng(9, "anomaly"), float(tour.lat[0]), float(tour.lon[0]))
    C = dcm_from_euler(tour.roll, tour.pitch, tour.heading)
    exact_n = field_ned(tour.lat, tour.lon, tour.alt_m, rec.meta["decimal_year"]) + an.field_n(tour.lat, tour.lon, tour.alt_m)
    exact_b = np.einsum("nji,nj->ni", C, exact_n)
    assert np.abs(rec.truth.field_b_nT - exact_b).max() < 0.1 * nT
    anomaly_size = np.abs(an.field_n(tour.lat, tour.lon, tour.alt_m)).max()
    assert 20 * nT < anomaly_size < 1500 * nT  # "a few hundred nT", varying along the track
