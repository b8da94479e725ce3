"""In-flight magnetic detector calibration (paper §5): Jacobian, filter, storage rule.

Synthetic flights here need only attitude, position, date and raw readings: the true
field is a fixed reference field plus a crustal anomaly varying along the track, the
detector follows the paper's error model exactly. ``synth_flight`` and ``synth_swing``
are imported by the other calibration tests.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import deg, nT

from sahrs.calibration import (
    N_PARAMS,
    Calibration,
    CalibrationSettings,
    calibrate_inflight,
    detector_faults,
    matrix_from_params,
    measurement_jacobian,
    params_from_matrix,
    plausibility_problems,
)
from sahrs.calibration import filter as kf
from sahrs.data import FlightRecord, InsData, SensorData, TruthData
from sahrs.errors import CalibrationError, InputError
from sahrs.rotation import dcm_from_euler

# A reference field close to IGRF at 58.4 N, 15.6 E (nT, NED)
F_N = np.array([15500.0, 900.0, 48500.0])


def true_params(rng, bias_nT=3000.0, matrix=0.02):
    return params_from_matrix(rng.normal(0, bias_nT, 3), rng.normal(0, matrix, (3, 3)))


def _raw_from_true(true_b, params, rng, noise_nT):
    A = np.linalg.inv(np.eye(3) - matrix_from_params(params))
    return (true_b + params[:3]) @ A.T + rng.normal(0, noise_nT, true_b.shape)


def _sensors(t, raw, lat, lon, tas, alt):
    n = len(t)
    nan = np.full(n, np.nan)
    return SensorData(
        time_s=t, gyro_b=np.zeros((n, 3)), mag_b_nT=raw, tas_m_s=np.full(n, tas), alpha=nan.copy(),
        beta=nan.copy(), baro_alt_m=np.full(n, alt), baro_alt_rate_m_s=nan.copy(),
        load_factor_b=np.tile([0.0, 0.0, 1.0], (n, 1)), lat=lat, lon=lon, decimal_year=np.full(n, 2026.4),
    )


def synth_flight(seed, duration_s=1200.0, rate_hz=10.0, anomaly_nT=150.0,
                 noise_nT=30.0, params=None, speed=200.0):
    """Calm flight with turns (bank +-30 deg), gentle pitch, heading coverage.

    Returns (FlightRecord, true params). ``truth.field_b_nT`` is the true local field.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    n = len(t)
    ph = rng.uniform(0, 2 * np.pi, 3)
    roll = 30 * deg * np.sin(2 * np.pi * t / 180 + ph[0])
    heading = ph[1] + np.cumsum(9.81 * np.tan(roll) / speed) / rate_hz + 2 * np.pi * t / 400
    pitch = 6 * deg * np.sin(2 * np.pi * t / 97 + ph[2])
    C_bn = dcm_from_euler(roll, pitch, heading)
    north = np.cumsum(speed * np.cos(heading)) / rate_hz
    east = np.cumsum(speed * np.sin(heading)) / rate_hz
    lat = 58.4 * deg + north / 6.371e6
    lon = 15.6 * deg + east / (6.371e6 * np.cos(58.4 * deg))
    # crustal anomaly: the bench's potential-field model (wavelengths 8-120 km)
    from sahrs.bench.anomaly import AnomalyConfig, CrustalAnomaly

    anomaly = CrustalAnomaly(AnomalyConfig(rms_nT=anomaly_nT), rng, lat[0], lon[0])
    an = anomaly.field_n(lat, lon, np.full(n, 3000.0))
    true_b = np.einsum("nji,nj->ni", C_bn, F_N + an)
    if params is None:
        params = true_params(rng)
    raw = _raw_from_true(true_b, params, rng, noise_nT)
    sensors = _sensors(t, raw, lat, lon, speed, 3000.0)
    ins = InsData(roll=roll, pitch=pitch, heading=heading, valid=np.ones(n, bool))
    truth = TruthData(roll=roll, pitch=pitch, heading=heading, field_b_nT=true_b)
    return FlightRecord(sensors, ins, truth, {"name": f"synth-{seed}"}), params


def synth_swing(seed, n_head=12, dwell_s=10.0, rate_hz=10.0, anomaly_nT=30.0, noise_nT=30.0, tilt_deg=1.0,
                params=None):
    """Ground swing: level (+-tilt), stopping at n_head headings; constant site anomaly."""
    rng = np.random.default_rng(seed)
    heads = (np.arange(n_head) * 360.0 / n_head + rng.uniform(0, 30)) * deg
    per, turn = int(dwell_s * rate_hz), int(20 * rate_hz)
    parts = []
    for k, h in enumerate(heads):
        parts.append(np.full(per, h))
        if k < n_head - 1:
            parts.append(np.linspace(h, heads[k + 1], turn, endpoint=False))
    heading = np.concatenate(parts)
    n = len(heading)
    t = np.arange(n) / rate_hz
    roll = tilt_deg * deg * np.sin(heading + 0.3)
    pitch = tilt_deg * deg * np.cos(heading)
    C_bn = dcm_from_euler(roll, pitch, heading)
    a = rng.normal(0, anomaly_nT, 3)
    true_b = np.einsum("nji,j->ni", C_bn, F_N + a)
    if params is None:
        params = true_params(rng)
    raw = _raw_from_true(true_b, params, rng, noise_nT)
    sensors = _sensors(t, raw, np.full(n, 58.4 * deg), np.full(n, 15.6 * deg), 0.0, 100.0)
    ins = InsData(roll=roll, pitch=pitch, heading=heading, valid=np.ones(n, bool))
    truth = TruthData(roll=roll, pitch=pitch, heading=heading, field_b_nT=true_b)
    return FlightRecord(sensors, ins, truth, {"name": f"swing-{seed}"}), params


def replace_sensors(rec, **changes):
    d = {k: getattr(rec.sensors, k) for k in rec.sensors.__dataclass_fields__}
    d.update(changes)
    return FlightRecord(SensorData(**d), rec.ins, rec.truth, rec.meta)


def rms_norm(err):
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


# ------------------------------------------------------------------ the error model


def test_jacobian_matches_finite_differences(rng):
    b_r = rng.normal(0, 30000, 3)
    x = true_params(rng)
    H = measurement_jacobian(b_r)

    def z(p):  # the paper's innovation up to the constant C_nb b_IGRF
        return Calibration(p, np.eye(N_PARAMS)).apply(b_r)

    h = np.r_[np.full(3, 1.0), np.full(9, 1e-6)]
    J = np.empty((3, N_PARAMS))
    for k in range(N_PARAMS):
        e = np.zeros(N_PARAMS)
        e[k] = h[k]
        J[:, k] = (z(x + e) - z(x - e)) / (2 * h[k])
    # H = -dz/dx, exactly (the model is linear in x)
    np.testing.assert_allclose(H, -J, rtol=1e-7, atol=1e-7)


def test_jacobian_keeps_rank_and_linear_identity(rng):
    b_r = rng.normal(0, 30000, (5, 3))
    x = true_params(rng)
    H = measurement_jacobian(b_r)
    assert H.shape == (5, 3, 12)
    ref = rng.normal(0, 30000, (5, 3))
    # z = b_m(x) - ref = y - H x with y = b_r - ref
    z = Calibration(x, np.eye(12)).apply(b_r) - ref
    np.testing.assert_allclose(z, (b_r - ref) - H @ x, atol=1e-6 * nT)


# ------------------------------------------------------------------ the filter


@pytest.fixture(scope="module")
def good_flights():
    out = []
    for seed in range(4):
        rec, p = synth_flight(seed)
        out.append((rec, p, calibrate_inflight(rec, field_n_nT=F_N)))
    return out


def test_calm_flight_calibrates_and_is_stored(good_flights):
    for rec, p, res in good_flights:
        assert res.stored, res.reasons
        before = rms_norm(rec.sensors.mag_b_nT - rec.truth.field_b_nT)
        after = rms_norm(res.calibration.apply(rec.sensors.mag_b_nT) - rec.truth.field_b_nT)
        assert before > 1000 * nT
        assert after < 150 * nT, (before, after)  # includes 52 nT of detector noise
        # against IGRF the residual cannot drop below the crustal anomaly (~350 nT here)
        assert res.residuals_after.rms_norm_nT < min(500 * nT, res.residuals_raw.rms_norm_nT)
        assert res.next_calibration is res.calibration


def test_parameters_within_three_sigma(good_flights):
    z = []
    for rec, p, res in good_flights:
        sig = np.sqrt(np.diag(res.calibration.covariance))
        z.append((res.calibration.params - p) / sig)
    z = np.array(z)
    assert np.all(np.abs(z) < 3.0), np.abs(z).max()
    # and the sigmas are not absurdly conservative
    assert np.sqrt(np.mean(z**2)) > 0.2


def test_innovations_are_statistically_consistent(good_flights):
    for rec, p, res in good_flights:
        tr = res.trace
        used = tr.status == kf.USED
        m = float(np.mean(tr.nis[used][len(tr.nis[used]) // 4 :]))
        # chi-square with 3 dof has mean 3; the gate variance is conservative by design
        # (anomaly variance counted in the states and again in R), so not above
        assert 0.02 < m < 3.0, m
        assert tr.counts()["chi2"] < 0.01 * len(tr.nis)


def test_trace_shapes_and_convergence(good_flights):
    rec, p, res = good_flights[0]
    tr = res.trace
    n = len(rec)
    assert tr.params.shape == (n, 12) and tr.sigma.shape == (n, 12) and tr.innovation_nT.shape == (n, 3)
    assert np.all(tr.sigma[-1] < tr.sigma[100])
    # the trace is the sequential filter's; the stored estimate is the potential-field
    # solve over the samples that filter used (docs/calibration.md section 2), which
    # must agree with it within the sequential filter's own sigmas
    assert "vertical_sigma_nT" in res.calibration.provenance["noise_model"]["potential_field"]
    assert np.all(np.abs(tr.params[-1] - res.calibration.params) < 3.0 * tr.sigma[-1])
    # without the potential-field solve, the trace ends on the stored estimate exactly
    seq = calibrate_inflight(rec, settings=CalibrationSettings(potential_field=False))
    np.testing.assert_allclose(seq.trace.params[-1], seq.calibration.params)


def test_inputs_not_modified():
    rec, p = synth_flight(5, duration_s=300)
    mag = rec.sensors.mag_b_nT.copy()
    heading = rec.ins.heading.copy()
    calibrate_inflight(rec, field_n_nT=F_N)
    np.testing.assert_array_equal(mag, rec.sensors.mag_b_nT)
    np.testing.assert_array_equal(heading, rec.ins.heading)


def test_ins_invalid_samples_are_skipped():
    rec, p = synth_flight(6, duration_s=900)
    n = len(rec)
    valid = np.ones(n, bool)
    valid[2000:2600] = False
    garbage = rec.ins.heading.copy()
    garbage[2000:2600] += 1.0  # wrong attitude where flagged invalid
    rec_bad = FlightRecord(rec.sensors, InsData(rec.ins.roll, rec.ins.pitch, garbage, valid), rec.truth, rec.meta)
    rec_ok = FlightRecord(rec.sensors, InsData(rec.ins.roll, rec.ins.pitch, rec.ins.heading, valid), rec.truth, rec.meta)
    a = calibrate_inflight(rec_bad, field_n_nT=F_N)
    b = calibrate_inflight(rec_ok, field_n_nT=F_N)
    np.testing.assert_allclose(a.calibration.params, b.calibration.params)
    assert np.all(a.trace.status[2000:2600] == kf.INS_INVALID)


def test_chi_square_gate_rejects_spikes():
    rec, p = synth_flight(7, duration_s=900)
    mag = rec.sensors.mag_b_nT.copy()
    spikes = np.arange(3000, 8000, 500)
    mag[spikes] += 20000.0
    res = calibrate_inflight(replace_sensors(rec, mag_b_nT=mag), field_n_nT=F_N)
    assert np.all(res.trace.status[spikes] == kf.CHI2)
    clean = calibrate_inflight(rec, field_n_nT=F_N)
    sig = np.sqrt(np.diag(clean.calibration.covariance))
    assert np.all(np.abs(res.calibration.params - clean.calibration.params) < 0.1 * sig)


# ------------------------------------------------------------------ storage rule


def test_short_flight_refused_with_reason():
    rec, p = synth_flight(8, duration_s=180)
    prev = Calibration.identity()
    res = calibrate_inflight(rec, prev, field_n_nT=F_N)
    assert not res.stored
    assert any("flight too short: 180 s" in r for r in res.reasons), res.reasons
    assert res.next_calibration is prev


def test_ins_invalid_half_the_time_refused():
    rec, p = synth_flight(9)
    n = len(rec)
    valid = (np.arange(n) // 600) % 2 == 0  # invalid one minute in two
    rec = FlightRecord(rec.sensors, InsData(rec.ins.roll, rec.ins.pitch, rec.ins.heading, valid), rec.truth, rec.meta)
    res = calibrate_inflight(rec, field_n_nT=F_N)
    assert not res.stored
    assert any(r.startswith("INS invalid 50% of the flight") for r in res.reasons), res.reasons


def test_long_ins_gap_refused():
    rec, p = synth_flight(10)
    valid = np.ones(len(rec), bool)
    valid[3000:4000] = False  # 100 s, 8% of the flight
    rec = FlightRecord(rec.sensors, InsData(rec.ins.roll, rec.ins.pitch, rec.ins.heading, valid), rec.truth, rec.meta)
    res = calibrate_inflight(rec, field_n_nT=F_N)
    assert any("INS invalid for 100 s in a row" in r for r in res.reasons), res.reasons


def test_stuck_detector_refused():
    rec, p = synth_flight(11)
    mag = rec.sensors.mag_b_nT.copy()
    mag[5000:5300] = mag[5000]  # stuck for 30 s
    res = calibrate_inflight(replace_sensors(rec, mag_b_nT=mag), field_n_nT=F_N)
    assert not res.stored
    assert any("detector fault: reading stuck for 29.9 s" in r for r in res.reasons), res.reasons
    assert np.all(res.trace.status[5000:5300] == kf.FAULT)


def test_detector_step_fault_refused_as_repeated_innovation_failures():
    rec, p = synth_flight(12)
    mag = rec.sensors.mag_b_nT.copy()
    mag[6000:] += np.array([4000.0, -3000.0, 2000.0])  # bias jump half-way
    res = calibrate_inflight(replace_sensors(rec, mag_b_nT=mag), field_n_nT=F_N)
    assert not res.stored
    assert any("repeated innovation failures" in r for r in res.reasons), res.reasons


def test_detector_dropout_refused():
    rec, p = synth_flight(13)
    mag = rec.sensors.mag_b_nT.copy()
    mag[4000:4300] = np.nan  # 30 s without readings
    res = calibrate_inflight(replace_sensors(rec, mag_b_nT=mag), field_n_nT=F_N)
    assert any("detector fault: no reading for 30.1 s from t=399.9 s" in r for r in res.reasons), res.reasons


def test_slow_detector_is_not_a_fault():
    t = np.arange(0, 60, 1 / 30)
    mag = np.tile([15000.0, 0.0, 48000.0], (len(t), 1)) + np.random.default_rng(1).normal(0, 30, (len(t), 3))
    mag[np.arange(len(t)) % 3 != 0] = np.nan  # 10 Hz detector in a 30 Hz record
    fault, problems = detector_faults(t, mag)
    assert not problems and not fault.any()


def test_field_out_of_range_is_a_fault():
    t = np.arange(0, 60, 0.1)
    mag = np.tile([15000.0, 0.0, 48000.0], (len(t), 1)) + np.random.default_rng(1).normal(0, 30, (len(t), 3))
    mag[100:110] = 190000.0
    fault, problems = detector_faults(t, mag)
    assert fault[100:110].all() and fault.sum() == 10
    assert "out of range" in problems[0]


def test_no_heading_coverage_refused():
    rec, p = synth_flight(14)
    n = len(rec)
    t = rec.sensors.time_s
    heading = 0.3 * np.sin(2 * np.pi * t / 300)  # never leaves north-ish
    roll = rec.ins.roll
    pitch = rec.ins.pitch
    C_bn = dcm_from_euler(roll, pitch, heading)
    true_b = np.einsum("nji,j->ni", C_bn, F_N)
    raw = _raw_from_true(true_b, p, np.random.default_rng(1), 30.0)
    rec2 = FlightRecord(replace_sensors(rec, mag_b_nT=raw).sensors, InsData(roll, pitch, heading, np.ones(n, bool)))
    res = calibrate_inflight(rec2, field_n_nT=F_N)
    assert not res.stored
    # without anomaly the sigmas alone would pass: the coverage check is what refuses
    assert any("insufficient heading coverage: 2 of 12" in r for r in res.reasons), res.reasons


def test_implausible_parameters_refused():
    p = np.zeros(12)
    p[0] = 45000.0
    p[4] = 0.5
    problems = plausibility_problems(p)
    assert len(problems) == 2 and "x1_bias_x = 45000 nT" in problems[0]
    rec, _ = synth_flight(15, params=p)
    res = calibrate_inflight(rec, field_n_nT=F_N)
    assert not res.stored
    assert any("implausible x1_bias_x" in r for r in res.reasons), res.reasons


def test_previous_calibration_is_the_prior():
    rec1, p = synth_flight(16)
    rec2, _ = synth_flight(17, params=p)
    r1 = calibrate_inflight(rec1, field_n_nT=F_N)
    r2 = calibrate_inflight(rec2, r1.calibration, field_n_nT=F_N)
    assert r2.stored, r2.reasons
    assert r2.residuals_previous is not None
    assert r2.residuals_previous.rms_norm_nT < 0.1 * r2.residuals_raw.rms_norm_nT
    # the same flight without the previous calibration: the prior must have added information
    # (compare on one flight: the anomaly sigma is adapted per flight, so flights differ)
    s_alone = np.sqrt(np.diag(calibrate_inflight(rec2, field_n_nT=F_N).calibration.covariance))
    s2 = np.sqrt(np.diag(r2.calibration.covariance))
    assert np.all(s2 < s_alone)
    assert r2.calibration.provenance["previous"] == "synth-16"


def test_provenance_is_complete(good_flights):
    rec, p, res = good_flights[0]
    prov = res.calibration.provenance
    for key in ("flight", "flight_date", "duration_s", "residuals_raw", "residuals_after", "excitation", "settings"):
        assert key in prov
    assert prov["flight"] == "synth-0" and prov["flight_date"].startswith("2026-05")


def test_record_without_ins_is_an_error():
    rec, p = synth_flight(18, duration_s=60)
    with pytest.raises(CalibrationError, match="no INS attitude"):
        calibrate_inflight(FlightRecord(rec.sensors), field_n_nT=F_N)


def test_settings_validate():
    with pytest.raises(ValueError, match="field_range_nT"):
        CalibrationSettings(field_range_nT=(5.0, 1.0))


def test_with_igrf_reference():
    """Without a given field the filter uses sahrs.igrf at the record's position/date."""
    igrf = pytest.importorskip("sahrs.igrf")
    rec, p = synth_flight(19, duration_s=1200)
    # regenerate the raw reading against IGRF along the track
    f_n = igrf.field_ned(rec.sensors.lat, rec.sensors.lon, rec.sensors.baro_alt_m, rec.sensors.decimal_year)
    C_bn = dcm_from_euler(rec.ins.roll, rec.ins.pitch, rec.ins.heading)
    true_b = np.einsum("nji,nj->ni", C_bn, f_n)
    raw = _raw_from_true(true_b, p, np.random.default_rng(3), 30.0)
    res = calibrate_inflight(replace_sensors(rec, mag_b_nT=raw))
    assert res.stored, res.reasons
    assert rms_norm(res.calibration.apply(raw) - true_b) < 80 * nT


def test_inflated_noise_model_alternative():
    """anomaly_states=False: the anomaly in R (inflated, adapted to the flight) instead."""
    rec, p = synth_flight(20)
    res = calibrate_inflight(rec, settings=CalibrationSettings(anomaly_states=False), field_n_nT=F_N)
    assert res.stored, res.reasons
    assert res.calibration.provenance["noise_model"]["pass"] == 2
    err = rms_norm(res.calibration.apply(rec.sensors.mag_b_nT) - rec.truth.field_b_nT)
    assert err < 200 * nT
    sig = np.sqrt(np.diag(res.calibration.covariance))
    assert np.all(np.abs(res.calibration.params - p) < 4 * sig)
    default = calibrate_inflight(rec, field_n_nT=F_N)
    assert default.calibration.provenance["noise_model"]["anomaly_states"] is True


def test_real_logs_are_refused_for_their_reasons(flightlogs):
    """Real hobby-aircraft logs (autopilot attitude as the 'INS'): too short or too
    little heading coverage for a 12-parameter calibration; refused, with reasons."""
    from sahrs.io.logs import read_log

    px4 = flightlogs / "px4-fixedwing-2014"
    if not px4.is_dir():
        pytest.skip(f"{px4} not found")
    res = calibrate_inflight(read_log(px4))
    assert not res.stored
    assert any(r.startswith("flight too short: 150 s") for r in res.reasons), res.reasons
    assert any("insufficient heading coverage" in r for r in res.reasons), res.reasons
    assert any("repeated innovation failures" in r for r in res.reasons), res.reasons
    # The data do not fit the 12-parameter model (84-94% of the samples fail the gate):
    # with the gate re-opening (default) the refused calibration chases them; with the
    # gate locked it improves the residual on the few samples it used. Neither is stored.
    locked = calibrate_inflight(read_log(px4), settings=CalibrationSettings(gate_reopen_s=np.inf))
    assert not locked.stored
    assert locked.residuals_after.rms_norm_nT < locked.residuals_raw.rms_norm_nT


def test_long_rejection_run_refused_with_slow_detector():
    """A 20 s disturbance is one run of rejections even when readings are every 3rd frame."""
    rec, p = synth_flight(21)
    mag = rec.sensors.mag_b_nT.copy()
    mag[np.arange(len(rec)) % 3 != 0] = np.nan  # detector at a third of the frame rate
    mag[4000:4200] += np.array([3000.0, 0.0, 0.0])  # 20 s disturbance
    res = calibrate_inflight(replace_sensors(rec, mag_b_nT=mag), field_n_nT=F_N)
    assert not res.stored
    assert any("rejected for 20.1 s in a row from t=400 s" in r for r in res.reasons), res.reasons


def test_gate_reopens_after_a_sustained_run_of_rejections():
    """A filter locked out by its gate (here: an over-confident, wrong previous calibration)
    re-opens after ``gate_reopen_s`` of rejections and re-converges; the flight is still
    refused (the rejection run exceeds ``max_rejection_run_s``), the previous one stays."""
    from sahrs.calibration import CalibrationSettings
    from sahrs.calibration.filter import CHI2, REOPENED

    rec, p = synth_flight(22)
    wrong = p.copy()
    wrong[:3] += 2000.0  # hard iron changed by 2000 nT per axis since the previous flight
    prev = Calibration(params=wrong, covariance=np.diag(np.r_[np.full(3, 1.0), np.full(9, 1e-8)]), kind="inflight")
    tight = dict(drift_bias_sigma_nT=1.0, drift_matrix_sigma=1e-5)
    locked = calibrate_inflight(rec, prev, CalibrationSettings(gate_reopen_s=np.inf, **tight), field_n_nT=F_N)
    res = calibrate_inflight(rec, prev, CalibrationSettings(**tight), field_n_nT=F_N)
    # without re-opening: nearly everything rejected, the parameters stay wrong
    assert locked.checks["rejected_fraction"] > 0.9
    assert np.all(np.abs(locked.calibration.params[:3] - p[:3]) > 1500 * nT)
    # with it: re-opened after 30 s, then converged: the bias is recovered
    st = res.trace.status
    assert np.count_nonzero(st == REOPENED) > 0
    t_first = res.trace.time_s[np.flatnonzero((st == CHI2) | (st == REOPENED))[0]]
    t_reopen = res.trace.time_s[np.flatnonzero(st == REOPENED)[0]]
    assert 30.0 <= t_reopen - t_first <= 31.0
    assert res.checks["rejected_fraction"] < 0.1
    assert np.all(np.abs(res.calibration.params[:3] - p[:3]) < 300 * nT), res.calibration.params[:3] - p[:3]
    assert not res.stored
    assert any("repeated innovation failures: rejected for 3" in r for r in res.reasons), res.reasons
    assert res.trace.counts()["reopened"] == np.count_nonzero(st == REOPENED)


def test_gate_reopen_must_exceed_the_storage_rule_run():
    from sahrs.calibration import CalibrationSettings

    with pytest.raises(InputError, match="gate_reopen_s"):
        CalibrationSettings(gate_reopen_s=5.0)


def test_apply_gives_the_same_numbers_for_one_reading_and_a_record(rng):
    """The streaming estimator calibrates one reading at a time, the batch a record: the
    same arithmetic (b - bias - M b, summed in the same order), the same bits."""
    from sahrs.calibration.model import Calibration

    cal = Calibration(rng.normal(size=12) * np.r_[np.full(3, 300.0), np.full(9, 0.02)], np.eye(12))
    b = rng.normal(size=(500, 3)) * 30000.0
    many = cal.apply(b)
    one = np.array([cal.apply(v) for v in b])
    assert np.array_equal(many, one)
    assert np.allclose(many, b - cal.bias_nT - b @ cal.M.T, rtol=0, atol=1e-9)
    assert np.all(np.isnan(cal.apply([np.nan, 1.0, 2.0])[0]))


def test_run_filter_is_a_deprecated_alias_of_filter_flight(rng):
    """The old flat signature still runs the same filter, with a DeprecationWarning."""
    n = 50
    H = np.zeros((n, 3, 12))
    H[:, :, :3] = np.eye(3)
    y = rng.normal(size=(n, 3)) * 10.0 + 100.0
    dt = np.full(n, 0.1)

    def args():
        return (np.zeros(12), np.eye(12) * 1e4, y, H, dt, np.zeros(n, np.int8))

    x1, P1, *rest1 = args()
    out1 = (np.empty((n, 12)), np.empty((n, 12)), np.empty(n))
    kf.filter_flight(x1, P1, *rest1, kf.FilterNoise(25.0, np.zeros(n), np.zeros(n), np.zeros(12)),
                     kf.FilterGate(21.1, np.inf, np.zeros(12)), kf.FilterHistory(*out1),
                     kf.FilterAugment(np.ones(n), np.zeros(n)))  # fmt: skip
    x2, P2, *rest2 = args()
    out2 = (np.empty((n, 12)), np.empty((n, 12)), np.empty(n))
    with pytest.warns(DeprecationWarning, match="filter_flight"):
        kf.run_filter(x2, P2, *rest2, 25.0, np.zeros(n), np.zeros(n), np.zeros(12), 21.1, *out2, np.ones(n),
                      np.zeros(n))  # fmt: skip
    assert np.array_equal(x1, x2) and np.array_equal(P1, P2) and np.array_equal(out1[2], out2[2], equal_nan=True)
    assert np.allclose(x1[:3], y.mean(axis=0), atol=5.0)
