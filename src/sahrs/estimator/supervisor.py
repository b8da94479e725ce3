"""The integrity supervisor of the EKF: gaps and time jumps, divergence, overconfidence.

A backup attitude reference must not be confidently wrong; three checks watch the filter
(docs/estimator.md, section "Integrity"):

* **Gaps** (:func:`coast_gap`): a time step longer than ``gap_coast_s`` is not integrated
  as sub-steps of the held rate. The rate during the gap is unknown; its uncertainty is
  ``gyro_gap_rate_deg_s`` (correlated over the gap: the attitude variance grows by
  ``(rate sigma * dt)^2``), the bias uncertainty propagates as ``P_ab dt``, ``P_bb dt^2``
  and the random walks add theirs (:func:`sahrs.estimator.errorstate.predict` with the
  gap's held-rate noise over the one step). While the roll and pitch sigma after that stay
  below ``init_tilt_sigma_deg`` (what an alignment gives) the filter coasts on the rate
  interpolated between the samples before and after the gap (:func:`integrate_gap`); beyond it, an alignment knows more than the coasted filter and the filter
  re-aligns, keeping the gyro-bias, magnetic-bias and air-data error estimates (a bias
  changes only by its random walk over a gap). A step of any size costs one covariance
  prediction and at most :data:`N_SUBSTEPS_MAX` attitude sub-steps.
* **Divergence** (:func:`healthy`): a non-finite state, a gyro-bias estimate (the
  absolute one: a gyro-bias memory's mean included) or sigma beyond
  ``gyro_bias_max_deg_s``, an air-data error beyond ``air_bias_max_sigmas`` prior sigmas:
  the filter re-aligns from its priors, the settings' gyro-bias prior instead of a
  memory's (a memory the filter diverged from is not trusted again).
* **Overconfidence** (:func:`nis_stage`): per measurement group the fading mean of the
  normalized innovation squared per degree of freedom over ``nis_window`` updates (applied
  or rejected by the chi-square gate, each capped at :data:`NIS_CLIP`); a consistent filter
  keeps it near 1 (its standard deviation ``sqrt(2 / (dof N))``). A mean above
  ``1 + nis_band_sigmas`` of those means the covariance is smaller than the errors: the
  reported sigmas are widened by the square root of the largest such mean while it lasts.
  The filter's own covariance is left alone: widening it makes the filter follow the
  measurements whose errors raised the statistic (turbulence), which cost calm accuracy.

While re-aligning, the last attitude is held (propagated on the gyros with the kept bias)
and reported with an infinite sigma, so that no estimate is NaN after the first. Every
event sets a bit of the output's ``integrity`` (:class:`sahrs.estimator.Integrity`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sahrs.estimator.errorstate import air_bias_sigma, is_finite_state, predict_both, quad3, reporting
from sahrs.estimator.measurements import I_AIR_BIAS, euler_jacobians
from sahrs.estimator.state import (
    G_MAG, IF_AIR_RESET, IF_COAST, IF_DIVERGED, IF_REALIGN_GAP, IF_WIDENED, N_AIR, NX, ST_CHI2, ST_USED,
)  # fmt: skip
from sahrs.propagation import copy33, orthonormalize_inplace, rk2_step

N_SUBSTEPS_MAX = 64
"""Most attitude sub-steps of one frame (a coasted gap of up to ``64 max_step_s``)."""
NIS_CLIP = 6.0
"""Each update's NIS per degree of freedom enters the mean at most this: one outlier
(the chi-square tail) cannot raise the alarm alone, a sustained excess still does."""


@njit(cache=True, error_model="numpy")
def set_flag(st, bit, latched):
    """Set an integrity bit for this frame (``latched``: until the next initialization).

    Callers pass the bit as ``np.int64`` and ``latched`` as ``np.True_``/``np.False_``:
    numba compiles a kernel once per value of a literal argument."""
    if latched:
        st.flags = float(int(st.flags) | bit)
    st.fflags = float(int(st.fflags) | bit)


@njit(cache=True, error_model="numpy")
def restart(st, t, keep):
    """Start a new alignment at time t, the attitude held (reported with infinite sigma).

    ``keep``: the bias and air-data estimates and their covariance are kept for the
    alignment's prior (:func:`restore_kept`); otherwise they start from zero and the
    attitude from the last healthy one.
    """
    if keep:
        for j in range(3):
            st.keep_x[j] = st.bias[j]
            st.keep_x[3 + j] = st.mb[j]
        for j in range(N_AIR):
            st.keep_x[6 + j] = st.air_bias[j]
        for i in range(NX - 3):
            for j in range(NX - 3):
                st.keep_P[i, j] = st.P[3 + i, 3 + j]
        st.keep = 1.0
    else:
        st.keep = 0.0
        copy33(st.C_good, st.C)
        for j in range(3):
            st.bias[j] = 0.0
            st.mb[j] = 0.0
        for j in range(N_AIR):
            st.air_bias[j] = 0.0
    st.init = 0.0
    st.coast = 1.0
    st.heading_set = 0.0
    st.fallback = 0.0
    st.t_first = t
    for g in range(3):
        st.nused[g] = 0.0
        st.rej_start[g] = np.nan
        st.nis_m[g] = 1.0
        st.nis_n[g] = 0.0
    st.blk_t0[0] = np.nan
    st.blk_t0[1] = np.nan
    st.pre_t0 = np.nan
    st.init_stat[2] = 0.0
    st.dip_rej_start = np.nan
    st.mag_t0 = np.nan
    st.mag_step = 0.0


@njit(cache=True, error_model="numpy")
def restore_kept(st):
    """After the alignment's prior (:func:`sahrs.estimator.errorstate.reset_prior`): the
    kept bias and air-data estimates and their covariance instead of the priors."""
    if st.keep != 1.0:
        return
    for j in range(3):
        st.bias[j] = st.keep_x[j]
        st.mb[j] = st.keep_x[3 + j]
    for j in range(N_AIR):
        st.air_bias[j] = st.keep_x[6 + j]
    for i in range(NX - 3):
        for j in range(NX - 3):
            st.P[3 + i, 3 + j] = st.keep_P[i, j]


@njit(cache=True, error_model="numpy")
def coast_gap(st, wk, prm, t, dt):
    """A step ``dt`` longer than ``gap_coast_s``: grow the covariance over it and decide.

    Returns True when the filter coasts (the caller integrates the held rate over the
    step), False when it re-aligns (attitude held) or is not running."""
    set_flag(st, np.int64(IF_COAST), np.False_)
    # the open averaging blocks describe the attitude before the gap: dropped
    st.blk_t0[0] = np.nan
    st.blk_t0[1] = np.nan
    if st.init != 1.0:
        return False
    for j in range(3):
        wk.w_tmp[j] = 0.0
    predict_both(st, wk.w_tmp, dt, prm, np.True_, wk)
    euler_jacobians(st.C, wk.Jr, wk.Jp, wk.Jh)
    tilt_var = max(quad3(wk.Jr, st.P), quad3(wk.Jp, st.P))
    if tilt_var <= prm.init_tilt_sigma**2:
        return True
    restart(st, t, np.True_)
    set_flag(st, np.int64(IF_REALIGN_GAP), np.True_)
    return False


@njit(cache=True, error_model="numpy")
def integrate_gap(st, wk, g_ok, nsub, h):
    """The attitude over a coasted gap: ``nsub`` RK2 steps of ``h`` on the rate
    interpolated linearly from the last valid sample before the gap to the frame's."""
    w0, w1, bias = wk.wg0, wk.wg1, st.bias
    for j in range(3):
        w1[j] = wk.w[j]
        w0[j] = st.gyro_last[j] - bias[j] if math.isfinite(st.gyro_last[j]) else w1[j]
        if not g_ok:
            w1[j] = w0[j]
    for i in range(nsub):
        a = i / nsub
        b = (i + 1.0) / nsub
        for j in range(3):
            wk.wa[j] = w0[j] + a * (w1[j] - w0[j])
            wk.w_tmp[j] = w0[j] + b * (w1[j] - w0[j])
        rk2_step(st.C, wk.wa, wk.w_tmp, h, wk.Ct)
        orthonormalize_inplace(wk.Ct)
        copy33(wk.Ct, st.C)


@njit(cache=True, error_model="numpy")
def healthy(st, prm, cal):
    """False when the filter has left physics: non-finite state (or reported covariance), a
    gyro-bias estimate (absolute: the kernel's bias plus the memory's mean ``cal.gyro_prior``)
    or sigma beyond ``gyro_bias_max``, an air-data error beyond ``air_bias_max`` prior sigmas."""
    if not is_finite_state(st):
        return False
    if reporting(prm):
        for i in range(NX):
            if not (0.0 <= st.P_rep[i, i] < np.inf):
                return False
    bmax = prm.gyro_bias_max
    for j in range(3):
        if abs(st.bias[j] + cal.gyro_prior[j]) > bmax or st.P[3 + j, 3 + j] > bmax * bmax:
            return False
    for j in range(N_AIR):
        lim = prm.air_bias_max * air_bias_sigma(prm, j)
        if lim > 0.0 and (abs(st.air_bias[j]) > lim or st.P[I_AIR_BIAS + j, I_AIR_BIAS + j] > lim * lim):
            return False
    return True


N_AIR_CHECKED = 3
"""The air-data error states whose estimate is checked against its prior by
:func:`check_air_biases`: the vane biases and the lateral load-factor bias (the roll-scale
state also absorbs wind and is left to the divergence bound)."""


@njit(cache=True, error_model="numpy")
def check_air_biases(st, prm):
    """Drop the air-data error estimates when one is beyond ``air_bias_reset_sigmas``
    of its prior sigma (True when dropped).

    The true vane and load-factor biases are draws of their priors, and an estimate
    lies between the prior mean and the truth, so an estimate many prior sigmas out is
    not a bias: it is what the states absorbed while the attitude was wrong and its
    covariance too small (an initialization on a wrong branch in a steady turn, which
    the attitude later leaves while these slow states keep the error and report it
    as known). The estimates restart from zero with their prior covariance and no
    correlation with the other states (in the filter's and the reported covariance);
    the attitude is kept.
    """
    lim_s = prm.air_bias_reset
    if not (lim_s > 0.0):
        return False
    bad = False
    for j in range(N_AIR_CHECKED):
        sg = air_bias_sigma(prm, j)
        if sg > 0.0 and abs(st.air_bias[j]) > lim_s * sg:
            bad = True
    if not bad:
        return False
    for j in range(N_AIR):
        k = I_AIR_BIAS + j
        sg = air_bias_sigma(prm, j)
        st.air_bias[j] = 0.0
        for i in range(NX):
            st.P[k, i] = 0.0
            st.P[i, k] = 0.0
            st.P_rep[k, i] = 0.0
            st.P_rep[i, k] = 0.0
        st.P[k, k] = sg * sg
        st.P_rep[k, k] = sg * sg
    return True


@njit(cache=True, error_model="numpy")
def check_divergence(st, prm, cal, t):
    """After the frame's updates: re-align on divergence (True), else remember the
    attitude; air-data error estimates far outside their priors are dropped
    (:func:`check_air_biases`). After a divergence a gyro-bias memory is dropped: the
    re-alignment and every later one start from the settings' prior (absolute bias 0,
    :func:`sahrs.estimator.errorstate.bias_prior`)."""
    if st.init != 1.0:
        return False
    if healthy(st, prm, cal):
        copy33(st.C, st.C_good)
        if check_air_biases(st, prm):
            set_flag(st, np.int64(IF_AIR_RESET), np.False_)
        return False
    restart(st, t, np.False_)
    st.memory_off = 1.0
    for j in range(3):
        st.bias[j] = -cal.gyro_prior[j]  # the held attitude propagates on the raw gyros
    set_flag(st, np.int64(IF_DIVERGED), np.True_)
    return True


@njit(cache=True, error_model="numpy")
def nis_stage(st, prm, nis, status):
    """Feed each group's NIS (updates applied or rejected by the chi-square gate) to its
    fading mean; ``st.sig_infl``: the largest mean above its band (1: none)."""
    st.sig_infl = 1.0
    if not (prm.nis_window > 0.0) or st.init != 1.0:
        return
    win = prm.nis_window
    for g in range(3):
        e = nis[g]
        dof = 3.0 if g == G_MAG else 1.0
        if (status[g] == ST_USED or status[g] == ST_CHI2) and math.isfinite(e):
            n = st.nis_n[g] + 1.0
            st.nis_n[g] = n
            st.nis_m[g] += (min(e / dof, NIS_CLIP) - st.nis_m[g]) / min(n, win)
        m = st.nis_m[g]
        if st.nis_n[g] >= win and m > 1.0 + prm.nis_band * math.sqrt(2.0 / (dof * win)) and m > st.sig_infl:
            st.sig_infl = m
    if st.sig_infl > 1.0:
        set_flag(st, np.int64(IF_WIDENED), np.False_)
