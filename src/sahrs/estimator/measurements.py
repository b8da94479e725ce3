"""The five measurements of the SAHRS EKF (paper §3.2) and their analytic Jacobians.

Error state: the paper's nine (§3.1) and four air-data error states, layout :data:`ATT`,
:data:`GYRO_BIAS`, :data:`MAG_BIAS`, :data:`AIR_BIAS` (:data:`N_STATES` = 13):

* ``x[ATT]``: small attitude correction in body axes, applied as the paper's matrix
  ``C_bn <- C_bn (I - [x]x)`` (:func:`sahrs.rotation.small_rotation_paper`);
* ``x[GYRO_BIAS]``: gyro-bias correction (rad/s), ``b <- b + x``;
* ``x[MAG_BIAS]``: residual magnetic-bias correction (nT), ``m <- m + x``;
* ``x[AIR_BIAS]``: alpha and beta vane biases (rad), lateral load-factor bias (g),
  relative error of the load-factor roll's numerator (see
  :func:`air_data_sensitivities`). With zero prior sigma (settings) they stay at zero
  and the filter is the paper's nine-state one.

Every measurement is written as ``0 = g(true state, data) + noise`` or ``z = h(state)``
and linearized about the current estimate, ``H = dg/dx`` at ``x = 0``. The derivations
are in ``docs/estimator.md``; ``tests/test_measurements.py`` checks each H against
central finite differences of the nonlinear functions.

Magnetic vector (3 measurements)
    The IGRF field ``f_n`` is the measurement, ``h(x) = C_bn(x) (b_m - m(x))`` the
    prediction, with ``b_m`` the calibrated detector reading (paper §5). Innovation
    ``y = f_n - C_bn (b_m - m)`` (the paper's ``z`` with the opposite sign);
    ``H = [C_bn [b_m - m]x, 0, -C_bn]``.
Air-data pitch (1)
    ``theta_m`` from ``sin(gamma) = hdot/|V|`` and the kinematic relation of the
    velocity vector in body axes, solved exactly for theta (the paper's
    ``asin(hdot/|V|) + alpha cos(phi) + beta sin(phi)`` is its small-angle form); the
    estimated roll enters, so ``g(x) = theta(x) - theta_m(phi(x))``.
Load-factor roll (1)
    ``phi_m = atan2(g ny + r u - p w, g nz + p v - q u)`` from rows y and z of the
    equation of motion (the derivation restores ``q`` in the denominator that the paper's
    printed formula lacks); the rates are bias-corrected, so ``g(x) = phi(x) -
    phi_m(omega_m - b(x))`` and H has a gyro-bias part.

All angle innovations are wrapped to [-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from sahrs import G0
from sahrs.rotation import wrap_angle

__all__ = [
    "N_STATES", "N_PAPER_STATES", "ATT", "GYRO_BIAS", "MAG_BIAS", "AIR_BIAS", "G0", "air_data_sensitivities",
    "euler_jacobians", "mag_innovation", "pitch_from_air_data", "roll_from_load_factor",
    "pitch_jacobian", "roll_jacobian", "pitch_row", "roll_row", "wrap_angle",
]  # fmt: skip

N_STATES = 13
ATT = slice(0, 3)
GYRO_BIAS = slice(3, 6)
MAG_BIAS = slice(6, 9)
AIR_BIAS = slice(9, 13)
N_PAPER_STATES = 9

# Start indices of the slices for the compiled code (numba reads module constants).
I_ATT = 0
I_GYRO_BIAS = 3
I_MAG_BIAS = 6
I_AIR_BIAS = 9


@njit(cache=True, error_model="numpy")
def euler_jacobians(C, Jr, Jp, Jh):
    """d(roll, pitch, heading)/d x_att at x = 0, for ``C(x) = C (I - [x]x)``.

    Writes three (3,) rows. From ``d C(x)/d x_k = -C [e_k]x``: the third row of C
    varies as ``-[c]x`` (c = that row) and the first column as ``C [e_1]x``.
    Euler roll and heading are singular at |pitch| = 90 deg (the rows are then large).
    """
    c31, c32, c33 = C[2, 0], C[2, 1], C[2, 2]
    d = c32 * c32 + c33 * c33  # cos^2(pitch)
    if d < 1e-12:
        d = 1e-12
    # roll = atan2(C32, C33)
    Jr[0] = -1.0
    Jr[1] = c31 * c32 / d
    Jr[2] = c31 * c33 / d
    # pitch = -asin(C31), dC31/dx = (0, C33, -C32)
    ct = math.sqrt(d)
    Jp[0] = 0.0
    Jp[1] = -c33 / ct
    Jp[2] = c32 / ct
    # heading = atan2(C21, C11), dC_i1/dx = (0, C_i3, -C_i2)
    c11, c21 = C[0, 0], C[1, 0]
    e = c11 * c11 + c21 * c21
    if e < 1e-12:
        e = 1e-12
    Jh[0] = 0.0
    Jh[1] = (c11 * C[1, 2] - c21 * C[0, 2]) / e
    Jh[2] = -(c11 * C[1, 1] - c21 * C[0, 1]) / e


@njit(cache=True, error_model="numpy")
def mag_innovation(C, b_cal, mag_bias, field_n, y, H):
    """Innovation ``y = f_n - C (b_cal - m)`` (3,) and Jacobian H (3, 9) of the magnetic vector."""
    b0 = b_cal[0] - mag_bias[0]
    b1 = b_cal[1] - mag_bias[1]
    b2 = b_cal[2] - mag_bias[2]
    for i in range(3):
        y[i] = field_n[i] - (C[i, 0] * b0 + C[i, 1] * b1 + C[i, 2] * b2)
        # C [b]x, [b]x = [[0,-b2,b1],[b2,0,-b0],[-b1,b0,0]]
        H[i, 0] = C[i, 1] * b2 - C[i, 2] * b1
        H[i, 1] = -C[i, 0] * b2 + C[i, 2] * b0
        H[i, 2] = C[i, 0] * b1 - C[i, 1] * b0
        for j in range(3):
            H[i, 3 + j] = 0.0
            H[i, 6 + j] = -C[i, j]
        for j in range(9, H.shape[1]):
            H[i, j] = 0.0


@njit(cache=True, error_model="numpy")
def pitch_from_air_data(tas, alpha, beta, hdot, roll):
    """Air-data pitch theta_m (rad) and d theta_m / d roll; NaN if not formable.

    Solves ``sin(gamma) = A sin(theta) + B cos(theta)`` exactly, with ``sin(gamma) =
    hdot/|V|``, ``A = cos(alpha) cos(beta)``, ``B = -(sin(beta) sin(phi) + sin(alpha)
    cos(beta) cos(phi))`` (down component of the air-relative velocity, no wind):
    ``theta = asin(s/R) - atan2(B, A)``, ``R = sqrt(A^2 + B^2)``. To first order in
    alpha and beta this is the paper's ``asin(hdot/|V|) + alpha cos(phi) + beta sin(phi)``.
    """
    s = hdot / tas
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    cf, sf = math.cos(roll), math.sin(roll)
    A = ca * cb
    B = -(sb * sf + sa * cb * cf)
    R2 = A * A + B * B
    R = math.sqrt(R2)
    u = s / R
    if not (abs(u) < 1.0):
        return np.nan, np.nan
    theta = math.asin(u) - math.atan2(B, A)
    dB = -(sb * cf - sa * cb * sf)
    dR = B * dB / R
    dtheta = (-s / R2 * dR) / math.sqrt(1.0 - u * u) - A * dB / R2
    return theta, dtheta


@njit(cache=True, error_model="numpy")
def roll_terms(tas, alpha, beta, ny, nz, p, q, r):
    """``(Y, Z, u, v, w)`` of the load-factor roll ``phi_m = atan2(Y, Z)``:
    ``Y = g ny + r u - p w``, ``Z = g nz + p v - q u`` (m/s^2), the air-relative velocity
    ``(u, v, w) = |V| (cos a cos b, sin b, sin a cos b)`` in body axes (m/s)."""
    cb = math.cos(beta)
    u = tas * math.cos(alpha) * cb
    v = tas * math.sin(beta)
    w = tas * math.sin(alpha) * cb
    return G0 * ny + r * u - p * w, G0 * nz + p * v - q * u, u, v, w


@njit(cache=True, error_model="numpy")
def roll_from_load_factor(tas, alpha, beta, ny, nz, p, q, r, drate):
    """Load-factor roll phi_m (rad); writes d phi_m / d(p, q, r) into ``drate`` (3,).

    Rows y and z of ``dV/dt = C_nb (0, 0, g) - n g - omega x V`` with dV/dt neglected
    (constant airspeed and alpha, coordinated flight)::

        g sin(phi) cos(theta) = g ny + r u - p w
        g cos(phi) cos(theta) = g nz + p v - q u

    with ``(u, v, w) = |V| (cos a cos b, sin b, sin a cos b)``. With ``ny = v = 0`` this
    is ``atan2(|V| (r cos a - p sin a), g nz - q |V| cos a)``: the paper's formula with
    the ``q`` it lacks restored.
    """
    Y, Z, u, v, w = roll_terms(tas, alpha, beta, ny, nz, p, q, r)
    D = Y * Y + Z * Z
    if D < 1e-12:
        drate[0] = 0.0
        drate[1] = 0.0
        drate[2] = 0.0
        return np.nan
    drate[0] = (Z * (-w) - Y * v) / D
    drate[1] = (Y * u) / D
    drate[2] = (Z * u) / D
    return math.atan2(Y, Z)


@njit(cache=True, error_model="numpy")
def air_data_sensitivities(tas, alpha, beta, hdot, roll, ny, nz, p, q, r, out):
    """Sensitivities of the two air-data measurements to the slowly varying sensor errors.

    Writes ``out`` (6,): d theta_m/d alpha, d theta_m/d beta (:func:`pitch_from_air_data`
    at the estimated ``roll``), d phi_m/d alpha, d phi_m/d beta, d phi_m/d ny (per g) and
    d phi_m/d epsilon for ``Y -> Y (1 + epsilon)`` (:func:`roll_from_load_factor`, rates
    ``p, q, r``). These are the H columns of the error states ``AIR_BIAS`` (vane biases,
    lateral load-factor bias, relative error of the roll numerator Y against the
    denominator Z: yaw-rate scale factor, airspeed bias, normal load-factor scale).
    Analytic; NaN-free (zeros) where a measurement cannot be formed.

    Pitch: ``theta = asin(s/R) - atan2(B, A)`` with ``s = hdot/|V|``, ``A = cos a cos b``,
    ``B = -(sin b sin phi + sin a cos b cos phi)``, ``R^2 = A^2 + B^2``, so
    ``d theta = -s dR / (R^2 sqrt(1 - s^2/R^2)) - (A dB - B dA) / R^2``.
    Roll: ``phi = atan2(Y, Z)``, ``d phi = (Z dY - Y dZ) / (Y^2 + Z^2)`` with
    ``Y = g ny + r u - p w``, ``Z = g nz + p v - q u``, ``(u, v, w) = |V| (ca cb, sb, sa cb)``.
    A lateral load-factor bias adds ``g dny`` to Y (~cos^2(phi)/nz in a turn); a relative
    error of Y gives ``Y Z / (Y^2 + Z^2)`` (~sin(phi) cos(phi)): odd in the bank, so one
    angle bias cannot describe both level flight and turns.
    """
    for i in range(6):
        out[i] = 0.0
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    cf, sf = math.cos(roll), math.sin(roll)
    # pitch
    s = hdot / tas
    A = ca * cb
    B = -(sb * sf + sa * cb * cf)
    R2 = A * A + B * B
    R = math.sqrt(R2)
    uu = s / R
    if abs(uu) < 1.0 and R2 > 0.0:
        root = math.sqrt(1.0 - uu * uu)
        for k in range(2):
            if k == 0:
                dA = -sa * cb
                dB = -ca * cb * cf
            else:
                dA = -ca * sb
                dB = -(cb * sf - sa * sb * cf)
            dR = (A * dA + B * dB) / R
            out[k] = -s * dR / (R2 * root) - (A * dB - B * dA) / R2
    # roll
    u = tas * ca * cb
    v = tas * sb
    w = tas * sa * cb
    Y = G0 * ny + r * u - p * w
    Z = G0 * nz + p * v - q * u
    D = Y * Y + Z * Z
    if D >= 1e-12:
        dY = r * (-tas * sa * cb) - p * (tas * ca * cb)
        dZ = -q * (-tas * sa * cb)
        out[2] = (Z * dY - Y * dZ) / D
        dY = r * (-tas * ca * sb) - p * (-tas * sa * sb)
        dZ = p * tas * cb - q * (-tas * ca * sb)
        out[3] = (Z * dY - Y * dZ) / D
        out[4] = G0 * Z / D
        out[5] = Y * Z / D


@njit(cache=True, error_model="numpy")
def pitch_row(Jr, Jp, dtheta_droll, sens, H):
    """H (N_STATES,) of the air-data pitch from the Euler Jacobians (:func:`euler_jacobians`)
    and the sensitivities ``sens`` (:func:`air_data_sensitivities`; its first two entries,
    the vane biases). A 9-element H (the paper's states) omits the air-data columns."""
    for i in range(H.shape[0]):
        H[i] = 0.0
    for i in range(3):
        H[i] = Jp[i] - dtheta_droll * Jr[i]
    if H.shape[0] > I_AIR_BIAS + 1:
        H[I_AIR_BIAS] = sens[0]
        H[I_AIR_BIAS + 1] = sens[1]


@njit(cache=True, error_model="numpy")
def roll_row(Jr, dphi_drate, sens, H):
    """H (N_STATES,) of the load-factor roll from the roll's Euler Jacobian, the rate
    sensitivity (:func:`roll_from_load_factor`) and ``sens[2:6]`` of
    :func:`air_data_sensitivities`. A 9-element H omits the air-data columns."""
    for i in range(H.shape[0]):
        H[i] = 0.0
    for i in range(3):
        H[i] = Jr[i]
        H[3 + i] = dphi_drate[i]
    if H.shape[0] > I_AIR_BIAS + 3:
        for i in range(4):
            H[I_AIR_BIAS + i] = sens[2 + i]


@njit(cache=True, error_model="numpy")
def pitch_jacobian(C, dtheta_droll, H, dtheta_dalpha=0.0, dtheta_dbeta=0.0):
    """H (N_STATES,) of ``g(x) = theta(x) - theta_m(phi(x), alpha - x_a, beta - x_b)`` at x = 0.

    ``x_a, x_b`` (states ``AIR_BIAS[0:2]``) are the vane biases; their columns are the
    sensitivities of :func:`air_data_sensitivities`. A 9-element H (the paper's states)
    omits them. The kernel's row, :func:`pitch_row`."""
    Jr = np.empty(3)
    Jp = np.empty(3)
    Jh = np.empty(3)
    euler_jacobians(C, Jr, Jp, Jh)
    sens = np.zeros(6)
    sens[0] = dtheta_dalpha
    sens[1] = dtheta_dbeta
    pitch_row(Jr, Jp, dtheta_droll, sens, H)


@njit(cache=True, error_model="numpy")
def roll_jacobian(C, dphi_drate, H, sens=None):
    """H (N_STATES,) of ``g(x) = phi(x) + b_phi(x) - phi_m(omega_m - b - x_b)`` at x = 0.

    The load-factor roll's slowly varying errors are the states ``AIR_BIAS``: vane
    biases, lateral load-factor bias (g), relative error of the numerator Y (yaw-rate
    scale factor, airspeed bias) against the denominator Z; their columns are
    ``sens[2:6]`` of :func:`air_data_sensitivities` (None: zero). A 9-element H omits
    them. The kernel's row, :func:`roll_row`."""
    Jr = np.empty(3)
    Jp = np.empty(3)
    Jh = np.empty(3)
    euler_jacobians(C, Jr, Jp, Jh)
    s6 = np.zeros(6)
    if sens is not None:
        for i in range(6):
            s6[i] = sens[i]
    roll_row(Jr, dphi_drate, s6, H)
