"""The integrity supervisor (sahrs.estimator.supervisor): gaps, time jumps, divergence, NIS widening."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sahrs.estimator import Estimator, Integrity, Settings, run_batch, state, supervisor
from sahrs.estimator.settings import PARAM_DTYPE
from sahrs.rotation import wrap_pi

AXES = ("roll", "pitch", "heading")


@pytest.fixture(scope="module")
def tour():
    from sahrs.bench.simulate import simulate

    return simulate("tour", 11, duration_s=300.0)


def _rows(s, keep):
    """The rows ``keep`` of a SensorData or TruthData."""
    return type(s)(**{f.name: (getattr(s, f.name)[keep] if getattr(s, f.name) is not None else None)
                         for f in dataclasses.fields(s)})  # fmt: skip


def _z(est, truth, axis):
    """|error| / sigma per frame (0 where the sigma is infinite)."""
    err = np.abs(wrap_pi(getattr(est, axis) - getattr(truth, axis)))
    with np.errstate(invalid="ignore", divide="ignore"):
        return err / getattr(est, axis + "_sigma")


def _params(settings=None):
    return (settings or Settings()).to_params().view(PARAM_DTYPE)[0]


def _running_state():
    st = state.new_state()
    s = st[0]
    s["init"] = 1.0
    s["started"] = 1.0
    P = np.zeros((state.NX, state.NX))
    P[:3, :3] = np.diag([1e-5, 2e-5, 3e-5])
    P[3:6, 3:6] = np.diag([1e-8, 2e-8, 4e-8])
    P[0, 3] = P[3, 0] = 1e-7
    P[6:9, 6:9] = np.eye(3) * 100.0
    s["P"] = P
    s["bias"] = [0.01, -0.02, 0.003]
    return st


def test_gap_grows_the_covariance_by_the_elapsed_time():
    """A gap of dt with the rate unknown (held-rate sigma r): P_aa + dt (P_ab + P_ba)
    + dt^2 P_bb + r^2 dt^2 + q_g dt + q_b dt^3 / 3, per axis (level attitude)."""
    settings = Settings()
    prm = _params(settings)
    st, wk = _running_state(), state.new_work()
    P0 = st[0]["P"].copy()
    dt = 1.2
    assert dt > settings.gap_coast_s
    coasted = supervisor.coast_gap(st[0], wk[0], prm, 100.0, dt)
    assert coasted
    r2 = np.radians(settings.gyro_gap_rate_deg_s) ** 2
    qg = np.radians(settings.gyro_noise_deg_s_rthz) ** 2
    qb = np.radians(settings.gyro_bias_walk_deg_s_rts) ** 2
    for i in range(3):
        want = P0[i, i] + 2 * dt * P0[i, 3 + i] + dt**2 * P0[3 + i, 3 + i] + r2 * dt**2 + qg * dt + qb * dt**3 / 3
        assert st[0]["P"][i, i] == pytest.approx(want, rel=1e-12)
        assert st[0]["P"][3 + i, 3 + i] == pytest.approx(P0[3 + i, 3 + i] + qb * dt, rel=1e-12)
    assert st[0]["fflags"] == Integrity.COAST
    assert st[0]["init"] == 1.0


def test_gap_beyond_what_an_alignment_gives_realigns_keeping_the_biases():
    settings = Settings()
    prm = _params(settings)
    st, wk = _running_state(), state.new_work()
    bias = st[0]["bias"].copy()
    # the held-rate sigma alone passes the alignment's tilt sigma after init_tilt / gap_rate
    dt = 1.5 * settings.init_tilt_sigma_deg / settings.gyro_gap_rate_deg_s
    assert not supervisor.coast_gap(st[0], wk[0], prm, 100.0, dt)
    s = st[0]
    assert (s["init"], s["coast"], s["keep"]) == (0.0, 1.0, 1.0)
    assert np.array_equal(s["keep_x"][:3], bias)
    assert int(s["flags"]) == Integrity.REALIGN_GAP
    assert int(s["fflags"]) == Integrity.COAST | Integrity.REALIGN_GAP


def _short_hole(s, start_s, length_s):
    t = s.time_s - s.time_s[0]
    return _rows(s, ~((t >= start_s) & (t < start_s + length_s)))


def test_short_hole_coasts_and_stays_within_three_sigma(tour):
    s = _short_hole(tour.sensors, 200.0, 1.0)
    est = run_batch(s)
    k = int(np.flatnonzero(np.diff(est.time_s) > 0.5)[0]) + 1
    assert est.integrity[k] & Integrity.COAST
    assert not est.integrity[k] & Integrity.REALIGN_GAP
    assert est.aligned[k] and est.roll_sigma[k] > est.roll_sigma[k - 1]
    truth = _rows(tour.truth, np.isin(tour.sensors.time_s, s.time_s))
    for a in AXES:
        assert np.nanmax(_z(est, truth, a)[k : k + 300]) <= 3.0, a


@pytest.mark.parametrize("jump_s", [300.0, 1e9])
def test_clock_jump_of_any_size_ends_realigns_and_is_flagged(tour, jump_s):
    """The time column jumps (no data lost): one bounded step, a re-alignment with the kept
    bias, the held attitude with infinite sigma meanwhile, no NaN, calm accuracy after."""
    s = tour.sensors
    t = s.time_s.copy()
    k = int(np.searchsorted(t - t[0], 200.0))
    t[k:] += jump_s
    est = run_batch(dataclasses.replace(s, time_s=t))
    base = run_batch(s)
    assert est.integrity[k] & Integrity.COAST and est.integrity[k] & Integrity.REALIGN_GAP
    assert np.isinf(est.roll_sigma[k])
    first = int(np.argmax(np.isfinite(est.roll)))
    for a in AXES:
        assert np.all(np.isfinite(getattr(est, a)[first:])), a
    back = k + int(np.argmax(est.aligned[k:]))
    assert back - k < 30 * 20  # aligned again within 20 s of calm flight
    for a in AXES:  # within 3 sigma from the jump on; from 60 s after it as good as without it
        assert np.nanmax(_z(est, tour.truth, a)[k:]) <= 3.0, a
        err, err0 = (np.degrees(np.abs(wrap_pi(getattr(e, a) - getattr(tour.truth, a))))[k + 30 * 60 :]
                     for e in (est, base))  # fmt: skip
        assert err.max() <= 1.1 * err0.max() + 0.1, a


def test_long_hole_realigns_no_nan_within_three_sigma(tour):
    s = _short_hole(tour.sensors, 150.0, 60.0)
    est = run_batch(s)
    truth = _rows(tour.truth, np.isin(tour.sensors.time_s, s.time_s))
    k = int(np.flatnonzero(np.diff(est.time_s) > 0.5)[0]) + 1
    assert est.integrity[k] & Integrity.REALIGN_GAP
    first = int(np.argmax(np.isfinite(est.roll)))
    assert np.all(np.isfinite(est.heading[first:]))
    for a in AXES:
        assert np.nanmax(_z(est, truth, a)[k : k + 300]) <= 3.0, a


def _stream(est, s, i):
    return est.step(s.time_s[i], s.gyro_b[i], s.mag_b_nT[i], s.tas_m_s[i], s.alpha[i], s.beta[i], s.baro_alt_m[i],
                    s.baro_alt_rate_m_s[i], s.load_factor_b[i], s.lat[i], s.lon[i], s.decimal_year[i])  # fmt: skip


@pytest.mark.parametrize("fault", ["nan covariance", "bias beyond bound", "air-data error beyond bound"])
def test_divergence_realigns_and_is_flagged(tour, fault):
    s = tour.sensors
    est = Estimator()
    k = 30 * 100
    for i in range(k):
        fe = _stream(est, s, i)
    assert fe.aligned
    st = est._state[0]
    if fault == "nan covariance":
        st["P"][4, 4] = np.nan
    elif fault == "bias beyond bound":
        st["bias"][2] = np.radians(1.1 * Settings().gyro_bias_max_deg_s)
    else:
        st["air_bias"][0] = np.radians(Settings().alpha_bias_sigma_deg) * 1.1 * Settings().air_bias_max_sigmas
    fe = _stream(est, s, k)
    assert fe.integrity & Integrity.DIVERGED
    assert not fe.aligned and np.isinf(fe.roll_sigma) and np.isfinite(fe.roll)
    out = [_stream(est, s, i) for i in range(k + 1, k + 30 * 60)]
    assert all(np.isfinite(o.roll) and np.isfinite(o.heading) for o in out)
    assert out[-1].aligned and out[-1].integrity == 0
    assert abs(np.degrees(wrap_pi(out[-1].roll - tour.truth.roll[k + 30 * 60 - 1]))) < 3.0 * np.degrees(
        out[-1].roll_sigma)


def test_nis_above_its_band_widens_the_reported_sigma():
    settings = Settings()
    prm = _params(settings)
    st = _running_state()
    P0 = st[0]["P"].copy()
    status = np.zeros(3)
    nis = np.array([np.nan, 4.0, np.nan])  # the pitch group: four times its expected NIS
    for _ in range(int(settings.nis_window) - 1):
        supervisor.nis_stage(st[0], prm, nis, status)
    assert st[0]["sig_infl"] == 1.0 and st[0]["fflags"] == 0
    supervisor.nis_stage(st[0], prm, nis, status)
    assert int(st[0]["fflags"]) == Integrity.WIDENED
    assert st[0]["sig_infl"] == pytest.approx(4.0)
    np.testing.assert_array_equal(st[0]["P"], P0)  # the filter's covariance is left alone


@pytest.mark.xfail(strict=True, reason="roll within 3 sigma on 86 % of frames (83 % without the widening), "
                   "not 99 %: a bias the state absorbs leaves the innovations consistent")
def test_biased_measurement_widened_sigma_covers_the_error(tour):
    """A magnetic detector biased by 2000 nT along body x (beyond the residual-bias prior):
    the magnetic group's fading NIS rises above its band, the reported sigma widens."""
    s = tour.sensors
    mag = s.mag_b_nT.copy()
    mag[:, 0] += 2000.0
    biased = dataclasses.replace(s, mag_b_nT=mag)
    est = run_batch(biased)
    base = run_batch(biased, settings=Settings(nis_window=0.0))
    m = est.time_s >= est.time_s[0] + 120.0
    assert np.any(est.integrity[m] & Integrity.WIDENED)
    share, share0 = (np.nanmean(_z(e, tour.truth, "roll")[m] <= 3.0) for e in (est, base))
    assert share > share0
    assert share >= 0.99


def test_consistent_nis_never_widens():
    settings = Settings()
    prm = _params(settings)
    st = _running_state()
    rng = np.random.default_rng(3)
    status = np.zeros(3)
    for _ in range(2000):
        nis = np.array([rng.chisquare(3), rng.chisquare(1), rng.chisquare(1)])
        supervisor.nis_stage(st[0], prm, nis, status)
        assert st[0]["fflags"] == 0 and st[0]["sig_infl"] == 1.0


def test_rate_dependent_process_noise_scale_factor_and_misalignment():
    """A rotation at omega about body x: axis x gains (scale sigma omega)^2 tau dt, the
    other axes (misalignment omega)^2 tau dt (besides the white noise), to first order."""
    from sahrs.estimator.errorstate import predict

    settings = Settings(gyro_misalignment_deg=0.3)
    prm = _params(settings)
    P = np.zeros((state.NX, state.NX))
    wk = state.new_work()
    w = np.array([1.0, 0.0, 0.0])
    dt = 1e-3
    predict(P, w, dt, prm, False, wk[0])
    tau = settings.gyro_scale_time_s
    qg = np.radians(settings.gyro_noise_deg_s_rthz) ** 2 * dt
    assert P[0, 0] == pytest.approx(qg + settings.gyro_scale_sigma**2 * tau * dt, rel=1e-3)
    for i in (1, 2):
        assert P[i, i] == pytest.approx(qg + np.radians(0.3) ** 2 * tau * dt, rel=1e-3)


def test_air_bias_estimate_far_outside_its_prior_is_dropped_to_the_prior():
    prm = _params()
    st = _running_state()
    s = st[0]
    sig = [np.radians(Settings().alpha_bias_sigma_deg), np.radians(Settings().beta_bias_sigma_deg),
           Settings().ny_bias_sigma_g, Settings().roll_scale_sigma]  # fmt: skip
    k = state.NX - state.N_AIR
    s["air_bias"] = [5.9 * sig[0], -5.9 * sig[1], 5.9 * sig[2], 20.0 * sig[3]]  # the roll scale is not checked
    s["P"][k:, k:] = np.eye(state.N_AIR) * 1e-10
    s["P"][0, k] = s["P"][k, 0] = 1e-9
    before = s["P"].copy()
    assert not supervisor.check_air_biases(s, prm)
    assert np.array_equal(s["P"], before)
    s["air_bias"][2] = -6.1 * sig[2]
    assert supervisor.check_air_biases(s, prm)
    assert np.all(s["air_bias"] == 0.0)
    np.testing.assert_allclose(np.diag(s["P"])[k:], np.square(sig), rtol=1e-12)
    assert np.all(s["P"][k:, :k] == 0.0) and np.all(s["P"][:k, k:] == 0.0)
    np.testing.assert_array_equal(s["P"][:k, :k], before[:k, :k])  # attitude, biases kept
    off = supervisor.check_air_biases
    s["air_bias"][0] = 100.0 * sig[0]
    assert not off(s, _params(Settings(air_bias_reset_sigmas=0.0)))


def test_air_bias_reset_keeps_the_attitude_and_is_flagged(tour):
    s = tour.sensors
    est = Estimator()
    k = 30 * 100
    for i in range(k):
        fe = _stream(est, s, i)
    assert fe.aligned
    st = est._state[0]
    C = st["C"].copy()
    st["air_bias"][0] = np.radians(Settings().alpha_bias_sigma_deg) * 1.1 * Settings().air_bias_reset_sigmas
    fe = _stream(est, s, k)
    assert fe.integrity & Integrity.AIR_RESET and not fe.integrity & Integrity.DIVERGED
    assert fe.aligned and np.isfinite(fe.roll_sigma)
    assert np.allclose(st["C"], C, atol=1e-3) and np.all(st["air_bias"] == 0.0)
    out = [_stream(est, s, i) for i in range(k + 1, k + 30 * 30)]
    assert not any(o.integrity & Integrity.AIR_RESET for o in out)
    for a in AXES:
        z = abs(np.degrees(wrap_pi(getattr(out[-1], a) - getattr(tour.truth, a)[k + 30 * 30 - 1])))
        assert z < 3.0 * np.degrees(getattr(out[-1], a + "_sigma")), a
