"""The named records of the EKF kernel: inputs, outputs, filter state, calibration, work.

Every record is a numpy structured dtype; the compiled code reads and writes its fields by
name (``st.P``, ``st.blk_n[blk]``, ``frame.gyro``), numba compiles a field to a fixed
offset, so the names cost nothing at run time. The batch API holds a record array with
one row per frame for the inputs (:data:`INPUT`) and outputs (:data:`OUTPUT`); the filter
state (:data:`STATE`), the stored calibration's covariance (:data:`CAL`) and the work
buffers (:data:`WORK`) are arrays of one record each, so that streaming and batch run the
same code on the same numbers and nothing is allocated per frame.
"""

from __future__ import annotations

import numpy as np

from sahrs.estimator.measurements import I_AIR_BIAS, N_STATES

__all__ = ["INPUT", "OUTPUT", "STATE", "CAL", "WORK", "NX", "N_AIR", "new_state", "new_work", "new_cal"]

NX = N_STATES
"""Error-state size: the paper's nine and the air-data error states."""
N_AIR = N_STATES - I_AIR_BIAS
"""Air-data error states (alpha, beta vane bias rad; ny bias g; roll-numerator scale)."""

# measurement groups: the columns of status and nis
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

# integrity flags (sahrs.estimator.Integrity): bits of the output's ``integrity``
IF_COAST = 1
IF_REALIGN_GAP = 2
IF_DIVERGED = 4
IF_WIDENED = 8
IF_AIR_RESET = 16

F8 = np.float64

INPUT = np.dtype([
    ("t", F8), ("gyro", F8, 3), ("mag", F8, 3), ("tas", F8), ("alpha", F8), ("beta", F8), ("alt", F8),
    ("alt_rate", F8), ("nf", F8, 3), ("field", F8, 3),
])  # fmt: skip
"""One frame of sensors: time (s), gyro (rad/s), *calibrated* magnetic reading (nT),
airspeed (m/s), alpha, beta (rad), barometric altitude (m) and its rate (m/s), load
factor (g), reference field in NED (nT; NaN: none)."""

OUTPUT = np.dtype([
    ("roll", F8), ("pitch", F8), ("heading", F8), ("mag_heading", F8), ("roll_sigma", F8), ("pitch_sigma", F8),
    ("heading_sigma", F8), ("aligned", F8), ("gyro_bias", F8, 3), ("mag_bias", F8, 3), ("air_bias", F8, N_AIR),
    ("C_bn", F8, (3, 3)), ("status", F8, 3), ("nis", F8, 3), ("integrity", F8), ("gyro_bias_sigma", F8, 3),
])  # fmt: skip
"""One frame of estimates (the fields of :class:`sahrs.estimator.Estimates`; aligned 1/0
and the status codes as floats, so that one frame reads as one float vector)."""

STATE = np.dtype([
    # nominal state, the filter's covariance (its gain) and the reported covariance (the
    # same updates under the reported error model: docs/estimator.md section 6b)
    ("C", F8, (3, 3)), ("bias", F8, 3), ("mb", F8, 3), ("air_bias", F8, N_AIR), ("P", F8, (NX, NX)),
    ("P_rep", F8, (NX, NX)),
    # time and the last gyro sample
    ("t", F8), ("t_first", F8), ("t_init", F8), ("started", F8), ("gyro_last", F8, 3),
    # alignment flags
    ("init", F8), ("heading_set", F8), ("fallback", F8),
    # fading-memory filters (value, rate, samples, last time) and their start
    ("baro", F8, 4), ("baro_t0", F8), ("tas_f", F8, 4), ("alpha_f", F8, 4), ("hdd", F8, 4),
    ("air_dt", F8), ("air_last", F8),
    # gating: start of the current run of rejections per group, accepted updates per group
    ("rej_start", F8, 3), ("nused", F8, 3), ("dip_rej_start", F8),
    # the magnetic sample held for the alignment, the per-sample gate's memory
    ("mag_hold", F8, 3), ("mag_hold_t", F8), ("last_mag_t", F8), ("mag_y_prev", F8, 3), ("mag_t0", F8),
    ("mag_step", F8), ("mag_cons", F8),
    # cumulative attitude and gyro-bias corrections (block referencing)
    ("xcum", F8, 6),
    # averaging blocks, [pitch, roll]: start, frames, samples, sums of the innovation, its
    # square and time, of the inputs (tas alpha beta hdot ny nz p q r), of xcum, of the
    # squared rates, vertical acceleration, alpha rate and sideslip; the sums of the
    # air-relative body velocities v, w against the time tau since the block's start
    # (tau, tau^2, v, w, tau v, tau w, v^2, w^2: their least-squares slopes), and the
    # sum and count of the inertial vertical acceleration over the samples whose hdot
    # came from the filter of the baro altitude
    ("blk_t0", F8, 2), ("blk_frames", F8, 2), ("blk_n", F8, 2), ("blk_sd", F8, 2), ("blk_sd2", F8, 2),
    ("blk_st", F8, 2), ("blk_in", F8, (2, 9)), ("blk_x", F8, (2, 6)), ("blk_w2", F8, (2, 3)), ("blk_hdd2", F8, 2),
    ("blk_ad2", F8, 2), ("blk_beta2", F8, 2), ("blk_kin", F8, (2, 10)),
    # pre-alignment least squares (gyro bias from the magnetic vector's rotation)
    ("pre_t0", F8), ("pre_N", F8, (3, 3)), ("pre_rhs", F8, 3), ("pre_S", F8, 3), ("pre_D", F8, 3),
    ("pre_b0", F8, 3), ("pre_count", F8), ("pre_last_t", F8), ("pre_wsum", F8, 3), ("pre_wt", F8),
    ("pre_bprev", F8, 3),
    # before the initialization: fading mean and mean square of the single-sample
    # load-factor roll, their count, the time of the last sample
    ("init_stat", F8, 4),
    # integrity supervisor (sahrs.estimator.supervisor): a held attitude while re-aligning
    # (coast 1), the last healthy attitude, the states kept through a re-alignment after a
    # gap (gyro bias, magnetic bias, air-data errors) and their covariance, the latched
    # flags and this frame's, the fading NIS mean per group, its count and the sigma
    # widening it asks for
    ("coast", F8), ("C_good", F8, (3, 3)), ("keep", F8), ("keep_x", F8, NX - 3), ("keep_P", F8, (NX - 3, NX - 3)),
    ("flags", F8), ("fflags", F8), ("nis_m", F8, 3), ("nis_n", F8, 3), ("sig_infl", F8),
    # 1 after a divergence: the gyro-bias memory is no longer trusted, the settings' prior is
    # the bias prior (errorstate.bias_prior)
    ("memory_off", F8),
])  # fmt: skip
"""Everything the filter remembers between frames (one record: :func:`new_state`)."""

CAL = np.dtype([("mcov", F8, (9, 9)), ("bvar", F8, 3), ("gyro_prior", F8, 3), ("gyro_var", F8, 3)])
"""What the kernel is given before the flight: the stored magnetic calibration (covariance
of M's entries given the bias, row-major index ``3 i + j``, and the bias variances, nT^2;
zero without a calibration) and the gyro-bias prior (mean rad/s, subtracted from every
gyro sample before the kernel sees it, and variance per axis, rad^2/s^2: the settings'
``gyro_bias_sigma_deg_s`` squared, or a :class:`sahrs.estimator.GyroBias` memory's)."""

_M3 = (F8, (3, 3))
WORK = np.dtype([
    ("x", F8, NX), ("Ct", *_M3), ("w", F8, 3), ("wa", F8, 3), ("w_tmp", F8, 3), ("Phi_a", *_M3), ("Phi_b", *_M3),
    ("M39", F8, (3, NX)), ("fvec", F8, 3), ("drate", F8, 3), ("sens", F8, 6), ("blk_mean", F8, 9),
    # three-measurement update (magnetic vector; R3 the gain's noise, R3g the per-sample
    # gate's, R3r the reported covariance's) and its Cholesky work
    ("y3", F8, 3), ("H3", F8, (3, NX)), ("R3", *_M3), ("R3g", *_M3), ("R3r", *_M3), ("PHt3", F8, (NX, 3)),
    ("S3", *_M3),
    ("L3", *_M3), ("K3", F8, (NX, 3)), ("w3", F8, 3),
    # one-measurement update (pitch, roll, sideslip)
    ("y1", F8, 1), ("H1", F8, (1, NX)), ("R1", F8, (1, 1)), ("PHt1", F8, (NX, 1)), ("S1", F8, (1, 1)),
    ("L1", F8, (1, 1)), ("K1", F8, (NX, 1)), ("w1", F8, 1), ("y2", F8, 1), ("H2", F8, (1, NX)), ("R2", F8, (1, 1)),
    # Euler Jacobians and the attitude-covariance algebra
    ("Jr", F8, 3), ("Jp", F8, 3), ("Jh", F8, 3), ("J", *_M3), ("Jinv", *_M3), ("T33", *_M3), ("Mb", *_M3),
    ("var_e", F8, 3), ("R", *_M3), ("C0", *_M3), ("nf", F8, 3), ("b_sig2", F8, 3), ("pre_b", F8, 3),
    ("pre_P", *_M3), ("wg0", F8, 3), ("wg1", F8, 3),
    # the search about the field: its cost per lambda, and the cost gap to the second branch
    ("field_cost", F8, 360), ("field_gap", F8, 1),
])  # fmt: skip
"""Work buffers of the kernel (one record: :func:`new_work`, reused across calls)."""


def new_state() -> np.ndarray:
    """A fresh filter state (nothing seen yet): an array of one :data:`STATE` record."""
    S = np.zeros(1, STATE)
    s = S[0]
    s["C"] = np.eye(3)
    for name in ("rej_start", "last_mag_t", "mag_hold_t", "dip_rej_start", "blk_t0", "pre_t0", "air_dt", "air_last",
                 "mag_y_prev", "mag_t0"):
        s[name] = np.nan
    s["mag_cons"] = 1.0
    s["C_good"] = np.eye(3)
    s["nis_m"] = 1.0
    s["sig_infl"] = 1.0
    return S


def new_work() -> np.ndarray:
    """The work buffers of :func:`sahrs.estimator.ekf.run_frames` (allocate once, reuse)."""
    return np.zeros(1, WORK)


def new_cal(mcov=None, bvar=None, gyro_prior=None, gyro_var=None) -> np.ndarray:
    """The kernel's calibration record (zeros: no magnetic calibration, no gyro-bias prior
    mean; ``gyro_var`` must be given for the kernel, :func:`sahrs.estimator.driver._cal_record`)."""
    c = np.zeros(1, CAL)
    if gyro_prior is not None:
        c[0]["gyro_prior"] = gyro_prior
    if gyro_var is not None:
        c[0]["gyro_var"] = gyro_var
    if mcov is not None:
        c[0]["mcov"] = mcov
        c[0]["bvar"] = bvar
    return c
