"""The compiled frame loop of the SAHRS EKF (paper §3): :func:`run_frames`.

:func:`run_frames` processes a block of frames (the whole record for the batch API, one
frame for the streaming API) and carries everything the filter remembers in one state
record (:data:`sahrs.estimator.state.STATE`), so that streaming and batch run *the same
code on the same numbers*. Each frame is decoded once (``fr = inp[k]``) and goes
through short stages, each a compiled function:

1. :func:`propagate` -- C_bn with the measured rates minus the bias estimate (RK2,
   paper §3.1, :mod:`sahrs.propagation`), covariance time update ``P <- Phi P Phi^T + Q``
   of the filter's and the reported covariance
   (:func:`sahrs.estimator.errorstate.predict_both`);
2. :func:`air_data_filters` -- hdot from barometric altitude (fading-memory alpha-beta
   filter) when there is no rate column; smoothed airspeed and alpha rates;
3. :func:`sample_states` -- which air-data samples can be formed (validity, roll gating);
4. :func:`alignment_stage` -- initialization without INS
   (:mod:`sahrs.estimator.alignment`);
5. :func:`sahrs.estimator.magnetic.magnetic_stage` -- disturbance tests and the gated
   magnetic-vector update;
6. :func:`air_data_stage` -- air-data pitch and load-factor roll samples into their
   averaging blocks, a block's update when it closes (:mod:`sahrs.estimator.blocks`);
7. :func:`sahrs.estimator.supervisor.nis_stage` -- the groups' NIS statistics
   (widening the reported sigma of an overconfident filter), then :func:`output_stage` -- the divergence
   check and the frame's estimates.

Inputs, outputs, state, calibration and work buffers are the named records of
:mod:`sahrs.estimator.state`; the parameters are the record
:data:`sahrs.estimator.settings.PARAM_DTYPE`. Nothing is allocated per frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs.estimator.alignment import init_roll_typical, initialize, initialize_tilt, prealign
from sahrs.estimator.blocks import PITCH_BLOCK, ROLL_BLOCK, accumulate, finish_block
from sahrs.estimator.errorstate import fold, predict_both, quad3, reporting, sync_reported
from sahrs.estimator.magnetic import magnetic_stage
from sahrs.estimator.measurements import euler_jacobians, pitch_from_air_data, roll_from_load_factor
from sahrs.estimator.state import (
    CAL, G_MAG, G_PITCH, G_ROLL, INPUT, N_AIR, NX, OUTPUT, STATE, ST_ALIGNING, ST_CONDITIONS, ST_INVALID,
    ST_NO_SAMPLE, ST_USED, WORK, new_cal, new_state, new_work,
)  # fmt: skip
from sahrs.estimator.supervisor import N_SUBSTEPS_MAX, check_divergence, coast_gap, integrate_gap, nis_stage
from sahrs.propagation import copy33, euler_from_dcm_scalar, orthonormalize_inplace, rk2_step
from sahrs.rotation import wrap_angle

__all__ = ["run_frames", "new_state", "new_work", "new_cal", "INPUT", "OUTPUT", "STATE", "CAL", "WORK", "NX", "N_AIR"]


@njit(cache=True, error_model="numpy")
def fading_filter(f, z, t, tau):
    """Critically damped alpha-beta (fading-memory) tracker: f = (value, rate, samples, last time)."""
    n = f[2]
    if n == 0.0:
        f[0] = z
        f[1] = 0.0
    else:
        dt = t - f[3]
        if dt <= 0.0:
            return
        th = math.exp(-dt / tau)
        a = 1.0 - th * th
        b = (1.0 - th) * (1.0 - th)
        xp = f[0] + f[1] * dt
        r = z - xp
        f[0] = xp + a * r
        f[1] = f[1] + b * r / dt
    f[2] = n + 1.0
    f[3] = t


@njit(cache=True, error_model="numpy")
def _rates(st, wk, fr, g_ok, instantaneous):
    """Bias-corrected rates at the start (``wk.wa``) and end (``wk.w``) of the step."""
    w, wa, bias = wk.w, wk.wa, st.bias
    if g_ok:
        for j in range(3):
            wa[j] = (st.gyro_last[j] if instantaneous else fr.gyro[j]) - bias[j]
            w[j] = fr.gyro[j] - bias[j]
        if st.started == 0.0 or st.gyro_last[0] != st.gyro_last[0]:
            for j in range(3):
                wa[j] = w[j]
    else:
        for j in range(3):
            w[j] = st.gyro_last[j] - bias[j] if math.isfinite(st.gyro_last[j]) else 0.0
            wa[j] = w[j]


@njit(cache=True, error_model="numpy")
def propagate(st, wk, prm, fr):
    """Stage 1: propagate C_bn and P to the frame time; returns (gyro sample valid, dt).

    A step longer than ``max_step_s`` is propagated in sub-steps with the last valid rate
    (and the gap's extra process noise); one longer than ``gap_coast_s`` goes to
    :func:`sahrs.estimator.supervisor.coast_gap` (coast or re-align). While re-aligning
    after a gap or a divergence the held attitude is propagated without covariance."""
    t = fr.t
    g_ok = math.isfinite(fr.gyro[0]) and math.isfinite(fr.gyro[1]) and math.isfinite(fr.gyro[2])
    dt = 0.0
    if st.started == 1.0:
        dt = t - st.t
        if not (dt > 0.0):
            dt = 0.0
    _rates(st, wk, fr, g_ok, prm.gyro_sampling == 1.0)
    if (st.init == 1.0 or st.coast == 1.0) and dt > 0.0:
        cov = st.init == 1.0
        integrate = True
        if dt > prm.gap_coast:
            integrate = coast_gap(st, wk, prm, t, dt)  # the covariance grown over the gap
            cov = False
        nsub = min(max(int(math.ceil(dt / prm.max_step)), 1), N_SUBSTEPS_MAX)
        h = dt / nsub
        if dt > prm.gap_coast and integrate:
            integrate_gap(st, wk, g_ok, nsub, h)
            integrate = False
        for _ in range(nsub if integrate else 0):
            rk2_step(st.C, wk.wa, wk.w, h, wk.Ct)
            orthonormalize_inplace(wk.Ct)
            copy33(wk.Ct, st.C)
            if cov:
                predict_both(st, wk.w, h, prm, not g_ok, wk)
            for j in range(3):
                wk.wa[j] = wk.w[j]
    if g_ok:
        for j in range(3):
            st.gyro_last[j] = fr.gyro[j]
    if st.started == 0.0:
        st.t_first = t
    st.started = 1.0
    st.t = t
    return g_ok, dt


@njit(cache=True, error_model="numpy")
def air_data_filters(st, prm, fr):
    """Stage 2: the auxiliary filters; returns hdot (the rate column, else the baro
    filter's rate once settled, else NaN)."""
    t = fr.t
    if math.isfinite(fr.alt):
        if st.baro[2] == 0.0:
            st.baro_t0 = t
        fading_filter(st.baro, fr.alt, t, prm.baro_rate_time)
    if math.isfinite(fr.tas) and math.isfinite(fr.alpha):
        # the air-data sample interval (blocks count samples against the sensor's rate)
        last = st.air_last
        if last == last and 0.0 < t - last <= 1.0:
            if st.air_dt == st.air_dt:
                st.air_dt += 0.05 * ((t - last) - st.air_dt)
            else:
                st.air_dt = t - last
        st.air_last = t
        fading_filter(st.tas_f, fr.tas, t, prm.smooth_time)
        fading_filter(st.alpha_f, fr.alpha, t, prm.smooth_time)
    hdot = fr.alt_rate
    if not math.isfinite(hdot):
        hdot = np.nan
        # the filter has settled after two time constants of samples
        if st.baro[2] >= 3.0 and t - st.baro[3] < 1.0 and t - st.baro_t0 >= 2.0 * prm.baro_rate_time:
            hdot = st.baro[1]
    if math.isfinite(hdot):
        fading_filter(st.hdd, hdot, t, prm.baro_rate_time)
    return hdot


@njit(cache=True, error_model="numpy")
def _roll_conditions(st, prm, fr, p):
    """Coordinated, steady flight: the load-factor roll's assumptions hold."""
    return not (
        abs(fr.nf[1]) > prm.roll_ny_max
        or abs(fr.beta) > prm.roll_beta_max
        or abs(p) > prm.roll_p_max
        or not st.tas_f[2] >= 3.0
        or abs(st.tas_f[1]) > prm.roll_vdot_max
        or abs(st.alpha_f[1]) > prm.roll_alphadot_max
    )


@njit(cache=True, error_model="numpy")
def sample_states(st, prm, fr, g_ok, hdot, p):
    """Stage 3: can this frame's air-data pitch and load-factor roll samples be formed?
    Returns their status (ST_USED: yes)."""
    tas, alpha, beta = fr.tas, fr.alpha, fr.beta
    air_new = math.isfinite(tas) and math.isfinite(alpha)
    out_of_range = tas < prm.tas_min or abs(alpha) > prm.alpha_max or abs(beta) > prm.alpha_max
    pitch_state = ST_NO_SAMPLE
    if air_new:
        if not math.isfinite(beta):
            pitch_state = ST_INVALID
        elif not math.isfinite(hdot):
            pitch_state = ST_NO_SAMPLE
        elif out_of_range or abs(hdot) >= tas:
            pitch_state = ST_INVALID
        else:
            pitch_state = ST_USED
    roll_state = ST_NO_SAMPLE
    if air_new and math.isfinite(fr.nf[1]) and math.isfinite(fr.nf[2]):
        if not (math.isfinite(beta) and g_ok):
            roll_state = ST_INVALID
        elif out_of_range:
            roll_state = ST_INVALID
        elif _roll_conditions(st, prm, fr, p):
            roll_state = ST_USED
        else:
            roll_state = ST_CONDITIONS
    return pitch_state, roll_state


@njit(cache=True, error_model="numpy")
def _hold_magnetic(st, wk, fr):
    """Hold the (calibrated) magnetic sample, copy the reference field; (mag_ok, field_ok)."""
    mag_ok = True
    for j in range(3):
        if not math.isfinite(fr.mag[j]):
            mag_ok = False
    field_ok = True
    for j in range(3):
        wk.fvec[j] = fr.field[j]
        if not math.isfinite(wk.fvec[j]):
            field_ok = False
    if mag_ok:
        for j in range(3):
            st.mag_hold[j] = fr.mag[j]
        st.mag_hold_t = fr.t
    return mag_ok, field_ok


@njit(cache=True, error_model="numpy")
def alignment_stage(st, wk, prm, cal, fr, g_ok, dt, hdot, both, mag_ok, field_ok):
    """Stage 4: before the first estimate, the pre-alignment and the initialization;
    True on the frame that initialized the filter."""
    t = fr.t
    w = wk.w
    omag = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    typical = True  # this frame's load-factor roll is typical of the last seconds
    if not g_ok or omag > 2.0 * prm.init_rate_max:
        st.init_stat[2] = 0.0  # maneuvering: start the statistics again (as the pre-alignment)
    elif both:
        typical = init_roll_typical(st, prm, fr, wk.drate)
    pre_ready = True
    if prm.prealign > 0.0 and st.keep != 1.0:  # a kept gyro bias needs no pre-alignment
        pre_ready = prealign(st, prm, fr, g_ok, mag_ok, omag)
        if not (st.mag_hold_t == st.mag_hold_t and t - st.mag_hold_t <= 1.0):
            pre_ready = True  # no magnetic detector (now): initialize without it
            typical = True  # nor a pre-alignment bias for an atypical roll sample to spoil
    init_frame = False
    if both and omag < prm.init_rate_max and pre_ready and typical:
        init_frame = initialize(st, wk, prm, cal, fr, field_ok, dt, hdot)
    if (st.init == 0.0 and prm.init_fallback > 0.0 and t - st.t_first >= prm.init_fallback and g_ok
            and omag < prm.init_rate_max):
        init_frame = initialize_tilt(st, wk, prm, cal, fr, field_ok)
    if init_frame:
        sync_reported(st)
        st.t_init = t
        st.coast = 0.0
        st.keep = 0.0
        st.flags = 0.0
    return init_frame


@njit(cache=True, error_model="numpy")
def is_aligned(st, t):
    """Aligned: the first pitch and roll block updates applied (roll and pitch are then
    known; the heading too once the magnetic vector has set it: without a magnetic
    detector the heading stays unknown, reported with an infinite sigma), or, after a
    load-factor-tilt initialization without air data, 10 s of magnetic updates."""
    if st.nused[G_PITCH] > 0 and st.nused[G_ROLL] > 0:
        return True
    return st.heading_set == 1.0 and st.fallback == 1.0 and st.nused[G_MAG] > 0 and t - st.t_init >= 10.0


@njit(cache=True, error_model="numpy")
def _block_samples(st, wk, prm, fr, hdot, pitch_state, roll_state):
    """This frame's air-data samples into their blocks; returns their status."""
    t, w = fr.t, wk.w
    ro, pi_, he = euler_from_dcm_scalar(st.C)
    omag = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    # maneuver indicators for the block noise (sensor lags): vertical acceleration from
    # the hdot filter beyond a dead zone (calm climbs, descents and turns keep the
    # air-data pitch's full weight), smoothed alpha rate
    hdd = st.hdd[1] if st.hdd[2] >= 3.0 else 0.0
    hdd = abs(hdd) - prm.hdot_lag_dead_zone
    if hdd < 0.0:
        hdd = 0.0
    adot = st.alpha_f[1] if st.alpha_f[2] >= 3.0 else 0.0
    if pitch_state == ST_USED:
        if abs(pi_) > prm.pitch_meas_max or omag > prm.pitch_rate_max:
            pitch_state = ST_CONDITIONS
        else:
            th, dth = pitch_from_air_data(fr.tas, fr.alpha, fr.beta, hdot, ro)
            if math.isfinite(th):
                accumulate(st, PITCH_BLOCK, t, wrap_angle(th - pi_), fr, hdot, w, hdd, adot)
            else:
                pitch_state = ST_INVALID
    if roll_state == ST_USED:
        if abs(pi_) > prm.vertical_pitch:
            roll_state = ST_CONDITIONS
        else:
            ph = roll_from_load_factor(fr.tas, fr.alpha, fr.beta, fr.nf[1], fr.nf[2], w[0], w[1], w[2], wk.drate)
            if math.isfinite(ph):
                accumulate(st, ROLL_BLOCK, t, wrap_angle(ph - ro), fr, hdot, w, hdd, adot)
            else:
                roll_state = ST_INVALID
    return pitch_state, roll_state


@njit(cache=True, error_model="numpy")
def air_data_stage(st, wk, prm, fr, hdot, dt, aligned, pitch_state, roll_state, o):
    """Stage 6: the air-data pitch and load-factor roll; a block's update when it closes.
    Returns their status (pitch, roll); their NIS go to ``o.nis``."""
    if st.init != 1.0:
        return pitch_state, roll_state
    pitch_state, roll_state = _block_samples(st, wk, prm, fr, hdot, pitch_state, roll_state)
    for blk in range(2):
        t0 = st.blk_t0[blk]
        if t0 == t0:
            st.blk_frames[blk] += 1.0
            if fr.t - t0 >= prm.block - 0.5 * max(dt, 1e-6):
                res, nis = finish_block(blk, st, wk, prm, fr.t, aligned)
                o.nis[G_PITCH + blk] = nis
                if res == ST_USED:
                    fold(st, wk)
                if blk == 0:
                    pitch_state = res
                else:
                    roll_state = res
                st.blk_t0[blk] = np.nan
    return pitch_state, roll_state


@njit(cache=True, error_model="numpy")
def output_stage(st, wk, prm, cal, fr, o, aligned, field_ok):
    """Stage 7: the divergence check (:func:`sahrs.estimator.supervisor.check_divergence`)
    and the frame's estimates (NaN before the provisional attitude exists; while
    re-aligning, the held attitude with an infinite sigma)."""
    if check_divergence(st, prm, cal, fr.t):
        aligned = False
        for g in range(3):
            o.status[g] = ST_ALIGNING
    o.aligned = 1.0 if aligned else 0.0
    o.integrity = float(int(st.flags) | int(st.fflags))
    if st.init != 1.0 and st.coast != 1.0:
        _nan_outputs(o)
        return
    C = st.C
    ro, pi_, he = euler_from_dcm_scalar(C)
    o.roll = ro
    o.pitch = pi_
    o.heading = he
    o.mag_heading = wrap_angle(he - math.atan2(wk.fvec[1], wk.fvec[0])) if field_ok else np.nan
    euler_jacobians(C, wk.Jr, wk.Jp, wk.Jh)
    if st.init == 1.0:
        # the reported covariance: the filter's updates under the longer error
        # correlations of the reported model (docs/estimator.md section 6b)
        P = st.P_rep if reporting(prm) else st.P
        f = st.sig_infl  # the NIS supervisor's widening (1: consistent)
        # the detector's installation residual: constant in body axes, never averaged away
        c2 = prm.mag_residual**2 if st.nused[G_MAG] > 0 else 0.0
        for j in range(3):
            o.gyro_bias_sigma[j] = math.sqrt(max(P[3 + j, 3 + j], 0.0) * f)
        o.roll_sigma = math.sqrt(max(quad3(wk.Jr, P), 0.0) * f + c2)
        o.pitch_sigma = math.sqrt(max(quad3(wk.Jp, P), 0.0) * f + c2)
        o.heading_sigma = math.sqrt(max(quad3(wk.Jh, P), 0.0) * f + c2) if st.heading_set == 1.0 else np.inf
    else:
        o.roll_sigma = np.inf
        o.pitch_sigma = np.inf
        o.heading_sigma = np.inf
        for j in range(3):
            o.gyro_bias_sigma[j] = np.inf
    for j in range(3):
        o.gyro_bias[j] = st.bias[j] + cal.gyro_prior[j]  # the kernel sees the gyros less the prior
        o.mag_bias[j] = st.mb[j]
    for j in range(N_AIR):
        o.air_bias[j] = st.air_bias[j]
    copy33(C, o.C_bn)


@njit(cache=True, error_model="numpy")
def _nan_outputs(o):
    o.roll = np.nan
    o.pitch = np.nan
    o.heading = np.nan
    o.mag_heading = np.nan
    o.roll_sigma = np.nan
    o.pitch_sigma = np.nan
    o.heading_sigma = np.nan
    for j in range(3):
        o.gyro_bias[j] = np.nan
        o.gyro_bias_sigma[j] = np.nan
        o.mag_bias[j] = np.nan
    for j in range(N_AIR):
        o.air_bias[j] = np.nan
    for i in range(3):
        for j in range(3):
            o.C_bn[i, j] = np.nan


@njit(cache=True, error_model="numpy")
def run_frames(inp, prm, cal, state, out, work):
    """Run the EKF over the frames ``inp`` (N,) :data:`INPUT` from ``state`` (one
    :data:`STATE` record, updated in place) into ``out`` (N,) :data:`OUTPUT`.

    ``prm``: one :data:`~sahrs.estimator.settings.PARAM_DTYPE` record
    (``Settings.to_params().view(PARAM_DTYPE)``); ``cal``: one :data:`CAL` record;
    ``work``: one :data:`WORK` record (:func:`new_work`), reused across calls.
    """
    st, wk, p, c = state[0], work[0], prm[0], cal[0]
    for i in range(NX):
        wk.x[i] = 0.0
    for i in range(3):
        for j in range(3):
            wk.R3[i, j] = 0.0
            wk.Mb[i, j] = 0.0
    for k in range(inp.shape[0]):
        fr = inp[k]
        o = out[k]
        st.fflags = 0.0
        for g in range(3):
            o.nis[g] = np.nan
        g_ok, dt = propagate(st, wk, p, fr)
        hdot = air_data_filters(st, p, fr)
        pitch_state, roll_state = sample_states(st, p, fr, g_ok, hdot, wk.w[0])
        mag_ok, field_ok = _hold_magnetic(st, wk, fr)
        init_frame = False
        if st.init == 0.0:
            both = pitch_state == ST_USED and roll_state == ST_USED
            init_frame = alignment_stage(st, wk, p, c, fr, g_ok, dt, hdot, both, mag_ok, field_ok)
        aligned = is_aligned(st, fr.t)
        st_mag, nis_mag = magnetic_stage(st, wk, p, c, fr.t, mag_ok, field_ok, init_frame, aligned)
        o.nis[G_MAG] = nis_mag
        st_pitch, st_roll = air_data_stage(st, wk, p, fr, hdot, dt, aligned, pitch_state, roll_state, o)
        aligned = is_aligned(st, fr.t)
        o.status[G_MAG] = st_mag if aligned else ST_ALIGNING
        o.status[G_PITCH] = st_pitch if aligned else ST_ALIGNING
        o.status[G_ROLL] = st_roll if aligned else ST_ALIGNING
        nis_stage(st, p, o.nis, o.status)
        output_stage(st, wk, p, c, fr, o, aligned, field_ok)
