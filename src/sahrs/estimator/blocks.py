"""Air-data pitch and load-factor roll as averaging blocks (paper §3.2, docs/estimator.md §3).

Each frame's sample enters its block (:func:`accumulate`, index 0 the pitch, 1 the roll
in the ``blk_*`` fields of the state); when the block has lasted ``block_s``
(:func:`air_data_stage`) it becomes one scalar update (:func:`finish_block`) whose noise is
the spread inside the block plus the sensors' systematic errors, maneuver terms and
floors, inflated by the correlation time of the errors.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs import G0
from sahrs.estimator.errorstate import reported_update
from sahrs.estimator.gating import gated_update
from sahrs.estimator.measurements import (
    I_AIR_BIAS,
    air_data_sensitivities,
    euler_jacobians,
    pitch_from_air_data,
    pitch_row,
    roll_from_load_factor,
    roll_row,
    roll_terms,
)
from sahrs.estimator.state import G_PITCH, G_ROLL, N_AIR, NX, ST_CONDITIONS, ST_INVALID, ST_USED
from sahrs.kalman import correct_work
from sahrs.propagation import euler_from_dcm_scalar
from sahrs.rotation import wrap_angle

PITCH_BLOCK = np.int64(0)
"""Index of the air-data pitch block in the ``blk_*`` fields (an int64, not a Python int:
numba compiles a kernel once per value of a literal integer argument)."""
ROLL_BLOCK = np.int64(1)
"""Index of the load-factor roll block."""


@njit(cache=True, error_model="numpy")
def _reset_block(st, b, t):
    st.blk_t0[b] = t
    st.blk_frames[b] = 0.0
    st.blk_n[b] = 0.0
    st.blk_sd[b] = 0.0
    st.blk_sd2[b] = 0.0
    st.blk_st[b] = 0.0
    for j in range(9):
        st.blk_in[b, j] = 0.0
    for j in range(6):
        st.blk_x[b, j] = 0.0
    for j in range(3):
        st.blk_w2[b, j] = 0.0
    st.blk_hdd2[b] = 0.0
    st.blk_ad2[b] = 0.0
    st.blk_beta2[b] = 0.0
    for j in range(10):
        st.blk_kin[b, j] = 0.0


@njit(cache=True, error_model="numpy")
def accumulate(st, b, t, d, fr, hdot, w, hdd, adot):
    """Add one sample (innovation ``d``; the frame's air data, hdot, body rate ``w``) to block b."""
    if st.blk_t0[b] != st.blk_t0[b]:
        _reset_block(st, b, t)
    p, q, r = w[0], w[1], w[2]
    st.blk_n[b] += 1.0
    st.blk_sd[b] += d
    st.blk_sd2[b] += d * d
    st.blk_st[b] += t
    st.blk_in[b, 0] += fr.tas
    st.blk_in[b, 1] += fr.alpha
    st.blk_in[b, 2] += fr.beta
    st.blk_in[b, 3] += hdot if hdot == hdot else 0.0
    st.blk_in[b, 4] += fr.nf[1]
    st.blk_in[b, 5] += fr.nf[2]
    st.blk_in[b, 6] += p
    st.blk_in[b, 7] += q
    st.blk_in[b, 8] += r
    for j in range(6):
        st.blk_x[b, j] += st.xcum[j]
    st.blk_w2[b, 0] += p * p
    st.blk_w2[b, 1] += q * q
    st.blk_w2[b, 2] += r * r
    st.blk_hdd2[b] += hdd * hdd if hdd == hdd else 0.0
    st.blk_ad2[b] += adot * adot if adot == adot else 0.0
    st.blk_beta2[b] += fr.beta * fr.beta
    # air-relative body velocities v = |V| sin b, w = |V| sin a cos b against the time
    # since the block's start: their slopes over the block are the mean dv/dt, dw/dt
    tau = t - st.blk_t0[b]
    cb = math.cos(fr.beta)
    v = fr.tas * math.sin(fr.beta)
    wv = fr.tas * math.sin(fr.alpha) * cb
    k = st.blk_kin[b]
    k[0] += tau
    k[1] += tau * tau
    k[2] += v
    k[3] += wv
    k[4] += tau * v
    k[5] += tau * wv
    k[6] += v * v
    k[7] += wv * wv
    # the hdot of the filter of the baro altitude lags (baro_lag_var): the inertial
    # vertical acceleration g (n_d - 1), n_d the down component of the load factor
    if not math.isfinite(fr.alt_rate):
        n_d = st.C[2, 0] * fr.nf[0] + st.C[2, 1] * fr.nf[1] + st.C[2, 2] * fr.nf[2]
        if math.isfinite(n_d):
            k[8] += G0 * (n_d - 1.0)
            k[9] += 1.0


@njit(cache=True, error_model="numpy")
def sample_var(sum_sq, mean, n):
    """Sample variance from the sum of squares and the mean of n > 1 values (>= 0)."""
    v = (sum_sq - n * mean * mean) / (n - 1.0)
    return v if v > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def velocity_slope(kin, n, which):
    """Least-squares slope (m/s^2) over a block of the air-relative body velocity
    ``which`` (0: v, 1: w) against time, from the block sums ``kin`` (``blk_kin``) of n
    samples, and the variance of that slope from the residuals about the line
    (``sigma_res^2 / S_tt``). (0, 0) when no slope can be fitted."""
    if n < 3.0:
        return 0.0, 0.0
    s_t = kin[0]
    s_tt = kin[1] - s_t * s_t / n
    if not s_tt > 0.0:
        return 0.0, 0.0
    s_y = kin[2 + which]
    s_ty = kin[4 + which] - s_t * s_y / n
    s_yy = kin[6 + which] - s_y * s_y / n
    slope = s_ty / s_tt
    res = (s_yy - slope * s_ty) / (n - 2.0)
    if res < 0.0:
        res = 0.0
    return slope, res / s_tt


@njit(cache=True, error_model="numpy")
def unsteady_roll_var(kin, n, Y, Z):
    """Variance (rad^2) of a block's load-factor roll from the terms the steady
    assumption drops (docs/estimator.md section 3): with ``dv/dt`` and ``dw/dt`` kept,
    ``phi = atan2(Y + dv/dt, Z + dw/dt)``, so the measurement ``atan2(Y, Z)`` errs by
    ``-(Z dv/dt - Y dw/dt) / (Y^2 + Z^2)``. The block means of ``dv/dt`` and ``dw/dt``
    are the slopes of the vane velocities over the block (:func:`velocity_slope`); the
    square of the resulting error, less the part the slopes' own noise contributes
    (so that sensor noise alone adds nothing on average), never below zero."""
    D = Y * Y + Z * Z
    if not D > 1e-12:
        return 0.0
    sv, var_sv = velocity_slope(kin, n, np.int64(0))
    sw, var_sw = velocity_slope(kin, n, np.int64(1))
    e = (Z * sv - Y * sw) / D
    noise = (Z * Z * var_sv + Y * Y * var_sw) / (D * D)
    var = e * e - noise
    return var if var > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def baro_lag_var(kin, n, tau, tas, cos_theta):
    """Variance (rad^2) of a pitch block from the lag of the altitude rate the critically
    damped filter of the baro altitude gives (time constant ``tau``): its rate is the true
    one through ``1/(tau s + 1)^2``, i.e. it lags by ``2 tau`` on a steady vertical
    acceleration a, and the air-data pitch errs by ``2 tau a / (|V| cos theta)``. a is the
    block mean of the inertial vertical acceleration from the load factor (the mean, not
    the samples: vibration averages away, as it does through the filter). Zero unless
    most of the block's samples took their hdot from that filter."""
    if not (n > 0.0 and kin[9] >= 0.5 * n):
        return 0.0
    a = kin[8] / kin[9]
    ct = cos_theta if cos_theta > 0.3 else 0.3
    e = 2.0 * tau * a / (tas * ct)
    return e * e


@njit(cache=True, error_model="numpy")
def _perturbed(kind, which, d, tas, alpha, beta, hdot, ny, nz, w, roll, drate):
    """The block measurement with one sensor input moved by d (0 alpha, 1 beta, 2 tas,
    3 hdot (pitch) or ny (roll), 4 nz)."""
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
        return val
    return roll_from_load_factor(v_, a_, b_, ny_, nz_, w[0], w[1], w[2], drate)


@njit(cache=True, error_model="numpy")
def sensor_fd_var(kind, tas, alpha, beta, hdot, ny, nz, w, roll, prm, drate):
    """Variance of a block measurement (kind 0 pitch, 1 roll) from the sensors' systematic
    errors (central differences); ``w`` the body rate."""
    var = 0.0
    for which in range(5):
        if which == 0:
            h, sig = 1e-5, prm.alpha_sigma
        elif which == 1:
            h, sig = 1e-5, prm.beta_sigma
        elif which == 2:
            h, sig = 1e-3, prm.tas_sigma
        elif which == 3:
            h, sig = 1e-4, (prm.hdot_sigma if kind == 0 else prm.nf_sigma)
        else:
            h, sig = 1e-5, prm.nf_sigma
        if kind == 0 and which == 4:
            continue
        v0 = _perturbed(kind, which, h, tas, alpha, beta, hdot, ny, nz, w, roll, drate)
        v1 = _perturbed(kind, which, -h, tas, alpha, beta, hdot, ny, nz, w, roll, drate)
        dv = wrap_angle(v0 - v1) / (2.0 * h)
        if math.isfinite(dv):
            var += (dv * sig) ** 2
    return var


@njit(cache=True, error_model="numpy")
def _block_row(blk, st, wk, mean):
    """H row (``wk.H1``) and innovation (``wk.y1``) of a block from its mean inputs; False
    when the measurement cannot be formed."""
    tas, alpha, beta, hdot, ny, nz = mean[0], mean[1], mean[2], mean[3], mean[4], mean[5]
    w = mean[6:9]
    ro, pi_, he = euler_from_dcm_scalar(st.C)
    euler_jacobians(st.C, wk.Jr, wk.Jp, wk.Jh)
    air_data_sensitivities(tas, alpha, beta, hdot, ro, ny, nz, w[0], w[1], w[2], wk.sens)
    if blk == 0:
        th, dth = pitch_from_air_data(tas, alpha, beta, hdot, ro)
        if not math.isfinite(th):
            return False
        pitch_row(wk.Jr, wk.Jp, dth, wk.sens, wk.H1[0])
    else:
        ph = roll_from_load_factor(tas, alpha, beta, ny, nz, w[0], w[1], w[2], wk.drate)
        if not math.isfinite(ph):
            return False
        roll_row(wk.Jr, wk.drate, wk.sens, wk.H1[0])
    return True


@njit(cache=True, error_model="numpy")
def _block_refer(blk, st, wk, t, nb):
    """Refer the block mean to the current nominal state: corrections applied since each
    sample, and the attitude drift a bias error causes since the mean sample time."""
    H = wk.H1[0]
    corr = 0.0
    for j in range(6):
        corr += H[j] * (st.xcum[j] - st.blk_x[blk, j] / nb)
    for j in range(N_AIR):
        corr += H[I_AIR_BIAS + j] * st.air_bias[j]
    wk.y1[0] = st.blk_sd[blk] / nb - corr
    lag = t - st.blk_st[blk] / nb
    for j in range(3):
        H[3 + j] -= H[j] * lag


@njit(cache=True, error_model="numpy")
def _block_noise(blk, st, wk, prm, mean, nb, infl):
    """R of a block: spread inside it, sensors' systematic errors, lags, floors."""
    tas, alpha, beta, hdot, ny, nz = mean[0], mean[1], mean[2], mean[3], mean[4], mean[5]
    ro, pi_, he = euler_from_dcm_scalar(st.C)
    spec = sensor_fd_var(blk, tas, alpha, beta, hdot, ny, nz, mean[6:9], ro, prm, wk.drate)
    floor = prm.pitch_floor if blk == 0 else prm.roll_floor
    # unsteady flight: sensor lags and the neglected derivatives (dV/dt, d alpha/dt) make
    # errors that grow with the change of the rates inside the block, correlated like the
    # systematic errors: (air_data_lag_s * rate spread)^2
    var_w = 0.0
    for j in range(3):
        mw = mean[6 + j]
        vw = st.blk_w2[blk, j] / nb - mw * mw
        if vw > 0.0:
            var_w += vw
    lag_var = prm.air_data_lag**2 * var_w
    # sensor lags in maneuvers (settings vane_lag_s, hdot_lag_s): vane lag times the alpha
    # rate; for the pitch also the altitude-rate lag times the vertical acceleration
    # (d theta_m / d hdot = 1/(|V| cos theta))
    sa = wk.sens[0] if blk == 0 else wk.sens[2]
    lag_var += prm.vane_lag**2 * (st.blk_ad2[blk] / nb) * sa * sa
    baro_lag = 0.0
    if blk == 0:
        baro_lag = prm.pitch_baro_lag_gain * baro_lag_var(st.blk_kin[0], nb, prm.baro_rate_time, tas, math.cos(pi_))
        if baro_lag == 0.0:
            ct = math.cos(pi_)
            if ct < 0.3:
                ct = 0.3
            lag_var += prm.hdot_lag**2 * (st.blk_hdd2[blk] / nb) / (tas * ct) ** 2
    mean_d = st.blk_sd[blk] / nb
    var_d = sample_var(st.blk_sd2[blk], mean_d, nb)
    # unsteady flight, measured over this block: the roll's dropped dv/dt and dw/dt, the
    # lag of the baro-derived hdot (not inflated: the error of this block, correlated
    # over about a block, not a slowly varying one). Only the roll's term, an estimate
    # from the air-relative vane velocities, is left out of the gate (steady_gate): the
    # lag term is the filter's known response to the inertial acceleration.
    unsteady = 0.0
    if blk == 1 and prm.roll_unsteady_gain > 0.0:
        Y, Z, _, _, _ = roll_terms(tas, alpha, beta, ny, nz, mean[6], mean[7], mean[8])
        unsteady = prm.roll_unsteady_gain * unsteady_roll_var(st.blk_kin[1], nb, Y, Z)
    wk.R1[0, 0] = prm.block_spread_gain * var_d / nb + (spec + floor * floor + lag_var) * infl + unsteady + baro_lag
    return unsteady


@njit(cache=True, error_model="numpy")
def steady_gate(st, wk, gate, unsteady):
    """The chi-square gate of a block whose R holds the measured ``unsteady`` variance
    (the load-factor roll's dropped derivatives, :func:`unsteady_roll_var`),
    scaled so that it accepts exactly the innovations the steady model accepts:
    ``y^2 / (H P H^T + R - unsteady) <= gate`` is ``y^2 / (H P H^T + R) <= gate (S - u)/S``.
    The unsteady terms are estimates (the vanes see the air, the equations need the
    inertial motion), so they lower the weight of an accepted block but never make a
    rejected innovation acceptable."""
    if not (unsteady > 0.0) or not math.isfinite(gate):
        return gate
    H = wk.H1[0]
    hph = 0.0
    for i in range(NX):
        s = 0.0
        for k in range(NX):
            s += st.P[i, k] * H[k]
        hph += H[i] * s
    S = hph + wk.R1[0, 0]
    if not (S > 0.0):
        return gate
    return gate * (S - unsteady) / S


@njit(cache=True, error_model="numpy")
def _coordinated_beta(st, wk, prm, mean, nb, infl, gate):
    """Coordinated flight (the roll block's conditions): the true sideslip is ~0, so the
    block's mean vane reading measures the vane bias (docs/estimator.md section 3a)."""
    for j in range(NX):
        wk.H2[0, j] = 0.0
    wk.H2[0, I_AIR_BIAS + 1] = 1.0
    beta = mean[2]
    wk.y2[0] = beta - st.air_bias[1] - wk.x[I_AIR_BIAS + 1]
    wk.R2[0, 0] = prm.coordinated_beta_sigma**2 * infl + prm.block_spread_gain * sample_var(
        st.blk_beta2[1], beta, nb
    ) / nb
    _, used = correct_work(
        wk.x, st.P, wk.y2[:], wk.H2[:], wk.R2[:], gate, wk.PHt1[:], wk.S1[:], wk.L1[:], wk.K1[:], wk.w1[:]
    )
    if used:
        reported_update(st, prm, wk.K1[:], wk.H2[:], wk.R2[:], wk.PHt1[:], wk.S1[:], wk.w1[:])
    return used


@njit(cache=True, error_model="numpy")
def finish_block(blk, st, wk, prm, t, aligned):
    """Turn averaging block ``blk`` (0 pitch, 1 roll) into one scalar update.

    Returns (status, NIS); the update is left in ``wk.x`` for the caller to fold."""
    nb = st.blk_n[blk]
    # samples the block could have held: its frames, or fewer when the air data are slower
    # than the frames (10 Hz air data at 30 Hz frames: a third)
    expected = st.blk_frames[blk]
    adt = st.air_dt
    if adt == adt and adt > 0.0:
        e2 = (t - st.blk_t0[blk]) / adt + 1.0
        if e2 < expected:
            expected = e2
    if nb < 2.0 or nb < prm.block_min_fraction * expected:
        return ST_CONDITIONS, np.nan
    mean = wk.blk_mean
    for j in range(9):
        mean[j] = st.blk_in[blk, j] / nb
    if not _block_row(blk, st, wk, mean):
        return ST_INVALID, np.nan
    _block_refer(blk, st, wk, t, nb)
    infl = prm.air_error_time / prm.block
    if infl < 1.0:
        infl = 1.0
    unsteady = _block_noise(blk, st, wk, prm, mean, nb, infl)
    gate = prm.chi2_angle if aligned else np.inf
    res, nis = gated_update(st, wk, prm, steady_gate(st, wk, gate, unsteady), t, G_PITCH if blk == 0 else G_ROLL)
    if blk == 1 and prm.coordinated_beta_sigma > 0.0 and st.P[I_AIR_BIAS + 1, I_AIR_BIAS + 1] > 0.0:
        if _coordinated_beta(st, wk, prm, mean, nb, infl, gate) and res != ST_USED:
            res = ST_USED
    return res, nis
