"""Tuning of the SAHRS estimator: sensor noise, process noise, gates and thresholds.

Every setting is declared once, in :data:`SETTINGS`: its name (with the unit where it is
not SI: ``_deg``, ``_deg_s``, ``_nT``, ``_g``), default, section, documentation, range
check and the kernel parameter it becomes (SI and radians). From that one table come the
frozen dataclass :class:`Settings` (fields, docstring, validation), the kernel's
parameter record :data:`PARAM_DTYPE` (:meth:`Settings.to_params`, :data:`PARAM_NAMES`) and
the settings list of ``docs/estimator.md`` (:func:`settings_markdown`, checked by a test).
A settings file (:mod:`sahrs.io.settings`, JSON with exactly these names) stays readable:
the numbers are the ones a flight-test engineer reads off a sensor specification.

The defaults match the ``default`` sensor preset of the simulation bench (flight-control
gyros with ~1 deg/s bias, ~1 % scale factor; a calibrated strapdown magnetic detector with
a crustal anomaly of a few hundred nT left in the field; air data and load factor of
ordinary quality). They were tuned on seeds that differ from the acceptance seeds and
never read any truth at run time. See ``docs/estimator.md`` for the reasoning behind
each value.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, NamedTuple

import numpy as np

from sahrs import G0
from sahrs.validation import check_setting

__all__ = ["Settings", "Setting", "SETTINGS", "PARAM_NAMES", "PARAM_DTYPE", "N_PARAMS", "GYRO_SAMPLING", "MAG_GATES",
           "REPORTED_OFF", "settings_markdown"]  # fmt: skip

REPORTED_OFF = {"reported_field_error_time_s": 0.0, "reported_gyro_scale_time_s": 0.0,
                "reported_gyro_misalignment_deg": 0.0}
"""Settings that make the reported covariance the filter's own (``Settings(**REPORTED_OFF)``:
every output bit for bit that of the filter without ``P_rep``; docs/estimator.md section 6b)."""

GYRO_SAMPLING = ("average", "instantaneous")
"""How gyro samples relate to the frame interval: ``average`` (integrating sensor:
sample k is the mean rate over (t[k-1], t[k]]) or ``instantaneous`` (rate at t[k])."""
MAG_GATES = ("inflated", "per-sample")
"""What the magnetic chi-square gate compares the innovation with: the gain's covariance
(slow errors inflated) or one sample's variance (docs/estimator.md section 4)."""

_DEG = math.pi / 180.0


class Setting(NamedTuple):
    """One estimator setting: the single place it is declared.

    ``kernel`` names the kernel parameter (a field of :data:`PARAM_DTYPE`, read by the
    compiled code as ``prm.<kernel>``) and ``to_kernel`` computes it from the
    :class:`Settings` (SI, radians); ``kernel=None``: used outside the kernel.
    ``check``: ``">=0"`` (finite, >= 0; the default), ``">0"``, ``"fraction"`` (0 < v <= 1),
    ``"count"`` (integer >= 1) or ``"choice"`` (one of ``choices``; the kernel gets its index).
    """

    name: str
    default: object
    section: str
    doc: str
    kernel: str | None = None
    to_kernel: Callable | None = None
    check: str = ">=0"
    choices: tuple = ()


def _own(name, scale=1.0):
    return lambda s: getattr(s, name) * scale


def _sq(name, scale=1.0):
    return lambda s: (getattr(s, name) * scale) ** 2


def _choice(name, choices):
    return lambda s: float(choices.index(getattr(s, name)))


_PROP = "Propagation (paper §3.1)"
_PROC = "Process noise (gyro errors)"
_MAG = "Magnetic vector"
_AIR = "Air-data pitch and load-factor roll (averaging blocks)"
_ROLL = "Roll gating (assumptions of the load-factor roll)"
_GATE = "Chi-square gates"
_INIT = "Initialization (no INS)"
_BIAS = "Air-data error states (beyond the paper's nine; 0 sigma removes a state)"
_SUP = "Integrity supervisor (gaps, divergence, consistency)"
_HONEST = "Honest sigma (errors the filter's model leaves out)"


def _s(name, default, section, doc, kernel=None, convert=None, check=">=0", choices=()):
    """A Setting whose kernel parameter is, by default, the value itself."""
    if kernel is not None and convert is None:
        convert = _choice(name, choices) if check == "choice" else _own(name)
    return Setting(name, default, section, doc, kernel, convert, check, choices)


SETTINGS = (
    _s("gyro_sampling", "average", _PROP,
       '``"average"`` (each gyro sample is the mean rate over the frame interval, as the '
       'flight-control gyros and the simulation deliver them) or ``"instantaneous"`` (samples '
       "at the frame instants; RK2 then uses the rates at both ends of the step).",
       "gyro_sampling", check="choice", choices=GYRO_SAMPLING),
    _s("max_step_s", 0.2, _PROP,
       "Longest time step propagated as one; longer gaps are propagated in sub-steps with the "
       "last valid rate and extra process noise (``gyro_gap_rate_deg_s``).", "max_step", check=">0"),
    _s("gyro_gap_rate_deg_s", 5.0, _PROP,
       "1-sigma rate uncertainty assumed while a gyro sample is missing (held rate).",
       "gyro_gap_rate", _own("gyro_gap_rate_deg_s", _DEG)),
    _s("gyro_noise_deg_s_rthz", 0.01, _PROC, "Rate white-noise density (angle random walk), deg/s/sqrt(Hz).",
       "gyro_noise_psd", _sq("gyro_noise_deg_s_rthz", _DEG), check=">0"),
    _s("gyro_bias_sigma_deg_s", 1.5, _PROC,
       "Initial 1-sigma gyro bias per axis (in-flight start, bias unknown). A gyro-bias memory "
       "(sahrs.estimator.GyroBias) replaces it with its own sigma and the repeatability below, "
       "until a divergence: the re-alignment after one starts from this prior again.",
       "gyro_bias_sigma", _own("gyro_bias_sigma_deg_s", _DEG)),
    _s("gyro_bias_repeatability_deg_s", 0.05, _PROC,
       "1-sigma change of a gyro's bias between the run a gyro-bias memory was taken from and the "
       "next (switch-on repeatability, temperature), added to the memory's sigma; 0 for pieces cut "
       "from one continuous run."),
    _s("gyro_bias_walk_deg_s_rts", 0.004, _PROC, "Bias random-walk density, deg/s/sqrt(s) (slow drift).",
       "gyro_bias_walk_psd", _sq("gyro_bias_walk_deg_s_rts", _DEG)),
    _s("gyro_scale_sigma", 0.01, _PROC,
       "Gyro scale-factor error (fraction, 1-sigma). Enters as attitude process noise proportional "
       "to the rate (see ``gyro_scale_time_s``).",
       "scale_psd", lambda s: s.gyro_scale_sigma**2 * s.gyro_scale_time_s),
    _s("gyro_misalignment_deg", 0.0, _PROC,
       "Gyro axis misalignment (1-sigma): the rate about the other two axes leaks into each axis. "
       "Attitude process noise like the scale factor's: per axis ``(misalignment * omega_j)^2 * "
       "gyro_scale_time_s`` summed over the other two axes (kernel: ``misalign_psd``). 0 by "
       "default: 0.3 in the filter's gain cost hard-flight accuracy on the default sensors (whose "
       "terms are drawn with a 0.1 deg sigma); the reported covariance counts "
       "``reported_gyro_misalignment_deg`` instead (docs/estimator.md sections 6a, 6b).",
       "misalign_psd", lambda s: math.radians(s.gyro_misalignment_deg) ** 2 * s.gyro_scale_time_s),
    _s("gyro_scale_time_s", 5.0, _PROC,
       "Correlation time that turns the scale-factor error into white noise: per axis, the attitude "
       "noise density grows by ``(gyro_scale_sigma * omega_i)^2 * time`` (kernel: ``scale_psd``)."),
    _s("mag_noise_nT", 30.0, _MAG, "Detector white noise per sample and axis.",
       "mag_noise_var", _sq("mag_noise_nT"), check=">0"),
    _s("field_error_nT", 100.0, _MAG,
       "1-sigma error of the reference field per NED axis (IGRF commission error and crustal "
       "anomaly: the default bench's 150 nT rms anomaly is its vertical component; the horizontal "
       "ones, which set the heading, are 30-140 nT): slowly varying.",
       "field_error_var", _sq("field_error_nT")),
    _s("field_error_time_s", 5.0, _MAG,
       "Correlation time of ``field_error_nT``; the per-sample variance is inflated by "
       "``field_error_time_s / dt`` so that the information gained over that time equals one "
       "sample of the correlated error.", "field_error_time"),
    _s("mag_bias_sigma_nT", 100.0, _MAG,
       "Initial 1-sigma of the residual magnetic bias states (after calibration). When a "
       "calibration is given its bias covariance is added.", "mag_bias_sigma"),
    _s("mag_bias_walk_nT_rts", 1.0, _MAG, "Residual-bias random walk, nT/sqrt(s).",
       "mag_bias_walk_psd", _sq("mag_bias_walk_nT_rts")),
    _s("mag_strength_tol", 0.06, _MAG,
       "Magnetic disturbance rejection: a sample whose strength differs from IGRF by more than "
       "this fraction is rejected (status DISTURBANCE).", "mag_strength_tol"),
    _s("mag_dip_tol_deg", 5.0, _MAG,
       "Idem for the dip (inclination) angle, computed with the estimated tilt; the current "
       "3-sigma tilt uncertainty is added to the bound.", "mag_dip_tol", _own("mag_dip_tol_deg", _DEG)),
    _s("igrf_interval_s", 10.0, _MAG,
       "The IGRF is evaluated again when this time has passed since the last evaluation (never "
       "every frame; :func:`sahrs.estimator.reference_field`)."),
    _s("igrf_distance_m", 2000.0, _MAG,
       "... or when the position has moved this far since the last evaluation."),
    _s("block_s", 2.0, _AIR,
       "Length of the averaging blocks. Samples inside a block are averaged; the block's "
       "measurement noise is the spread inside the block (``block_spread_gain`` times its "
       "variance over the number of samples) plus the sensor-specification floor below.",
       "block", check=">0"),
    _s("block_min_fraction", 0.5, _AIR,
       "A block is used only if at least this fraction of the samples it could have held were "
       'valid and met the conditions; "could have held" counts against the air-data sensor\'s '
       "own rate (measured from the intervals between its samples), not the frames: 10 Hz air "
       "data at 30 Hz frames fill a block.", "block_min_fraction", check="fraction"),
    _s("block_spread_gain", 3.0, _AIR, "Inflation of the spread term for serial correlation inside the block (gusts).",
       "block_spread_gain"),
    _s("alpha_sigma_deg", 0.3, _AIR, "Systematic (bias-like) error of the alpha vane, 1-sigma.",
       "alpha_sigma", _own("alpha_sigma_deg", _DEG)),
    _s("beta_sigma_deg", 0.3, _AIR, "Systematic (bias-like) error of the beta vane, 1-sigma.",
       "beta_sigma", _own("beta_sigma_deg", _DEG)),
    _s("tas_sigma_m_s", 1.5, _AIR, "Systematic true-airspeed error.", "tas_sigma"),
    _s("hdot_sigma_m_s", 0.3, _AIR, "Systematic error of the altitude rate.", "hdot_sigma"),
    _s("load_factor_sigma_g", 0.0075, _AIR, "Systematic error (bias) of each load-factor axis.", "nf_sigma"),
    _s("air_data_error_time_s", 7.0, _AIR,
       "Correlation time of the systematic sensor errors above that the air-data error states do "
       "not model (airspeed, altitude rate, wind, flight-condition dependence): the block variance "
       "from them is inflated by ``air_data_error_time_s / block_s`` so that repeated blocks do "
       "not average them away.", "air_error_time"),
    _s("pitch_floor_deg", 0.15, _AIR, "Model-error floor (wind, approximations) added to the pitch block's noise.",
       "pitch_floor", _own("pitch_floor_deg", _DEG)),
    _s("roll_floor_deg", 0.2, _AIR, "Model-error floor added to the roll block's noise.",
       "roll_floor", _own("roll_floor_deg", _DEG)),
    _s("baro_rate_time_s", 1.0, _AIR,
       "Time constant of the alpha-beta filter giving hdot from barometric altitude when the record "
       "has no altitude-rate column.", "baro_rate_time", check=">0"),
    _s("tas_min_m_s", 30.0, _AIR, "Below this airspeed the air-data measurements are not formed (INVALID).",
       "tas_min", check=">0"),
    _s("alpha_max_deg", 40.0, _AIR, "Beyond this angle of attack the vanes are not trusted (INVALID).",
       "alpha_max", _own("alpha_max_deg", _DEG)),
    _s("roll_ny_max_g", 0.05, _ROLL, "Coordinated flight: |ny| below this.", "roll_ny_max"),
    _s("roll_beta_max_deg", 2.0, _ROLL, "Coordinated flight: |beta| below this.",
       "roll_beta_max", _own("roll_beta_max_deg", _DEG)),
    _s("roll_tas_rate_max_m_s2", 1.5, _ROLL, "Nearly constant airspeed: |dV/dt| (smoothed) below this.",
       "roll_vdot_max"),
    _s("roll_alpha_rate_max_deg_s", 1.5, _ROLL, "Nearly constant alpha: |d alpha/dt| (smoothed) below this.",
       "roll_alphadot_max", _own("roll_alpha_rate_max_deg_s", _DEG)),
    _s("roll_rate_max_deg_s", 10.0, _ROLL, "Not rolling hard: |p| below this (the derivative terms of the assumption grow).",
       "roll_p_max", _own("roll_rate_max_deg_s", _DEG)),
    _s("vertical_pitch_deg", 60.0, _ROLL,
       "Away from vertical flight: the roll measurement only when |pitch| is below this (Euler roll "
       "is undefined at +-90 deg).", "vertical_pitch", _own("vertical_pitch_deg", _DEG)),
    _s("pitch_meas_max_deg", 70.0, _ROLL, "The air-data pitch only when |estimated pitch| is below this.",
       "pitch_meas_max", _own("pitch_meas_max_deg", _DEG)),
    _s("pitch_rate_max_deg_s", 30.0, _ROLL,
       "The air-data pitch only when the body rate magnitude is below this (the block average is "
       "meaningless in a fast roll or loop).", "pitch_rate_max", _own("pitch_rate_max_deg_s", _DEG)),
    _s("smooth_time_s", 0.5, _ROLL, "Time constant of the smoothing behind the airspeed and alpha rates.",
       "smooth_time", check=">0"),
    _s("chi2_mag", 21.1, _GATE,
       "Bound on the normalized innovation squared of the magnetic vector (3 degrees of freedom, "
       "probability 0.9999).", "chi2_mag", check=">0"),
    _s("chi2_angle", 15.1, _GATE, "Idem for the air-data pitch and the load-factor roll (1 degree of freedom).",
       "chi2_angle", check=">0"),
    _s("reopen_after_s", 10.0, _GATE,
       "After rejections by the gate lasting this long without one accepted update, the gate "
       "re-opens: the attitude and bias covariance is scaled up so that the rejected innovation "
       "becomes plausible, and the update is applied.", "reopen_after"),
    _s("mag_gate", "inflated", _GATE,
       '``"inflated"``: the magnetic chi-square gate uses the gain\'s R, whose slowly varying part '
       'is inflated by its correlation time over the sample interval. ``"per-sample"``: the gate '
       "uses one sample's variance, with the step hold and the widening below (docs/estimator.md "
       "section 4): a magnetic disturbance is coasted through on the gyros; not the default because "
       "on the real ArduPlane log it made the monitor declare the healthy autopilot attitude failed "
       "during aerobatics.", "mag_gate", check="choice", choices=MAG_GATES),
    _s("mag_step_nT", 600.0, _GATE,
       'With ``mag_gate = "per-sample"``: a run of magnetic rejections that starts with the '
       "innovation jumping by more than this from the last accepted one, once the filter has used "
       "the magnetic vector for ``reopen_step_s``, is a sensor step (the state cannot jump): it "
       "re-opens only after ``reopen_step_s`` instead of ``reopen_after_s``, so that a magnetic "
       "disturbance is coasted through on the gyros. 0 switches this off.", "mag_step"),
    _s("reopen_step_s", 120.0, _GATE, "See ``mag_step_nT``.", "reopen_step"),
    _s("mag_gate_adapt_time_s", 30.0, _GATE,
       'With ``mag_gate = "per-sample"`` the gate compares the innovation with one sample\'s '
       "modelled variance; when the detector is worse than modelled (a poorly calibrated "
       "magnetometer) that variance is scaled by the fading mean (this time constant) of the NIS "
       "per degree of freedom, never below 1. 0 switches the adaptation off.", "mag_gate_adapt_time"),
    _s("init_tilt_sigma_deg", 10.0, _INIT,
       "Prior 1-sigma of the provisional tilt (from one sample of air-data pitch and load-factor "
       "roll) before the initial iterated update.", "init_tilt_sigma", _own("init_tilt_sigma_deg", _DEG)),
    _s("init_heading_sigma_deg", 30.0, _INIT,
       "Prior 1-sigma of the provisional heading (the levelled magnetic vector).",
       "init_heading_sigma", _own("init_heading_sigma_deg", _DEG)),
    _s("init_rate_max_deg_s", 5.0, _INIT,
       "The initialization waits for a frame with body rate below this (and the roll conditions "
       "met), so that one sample of each measurement describes the attitude.",
       "init_rate_max", _own("init_rate_max_deg_s", _DEG)),
    _s("init_iterations", 4, _INIT, "Gauss-Newton iterations of the initial update (relinearized each time).",
       "init_iterations", lambda s: float(s.init_iterations), check="count"),
    _s("prealign_s", 4.0, _INIT,
       "Before the initialization, the gyro bias is estimated over this window from the rotation "
       "of the magnetic vector in body axes (``db/dt = -(omega_m - b_g) x b``, least squares with "
       "the bias prior): the two components across the field are observable, which cuts the error "
       "of the first load-factor roll. 0 disables it.", "prealign"),
    _s("init_ambiguity_wait_s", 90.0, _INIT,
       "The search about the field (docs/estimator.md section 5) is ambiguous when a second "
       "attitude, more than ``AMBIGUITY_SEPARATION_DEG`` (30) from the best along the family, fits "
       "within ``AMBIGUITY_COST`` (9, a 3-sigma difference) of its cost: the mirror branch of a "
       "start in a turn with a yaw-rate bias along the field, which the pre-alignment cannot see "
       "(roll +28 instead of -29 deg, heading 110 deg off, at a 0.4 deg sigma). The initialization "
       "then waits, the pre-alignment's window growing as the turn turns the field in body axes, "
       "until the branches are told apart or this long after the pre-alignment began; then it "
       "takes the best. 0 never waits.", "init_ambiguity_wait"),
    _s("init_fallback_s", 20.0, _INIT,
       "When no air-data pitch and load-factor roll could be formed for this long (a record without "
       "alpha/beta, or air data failed), initialize the tilt from the load factor as a gravity vector "
       "(``n ~ C_nb (0, 0, 1)`` in unaccelerated flight) and the heading from the magnetic vector; "
       "afterwards only the measurements that can be formed are used (then the magnetic vector alone "
       "bounds the attitude, except for rotation about the field). 0 disables the fallback.",
       "init_fallback"),
    _s("alpha_bias_sigma_deg", 0.3, _BIAS,
       "Prior 1-sigma of the alpha-vane bias, state ``AIR_BIAS[0]`` (the sensor specification). It "
       "enters the air-data pitch (~cos of the roll) and the load-factor roll; the magnetic vector "
       "makes it observable whenever the heading changes.", "alpha_bias_sigma", _own("alpha_bias_sigma_deg", _DEG)),
    _s("beta_bias_sigma_deg", 0.3, _BIAS, "Prior 1-sigma of the beta-vane bias, state ``AIR_BIAS[1]`` (~sin of the roll).",
       "beta_bias_sigma", _own("beta_bias_sigma_deg", _DEG)),
    _s("ny_bias_sigma_g", 0.0075, _BIAS,
       "Prior 1-sigma of the lateral load-factor bias (state ``AIR_BIAS[2]``): the dominant error of "
       "the load-factor roll in level flight (1 mg ~ 0.06 deg).", "ny_bias_sigma"),
    _s("roll_scale_sigma", 0.015, _BIAS,
       "Prior 1-sigma of the relative error of the load-factor roll's numerator ``g ny + r u - p w`` "
       "against its denominator (yaw-rate scale factor, airspeed bias; state ``AIR_BIAS[3]``): its "
       "effect ~sin(phi) cos(phi) is odd in the bank.", "roll_scale_sigma"),
    _s("coordinated_beta_sigma_deg", 0.2, _BIAS,
       "1-sigma of the true sideslip in coordinated flight. The load-factor roll assumes it "
       'negligible (paper §3.2, assumption 2: "the flight control system auto-trims sideslip to '
       'zero"); under the same assumption the mean vane reading over a roll block is the vane\'s '
       "bias, and each roll block also updates the state ``AIR_BIAS[1]`` with it (inflated like "
       "the systematic errors). 0 disables it (an aircraft that is not trimmed to zero sideslip, or "
       "whose trim uses the same vane).", "coordinated_beta_sigma", _own("coordinated_beta_sigma_deg", _DEG)),
    _s("air_bias_time_s", 3000.0, _BIAS,
       "The air-data error states are random walks whose variance grows by their prior over this "
       "time (slow changes of the errors with the flight condition).", "air_bias_time"),
    _s("air_data_lag_s", 0.1, _AIR,
       "Unsteady flight: sensor lags and the neglected derivatives of the roll assumptions make "
       "errors that grow with the change of the body rates inside a block; its noise gets "
       "``(air_data_lag_s * rate spread)^2`` (inflated like the systematic part). Zero in steady "
       "turns and level flight.", "air_data_lag"),
    _s("vane_lag_s", 0.0, _AIR,
       "Vane-lag maneuver term of both blocks' noise: ``(vane_lag_s * d alpha/dt * d h/d alpha)^2`` "
       "(smoothed alpha rate), inflated like the systematic part; off by default.", "vane_lag"),
    _s("hdot_lag_s", 0.5, _AIR,
       "Altitude-rate lag (rate sensor or the alpha-beta filter of the baro altitude) term of the "
       "pitch block's noise: ``(hdot_lag_s * hddot / (|V| cos theta))^2`` (rms over the block of the "
       "vertical acceleration from the hdot filter), inflated like the systematic part; zero in "
       "level flight and steady turns.", "hdot_lag"),
    _s("hdot_lag_dead_zone_g", 0.5, _AIR,
       "Only the vertical acceleration beyond this (g) enters the altitude-rate lag term, so that "
       "calm climbs, descents and turns keep the air-data pitch at full weight.",
       "hdot_lag_dead_zone", _own("hdot_lag_dead_zone_g", G0)),
    _s("air_bias_reset_sigmas", 6.0, _HONEST,
       "An estimate of the vane biases or the lateral load-factor bias (``AIR_BIAS[0:3]``) beyond "
       "this many prior sigmas (``alpha_bias_sigma_deg`` ...) is not a bias but what those states "
       "absorbed while the attitude was wrong: the air-data error estimates restart from their "
       "priors, the attitude kept (flag AIR_RESET; docs/estimator.md section 6b). 0 switches it "
       "off.", "air_bias_reset"),
    _s("mag_residual_deg", 0.06, _HONEST,
       "Attitude error left by the magnetic detector's installation after calibration (1-sigma "
       "per axis: the rotation part of its soft-iron/misalignment matrix, which is constant in "
       "body axes, so that no averaging removes it): added in quadrature to the reported roll, "
       "pitch and heading sigma once the magnetic vector has been used (docs/estimator.md "
       "section 6b: at most the 0.08 deg of the default preset's 0.2 deg misalignment, times the "
       "magnetic vector's share of the attitude information). 0 switches it off.",
       "mag_residual", _own("mag_residual_deg", _DEG)),
    _s("reported_field_error_time_s", 30.0, _HONEST,
       "Correlation time of the reference-field error in the reported covariance: the crustal "
       "anomaly seen along the track is correlated over its mean wavelength over 2 pi, 6.6 km, "
       "33 s at 200 m/s (docs/estimator.md section 6b). The filter's gain keeps "
       "``field_error_time_s``; the reported covariance is updated with that gain and the "
       "measurement noise inflated by this time instead. 0 or ``field_error_time_s``: the "
       "filter's own.", "rep_field_error_time",
       lambda s: s.reported_field_error_time_s if s.reported_field_error_time_s > 0 else s.field_error_time_s),
    _s("reported_gyro_scale_time_s", 15.0, _HONEST,
       "Correlation time that turns the gyro scale-factor and misalignment errors into white "
       "noise in the reported covariance (a constant scale factor over a maneuver of length T "
       "gives T / ``gyro_scale_time_s`` times the filter's variance: 15 s covers a loop). The "
       "filter's gain keeps ``gyro_scale_time_s``. 0 or ``gyro_scale_time_s``: the filter's "
       "own (kernel: ``rep_scale_psd``, the scale factor's density with this time).",
       "rep_scale_psd", lambda s: s.gyro_scale_sigma**2 * (s.reported_gyro_scale_time_s or s.gyro_scale_time_s)),
    _s("reported_gyro_misalignment_deg", 0.1, _HONEST,
       "Gyro axis misalignment (1-sigma per term) counted in the reported covariance, or "
       "``gyro_misalignment_deg`` where that is larger: a constant misalignment m turns a rotation "
       "by ``Delta theta`` about one axis into an error ``m Delta theta`` about the others (0.63 deg "
       "for 0.1 deg over a loop), which the filter's model, tuned without it, does not count. The "
       "default is the default sensor preset's. Enters like the filter's misalignment term, over "
       "``reported_gyro_scale_time_s`` (kernel: ``rep_misalign_psd``; docs/estimator.md section "
       "6b); 0: the filter's angle, over that time. The reported sigmas are the filter's own when "
       "both reported times are the filter's (or 0) and this is at most ``gyro_misalignment_deg``.",
       "rep_misalign_psd", lambda s: (math.radians(max(s.gyro_misalignment_deg, s.reported_gyro_misalignment_deg)) ** 2
                                      * (s.reported_gyro_scale_time_s or s.gyro_scale_time_s))),
    _s("gap_coast_s", 0.5, _SUP,
       "A time step longer than this (a hole in the record, a clock jump) is not integrated as "
       "sub-steps of the held rate: the filter coasts, the covariance grown over the elapsed time "
       "as for an unknown rate (``gyro_gap_rate_deg_s`` times the step, the gyro-bias uncertainty "
       "times the step, the random walks); when the attitude sigma after that exceeds "
       "``init_tilt_sigma_deg`` (what an alignment gives) it re-aligns instead, keeping its "
       "gyro-bias, magnetic-bias and air-data error estimates, and reports the held attitude with "
       "an infinite sigma until then. Either is flagged in ``Estimates.integrity``. A step of any "
       "size takes one bounded computation.", "gap_coast", check=">0"),
    _s("gyro_bias_max_deg_s", 10.0, _SUP,
       "A gyro-bias estimate beyond this (per axis) is not physical: the filter has diverged and "
       "re-aligns from its priors (flag DIVERGED), as it does on a non-finite state or a gyro-bias "
       "sigma beyond the same bound (a covariance blow-up). With a gyro-bias memory, the estimate's "
       "change from the memory's mean.", "gyro_bias_max", _own("gyro_bias_max_deg_s", _DEG),
       check=">0"),
    _s("air_bias_max_sigmas", 30.0, _SUP,
       "Idem for the air-data error states: an estimate beyond this many prior sigmas "
       "(``alpha_bias_sigma_deg`` ...) means divergence.", "air_bias_max", check=">0"),
    _s("nis_window", 30.0, _SUP,
       "Memory (number of updates) of the fading mean of each measurement group's normalized "
       "innovation squared per degree of freedom. When a full window's mean exceeds its chi-square "
       "band (``nis_band_sigmas``) the filter is overconfident: the reported sigmas are widened "
       "by the square root of the largest such mean while it lasts (flag WIDENED). 0 switches "
       "it off.", "nis_window"),
    _s("nis_band_sigmas", 3.0, _SUP,
       "Upper edge of the band of the fading NIS mean: 1 + this times its standard deviation "
       "sqrt(2 / (dof * nis_window)) for a consistent filter.", "nis_band", check=">0"),
    # validity of the air-data measurements from the physics of their assumptions
    _s("roll_unsteady_gain", 1.0, _ROLL,
       "Scale of the roll block's noise term from the derivatives the load-factor roll drops "
       "(docs/estimator.md section 3): the block means of dv/dt and dw/dt, the slopes over the "
       "block of the air-relative velocities v = |V| sin b and w = |V| sin a cos b from the "
       "vanes, give the error ``(Z dv/dt - Y dw/dt) / (Y^2 + Z^2)``, whose square (less the "
       "slopes' noise) is added to the block's variance. 1 is the physics; 0 switches it off.",
       "roll_unsteady_gain"),
    _s("pitch_baro_lag_gain", 1.0, _ROLL,
       "Scale of the pitch block's noise term from the lag of the altitude rate derived from the "
       "baro altitude (records without a rate column): the filter's rate lags by "
       "``2 baro_rate_time_s`` on a steady vertical acceleration, so the pitch errs by "
       "``2 baro_rate_time_s a / (|V| cos theta)`` with a the block mean of the inertial vertical "
       "acceleration from the load factor; this term then replaces the ``hdot_lag_s`` one. 1 is "
       "the physics; 0 switches it off.", "pitch_baro_lag_gain"),
)  # fmt: skip
"""The estimator's settings, one declaration each (the order of the kernel parameters)."""

PARAM_NAMES = tuple(s.kernel for s in SETTINGS if s.kernel is not None)
"""Names of the kernel parameters, the order of :meth:`Settings.to_params`."""
N_PARAMS = len(PARAM_NAMES)
PARAM_DTYPE = np.dtype([(name, np.float64) for name in PARAM_NAMES])
"""The kernel's parameter record: ``Settings.to_params().view(PARAM_DTYPE)[0]``."""


def _check(setting: Setting, value) -> None:
    label = setting.name if setting.check == "choice" else f"setting {setting.name}"
    check_setting(label, value, setting.check, setting.choices, ValueError)


def _post_init(self) -> None:
    for setting in SETTINGS:
        _check(setting, getattr(self, setting.name))


def _replace(self, **changes) -> "Settings":
    """A copy with some fields changed (validated)."""
    return dataclasses.replace(self, **changes)


def _to_params(self) -> np.ndarray:
    """The SI/radian parameter vector of the compiled kernel, ordered as PARAM_NAMES
    (``.view(PARAM_DTYPE)`` gives the record the kernel reads)."""
    return np.array([float(s.to_kernel(self)) for s in SETTINGS if s.kernel is not None])


def _docstring() -> str:
    lines = ["Estimator tuning (paper §3). All fields have defaults; see ``docs/estimator.md``.", ""]
    for section in dict.fromkeys(s.section for s in SETTINGS):
        lines += [section, "-" * len(section)]
        for s in SETTINGS:
            if s.section == section:
                lines += [f"{s.name} : {type(s.default).__name__}", f"    {s.doc} Default {s.default!r}."]
        lines.append("")
    return "\n".join(lines)


Settings = dataclasses.make_dataclass(
    "Settings",
    [(s.name, type(s.default), dataclasses.field(default=s.default)) for s in SETTINGS],
    namespace={"__post_init__": _post_init, "replace": _replace, "to_params": _to_params, "__doc__": _docstring()},
    frozen=True,
)
Settings.__module__ = __name__


def settings_markdown() -> str:
    """The settings list of docs/estimator.md: one row per setting (name, default, meaning)."""
    rows = []
    for section in dict.fromkeys(s.section for s in SETTINGS):
        rows += [f"**{section}**", "", "| setting | default | meaning |", "|---|---|---|"]
        for s in SETTINGS:
            if s.section == section:
                rows.append(f"| `{s.name}` | `{s.default!r}` | {s.doc.replace('|', chr(92) + '|')} |")
        rows.append("")
    return "\n".join(rows)


if __name__ == "__main__":  # python -m sahrs.estimator.settings: the settings list of docs/estimator.md
    print(settings_markdown(), end="")
