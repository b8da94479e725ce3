"""4-DOF ground calibration (paper §5): observability, estimate, checks; ellipsoid fit."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import deg, nT
from test_calibration import F_N, synth_swing

from sahrs.calibration import ellipsoid_fit, ground_calibrate, ground_transform
from sahrs.calibration.observability import observability
from sahrs.data import FlightRecord, InsData

PRIOR = np.r_[np.full(3, 5000.0), np.full(9, 0.02)]


def test_level_swing_identifies_nine_combinations_flight_twelve():
    h = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    level = observability(0 * h, 0 * h, h, F_N, PRIOR)
    assert level.rank == 9
    # the null space: x3 ~ x6 D, x1 ~ x8 D, x2 ~ x9 D (vertical field times a z-column term)
    N = level.null_space
    for bias, m in ((2, 5), (0, 7), (1, 8)):
        e = np.zeros(12)
        e[bias] = -F_N[2] * PRIOR[m] / PRIOR[bias]
        e[m] = 1.0
        e /= np.linalg.norm(e)
        assert np.linalg.norm(N @ (N.T @ e) - e) < 1e-6  # e lies in the null space
    rng = np.random.default_rng(0)
    n = 600
    flight = observability(rng.uniform(-0.5, 0.5, n), rng.uniform(-0.15, 0.15, n), rng.uniform(0, 2 * np.pi, n), F_N, PRIOR)
    assert flight.rank == 12


def test_ground_transform_maps_horizontal_scale():
    T = ground_transform()
    x = T @ np.array([1.0, 2.0, 3.0, 0.01])
    assert x[3] == 0.01 and x[4] == 0.01 and np.count_nonzero(x) == 5
    T9 = ground_transform(9)
    assert T9.shape == (12, 9) and np.all(T9[[5, 7, 8]] == 0)


@pytest.fixture(scope="module")
def swings():
    out = []
    for seed in range(6):
        rec, p = synth_swing(seed)
        out.append((rec, p, ground_calibrate(rec, field_n_nT=F_N)))
    return out


def test_swing_estimates_the_four_within_three_sigma(swings):
    for rec, p, res in swings:
        assert res.stored, res.reasons
        c = res.calibration
        assert c.kind == "ground"
        sig = np.sqrt(np.diag(c.covariance))
        z = (c.params - p) / sig
        assert np.all(np.abs(z) < 3.5), z
        s_true = (p[3] + p[4]) / 2
        s_sig = res.checks["sigma_estimated"][3]
        assert abs(c.params[3] - s_true) < 3 * s_sig
        # level: the horizontal residual falls from thousands to the 2nd-harmonic terms left
        assert res.residuals_after.rms_norm_nT < 0.3 * res.residuals_raw.rms_norm_nT


def test_heading_error_after_ground_calibration(swings):
    """Level headings from the calibrated reading vs truth: a few degrees at most."""
    for rec, p, res in swings:
        b = res.calibration.apply(rec.sensors.mag_b_nT)
        C = np.stack([rec.ins.roll, rec.ins.pitch, rec.ins.heading])
        # level enough (1 deg tilt) for the 2-D heading
        psi_m = np.arctan2(-b[:, 1], b[:, 0]) + np.arctan2(F_N[1], F_N[0])
        err = np.angle(np.exp(1j * (psi_m - C[2])))
        raw = rec.sensors.mag_b_nT
        err_raw = np.angle(np.exp(1j * (np.arctan2(-raw[:, 1], raw[:, 0]) + np.arctan2(F_N[1], F_N[0]) - C[2])))
        assert np.sqrt(np.mean(err**2)) < 3 * deg
        assert np.sqrt(np.mean(err_raw**2)) > 3 * np.sqrt(np.mean(err**2))


def test_too_few_headings_refused():
    rec, p = synth_swing(7, n_head=12)
    keep = slice(0, len(rec) // 4)  # a quarter of the swing: about 90 deg of headings
    s = rec.sensors
    fields = {k: getattr(s, k) for k in s.__dataclass_fields__}
    fields = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in fields.items()}
    from sahrs.data import SensorData

    ins = InsData(rec.ins.roll[keep], rec.ins.pitch[keep], rec.ins.heading[keep], rec.ins.valid[keep])
    res = ground_calibrate(FlightRecord(SensorData(**fields), ins), field_n_nT=F_N)
    assert not res.stored
    assert any("insufficient heading coverage" in r for r in res.reasons), res.reasons


def test_not_level_refused():
    rec, p = synth_swing(8, tilt_deg=8.0)
    res = ground_calibrate(rec, field_n_nT=F_N)
    assert any("aircraft not level" in r for r in res.reasons), res.reasons


def test_ins_invalid_refused():
    rec, p = synth_swing(9)
    valid = np.arange(len(rec)) % 2 == 0
    rec = FlightRecord(rec.sensors, InsData(rec.ins.roll, rec.ins.pitch, rec.ins.heading, valid), rec.truth, rec.meta)
    res = ground_calibrate(rec, field_n_nT=F_N)
    assert any(r.startswith("INS invalid 50% of the swing") for r in res.reasons), res.reasons


def test_unsurveyed_site_has_larger_sigma():
    """Against IGRF the site anomaly aliases into the horizontal block: a_E / H into the
    heading misalignment (which the 4-DOF choice therefore leaves out), a_N / H into the
    horizontal scale."""
    from sahrs.calibration import GroundSettings

    rec, p = synth_swing(10)
    surveyed = ground_calibrate(rec, GroundSettings(dof=9), field_n_nT=F_N)
    igrf_like = ground_calibrate(rec, GroundSettings(dof=9, surveyed_field_sigma_nT=300.0), field_n_nT=F_N)
    a = surveyed.checks["heading_misalignment_sigma_deg"]
    b = igrf_like.checks["heading_misalignment_sigma_deg"]
    assert b > 3 * a
    assert 0.8 < b < 1.5  # deg: 300 nT / 15500 nT = 1.1 deg
    # and the 4-DOF scale sigma grows the same way (300 / 15500 = 0.019)
    s4 = ground_calibrate(rec, GroundSettings(surveyed_field_sigma_nT=300.0), field_n_nT=F_N).checks["sigma_estimated"][3]
    assert 0.012 < s4 < 0.03


def test_nine_dof_swing(rng):
    from sahrs.calibration import GroundSettings

    rec, p = synth_swing(11)
    res = ground_calibrate(rec, GroundSettings(dof=9), field_n_nT=F_N)
    assert res.stored, res.reasons
    sig = np.sqrt(np.diag(res.calibration.covariance))
    assert np.all(np.abs(res.calibration.params - p) < 3.5 * sig)
    assert res.residuals_after.rms_norm_nT < 100 * nT


def test_ellipsoid_fit_on_full_sphere(rng):
    u = rng.normal(size=(3000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    b = 50000.0 * u
    W = np.array([[1.02, 0.01, 0.0], [0.01, 0.97, 0.02], [0.0, 0.02, 1.01]])
    c = np.array([3000.0, -2000.0, 1000.0])
    raw = b @ np.linalg.inv(W).T + c
    cal = ellipsoid_fit(raw, 50000.0)
    assert np.sqrt(np.mean((cal.apply(raw) - b) ** 2)) < 0.01 * nT
