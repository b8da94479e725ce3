"""The gyro-bias memory (sahrs.estimator.memory, sahrs.io.gyrobias): one run's gyro-bias
estimate and sigma as the next run's prior, against the simulated truth."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import simulated_flight

from sahrs.errors import InputError
from sahrs.estimator import Estimator, GyroBias, Settings, gyro_bias_memory, run_batch
from sahrs.io.gyrobias import FORMAT, read_gyro_bias, write_gyro_bias

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def flight():
    return simulated_flight("tour", 5, duration_s=240.0)


@pytest.fixture(scope="module")
def cold(flight):
    return run_batch(flight.sensors)


def _frame(s, k):
    return dict(time_s=float(s.time_s[k]), gyro_b=s.gyro_b[k], mag_b_nT=s.mag_b_nT[k], tas_m_s=float(s.tas_m_s[k]),
                alpha=float(s.alpha[k]), beta=float(s.beta[k]), baro_alt_m=float(s.baro_alt_m[k]),
                baro_alt_rate_m_s=float(s.baro_alt_rate_m_s[k]), load_factor_b=s.load_factor_b[k],
                lat=float(s.lat[k]), lon=float(s.lon[k]), decimal_year=float(s.decimal_year[k]))  # fmt: skip


def test_memory_is_the_last_estimate_and_covers_the_true_bias(flight, cold):
    memory = gyro_bias_memory(cold)
    assert memory is not None
    assert np.array_equal(memory.bias_b, cold.gyro_bias_b[-1]) and np.array_equal(memory.sigma_b, cold.gyro_bias_sigma_b[-1])
    err = np.abs(memory.bias_b - flight.truth.gyro_bias_b[-1])
    assert np.all(err <= 3.0 * memory.sigma_b), (err / DEG, memory.sigma_b / DEG)
    assert np.all(memory.sigma_b < 0.1 * DEG)  # four minutes of a tour with magnetometer: learnt
    # before the first attitude the sigma is NaN; a run that never initializes has no memory
    assert np.all(np.isnan(cold.gyro_bias_sigma_b[0])) and gyro_bias_memory(cold.rows(slice(0, 1))) is None


def test_a_zero_memory_with_the_settings_sigma_is_the_cold_start(flight, cold):
    """Bit-identical: the memory replaces exactly the prior's mean and variance."""
    same = GyroBias(np.zeros(3), np.full(3, Settings().gyro_bias_sigma_deg_s * DEG))
    est = run_batch(flight.sensors, settings=Settings(gyro_bias_repeatability_deg_s=0.0), gyro_bias=same)
    for name in ("roll", "pitch", "heading", "roll_sigma", "heading_sigma", "gyro_bias_b", "gyro_bias_sigma_b"):
        assert np.array_equal(getattr(est, name), getattr(cold, name), equal_nan=True), name


def test_the_memory_starts_the_next_run_at_the_learnt_bias(flight, cold):
    memory = gyro_bias_memory(cold)
    warm = run_batch(flight.sensors, gyro_bias=memory)
    truth = flight.truth.gyro_bias_b
    first = max(np.flatnonzero(np.all(np.isfinite(e.gyro_bias_sigma_b), axis=1))[0] for e in (warm, cold))
    window = slice(first, first + 30 * 30)  # the first 30 s after the initialization
    err_cold = np.max(np.abs(cold.gyro_bias_b[window] - truth[window]))
    err_warm = np.max(np.abs(warm.gyro_bias_b[window] - truth[window]))
    assert err_warm < 0.5 * err_cold and err_warm < 0.1 * DEG, (err_cold / DEG, err_warm / DEG)
    # the prior's sigma: the memory's and the repeatability between runs
    rep = Settings().gyro_bias_repeatability_deg_s * DEG
    start = np.flatnonzero(np.all(np.isfinite(warm.gyro_bias_sigma_b), axis=1))[0]
    assert np.all(warm.gyro_bias_sigma_b[start] <= np.sqrt(memory.sigma_b**2 + rep**2) * (1 + 1e-9))


def test_streaming_with_a_memory_equals_batch(flight, cold):
    memory = GyroBias(cold.gyro_bias_b[-1] + 0.02 * DEG, cold.gyro_bias_sigma_b[-1] * 2.0)
    s = flight.sensors
    n = 40 * 30
    batch = run_batch(s.rows(slice(0, n)) if hasattr(s, "rows") else _head(s, n), gyro_bias=memory)
    est = Estimator(gyro_bias=memory)
    for k in range(n):
        fe = est.step(**_frame(s, k))
        for name in ("roll", "pitch", "heading", "roll_sigma"):
            a, b = getattr(fe, name), getattr(batch, name)[k]
            assert a == b or (math.isnan(a) and math.isnan(b)), (name, k)
        for name in ("gyro_bias_b", "gyro_bias_sigma_b"):
            assert np.array_equal(getattr(fe, name), getattr(batch, name)[k], equal_nan=True), (name, k)
    last = gyro_bias_memory(fe)  # a streaming frame gives the memory too
    assert np.array_equal(last.bias_b, gyro_bias_memory(batch).bias_b)
    assert np.array_equal(last.sigma_b, gyro_bias_memory(batch).sigma_b)


def _head(s, n):
    import dataclasses

    return dataclasses.replace(s, **{f.name: getattr(s, f.name)[:n] for f in dataclasses.fields(s)
                                     if isinstance(getattr(s, f.name), np.ndarray)})


def test_gyro_bias_checks():
    with pytest.raises(InputError, match="three axes"):
        GyroBias(np.zeros(2), np.ones(3))
    with pytest.raises(InputError, match="finite"):
        GyroBias([np.nan, 0, 0], np.ones(3))
    with pytest.raises(InputError, match="sigma"):
        GyroBias(np.zeros(3), [1.0, 0.0, 1.0])
    rec = simulated_flight("level", 1, duration_s=20.0)
    with pytest.raises(InputError, match="beyond the estimator's bound"):
        run_batch(rec.sensors, gyro_bias=GyroBias([0.0, 20 * DEG, 0.0], np.full(3, DEG)))
    with pytest.raises(TypeError, match="GyroBias"):
        run_batch(rec.sensors, gyro_bias=(0.0, 0.0, 0.0))
    g = GyroBias([1e-3, 2e-3, 3e-3], [1e-4, 1e-4, 1e-4])
    with pytest.raises(ValueError):  # frozen, read-only arrays
        g.bias_b[0] = 1.0


def test_file_round_trip_and_refusals(tmp_path):
    g = GyroBias(np.radians([0.085, -0.228, 1.056]), np.radians([0.037, 0.024, 0.121]))
    path = tmp_path / "gb.json"
    write_gyro_bias(path, g, source="flight.csv", end_time_s=12.5)
    data = json.loads(path.read_text())
    assert data["format"] == FORMAT and data["source"] == "flight.csv" and data["end_time_s"] == 12.5
    back = read_gyro_bias(path)
    assert np.allclose(back.bias_b, g.bias_b, atol=1e-8) and np.allclose(back.sigma_b, g.sigma_b, rtol=1e-5)
    assert not list(tmp_path.glob("*.tmp"))
    cases = {
        '{"gyro_bias_deg_s": [1, 2], "sigma_deg_s": [1, 1, 1]}': "three finite numbers",
        '{"gyro_bias_deg_s": [1, 2, "3"], "sigma_deg_s": [1, 1, 1]}': "three finite numbers",
        '{"gyro_bias_deg_s": [1, 2, true], "sigma_deg_s": [1, 1, 1]}': "three finite numbers",
        '{"gyro_bias_deg_s": [1, 2, NaN], "sigma_deg_s": [1, 1, 1]}': "finite",
        '{"sigma_deg_s": [1, 1, 1]}': "missing key 'gyro_bias_deg_s'",
        '{"gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 0, 1]}': "> 0",
        '{"gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 1, 1], "bias": 1}': "unknown key 'bias'",
        '{"format": "other 2", "gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 1, 1]}': "format",
        '{"gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 1, 1], "source": 5}': "'source' must be text",
        '{"gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 1, 1], "source": null}': "'source' must be text",
        '{"gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 1, 1], "end_time_s": NaN}': "finite number",
        '{"gyro_bias_deg_s": [1, 2, 3], "sigma_deg_s": [1, 1, 1], "end_time_s": "12"}': "finite number",
        '[1, 2, 3]': "JSON object",
    }
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(InputError, match=message):
            read_gyro_bias(path)


def test_a_wrong_memory_is_dropped_at_the_divergence_it_causes(flight, cold):
    """A memory far from the truth (9.9 deg/s on x, the truth under 1) with a small sigma:
    correcting it takes more than the divergence bound, so the filter diverges once, drops
    the memory and re-aligns from the settings' prior; it then stays healthy and ends
    near the cold start's bias and attitude."""
    from sahrs.estimator import Integrity

    wrong = GyroBias([-9.9 * DEG, 0.0, 0.0], np.full(3, 0.05 * DEG))
    est = run_batch(flight.sensors, gyro_bias=wrong)
    diverged = (est.integrity & int(Integrity.DIVERGED)) != 0
    starts = np.count_nonzero(diverged[1:] & ~diverged[:-1]) + int(diverged[0])
    assert starts == 1, starts
    end = slice(-30 * 30, None)  # the last 30 s
    assert np.all(np.abs(est.gyro_bias_b[-1] - flight.truth.gyro_bias_b[-1]) <= 3.0 * est.gyro_bias_sigma_b[-1])
    err = np.degrees(np.abs(np.angle(np.exp(1j * (est.roll[end] - flight.truth.roll[end])))))
    assert err.max() < 3.0 and np.all(err <= 3.0 * np.degrees(est.roll_sigma[end]))
    assert gyro_bias_memory(est) is not None  # a healthy end: the memory of the re-aligned filter


def test_no_memory_from_a_file_or_a_run_that_ends_re_aligning(flight, cold, tmp_path):
    from sahrs.io.estimates import read_estimates, write_estimates

    write_estimates(tmp_path / "e.csv", cold)
    with pytest.raises(InputError, match="no gyro-bias sigma"):
        gyro_bias_memory(read_estimates(tmp_path / "e.csv"))
    import dataclasses

    sigma = cold.gyro_bias_sigma_b.copy()
    sigma[-5:] = np.inf  # the last frames re-aligning
    assert gyro_bias_memory(dataclasses.replace(cold, gyro_bias_sigma_b=sigma)) is None
