"""Tuning of the SAHRS estimator: sensor noise, process noise, gates and thresholds.

One frozen dataclass, :class:`Settings`, with documented defaults. Field names carry
their unit where it is not SI (``_deg``, ``_deg_s``, ``_nT``, ``_g``); the numbers are
the ones a flight-test engineer reads off a sensor specification, so that a settings
file (:mod:`sahrs.io.settings`, JSON with exactly these names) stays readable.
:meth:`Settings.to_params` converts them once to the SI/radian parameter vector the
compiled kernel reads (:mod:`sahrs.estimator.ekf`).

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
from dataclasses import dataclass

import numpy as np

from sahrs import G0

__all__ = ["Settings", "PARAM_NAMES", "N_PARAMS", "GYRO_SAMPLING"]

GYRO_SAMPLING = ("average", "instantaneous")
MAG_GATES = ("inflated", "per-sample")
"""How gyro samples relate to the frame interval: ``average`` (integrating sensor:
sample k is the mean rate over (t[k-1], t[k]]) or ``instantaneous`` (rate at t[k])."""

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class Settings:
    """Estimator tuning (paper §3). All fields have defaults; see ``docs/estimator.md``.

    Propagation (paper §3.1)
    ------------------------
    gyro_sampling : str
        ``"average"`` (default; each gyro sample is the mean rate over the frame
        interval, as the flight-control gyros and the simulation deliver them) or
        ``"instantaneous"`` (samples at the frame instants; RK2 then uses the rates at
        both ends of the step).
    max_step_s : float
        Longest time step propagated as one; longer gaps are propagated in sub-steps
        with the last valid rate and extra process noise (``gyro_gap_rate_deg_s``).
    gyro_gap_rate_deg_s : float
        1-sigma rate uncertainty assumed while a gyro sample is missing (held rate).

    Process noise (gyro errors)
    ---------------------------
    gyro_noise_deg_s_rthz : float
        Rate white-noise density (angle random walk), deg/s/sqrt(Hz).
    gyro_bias_sigma_deg_s : float
        Initial 1-sigma gyro bias per axis (in-flight start, bias unknown).
    gyro_bias_walk_deg_s_rts : float
        Bias random-walk density, deg/s/sqrt(s) (slow drift).
    gyro_scale_sigma : float
        Gyro scale-factor error (fraction, 1-sigma). Enters as attitude process noise
        proportional to the rate (see ``gyro_scale_time_s``).
    gyro_scale_time_s : float
        Correlation time that turns the scale-factor error into white noise: per axis,
        the attitude noise density grows by ``(gyro_scale_sigma * omega_i)^2 * time``.

    Magnetic vector
    ---------------
    mag_noise_nT : float
        Detector white noise per sample and axis.
    field_error_nT : float
        1-sigma error of the reference field per NED axis (IGRF commission error and
        crustal anomaly: the default bench's 150 nT rms anomaly is its vertical component;
        the horizontal ones, which set the heading, are 30-140 nT): slowly varying.
    field_error_time_s : float
        Correlation time of ``field_error_nT``; the per-sample variance is inflated by
        ``field_error_time_s / dt`` so that the information gained over that time equals
        one sample of the correlated error.
    mag_bias_sigma_nT : float
        Initial 1-sigma of the residual magnetic bias states (after calibration). When
        a calibration is given its bias covariance is added.
    mag_bias_walk_nT_rts : float
        Residual-bias random walk, nT/sqrt(s).
    mag_strength_tol : float
        Magnetic disturbance rejection: a sample whose strength differs from IGRF by more
        than this fraction is rejected (status DISTURBANCE).
    mag_dip_tol_deg : float
        Idem for the dip (inclination) angle, computed with the estimated tilt; the
        current 3-sigma tilt uncertainty is added to the bound.
    igrf_interval_s, igrf_distance_m : float
        The IGRF is evaluated again when this time has passed or the position has moved
        this far since the last evaluation (never every frame).

    Air-data pitch and load-factor roll (averaging blocks)
    ------------------------------------------------------
    block_s : float
        Length of the averaging blocks. Samples inside a block are averaged; the
        block's measurement noise is the spread inside the block (``block_spread_gain``
        times its variance over the number of samples) plus the sensor-specification
        floor below.
    block_min_fraction : float
        A block is used only if at least this fraction of the samples it could have held
        were valid and met the conditions; "could have held" counts against the air-data
        sensor's own rate (measured from the intervals between its samples), not the
        frames: 10 Hz air data at 30 Hz frames fill a block.
    block_spread_gain : float
        Inflation of the spread term for serial correlation inside the block (gusts).
    alpha_sigma_deg, beta_sigma_deg : float
        Systematic (bias-like) errors of the vanes, 1-sigma.
    tas_sigma_m_s : float
        Systematic true-airspeed error.
    hdot_sigma_m_s : float
        Systematic error of the altitude rate.
    load_factor_sigma_g : float
        Systematic error (bias) of each load-factor axis.
    air_data_error_time_s : float
        Correlation time of the systematic sensor errors above that the air-data error
        states do not model (airspeed, altitude rate, wind, flight-condition dependence):
        the block variance from them is inflated by ``air_data_error_time_s / block_s``
        so that repeated blocks do not average them away.
    air_data_lag_s : float
        Unsteady flight: sensor lags and the neglected derivatives of the roll
        assumptions make errors that grow with the change of the body rates inside a
        block; its noise gets ``(air_data_lag_s * rate spread)^2`` (inflated like the
        systematic part). Zero in steady turns and level flight.
    vane_lag_s, hdot_lag_s : float
        Maneuver terms of the block noise (docs/estimator.md section 3; the altitude-rate
        term is on by default, the vane-lag term off). Vane lag:
        ``(vane_lag_s * d alpha/dt * d h/d alpha)^2`` on both blocks (smoothed alpha
        rate); altitude-rate lag (rate sensor or the alpha-beta filter of the baro
        altitude): ``(hdot_lag_s * hddot / (|V| cos theta))^2`` on the pitch block (rms
        over the block of the vertical acceleration from the hdot filter). Both inflated
        like the systematic part; zero in level flight and steady turns.
    hdot_lag_dead_zone_g : float
        Only the vertical acceleration beyond this (g) enters the altitude-rate lag term,
        so that calm climbs, descents and turns keep the air-data pitch at full weight.
    pitch_floor_deg, roll_floor_deg : float
        Further model-error floors (wind, approximations) added to the block noise.
    baro_rate_time_s : float
        Time constant of the alpha-beta filter giving hdot from barometric altitude when
        the record has no altitude-rate column.
    tas_min_m_s : float
        Below this airspeed the air-data measurements are not formed (INVALID).
    alpha_max_deg : float
        Beyond this angle of attack the vanes are not trusted (INVALID).

    Roll gating (assumptions of the load-factor roll)
    -------------------------------------------------
    roll_ny_max_g : float
        Coordinated flight: |ny| below this.
    roll_beta_max_deg : float
        Coordinated flight: |beta| below this.
    roll_tas_rate_max_m_s2 : float
        Nearly constant airspeed: |dV/dt| (smoothed) below this.
    roll_alpha_rate_max_deg_s : float
        Nearly constant alpha: |d alpha/dt| (smoothed) below this.
    roll_rate_max_deg_s : float
        Not rolling hard: |p| below this (the derivative terms of the assumption grow).
    vertical_pitch_deg : float
        Away from vertical flight: the roll measurement only when |pitch| is below this
        (Euler roll is undefined at +-90 deg).
    pitch_meas_max_deg : float
        The air-data pitch only when |estimated pitch| is below this.
    pitch_rate_max_deg_s : float
        The air-data pitch only when the body rate magnitude is below this (the
        block average is meaningless in a fast roll or loop).
    smooth_time_s : float
        Time constant of the smoothing behind the airspeed and alpha rates.

    Chi-square gates
    ----------------
    chi2_mag, chi2_angle : float
        Bounds on the normalized innovation squared: 3 degrees of freedom (magnetic
        vector) and 1 (pitch, roll). Defaults: probability 0.9999.
    reopen_after_s : float
        After rejections by the gate lasting this long without one accepted update, the
        gate re-opens: the attitude and bias covariance is scaled up so that the
        rejected innovation becomes plausible, and the update is applied.
    mag_gate : str
        ``"inflated"`` (default): the magnetic chi-square gate uses the gain's R, whose
        slowly varying part is inflated by its correlation time over the sample interval.
        ``"per-sample"``: the gate uses one sample's variance, with the step hold and the
        widening below (docs/estimator.md section 4): a magnetic disturbance is coasted
        through on the gyros; not the default because on the real ArduPlane log it made
        the monitor declare the healthy autopilot attitude failed during aerobatics.
    mag_step_nT, reopen_step_s : float
        With ``mag_gate = "per-sample"``: a run of magnetic rejections that starts with the innovation jumping by more
        than ``mag_step_nT`` from the last accepted one, once the filter has used the
        magnetic vector for ``reopen_step_s``, is a sensor step (the state cannot jump):
        it re-opens only after ``reopen_step_s`` instead of ``reopen_after_s``, so that
        a magnetic disturbance is coasted through on the gyros (docs/estimator.md
        section 4). ``mag_step_nT = 0`` switches this off.
    mag_gate_adapt_time_s : float
        With ``mag_gate = "per-sample"`` the gate compares the innovation with one sample's
        modelled variance;
        when the detector is worse than modelled (a poorly calibrated magnetometer) that
        variance is scaled by the fading mean (this time constant) of the NIS per degree
        of freedom, never below 1. 0 switches the adaptation off.

    Initialization (no INS)
    -----------------------
    init_tilt_sigma_deg, init_heading_sigma_deg : float
        Prior 1-sigma of the provisional attitude (from one sample of air-data pitch,
        load-factor roll and the levelled magnetic vector) before the initial
        iterated update.
    init_rate_max_deg_s : float
        The initialization waits for a frame with body rate below this (and the roll
        conditions met), so that one sample of each measurement describes the attitude.
    init_iterations : int
        Gauss-Newton iterations of the initial update (relinearized each time).
    init_fallback_s : float
        When no air-data pitch and load-factor roll could be formed for this long (a
        record without alpha/beta, or air data failed), initialize the tilt from the load
        factor as a gravity vector (``n ~ C_nb (0, 0, 1)`` in unaccelerated flight) and the
        heading from the magnetic vector; afterwards only the measurements that can be
        formed are used (then the magnetic vector alone bounds the attitude, except for
        rotation about the field). 0 disables the fallback.
    prealign_s : float
        Before the initialization, the gyro bias is estimated over this window from the
        rotation of the magnetic vector in body axes (``db/dt = -(omega_m - b_g) x b``,
        least squares with the bias prior): the two components across the field are
        observable, which cuts the error of the first load-factor roll. 0 disables it.

    Air-data error states (beyond the paper's nine; 0 sigma removes a state)
    -----------------------------------------------------------------------
    alpha_bias_sigma_deg, beta_bias_sigma_deg : float
        Prior 1-sigma of the vane biases, estimated as states ``AIR_BIAS[0:2]`` (the
        sensor specification). They enter the air-data pitch (~cos/sin of the roll) and
        the load-factor roll; the magnetic vector makes them observable whenever the
        heading changes (it fixes the tilt about the horizontal axis across the field).
    ny_bias_sigma_g : float
        Prior 1-sigma of the lateral load-factor bias (state ``AIR_BIAS[2]``): the
        dominant error of the load-factor roll in level flight (1 mg ~ 0.06 deg).
    roll_scale_sigma : float
        Prior 1-sigma of the relative error of the load-factor roll's numerator
        ``g ny + r u - p w`` against its denominator (yaw-rate scale factor, airspeed
        bias; state ``AIR_BIAS[3]``): its effect ~sin(phi) cos(phi) is odd in the bank.
    coordinated_beta_sigma_deg : float
        1-sigma of the true sideslip in coordinated flight. The load-factor roll assumes
        it negligible (paper §3.2, assumption 2: "the flight control system auto-trims
        sideslip to zero"); under the same assumption the mean vane reading over a roll
        block (whose conditions are those of coordinated flight) is the vane's bias, and
        each roll block also updates the state ``AIR_BIAS[1]`` with it (inflated like the
        systematic errors). Without it, the beta bias is seen only through the air-data
        pitch at different bank angles (``beta sin(phi)``), so after a turn one way it is
        confused with the alpha bias. 0 disables it (an aircraft that is not trimmed to
        zero sideslip, or whose trim uses the same vane).
    air_bias_time_s : float
        The air-data error states are random walks whose variance grows by their prior
        over this time (slow changes of the errors with the flight condition).
    """

    gyro_sampling: str = "average"
    max_step_s: float = 0.2
    gyro_gap_rate_deg_s: float = 5.0

    gyro_noise_deg_s_rthz: float = 0.01
    gyro_bias_sigma_deg_s: float = 1.5
    gyro_bias_walk_deg_s_rts: float = 0.004
    gyro_scale_sigma: float = 0.01
    gyro_scale_time_s: float = 5.0

    mag_noise_nT: float = 30.0
    field_error_nT: float = 100.0
    field_error_time_s: float = 5.0
    mag_bias_sigma_nT: float = 100.0
    mag_bias_walk_nT_rts: float = 1.0
    mag_strength_tol: float = 0.06
    mag_dip_tol_deg: float = 5.0
    igrf_interval_s: float = 10.0
    igrf_distance_m: float = 2000.0

    block_s: float = 2.0
    block_min_fraction: float = 0.5
    block_spread_gain: float = 3.0
    alpha_sigma_deg: float = 0.3
    beta_sigma_deg: float = 0.3
    tas_sigma_m_s: float = 1.5
    hdot_sigma_m_s: float = 0.3
    load_factor_sigma_g: float = 0.0075
    air_data_error_time_s: float = 7.0
    pitch_floor_deg: float = 0.15
    roll_floor_deg: float = 0.2
    baro_rate_time_s: float = 1.0
    tas_min_m_s: float = 30.0
    alpha_max_deg: float = 40.0

    roll_ny_max_g: float = 0.05
    roll_beta_max_deg: float = 2.0
    roll_tas_rate_max_m_s2: float = 1.5
    roll_alpha_rate_max_deg_s: float = 1.5
    roll_rate_max_deg_s: float = 10.0
    vertical_pitch_deg: float = 60.0
    pitch_meas_max_deg: float = 70.0
    pitch_rate_max_deg_s: float = 30.0
    smooth_time_s: float = 0.5

    chi2_mag: float = 21.1
    chi2_angle: float = 15.1
    reopen_after_s: float = 10.0
    mag_gate: str = "inflated"
    mag_step_nT: float = 600.0
    reopen_step_s: float = 120.0
    mag_gate_adapt_time_s: float = 30.0

    init_tilt_sigma_deg: float = 10.0
    init_heading_sigma_deg: float = 30.0
    init_rate_max_deg_s: float = 5.0
    init_iterations: int = 4
    prealign_s: float = 4.0
    init_fallback_s: float = 20.0

    alpha_bias_sigma_deg: float = 0.3
    beta_bias_sigma_deg: float = 0.3
    ny_bias_sigma_g: float = 0.0075
    roll_scale_sigma: float = 0.015
    coordinated_beta_sigma_deg: float = 0.2
    air_bias_time_s: float = 3000.0
    air_data_lag_s: float = 0.1
    vane_lag_s: float = 0.0
    hdot_lag_s: float = 0.5
    hdot_lag_dead_zone_g: float = 0.5

    def __post_init__(self):
        if self.gyro_sampling not in GYRO_SAMPLING:
            raise ValueError(f"gyro_sampling must be one of {GYRO_SAMPLING}, not {self.gyro_sampling!r}")
        if self.mag_gate not in MAG_GATES:
            raise ValueError(f"mag_gate must be one of {MAG_GATES}, not {self.mag_gate!r}")
        for f in dataclasses.fields(self):
            if f.name in ("gyro_sampling", "mag_gate"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"setting {f.name} must be a number, not {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"setting {f.name} must be finite and >= 0, not {value!r}")
        for name in ("max_step_s", "block_s", "chi2_mag", "chi2_angle", "mag_noise_nT", "baro_rate_time_s",
                     "smooth_time_s", "gyro_noise_deg_s_rthz", "tas_min_m_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"setting {name} must be > 0, not {getattr(self, name)!r}")
        if isinstance(self.init_iterations, bool) or not isinstance(self.init_iterations, int) or self.init_iterations < 1:
            raise ValueError(f"setting init_iterations must be an integer >= 1, not {self.init_iterations!r}")
        if not 0.0 < self.block_min_fraction <= 1.0:
            raise ValueError(f"setting block_min_fraction must be in (0, 1], not {self.block_min_fraction!r}")

    def replace(self, **changes) -> "Settings":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_params(self) -> np.ndarray:
        """The SI/radian parameter vector of the compiled kernel, ordered as PARAM_NAMES."""
        d = _DEG
        v = {
            "gyro_sampling": float(GYRO_SAMPLING.index(self.gyro_sampling)),
            "max_step": self.max_step_s,
            "gyro_gap_rate": self.gyro_gap_rate_deg_s * d,
            "gyro_noise_psd": (self.gyro_noise_deg_s_rthz * d) ** 2,
            "gyro_bias_sigma": self.gyro_bias_sigma_deg_s * d,
            "gyro_bias_walk_psd": (self.gyro_bias_walk_deg_s_rts * d) ** 2,
            "scale_psd": self.gyro_scale_sigma**2 * self.gyro_scale_time_s,
            "mag_noise_var": self.mag_noise_nT**2,
            "field_error_var": self.field_error_nT**2,
            "field_error_time": self.field_error_time_s,
            "mag_bias_sigma": self.mag_bias_sigma_nT,
            "mag_bias_walk_psd": self.mag_bias_walk_nT_rts**2,
            "mag_strength_tol": self.mag_strength_tol,
            "mag_dip_tol": self.mag_dip_tol_deg * d,
            "block": self.block_s,
            "block_min_fraction": self.block_min_fraction,
            "block_spread_gain": self.block_spread_gain,
            "alpha_sigma": self.alpha_sigma_deg * d,
            "beta_sigma": self.beta_sigma_deg * d,
            "tas_sigma": self.tas_sigma_m_s,
            "hdot_sigma": self.hdot_sigma_m_s,
            "nf_sigma": self.load_factor_sigma_g,
            "air_error_time": self.air_data_error_time_s,
            "pitch_floor": self.pitch_floor_deg * d,
            "roll_floor": self.roll_floor_deg * d,
            "baro_rate_time": self.baro_rate_time_s,
            "tas_min": self.tas_min_m_s,
            "alpha_max": self.alpha_max_deg * d,
            "roll_ny_max": self.roll_ny_max_g,
            "roll_beta_max": self.roll_beta_max_deg * d,
            "roll_vdot_max": self.roll_tas_rate_max_m_s2,
            "roll_alphadot_max": self.roll_alpha_rate_max_deg_s * d,
            "roll_p_max": self.roll_rate_max_deg_s * d,
            "vertical_pitch": self.vertical_pitch_deg * d,
            "pitch_meas_max": self.pitch_meas_max_deg * d,
            "pitch_rate_max": self.pitch_rate_max_deg_s * d,
            "smooth_time": self.smooth_time_s,
            "chi2_mag": self.chi2_mag,
            "chi2_angle": self.chi2_angle,
            "reopen_after": self.reopen_after_s,
            "mag_gate": float(MAG_GATES.index(self.mag_gate)),
            "mag_step": self.mag_step_nT,
            "reopen_step": self.reopen_step_s,
            "mag_gate_adapt_time": self.mag_gate_adapt_time_s,
            "init_tilt_sigma": self.init_tilt_sigma_deg * d,
            "init_heading_sigma": self.init_heading_sigma_deg * d,
            "init_rate_max": self.init_rate_max_deg_s * d,
            "init_iterations": float(self.init_iterations),
            "prealign": self.prealign_s,
            "init_fallback": self.init_fallback_s,
            "alpha_bias_sigma": self.alpha_bias_sigma_deg * d,
            "beta_bias_sigma": self.beta_bias_sigma_deg * d,
            "ny_bias_sigma": self.ny_bias_sigma_g,
            "roll_scale_sigma": self.roll_scale_sigma,
            "coordinated_beta_sigma": self.coordinated_beta_sigma_deg * d,
            "air_bias_time": self.air_bias_time_s,
            "air_data_lag": self.air_data_lag_s,
            "vane_lag": self.vane_lag_s,
            "hdot_lag": self.hdot_lag_s,
            "hdot_lag_dead_zone": self.hdot_lag_dead_zone_g * G0,
        }
        assert tuple(v) == PARAM_NAMES
        return np.array([float(v[k]) for k in PARAM_NAMES])


PARAM_NAMES = (
    "gyro_sampling", "max_step", "gyro_gap_rate",
    "gyro_noise_psd", "gyro_bias_sigma", "gyro_bias_walk_psd", "scale_psd",
    "mag_noise_var", "field_error_var", "field_error_time", "mag_bias_sigma", "mag_bias_walk_psd",
    "mag_strength_tol", "mag_dip_tol",
    "block", "block_min_fraction", "block_spread_gain",
    "alpha_sigma", "beta_sigma", "tas_sigma", "hdot_sigma", "nf_sigma", "air_error_time", "pitch_floor", "roll_floor",
    "baro_rate_time", "tas_min", "alpha_max",
    "roll_ny_max", "roll_beta_max", "roll_vdot_max", "roll_alphadot_max", "roll_p_max",
    "vertical_pitch", "pitch_meas_max", "pitch_rate_max", "smooth_time",
    "chi2_mag", "chi2_angle", "reopen_after", "mag_gate", "mag_step", "reopen_step", "mag_gate_adapt_time",
    "init_tilt_sigma", "init_heading_sigma", "init_rate_max", "init_iterations", "prealign", "init_fallback",
    "alpha_bias_sigma", "beta_bias_sigma", "ny_bias_sigma", "roll_scale_sigma", "coordinated_beta_sigma", "air_bias_time", "air_data_lag",
    "vane_lag", "hdot_lag", "hdot_lag_dead_zone",
)  # fmt: skip
"""Order of :meth:`Settings.to_params`; the kernel's P_* indices follow it (tested)."""

N_PARAMS = len(PARAM_NAMES)
