"""Honest sigmas when a whole sensor group is absent (sahrs.estimator.missing)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import simulated_flight

from sahrs.estimator import run_batch
from sahrs.estimator import missing

pytest.importorskip("sahrs.bench.simulate", reason="simulation bench not built")


def _share_within_3_sigma(est, truth, axis, after_s=120.0):
    e = np.abs((getattr(est, axis) - getattr(truth, axis) + np.pi) % (2 * np.pi) - np.pi)
    m = np.isfinite(e) & (est.time_s > est.time_s[0] + after_s)
    return float(np.mean(e[m] <= 3.0 * getattr(est, f"{axis}_sigma")[m]))


@pytest.fixture(scope="module")
def tour():
    return simulated_flight("tour", 1)


def test_absent_groups(tour):
    s = tour.sensors
    assert missing.absent_groups(s) == ()
    for group in missing.GROUPS:
        assert missing.absent_groups(missing.without_group(s, group)) == (group,)
    only_beta_gone = dataclasses.replace(s, beta=np.full(len(s), np.nan))
    assert missing.absent_groups(only_beta_gone) == ("air data",)


def test_a_complete_record_is_run_unchanged(tour):
    est, absent = missing.run_with_missing_groups(tour.sensors)
    assert absent == ()
    ref = run_batch(tour.sensors)
    assert np.array_equal(est.roll_sigma, ref.roll_sigma, equal_nan=True)
    assert missing.widen_for_missing_groups(ref, tour.sensors) is ref


def test_without_a_position_the_magnetometer_is_left_out(tour):
    s = missing.without_group(tour.sensors, "position")
    used = missing.usable_sensors(s)
    assert not np.isfinite(used.mag_b_nT).any()
    est, absent = missing.run_with_missing_groups(s)
    same, _ = missing.run_with_missing_groups(dataclasses.replace(s, mag_b_nT=used.mag_b_nT))
    assert absent == ("position",)
    assert np.array_equal(est.roll, same.roll, equal_nan=True)


def test_no_magnetometer_widens_roll_and_pitch_and_drops_heading(tour):
    s = missing.without_group(tour.sensors, "magnetometer")
    raw = run_batch(s)
    est, _ = missing.run_with_missing_groups(s)
    ok = np.isfinite(raw.roll)
    assert np.all(est.roll_sigma[ok] >= raw.roll_sigma[ok]) and np.all(est.pitch_sigma[ok] >= raw.pitch_sigma[ok])
    assert np.all(np.isinf(est.heading_sigma[ok]))
    # in level unaccelerated flight the roll's sensitivity to a yaw-rate bias is u / g (Y = 0, Z = g):
    # 1 deg/s at 200 m/s moves it 20 deg
    n, w = s.load_factor_b, s.gyro_b
    level = ok & (est.time_s > 120.0) & (np.abs(n[:, 1]) < 0.05) & (np.abs(n[:, 2] - 1.0) < 0.05)
    level &= np.linalg.norm(w, axis=1) < 0.05  # the gyros read their bias, 1.3 deg/s, in level flight
    assert np.count_nonzero(level) > 100
    extra = np.sqrt(est.roll_sigma[level] ** 2 - raw.roll_sigma[level] ** 2)
    u = s.tas_m_s[level] * np.cos(s.alpha[level]) * np.cos(s.beta[level])
    expected = u / 9.80665 * math.radians(missing.UNOBSERVED_RATE_BIAS_DEG_S)
    ok_level = np.isfinite(expected)
    assert np.allclose(extra[ok_level], expected[ok_level], rtol=0.15)
    for axis in ("roll", "pitch"):
        assert _share_within_3_sigma(est, tour.truth, axis) >= 0.99


def test_no_air_data_bounds_the_tilt_by_the_dip(tour):
    s = missing.without_group(tour.sensors, "air data")
    est, _ = missing.run_with_missing_groups(s)
    from sahrs.estimator import reference_field

    f = reference_field(s)[-1]
    dip = math.asin(abs(f[2]) / np.linalg.norm(f))
    floor = (2.0 / 3.0) * (math.pi / 2 - dip)
    ok = np.isfinite(est.roll)
    assert np.all(est.roll_sigma[ok] >= floor - 1e-12) and np.all(est.pitch_sigma[ok] >= floor - 1e-12)
    assert np.all(np.isinf(est.heading_sigma[ok]))
    for axis in ("roll", "pitch"):
        assert _share_within_3_sigma(est, tour.truth, axis) >= 0.99


def test_no_magnetic_reference_and_no_air_data_leaves_only_the_gyros(tour):
    s = missing.without_group(missing.without_group(tour.sensors, "air data"), "magnetometer")
    est, absent = missing.run_with_missing_groups(s)
    assert absent == ("magnetometer", "air data")
    ok = np.isfinite(est.roll)
    for axis in ("roll", "pitch", "heading"):
        assert np.all(np.isinf(getattr(est, f"{axis}_sigma")[ok]))


def test_without_group_blanks_exactly_its_fields(tour):
    for group in missing.GROUPS:
        s = missing.without_group(tour.sensors, group)
        assert missing.absent_groups(s) == (group,)
        for f in dataclasses.fields(s):
            a, b = getattr(tour.sensors, f.name), getattr(s, f.name)
            if f.name in missing.GROUP_FIELDS[group]:
                assert np.isnan(b).all() and np.shape(a) == np.shape(b)
            elif isinstance(a, np.ndarray):
                assert b is a
    with pytest.raises(ValueError, match="unknown sensor group"):
        missing.without_group(tour.sensors, "gps")
