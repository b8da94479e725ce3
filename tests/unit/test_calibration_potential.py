"""The potential-field anomaly model and its solve (sahrs.calibration.potential).

Authorities: finite differences of the potential (the design matrix is its gradient),
vector calculus (curl- and divergence-free), and Monte Carlo of the solve on data
drawn from its own model (the covariance must be consistent: mean NEES = 1).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import deg, nT

from sahrs.calibration import CalibrationSettings, calibrate_inflight
from sahrs.calibration.model import N_PARAMS, measurement_jacobian
from sahrs.calibration.potential import anomaly_design, solve_potential, wave_set
from sahrs.calibration.reference import attitude_sensitivity
from sahrs.errors import CalibrationError, InputError
from sahrs.rotation import dcm_from_euler


def _potential(north, east, alt, waves, alt_ref, w):
    """V (nT m) of the module docstring, for the finite differences."""
    J = waves.k.shape[0]
    arg = north * waves.k_north + east * waves.k_east
    e = np.exp(-waves.k * (alt - alt_ref))
    return float(np.sum((w[:J] * np.cos(arg) + w[J:] * np.sin(arg)) * e))


def test_design_matrix_is_minus_the_gradient_of_the_potential():
    rng = np.random.default_rng(1)
    waves = wave_set(25, 5e3, 300e3)
    w = rng.standard_normal(50) * 1e5
    pts = rng.uniform([-50e3, -50e3, 1000.0], [50e3, 50e3, 6000.0], (6, 3))
    Phi = anomaly_design(pts[:, 0], pts[:, 1], pts[:, 2], waves, 3000.0)
    h = 1.0  # m
    for p, phi in zip(pts, Phi):
        a = phi @ w
        V = lambda dn, de, dh: _potential(p[0] + dn, p[1] + de, p[2] + dh, waves, 3000.0, w)  # noqa: E731
        grad_n = (V(h, 0, 0) - V(-h, 0, 0)) / (2 * h)
        grad_e = (V(0, h, 0) - V(0, -h, 0)) / (2 * h)
        grad_up = (V(0, 0, h) - V(0, 0, -h)) / (2 * h)
        # a = -grad V in NED: north, east, and down = -up
        np.testing.assert_allclose(a, [-grad_n, -grad_e, grad_up], atol=1e-3 * nT)


def test_anomaly_field_is_curl_and_divergence_free():
    rng = np.random.default_rng(2)
    waves = wave_set(40, 5e3, 300e3)
    w = rng.standard_normal(80) * 1e5
    p = np.array([12e3, -7e3, 4000.0])
    h = 2.0

    def a(dn=0.0, de=0.0, dd=0.0):  # NED offsets; altitude = -down
        return anomaly_design([p[0] + dn], [p[1] + de], [p[2] - dd], waves, 3000.0)[0] @ w

    J = np.column_stack([(a(h) - a(-h)) / (2 * h), (a(0, h) - a(0, -h)) / (2 * h),
                         (a(0, 0, h) - a(0, 0, -h)) / (2 * h)])
    scale = np.abs(J).max()
    assert scale > 1e-3  # nT/m: a real gradient
    assert abs(np.trace(J)) < 1e-6 * scale * 1e3  # divergence
    np.testing.assert_allclose(J, J.T, atol=1e-6 * scale * 1e3)  # curl: the gradient of a gradient is symmetric


def test_wave_set_is_deterministic_and_validated():
    a, b = wave_set(10, 5e3, 300e3), wave_set(10, 5e3, 300e3)
    np.testing.assert_array_equal(a.k_north, b.k_north)
    np.testing.assert_allclose(2 * np.pi / a.k[[0, -1]], [5e3, 300e3])
    with pytest.raises(CalibrationError):
        wave_set(0, 5e3, 300e3)
    with pytest.raises(CalibrationError):
        wave_set(10, 300e3, 5e3)


def _draw_case(rng, waves, n=400, sigma_v=120.0, noise=40.0, ins_sig=(0.05 * deg, 0.05 * deg, 0.1 * deg)):
    """Data drawn from the solve's own model: circles and legs, params, anomaly, INS error."""
    t = np.arange(n) * 1.0
    heading = 2 * np.pi * t / 240.0 + rng.uniform(0, 2 * np.pi)
    roll = 30 * deg * np.sin(2 * np.pi * t / 180.0)
    pitch = 5 * deg * np.sin(2 * np.pi * t / 97.0)
    C_bn = dcm_from_euler(roll, pitch, heading)
    north = np.cumsum(200.0 * np.cos(heading))
    east = np.cumsum(200.0 * np.sin(heading)) + 2.0 * 200.0 * t / 3
    alt = 3000.0 + 300.0 * np.sin(2 * np.pi * t / 300.0)
    f_n = np.broadcast_to(np.array([15500.0, 900.0, 48500.0]), (n, 3))
    J = waves.k.shape[0]
    sig_w = sigma_v / (waves.k * np.sqrt(J))
    w = rng.standard_normal(2 * J) * np.r_[sig_w, sig_w]
    e_ins = rng.standard_normal(3) * np.asarray(ins_sig)
    P0 = np.diag(np.r_[np.full(3, 2000.0**2), np.full(9, 0.03**2)])
    x_true = rng.multivariate_normal(np.zeros(N_PARAMS), P0)
    D = attitude_sensitivity(C_bn, f_n)
    ref_b = np.einsum("nji,nj->ni", C_bn, f_n)
    a_n = anomaly_design(north, east, alt, waves, float(np.mean(alt))) @ w
    true_b = ref_b + np.einsum("nji,nj->ni", C_bn, a_n) - np.einsum("nij,j->ni", D, e_ins)
    # the solve's model exactly: y = H x + C_nb Phi w - D e_ins + v, H from the readings
    H = measurement_jacobian(true_b)
    y = true_b - ref_b + np.einsum("nij,j->ni", H, x_true) + rng.standard_normal((n, 3)) * noise
    return dict(y=y, H=H, C_bn=C_bn, D=D, north=north, east=east, alt=alt, x0=np.zeros(N_PARAMS), P0=P0,
                x_true=x_true, sigma_v=sigma_v, noise=noise, ins_sig=np.asarray(ins_sig))


def test_solve_is_consistent_on_its_own_model():
    """Monte Carlo: with data drawn from the model, the normalized estimation error
    squared (NEES) of the twelve parameters has mean 12 (chi-square, 12 dof)."""
    rng = np.random.default_rng(7)
    waves = wave_set(60, 5e3, 300e3)
    nees = []
    for _ in range(40):
        c = _draw_case(rng, waves)
        sol = solve_potential(c["y"], c["H"], c["C_bn"], c["D"], (c["north"], c["east"], c["alt"]), c["x0"], c["P0"],
                              waves=waves, vertical_sigma_nT=c["sigma_v"], noise_var_nT2=c["noise"] ** 2,
                              ins_sigma_rad=c["ins_sig"])
        e = sol.params - c["x_true"]
        nees.append(e @ np.linalg.solve(sol.covariance, e))
    m = float(np.mean(nees)) / N_PARAMS
    # mean of 40 chi2(12)/12: sd sqrt(2/12/40) = 0.065; 99 % band about 0.83-1.18
    assert 0.8 < m < 1.2, m


def test_solve_does_not_modify_its_inputs_and_validates_the_prior():
    rng = np.random.default_rng(3)
    waves = wave_set(20, 5e3, 300e3)
    c = _draw_case(rng, waves, n=200)
    copies = {k: np.array(v, copy=True) for k, v in c.items() if isinstance(v, np.ndarray)}
    solve_potential(c["y"], c["H"], c["C_bn"], c["D"], (c["north"], c["east"], c["alt"]), c["x0"], c["P0"],
                    waves=waves, vertical_sigma_nT=100.0, noise_var_nT2=1600.0, ins_sigma_rad=c["ins_sig"])
    for k, v in copies.items():
        np.testing.assert_array_equal(c[k], v, err_msg=k)
    with pytest.raises(CalibrationError, match="prior covariance"):
        solve_potential(c["y"], c["H"], c["C_bn"], c["D"], (c["north"], c["east"], c["alt"]), c["x0"], -c["P0"],
                        waves=waves, vertical_sigma_nT=100.0, noise_var_nT2=1600.0, ins_sigma_rad=c["ins_sig"])


def test_settings_of_the_solve_are_validated():
    for bad in (dict(potential_waves=0), dict(potential_waves=2.5), dict(potential_noise_nT_sqrt_s=-1.0),
                dict(potential_step_s=0.0), dict(potential_sigma_factor=float("nan")),
                dict(potential_wavelength_km=(300.0, 5.0)), dict(ins_bias_heading_sigma_deg=0.0)):
        with pytest.raises(InputError):
            CalibrationSettings(**bad)


def test_solve_stays_honest_over_a_strong_anomaly_on_repeated_circles():
    """Synthetic calm flights over a strong anomaly (the bench's potential-field model,
    300 nT) that fly the same circle three times: on a repeated circle position and
    heading are locked together, so neither anomaly model separates the anomaly from
    the parameters well (measured: 170-220 nT for this solve, 134-195 nT for the
    sequential filter alone, docs/calibration.md section 10). What must hold is that
    the sigmas say so: every parameter within 3 sigma, and the flight stored."""
    from test_calibration import F_N, synth_flight

    for seed in (31, 33, 34):
        rec, p = synth_flight(seed, anomaly_nT=300.0)
        res = calibrate_inflight(rec, field_n_nT=F_N)
        assert res.stored, res.reasons
        z = (res.calibration.params - p) / np.sqrt(np.diag(res.calibration.covariance))
        assert np.all(np.abs(z) < 3.0), (seed, z)
        nm = res.calibration.provenance["noise_model"]["potential_field"]
        assert nm["waves"] == 400 and nm["samples"] > 3000


def test_without_position_the_sequential_estimate_is_kept():
    from test_calibration import F_N, replace_sensors, synth_flight

    rec, p = synth_flight(32, duration_s=900.0)
    n = len(rec)
    blind = replace_sensors(rec, lat=np.full(n, np.nan), lon=np.full(n, np.nan))
    res = calibrate_inflight(blind, field_n_nT=F_N)
    assert res.calibration.provenance["noise_model"]["potential_field"] == "not used: no position"
    np.testing.assert_allclose(res.trace.params[-1], res.calibration.params)


def test_solve_does_not_depend_on_its_chunking(monkeypatch):
    """The normal equations are accumulated in blocks (bounded memory on long flights):
    the result must not depend on the block size."""
    import sahrs.calibration.potential as pot

    rng = np.random.default_rng(5)
    waves = wave_set(30, 5e3, 300e3)
    c = _draw_case(rng, waves, n=300)

    def solve():
        return solve_potential(c["y"], c["H"], c["C_bn"], c["D"], (c["north"], c["east"], c["alt"]), c["x0"], c["P0"],
                               waves=waves, vertical_sigma_nT=100.0, noise_var_nT2=1600.0, ins_sigma_rad=c["ins_sig"])

    whole = solve()  # 300 samples: one block
    monkeypatch.setattr(pot, "_CHUNK", 7)
    blocks = solve()
    np.testing.assert_allclose(blocks.params, whole.params, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(blocks.covariance, whole.covariance, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(blocks.anomaly_n_nT, whole.anomaly_n_nT, rtol=1e-9, atol=1e-6 * nT)


def test_solve_equals_the_dense_information_form():
    """Authority: the Kalman update of all samples written out literally, with the
    full design A = [H, C_nb Phi, -D] (3 rows per sample) from :func:`anomaly_design`,
    the priors as information and N^-1 from numpy; varying per-sample noise."""
    rng = np.random.default_rng(11)
    waves = wave_set(35, 5e3, 300e3)
    c = _draw_case(rng, waves, n=250)
    n = c["y"].shape[0]
    var = rng.uniform(500.0, 3000.0, n)
    sol = solve_potential(c["y"], c["H"], c["C_bn"], c["D"], (c["north"], c["east"], c["alt"]), c["x0"], c["P0"],
                          waves=waves, vertical_sigma_nT=90.0, noise_var_nT2=var, ins_sigma_rad=c["ins_sig"])
    J = waves.k.shape[0]
    Phi = anomaly_design(c["north"], c["east"], c["alt"], waves, float(np.mean(c["alt"])))
    A = np.concatenate([c["H"], np.einsum("nji,njk->nik", c["C_bn"], Phi), -c["D"]], axis=2).reshape(3 * n, -1)
    Winv = np.repeat(1.0 / var, 3)
    sig_w = 90.0 / (waves.k * np.sqrt(J))
    prior = np.zeros((A.shape[1], A.shape[1]))
    prior[:N_PARAMS, :N_PARAMS] = np.linalg.inv(c["P0"])
    prior[N_PARAMS:, N_PARAMS:] = np.diag(1.0 / np.r_[sig_w, sig_w, c["ins_sig"]] ** 2)
    info = A.T @ (Winv[:, None] * A) + prior
    theta = np.linalg.solve(info, A.T @ (Winv * c["y"].reshape(-1)) + prior[:, :N_PARAMS] @ c["x0"])
    cov = np.linalg.inv(info)[:N_PARAMS, :N_PARAMS]
    np.testing.assert_allclose(sol.params, theta[:N_PARAMS], rtol=1e-8, atol=1e-9 * np.sqrt(np.diag(cov)).min())
    np.testing.assert_allclose(sol.covariance, cov, rtol=1e-8, atol=1e-10 * np.abs(cov).max())
    np.testing.assert_allclose(sol.ins_error_rad, theta[N_PARAMS + 2 * J:], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(sol.anomaly_n_nT, Phi @ theta[N_PARAMS:N_PARAMS + 2 * J], rtol=1e-8, atol=1e-6 * nT)


def test_solve_refuses_attitude_matrices_that_are_not_rotations():
    rng = np.random.default_rng(12)
    waves = wave_set(10, 5e3, 300e3)
    c = _draw_case(rng, waves, n=150)
    C = c["C_bn"].copy()
    C[40] *= 1.01  # a scaled matrix: C C^T = 1.02 I
    with pytest.raises(CalibrationError, match="not rotations"):
        solve_potential(c["y"], c["H"], C, c["D"], (c["north"], c["east"], c["alt"]), c["x0"], c["P0"],
                        waves=waves, vertical_sigma_nT=100.0, noise_var_nT2=1600.0, ins_sigma_rad=c["ins_sig"])
