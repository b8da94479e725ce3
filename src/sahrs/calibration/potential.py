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
_CHUNK = 2000  # samples per block of the normal equations (chunk x 2J basis)
# |C C^T - I| above which an attitude matrix is not a rotation (the solve relies on it)
_ORTHONORMAL_TOL = 1e-6
# the wave basis of all samples is kept between the two passes up to this size (bytes)
_KEEP_BYTES = 128e6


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


def _wave_basis(north, east, alt, waves: WaveSet, alt_ref_m: float) -> np.ndarray:
    """``U = [s, -c]``, shape (N, 2 J): ``s = sin(k.r) e``, ``c = cos(k.r) e``.

    Every row of the design is this basis scaled per wave: the north row is
    ``U k_N``, the east row ``U k_E`` and the down row ``V |k|`` with
    ``V = [-c, -s]`` (:func:`_swap` of ``U``).
    """
    # e (cos + i sin) as one complex exponential
    arg = north[:, None] * waves.k_north + east[:, None] * waves.k_east
    z = np.exp(-waves.k * (alt[:, None] - alt_ref_m) + 1j * arg)
    J = waves.k.shape[0]
    U = np.empty((z.shape[0], 2 * J))
    U[:, :J] = z.imag
    np.negative(z.real, out=U[:, J:])
    return U


def _swap(M, J):
    """``M P`` for the signed permutation ``P`` with ``U P = V`` (``[a, b] -> [b, -a]``
    along the last axis)."""
    return np.concatenate([M[..., J:], -M[..., :J]], axis=-1)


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
    J = waves.k.shape[0]
    U = _wave_basis(np.asarray(north_m, float), np.asarray(east_m, float), np.asarray(alt_m, float), waves, alt_ref_m)
    Phi = np.empty((U.shape[0], 3, 2 * J))
    Phi[:, 0] = U * np.r_[waves.k_north, waves.k_north]
    Phi[:, 1] = U * np.r_[waves.k_east, waves.k_east]
    Phi[:, 2] = _swap(U, J) * np.r_[waves.k, waves.k]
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
    position_m,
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
    position_m : (north_m, east_m, alt_m), array_like, shape (N,) each
        Local position (m), as :func:`sahrs.calibration.reference.local_position_m`.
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
    north, east, alt = (np.asarray(v, float) for v in position_m)
    C_bn = np.asarray(C_bn, float)
    w = 1.0 / np.sqrt(np.broadcast_to(np.asarray(noise_var_nT2, float), (n,)))
    if n and np.abs(np.einsum("nij,nkj->nik", C_bn, C_bn) - np.eye(3)).max() > _ORTHONORMAL_TOL:
        raise CalibrationError("potential-field solve: the INS attitude matrices C_bn are not rotations")
    position = (north, east, alt, float(np.mean(alt)) if n else 0.0)
    H, D_ins = np.asarray(H, float), np.asarray(D_ins, float)
    G, cross, wave, kept = _normal_equations(y, H, C_bn, D_ins, w, position, waves)
    N, b = _information(G, cross, wave, np.asarray(x0, float), np.asarray(P0, float),
                        waves, vertical_sigma_nT, ins_sigma_rad)
    theta, cov = _solve_information(N, b)
    anomaly = _anomaly(position, waves, theta[N_PARAMS:N_PARAMS + 2 * J], kept)
    return PotentialSolution(
        params=theta[:N_PARAMS].copy(),
        covariance=0.5 * (cov + cov.T),
        anomaly_n_nT=anomaly,
        ins_error_rad=theta[N_PARAMS + 2 * J:].copy(),
    )


def _wave_weights(waves: WaveSet):
    """(k_N, k_E, |k|), each repeated for the cos and sin coefficients, shape (2 J,)."""
    return tuple(np.r_[v, v] for v in (waves.k_north, waves.k_east, waves.k))


def _normal_equations(y, H, C_bn, D_ins, w, position, waves: WaveSet):
    """Blocks of the normal equations of ``A = [H, C_nb Phi, -D]`` (weights ``w``).

    position: (north, east, alt, alt_ref). Accumulated in chunks (memory ~ chunk x 2J
    whatever the flight's length). With ``Q = [H, -D, y]`` (16 columns) and the rows
    of Phi written through the basis U (:func:`_wave_basis`):

    - wave block   Phi^T C_bn C_nb Phi = Phi^T Phi (C_bn a rotation)
      = (U^T U) o (k_N k_N^T + k_E k_E^T) + (V^T V) o (k k^T),  V = U P;
    - cross block  Q^T C_nb Phi = (C_bn Q)^T Phi, one product per NED row;

    so the largest product is U^T U (2J columns, one row per sample), not the 3 rows
    per sample x (12 + 2J + 3) columns of A. Returns ``G = Q^T Q`` (16, 16), the cross
    block (16, 2J), the wave block (2J, 2J) and the basis of every chunk (a list) or
    None where it would exceed ``_KEEP_BYTES``.
    """
    north, east, alt, alt_ref = position
    n = y.shape[0]
    J = waves.k.shape[0]
    kn, ke, kk = _wave_weights(waves)
    S = np.zeros((2 * J, 2 * J))  # sum w^2 U^T U
    X = np.zeros((3, 16, 2 * J))  # sum w^2 (C_bn Q)_row^T U, per NED row
    G = np.zeros((16, 16))  # sum w^2 Q^T Q
    kept = [] if n * 2 * J * 8 <= _KEEP_BYTES else None  # the basis, for the anomaly
    for i0 in range(0, n, _CHUNK):
        i1 = min(n, i0 + _CHUNK)
        U = _wave_basis(north[i0:i1], east[i0:i1], alt[i0:i1], waves, alt_ref)
        if kept is not None:
            kept.append(U)
        wc = w[i0:i1]
        Uw = U * wc[:, None]
        S += Uw.T @ Uw
        Q = np.concatenate([H[i0:i1], -D_ins[i0:i1], y[i0:i1, :, None]], axis=2) * wc[:, None, None]
        Qf = Q.reshape(-1, 16)
        G += Qf.T @ Qf
        R = np.einsum("mji,mik->mjk", C_bn[i0:i1], Q) * wc[:, None, None]  # w^2 C_bn Q
        X += (R.reshape(i1 - i0, 48).T @ U).reshape(3, 16, 2 * J)
    cross = X[0] * kn + X[1] * ke + _swap(X[2], J) * kk  # (16, 2J): Q^T C_nb Phi (weighted)
    wave = S * (np.outer(kn, kn) + np.outer(ke, ke)) + _swap(_swap(S, J).T, J) * np.outer(kk, kk)
    return G, cross, wave, kept


def _information(G, cross, wave, x0, P0, waves: WaveSet, vertical_sigma_nT, ins_sigma_rad):
    """The information matrix ``N`` and vector ``b`` of (parameters, waves, INS error):
    the normal-equation blocks plus the priors (parameters: the full ``P0``; wave
    coefficients: ``N(0, sigma_w^2)``; INS error: ``ins_sigma_rad``)."""
    J = waves.k.shape[0]
    n_x = N_PARAMS + 2 * J + 3
    iw = np.arange(N_PARAMS, N_PARAMS + 2 * J)  # wave coefficients
    iq = np.r_[np.arange(N_PARAMS), np.arange(N_PARAMS + 2 * J, n_x)]  # parameters, INS error
    N = np.zeros((n_x, n_x))
    b = np.zeros(n_x)
    N[np.ix_(iq, iq)] = G[:15, :15]
    N[np.ix_(iq, iw)] = cross[:15]
    N[np.ix_(iw, iq)] = cross[:15].T
    N[np.ix_(iw, iw)] = wave
    b[iq] = G[:15, 15]
    b[iw] = cross[15]
    try:
        L0 = np.linalg.cholesky(0.5 * (P0 + P0.T))
    except np.linalg.LinAlgError:
        raise CalibrationError("prior covariance of the calibration is not positive definite") from None
    I0 = np.linalg.solve(L0.T, np.linalg.solve(L0, np.eye(N_PARAMS)))
    N[:N_PARAMS, :N_PARAMS] += I0
    b[:N_PARAMS] += I0 @ x0
    sig_w = vertical_sigma_nT / (waves.k * np.sqrt(J))
    N[iw, iw] += 1.0 / np.r_[sig_w, sig_w] ** 2
    ii = np.arange(N_PARAMS + 2 * J, n_x)
    N[ii, ii] += 1.0 / np.maximum(np.asarray(ins_sigma_rad, float), 1e-12) ** 2
    return N, b


def _solve_information(N, b):
    """``theta = N^-1 b`` and the 12 x 12 block of ``N^-1`` (the parameters'
    covariance), from one factorisation for the 13 right-hand sides."""
    try:
        np.linalg.cholesky(N)  # N must be positive definite (LAPACK potrf, n^3/3)
    except np.linalg.LinAlgError:
        raise CalibrationError("potential-field solve: information matrix not positive definite") from None
    sol = np.linalg.solve(N, np.column_stack([b, np.eye(N.shape[0])[:, :N_PARAMS]]))
    return sol[:, 0], sol[:N_PARAMS, 1:]


def _anomaly(position, waves: WaveSet, coef, kept):
    """The anomaly ``a_n = Phi coef`` (N, 3) at the samples: north ``U (k_N coef)``,
    east ``U (k_E coef)``, down ``V (k coef) = U P (k coef)``, ``P [a, b] = [-b, a]``;
    from the kept basis chunks, or the basis made again where none were kept."""
    north, east, alt, alt_ref = position
    n = north.shape[0]
    J = waves.k.shape[0]
    kn, ke, kk = _wave_weights(waves)
    down = kk * coef
    per_axis = np.column_stack([kn * coef, ke * coef, np.r_[-down[J:], down[:J]]])
    anomaly = np.empty((n, 3))
    for i0 in range(0, n, _CHUNK):
        i1 = min(n, i0 + _CHUNK)
        if kept is not None:
            U = kept[i0 // _CHUNK]
        else:
            U = _wave_basis(north[i0:i1], east[i0:i1], alt[i0:i1], waves, alt_ref)
        anomaly[i0:i1] = U @ per_axis
    return anomaly
