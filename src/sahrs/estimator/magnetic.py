"""The magnetic-vector update of the EKF (paper §3.2): noise, disturbance tests, the update.

The reading reaches the kernel calibrated (:meth:`sahrs.calibration.Calibration.apply`
in the driver); the kernel holds the last sample in ``st.mag_hold`` for the alignment.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs.estimator.errorstate import fold, quad3, reporting, set_attitude_cov, sync_reported
from sahrs.estimator.gating import gated_update
from sahrs.estimator.measurements import euler_jacobians, mag_innovation
from sahrs.estimator.state import G_MAG, ST_ALIGNING, ST_DISTURBANCE, ST_INVALID, ST_NO_SAMPLE, ST_USED
from sahrs.propagation import dcm_from_euler_into, euler_from_dcm_scalar
from sahrs.rotation import wrap_angle


@njit(cache=True, error_model="numpy")
def level_heading(roll, pitch, b, f):
    """Heading that rotates the levelled body field b onto the horizontal IGRF field f."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    # C_level = Ry(pitch) Rx(roll): C_bn with heading zero
    bn = ct * b[0] + sf * st * b[1] + cf * st * b[2]
    be = cf * b[1] - sf * b[2]
    return wrap_angle(math.atan2(f[1], f[0]) - math.atan2(be, bn))


@njit(cache=True, error_model="numpy")
def mag_R(prm, cal, bcal, C, infl, R3):
    """Magnetic measurement noise (NED): detector noise, reference-field error and the
    calibration-matrix uncertainty, the slowly varying parts inflated by ``infl``
    (correlation time over sample interval).

    The calibration part is ``C J cov(M) J^T C^T`` with ``J = d b_m / d M = -[b^T, 0, 0;
    0, b^T, 0; 0, 0, b^T]`` (``b_m = b_r - bias - M b_r``, b taken as the calibrated reading,
    the same to first order): the full covariance of the stored calibration's matrix entries
    (``cal.mcov``, given the bias), correlations included, rotated to NED. Its bias part is
    the prior of the residual magnetic-bias states instead (not counted twice).
    """
    for i in range(3):
        for k in range(3):
            s = 0.0
            for j in range(3):
                for m in range(3):
                    s += cal.mcov[3 * i + j, 3 * k + m] * bcal[j] * bcal[m]
            R3[i, k] = s  # body axes
    # rotate to NED: C R_b C^T (R_b symmetric), using the calibration covariance rows
    r00, r01, r02 = R3[0, 0], R3[0, 1], R3[0, 2]
    r11, r12, r22 = R3[1, 1], R3[1, 2], R3[2, 2]
    v = prm.mag_noise_var + prm.field_error_var * infl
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
def reinflate_R(prm, R3, f, out):
    """:func:`mag_R` with the slowly varying parts' inflation multiplied by f, from its
    result ``R3`` (the slow parts times the inflation plus the detector's white noise)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = (R3[i, j] - (prm.mag_noise_var if i == j else 0.0)) * f
        out[i, i] += prm.mag_noise_var


@njit(cache=True, error_model="numpy")
def _set_heading(st, wk, prm):
    """First magnetic sample after an initialization without one: level it for the heading."""
    for j in range(3):
        wk.y3[j] = st.mag_hold[j] - st.mb[j]
    ro, pi_, he = euler_from_dcm_scalar(st.C)
    psi0 = level_heading(ro, pi_, wk.y3, wk.fvec)
    euler_jacobians(st.C, wk.Jr, wk.Jp, wk.Jh)
    vr = quad3(wk.Jr, st.P)
    vp = quad3(wk.Jp, st.P)
    dcm_from_euler_into(ro, pi_, psi0, st.C)
    for i in range(3):
        for j in range(3):
            wk.Mb[i, j] = 0.0
    wk.var_e[0] = vr
    wk.var_e[1] = vp
    wk.var_e[2] = prm.init_heading_sigma**2
    if set_attitude_cov(st, wk):
        sync_reported(st)
        st.heading_set = 1.0


@njit(cache=True, error_model="numpy")
def _disturbance(st, wk, prm, t, aligned):
    """Strength and dip of the sample against IGRF: ST_USED (go on to the update),
    ST_DISTURBANCE or ST_INVALID."""
    bnorm = 0.0
    fnorm = 0.0
    for j in range(3):
        wk.y3[j] = st.mag_hold[j] - st.mb[j]
        bnorm += wk.y3[j] ** 2
        fnorm += wk.fvec[j] ** 2
    bnorm = math.sqrt(bnorm)
    fnorm = math.sqrt(fnorm)
    if fnorm <= 0.0 or bnorm <= 0.0:
        return ST_INVALID
    if abs(bnorm - fnorm) > prm.mag_strength_tol * fnorm:
        return ST_DISTURBANCE
    if not aligned:
        return ST_USED
    C, y = st.C, wk.y3
    down = C[2, 0] * y[0] + C[2, 1] * y[1] + C[2, 2] * y[2]
    dip_m = math.asin(max(-1.0, min(1.0, down / bnorm)))
    dip_f = math.asin(max(-1.0, min(1.0, wk.fvec[2] / fnorm)))
    tilt = math.sqrt(max(st.P[0, 0] + st.P[1, 1], 0.0))
    if not abs(dip_m - dip_f) > prm.mag_dip_tol + 3.0 * tilt:
        st.dip_rej_start = np.nan
        return ST_USED
    # a dip mismatch that lasts is the attitude's fault, not a disturbance: after
    # reopen_after_s the sample goes on to the chi-square gate, which re-opens at once.
    d0 = st.dip_rej_start
    if d0 != d0:
        st.dip_rej_start = t
        return ST_DISTURBANCE
    if t - d0 < prm.reopen_after:
        return ST_DISTURBANCE
    r0 = st.rej_start[G_MAG]
    if r0 != r0 or r0 > t - prm.reopen_after:
        st.rej_start[G_MAG] = t - prm.reopen_after
    return ST_USED


@njit(cache=True, error_model="numpy")
def _update(st, wk, prm, cal, t, aligned):
    """The gated magnetic update of an accepted sample; returns (status, NIS)."""
    mag_innovation(st.C, st.mag_hold, st.mb, wk.fvec, wk.y3, wk.H3)
    dtm = t - st.last_mag_t if st.last_mag_t == st.last_mag_t else 1.0 / 30.0
    if not (dtm > 0.0):
        dtm = 1.0 / 30.0
    infl = prm.field_error_time / dtm
    if infl < 1.0:
        infl = 1.0
    mag_R(prm, cal, st.mag_hold, st.C, infl, wk.R3)  # the gain's: slow errors inflated
    if reporting(prm):  # the reported covariance's: the slow parts inflated by the reported time
        infl_rep = prm.rep_field_error_time / dtm
        if infl_rep < 1.0:
            infl_rep = 1.0
        reinflate_R(prm, wk.R3, infl_rep / infl, wk.R3r)
    if prm.mag_gate == 1.0:  # the per-sample gate's: one sample's variance
        mag_R(prm, cal, st.mag_hold, st.C, 1.0, wk.R3g)
    gate = prm.chi2_mag if aligned else np.inf
    res, nis = gated_update(st, wk, prm, gate, t, np.int64(G_MAG))
    if res == ST_USED:
        fold(st, wk)
        st.dip_rej_start = np.nan
    return res, nis


@njit(cache=True, error_model="numpy")
def magnetic_stage(st, wk, prm, cal, t, mag_ok, field_ok, init_frame, aligned):
    """The magnetic vector in one frame: returns (status, NIS)."""
    nis = np.nan
    if not mag_ok:
        res = ST_NO_SAMPLE
    elif init_frame or st.init == 0.0:
        res = ST_ALIGNING if (init_frame or field_ok) else ST_INVALID
    elif not field_ok:
        res = ST_INVALID
    elif st.heading_set == 0.0:
        _set_heading(st, wk, prm)
        res = ST_ALIGNING
    else:
        res = _disturbance(st, wk, prm, t, aligned)
        if res == ST_USED:
            res, nis = _update(st, wk, prm, cal, t, aligned)
            if not aligned:
                res = ST_ALIGNING
    if mag_ok:
        st.last_mag_t = t
    return res, nis
