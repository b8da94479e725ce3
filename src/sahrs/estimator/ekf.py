"""The compiled frame loop of the SAHRS EKF (paper §3): one numba kernel for everything.

:func:`run_frames` processes a block of frames (the whole record for the batch API, one
frame for the streaming API) and carries everything the filter remembers in one flat
state vector ``S`` (layout ``S_*`` below), so that streaming and batch run *the same
code on the same numbers*. Per frame:

1. propagation of C_bn with the measured rates minus the bias estimate (RK2, paper
   §3.1, :mod:`sahrs.propagation`), covariance time update ``P <- Phi P Phi^T + Q``;
2. auxiliary filters: hdot from barometric altitude (fading-memory alpha-beta filter)
   when there is no rate column; smoothed airspeed and alpha rates for the roll gating;
3. initialization without INS (first frame where pitch and roll can be formed);
4. measurement updates: magnetic vector (every sample, disturbance test and chi-square
   gate), air-data pitch and load-factor roll (averaging blocks, noise from the spread
   inside the block), each folded into C_bn (paper's correction matrix), bias states;
5. outputs.

No allocation per frame: work arrays are allocated once per call. Layouts of inputs
(``IN_*``), outputs (``O_*``) and parameters (``P_*`` from
:data:`sahrs.estimator.settings.PARAM_NAMES`) are module constants.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs.estimator.measurements import (
    G0,
    I_AIR_BIAS,
    N_STATES,
    euler_jacobians,
    mag_innovation,
    pitch_from_air_data,
    air_data_sensitivities,
    roll_from_load_factor,
    wrap_angle,
)
from sahrs.estimator.settings import PARAM_NAMES
from sahrs.kalman import correct3_gated_by, correct_work
from sahrs.propagation import euler_from_dcm_scalar, orthonormalize_inplace, rk2_step

# ----------------------------------------------------------------------------- layouts
# inputs, one row per frame
IN_T = 0
IN_GYRO = 1  # 3
IN_MAG = 4  # 3, raw nT
IN_TAS = 7
IN_ALPHA = 8
IN_BETA = 9
IN_ALT = 10
IN_ALT_RATE = 11
IN_NF = 12  # 3, load factor g
IN_FIELD = 15  # 3, reference field NED nT (NaN: none)
N_IN = 18

# outputs, one column per frame: out[O_*, k]
O_ROLL = 0
O_PITCH = 1
O_HEADING = 2
O_MAG_HEADING = 3
O_ROLL_SIGMA = 4
O_PITCH_SIGMA = 5
O_HEADING_SIGMA = 6
O_GYRO_BIAS = 7  # 3
O_MAG_BIAS = 10  # 3
O_ALIGNED = 13
O_AIR_BIAS = 14  # N_AIR: air-data error estimates (alpha, beta bias rad; ny bias g; roll scale)
N_OUT = 18

# measurement groups
G_MAG = 0
G_PITCH = 1
G_ROLL = 2

# status codes (sahrs.estimator.Status)
ST_USED = 0
ST_NO_SAMPLE = 1
ST_CONDITIONS = 2
ST_CHI2 = 3
ST_DISTURBANCE = 4
ST_INVALID = 5
ST_ALIGNING = 6

# calibration vector: bias (3), M row-major (9), cov(M) (81), var(bias) (3)
CAL_BIAS = 0
CAL_M = 3
CAL_MCOV = 12  # 81: covariance of M's entries (row-major index 3 i + j), 9 x 9
CAL_BVAR = 93
N_CAL = 96

# filter state
S_C = 0  # 9
S_BIAS = 9  # 3
S_MB = 12  # 3
NX = N_STATES  # error-state size: the paper's 9 and the air-data measurement biases
N_AIR = N_STATES - I_AIR_BIAS
S_P = 15  # NX * NX
S_T = S_P + NX * NX  # time of the last frame
S_W = S_T + 1  # 3: last valid raw gyro sample
S_STARTED = S_T + 4  # a frame has been seen
S_INIT = S_T + 5  # provisional attitude exists
S_HEADING_SET = S_T + 6
S_BARO = S_T + 7  # alt, rate, n samples, last time
S_TAS_F = S_T + 11  # value, rate, n, last time
S_ALPHA_F = S_T + 15  # value, rate, n, last time
S_REJ_START = S_T + 19  # 3: start time of the current run of chi-square rejections (NaN: none)
S_NUSED = S_T + 22  # 3: accepted updates per group
S_XCUM = S_T + 25  # 6: cumulative attitude and bias corrections (for block referencing)
S_LAST_MAG_T = S_T + 31
S_BARO_T0 = S_T + 32
S_MAGHOLD = S_T + 33  # 3: last calibrated magnetic sample
S_MAGHOLD_T = S_T + 36
S_DIPREJ = S_T + 37  # start of the current run of dip-mismatch rejections (NaN: none)
S_AB = S_T + 38  # N_AIR: air-data error estimates (alpha, beta bias rad; ny bias g; roll scale)
S_BLOCK = S_T + 42  # 2 blocks (pitch, roll) of B_SIZE
B_T0 = 0
B_FRAMES = 1
B_N = 2
B_SD = 3
B_SD2 = 4
B_ST = 5
B_IN = 6  # 9 input sums: tas, alpha, beta, hdot, ny, nz, p, q, r
B_X = 15  # 6 sums of XCUM
B_W2 = 21  # 3 sums of p^2, q^2, r^2 (rate spread: unsteady flight)
B_HDD2 = 24  # sum of hddot^2 (vertical acceleration from the hdot filter; 0 if none)
B_AD2 = 25  # sum of (d alpha/dt)^2 (smoothed)
B_BETA2 = 26  # sum of beta^2 (spread of the sideslip inside the block)
B_SIZE = 27
S_PRE = S_BLOCK + 2 * B_SIZE  # pre-alignment gyro-bias estimation from the magnetic vector
PRE_T0 = 0  # window start (NaN: not running)
PRE_N = 1  # 9: normal matrix sum A^T A (3 x 3)
PRE_RHS = 10  # 3: sum A^T d
PRE_S = 13  # 3: integral of b dt
PRE_D = 16  # 3: integral of omega_m x b dt
PRE_B0 = 19  # 3: first magnetic sample of the window
PRE_COUNT = 22
PRE_LAST_T = 23
PRE_WSUM = 24  # 3: integral of omega_m dt since the last magnetic sample
PRE_WT = 27  # time since the last magnetic sample
PRE_BPREV = 28  # 3: last magnetic sample
PRE_SIZE = 31
S_HDD = S_PRE + PRE_SIZE  # 4: fading filter of hdot (its rate: vertical acceleration)
S_T_FIRST = S_HDD + 4  # time of the first frame
S_FALLBACK = S_HDD + 5  # initialized by the load-factor tilt (no air data)
S_T_INIT = S_HDD + 6  # time of the initialization
S_AIR_DT = S_HDD + 7  # mean interval between air-data samples (NaN: unknown)
S_AIR_LAST = S_HDD + 8  # time of the last air-data sample
S_INITSTAT = S_HDD + 9  # 4: before initialization, fading mean and mean square of the single-sample
# load-factor roll (raw rates), their count, the time of the last sample
S_MAG_YPREV = S_HDD + 13  # 3: the last accepted magnetic innovation (nT, NED)
S_MAG_T0 = S_HDD + 16  # time of the first magnetic update of the current run of use (NaN: none)
S_MAG_STEP = S_HDD + 17  # 1: the current run of magnetic rejections began with a step
S_MAG_CONS = S_HDD + 18  # fading mean of the magnetic NIS per dof against one sample's variance
N_STATE = S_HDD + 19
STEP_MAX_CONS = 1.0  # a magnetic step is recognized only while the gate needs no widening

assert O_AIR_BIAS + N_AIR == N_OUT

# parameters
_PI = {name: i for i, name in enumerate(PARAM_NAMES)}
P_GYRO_SAMPLING = _PI["gyro_sampling"]
P_MAX_STEP = _PI["max_step"]
P_GAP_RATE = _PI["gyro_gap_rate"]
P_GYRO_PSD = _PI["gyro_noise_psd"]
P_BIAS_SIGMA = _PI["gyro_bias_sigma"]
P_BIAS_WALK = _PI["gyro_bias_walk_psd"]
P_SCALE_PSD = _PI["scale_psd"]
P_MAG_VAR = _PI["mag_noise_var"]
P_FIELD_VAR = _PI["field_error_var"]
P_FIELD_TIME = _PI["field_error_time"]
P_MB_SIGMA = _PI["mag_bias_sigma"]
P_MB_WALK = _PI["mag_bias_walk_psd"]
P_STRENGTH_TOL = _PI["mag_strength_tol"]
P_DIP_TOL = _PI["mag_dip_tol"]
P_BLOCK = _PI["block"]
P_BLOCK_MIN = _PI["block_min_fraction"]
P_SPREAD_GAIN = _PI["block_spread_gain"]
P_ALPHA_SIG = _PI["alpha_sigma"]
P_BETA_SIG = _PI["beta_sigma"]
P_TAS_SIG = _PI["tas_sigma"]
P_HDOT_SIG = _PI["hdot_sigma"]
P_NF_SIG = _PI["nf_sigma"]
P_AIR_TIME = _PI["air_error_time"]
P_PITCH_FLOOR = _PI["pitch_floor"]
P_ROLL_FLOOR = _PI["roll_floor"]
P_BARO_TIME = _PI["baro_rate_time"]
P_TAS_MIN = _PI["tas_min"]
P_ALPHA_MAX = _PI["alpha_max"]
P_NY_MAX = _PI["roll_ny_max"]
P_BETA_MAX = _PI["roll_beta_max"]
P_VDOT_MAX = _PI["roll_vdot_max"]
P_ADOT_MAX = _PI["roll_alphadot_max"]
P_P_MAX = _PI["roll_p_max"]
P_VERTICAL = _PI["vertical_pitch"]
P_PITCH_MAX = _PI["pitch_meas_max"]
P_PITCH_RATE_MAX = _PI["pitch_rate_max"]
P_SMOOTH_TIME = _PI["smooth_time"]
P_CHI2_MAG = _PI["chi2_mag"]
P_CHI2_ANGLE = _PI["chi2_angle"]
P_REOPEN = _PI["reopen_after"]
P_MAG_GATE = _PI["mag_gate"]  # 0: gate on the gain's inflated R; 1: on one sample's variance
P_MAG_STEP = _PI["mag_step"]
P_REOPEN_STEP = _PI["reopen_step"]
P_GATE_ADAPT = _PI["mag_gate_adapt_time"]
P_INIT_TILT = _PI["init_tilt_sigma"]
P_INIT_HEADING = _PI["init_heading_sigma"]
P_INIT_RATE_MAX = _PI["init_rate_max"]
P_INIT_ITER = _PI["init_iterations"]
P_PREALIGN = _PI["prealign"]
P_INIT_FALLBACK = _PI["init_fallback"]
P_AB_SIGMA = _PI["alpha_bias_sigma"]  # then beta, ny, roll scale
P_AB_TIME = _PI["air_bias_time"]
P_COORD_BETA = _PI["coordinated_beta_sigma"]
P_AIR_LAG = _PI["air_data_lag"]
P_VANE_LAG = _PI["vane_lag"]
P_HDOT_LAG = _PI["hdot_lag"]
P_HDD_DEAD = _PI["hdot_lag_dead_zone"]
assert (_PI["beta_bias_sigma"], _PI["ny_bias_sigma"], _PI["roll_scale_sigma"]) == tuple(P_AB_SIGMA + i for i in (1, 2, 3))


N_WORK = 386 + 16 * (N_STATES - 9) + N_STATES * N_STATES - 81


def new_work() -> np.ndarray:
    """The work buffer of :func:`run_frames` (allocate once, reuse across calls)."""
    return np.zeros(N_WORK)


def new_state() -> np.ndarray:
    """A fresh filter state (nothing seen yet)."""
    S = np.zeros(N_STATE)
    S[S_C : S_C + 9] = np.eye(3).ravel()
    S[S_REJ_START : S_REJ_START + 3] = np.nan
    S[S_LAST_MAG_T] = np.nan
    S[S_MAGHOLD_T] = np.nan
    S[S_DIPREJ] = np.nan
    S[S_BLOCK + B_T0] = np.nan
    S[S_BLOCK + B_SIZE + B_T0] = np.nan
    S[S_PRE + PRE_T0] = np.nan
    S[S_AIR_DT] = np.nan
    S[S_AIR_LAST] = np.nan
    S[S_MAG_YPREV : S_MAG_YPREV + 3] = np.nan
    S[S_MAG_T0] = np.nan
    S[S_MAG_CONS] = 1.0
    return S


# ------------------------------------------------------------------ small compiled helpers


@njit(cache=True, error_model="numpy")
def _fading_filter(S, i, z, t, tau):
    """Critically damped alpha-beta (fading-memory) tracker of value and rate, in S[i:i+4]."""
    n = S[i + 2]
    if n == 0.0:
        S[i] = z
        S[i + 1] = 0.0
    else:
        dt = t - S[i + 3]
        if dt <= 0.0:
            return
        th = math.exp(-dt / tau)
        a = 1.0 - th * th
        b = (1.0 - th) * (1.0 - th)
        xp = S[i] + S[i + 1] * dt
        r = z - xp
        S[i] = xp + a * r
        S[i + 1] = S[i + 1] + b * r / dt
    S[i + 2] = n + 1.0
    S[i + 3] = t


@njit(cache=True, error_model="numpy")
def _fold(C, bias, mb, x, S, Ct):
    """Apply the error state (paper §3.1) and zero it: C <- C R(x), b <- b + x_b, m <- m + x_m.

    R(x) = exp(-[x]x) (Rodrigues), whose first-order form is the paper's correction matrix
    ``I - [x]x``; the exact rotation keeps C orthonormal also for the large corrections
    of the initialization (the difference is second order: below 1e-6 rad for |x| < 1e-3).
    """
    x0, x1, x2 = x[0], x[1], x[2]
    th2 = x0 * x0 + x1 * x1 + x2 * x2
    if th2 < 1e-8:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    # R = I - a K + b K^2, K = [x]x ; K^2 = x x^T - th2 I
    R00 = 1.0 + b * (x0 * x0 - th2)
    R11 = 1.0 + b * (x1 * x1 - th2)
    R22 = 1.0 + b * (x2 * x2 - th2)
    R01 = a * x2 + b * x0 * x1
    R10 = -a * x2 + b * x0 * x1
    R02 = -a * x1 + b * x0 * x2
    R20 = a * x1 + b * x0 * x2
    R12 = a * x0 + b * x1 * x2
    R21 = -a * x0 + b * x1 * x2
    for i in range(3):
        c0, c1, c2 = C[i, 0], C[i, 1], C[i, 2]
        Ct[i, 0] = c0 * R00 + c1 * R10 + c2 * R20
        Ct[i, 1] = c0 * R01 + c1 * R11 + c2 * R21
        Ct[i, 2] = c0 * R02 + c1 * R12 + c2 * R22
    orthonormalize_inplace(Ct)
    _copy33(Ct, C)
    for j in range(3):
        bias[j] += x[3 + j]
        mb[j] += x[6 + j]
    for j in range(N_AIR):
        S[S_AB + j] += x[I_AIR_BIAS + j]
    for j in range(6):
        S[S_XCUM + j] += x[j]
    for j in range(NX):
        x[j] = 0.0


@njit(cache=True, error_model="numpy")
def _copy33(src, dst):
    """dst[:, :] = src for 3 x 3 (explicit loops: no broadcasting machinery to compile)."""
    for i in range(3):
        for j in range(3):
            dst[i, j] = src[i, j]


@njit(cache=True, error_model="numpy")
def _quad3(J, P):
    """J P[0:3,0:3] J^T for a (3,) row."""
    s = 0.0
    for i in range(3):
        for j in range(3):
            s += J[i] * P[i, j] * J[j]
    return s


@njit(cache=True, error_model="numpy")
def _predict(P, C_dummy, w, dt, prm, gap, Phi_a, Phi_b, M):
    """P <- Phi P Phi^T + Q for the error dynamics dx_att/dt = -[w]x x_att + x_bias + noise.

    Phi = [[A, B, 0], [0, I, 0], [0, 0, I]], A = exp(-[w]x dt), B = int_0^dt exp(-[w]x s) ds,
    both by their series to second order in |w| dt (the order of the RK2 propagation).
    """
    wx, wy, wz = w[0] * dt, w[1] * dt, w[2] * dt
    # K = [w dt]x ; A = I - K + K^2/2 ; B = dt (I - K/2 + K^2/6)
    A = Phi_a
    M[0, 0] = 0.0
    M[0, 1] = -wz
    M[0, 2] = wy
    M[1, 0] = wz
    M[1, 1] = 0.0
    M[1, 2] = -wx
    M[2, 0] = -wy
    M[2, 1] = wx
    M[2, 2] = 0.0
    for i in range(3):
        for j in range(3):
            k2 = M[i, 0] * M[0, j] + M[i, 1] * M[1, j] + M[i, 2] * M[2, j]
            e = 1.0 if i == j else 0.0
            A[i, j] = e - M[i, j] + 0.5 * k2
            Phi_b[i, j] = dt * (e - 0.5 * M[i, j] + k2 / 6.0)
    # rows 0-2 of Phi P: T = A P[0:3, :] + B P[3:6, :]   (3 x NX), stored in M[0:3, :]
    for i in range(3):
        for j in range(NX):
            s = 0.0
            for k in range(3):
                s += A[i, k] * P[k, j] + Phi_b[i, k] * P[3 + k, j]
            M[i, j] = s
    # P_aa = T[:, 0:3] A^T + T[:, 3:6] B^T ; P_ab = T[:, 3:6] ; P_am = T[:, 6:9]
    for i in range(3):
        for j in range(i, 3):
            s = 0.0
            for k in range(3):
                s += M[i, k] * A[j, k] + M[i, 3 + k] * Phi_b[j, k]
            P[i, j] = s
            P[j, i] = s
        for j in range(3, NX):
            P[i, j] = M[i, j]
            P[j, i] = M[i, j]
    # Q (Van Loan to first order in each noise; isotropic parts are rotation invariant)
    qg = prm[P_GYRO_PSD]
    qb = prm[P_BIAS_WALK]
    qs = prm[P_SCALE_PSD]
    for i in range(3):
        qa = qg + qs * w[i] * w[i]
        if gap:
            qa += prm[P_GAP_RATE] ** 2 * dt
        P[i, i] += qa * dt + qb * dt * dt * dt / 3.0
        P[i, 3 + i] += qb * dt * dt / 2.0
        P[3 + i, i] += qb * dt * dt / 2.0
        P[3 + i, 3 + i] += qb * dt
        P[6 + i, 6 + i] += prm[P_MB_WALK] * dt
    # air-data measurement biases: random walks whose variance grows to the prior's over
    # air_bias_time (slow changes: flight condition, wind); unused states stay at zero
    if prm[P_AB_TIME] > 0.0:
        for i in range(N_AIR):
            if P[I_AIR_BIAS + i, I_AIR_BIAS + i] > 0.0:
                P[I_AIR_BIAS + i, I_AIR_BIAS + i] += prm[P_AB_SIGMA + i] ** 2 * dt / prm[P_AB_TIME]


@njit(cache=True, error_model="numpy")
def _level_heading(roll, pitch, b, f):
    """Heading that rotates the levelled body field b onto the horizontal IGRF field f."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    # C_level = Ry(pitch) Rx(roll): C_bn with heading zero
    bn = ct * b[0] + sf * st * b[1] + cf * st * b[2]
    be = cf * b[1] - sf * b[2]
    return wrap_angle(math.atan2(f[1], f[0]) - math.atan2(be, bn))


@njit(cache=True, error_model="numpy")
def _dcm(roll, pitch, heading, C):
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(heading), math.sin(heading)
    C[0, 0] = ct * cp
    C[0, 1] = sf * st * cp - cf * sp
    C[0, 2] = cf * st * cp + sf * sp
    C[1, 0] = ct * sp
    C[1, 1] = sf * st * sp + cf * cp
    C[1, 2] = cf * st * sp - sf * cp
    C[2, 0] = -st
    C[2, 1] = sf * ct
    C[2, 2] = cf * ct


@njit(cache=True, error_model="numpy")
def _inv3(A, out):
    det = (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )
    if abs(det) < 1e-14:
        return False
    out[0, 0] = (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) / det
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) / det
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) / det
    out[1, 0] = (A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]) / det
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) / det
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) / det
    out[2, 0] = (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]) / det
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) / det
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) / det
    return True


@njit(cache=True, error_model="numpy")
def _set_attitude_cov(C, P, var_e, Mb, prm, J, Jinv, T):
    """P_att from Euler-error covariance ``var_e`` (3,) and its bias sensitivity ``Mb`` (3, 3).

    Euler error e = Mb x_b + n, n ~ N(0, diag(var_e)); x_att = -J^-1 e with J the Euler
    Jacobian (x_att -> Euler), so P_att = J^-1 (Mb P_b Mb^T + N) J^-T, P_att,b = -J^-1 Mb P_b.
    """
    euler_jacobians(C, J[0], J[1], J[2])
    if not _inv3(J, Jinv):
        return False
    # E = Mb Pbb Mb^T + diag(var_e)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += Mb[i, k] * P[3 + k, 3 + m] * Mb[j, m]
            T[i, j] = s + (var_e[i] if i == j else 0.0)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += Jinv[i, k] * T[k, m] * Jinv[j, m]
            P[i, j] = s
    # cross with bias: -Jinv Mb Pbb
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += Jinv[i, k] * Mb[k, m] * P[3 + m, 3 + j]
            P[i, 3 + j] = -s
            P[3 + j, i] = -s
        for j in range(6, NX):
            P[i, j] = 0.0
            P[j, i] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def _scale_rows(P, f):
    """Scale the attitude and gyro-bias rows/columns of P by sqrt(f) (gate re-opening)."""
    r = math.sqrt(f)
    for i in range(NX):
        for j in range(NX):
            a = r if i < 6 else 1.0
            b = r if j < 6 else 1.0
            P[i, j] *= a * b


@njit(cache=True, error_model="numpy")
def _sensor_fd_var(kind, tas, alpha, beta, hdot, ny, nz, p, q, r, roll, prm, drate):
    """Variance of a block measurement from the sensors' systematic errors (central differences)."""
    var = 0.0
    for which in range(5):
        if which == 0:
            h, sig = 1e-5, prm[P_ALPHA_SIG]
        elif which == 1:
            h, sig = 1e-5, prm[P_BETA_SIG]
        elif which == 2:
            h, sig = 1e-3, prm[P_TAS_SIG]
        elif which == 3:
            h, sig = 1e-4, (prm[P_HDOT_SIG] if kind == 0 else prm[P_NF_SIG])
        else:
            h, sig = 1e-5, prm[P_NF_SIG]
        if kind == 0 and which == 4:
            continue
        v0 = 0.0
        v1 = 0.0
        for side in range(2):
            d = h if side == 0 else -h
            a_, b_, v_, hd_, ny_, nz_ = alpha, beta, tas, hdot, ny, nz
            if which == 0:
                a_ += d
            elif which == 1:
                b_ += d
            elif which == 2:
                v_ += d
            elif which == 3:
                if kind == 0:
                    hd_ += d
                else:
                    ny_ += d
            else:
                nz_ += d
            if kind == 0:
                val, _ = pitch_from_air_data(v_, a_, b_, hd_, roll)
            else:
                val = roll_from_load_factor(v_, a_, b_, ny_, nz_, p, q, r, drate)
            if side == 0:
                v0 = val
            else:
                v1 = val
        dv = wrap_angle(v0 - v1) / (2.0 * h)
        if math.isfinite(dv):
            var += (dv * sig) ** 2
    return var


@njit(cache=True, error_model="numpy")
def _mag_R(prm, cal, bcal, C, infl, R3):
    """Magnetic measurement noise (NED): detector noise, reference-field error and the
    calibration-matrix uncertainty, the slowly varying parts inflated by ``infl``
    (correlation time over sample interval).

    The calibration part is ``C J cov(M) J^T C^T`` with ``J = d b_m / d M = -[b^T, 0, 0;
    0, b^T, 0; 0, 0, b^T]`` (``b_m = b_r - bias - M b_r``, b taken as the calibrated reading,
    the same to first order): the full covariance of the stored calibration's matrix entries,
    correlations included, rotated to NED. Its bias part is the prior of the residual
    magnetic-bias states instead (not counted twice).
    """
    for i in range(3):
        for k in range(3):
            s = 0.0
            for j in range(3):
                for m in range(3):
                    s += cal[CAL_MCOV + 9 * (3 * i + j) + 3 * k + m] * bcal[j] * bcal[m]
            R3[i, k] = s  # body axes
    # rotate to NED: C R_b C^T (R_b symmetric), using the calibration covariance rows
    r00, r01, r02 = R3[0, 0], R3[0, 1], R3[0, 2]
    r11, r12, r22 = R3[1, 1], R3[1, 2], R3[2, 2]
    v = prm[P_MAG_VAR] + prm[P_FIELD_VAR] * infl
    for i in range(3):
        # row i of C R_b
        t0 = C[i, 0] * r00 + C[i, 1] * r01 + C[i, 2] * r02
        t1 = C[i, 0] * r01 + C[i, 1] * r11 + C[i, 2] * r12
        t2 = C[i, 0] * r02 + C[i, 1] * r12 + C[i, 2] * r22
        for k in range(3):
            s = (t0 * C[k, 0] + t1 * C[k, 1] + t2 * C[k, 2]) * infl
            if i == k:
                s += v
            R3[i, k] = s  # rows < i are rewritten below from symmetric values
    for i in range(3):
        for k in range(i + 1, 3):
            a = 0.5 * (R3[i, k] + R3[k, i])
            R3[i, k] = a
            R3[k, i] = a


@njit(cache=True, error_model="numpy")
def _align_about_field(C, b, f, phi_m, theta_m, tas, alpha, beta, hdot, drate, prm, Ct, b_sig2, nf, hdd):
    """Global search of the provisional attitude: all attitudes that map the measured field
    direction onto the IGRF direction form a one-parameter family (rotation by lambda about
    the field); pick the lambda whose Euler angles best match the air-data pitch and the
    load-factor roll (the roll weighted by its uncertainty from the unknown gyro bias).

    The magnetic vector says nothing about rotation around itself, and the linearized
    update cannot be trusted from tens of degrees away: this 1-D search (1 deg steps)
    gives the iterated update a start inside its basin. C is overwritten.

    The branches that fit the pitch are told apart, beside the (gyro-bias-corrupted)
    roll, by the vertical channel of the load factor, which needs no gyro: with ``hdd``
    the vertical acceleration from the air-data altitude rate,
    ``hdd / g = -sin(theta) nx + cos(theta) (sin(phi) ny + cos(phi) nz) - 1``
    (exact kinematics; in a level turn the familiar ``nz cos(phi) = 1``).
    """
    bn = math.sqrt(b[0] ** 2 + b[1] ** 2 + b[2] ** 2)
    fn = math.sqrt(f[0] ** 2 + f[1] ** 2 + f[2] ** 2)
    if bn <= 0.0 or fn <= 0.0:
        return
    # u = C b / |b| ; rotate C so that u -> f/|f| (shortest rotation)
    u0 = (C[0, 0] * b[0] + C[0, 1] * b[1] + C[0, 2] * b[2]) / bn
    u1 = (C[1, 0] * b[0] + C[1, 1] * b[1] + C[1, 2] * b[2]) / bn
    u2 = (C[2, 0] * b[0] + C[2, 1] * b[1] + C[2, 2] * b[2]) / bn
    f0, f1, f2 = f[0] / fn, f[1] / fn, f[2] / fn
    ax, ay, az = u1 * f2 - u2 * f1, u2 * f0 - u0 * f2, u0 * f1 - u1 * f0
    sn = math.sqrt(ax * ax + ay * ay + az * az)
    cs = u0 * f0 + u1 * f1 + u2 * f2
    R = np.empty((3, 3))
    if sn > 1e-12:
        _axis_rotation(ax / sn, ay / sn, az / sn, math.atan2(sn, cs), R)
        _matmul3(R, C, Ct)
        _copy33(Ct, C)
    C0 = np.empty((3, 3))
    _copy33(C, C0)
    sig_roll2 = prm[P_INIT_TILT] ** 2 + b_sig2[0] * drate[0] ** 2 + b_sig2[1] * drate[1] ** 2 + b_sig2[2] * drate[2] ** 2
    sig_pitch2 = prm[P_ALPHA_SIG] ** 2 + prm[P_PITCH_FLOOR] ** 2 + (0.2 * math.pi / 180.0) ** 2
    sig_vert2 = 0.02**2 + 3.0 * prm[P_NF_SIG] ** 2
    best = 1e300
    best_l = 0.0
    for i in range(360):
        lam = (i - 180) * math.pi / 180.0
        _axis_rotation(f0, f1, f2, lam, R)
        _matmul3(R, C0, Ct)
        ro, pi_, he = euler_from_dcm_scalar(Ct)
        th, _ = pitch_from_air_data(tas, alpha, beta, hdot, ro)
        if not math.isfinite(th):
            continue
        cost = wrap_angle(th - pi_) ** 2 / sig_pitch2 + wrap_angle(phi_m - ro) ** 2 / sig_roll2
        if hdd == hdd:
            vert = -math.sin(pi_) * nf[0] + math.cos(pi_) * (math.sin(ro) * nf[1] + math.cos(ro) * nf[2]) - 1.0
            cost += (hdd / G0 - vert) ** 2 / sig_vert2
        if cost < best:
            best = cost
            best_l = lam
    _axis_rotation(f0, f1, f2, best_l, R)
    _matmul3(R, C0, C)


@njit(cache=True, error_model="numpy")
def _axis_rotation(x, y, z, angle, R):
    """Rotation matrix by ``angle`` about the unit axis (x, y, z) (Rodrigues)."""
    c = math.cos(angle)
    s = math.sin(angle)
    v = 1.0 - c
    R[0, 0] = c + x * x * v
    R[0, 1] = x * y * v - z * s
    R[0, 2] = x * z * v + y * s
    R[1, 0] = y * x * v + z * s
    R[1, 1] = c + y * y * v
    R[1, 2] = y * z * v - x * s
    R[2, 0] = z * x * v - y * s
    R[2, 1] = z * y * v + x * s
    R[2, 2] = c + z * z * v


@njit(cache=True, error_model="numpy")
def _matmul3(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, error_model="numpy")
def _prealign(S, inp, k, t, g_ok, mag_ok, omag, prm):
    """Accumulate the pre-alignment least squares; True when its window is complete.

    The field is constant in NED, so in body axes ``db/dt = -(omega_m - b_g) x b``, i.e.
    ``b_g x S(t) = b(t) - b(t0) + D(t)`` with ``S = int b dt`` and ``D = int omega_m x b dt``:
    linear in the bias, one 3-vector equation per magnetic sample, ``A = -[S]x``.
    The window restarts when a gyro sample is missing or the rate exceeds twice the
    initialization limit (large rotations between samples).
    """
    b = S_PRE
    if not g_ok or omag > 2.0 * prm[P_INIT_RATE_MAX]:
        S[b + PRE_T0] = np.nan
        return False
    if S[b + PRE_T0] != S[b + PRE_T0]:
        if not mag_ok:
            return False
        for j in range(PRE_SIZE):
            S[b + j] = 0.0
        S[b + PRE_T0] = t
        S[b + PRE_LAST_T] = t
        for j in range(3):
            S[b + PRE_B0 + j] = S[S_MAGHOLD + j]
            S[b + PRE_BPREV + j] = S[S_MAGHOLD + j]
        return prm[P_PREALIGN] <= 0.0
    dt = t - S[b + PRE_LAST_T]
    S[b + PRE_LAST_T] = t
    if t - S[S_MAGHOLD_T] > 0.5:  # magnetic samples stopped: start again
        S[b + PRE_T0] = np.nan
        return False
    # integrate the gyro between magnetic samples; at each sample, add the interval to
    # S and D by the trapezoid rule on the field (second order, like the propagation)
    for j in range(3):
        S[b + PRE_WSUM + j] += inp[k, IN_GYRO + j] * dt
    S[b + PRE_WT] += dt
    if mag_ok:
        h0, h1, h2 = S[S_MAGHOLD], S[S_MAGHOLD + 1], S[S_MAGHOLD + 2]
        T = S[b + PRE_WT]
        m0 = 0.5 * (h0 + S[b + PRE_BPREV])
        m1 = 0.5 * (h1 + S[b + PRE_BPREV + 1])
        m2 = 0.5 * (h2 + S[b + PRE_BPREV + 2])
        w0, w1, w2 = S[b + PRE_WSUM], S[b + PRE_WSUM + 1], S[b + PRE_WSUM + 2]  # omega dt
        S[b + PRE_S] += m0 * T
        S[b + PRE_S + 1] += m1 * T
        S[b + PRE_S + 2] += m2 * T
        S[b + PRE_D] += w1 * m2 - w2 * m1
        S[b + PRE_D + 1] += w2 * m0 - w0 * m2
        S[b + PRE_D + 2] += w0 * m1 - w1 * m0
        for j in range(3):
            S[b + PRE_WSUM + j] = 0.0
            S[b + PRE_BPREV + j] = S[S_MAGHOLD + j]
        S[b + PRE_WT] = 0.0
        s0, s1, s2 = S[b + PRE_S], S[b + PRE_S + 1], S[b + PRE_S + 2]
        # A = -[S]x
        A00, A01, A02 = 0.0, s2, -s1
        A10, A11, A12 = -s2, 0.0, s0
        A20, A21, A22 = s1, -s0, 0.0
        d0 = h0 - S[b + PRE_B0] + S[b + PRE_D]
        d1 = h1 - S[b + PRE_B0 + 1] + S[b + PRE_D + 1]
        d2 = h2 - S[b + PRE_B0 + 2] + S[b + PRE_D + 2]
        cols = ((A00, A10, A20), (A01, A11, A21), (A02, A12, A22))
        for i in range(3):
            ci = cols[i]
            S[b + PRE_RHS + i] += ci[0] * d0 + ci[1] * d1 + ci[2] * d2
            for j in range(3):
                cj = cols[j]
                S[b + PRE_N + 3 * i + j] += ci[0] * cj[0] + ci[1] * cj[1] + ci[2] * cj[2]
        S[b + PRE_COUNT] += 1.0
    return t - S[b + PRE_T0] >= prm[P_PREALIGN]


@njit(cache=True, error_model="numpy")
def _init_roll_typical(S, t, tas, alpha, beta, ny, nz, gx, gy, gz, prm, drate):
    """Before the initialization: is this frame's single-sample load-factor roll (raw rates)
    within one standard deviation (at least 0.5 deg) of its fading mean over the last
    ``block_s``? The initial update uses one sample; in turbulence an atypical one puts a
    wrong yaw-rate bias into the start for minutes. Updates the fading statistics."""
    ph = roll_from_load_factor(tas, alpha, beta, ny, nz, gx, gy, gz, drate)
    if not math.isfinite(ph):
        return True
    i = S_INITSTAT
    if S[i + 2] == 0.0:
        S[i] = ph
        S[i + 1] = ph * ph
    else:
        a = 1.0 - math.exp(-max(t - S[i + 3], 0.0) / prm[P_BLOCK])
        S[i] += a * (ph - S[i])
        S[i + 1] += a * (ph * ph - S[i + 1])
    S[i + 2] += 1.0
    S[i + 3] = t
    if S[i + 2] < 10.0:
        return False
    sd = math.sqrt(max(S[i + 1] - S[i] * S[i], 0.0))
    return abs(ph - S[i]) <= max(sd, 0.5 * math.pi / 180.0)


@njit(cache=True, error_model="numpy")
def _prealign_solution(S, prm, bias, Pb):
    """Bias estimate and covariance of the pre-alignment (prior N(0, sigma_b^2 I))."""
    b = S_PRE
    # equation noise per axis (nT^2): two detector samples, the integrated gyro noise, and
    # the systematic part (gyro scale factor and misalignment times the rotation, field
    # gradient along the track) that makes the weakly observable direction along the
    # field unreliable: the residuals are correlated, so weight as if ten times noisier.
    var = 10.0 * (2.0 * prm[P_MAG_VAR] + 50.0**2)
    A = np.empty((3, 3))
    Ai = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = S[b + PRE_N + 3 * i + j] / var + (1.0 / prm[P_BIAS_SIGMA] ** 2 if i == j else 0.0)
    if not _inv3(A, Ai):
        return False
    for i in range(3):
        s = 0.0
        for j in range(3):
            s += Ai[i, j] * S[b + PRE_RHS + j] / var
            Pb[i, j] = Ai[i, j]
        bias[i] = s
    return True


@njit(cache=True, error_model="numpy")
def _is_aligned(S, t):
    """Aligned: the first pitch and roll block updates applied (roll and pitch are then
    known; the heading too once the magnetic vector has set it: without a magnetic
    detector the heading stays unknown, reported with an infinite sigma), or, after a
    load-factor-tilt initialization without air data, 10 s of magnetic updates."""
    if S[S_NUSED + G_PITCH] > 0 and S[S_NUSED + G_ROLL] > 0:
        return True
    return S[S_HEADING_SET] == 1.0 and S[S_FALLBACK] == 1.0 and S[S_NUSED + G_MAG] > 0 and t - S[S_T_INIT] >= 10.0


@njit(cache=True, error_model="numpy")
def _air_bias_prior(S, P, prm):
    """Prior of the air-data measurement-bias states (zero estimate; 0 sigma: not used)."""
    for j in range(N_AIR):
        S[S_AB + j] = 0.0
        P[I_AIR_BIAS + j, I_AIR_BIAS + j] = prm[P_AB_SIGMA + j] ** 2


@njit(cache=True, error_model="numpy")
def _initialize_tilt(inp, k, S, prm, cal, C, P, bias, mb, fvec, field_ok, t, J, Jinv, T33, Mb, var_e):
    """Fallback initialization without air data: tilt from the load factor taken as the
    gravity direction (``n = C_nb (0, 0, 1)`` when unaccelerated), heading by levelling the
    magnetic vector, diffuse covariance (``init_tilt_sigma_deg``, ``init_heading_sigma_deg``)."""
    nx, ny, nz = inp[k, IN_NF], inp[k, IN_NF + 1], inp[k, IN_NF + 2]
    if not (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz)):
        return False
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if abs(nn - 1.0) > 0.1:  # accelerating: the load factor is not the gravity direction
        return False
    roll = math.atan2(ny, nz)
    pitch = math.atan2(-nx, math.sqrt(ny * ny + nz * nz))
    hm_ok = field_ok and S[S_MAGHOLD_T] == S[S_MAGHOLD_T] and t - S[S_MAGHOLD_T] <= 0.25
    psi = 0.0
    if hm_ok:
        bh = np.empty(3)
        for j in range(3):
            bh[j] = S[S_MAGHOLD + j]
        psi = _level_heading(roll, pitch, bh, fvec)
    _dcm(roll, pitch, psi, C)
    for i in range(NX):
        for j in range(NX):
            P[i, j] = 0.0
    for i in range(3):
        bias[i] = 0.0
        mb[i] = 0.0
        P[3 + i, 3 + i] = prm[P_BIAS_SIGMA] ** 2
        P[6 + i, 6 + i] = prm[P_MB_SIGMA] ** 2 + cal[CAL_BVAR + i]
        for j in range(3):
            Mb[i, j] = 0.0
    _air_bias_prior(S, P, prm)
    var_e[0] = prm[P_INIT_TILT] ** 2
    var_e[1] = prm[P_INIT_TILT] ** 2
    var_e[2] = prm[P_INIT_HEADING] ** 2 if hm_ok else math.pi**2
    if not _set_attitude_cov(C, P, var_e, Mb, prm, J, Jinv, T33):
        return False
    S[S_INIT] = 1.0
    S[S_HEADING_SET] = 1.0 if hm_ok else 0.0
    S[S_FALLBACK] = 1.0
    return True


@njit(cache=True, error_model="numpy")
def _initialize(
    inp, k, S, prm, cal, C, P, bias, mb, x, fvec, field_ok, t, dt, Ct, y3, H3, R3, y1, H1, R1,
    PHt3, S3, L3, K3, w3, PHt1, S1, L1, K1, w1, drate, J, Jinv, T33, Mb, var_e, Jr, Jp, Jh, hdot,
):  # fmt: skip
    """Initialization without INS: provisional attitude from one sample of load-factor roll,
    air-data pitch and the levelled magnetic vector, then an iterated (Gauss-Newton) update
    with those three measurements from a diffuse attitude prior and the gyro-bias prior.

    Each iteration restarts from the prior (bias and magnetic bias at zero, attitude
    covariance diffuse) relinearized about the last attitude; the last one leaves the
    posterior covariance, with the roll/yaw-rate-bias correlation the roll measurement
    carries. Returns True if the filter was initialized.
    """
    tas = inp[k, IN_TAS]
    alpha = inp[k, IN_ALPHA]
    beta = inp[k, IN_BETA]
    ny = inp[k, IN_NF + 1]
    nz = inp[k, IN_NF + 2]
    gx, gy, gz = inp[k, IN_GYRO], inp[k, IN_GYRO + 1], inp[k, IN_GYRO + 2]
    phi0 = roll_from_load_factor(tas, alpha, beta, ny, nz, gx, gy, gz, drate)
    th0, dth = pitch_from_air_data(tas, alpha, beta, hdot, phi0)
    if not (math.isfinite(phi0) and math.isfinite(th0)) or abs(th0) >= prm[P_VERTICAL]:
        return False
    hm_ok = field_ok and S[S_MAGHOLD_T] == S[S_MAGHOLD_T] and t - S[S_MAGHOLD_T] <= 0.25
    nf = np.empty(3)
    sens = np.empty(6)
    for j in range(3):
        nf[j] = inp[k, IN_NF + j]
    hdd = S[S_HDD + 1] if S[S_HDD + 2] >= 10.0 and math.isfinite(nf[0]) else np.nan
    bh = np.empty(3)
    psi0 = 0.0
    if hm_ok:
        for j in range(3):
            bh[j] = S[S_MAGHOLD + j]
        psi0 = _level_heading(phi0, th0, bh, fvec)
    _dcm(phi0, th0, psi0, C)
    if hm_ok:
        b_sig2 = np.full(3, prm[P_BIAS_SIGMA] ** 2)
        _align_about_field(C, bh, fvec, phi0, th0, tas, alpha, beta, hdot, drate, prm, Ct, b_sig2, nf, hdd)
    dtf = dt if dt > 0.0 else 1.0 / 30.0
    gyro_var = prm[P_GYRO_PSD] / dtf
    # gyro-bias prior from the pre-alignment (least squares with the settings' prior)
    pre_b = np.zeros(3)
    pre_P = np.zeros((3, 3))
    use_pre = False
    if hm_ok and S[S_PRE + PRE_COUNT] >= 5.0:
        use_pre = _prealign_solution(S, prm, pre_b, pre_P)
    if use_pre:
        phi0 = roll_from_load_factor(tas, alpha, beta, ny, nz, gx - pre_b[0], gy - pre_b[1], gz - pre_b[2], drate)
        th0, dth = pitch_from_air_data(tas, alpha, beta, hdot, phi0)
        if not (math.isfinite(phi0) and math.isfinite(th0)):
            return False
        psi0 = _level_heading(phi0, th0, bh, fvec)
        _dcm(phi0, th0, psi0, C)
        b_sig2 = np.zeros(3)
        for j in range(3):
            b_sig2[j] = pre_P[j, j]
        _align_about_field(C, bh, fvec, phi0, th0, tas, alpha, beta, hdot, drate, prm, Ct, b_sig2, nf, hdd)
    iters = int(prm[P_INIT_ITER]) if hm_ok else 1
    for it in range(iters):
        for i in range(NX):
            x[i] = 0.0
            for j in range(NX):
                P[i, j] = 0.0
        for i in range(3):
            bias[i] = 0.0
            mb[i] = 0.0
            P[3 + i, 3 + i] = prm[P_BIAS_SIGMA] ** 2
            P[6 + i, 6 + i] = prm[P_MB_SIGMA] ** 2 + cal[CAL_BVAR + i]
        _air_bias_prior(S, P, prm)
        if use_pre:
            for i in range(3):
                bias[i] = pre_b[i]
                for j in range(3):
                    P[3 + i, 3 + j] = pre_P[i, j]
        for i in range(3):
            for j in range(3):
                Mb[i, j] = 0.0
        var_e[0] = prm[P_INIT_TILT] ** 2
        var_e[1] = prm[P_INIT_TILT] ** 2
        var_e[2] = prm[P_INIT_HEADING] ** 2 if hm_ok else math.pi**2
        if not _set_attitude_cov(C, P, var_e, Mb, prm, J, Jinv, T33):
            return False
        if hm_ok:
            mag_innovation(C, bh, mb, fvec, y3, H3)
            _mag_R(prm, cal, bh, C, 1.0, R3)
            _, used = correct_work(x, P, y3, H3, R3, np.inf, PHt3, S3, L3, K3, w3)
            if used:
                _fold(C, bias, mb, x, S, Ct)
        ro, pi_, he = euler_from_dcm_scalar(C)
        euler_jacobians(C, Jr, Jp, Jh)
        th, dth = pitch_from_air_data(tas, alpha, beta, hdot, ro)
        if math.isfinite(th):
            for j in range(NX):
                H1[0, j] = 0.0
            for j in range(3):
                H1[0, j] = Jp[j] - dth * Jr[j]
            air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, 0.0, 0.0, 0.0, sens)
            corr = 0.0
            for j in range(2):
                H1[0, I_AIR_BIAS + j] = sens[j]
                corr += sens[j] * S[S_AB + j]
            y1[0] = wrap_angle(th - pi_) - corr
            R1[0, 0] = (
                _sensor_fd_var(0, tas, alpha, beta, hdot, ny, nz, 0.0, 0.0, 0.0, ro, prm, drate)
                + prm[P_PITCH_FLOOR] ** 2
            )
            _, used = correct_work(x, P, y1, H1, R1, np.inf, PHt1, S1, L1, K1, w1)
            if used:
                _fold(C, bias, mb, x, S, Ct)
        ro, pi_, he = euler_from_dcm_scalar(C)
        euler_jacobians(C, Jr, Jp, Jh)
        ph = roll_from_load_factor(tas, alpha, beta, ny, nz, gx - bias[0], gy - bias[1], gz - bias[2], drate)
        if math.isfinite(ph):
            for j in range(3):
                H1[0, j] = Jr[j]
                H1[0, 3 + j] = drate[j]
                H1[0, 6 + j] = 0.0
            air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, gx - bias[0], gy - bias[1], gz - bias[2], sens)
            corr = 0.0
            for j in range(N_AIR):
                H1[0, I_AIR_BIAS + j] = sens[2 + j]
                corr += sens[2 + j] * S[S_AB + j]
            y1[0] = wrap_angle(ph - ro) - corr
            R1[0, 0] = (
                _sensor_fd_var(1, tas, alpha, beta, hdot, ny, nz, gx, gy, gz, ro, prm, drate)
                + prm[P_ROLL_FLOOR] ** 2
                + gyro_var * (drate[0] ** 2 + drate[1] ** 2 + drate[2] ** 2)
            )
            _, used = correct_work(x, P, y1, H1, R1, np.inf, PHt1, S1, L1, K1, w1)
            if used:
                _fold(C, bias, mb, x, S, Ct)
    S[S_INIT] = 1.0
    S[S_HEADING_SET] = 1.0 if hm_ok else 0.0
    return True


# ----------------------------------------------------------------------------- the kernel


@njit(cache=True, error_model="numpy")
def run_frames(inp, prm, cal, S, out, C_out, status, nis, W):
    """Run the EKF over ``inp`` (N, N_IN) from state ``S`` (updated in place).

    Writes ``out`` (N_OUT, N), ``C_out`` (N, 9), ``status`` (N, 3) int8 and ``nis`` (N, 3).
    ``W`` is a work buffer of at least N_WORK floats (see :func:`new_work`).
    """
    n = inp.shape[0]
    # ---- work arrays (allocated once per call)
    # views into the caller's work buffer W (no allocation in the frame loop)
    o = 0
    C = W[o : o + 9].reshape((3, 3))
    o += 9
    Ct = W[o : o + 9].reshape((3, 3))
    o += 9
    P = W[o : o + NX * NX].reshape((NX, NX))
    o += NX * NX
    bias = W[o : o + 3]
    o += 3
    mb = W[o : o + 3]
    o += 3
    x = W[o : o + NX]
    o += NX
    w = W[o : o + 3]
    o += 3
    wa = W[o : o + 3]
    o += 3
    Phi_a = W[o : o + 9].reshape((3, 3))
    o += 9
    Phi_b = W[o : o + 9].reshape((3, 3))
    o += 9
    M39 = W[o : o + 3 * NX].reshape((3, NX))
    o += 3 * NX
    y3 = W[o : o + 3]
    o += 3
    H3 = W[o : o + 3 * NX].reshape((3, NX))
    o += 3 * NX
    R3 = W[o : o + 9].reshape((3, 3))
    o += 9
    y1 = W[o : o + 1]
    o += 1
    H1 = W[o : o + NX].reshape((1, NX))
    o += NX
    R1 = W[o : o + 1].reshape((1, 1))
    o += 1
    PHt3 = W[o : o + 3 * NX].reshape((NX, 3))
    o += 3 * NX
    S3 = W[o : o + 9].reshape((3, 3))
    o += 9
    L3 = W[o : o + 9].reshape((3, 3))
    o += 9
    K3 = W[o : o + 3 * NX].reshape((NX, 3))
    o += 3 * NX
    w3 = W[o : o + 3]
    o += 3
    PHt1 = W[o : o + NX].reshape((NX, 1))
    o += NX
    S1 = W[o : o + 1].reshape((1, 1))
    o += 1
    L1 = W[o : o + 1].reshape((1, 1))
    o += 1
    K1 = W[o : o + NX].reshape((NX, 1))
    o += NX
    w1 = W[o : o + 1]
    o += 1
    bcal = W[o : o + 3]
    o += 3
    fvec = W[o : o + 3]
    o += 3
    drate = W[o : o + 3]
    o += 3
    J = W[o : o + 9].reshape((3, 3))
    o += 9
    Jinv = W[o : o + 9].reshape((3, 3))
    o += 9
    T33 = W[o : o + 9].reshape((3, 3))
    o += 9
    Mb = W[o : o + 9].reshape((3, 3))
    o += 9
    var_e = W[o : o + 3]
    o += 3
    Jr = W[o : o + 3]
    o += 3
    Jp = W[o : o + 3]
    o += 3
    Jh = W[o : o + 3]
    o += 3
    Mcal = W[o : o + 9].reshape((3, 3))
    o += 9
    R3g = W[o : o + 9].reshape((3, 3))
    o += 9
    for i in range(NX):
        x[i] = 0.0
    for i in range(3):
        for j in range(3):
            R3[i, j] = 0.0
            Mb[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            Mcal[i, j] = cal[CAL_M + 3 * i + j]
    # ---- load state
    for i in range(3):
        for j in range(3):
            C[i, j] = S[S_C + 3 * i + j]
        bias[i] = S[S_BIAS + i]
        mb[i] = S[S_MB + i]
    for i in range(NX):
        for j in range(NX):
            P[i, j] = S[S_P + NX * i + j]
    instantaneous = prm[P_GYRO_SAMPLING] == 1.0

    for k in range(n):
        t = inp[k, IN_T]
        for g in range(3):
            nis[k, g] = np.nan
        # ---------------------------------------------------------- 1. propagation
        g_ok = True
        for j in range(3):
            if not math.isfinite(inp[k, IN_GYRO + j]):
                g_ok = False
        dt = 0.0
        if S[S_STARTED] == 1.0:
            dt = t - S[S_T]
            if not (dt > 0.0):
                dt = 0.0
        if g_ok:
            for j in range(3):
                wa[j] = (S[S_W + j] if instantaneous else inp[k, IN_GYRO + j]) - bias[j]
                w[j] = inp[k, IN_GYRO + j] - bias[j]
            if S[S_STARTED] == 0.0 or S[S_W] != S[S_W]:
                for j in range(3):
                    wa[j] = w[j]
        else:
            for j in range(3):
                w[j] = S[S_W + j] - bias[j] if math.isfinite(S[S_W + j]) else 0.0
                wa[j] = w[j]
        if S[S_INIT] == 1.0 and dt > 0.0:
            nsub = int(math.ceil(dt / prm[P_MAX_STEP]))
            if nsub < 1:
                nsub = 1
            h = dt / nsub
            for _ in range(nsub):
                rk2_step(C, wa, w, h, Ct)
                orthonormalize_inplace(Ct)
                _copy33(Ct, C)
                _predict(P, C, w, h, prm, not g_ok, Phi_a, Phi_b, M39)
                for j in range(3):
                    wa[j] = w[j]
        if g_ok:
            for j in range(3):
                S[S_W + j] = inp[k, IN_GYRO + j]
        if S[S_STARTED] == 0.0:
            S[S_T_FIRST] = t
        S[S_STARTED] = 1.0
        S[S_T] = t
        # body rate (bias-corrected) for the measurements
        p_, q_, r_ = w[0], w[1], w[2]

        # ---------------------------------------------------------- 2. auxiliary filters
        alt = inp[k, IN_ALT]
        if math.isfinite(alt):
            if S[S_BARO + 2] == 0.0:
                S[S_BARO_T0] = t
            _fading_filter(S, S_BARO, alt, t, prm[P_BARO_TIME])
        tas = inp[k, IN_TAS]
        alpha = inp[k, IN_ALPHA]
        beta = inp[k, IN_BETA]
        air_new = math.isfinite(tas) and math.isfinite(alpha)
        if air_new:
            # the air-data sample interval (blocks count samples against the sensor's rate)
            last = S[S_AIR_LAST]
            if last == last and 0.0 < t - last <= 1.0:
                if S[S_AIR_DT] == S[S_AIR_DT]:
                    S[S_AIR_DT] += 0.05 * ((t - last) - S[S_AIR_DT])
                else:
                    S[S_AIR_DT] = t - last
            S[S_AIR_LAST] = t
            _fading_filter(S, S_TAS_F, tas, t, prm[P_SMOOTH_TIME])
            _fading_filter(S, S_ALPHA_F, alpha, t, prm[P_SMOOTH_TIME])
        hdot = inp[k, IN_ALT_RATE]
        if not math.isfinite(hdot):
            hdot = np.nan
            # the filter has settled after two time constants of samples
            if S[S_BARO + 2] >= 3.0 and t - S[S_BARO + 3] < 1.0 and t - S[S_BARO_T0] >= 2.0 * prm[P_BARO_TIME]:
                hdot = S[S_BARO + 1]
        ny = inp[k, IN_NF + 1]
        nz = inp[k, IN_NF + 2]
        if math.isfinite(hdot):
            _fading_filter(S, S_HDD, hdot, t, prm[P_BARO_TIME])

        # ---------------------------------------------------------- 3. sample validity
        # pitch sample
        pitch_state = ST_NO_SAMPLE
        if air_new:
            if not math.isfinite(beta):
                pitch_state = ST_INVALID
            elif not math.isfinite(hdot):
                pitch_state = ST_NO_SAMPLE
            elif tas < prm[P_TAS_MIN] or abs(alpha) > prm[P_ALPHA_MAX] or abs(beta) > prm[P_ALPHA_MAX] or abs(hdot) >= tas:
                pitch_state = ST_INVALID
            else:
                pitch_state = ST_USED
        roll_state = ST_NO_SAMPLE
        if air_new and math.isfinite(ny) and math.isfinite(nz):
            if not (math.isfinite(beta) and g_ok):
                roll_state = ST_INVALID
            elif tas < prm[P_TAS_MIN] or abs(alpha) > prm[P_ALPHA_MAX] or abs(beta) > prm[P_ALPHA_MAX]:
                roll_state = ST_INVALID
            else:
                roll_state = ST_USED
                smooth_ok = S[S_TAS_F + 2] >= 3.0
                if (
                    abs(ny) > prm[P_NY_MAX]
                    or abs(beta) > prm[P_BETA_MAX]
                    or abs(p_) > prm[P_P_MAX]
                    or not smooth_ok
                    or abs(S[S_TAS_F + 1]) > prm[P_VDOT_MAX]
                    or abs(S[S_ALPHA_F + 1]) > prm[P_ADOT_MAX]
                ):
                    roll_state = ST_CONDITIONS
        typical = True  # this frame's load-factor roll is typical of the last seconds
        if S[S_INIT] == 0.0:
            if not g_ok or math.sqrt(p_ * p_ + q_ * q_ + r_ * r_) > 2.0 * prm[P_INIT_RATE_MAX]:
                S[S_INITSTAT + 2] = 0.0  # maneuvering: start the statistics again (as the pre-alignment)
            elif pitch_state == ST_USED and roll_state == ST_USED:
                typical = _init_roll_typical(S, t, tas, alpha, beta, ny, nz, inp[k, IN_GYRO],
                                             inp[k, IN_GYRO + 1], inp[k, IN_GYRO + 2], prm, drate)

        # ---------------------------------------------------------- 4. initialization
        mag_ok = True
        for j in range(3):
            if not (math.isfinite(inp[k, IN_MAG + j])):
                mag_ok = False
        field_ok = True
        for j in range(3):
            fvec[j] = inp[k, IN_FIELD + j]
            if not math.isfinite(fvec[j]):
                field_ok = False
        if mag_ok:
            for i in range(3):
                bcal[i] = (
                    inp[k, IN_MAG + i]
                    - cal[CAL_BIAS + i]
                    - (Mcal[i, 0] * inp[k, IN_MAG] + Mcal[i, 1] * inp[k, IN_MAG + 1] + Mcal[i, 2] * inp[k, IN_MAG + 2])
                )
                S[S_MAGHOLD + i] = bcal[i]
            S[S_MAGHOLD_T] = t
        init_frame = False
        omag0 = math.sqrt(p_ * p_ + q_ * q_ + r_ * r_)
        pre_ready = True
        if S[S_INIT] == 0.0 and prm[P_PREALIGN] > 0.0:
            pre_ready = _prealign(S, inp, k, t, g_ok, mag_ok, omag0, prm)
            if not (S[S_MAGHOLD_T] == S[S_MAGHOLD_T] and t - S[S_MAGHOLD_T] <= 1.0):
                pre_ready = True  # no magnetic detector (now): initialize without it
                typical = True  # nor a pre-alignment bias for an atypical roll sample to spoil
        if (S[S_INIT] == 0.0 and pitch_state == ST_USED and roll_state == ST_USED and omag0 < prm[P_INIT_RATE_MAX]
                and pre_ready and typical):
            init_frame = _initialize(
                inp, k, S, prm, cal, C, P, bias, mb, x, fvec, field_ok, t, dt, Ct, y3, H3, R3, y1, H1, R1,
                PHt3, S3, L3, K3, w3, PHt1, S1, L1, K1, w1, drate, J, Jinv, T33, Mb, var_e, Jr, Jp, Jh, hdot,
            )  # fmt: skip

        if (
            S[S_INIT] == 0.0
            and prm[P_INIT_FALLBACK] > 0.0
            and t - S[S_T_FIRST] >= prm[P_INIT_FALLBACK]
            and g_ok
            and omag0 < prm[P_INIT_RATE_MAX]
        ):
            init_frame = _initialize_tilt(inp, k, S, prm, cal, C, P, bias, mb, fvec, field_ok, t, J, Jinv, T33, Mb, var_e)
        if init_frame:
            S[S_T_INIT] = t

        # ---------------------------------------------------------- 5. measurement updates
        aligned_now = _is_aligned(S, t)
        st_mag = ST_NO_SAMPLE
        if mag_ok and init_frame:
            st_mag = ST_ALIGNING
        elif mag_ok:
            if not field_ok:
                st_mag = ST_INVALID
            elif S[S_INIT] == 0.0:
                st_mag = ST_ALIGNING
            elif S[S_HEADING_SET] == 0.0:
                # first magnetic sample after an initialization without one: set heading
                for j in range(3):
                    y3[j] = bcal[j] - mb[j]
                ro, pi_, he = euler_from_dcm_scalar(C)
                psi0 = _level_heading(ro, pi_, y3, fvec)
                euler_jacobians(C, Jr, Jp, Jh)
                vr = _quad3(Jr, P)
                vp = _quad3(Jp, P)
                _dcm(ro, pi_, psi0, C)
                for i in range(3):
                    for j in range(3):
                        Mb[i, j] = 0.0
                var_e[0] = vr
                var_e[1] = vp
                var_e[2] = prm[P_INIT_HEADING] ** 2
                if _set_attitude_cov(C, P, var_e, Mb, prm, J, Jinv, T33):
                    S[S_HEADING_SET] = 1.0
                st_mag = ST_ALIGNING
            else:
                bnorm = 0.0
                fnorm = 0.0
                for j in range(3):
                    y3[j] = bcal[j] - mb[j]
                    bnorm += y3[j] ** 2
                    fnorm += fvec[j] ** 2
                bnorm = math.sqrt(bnorm)
                fnorm = math.sqrt(fnorm)
                st_mag = ST_USED
                if fnorm <= 0.0 or bnorm <= 0.0:
                    st_mag = ST_INVALID
                elif abs(bnorm - fnorm) > prm[P_STRENGTH_TOL] * fnorm:
                    st_mag = ST_DISTURBANCE
                elif aligned_now:
                    down = C[2, 0] * y3[0] + C[2, 1] * y3[1] + C[2, 2] * y3[2]
                    dip_m = math.asin(max(-1.0, min(1.0, down / bnorm)))
                    dip_f = math.asin(max(-1.0, min(1.0, fvec[2] / fnorm)))
                    tilt = math.sqrt(max(P[0, 0] + P[1, 1], 0.0))
                    if abs(dip_m - dip_f) > prm[P_DIP_TOL] + 3.0 * tilt:
                        # a dip mismatch that lasts is the attitude's fault, not a disturbance:
                        # after reopen_after_s the sample goes on to the chi-square gate,
                        # which re-opens at once.
                        d0 = S[S_DIPREJ]
                        if d0 != d0:
                            S[S_DIPREJ] = t
                            st_mag = ST_DISTURBANCE
                        elif t - d0 < prm[P_REOPEN]:
                            st_mag = ST_DISTURBANCE
                        else:
                            r0 = S[S_REJ_START + G_MAG]
                            if r0 != r0 or r0 > t - prm[P_REOPEN]:
                                S[S_REJ_START + G_MAG] = t - prm[P_REOPEN]
                    else:
                        S[S_DIPREJ] = np.nan
                if st_mag == ST_USED:
                    mag_innovation(C, bcal, mb, fvec, y3, H3)
                    dtm = t - S[S_LAST_MAG_T] if S[S_LAST_MAG_T] == S[S_LAST_MAG_T] else 1.0 / 30.0
                    if not (dtm > 0.0):
                        dtm = 1.0 / 30.0
                    infl = prm[P_FIELD_TIME] / dtm
                    if infl < 1.0:
                        infl = 1.0
                    _mag_R(prm, cal, bcal, C, infl, R3)  # the gain's: slow errors inflated
                    if prm[P_MAG_GATE] == 1.0:  # the per-sample gate's: one sample's variance
                        _mag_R(prm, cal, bcal, C, 1.0, R3g)
                    gate = prm[P_CHI2_MAG] if aligned_now else np.inf
                    st_mag = _gated_update(
                        x, P, y3, H3, R3, R3g, gate, t, S, G_MAG, prm, nis, k, PHt3, S3, L3, K3, w3, 3.0
                    )
                    if st_mag == ST_USED:
                        _fold(C, bias, mb, x, S, Ct)
                        S[S_DIPREJ] = np.nan
                    if not aligned_now:
                        st_mag = ST_ALIGNING
        if mag_ok:
            S[S_LAST_MAG_T] = t

        st_pitch = pitch_state
        st_roll = roll_state
        if S[S_INIT] == 1.0:
            ro, pi_, he = euler_from_dcm_scalar(C)
            omag = math.sqrt(p_ * p_ + q_ * q_ + r_ * r_)
            # maneuver indicators for the block noise (sensor lags): vertical acceleration
            # from the hdot filter, smoothed alpha rate
            hdd_now = S[S_HDD + 1] if S[S_HDD + 2] >= 3.0 else 0.0
            # only the vertical acceleration beyond a dead zone counts (calm climbs,
            # descents and turns keep the air-data pitch's full weight)
            hdd_now = abs(hdd_now) - prm[P_HDD_DEAD]
            if hdd_now < 0.0:
                hdd_now = 0.0
            adot_now = S[S_ALPHA_F + 1] if S[S_ALPHA_F + 2] >= 3.0 else 0.0
            # -- pitch sample -> block
            if pitch_state == ST_USED:
                if abs(pi_) > prm[P_PITCH_MAX] or omag > prm[P_PITCH_RATE_MAX]:
                    st_pitch = ST_CONDITIONS
                else:
                    th, dth = pitch_from_air_data(tas, alpha, beta, hdot, ro)
                    if math.isfinite(th):
                        _accumulate(S, S_BLOCK, t, wrap_angle(th - pi_), tas, alpha, beta, hdot, ny, nz, p_, q_, r_,
                                    hdd_now, adot_now)
                    else:
                        st_pitch = ST_INVALID
            if roll_state == ST_USED:
                if abs(pi_) > prm[P_VERTICAL]:
                    st_roll = ST_CONDITIONS
                else:
                    ph = roll_from_load_factor(tas, alpha, beta, ny, nz, p_, q_, r_, drate)
                    if math.isfinite(ph):
                        _accumulate(S, S_BLOCK + B_SIZE, t, wrap_angle(ph - ro), tas, alpha, beta, hdot, ny, nz, p_, q_, r_,
                                    hdd_now, adot_now)
                    else:
                        st_roll = ST_INVALID
            # -- block completion
            for blk in range(2):
                base_i = S_BLOCK + blk * B_SIZE
                t0 = S[base_i + B_T0]
                if t0 == t0:
                    S[base_i + B_FRAMES] += 1.0
                    if t - t0 >= prm[P_BLOCK] - 0.5 * max(dt, 1e-6):
                        res = _finish_block(
                            blk, S, base_i, C, t, prm, x, P, y1, H1, R1, nis, k, aligned_now, drate,
                            Jr, Jp, Jh, PHt1, S1, L1, K1, w1,
                        )  # fmt: skip
                        if res == ST_USED:
                            _fold(C, bias, mb, x, S, Ct)
                        if res >= 0:
                            if blk == 0:
                                st_pitch = res
                            else:
                                st_roll = res
                        S[base_i + B_T0] = np.nan
        aligned_now = _is_aligned(S, t)
        if not aligned_now:
            st_mag = ST_ALIGNING
            st_pitch = ST_ALIGNING
            st_roll = ST_ALIGNING
        status[k, G_MAG] = st_mag
        status[k, G_PITCH] = st_pitch
        status[k, G_ROLL] = st_roll

        # ---------------------------------------------------------- 6. outputs
        if S[S_INIT] == 1.0:
            health = C[0, 0] + C[1, 1] + C[2, 2] + bias[0] + bias[1] + bias[2] + mb[0] + mb[1] + mb[2]
            for i in range(NX):
                if not (P[i, i] >= 0.0):
                    health = np.nan
                health += P[i, i]
            if not math.isfinite(health):
                # numerical breakdown (should not happen): start again with a new alignment
                S[S_INIT] = 0.0
                S[S_HEADING_SET] = 0.0
                S[S_FALLBACK] = 0.0
                for g in range(3):
                    S[S_NUSED + g] = 0.0
                    S[S_REJ_START + g] = np.nan
                S[S_BLOCK + B_T0] = np.nan
                S[S_BLOCK + B_SIZE + B_T0] = np.nan
                aligned_now = False
                for g in range(3):
                    status[k, g] = ST_ALIGNING
        if S[S_INIT] == 1.0:
            ro, pi_, he = euler_from_dcm_scalar(C)
            out[O_ROLL, k] = ro
            out[O_PITCH, k] = pi_
            out[O_HEADING, k] = he
            if field_ok:
                out[O_MAG_HEADING, k] = wrap_angle(he - math.atan2(fvec[1], fvec[0]))
            else:
                out[O_MAG_HEADING, k] = np.nan
            euler_jacobians(C, Jr, Jp, Jh)
            out[O_ROLL_SIGMA, k] = math.sqrt(max(_quad3(Jr, P), 0.0))
            out[O_PITCH_SIGMA, k] = math.sqrt(max(_quad3(Jp, P), 0.0))
            out[O_HEADING_SIGMA, k] = math.sqrt(max(_quad3(Jh, P), 0.0)) if S[S_HEADING_SET] == 1.0 else np.inf
            for j in range(3):
                out[O_GYRO_BIAS + j, k] = bias[j]
                out[O_MAG_BIAS + j, k] = mb[j]
            for j in range(N_AIR):
                out[O_AIR_BIAS + j, k] = S[S_AB + j]
            for i in range(3):
                for j in range(3):
                    C_out[k, 3 * i + j] = C[i, j]
        else:
            for j in range(N_OUT):
                out[j, k] = np.nan
            for j in range(9):
                C_out[k, j] = np.nan
        out[O_ALIGNED, k] = 1.0 if aligned_now else 0.0

    # ---- store state
    for i in range(3):
        for j in range(3):
            S[S_C + 3 * i + j] = C[i, j]
        S[S_BIAS + i] = bias[i]
        S[S_MB + i] = mb[i]
    for i in range(NX):
        for j in range(NX):
            S[S_P + NX * i + j] = P[i, j]


@njit(cache=True, error_model="numpy")
def _accumulate(S, b, t, d, tas, alpha, beta, hdot, ny, nz, p, q, r, hdd, adot):
    if S[b + B_T0] != S[b + B_T0]:
        S[b + B_T0] = t
        for j in range(1, B_SIZE):
            S[b + j] = 0.0
    S[b + B_N] += 1.0
    S[b + B_SD] += d
    S[b + B_SD2] += d * d
    S[b + B_ST] += t
    S[b + B_IN + 0] += tas
    S[b + B_IN + 1] += alpha
    S[b + B_IN + 2] += beta
    S[b + B_IN + 3] += hdot if hdot == hdot else 0.0
    S[b + B_IN + 4] += ny
    S[b + B_IN + 5] += nz
    S[b + B_IN + 6] += p
    S[b + B_IN + 7] += q
    S[b + B_IN + 8] += r
    for j in range(6):
        S[b + B_X + j] += S[S_XCUM + j]
    S[b + B_W2] += p * p
    S[b + B_W2 + 1] += q * q
    S[b + B_W2 + 2] += r * r
    S[b + B_HDD2] += hdd * hdd if hdd == hdd else 0.0
    S[b + B_AD2] += adot * adot if adot == adot else 0.0
    S[b + B_BETA2] += beta * beta


@njit(cache=True, error_model="numpy")
def _gated_update(x, P, y, H, R, Rg, gate, t, S, g, prm, nis, k, PHt, Sm, L, K, wv, dof):
    """Chi-square-gated update with re-opening after a sustained run of rejections.

    Three measurements (the magnetic vector) are gated against ``Rg``, one sample's
    variance, and updated with ``R`` (slow errors inflated; :func:`correct3_gated_by`);
    one measurement uses ``R`` for both. The NIS stored and used to scale the covariance
    at a re-opening is the one against the gain's covariance, as before the split. A magnetic rejection run that begins with a
    step of the innovation (more than ``mag_step_nT`` from the last accepted one, the
    magnetic vector in use for ``reopen_step_s``) is the sensor's, not the state's: its
    samples are held out until the innovation is back within the step of the last
    accepted one (and passes the gate), and it re-opens after ``reopen_step_s`` instead
    of ``reopen_after_s``.
    """
    per_sample = g == G_MAG and prm[P_MAG_GATE] == 1.0
    if per_sample:
        hold = False
        if S[S_MAG_STEP] == 1.0:
            # during a step's run the sample must also be back within the step of the
            # last accepted innovation: the state's own growing uncertainty would let the
            # offset through after a while (then the step's end would look like a step)
            jump = 0.0
            for j in range(3):
                jump += (y[j] - S[S_MAG_YPREV + j]) ** 2
            hold = jump > prm[P_MAG_STEP] ** 2
        # the per-sample model can be too optimistic (a poorly calibrated detector): the
        # gate's variance is scaled by the fading mean of the NIS per dof (never below 1),
        # which held-out samples of a step do not feed
        f_cons = S[S_MAG_CONS] if S[S_MAG_CONS] > 1.0 else 1.0
        for i in range(3):
            for j in range(3):
                Rg[i, j] *= f_cons
        val_gate, val, used = correct3_gated_by(x, P, y, H, R, Rg, -np.inf if hold else gate, PHt, Sm, L, K, wv)
        if val_gate != val_gate:
            val = np.nan
    else:
        val, used = correct_work(x, P, y, H, R, gate, PHt, Sm, L, K, wv)
        val_gate = val
        f_cons = 1.0
    # reported: the NIS against the gain's covariance (the monitor's health rules are
    # tuned on it); the magnetic gate decided on the per-sample one
    nis[k, g] = val
    if used:
        S[S_REJ_START + g] = np.nan
        S[S_NUSED + g] += 1.0
        if per_sample:
            for j in range(3):
                S[S_MAG_YPREV + j] = y[j]
            if S[S_MAG_T0] != S[S_MAG_T0]:
                S[S_MAG_T0] = t
            S[S_MAG_STEP] = 0.0
            _feed_consistency(S, t, prm, val_gate * f_cons / 3.0)
        return ST_USED
    if not (val == val):
        return ST_INVALID
    r0 = S[S_REJ_START + g]
    if r0 != r0:
        S[S_REJ_START + g] = t
        if per_sample:
            S[S_MAG_STEP] = 0.0
            t0 = S[S_MAG_T0]
            # a step is the sensor's only if the sensor matched its model before it (a poorly
            # calibrated detector, whose gate had to widen, jumps all the time)
            if (prm[P_MAG_STEP] > 0.0 and t0 == t0 and t - t0 >= prm[P_REOPEN_STEP]
                    and S[S_MAG_CONS] <= STEP_MAX_CONS):
                jump = 0.0
                for j in range(3):
                    jump += (y[j] - S[S_MAG_YPREV + j]) ** 2
                if jump > prm[P_MAG_STEP] ** 2:
                    S[S_MAG_STEP] = 1.0
            if S[S_MAG_STEP] == 0.0:
                _feed_consistency(S, t, prm, val_gate * f_cons / 3.0)
        return ST_CHI2
    wait = prm[P_REOPEN]
    if per_sample:
        if S[S_MAG_STEP] == 1.0:
            wait = prm[P_REOPEN_STEP]
        else:
            _feed_consistency(S, t, prm, val_gate * f_cons / 3.0)
    if t - r0 >= wait:
        # re-open: make the rejected innovation plausible by scaling up the attitude and
        # gyro-bias covariance, then apply it without the gate.
        f = val / dof
        if f < 1.0:
            f = 1.0
        _scale_rows(P, f)
        val2, used2 = correct_work(x, P, y, H, R, np.inf, PHt, Sm, L, K, wv)
        S[S_REJ_START + g] = np.nan
        if per_sample:
            S[S_MAG_STEP] = 0.0
            S[S_MAG_T0] = np.nan  # a new run of use begins
        if used2:
            S[S_NUSED + g] += 1.0
            return ST_USED
        return ST_INVALID
    return ST_CHI2


@njit(cache=True, error_model="numpy")
def _feed_consistency(S, t, prm, e):
    """Fading mean (``mag_gate_adapt_time_s``) of the magnetic NIS per dof against one
    sample's modelled variance, each sample counted at most 100; fed by the samples that
    are used or rejected as the state's (never by a step's held-out samples)."""
    if not (prm[P_GATE_ADAPT] > 0.0) or e != e:
        return
    if e > 100.0:
        e = 100.0
    dtm = t - S[S_LAST_MAG_T] if S[S_LAST_MAG_T] == S[S_LAST_MAG_T] else 0.1
    a = dtm / prm[P_GATE_ADAPT]
    if a > 1.0:
        a = 1.0
    if a > 0.0:
        S[S_MAG_CONS] += a * (e - S[S_MAG_CONS])


@njit(cache=True, error_model="numpy")
def _sample_var(sum_sq, mean, n):
    """Sample variance from the sum of squares and the mean of n > 1 values (>= 0)."""
    v = (sum_sq - n * mean * mean) / (n - 1.0)
    return v if v > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def _finish_block(blk, S, b, C, t, prm, x, P, y1, H1, R1, nis, k, aligned, drate, Jr, Jp, Jh, PHt, Sm, L, K, wv):
    """Turn an averaging block into one scalar update. Returns a status (or -1: none)."""
    sens = np.empty(6)
    nb = S[b + B_N]
    # samples the block could have held: its frames, or fewer when the air data are slower
    # than the frames (10 Hz air data at 30 Hz frames: a third)
    expected = S[b + B_FRAMES]
    adt = S[S_AIR_DT]
    if adt == adt and adt > 0.0:
        e2 = (t - S[b + B_T0]) / adt + 1.0
        if e2 < expected:
            expected = e2
    if nb < 2.0 or nb < prm[P_BLOCK_MIN] * expected:
        return ST_CONDITIONS
    mean_d = S[b + B_SD] / nb
    var_d = _sample_var(S[b + B_SD2], mean_d, nb)
    tbar = S[b + B_ST] / nb
    tas = S[b + B_IN + 0] / nb
    alpha = S[b + B_IN + 1] / nb
    beta = S[b + B_IN + 2] / nb
    hdot = S[b + B_IN + 3] / nb
    ny = S[b + B_IN + 4] / nb
    nz = S[b + B_IN + 5] / nb
    p = S[b + B_IN + 6] / nb
    q = S[b + B_IN + 7] / nb
    r = S[b + B_IN + 8] / nb
    ro, pi_, he = euler_from_dcm_scalar(C)
    euler_jacobians(C, Jr, Jp, Jh)
    for j in range(NX):
        H1[0, j] = 0.0
    if blk == 0:
        th, dth = pitch_from_air_data(tas, alpha, beta, hdot, ro)
        if not math.isfinite(th):
            return ST_INVALID
        for j in range(3):
            H1[0, j] = Jp[j] - dth * Jr[j]
        air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, p, q, r, sens)
        for j in range(2):
            H1[0, I_AIR_BIAS + j] = sens[j]
        floor = prm[P_PITCH_FLOOR]
    else:
        ph = roll_from_load_factor(tas, alpha, beta, ny, nz, p, q, r, drate)
        if not math.isfinite(ph):
            return ST_INVALID
        for j in range(3):
            H1[0, j] = Jr[j]
            H1[0, 3 + j] = drate[j]
        air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, p, q, r, sens)
        for j in range(N_AIR):
            H1[0, I_AIR_BIAS + j] = sens[2 + j]
        floor = prm[P_ROLL_FLOOR]
    # refer the block mean to the current nominal state: corrections applied since each
    # sample, and the attitude drift a bias error causes since the mean sample time.
    corr = 0.0
    for j in range(6):
        corr += H1[0, j] * (S[S_XCUM + j] - S[b + B_X + j] / nb)
    for j in range(N_AIR):
        corr += H1[0, I_AIR_BIAS + j] * S[S_AB + j]
    y1[0] = mean_d - corr
    lag = t - tbar
    for j in range(3):
        H1[0, 3 + j] -= H1[0, j] * lag
    spec = _sensor_fd_var(blk, tas, alpha, beta, hdot, ny, nz, p, q, r, ro, prm, drate)
    infl = prm[P_AIR_TIME] / prm[P_BLOCK]
    if infl < 1.0:
        infl = 1.0
    # unsteady flight: sensor lags and the neglected derivatives (dV/dt, d alpha/dt) make
    # errors that grow with the change of the rates inside the block, correlated like the
    # systematic errors: (air_data_lag_s * rate spread)^2
    var_w = 0.0
    for j in range(3):
        mw = S[b + B_IN + 6 + j] / nb
        vw = S[b + B_W2 + j] / nb - mw * mw
        if vw > 0.0:
            var_w += vw
    lag_var = prm[P_AIR_LAG] ** 2 * var_w
    # sensor lags in maneuvers (settings vane_lag_s, hdot_lag_s): vane lag
    # times the alpha rate; for the pitch also the altitude-rate lag times the vertical
    # acceleration (d theta_m / d hdot = 1/(|V| cos theta))
    sa = sens[0] if blk == 0 else sens[2]
    lag_var += prm[P_VANE_LAG] ** 2 * (S[b + B_AD2] / nb) * sa * sa
    if blk == 0:
        ct = math.cos(pi_)
        if ct < 0.3:
            ct = 0.3
        lag_var += prm[P_HDOT_LAG] ** 2 * (S[b + B_HDD2] / nb) / (tas * ct) ** 2
    R1[0, 0] = prm[P_SPREAD_GAIN] * var_d / nb + (spec + floor * floor + lag_var) * infl
    gate = prm[P_CHI2_ANGLE] if aligned else np.inf
    g = G_PITCH if blk == 0 else G_ROLL
    res = _gated_update(x, P, y1, H1, R1, R1, gate, t, S, g, prm, nis, k, PHt, Sm, L, K, wv, 1.0)
    if blk == 1 and prm[P_COORD_BETA] > 0.0 and P[I_AIR_BIAS + 1, I_AIR_BIAS + 1] > 0.0:
        # coordinated flight (the roll block's conditions): the true sideslip is ~0, so the
        # block's mean vane reading measures the vane bias (docs/estimator.md section 3a)
        # (own small buffers: y1, H1, R1 keep the roll block's update for the caller)
        H2 = np.zeros((1, NX))
        H2[0, I_AIR_BIAS + 1] = 1.0
        y2 = np.empty(1)
        y2[0] = beta - S[S_AB + 1] - x[I_AIR_BIAS + 1]
        R2 = np.empty((1, 1))
        R2[0, 0] = prm[P_COORD_BETA] ** 2 * infl + prm[P_SPREAD_GAIN] * _sample_var(S[b + B_BETA2], beta, nb) / nb
        _, used = correct_work(x, P, y2, H2, R2, gate, PHt, Sm, L, K, wv)
        if used and res != ST_USED:
            res = ST_USED
    return res
