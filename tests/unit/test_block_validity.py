"""Validity terms of the averaging blocks from the physics of their assumptions
(docs/estimator.md section 3): the load-factor roll's dropped dv/dt and dw/dt, the lag of
the altitude rate derived from the baro altitude."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sahrs import G0
from sahrs.estimator import Settings, blocks
from sahrs.estimator.ekf import fading_filter
from sahrs.estimator.measurements import pitch_from_air_data, roll_terms


def _kin(tau, v, w):
    """Block sums ``blk_kin`` (10,) of samples (tau, v, w)."""
    k = np.zeros(10)
    k[0], k[1] = tau.sum(), (tau * tau).sum()
    k[2], k[3] = v.sum(), w.sum()
    k[4], k[5] = (tau * v).sum(), (tau * w).sum()
    k[6], k[7] = (v * v).sum(), (w * w).sum()
    return k


def test_velocity_slope_is_the_least_squares_fit_with_its_standard_error(rng):
    tau = np.arange(60) / 30.0
    v = 1.5 + 0.8 * tau + rng.normal(0.0, 0.3, tau.size)
    w = 10.0 - 2.0 * tau + rng.normal(0.0, 0.1, tau.size)
    kin = _kin(tau, v, w)
    for which, y in ((0, v), (1, w)):
        (slope, icpt), cov = np.polyfit(tau, y, 1, cov=True)
        s, var = blocks.velocity_slope(kin, float(tau.size), which)
        assert s == pytest.approx(slope, rel=1e-9)
        assert var == pytest.approx(cov[0, 0], rel=1e-6)
    assert blocks.velocity_slope(kin[:], 2.0, 0) == (0.0, 0.0)  # no line through 2 points with residuals


def test_unsteady_roll_variance_is_the_error_of_the_dropped_derivatives():
    """A steady sideslip build-up (dv/dt constant) and an alpha ramp (dw/dt constant): the
    term is the square of ``atan2(Y, Z) - atan2(Y + dv/dt, Z + dw/dt)`` (central finite
    difference of the exact roll in the derivatives) to first order."""
    tau = np.arange(60) / 30.0
    # a 20 deg turn at 130 m/s: Y, Z from the load-factor roll's own terms
    phi, tas, alpha = math.radians(20.0), 130.0, math.radians(3.0)
    r = G0 * math.sin(phi) / tas
    Y, Z, _, _, _ = roll_terms(tas, alpha, 0.0, 0.0, math.cos(phi), 0.0, r * math.tan(phi), r)
    for vdot, wdot in ((0.5, 0.0), (0.0, 0.8), (-0.7, 0.4)):
        kin = _kin(tau, 0.2 + vdot * tau, 6.0 + wdot * tau)
        var = blocks.unsteady_roll_var(kin, float(tau.size), Y, Z)
        h = 1e-4
        dphi_dv = (math.atan2(Y + h, Z) - math.atan2(Y - h, Z)) / (2 * h)
        dphi_dw = (math.atan2(Y, Z + h) - math.atan2(Y, Z - h)) / (2 * h)
        err = dphi_dv * vdot + dphi_dw * wdot
        assert math.sqrt(var) == pytest.approx(abs(err), rel=1e-6)
        # a derivative of 0.5 m/s^2 at about 1 g is about 3 deg of roll: a real error
        assert math.degrees(math.sqrt(var)) > 1.0


def test_unsteady_roll_variance_of_vane_noise_alone_is_debiased(rng):
    """Steady flight, vane noise only (0.1 deg at 200 m/s): the slopes' own noise is
    subtracted, so the term's mean is well below the noise of the slope it would
    otherwise add (E max(0, z^2 - 1) = 2 phi(1) ~ 0.48 of it), and zero on most blocks."""
    tau = np.arange(60) / 30.0
    Y, Z = 0.0, G0
    sigma_v = 200.0 * math.radians(0.1)
    vals, noise = [], []
    for _ in range(400):
        v = rng.normal(0.0, sigma_v, tau.size)
        w = 5.0 + rng.normal(0.0, sigma_v, tau.size)
        kin = _kin(tau, v, w)
        vals.append(blocks.unsteady_roll_var(kin, float(tau.size), Y, Z))
        noise.append(blocks.velocity_slope(kin, float(tau.size), 0)[1] * (Z / (Y * Y + Z * Z)) ** 2)
    vals, noise = np.array(vals), np.array(noise)
    assert np.mean(vals) < 0.7 * np.mean(noise)
    assert np.mean(vals == 0.0) > 0.5


def test_baro_lag_variance_matches_the_filter_and_the_pitch_measurement():
    """A steady vertical acceleration a: the critically damped filter of the baro altitude
    (``ekf.fading_filter``, time constant tau) lags by 2 tau a in rate; the air-data pitch
    from the lagged rate differs from the one from the true rate by the term's square root."""
    tau, a, tas, alpha = 1.0, 3.0, 130.0, math.radians(3.0)
    f = np.zeros(4)
    t = np.arange(0.0, 20.0, 1.0 / 25.0)
    hdot0 = -5.0
    for tk in t:
        fading_filter(f, 1000.0 + hdot0 * tk + 0.5 * a * tk * tk, tk, tau)
    true_rate = hdot0 + a * t[-1]
    assert true_rate - f[1] == pytest.approx(2.0 * tau * a, rel=0.02)
    th_true, _ = pitch_from_air_data(tas, alpha, 0.0, true_rate, 0.0)
    th_lag, _ = pitch_from_air_data(tas, alpha, 0.0, f[1], 0.0)
    kin = np.zeros(10)
    n = 50.0
    kin[8], kin[9] = a * n, n
    var = blocks.baro_lag_var(kin, n, tau, tas, math.cos(th_true))
    assert math.sqrt(var) == pytest.approx(abs(th_true - th_lag), rel=0.05)
    # no term when the block's hdot came from a rate column (no baro-derived samples)
    kin[9] = 0.0
    assert blocks.baro_lag_var(kin, n, tau, tas, 1.0) == 0.0


def test_new_settings_switch_the_terms_off():
    s = Settings()
    assert s.roll_unsteady_gain == 1.0 and s.pitch_baro_lag_gain == 1.0
    with pytest.raises(ValueError):
        Settings(roll_unsteady_gain=-1.0)


def test_steady_gate_accepts_what_the_steady_model_accepts(rng):
    """The gate of a block with a measured unsteady variance u: an innovation y passes
    ``y^2 / (HPH' + R) <= gate'`` exactly when ``y^2 / (HPH' + R - u) <= gate``."""
    from sahrs.estimator import state

    S, W = state.new_state(), state.new_work()
    st, wk = S[0], W[0]
    A = rng.normal(size=(state.NX, state.NX)) * 1e-2
    st["P"] = A @ A.T + np.eye(state.NX) * 1e-6
    wk["H1"][0] = rng.normal(size=state.NX)
    u, r_steady, gate = 2e-3, 5e-4, 15.1
    wk["R1"][0, 0] = r_steady + u
    hph = float(wk["H1"][0] @ st["P"] @ wk["H1"][0])
    g2 = blocks.steady_gate(st, wk, gate, u)
    assert g2 < gate
    for y in np.linspace(0.0, 3.0 * math.sqrt(gate * (hph + r_steady)), 41):
        assert (y * y / (hph + r_steady + u) <= g2 * (1 + 1e-12)) == (y * y / (hph + r_steady) <= gate)
    assert blocks.steady_gate(st, wk, gate, 0.0) == gate
    assert blocks.steady_gate(st, wk, math.inf, u) == math.inf
