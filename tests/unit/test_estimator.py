"""The 9-state EKF (paper §3) on short simulated flights: behaviour, robustness, API."""

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import deg

from sahrs.data import SensorData
from sahrs.estimator import (
    ATT,
    GYRO_BIAS,
    MAG_BIAS,
    MEASUREMENTS,
    Estimator,
    Settings,
    Status,
    run_batch,
)
from sahrs.rotation import wrap_pi

SRC = Path(__file__).resolve().parents[2] / "src" / "sahrs"


@pytest.fixture(scope="module")
def tour():
    from sahrs.bench.simulate import simulate

    return simulate("tour", 11, duration_s=300.0)


def errors(est, truth, start_s=120.0):
    m = est.time_s >= est.time_s[0] + start_s
    return (
        np.degrees(wrap_pi(est.roll - truth.roll))[m],
        np.degrees(wrap_pi(est.pitch - truth.pitch))[m],
        np.degrees(wrap_pi(est.heading - truth.heading))[m],
    )


def test_interface_constants():
    assert MEASUREMENTS == ("mag", "pitch", "roll")
    assert {s.name: s.value for s in Status} == {
        "USED": 0, "NO_SAMPLE": 1, "CONDITIONS": 2, "CHI2": 3, "DISTURBANCE": 4, "INVALID": 5, "ALIGNING": 6,
    }  # fmt: skip
    assert (ATT, GYRO_BIAS, MAG_BIAS) == (slice(0, 3), slice(3, 6), slice(6, 9))


def test_settings_param_layout_and_validation():
    from sahrs.estimator.settings import PARAM_DTYPE, PARAM_NAMES

    p = Settings().to_params()
    assert p.shape == (len(PARAM_NAMES),)
    prm = p.view(PARAM_DTYPE)[0]
    assert prm["chi2_mag"] == Settings().chi2_mag
    assert prm["init_iterations"] == Settings().init_iterations
    assert prm["alpha_max"] == np.radians(Settings().alpha_max_deg)
    with pytest.raises(ValueError, match="block_s"):
        Settings(block_s=0.0)
    with pytest.raises(ValueError, match="gyro_sampling"):
        Settings(gyro_sampling="sometimes")
    with pytest.raises(ValueError, match="chi2_mag"):
        Settings(chi2_mag=float("nan"))


def test_tour_accuracy_and_outputs(tour):
    est = run_batch(tour.sensors)
    n = len(tour)
    assert len(est) == n and est.C_bn.shape == (n, 3, 3) and est.status.shape == (n, 3)
    assert est.status.dtype == np.int8 and est.aligned.dtype == bool
    assert est.aligned[-1] and est.time_s[np.argmax(est.aligned)] < 10.0
    er, ep, eh = errors(est, tour.truth)
    calm = tour.truth.segment[est.time_s >= 120.0] == "calm"
    before_roll = calm & (est.time_s[est.time_s >= 120.0] < 200.0)
    assert np.sqrt(np.mean(er[before_roll] ** 2)) < 0.6 and np.sqrt(np.mean(ep[before_roll] ** 2)) < 0.6
    assert np.sqrt(np.mean(eh[before_roll] ** 2)) < 2.5
    # the 360 deg aileron roll (1 % gyro scale factor: ~3.6 deg) stays bounded
    assert np.max(np.abs(er)) < 5.0 and np.max(np.abs(ep)) < 3.0
    # sigma is finite and positive once aligned; the bias estimate approaches the truth
    a = est.aligned
    assert np.all(est.roll_sigma[a] > 0) and np.all(np.isfinite(est.heading_sigma[a]))
    bias_err = np.degrees(est.gyro_bias_b[-1] - tour.truth.gyro_bias_b[-1])
    assert np.all(np.abs(bias_err) < 0.3)
    # every measurement group was used, and NIS only where formed
    for g in range(3):
        assert np.mean(est.status[a, g] == Status.USED) > 0.2
    assert np.all(np.isnan(est.nis[est.status[:, 0] == Status.NO_SAMPLE, 0]))
    # magnetic heading = true heading - declination (about +4 deg at 58N 15E in 2026)
    decl = np.degrees(wrap_pi(est.heading - est.mag_heading))[a]
    assert np.all((decl > 2) & (decl < 8))


def test_streaming_identical_to_batch(tour):
    s = tour.sensors
    k = 1500
    short = SensorData(**{f.name: (getattr(s, f.name)[:k] if getattr(s, f.name) is not None else None)
                          for f in dataclasses.fields(s)})
    batch = run_batch(short)
    est = Estimator()
    for i in range(k):
        fe = est.step(
            short.time_s[i], short.gyro_b[i], short.mag_b_nT[i], short.tas_m_s[i], short.alpha[i],
            short.beta[i], short.baro_alt_m[i], short.baro_alt_rate_m_s[i], short.load_factor_b[i],
            short.lat[i], short.lon[i], short.decimal_year[i],
        )  # fmt: skip
        for name in ("roll", "pitch", "heading", "mag_heading", "roll_sigma", "pitch_sigma", "heading_sigma"):
            a, b = getattr(fe, name), getattr(batch, name)[i]
            assert (a == b) or (np.isnan(a) and np.isnan(b)), (name, i)
        assert np.array_equal(fe.status, batch.status[i])
        assert np.array_equal(fe.gyro_bias_b, batch.gyro_bias_b[i], equal_nan=True)
        assert np.array_equal(fe.C_bn, batch.C_bn[i], equal_nan=True)
        assert np.array_equal(fe.nis, batch.nis[i], equal_nan=True)
        assert np.array_equal(fe.air_data_bias, batch.air_data_bias[i], equal_nan=True)
        assert fe.aligned == batch.aligned[i]
    with pytest.raises(Exception, match="does not increase"):
        est.step(short.time_s[k - 1], short.gyro_b[k - 1])


def _with(s, **changes):
    return dataclasses.replace(s, **changes)


def test_gaps_nan_and_missing_sensors_never_crash(tour):
    s = tour.sensors
    n = len(s)
    gyro = s.gyro_b.copy()
    gyro[3000:3030] = np.nan  # one second without gyros
    tas = s.tas_m_s.copy()
    tas[4000:4600] = np.nan  # 20 s without air data
    mag = s.mag_b_nT.copy()
    mag[5000:5900, 1] = np.nan  # partial magnetic vector: invalid
    est = run_batch(_with(s, gyro_b=gyro, tas_m_s=tas, mag_b_nT=mag))
    assert np.all(np.isfinite(est.roll[est.aligned]))
    gap = est.status[4010:4590, 1]
    # no sample, except the frame that closes the block begun before the gap (used with the
    # samples it had, or too few of the samples the air-data rate would have given)
    assert np.count_nonzero(gap != Status.NO_SAMPLE) <= 1
    assert np.all((gap == Status.NO_SAMPLE) | (gap == Status.CONDITIONS) | (gap == Status.USED))
    assert np.all(est.status[5000:5900, 0] == Status.NO_SAMPLE)
    er, ep, eh = errors(est, tour.truth)
    assert np.max(np.abs(er)) < 5 and np.max(np.abs(ep)) < 5
    # no magnetic detector at all: roll and pitch aligned from air data, heading unknown
    # (infinite sigma), the pitch and roll blocks reported as used
    est2 = run_batch(_with(s, mag_b_nT=np.full((n, 3), np.nan)))
    k2 = np.argmax(est2.aligned)
    assert est2.aligned[-1] and est2.time_s[k2] < 15.0 and np.all(est2.aligned[k2:])
    assert np.all(est2.status[k2:, 0] == Status.NO_SAMPLE)
    assert np.mean(est2.status[k2:, 1] == Status.USED) > 0.2 and np.mean(est2.status[k2:, 2] == Status.USED) > 0.2
    assert np.all(np.isinf(est2.heading_sigma[k2:])) and np.all(np.isfinite(est2.roll_sigma[k2:]))
    er2, ep2, _ = errors(est2, tour.truth)
    # without the magnetic vector the yaw-rate bias (which the
    # load-factor roll needs) is observable only through the turns, and the tour's 360 deg
    # aileron roll (1 % scale factor) leaves a roll error the air data remove slowly
    assert np.sqrt(np.mean(er2**2)) < 4.0 and np.sqrt(np.mean(ep2**2)) < 1.0
    # no position: the magnetic group is INVALID (no reference field), nothing crashes
    est3 = run_batch(_with(s, lat=np.full(n, np.nan)))
    assert np.isfinite(est3.roll[-1])
    # only gyros
    nan = np.full(n, np.nan)
    est4 = run_batch(_with(s, mag_b_nT=np.full((n, 3), np.nan), tas_m_s=nan, alpha=nan, beta=nan,
                           load_factor_b=np.full((n, 3), np.nan)))
    assert np.all(np.isnan(est4.roll)) and not est4.aligned.any()


def test_no_alpha_beta_runs_on_what_it_can_form(tour):
    """Real logs without vanes: tilt from the load factor, then the magnetic vector only."""
    s = tour.sensors
    n = len(s)
    nan = np.full(n, np.nan)
    est = run_batch(_with(s, alpha=nan, beta=nan))
    assert np.all(est.status[:, 1:] >= Status.NO_SAMPLE)  # pitch and roll never used
    k = np.flatnonzero(np.isfinite(est.roll))[0]
    assert 19.0 <= est.time_s[k] <= 25.0  # init_fallback_s after the start
    assert est.aligned[-1] and np.all(np.isfinite(est.heading[k:]))
    eh = np.degrees(wrap_pi(est.heading - tour.truth.heading))[k + 300 : k + 1500]
    assert np.max(np.abs(eh)) < 15.0


def test_magnetic_disturbance_rejected(tour):
    from sahrs.rotation import dcm_from_rotvec

    s = tour.sensors
    mag = s.mag_b_nT.copy()
    mag[6000:6300] *= 1.2  # 10 s of a strength disturbance (+20 %)
    rot = dcm_from_rotvec([0.0, 0.25, 0.0])  # 5 s of a 14 deg direction (dip) disturbance
    mag[7000:7150] = mag[7000:7150] @ rot.T
    est = run_batch(_with(s, mag_b_nT=mag))
    for a, b in ((6000, 6300), (7000, 7150)):
        has = np.isfinite(mag[a:b, 0])
        assert np.mean(est.status[a:b, 0][has] == Status.DISTURBANCE) > 0.9, (a, b)
    er, ep, eh = errors(est, tour.truth)
    ref = errors(run_batch(s), tour.truth)
    # the 15 s without the magnetic vector cost a little heading on this maneuvering flight,
    # not degrees
    assert np.sqrt(np.mean(eh**2)) < np.sqrt(np.mean(ref[2] ** 2)) + 0.3


def test_bad_input_errors(tour):
    from sahrs.errors import InputError

    s = tour.sensors
    t = s.time_s.copy()
    t[10] = t[9]
    with pytest.raises(InputError, match="strictly increasing at row 10"):
        run_batch(_with(s, time_s=t))
    with pytest.raises(InputError, match="shape"):
        run_batch(_with(s, alpha=s.alpha[:-1]))
    with pytest.raises(TypeError, match="record.sensors"):
        run_batch(tour)


def test_estimator_never_reads_ins():
    """Structural independence: SensorData has no INS field, and no estimator module
    mentions InsData, the ins attribute of a record or an ins_* column."""
    names = {f.name for f in dataclasses.fields(SensorData)}
    assert not any("ins" in n.split("_") for n in names)
    files = list((SRC / "estimator").glob("*.py")) + [SRC / "propagation.py"]
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Name):
                assert node.id != "InsData", path
            if isinstance(node, ast.Attribute):
                assert node.attr not in ("ins", "InsData"), path
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                assert not node.value.startswith("ins_"), path
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                mod = getattr(node, "module", None) or ""
                assert not any("InsData" == a.name for a in node.names), path
                assert not mod.startswith("sahrs.io"), path


def test_calibration_is_applied(tour):
    from sahrs.calibration.model import Calibration, params_from_matrix

    s = tour.sensors
    # corrupt the detector with a hard-iron offset; the matching calibration removes it
    off = np.array([2500.0, -1800.0, 900.0])
    bad = _with(s, mag_b_nT=s.mag_b_nT + off)
    cal = Calibration(params_from_matrix(off, np.zeros((3, 3))), np.diag(np.r_[np.full(3, 20.0**2), np.full(9, 1e-6)]))
    good = run_batch(bad, cal)
    ref = run_batch(s)
    _, _, eh_good = errors(good, tour.truth)
    _, _, eh_ref = errors(ref, tour.truth)
    assert abs(np.sqrt(np.mean(eh_good**2)) - np.sqrt(np.mean(eh_ref**2))) < 0.3


def test_docstring_examples_run():
    import doctest

    import sahrs.estimator.driver
    import sahrs.propagation

    for mod in (sahrs.estimator.driver, sahrs.propagation):
        result = doctest.testmod(mod)
        assert result.failed == 0, mod.__name__


def test_slow_air_data_fills_blocks(tour):
    """5 Hz air data at 30 Hz frames: blocks count samples against the sensor's rate."""
    s = tour.sensors
    keep = np.zeros(len(s), dtype=bool)
    keep[np.flatnonzero(np.isfinite(s.tas_m_s))[::3]] = True  # every third sample of 15 Hz
    nan_unless = {name: np.where(keep, getattr(s, name), np.nan)
                  for name in ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s")}  # fmt: skip
    est = run_batch(_with(s, **nan_unless))
    assert est.aligned[-1] and est.time_s[np.argmax(est.aligned)] < 15.0
    a = est.aligned
    closed = np.isfinite(est.nis[:, 1:]) & a[:, None]
    assert closed[:, 0].sum() > 100 and closed[:, 1].sum() > 50  # block updates formed (2 s each)
    er, ep, eh = errors(est, tour.truth)  # the tour has a 360 deg roll
    assert np.sqrt(np.mean(er**2)) < 2.0 and np.sqrt(np.mean(ep**2)) < 1.0


def test_paper_nine_states_option(tour):
    """Zero prior sigma on the air-data error states: the paper's nine-state filter."""
    nine = Settings(alpha_bias_sigma_deg=0.0, beta_bias_sigma_deg=0.0, ny_bias_sigma_g=0.0, roll_scale_sigma=0.0)
    est = run_batch(tour.sensors, settings=nine)
    er, ep, eh = errors(est, tour.truth)
    assert est.aligned[-1] and np.sqrt(np.mean(er**2)) < 1.5 and np.sqrt(np.mean(ep**2)) < 1.0
    from sahrs.estimator import AIR_BIAS, N_PAPER_STATES, N_STATES

    assert (AIR_BIAS.start, AIR_BIAS.stop, N_PAPER_STATES) == (9, N_STATES, 9)
    e = Estimator(nine)
    for i in range(600):
        e.step(tour.sensors.time_s[i], tour.sensors.gyro_b[i], tour.sensors.mag_b_nT[i], tour.sensors.tas_m_s[i],
               tour.sensors.alpha[i], tour.sensors.beta[i], tour.sensors.baro_alt_m[i],
               tour.sensors.baro_alt_rate_m_s[i], tour.sensors.load_factor_b[i], tour.sensors.lat[i],
               tour.sensors.lon[i], tour.sensors.decimal_year[i])  # fmt: skip
    P = e._state[0]["P"]
    assert np.all(P[AIR_BIAS, :] == 0.0) and np.all(e._state[0]["air_bias"] == 0.0)


def test_magnetic_R_uses_the_full_calibration_covariance(rng):
    """R's calibration part is C J cov(M) J^T C^T, J from finite differences of Calibration.apply."""
    from sahrs.calibration.model import Calibration
    from sahrs.estimator import driver, magnetic
    from sahrs.rotation import dcm_from_euler

    A = rng.normal(size=(12, 12)) * 1e-3
    cov = A @ A.T + np.diag(np.r_[np.full(3, 30.0**2), np.full(9, 1e-6)])
    params = rng.normal(size=12) * np.r_[np.full(3, 100.0), np.full(9, 1e-3)]
    cal = Calibration(params, cov)
    b = np.array([15000.0, -3000.0, 48000.0])
    C = dcm_from_euler(0.3, -0.2, 2.0)
    J = np.zeros((3, 12))
    for q in range(12):
        e = np.zeros(12)
        e[q] = 1e-6
        J[:, q] = (Calibration(params + e, cov).apply(b) - Calibration(params - e, cov).apply(b)) / 2e-6
    s = Settings()
    infl = 7.0
    expect = (s.mag_noise_nT**2 + s.field_error_nT**2 * infl) * np.eye(3)
    expect += C @ J[:, 3:] @ cov[3:, 3:] @ J[:, 3:].T @ C.T * infl
    R = np.zeros((3, 3))
    magnetic.mag_R(driver._params(s)[0], driver._cal_record(cal, s)[0], b, C, infl, R)
    assert np.allclose(R, expect, rtol=1e-6, atol=1e-3)



def _block_state(blk, inputs, n=30.0, t=100.0):
    """A state whose block ``blk`` looks finished: ``n`` samples over 2 s of the mean
    ``inputs`` (tas alpha beta hdot ny nz p q r), 15 Hz air data."""
    from sahrs.estimator import state

    S = state.new_state()
    st = S[0]
    st["blk_t0"][blk], st["blk_frames"][blk], st["blk_n"][blk], st["blk_st"][blk] = t - 2.0, 60.0, n, n * (t - 1.0)
    st["blk_in"][blk] = np.asarray(inputs) * n
    st["air_dt"] = 1.0 / 15.0
    return S


def _finish(settings, blk, S, C, P, t=100.0):
    """``blocks.finish_block`` on state S with attitude C and covariance P; (status, work)."""
    from sahrs.estimator import blocks, driver, state

    S[0]["C"] = C
    S[0]["P"] = P
    W = state.new_work()
    res, _ = blocks.finish_block(blk, S[0], W[0], driver._params(settings)[0], t, True)
    return res, W[0]


def _block_R(settings, hdd2, adot2, blk=0):
    """R of one averaging block (``blocks.finish_block``) in level flight at 200 m/s with the
    mean squares ``hdd2`` of the vertical acceleration and ``adot2`` of the alpha rate."""
    from sahrs.estimator import N_STATES

    n = 30.0
    S = _block_state(blk, (200.0, 0.05, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), n)
    S[0]["blk_hdd2"][blk], S[0]["blk_ad2"][blk] = hdd2 * n, adot2 * n
    _, wk = _finish(settings, blk, S, np.eye(3), np.diag(np.full(N_STATES, 1e-4)))
    return wk["R1"][0, 0]


def test_maneuver_lag_terms_of_the_block_noise():
    """Maneuver block-noise terms (docs/estimator.md section 3; switched off and on here): the pitch
    block gets ``(hdot_lag * hddot / |V|)^2`` and both blocks ``(vane_lag * alpha rate *
    d h/d alpha)^2``, inflated by ``air_data_error_time_s / block_s`` like the systematic
    part; nothing when the settings are 0 or the flight is steady."""
    off, on = Settings(hdot_lag_s=0.0, vane_lag_s=0.0), Settings(hdot_lag_s=0.5, vane_lag_s=0.05)
    infl = on.air_data_error_time_s / on.block_s
    base = _block_R(off, 0.0, 0.0)
    assert base > 0 and _block_R(off, 25.0, 0.01) == base and _block_R(on, 0.0, 0.0) == base
    # pitch: 5 m/s^2 rms vertical acceleration at 200 m/s, level: + (0.5 * 5 / 200)^2 * infl
    assert _block_R(on, 25.0, 0.0) - base == pytest.approx((0.5 * 5.0 / 200.0) ** 2 * infl, rel=1e-9)
    # vane lag: 0.1 rad/s alpha rate, d theta_m / d alpha ~ 1 at wings level (alpha 0.05 rad)
    d = _block_R(on, 0.0, 0.01) - base
    assert d == pytest.approx((0.05 * 0.1) ** 2 * infl, rel=0.01)
    # the roll block has no altitude-rate term
    assert _block_R(on, 25.0, 0.0, blk=1) == _block_R(off, 25.0, 0.0, blk=1)


def _roll_block(beta_mean, beta_spread, n=30.0, t=100.0):
    """A finished-looking roll block in a steady 30 deg turn at 200 m/s (block sums)."""
    r = 9.80665 * np.tan(np.radians(30.0)) / 200.0 * np.cos(np.radians(30.0))
    inputs = (200.0, 0.05, beta_mean, 0.0, 0.0, 1.0 / np.cos(np.radians(30.0)), 0.0, r * np.tan(np.radians(30.0)), r)
    S = _block_state(1, inputs, n, t)
    st = S[0]
    st["blk_beta2"][1] = n * (beta_mean**2 + beta_spread**2)
    st["blk_sd"][1] = n * np.radians(0.3)  # roll innovation 0.3 deg
    st["blk_sd2"][1] = n * np.radians(0.3) ** 2
    st["air_bias"][1] = np.radians(0.1)  # current beta-bias estimate
    return S


def _finish_roll_block(settings, S, P):
    """The roll block's update: (status, error state x, covariance P after it)."""
    from sahrs.rotation import dcm_from_euler

    res, wk = _finish(settings, 1, S, dcm_from_euler(np.radians(30.0), np.radians(2.0), 1.0), P)
    return res, wk["x"].copy(), S[0]["P"].copy()


def test_coordinated_sideslip_measures_the_vane_bias():
    """docs/estimator.md section 3a: after a roll block's update, the block's mean vane reading
    updates the beta-bias state (true sideslip ~0 in coordinated flight): exactly the
    Kalman update with ``H = e(AIR_BIAS[1])``, ``y = beta_mean - b_hat - x``, ``R =
    sigma_c^2 infl + spread_gain var / n``; nothing with ``coordinated_beta_sigma_deg=0``."""
    from sahrs.estimator import AIR_BIAS, N_STATES
    from sahrs.kalman import correct

    on = Settings(coordinated_beta_sigma_deg=0.2)
    off = on.replace(coordinated_beta_sigma_deg=0.0)
    beta, spread, n = np.radians(0.6), np.radians(0.3), 30.0
    P0 = np.diag(np.full(N_STATES, 1e-4))
    res, x_off, P_off = _finish_roll_block(off, _roll_block(beta, spread, n), P0)
    assert res == Status.USED  # roll block used
    res, x_on, P_on = _finish_roll_block(on, _roll_block(beta, spread, n), P0)
    assert res == Status.USED
    # expected: the roll update (as with the option off), then the sideslip update
    H = np.zeros((1, N_STATES))
    H[0, AIR_BIAS.start + 1] = 1.0
    infl = on.air_data_error_time_s / on.block_s
    var_b = (n * (beta**2 + spread**2) - n * beta**2) / (n - 1.0)
    R = np.array([[np.radians(on.coordinated_beta_sigma_deg) ** 2 * infl + on.block_spread_gain * var_b / n]])
    y = np.array([beta - np.radians(0.1) - x_off[AIR_BIAS.start + 1]])
    x_exp, P_exp = x_off.copy(), P_off.copy()
    correct(x_exp, P_exp, y, H, R, np.inf)
    assert np.allclose(x_on, x_exp, atol=1e-12) and np.allclose(P_on, P_exp, atol=1e-15)
    assert x_on[AIR_BIAS.start + 1] > x_off[AIR_BIAS.start + 1] + np.radians(0.05)  # towards the 0.6 deg reading


def test_vane_bias_learned_in_flight(tour):
    """On a flight (kinematic tour: zero true sideslip) the beta-bias state converges to the
    simulated vane bias with the coordinated-flight measurement, much better than without."""
    true_b = np.radians(tour.meta["drawn"]["beta_bias_deg"])
    s = tour.sensors
    err = {}
    for sig in (0.2, 0.0):
        e = Estimator(Settings(coordinated_beta_sigma_deg=sig))
        for i in range(s.time_s.size):
            e.step(s.time_s[i], s.gyro_b[i], s.mag_b_nT[i], s.tas_m_s[i], s.alpha[i], s.beta[i], s.baro_alt_m[i],
                   s.baro_alt_rate_m_s[i], s.load_factor_b[i], s.lat[i], s.lon[i], s.decimal_year[i])  # fmt: skip
        err[sig] = abs(e._state[0]["air_bias"][1] - true_b)
    assert err[0.2] < np.radians(0.05), np.degrees(err[0.2])
    # the output reports the same state (Estimates.air_data_bias[:, 1], rad)
    assert run_batch(s).air_data_bias[-1, 1] == pytest.approx(true_b, abs=np.radians(0.05))
    assert err[0.2] < 0.5 * err[0.0], (np.degrees(err[0.2]), np.degrees(err[0.0]))


def test_calibration_matrix_noise_is_conditional_on_the_bias():
    """The matrix error aliased with the bias (the bias states absorb it) is not counted
    again as reading noise: with bias_z and M_zz perfectly anti-correlated the M_zz
    variance left for the noise is zero, an uncorrelated entry keeps its variance."""
    from sahrs.calibration import Calibration
    cov = np.diag(np.r_[np.full(3, 100.0**2), np.full(9, 0.002**2)])
    zz = 3 + 2  # x6 = M[2, 2]
    cov[2, zz] = cov[zz, 2] = -100.0 * 0.002  # correlation -1
    mcov, bias_var = Calibration(np.zeros(12), cov).matrix_covariance_given_bias()
    assert abs(mcov[8, 8]) < 1e-12  # M[2, 2], row-major index 8
    assert mcov[0, 0] == pytest.approx(0.002**2)  # M[0, 0] untouched
    assert np.allclose(bias_var, 100.0**2)  # the bias prior keeps it


@pytest.mark.parametrize("scenario", ["tour", "turn"])
def test_magnetic_step_is_coasted_through(scenario):
    """A 3000 nT step along body x for 60 s (kinematic flights). With the per-sample
    magnetic gate the stepped samples are held out until the innovation steps back and
    the heading coasts on the gyros; with the default gate (the gain's inflated R) the
    step passes and pulls the SAHRS ~10 deg off; with the per-sample gate but no step
    hold (``mag_step_nT = 0``) the run re-opens after 10 s and is pulled off too."""
    from conftest import simulated_flight

    from sahrs.bench.faults import Fault, apply_faults
    from sahrs.estimator import Settings

    rec = simulated_flight(scenario, 3, duration_s=400.0)
    faulty = apply_faults(rec, [Fault("mag_disturbance", 250.0, 60.0, axis="x", size=3000.0)])
    t = rec.sensors.time_s
    w = (t >= 250.0) & (t <= 370.0)

    def worst(sensors, settings=None):
        est = run_batch(sensors, settings=settings)
        return np.nanmax(np.abs(wrap_pi(est.heading - rec.truth.heading))[w]), est

    clean, _ = worst(rec.sensors)
    held, est = worst(faulty.sensors, Settings(mag_gate="per-sample"))
    pulled, est_default = worst(faulty.sensors)
    no_hold, _ = worst(faulty.sensors, Settings(mag_gate="per-sample", mag_step_nT=0.0))
    during = w & (t < 310.0) & np.isfinite(faulty.sensors.mag_b_nT[:, 0])
    assert np.all(est.status[during, 0] == Status.CHI2)  # held out, every stepped sample
    assert held <= clean + 1.5 * deg, (held / deg, clean / deg)
    assert np.all(est_default.status[during, 0] == Status.USED)  # the default gate lets it through
    assert pulled >= 5.0 * deg and no_hold >= 5.0 * deg, (pulled / deg, no_hold / deg)


def test_default_magnetic_gate_is_the_gains_covariance():
    """mag_gate "inflated" (default) gates on the gain's R: the per-sample machinery
    (step hold, widening) stays out of it."""
    from sahrs.estimator import Settings

    assert Settings().mag_gate == "inflated"
    with pytest.raises(ValueError, match="mag_gate"):
        Settings(mag_gate="bogus")


def test_docs_settings_list_is_the_table():
    from sahrs.estimator.settings import settings_markdown

    text = (SRC.parents[1] / "docs" / "estimator.md").read_text(encoding="utf-8")
    listed = text.split("<!-- settings:begin -->\n")[1].split("<!-- settings:end -->")[0]
    assert listed == settings_markdown(), "regenerate with python -m sahrs.estimator.settings"


def test_angles_in_degrees_as_the_files_carry_them():
    from sahrs.estimator import Estimates, FrameEstimate

    v3, n = np.zeros(3), 2
    f = FrameEstimate(0.0, np.pi / 6, -np.pi / 4, -np.pi / 2, 0.0, 0.0, 0.0, 0.0, np.eye(3), v3, v3, True,
                      np.zeros(3, np.int8), v3, np.zeros(4))  # fmt: skip
    assert (f.roll_deg, f.pitch_deg, f.heading_deg) == pytest.approx((30.0, -45.0, 270.0))
    z = np.zeros(n)
    e = Estimates(z, z + np.pi / 6, z, np.array([-np.pi / 2, 0.1]), z, z, z, z, np.zeros((n, 3, 3)),
                  np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n, bool), np.zeros((n, 3), np.int8),
                  np.zeros((n, 3)), np.zeros((n, 4)))  # fmt: skip
    assert e.heading_deg == pytest.approx([270.0, np.degrees(0.1)]) and e.roll_deg == pytest.approx([30.0, 30.0])


def test_padded_before_holds_no_estimate_before_the_switch_on():
    from sahrs.bench import simulate
    from sahrs.estimator import Status, run_batch

    rec = simulate("level", 3, duration_s=30.0)
    est = run_batch(rec.sensors)
    longer = np.r_[rec.sensors.time_s[0] - np.arange(5, 0, -1) / 30.0, rec.sensors.time_s]
    p = est.padded_before(longer)
    assert len(p) == len(est) + 5 and np.array_equal(p.time_s, longer)
    assert np.isnan(p.roll[:5]).all() and not p.aligned[:5].any() and (p.status[:5] == Status.ALIGNING).all()
    assert np.array_equal(p.roll[5:], est.roll, equal_nan=True) and np.array_equal(p.C_bn[5:], est.C_bn, equal_nan=True)
    with pytest.raises(ValueError, match="must end with"):
        est.padded_before(longer[:-1])
