"""Chi-square gating of the EKF's updates, with re-opening after a sustained run of rejections.

:func:`gated_update` is the one gate of the kernel: the magnetic vector (three
measurements in ``wk.y3, wk.H3``) and the block measurements (one, in ``wk.y1, wk.H1``).
The re-opening rule (:func:`sahrs.kalman.reopen_due`) is the one the in-flight
calibration filter uses too: a run of rejections that has lasted the wait re-opens the
gate.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs.estimator.errorstate import reported_update, reporting
from sahrs.estimator.state import G_MAG, NX, ST_CHI2, ST_INVALID, ST_USED
from sahrs.kalman import correct3_gated_by, correct_work, reopen_due

STEP_MAX_CONS = 1.0
"""A magnetic step is recognized only while the per-sample gate needs no widening."""


@njit(cache=True, error_model="numpy")
def scale_rows(P, f):
    """Scale the attitude and gyro-bias rows/columns of P by sqrt(f) (gate re-opening)."""
    r = math.sqrt(f)
    for i in range(NX):
        for j in range(NX):
            a = r if i < 6 else 1.0
            b = r if j < 6 else 1.0
            P[i, j] *= a * b


@njit(cache=True, error_model="numpy")
def feed_consistency(st, t, prm, e):
    """Fading mean (``mag_gate_adapt_time_s``) of the magnetic NIS per dof against one
    sample's modelled variance, each sample counted at most 100; fed by the samples that
    are used or rejected as the state's (never by a step's held-out samples)."""
    if not (prm.mag_gate_adapt_time > 0.0) or e != e:
        return
    if e > 100.0:
        e = 100.0
    dtm = t - st.last_mag_t if st.last_mag_t == st.last_mag_t else 0.1
    a = dtm / prm.mag_gate_adapt_time
    if a > 1.0:
        a = 1.0
    if a > 0.0:
        st.mag_cons += a * (e - st.mag_cons)


@njit(cache=True, error_model="numpy")
def correct_group(st, wk, g, gate):
    """The update of group g (an int64) from its buffers (magnetic: three measurements;
    else one). The buffers go as plain views (``wk.y3[:]``): numba types a record's
    sub-array by its shape, so the three- and the one-row buffers would compile
    :func:`sahrs.kalman.correct_work` and everything it calls twice."""
    if g == G_MAG:
        return correct_work(
            wk.x, st.P, wk.y3[:], wk.H3[:], wk.R3[:], gate, wk.PHt3[:], wk.S3[:], wk.L3[:], wk.K3[:], wk.w3[:]
        )
    return correct_work(
        wk.x, st.P, wk.y1[:], wk.H1[:], wk.R1[:], gate, wk.PHt1[:], wk.S1[:], wk.L1[:], wk.K1[:], wk.w1[:]
    )


@njit(cache=True, error_model="numpy")
def _report(st, wk, prm, g):
    """The applied update of group g into the reported covariance (its gain ``wk.K3`` or
    ``wk.K1``; the magnetic vector with the reported noise ``wk.R3r``)."""
    if g == G_MAG:
        reported_update(st, prm, wk.K3[:], wk.H3[:], wk.R3r[:], wk.PHt3[:], wk.S3[:], wk.w3[:])
    else:
        reported_update(st, prm, wk.K1[:], wk.H1[:], wk.R1[:], wk.PHt1[:], wk.S1[:], wk.w1[:])


@njit(cache=True, error_model="numpy")
def _step_jump2(st, y):
    """Squared distance of the innovation from the last accepted one (nT^2)."""
    jump = 0.0
    for j in range(3):
        jump += (y[j] - st.mag_y_prev[j]) ** 2
    return jump


@njit(cache=True, error_model="numpy")
def _per_sample_correct(st, wk, prm, gate):
    """The magnetic update gated against one sample's variance ``wk.R3g`` (widened by the
    consistency mean; a step's samples held out); returns (NIS gate, NIS gain, used, widening)."""
    hold = False
    if st.mag_step == 1.0:
        # during a step's run the sample must also be back within the step of the last
        # accepted innovation: the state's own growing uncertainty would let the offset
        # through after a while (then the step's end would look like a step)
        hold = _step_jump2(st, wk.y3) > prm.mag_step**2
    # the per-sample model can be too optimistic (a poorly calibrated detector): the
    # gate's variance is scaled by the fading mean of the NIS per dof (never below 1),
    # which held-out samples of a step do not feed
    f_cons = st.mag_cons if st.mag_cons > 1.0 else 1.0
    for i in range(3):
        for j in range(3):
            wk.R3g[i, j] *= f_cons
    val_gate, val, used = correct3_gated_by(
        wk.x, st.P, wk.y3[:], wk.H3[:], wk.R3[:], wk.R3g[:], -np.inf if hold else gate, wk.PHt3[:], wk.S3[:], wk.L3[:],
        wk.K3[:], wk.w3[:],
    )  # fmt: skip
    if val_gate != val_gate:
        val = np.nan
    return val_gate, val, used, f_cons


@njit(cache=True, error_model="numpy")
def _start_magnetic_run(st, wk, prm, t, e):
    """First magnetic rejection of a run with the per-sample gate: is it a sensor step?"""
    st.rej_start[G_MAG] = t
    st.mag_step = 0.0
    t0 = st.mag_t0
    # a step is the sensor's only if the sensor matched its model before it (a poorly
    # calibrated detector, whose gate had to widen, jumps all the time)
    if prm.mag_step > 0.0 and t0 == t0 and t - t0 >= prm.reopen_step and st.mag_cons <= STEP_MAX_CONS:
        if _step_jump2(st, wk.y3) > prm.mag_step**2:
            st.mag_step = 1.0
    if st.mag_step == 0.0:
        feed_consistency(st, t, prm, e)


@njit(cache=True, error_model="numpy")
def gated_update(st, wk, prm, gate, t, g):
    """Chi-square-gated update of group g, re-opened after a sustained run of rejections.

    Returns (status, NIS). The magnetic vector (``mag_gate = "per-sample"``) is gated
    against one sample's variance ``wk.R3g`` and updated with ``wk.R3`` (slow errors
    inflated; :func:`sahrs.kalman.correct3_gated_by`); otherwise R serves both. The NIS
    returned and used to scale the covariance at a re-opening is the one against the
    gain's covariance (the monitor's health rules are tuned on it). A magnetic rejection
    run that begins with a step of the innovation (more than ``mag_step_nT`` from the last
    accepted one, the magnetic vector in use for ``reopen_step_s``) is the sensor's, not
    the state's: its samples are held out until the innovation is back within the step of
    the last accepted one (and passes the gate), and it re-opens after ``reopen_step_s``
    instead of ``reopen_after_s``.
    """
    per_sample = g == G_MAG and prm.mag_gate == 1.0
    if per_sample:
        val_gate, val, used, f_cons = _per_sample_correct(st, wk, prm, gate)
    else:
        val, used = correct_group(st, wk, g, gate)
        val_gate = val
        f_cons = 1.0
    e = val_gate * f_cons / 3.0
    if used:
        _report(st, wk, prm, g)
        st.rej_start[g] = np.nan
        st.nused[g] += 1.0
        if per_sample:
            for j in range(3):
                st.mag_y_prev[j] = wk.y3[j]
            if st.mag_t0 != st.mag_t0:
                st.mag_t0 = t
            st.mag_step = 0.0
            feed_consistency(st, t, prm, e)
        return ST_USED, val
    if not (val == val):
        return ST_INVALID, val
    r0 = st.rej_start[g]
    if r0 != r0:
        if per_sample:
            _start_magnetic_run(st, wk, prm, t, e)
        else:
            st.rej_start[g] = t
        return ST_CHI2, val
    wait = prm.reopen_after
    if per_sample:
        if st.mag_step == 1.0:
            wait = prm.reopen_step
        else:
            feed_consistency(st, t, prm, e)
    if not reopen_due(r0, t, wait):
        return ST_CHI2, val
    # re-open: make the rejected innovation plausible by scaling up the attitude and
    # gyro-bias covariance, then apply it without the gate.
    f = val / (3.0 if g == G_MAG else 1.0)
    if f < 1.0:
        f = 1.0
    scale_rows(st.P, f)
    if reporting(prm):
        scale_rows(st.P_rep, f)
    _, used2 = correct_group(st, wk, g, np.inf)
    if used2:
        _report(st, wk, prm, g)
    st.rej_start[g] = np.nan
    if per_sample:
        st.mag_step = 0.0
        st.mag_t0 = np.nan  # a new run of use begins
    if used2:
        st.nused[g] += 1.0
        return ST_USED, val
    return ST_INVALID, val
