"""The crustal anomaly as a potential field: the in-flight calibration's final solve.

IGRF describes the core field; the crust adds an anomaly ``a_n(r)`` of tens to
hundreds of nT that depends on *position*. Above the sources, in air, the anomaly is
the gradient of a harmonic potential (``laplacian V = 0``, ``a = -grad V``): its
three components are not independent. Every horizontal plane wave of wavevector
``k = (k_N, k_E)`` is, with ``|k|`` its length and ``h`` the altitude,

    V = (c cos(k.r) + s sin(k.r)) exp(-|k| (h - h_0))
    a_N = -dV/dN = (c sin - s cos) k_N e,   a_E = (c sin - s cos) k_E e,
    a_D = +dV/dh = -|k| (c cos + s sin) e,   e = exp(-|k| (h - h_0)),

so one pair ``(c, s)`` carries all three components, and a place flown over twice,
at any heading, sees the same anomaly. The three Gauss-Markov states of the
sequential filter (:mod:`sahrs.calibration.filter`) know neither: their components
are independent, and correlated only along the distance flown.

The solve (:func:`solve_potential`) estimates, jointly and in information form,

    y_k = H_k x + C_nb,k Phi(r_k) w + D_k e_ins + v_k

with ``x`` the twelve parameters (prior: the filter's, ``x0, P0``), ``w`` the
``2 J`` wave coefficients of a fixed set of ``J`` plane waves (wavelengths
log-spaced, directions on the golden angle; prior ``N(0, sigma_w^2)`` with equal
vertical variance per wave, total ``sigma_v^2`` at the mean altitude), ``e_ins`` a
constant INS roll/pitch/heading error (``D_k`` from
:func:`sahrs.calibration.reference.attitude_sensitivity`; it aliases into the
misalignment and must be in its covariance) and ``v_k`` white noise of density
``noise_density`` (per-sample variance ``density^2 / dt``). The states are
constants, so this is the Kalman measurement update of all samples at once: the
posterior mean and the 12 x 12 block of the posterior covariance, with the anomaly
and the INS error marginalised.

Core module: arrays in, arrays out; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sahrs.calibration.model import N_PARAMS
from sahrs.errors import CalibrationError

__all__ = ["WaveSet", "wave_set", "anomaly_design", "solve_potential", "PotentialSolution"]

_GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))
_CHUNK = 1000  # samples per block of the normal equations (3000 rows x n_x)


@dataclass(frozen=True)
class WaveSet:
    """A fixed set of horizontal plane waves: wavevectors (rad/m), shape (J,) each."""

    k_north: np.ndarray
    k_east: np.ndarray
    k: np.ndarray


def wave_set(n_waves: int, wavelength_min_m: float, wavelength_max_m: float) -> WaveSet:
    """``n_waves`` wavelengths log-spaced in [min, max], directions on the golden angle.

    Deterministic (no random numbers): the same flight always gives the same solve.
    """
    if n_waves < 1:
        raise CalibrationError(f"potential-field model needs at least one wave, got {n_waves}")
    if not 0 < wavelength_min_m <= wavelength_max_m:
        raise CalibrationError(
            f"potential-field wavelengths must satisfy 0 < min <= max, got {wavelength_min_m}, {wavelength_max_m}"
        )
    lam = np.exp(np.linspace(np.log(wavelength_min_m), np.log(wavelength_max_m), n_waves))
    k = 2.0 * np.pi / lam
    ang = np.arange(n_waves) * _GOLDEN_ANGLE
    return WaveSet(k_north=k * np.cos(ang), k_east=k * np.sin(ang), k=k)


def anomaly_design(north_m, east_m, alt_m, waves: WaveSet, alt_ref_m: float) -> np.ndarray:
    """The anomaly in NED per unit wave coefficient.

    Parameters
    ----------
    north_m, east_m, alt_m : array_like, shape (N,)
        Local position (m).
    waves : WaveSet
    alt_ref_m : float
        Altitude ``h_0`` at which the coefficients are defined.

    Returns
    -------
    ndarray, shape (N, 3, 2 J)
        ``a_n = Phi @ w`` with ``w = (c_1..c_J, s_1..s_J)``; see the module docstring.
    """
    north = np.asarray(north_m, float)[:, None]
    east = np.asarray(east_m, float)[:, None]
    alt = np.asarray(alt_m, float)[:, None]
    arg = north * waves.k_north + east * waves.k_east
    e = np.exp(-waves.k * (alt - alt_ref_m))
    sn = np.sin(arg) * e
    cs = np.cos(arg) * e
    n, J = arg.shape
    Phi = np.empty((n, 3, 2 * J))
    Phi[:, 0, :J] = sn * waves.k_north
    Phi[:, 0, J:] = -cs * waves.k_north
    Phi[:, 1, :J] = sn * waves.k_east
    Phi[:, 1, J:] = -cs * waves.k_east
    Phi[:, 2, :J] = -cs * waves.k
    Phi[:, 2, J:] = -sn * waves.k
    return Phi


@dataclass(frozen=True)
class PotentialSolution:
    """Result of :func:`solve_potential`.

    Attributes
    ----------
    params : ndarray, shape (12,)
    covariance : ndarray, shape (12, 12)
        Posterior covariance of the parameters, anomaly and INS error marginalised.
    anomaly_n_nT : ndarray, shape (N, 3)
        The estimated anomaly (NED) at the samples used.
    ins_error_rad : ndarray, shape (3,)
        The estimated constant INS roll/pitch/heading error (mostly prior: it aliases
        into the misalignment).
    """

    params: np.ndarray
    covariance: np.ndarray
    anomaly_n_nT: np.ndarray
    ins_error_rad: np.ndarray


def solve_potential(
    y,
    H,
    C_bn,
    D_ins,
    north_m,
    east_m,
    alt_m,
    x0,
    P0,
    *,
    waves: WaveSet,
    vertical_sigma_nT: float,
    noise_var_nT2,
    ins_sigma_rad,
) -> PotentialSolution:
    """Joint information-form solve of the twelve parameters, the potential-field
    anomaly and a constant INS attitude error (module docstring).

    Parameters
    ----------
    y : array_like, shape (N, 3)
        Pseudo-measurements ``b_r - C_nb f_ref`` (nT) of the samples to use.
    H : array_like, shape (N, 3, 12)
        :func:`sahrs.calibration.model.measurement_jacobian` of the raw readings.
    C_bn : array_like, shape (N, 3, 3)
        INS body-to-NED matrices.
    D_ins : array_like, shape (N, 3, 3)
        :func:`sahrs.calibration.reference.attitude_sensitivity` (nT/rad).
    north_m, east_m, alt_m : array_like, shape (N,)
        Local position (m).
    x0 : array_like, shape (12,)
    P0 : array_like, shape (12, 12)
        Prior of the parameters (positive definite).
    waves : WaveSet
    vertical_sigma_nT : float
        Prior rms of the vertical anomaly at the mean altitude.
    noise_var_nT2 : float or array_like, shape (N,)
        White-noise variance per sample (per axis).
    ins_sigma_rad : array_like, shape (3,)
        Prior sigma of the constant INS roll, pitch, heading error.

    Returns
    -------
    PotentialSolution

    Raises
    ------
    CalibrationError
        The information matrix is not positive definite (degenerate input).
    """
    y = np.asarray(y, float)
    n = y.shape[0]
    J = waves.k.shape[0]
    north = np.asarray(north_m, float)
    east = np.asarray(east_m, float)
    alt = np.asarray(alt_m, float)
    alt_ref = float(np.mean(alt)) if n else 0.0
    H = np.asarray(H, float)
    C_bn = np.asarray(C_bn, float)
    D_ins = np.asarray(D_ins, float)
    w = 1.0 / np.sqrt(np.broadcast_to(np.asarray(noise_var_nT2, float), (n,)))
    n_x = N_PARAMS + 2 * J + 3
    N = np.zeros((n_x, n_x))
    b = np.zeros(n_x)

    # accumulate the normal equations in chunks: memory stays ~ chunk x n_x, whatever
    # the flight's length (a 10-hour record has 120 000 samples)
    for i0 in range(0, n, _CHUNK):
        i1 = min(n, i0 + _CHUNK)
        Phi = anomaly_design(north[i0:i1], east[i0:i1], alt[i0:i1], waves, alt_ref)
        G = np.einsum("nji,njk->nik", C_bn[i0:i1], Phi)  # C_nb Phi
        A = np.concatenate([H[i0:i1], G, -D_ins[i0:i1]], axis=2)
        Aw = (A * w[i0:i1, None, None]).reshape(-1, n_x)
        N += Aw.T @ Aw
        b += Aw.T @ (y[i0:i1] * w[i0:i1, None]).reshape(-1)
    # priors: parameters (full matrix), wave coefficients, INS error
    P0 = np.asarray(P0, float)
    x0 = np.asarray(x0, float)
    try:
        L0 = np.linalg.cholesky(0.5 * (P0 + P0.T))
    except np.linalg.LinAlgError:
        raise CalibrationError("prior covariance of the calibration is not positive definite") from None
    I0 = np.linalg.solve(L0.T, np.linalg.solve(L0, np.eye(N_PARAMS)))
    N[:N_PARAMS, :N_PARAMS] += I0
    b[:N_PARAMS] += I0 @ x0
    sig_w = vertical_sigma_nT / (waves.k * np.sqrt(J))
    iw = np.arange(N_PARAMS, N_PARAMS + 2 * J)
    N[iw, iw] += 1.0 / np.r_[sig_w, sig_w] ** 2
    ii = np.arange(N_PARAMS + 2 * J, n_x)
    N[ii, ii] += 1.0 / np.maximum(np.asarray(ins_sigma_rad, float), 1e-12) ** 2
    try:
        L = np.linalg.cholesky(N)
    except np.linalg.LinAlgError:
        raise CalibrationError("potential-field solve: information matrix not positive definite") from None
    theta = np.linalg.solve(L.T, np.linalg.solve(L, b))
    # 12 x 12 block of N^-1 = (L^-1 E)^T (L^-1 E) with E the first 12 unit columns
    Li = np.linalg.solve(L, np.eye(n_x)[:, :N_PARAMS])
    cov = Li.T @ Li
    coef = theta[N_PARAMS:N_PARAMS + 2 * J]
    anomaly = np.empty((n, 3))
    for i0 in range(0, n, _CHUNK):
        i1 = min(n, i0 + _CHUNK)
        anomaly[i0:i1] = anomaly_design(north[i0:i1], east[i0:i1], alt[i0:i1], waves, alt_ref) @ coef
    return PotentialSolution(
        params=theta[:N_PARAMS].copy(),
        covariance=0.5 * (cov + cov.T),
        anomaly_n_nT=anomaly,
        ins_error_rad=theta[N_PARAMS + 2 * J:].copy(),
    )
