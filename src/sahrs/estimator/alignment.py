"""Initialization without the INS (docs/estimator.md section 5).

Before the first estimate: the gyro bias from the rotation of the magnetic vector
(pre-alignment, :func:`prealign`), a provisional attitude from one sample of air-data
pitch, load-factor roll and the levelled magnetic vector (:func:`align_about_field`), then
an iterated update from a diffuse prior (:func:`initialize`); without air data, the tilt
from the load factor as a gravity vector (:func:`initialize_tilt`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs.estimator.blocks import PITCH_BLOCK, ROLL_BLOCK, sensor_fd_var
from sahrs.estimator.errorstate import bias_prior, fold, reset_prior, set_attitude_cov
from sahrs.estimator.gating import correct_group
from sahrs.estimator.magnetic import level_heading, mag_R
from sahrs.estimator.measurements import (
    G0,
    air_data_sensitivities,
    euler_jacobians,
    mag_innovation,
    pitch_from_air_data,
    pitch_row,
    roll_from_load_factor,
    roll_row,
)
from sahrs.estimator.state import G_MAG, G_PITCH, G_ROLL, N_AIR
from sahrs.estimator.supervisor import restore_kept
from sahrs.propagation import copy33, dcm_from_euler_into, euler_from_dcm_scalar, inv3, matmul3, rotation_about_axis
from sahrs.rotation import wrap_angle


@njit(cache=True, error_model="numpy")
def _prealign_start(st, t):
    st.pre_t0 = t
    st.pre_last_t = t
    st.pre_count = 0.0
    st.pre_wt = 0.0
    for i in range(3):
        st.pre_rhs[i] = 0.0
        st.pre_S[i] = 0.0
        st.pre_D[i] = 0.0
        st.pre_wsum[i] = 0.0
        st.pre_b0[i] = st.mag_hold[i]
        st.pre_bprev[i] = st.mag_hold[i]
        for j in range(3):
            st.pre_N[i, j] = 0.0


@njit(cache=True, error_model="numpy")
def _prealign_sample(st):
    """Add the interval since the last magnetic sample to S and D (trapezoid rule on the
    field, second order like the propagation) and the sample's equation to the normal
    equations (``A = -[S]x``)."""
    h = st.mag_hold
    T = st.pre_wt
    m0 = 0.5 * (h[0] + st.pre_bprev[0])
    m1 = 0.5 * (h[1] + st.pre_bprev[1])
    m2 = 0.5 * (h[2] + st.pre_bprev[2])
    w0, w1, w2 = st.pre_wsum[0], st.pre_wsum[1], st.pre_wsum[2]  # omega dt
    st.pre_S[0] += m0 * T
    st.pre_S[1] += m1 * T
    st.pre_S[2] += m2 * T
    st.pre_D[0] += w1 * m2 - w2 * m1
    st.pre_D[1] += w2 * m0 - w0 * m2
    st.pre_D[2] += w0 * m1 - w1 * m0
    for j in range(3):
        st.pre_wsum[j] = 0.0
        st.pre_bprev[j] = h[j]
    st.pre_wt = 0.0
    s0, s1, s2 = st.pre_S[0], st.pre_S[1], st.pre_S[2]
    d0 = h[0] - st.pre_b0[0] + st.pre_D[0]
    d1 = h[1] - st.pre_b0[1] + st.pre_D[1]
    d2 = h[2] - st.pre_b0[2] + st.pre_D[2]
    cols = ((0.0, -s2, s1), (s2, 0.0, -s0), (-s1, s0, 0.0))  # columns of A = -[S]x
    for i in range(3):
        ci = cols[i]
        st.pre_rhs[i] += ci[0] * d0 + ci[1] * d1 + ci[2] * d2
        for j in range(3):
            cj = cols[j]
            st.pre_N[i, j] += ci[0] * cj[0] + ci[1] * cj[1] + ci[2] * cj[2]
    st.pre_count += 1.0


@njit(cache=True, error_model="numpy")
def prealign(st, prm, fr, g_ok, mag_ok, omag):
    """Accumulate the pre-alignment least squares; True when its window is complete.

    The field is constant in NED, so in body axes ``db/dt = -(omega_m - b_g) x b``, i.e.
    ``b_g x S(t) = b(t) - b(t0) + D(t)`` with ``S = int b dt`` and ``D = int omega_m x b dt``:
    linear in the bias, one 3-vector equation per magnetic sample, ``A = -[S]x``.
    The window restarts when a gyro sample is missing or the rate exceeds twice the
    initialization limit (large rotations between samples).
    """
    t = fr.t
    if not g_ok or omag > 2.0 * prm.init_rate_max:
        st.pre_t0 = np.nan
        return False
    if st.pre_t0 != st.pre_t0:
        if not mag_ok:
            return False
        _prealign_start(st, t)
        return prm.prealign <= 0.0
    dt = t - st.pre_last_t
    st.pre_last_t = t
    if t - st.mag_hold_t > 0.5:  # magnetic samples stopped: start again
        st.pre_t0 = np.nan
        return False
    # integrate the gyro between magnetic samples
    for j in range(3):
        st.pre_wsum[j] += fr.gyro[j] * dt
    st.pre_wt += dt
    if mag_ok:
        _prealign_sample(st)
    return t - st.pre_t0 >= prm.prealign


@njit(cache=True, error_model="numpy")
def _prealign_solution(st, wk, prm, cal):
    """Bias estimate ``wk.pre_b`` and covariance ``wk.pre_P`` of the pre-alignment (prior
    :func:`~sahrs.estimator.errorstate.bias_prior`); False when singular."""
    # equation noise per axis (nT^2): two detector samples, the integrated gyro noise, and
    # the systematic part (gyro scale factor and misalignment times the rotation, field
    # gradient along the track) that makes the weakly observable direction along the
    # field unreliable: the residuals are correlated, so weight as if ten times noisier.
    var = 10.0 * (2.0 * prm.mag_noise_var + 50.0**2)
    A = wk.T33
    for i in range(3):
        m, v = bias_prior(st, prm, cal, i)
        wk.wg0[i] = m / v  # the prior's part of the information vector (0 without a dropped memory)
        for j in range(3):
            A[i, j] = st.pre_N[i, j] / var + (1.0 / v if i == j else 0.0)
    if not inv3(A, wk.pre_P):
        return False
    for i in range(3):
        s = 0.0
        for j in range(3):
            s += wk.pre_P[i, j] * st.pre_rhs[j] / var
        for j in range(3):
            s += wk.pre_P[i, j] * wk.wg0[j]
        wk.pre_b[i] = s
    return True


@njit(cache=True, error_model="numpy")
def init_roll_typical(st, prm, fr, drate):
    """Before the initialization: is this frame's single-sample load-factor roll (raw rates)
    within one standard deviation (at least 0.5 deg) of its fading mean over the last
    ``block_s``? The initial update uses one sample; in turbulence an atypical one puts a
    wrong yaw-rate bias into the start for minutes. Updates the fading statistics."""
    t = fr.t
    ph = roll_from_load_factor(fr.tas, fr.alpha, fr.beta, fr.nf[1], fr.nf[2], fr.gyro[0], fr.gyro[1], fr.gyro[2],
                               drate)  # fmt: skip
    if not math.isfinite(ph):
        return True
    s = st.init_stat
    if s[2] == 0.0:
        s[0] = ph
        s[1] = ph * ph
    else:
        a = 1.0 - math.exp(-max(t - s[3], 0.0) / prm.block)
        s[0] += a * (ph - s[0])
        s[1] += a * (ph * ph - s[1])
    s[2] += 1.0
    s[3] = t
    if s[2] < 10.0:
        return False
    sd = math.sqrt(max(s[1] - s[0] * s[0], 0.0))
    return abs(ph - s[0]) <= max(sd, 0.5 * math.pi / 180.0)


@njit(cache=True, error_model="numpy")
def _field_family_cost(wk, prm, fr, hdot, phi_m, hdd, sig):
    """Cost of the attitude ``wk.Ct`` against the air-data pitch, the load-factor roll
    ``phi_m`` and the vertical channel of the load factor (NaN ``hdd``: not used)."""
    ro, pi_, he = euler_from_dcm_scalar(wk.Ct)
    th, _ = pitch_from_air_data(fr.tas, fr.alpha, fr.beta, hdot, ro)
    if not math.isfinite(th):
        return np.inf
    cost = wrap_angle(th - pi_) ** 2 / sig[0] + wrap_angle(phi_m - ro) ** 2 / sig[1]
    if hdd == hdd:
        nf = fr.nf
        vert = -math.sin(pi_) * nf[0] + math.cos(pi_) * (math.sin(ro) * nf[1] + math.cos(ro) * nf[2]) - 1.0
        cost += (hdd / G0 - vert) ** 2 / sig[2]
    return cost


@njit(cache=True, error_model="numpy")
def align_about_field(st, wk, prm, fr, hdot, phi_m, b, hdd):
    """Global search of the provisional attitude ``st.C``: all attitudes that map the
    measured field direction onto the IGRF direction form a one-parameter family (rotation
    by lambda about the field); pick the lambda whose Euler angles best match the air-data
    pitch and the load-factor roll (the roll weighted by its uncertainty from the unknown
    gyro bias, ``wk.b_sig2``).

    The magnetic vector says nothing about rotation around itself, and the linearized
    update cannot be trusted from tens of degrees away: this 1-D search (1 deg steps)
    gives the iterated update a start inside its basin. The branches that fit the pitch
    are told apart, beside the (gyro-bias-corrupted) roll, by the vertical channel of the
    load factor, which needs no gyro: with ``hdd`` the vertical acceleration from the
    air-data altitude rate, ``hdd / g = -sin(theta) nx + cos(theta) (sin(phi) ny + cos(phi)
    nz) - 1`` (exact kinematics; in a level turn the familiar ``nz cos(phi) = 1``).
    ``wk.field_gap`` gets the cost of the second branch minus the best's
    (:func:`_second_branch_gap`): the vertical channel is even in the roll, so a start in
    a turn whose roll the yaw-rate bias along the field has turned over fits both.
    """
    C, f, R = st.C, wk.fvec, wk.R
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
    if sn > 1e-12:
        rotation_about_axis(ax / sn, ay / sn, az / sn, math.atan2(sn, cs), R)
        matmul3(R, C, wk.Ct)
        copy33(wk.Ct, C)
    copy33(C, wk.C0)
    d = wk.drate
    bs = wk.b_sig2
    sig = wk.var_e  # pitch, roll, vertical-channel variances of the cost
    sig[1] = prm.init_tilt_sigma**2 + bs[0] * d[0] ** 2 + bs[1] * d[1] ** 2 + bs[2] * d[2] ** 2
    sig[0] = prm.alpha_sigma**2 + prm.pitch_floor**2 + (0.2 * math.pi / 180.0) ** 2
    sig[2] = 0.02**2 + 3.0 * prm.nf_sigma**2
    cost = wk.field_cost
    best = 1e300
    best_i = 180  # lambda = 0 when no cost is finite
    for i in range(360):
        rotation_about_axis(f0, f1, f2, (i - 180) * math.pi / 180.0, R)
        matmul3(R, wk.C0, wk.Ct)
        cost[i] = _field_family_cost(wk, prm, fr, hdot, phi_m, hdd, sig)
        if cost[i] < best:
            best = cost[i]
            best_i = i
    wk.field_gap[0] = _second_branch_gap(cost, best_i)
    rotation_about_axis(f0, f1, f2, (best_i - 180) * math.pi / 180.0, R)
    matmul3(R, wk.C0, C)


AMBIGUITY_SEPARATION_DEG = 30
"""Two minima of the search about the field this far apart (deg of lambda) are two branches."""
AMBIGUITY_COST = 9.0
"""A second branch whose cost is within this of the best's (a 3-sigma difference) makes the
start ambiguous (setting ``init_ambiguity_wait_s``)."""


@njit(cache=True, error_model="numpy")
def _second_branch_gap(cost, best_i):
    """Cost of the best local minimum (1-deg grid, circular) at least
    ``AMBIGUITY_SEPARATION_DEG`` from ``best_i``, minus the best cost; inf when none."""
    n = cost.shape[0]
    gap = np.inf
    for i in range(n):
        sep = abs(i - best_i)
        if min(sep, n - sep) < AMBIGUITY_SEPARATION_DEG:
            continue
        c = cost[i]
        if c <= cost[(i - 1) % n] and c <= cost[(i + 1) % n]:  # NaN compares false: never a minimum
            gap = min(gap, c - cost[best_i])
    return gap


@njit(cache=True, error_model="numpy")
def _mag_held(st, t, field_ok):
    """A calibrated magnetic sample at most 0.25 s old and a reference field."""
    return field_ok and st.mag_hold_t == st.mag_hold_t and t - st.mag_hold_t <= 0.25


@njit(cache=True, error_model="numpy")
def initialize_tilt(st, wk, prm, cal, fr, field_ok):
    """Fallback initialization without air data: tilt from the load factor taken as the
    gravity direction (``n = C_nb (0, 0, 1)`` when unaccelerated), heading by levelling the
    magnetic vector, diffuse covariance (``init_tilt_sigma_deg``, ``init_heading_sigma_deg``)."""
    nx, ny, nz = fr.nf[0], fr.nf[1], fr.nf[2]
    if not (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz)):
        return False
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if abs(nn - 1.0) > 0.1:  # accelerating: the load factor is not the gravity direction
        return False
    roll = math.atan2(ny, nz)
    pitch = math.atan2(-nx, math.sqrt(ny * ny + nz * nz))
    hm_ok = _mag_held(st, fr.t, field_ok)
    psi = level_heading(roll, pitch, st.mag_hold, wk.fvec) if hm_ok else 0.0
    dcm_from_euler_into(roll, pitch, psi, st.C)
    reset_prior(st, wk, prm, cal)
    wk.var_e[0] = prm.init_tilt_sigma**2
    wk.var_e[1] = prm.init_tilt_sigma**2
    wk.var_e[2] = prm.init_heading_sigma**2 if hm_ok else math.pi**2
    if not set_attitude_cov(st, wk):
        return False
    st.init = 1.0
    st.heading_set = 1.0 if hm_ok else 0.0
    st.fallback = 1.0
    return True


@njit(cache=True, error_model="numpy")
def _init_pitch_update(st, wk, prm, fr, hdot):
    """One air-data pitch sample as an ungated update of the initialization."""
    tas, alpha, beta, ny, nz = fr.tas, fr.alpha, fr.beta, fr.nf[1], fr.nf[2]
    ro, pi_, he = euler_from_dcm_scalar(st.C)
    euler_jacobians(st.C, wk.Jr, wk.Jp, wk.Jh)
    th, dth = pitch_from_air_data(tas, alpha, beta, hdot, ro)
    if not math.isfinite(th):
        return
    air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, 0.0, 0.0, 0.0, wk.sens)
    pitch_row(wk.Jr, wk.Jp, dth, wk.sens, wk.H1[0])
    corr = 0.0
    for j in range(2):
        corr += wk.sens[j] * st.air_bias[j]
    wk.y1[0] = wrap_angle(th - pi_) - corr
    for j in range(3):
        wk.w_tmp[j] = 0.0
    spec = sensor_fd_var(PITCH_BLOCK, tas, alpha, beta, hdot, ny, nz, wk.w_tmp[:], ro, prm, wk.drate)
    wk.R1[0, 0] = spec + prm.pitch_floor**2
    _, used = correct_group(st, wk, np.int64(G_PITCH), np.inf)
    if used:
        fold(st, wk)


@njit(cache=True, error_model="numpy")
def _init_roll_update(st, wk, prm, fr, hdot, gyro_var):
    """One load-factor roll sample (rates corrected by the current bias) as an ungated
    update of the initialization."""
    tas, alpha, beta, ny, nz = fr.tas, fr.alpha, fr.beta, fr.nf[1], fr.nf[2]
    g = fr.gyro
    ro, pi_, he = euler_from_dcm_scalar(st.C)
    euler_jacobians(st.C, wk.Jr, wk.Jp, wk.Jh)
    w = wk.w_tmp
    for j in range(3):
        w[j] = g[j] - st.bias[j]
    ph = roll_from_load_factor(tas, alpha, beta, ny, nz, w[0], w[1], w[2], wk.drate)
    if not math.isfinite(ph):
        return
    air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, w[0], w[1], w[2], wk.sens)
    roll_row(wk.Jr, wk.drate, wk.sens, wk.H1[0])
    corr = 0.0
    for j in range(N_AIR):
        corr += wk.sens[2 + j] * st.air_bias[j]
    wk.y1[0] = wrap_angle(ph - ro) - corr
    d = wk.drate
    wk.R1[0, 0] = (
        sensor_fd_var(ROLL_BLOCK, tas, alpha, beta, hdot, ny, nz, g[:], ro, prm, wk.drate)
        + prm.roll_floor**2
        + gyro_var * (d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    )
    _, used = correct_group(st, wk, np.int64(G_ROLL), np.inf)
    if used:
        fold(st, wk)


@njit(cache=True, error_model="numpy")
def _provisional(st, wk, prm, fr, hdot, bias, hm_ok, hdd, pitch_max):
    """Provisional attitude ``st.C`` from one sample (rates minus ``bias``): load-factor
    roll, air-data pitch, levelled magnetic heading, then the search about the field.
    False (nothing changed) when roll or pitch cannot be formed or |pitch| >= pitch_max."""
    wk.field_gap[0] = np.inf  # no second branch unless the search about the field finds one
    g = fr.gyro
    phi0 = roll_from_load_factor(fr.tas, fr.alpha, fr.beta, fr.nf[1], fr.nf[2], g[0] - bias[0], g[1] - bias[1],
                                 g[2] - bias[2], wk.drate)  # fmt: skip
    th0, dth = pitch_from_air_data(fr.tas, fr.alpha, fr.beta, hdot, phi0)
    if not (math.isfinite(phi0) and math.isfinite(th0)) or abs(th0) >= pitch_max:
        return False
    psi0 = level_heading(phi0, th0, st.mag_hold, wk.fvec) if hm_ok else 0.0
    dcm_from_euler_into(phi0, th0, psi0, st.C)
    if hm_ok:
        align_about_field(st, wk, prm, fr, hdot, phi0, st.mag_hold, hdd)
    return True


@njit(cache=True, error_model="numpy")
def _iterate(st, wk, prm, cal, fr, hdot, hm_ok, use_pre, gyro_var):
    """One Gauss-Newton iteration of the initial update: the prior (from the
    pre-alignment when ``use_pre``) relinearized about the current attitude, then the
    magnetic vector, the air-data pitch and the load-factor roll, ungated."""
    reset_prior(st, wk, prm, cal)
    restore_kept(st)  # a re-alignment after a gap keeps the bias and air-data estimates
    if use_pre:
        for i in range(3):
            st.bias[i] = wk.pre_b[i]
            for j in range(3):
                st.P[3 + i, 3 + j] = wk.pre_P[i, j]
    wk.var_e[0] = prm.init_tilt_sigma**2
    wk.var_e[1] = prm.init_tilt_sigma**2
    wk.var_e[2] = prm.init_heading_sigma**2 if hm_ok else math.pi**2
    if not set_attitude_cov(st, wk):
        return False
    if hm_ok:
        mag_innovation(st.C, st.mag_hold, st.mb, wk.fvec, wk.y3, wk.H3)
        mag_R(prm, cal, st.mag_hold, st.C, 1.0, wk.R3)
        _, used = correct_group(st, wk, np.int64(G_MAG), np.inf)
        if used:
            fold(st, wk)
    _init_pitch_update(st, wk, prm, fr, hdot)
    _init_roll_update(st, wk, prm, fr, hdot, gyro_var)
    return True


@njit(cache=True, error_model="numpy")
def initialize(st, wk, prm, cal, fr, field_ok, dt, hdot):
    """Initialization without INS: provisional attitude from one sample of load-factor roll,
    air-data pitch and the levelled magnetic vector, then an iterated (Gauss-Newton) update
    with those three measurements from a diffuse attitude prior and the gyro-bias prior.

    Each iteration restarts from the prior (bias and magnetic bias at zero, attitude
    covariance diffuse) relinearized about the last attitude; the last one leaves the
    posterior covariance, with the roll/yaw-rate-bias correlation the roll measurement
    carries. Returns True if the filter was initialized.
    """
    for j in range(3):
        wk.w_tmp[j], wk.b_sig2[j] = bias_prior(st, prm, cal, j)
    hm_ok = _mag_held(st, fr.t, field_ok)
    hdd = st.hdd[1] if st.hdd[2] >= 10.0 and math.isfinite(fr.nf[0]) else np.nan
    if not _provisional(st, wk, prm, fr, hdot, wk.w_tmp, hm_ok, hdd, prm.vertical_pitch):
        return False
    dtf = dt if dt > 0.0 else 1.0 / 30.0
    gyro_var = prm.gyro_noise_psd / dtf
    # gyro-bias prior from the pre-alignment (least squares with the settings' prior)
    use_pre = False
    if st.keep == 1.0:  # re-aligning after a gap: the kept gyro bias, not the pre-alignment's
        for j in range(3):
            wk.w_tmp[j] = st.keep_x[j]
            wk.b_sig2[j] = st.keep_P[j, j]
        if not _provisional(st, wk, prm, fr, hdot, wk.w_tmp, hm_ok, hdd, np.inf):
            return False
    elif hm_ok and st.pre_count >= 5.0:
        use_pre = _prealign_solution(st, wk, prm, cal)
    if use_pre:
        for j in range(3):
            wk.b_sig2[j] = wk.pre_P[j, j]
        if not _provisional(st, wk, prm, fr, hdot, wk.pre_b, hm_ok, hdd, np.inf):
            return False
        if wk.field_gap[0] < AMBIGUITY_COST and fr.t - st.pre_t0 < prm.init_ambiguity_wait:
            return False  # two branches fit: wait for the turn to tell them apart
    iters = int(prm.init_iterations) if hm_ok else 1
    for it in range(iters):
        if not _iterate(st, wk, prm, cal, fr, hdot, hm_ok, use_pre, gyro_var):
            return False
    st.init = 1.0
    st.heading_set = 1.0 if hm_ok else 0.0
    return True
