"""The reported covariance ``P_rep`` (docs/estimator.md section 6b): the filter's gain,
the longer error correlations of the reported model; off, the filter's own covariance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sahrs.estimator import Settings, run_batch, state, supervisor
from sahrs.estimator.errorstate import predict, predict_both, reporting
from sahrs.estimator.settings import PARAM_DTYPE, REPORTED_OFF

OFF = REPORTED_OFF
ON = dict(reported_field_error_time_s=30.0, reported_gyro_scale_time_s=15.0,
          reported_gyro_misalignment_deg=0.1)  # the defaults: the family's times, the default sensors' misalignment


def _params(settings=None):
    return (settings or Settings(**ON)).to_params().view(PARAM_DTYPE)[0]


@pytest.fixture(scope="module")
def tour():
    from sahrs.bench.simulate import simulate

    return simulate("tour", 11, duration_s=300.0)


def test_reporting_switch():
    assert reporting(_params(Settings()))  # on by default: the family's times
    s = Settings(**ON)
    assert reporting(_params(s))
    assert not reporting(_params(Settings(**OFF)))
    same = Settings(reported_field_error_time_s=s.field_error_time_s, reported_gyro_scale_time_s=s.gyro_scale_time_s,
                    reported_gyro_misalignment_deg=0.0)
    assert not reporting(_params(same))
    assert reporting(_params(Settings(**dict(OFF, reported_gyro_scale_time_s=15.0))))  # the gyro's still longer
    assert reporting(_params(Settings(**dict(OFF, reported_gyro_misalignment_deg=0.1))))  # a misalignment counted
    # a reported misalignment below the filter's own adds nothing
    assert not reporting(_params(Settings(**dict(OFF, gyro_misalignment_deg=0.3, reported_gyro_misalignment_deg=0.2))))
    with pytest.raises(ValueError, match="reported_gyro_scale_time_s"):
        Settings(reported_gyro_scale_time_s=-1.0)
    with pytest.raises(ValueError, match="reported_gyro_misalignment_deg"):
        Settings(reported_gyro_misalignment_deg=-0.1)


@pytest.mark.parametrize("filter_misalignment_deg, filter_scale_time_s",
                         [(0.0, 5.0), (0.05, 5.0), (0.3, 5.0), (0.0, 0.0)])
def test_reported_rate_noise_is_the_reported_correlation_time(filter_misalignment_deg, filter_scale_time_s):
    """The reported covariance's time update equals the filter's with gyro_scale_time_s set
    to the reported time (scale factor and misalignment) and the larger of the two
    misalignments, the rest of Q unchanged (also where the filter's own time is 0)."""
    s = Settings(gyro_misalignment_deg=filter_misalignment_deg, gyro_scale_time_s=filter_scale_time_s, **ON)
    as_reported = Settings(gyro_misalignment_deg=max(filter_misalignment_deg, s.reported_gyro_misalignment_deg),
                           gyro_scale_time_s=s.reported_gyro_scale_time_s)
    A = np.random.default_rng(3).normal(size=(state.NX, state.NX))
    P0 = A @ A.T * 1e-4
    w = np.array([0.3, -0.8, 0.5])
    wk = state.new_work()
    P1 = P0.copy()
    predict(P1, w, 0.05, _params(as_reported), False, wk[0])
    # both at once: the filter's P with its own model, P_rep with the reported one
    st = state.new_state()
    st[0]["P"] = P0
    st[0]["P_rep"] = P0
    predict_both(st[0], w, 0.05, _params(s), False, wk[0])
    P3 = P0.copy()
    predict(P3, w, 0.05, _params(s), False, wk[0])
    assert np.array_equal(st[0]["P"], P3)
    np.testing.assert_allclose(st[0]["P_rep"], P1, rtol=1e-12, atol=1e-18)
    assert np.all(np.diag(st[0]["P_rep"])[:3] > np.diag(P3)[:3])


def test_reported_misalignment_covers_a_misaligned_loop():
    """A pitch loop (360 deg at 14 deg/s) with the x gyro misaligned towards y by the
    reported 1-sigma: the attitude error m * 2 pi about x is inside 2 sigma of the reported
    covariance's roll-axis growth over the loop, while the filter's (no misalignment) does
    not grow for it."""
    s = Settings(**ON)
    prm = _params(s)
    st, wk = state.new_state(), state.new_work()
    q = np.radians(14.0)
    w = np.array([0.0, q, 0.0])
    dt = 1.0 / 30.0
    for _ in range(int(round(2.0 * np.pi / q / dt))):
        predict_both(st[0], w, dt, prm, False, wk[0])
    growth = np.sqrt(st[0]["P_rep"][0, 0] - st[0]["P"][0, 0])  # the x axis: what the misalignment adds
    error = np.radians(s.reported_gyro_misalignment_deg) * 2.0 * np.pi
    assert error < 2.0 * growth
    assert growth < error  # white noise of the 15 s correlation: less than the coherent error, not absurd


def test_off_or_equal_times_report_the_filters_covariance(tour):
    """0 or the filter's own times and no misalignment beyond the filter's: outputs
    identical, bit for bit; the family's times and misalignment change only the sigmas
    (never smaller), not one estimate."""
    s = tour.sensors
    off = run_batch(s, settings=Settings(**OFF))
    same = run_batch(s, settings=Settings(reported_field_error_time_s=5.0, reported_gyro_scale_time_s=5.0,
                                          reported_gyro_misalignment_deg=0.0))
    on = run_batch(s, settings=Settings(**ON))
    for f in dataclasses.fields(off):
        a, b, c = getattr(off, f.name), getattr(same, f.name), getattr(on, f.name)
        if not isinstance(a, np.ndarray):
            continue
        assert np.array_equal(a, b, equal_nan=True), f.name
        if "_sigma" not in f.name:  # the reported sigmas (attitude, gyro bias) are what differs
            assert np.array_equal(a, c, equal_nan=True), f.name
    for axis in ("roll", "pitch", "heading"):
        a, c = getattr(off, axis + "_sigma"), getattr(on, axis + "_sigma")
        m = np.isfinite(a)
        assert np.array_equal(m, np.isfinite(c))
        assert np.all(c[m] >= a[m] * (1.0 - 1e-9)), axis
        assert np.median(c[m] / a[m]) > 1.1, axis


def test_air_bias_reset_resets_the_reported_covariance_too():
    prm = _params()
    st = state.new_state()
    s = st[0]
    s["init"] = 1.0
    k = state.NX - state.N_AIR
    P = np.eye(state.NX) * 1e-6
    P[0, k] = P[k, 0] = 1e-8
    s["P"] = P
    s["P_rep"] = 2.0 * P
    s["air_bias"][0] = 100.0 * np.radians(Settings().alpha_bias_sigma_deg)
    assert supervisor.check_air_biases(s, prm)
    np.testing.assert_array_equal(s["P_rep"][k:, k:], s["P"][k:, k:])
    assert np.all(s["P_rep"][:k, k:] == 0.0)
    np.testing.assert_array_equal(s["P_rep"][:k, :k], 2.0 * P[:k, :k])


def test_gap_grows_the_reported_covariance_like_the_filters():
    """Over a gap (rate held at zero: no rate-dependent noise) both grow alike; P_rep
    is propagated (not copied)."""
    prm = _params()
    st, wk = state.new_state(), state.new_work()
    s = st[0]
    s["init"] = 1.0
    s["started"] = 1.0
    P = np.zeros((state.NX, state.NX))
    P[:3, :3] = np.diag([1e-5, 2e-5, 3e-5])
    P[3:6, 3:6] = np.diag([1e-8, 2e-8, 4e-8])
    s["P"] = P
    s["P_rep"] = P
    assert supervisor.coast_gap(s, wk[0], prm, 100.0, 1.2)
    assert np.array_equal(s["P_rep"], s["P"]) and s["P"][0, 0] > P[0, 0]
    s["P_rep"] = 2.0 * P
    supervisor.coast_gap(s, wk[0], prm, 100.0, 0.6)
    assert s["P_rep"][0, 0] > 2.0 * P[0, 0] and s["P_rep"][3, 3] > 2.0 * P[3, 3]


def test_reported_magnetic_noise_is_the_longer_inflation(rng):
    """The reported magnetic noise rescaled from the gain's equals mag_R with the reported
    inflation (field error and calibration-matrix parts; the white noise not inflated)."""
    from sahrs.estimator.magnetic import mag_R, reinflate_R

    prm = _params()
    A = rng.normal(size=(9, 9))
    cal = state.new_cal(A @ A.T * 1e-6, np.array([100.0, 100.0, 100.0]))[0]
    b = np.array([18000.0, -3000.0, 45000.0])
    C = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R_gain, R_rep, R_want = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    mag_R(prm, cal, b, C, 50.0, R_gain)
    mag_R(prm, cal, b, C, 300.0, R_want)
    reinflate_R(prm, R_gain, 6.0, R_rep)
    np.testing.assert_allclose(R_rep, R_want, rtol=1e-10, atol=1e-6)
    assert R_want[0, 0] > 5.0 * R_gain[0, 0]


def test_a_broken_reported_covariance_is_a_divergence():
    st = state.new_state()
    s = st[0]
    s["init"] = 1.0
    s["P"] = np.eye(state.NX) * 1e-6
    s["P_rep"] = np.eye(state.NX) * 1e-6
    cal = state.new_cal(gyro_prior=np.zeros(3), gyro_var=np.full(3, 1e-4))[0]
    assert supervisor.healthy(s, _params(), cal)
    s["P_rep"][4, 4] = np.nan
    assert not supervisor.healthy(s, _params(), cal)
    assert supervisor.healthy(s, _params(Settings(**OFF)), cal)  # off: P_rep is not used
