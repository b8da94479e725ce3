"""In-flight magnetic detector calibration and the storage rule (paper §5).

:func:`calibrate_inflight` runs the 12-state Kalman filter of
:mod:`sahrs.calibration.filter` through a whole flight against the INS attitude and
IGRF, then applies the storage rule: the new calibration is to be stored (and used
from the *next* flight) only if the flight was long enough, the excitation sufficient,
no failure occurred and the parameters are plausible. Otherwise the previous
calibration stays, and :attr:`CalibrationResult.reasons` says exactly why.

This module is core: it reads a :class:`sahrs.data.FlightRecord` and writes nothing.
Files are :mod:`sahrs.io.calfile`'s business.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import asdict, dataclass, field

import numpy as np

from sahrs.calibration import filter as _kf
from sahrs.calibration import potential as _pf
from sahrs.calibration.model import (
    N_PARAMS,
    Calibration,
    PlausibleRange,
    measurement_jacobian,
    plausibility_problems,
)
from sahrs.calibration.storage import _runs, predicted_field_sigma, storage_rule
from sahrs.calibration.reference import (
    ResidualStats,
    attitude_sensitivity,
    ground_speed_m_s,
    ins_attitude,
    local_position_m,
    reference_field_n,
    residual_stats,
)
from sahrs.errors import InputError
from sahrs.validation import check_settings
from sahrs.rotation import euler_from_dcm

__all__ = [
    "CalibrationSettings",
    "CalibrationResult",
    "Excitation",
    "FilterTrace",
    "calibrate_inflight",
    "plausibility_problems",
    "predicted_field_sigma",
    "detector_faults",
]

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class CalibrationSettings:
    """Tuning of the in-flight filter and thresholds of the storage rule.

    Defaults are documented (and justified) in docs/calibration.md. Units are in the
    names; angles in degrees here because these are user-facing thresholds.

    Prior and drift
        ``prior_bias_sigma_nT``, ``prior_matrix_sigma``: one-sigma prior with no previous
        calibration (uncalibrated detector: hard iron up to ~10^4 nT, scale and
        misalignment of a few percent). ``drift_bias_sigma_nT``, ``drift_matrix_sigma``:
        added in quadrature to the previous calibration's covariance to start a flight
        (aging between flights). ``q_bias_nT2_s``, ``q_matrix_1_s``: random-walk
        intensity during a flight.
    Noise
        ``sensor_noise_nT`` (white, per axis), ``anomaly_sigma_nT`` (crustal anomaly that
        IGRF lacks, per axis), ``anomaly_correlation_m`` (its correlation length along
        the track), ``ins_attitude_sigma_deg`` (INS attitude error), ``gate_chi2``
        (3-dof gate); ``gate_reopen_s``: after that long a run of rejections the gate
        re-opens (``reopen_bias_sigma_nT``, ``reopen_matrix_sigma`` are added in
        quadrature to the parameters' sigmas: a hard-iron change of that order, as after
        maintenance), so that a filter gone wrong is not locked out; it must exceed
        ``max_rejection_run_s``, so a flight on which the gate re-opened is never
        stored. ``anomaly_states`` (default True): the anomaly is estimated as
        three NED Gauss-Markov states beside the twelve parameters; the INS part of R
        is inflated by ``ins_inflation`` (slowly varying error). With
        ``adapt_anomaly_sigma`` (default) ``anomaly_sigma_nT`` is only the first pass's
        value: the anomaly's sigma is then re-estimated from this flight's residual
        against the reference field (largest per-axis rms after pass 1, times
        ``anomaly_sigma_factor``, within ``min_anomaly_sigma_nT`` .. ``max_anomaly_sigma_nT``:
        a residual beyond that is not an anomaly but a failure) and the filter run
        again, so that the covariance describes the area actually flown. With
        ``anomaly_states=False`` the anomaly goes into R instead, inflated by
        ``2 tau / dt`` (``tau = L / max(v, min_speed_m_s)``) and, with
        ``adaptive_noise``, re-estimated from the flight's residual by batch means over
        ``lrv_blocks_s`` (times ``lrv_safety``). docs/calibration.md compares both.
    Potential-field solve
        ``potential_field`` (default True, with ``anomaly_states``): the stored estimate
        is a final information-form solve of the twelve parameters with the anomaly as a
        potential field (:mod:`sahrs.calibration.potential`): ``potential_waves`` plane
        waves over ``potential_wavelength_km``, vertical prior sigma
        ``potential_sigma_factor`` times the first pass's largest per-axis residual,
        white noise of density ``potential_noise_nT_sqrt_s`` on one sample every
        ``potential_step_s`` of those the sequential filter used, and a constant INS
        error of ``ins_bias_tilt_sigma_deg`` / ``ins_bias_heading_sigma_deg``.
    Storage rule
        ``min_duration_s``; INS: ``max_ins_invalid_fraction``, ``max_ins_gap_s``;
        innovation failures: ``max_rejected_fraction``, ``max_rejection_run_s``;
        detector: ``field_range_nT``, ``stuck_s``, ``max_missing_fraction``,
        ``max_missing_gap_s``; excitation: ``heading_sectors`` (12 of 30 deg),
        ``min_heading_sectors``, ``min_sector_dwell_s``, ``min_roll_span_deg``,
        ``min_pitch_span_deg``; sigma bounds ``max_bias_sigma_nT``,
        ``max_matrix_sigma`` (per parameter) and ``max_field_sigma_nT`` (predicted rms
        error of the calibrated reading, vector length, over the flight's attitudes:
        the bias and the z-column of M are strongly correlated, so this is the bound
        that matters); plausibility ``max_abs_bias_nT``, ``max_abs_scale``,
        ``max_abs_misalign``.
    """

    prior_bias_sigma_nT: float = 20000.0
    prior_matrix_sigma: float = 0.2
    drift_bias_sigma_nT: float = 200.0
    drift_matrix_sigma: float = 0.003
    q_bias_nT2_s: float = 0.01
    q_matrix_1_s: float = 1e-10
    sensor_noise_nT: float = 50.0
    anomaly_sigma_nT: float = 150.0
    anomaly_correlation_m: float = 30000.0
    ins_attitude_sigma_deg: float = 0.1
    min_speed_m_s: float = 20.0
    gate_chi2: float = 21.11  # chi-square, 3 dof, p = 1e-4
    gate_reopen_s: float = 30.0
    reopen_bias_sigma_nT: float = 2000.0
    reopen_matrix_sigma: float = 0.02
    # storage rule
    min_duration_s: float = 600.0
    max_ins_invalid_fraction: float = 0.2
    max_ins_gap_s: float = 60.0
    max_rejected_fraction: float = 0.05
    max_rejection_run_s: float = 10.0
    field_range_nT: tuple = (5000.0, 150000.0)
    stuck_s: float = 2.0
    max_missing_fraction: float = 0.1
    max_missing_gap_s: float = 10.0
    heading_sectors: int = 12
    min_heading_sectors: int = 8
    min_sector_dwell_s: float = 5.0
    min_roll_span_deg: float = 20.0
    min_pitch_span_deg: float = 3.0
    max_bias_sigma_nT: float = 1500.0
    max_matrix_sigma: float = 0.03
    max_field_sigma_nT: float = 200.0
    max_abs_bias_nT: float = PlausibleRange.max_abs_bias_nT
    max_abs_scale: float = PlausibleRange.max_abs_scale
    max_abs_misalign: float = PlausibleRange.max_abs_misalign
    adaptive_noise: bool = True
    anomaly_states: bool = True
    ins_inflation: float = 30.0
    adapt_anomaly_sigma: bool = True
    anomaly_sigma_factor: float = 1.5
    min_anomaly_sigma_nT: float = 50.0
    max_anomaly_sigma_nT: float = 500.0
    lrv_blocks_s: tuple = (20.0, 40.0, 80.0)
    lrv_safety: float = 1.5
    potential_field: bool = True
    potential_waves: int = 400
    potential_wavelength_km: tuple = (5.0, 300.0)
    potential_sigma_factor: float = 2.0
    potential_noise_nT_sqrt_s: float = 57.0
    potential_step_s: float = 0.3
    ins_bias_tilt_sigma_deg: float = 0.05
    ins_bias_heading_sigma_deg: float = 0.1

    def __post_init__(self):
        lo, hi = self.field_range_nT
        if not (0 < lo < hi):
            raise InputError(f"field_range_nT must be (low, high) with 0 < low < high, got {self.field_range_nT}")
        check_settings(self, dict.fromkeys((
            "sensor_noise_nT", "anomaly_sigma_nT", "anomaly_correlation_m", "min_speed_m_s", "gate_chi2",
            "anomaly_sigma_factor", "min_anomaly_sigma_nT", "max_anomaly_sigma_nT", "potential_waves",
            "potential_sigma_factor", "potential_noise_nT_sqrt_s", "potential_step_s",
            "ins_bias_tilt_sigma_deg", "ins_bias_heading_sigma_deg"), ">0"))
        if isinstance(self.potential_waves, bool) or int(self.potential_waves) != self.potential_waves:
            raise InputError(f"calibration setting potential_waves must be a whole number, got {self.potential_waves}")
        lam = self.potential_wavelength_km
        if not (len(lam) == 2 and 0 < lam[0] <= lam[1]):
            raise InputError(f"potential_wavelength_km must be (min, max) with 0 < min <= max, got {lam}")
        if not (self.gate_reopen_s > self.max_rejection_run_s):
            raise InputError(
                f"gate_reopen_s ({self.gate_reopen_s:g} s) must exceed max_rejection_run_s "
                f"({self.max_rejection_run_s:g} s): a flight on which the gate re-opened must be refused"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["field_range_nT"] = list(self.field_range_nT)
        d["lrv_blocks_s"] = list(self.lrv_blocks_s)
        d["potential_wavelength_km"] = list(self.potential_wavelength_km)
        return d


@dataclass(frozen=True)
class Excitation:
    """How well the flight excites the twelve parameters.

    ``heading_sectors``: number of 360/n-degree heading sectors with at least the
    minimum dwell of used samples; ``roll_span_deg`` / ``pitch_span_deg``: the 2nd-98th
    percentile spread of the INS roll / pitch over the used samples;
    ``field_sectors``: the same count for the azimuth of the reference field *in body
    axes* (``atan2(b_y, b_x)``), what the twelve parameters actually see (in level
    flight it is the heading; rolls and loops turn it too). None where not computed.
    """

    heading_sectors: int
    heading_sectors_total: int
    roll_span_deg: float
    pitch_span_deg: float
    field_sectors: int | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FilterTrace:
    """Per-sample diagnostics of the calibration filter.

    time_s (N,); params, sigma (N, 12) after each sample; innovation_nT (N, 3) (the
    paper's z before the update, NaN when skipped); nis (N,) against the per-sample
    residual variance; status (N,) int8 codes of :mod:`sahrs.calibration.filter`
    (``STATUS_NAMES``).
    """

    time_s: np.ndarray
    params: np.ndarray
    sigma: np.ndarray
    innovation_nT: np.ndarray
    nis: np.ndarray
    status: np.ndarray

    def counts(self) -> dict:
        return {name: int(np.count_nonzero(self.status == code)) for code, name in enumerate(_kf.STATUS_NAMES)}


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of a calibration (in flight or ground).

    Attributes
    ----------
    calibration : Calibration
        What was learned from this record (whether or not it is to be stored).
    stored : bool
        The storage rule's decision: True if ``calibration`` is to be stored and used
        from the next flight.
    reasons : tuple of str
        Why it is refused (empty when stored); every failed check, one line each.
    previous : Calibration or None
        The calibration in use before; it stays when ``stored`` is False.
    residuals_raw, residuals_previous, residuals_after : ResidualStats
        Reading minus reference field in body axes: raw (uncalibrated), with the
        previous calibration (None without one) and with the new calibration, over
        the samples the filter used.
    excitation : Excitation
    trace : FilterTrace or None
        Per-sample diagnostics (in-flight filter only).
    checks : dict
        Name -> measured value of every storage-rule check (JSON-able).
    """

    calibration: Calibration
    stored: bool
    reasons: tuple
    previous: Calibration | None
    residuals_raw: ResidualStats
    residuals_previous: ResidualStats | None
    residuals_after: ResidualStats
    excitation: Excitation
    trace: FilterTrace | None = None
    checks: dict = field(default_factory=dict)

    @property
    def next_calibration(self) -> Calibration | None:
        """The calibration to use from the next flight (new if stored, else previous)."""
        return self.calibration if self.stored else self.previous


def _filter_pass(x0, P0, y, H, dt, status_in, r_white, r_gate, r_update, q, s, aug=None):
    """One pass of the filter; ``aug`` = (C_nb (N,3,3), decay (N,), q_aug (N,), sigma0)
    augments the state with a 3-state NED crustal anomaly (Gauss-Markov along track)."""
    n = y.shape[0]
    if aug is None:
        x = x0.copy()
        P = P0.copy()
        Hf = H
        decay = np.ones(n)
        q_aug = np.zeros(n)
    else:
        C_nb, decay, q_aug, sig0 = aug
        x = np.r_[x0, np.zeros(3)]
        P = np.zeros((15, 15))
        P[:12, :12] = P0
        P[12:, 12:] = np.eye(3) * sig0**2
        Hf = np.concatenate([H, C_nb], axis=2)
    x_hist = np.empty((n, N_PARAMS))
    sig_hist = np.empty((n, N_PARAMS))
    nis = np.full(n, np.nan)
    status = status_in.copy()
    c = np.ascontiguousarray
    _kf.filter_flight(
        x, P, c(y), c(Hf), dt, status,
        _kf.FilterNoise(float(r_white), c(r_gate, dtype=float), c(r_update, dtype=float), q),
        _kf.FilterGate(float(s.gate_chi2), float(s.gate_reopen_s),
                       np.r_[np.full(3, s.reopen_bias_sigma_nT**2), np.full(9, s.reopen_matrix_sigma**2)]),
        _kf.FilterHistory(x_hist, sig_hist, nis), _kf.FilterAugment(c(decay, dtype=float), c(q_aug, dtype=float)),
    )  # fmt: skip
    return x[:N_PARAMS].copy(), P[:N_PARAMS, :N_PARAMS].copy(), x_hist, sig_hist, nis, status


def _long_run_variance(t, resid, used, s):
    """Per-sample variance and long-run variance (nT^2, nT^2 s) of the residual.

    Batch means: the flight is cut into blocks of ``B`` seconds; the variance of the
    block means times ``B`` estimates the spectral density at zero frequency (what
    governs how fast a correlated error averages out). The largest value over the
    block lengths of ``s.lrv_blocks_s`` with at least 8 blocks is taken, and the
    largest over the three axes (the filter's R is isotropic). None if too few data.
    """
    if np.count_nonzero(used) < 100:
        return None
    r = resid[used]
    tu = t[used]
    var_inst = float(np.max(np.mean(r**2, axis=0)))
    best = None
    for B in s.lrv_blocks_s:
        blk = np.floor((tu - tu[0]) / B).astype(int)
        nb = int(blk.max()) + 1
        if nb < 8:
            continue
        counts = np.bincount(blk, minlength=nb)
        good = counts >= max(3, 0.5 * np.median(counts))
        if np.count_nonzero(good) < 8:
            continue
        lrv_axes = []
        for a in range(3):
            means = np.bincount(blk, weights=r[:, a], minlength=nb)[good] / counts[good]
            lrv_axes.append(B * float(np.mean(means**2)))
        v = max(lrv_axes)
        best = v if best is None else max(best, v)
    if best is None:
        return None
    return var_inst, best


def calibration_inputs(record, field_n_nT, fault_settings, *, min_samples: int, what: str):
    """What both calibrations start from (in flight and on the ground).

    Returns
    -------
    t (N,), mag (N, 3) raw nT, C_bn (N, 3, 3) from the INS, ins_valid (N,), field_n (N, 3)
    reference field nT, have (N,) complete magnetic samples, fault (N,) detector-fault
    flags, fault_problems (list of str).
    """
    sensors = record.sensors
    n = len(sensors)
    if n < min_samples:
        raise InputError(f"{what} has {n} samples: too few to calibrate")
    t = np.asarray(sensors.time_s, float)
    mag = np.asarray(sensors.mag_b_nT, float)
    C_bn, ins_valid = ins_attitude(record.ins, n)
    field_n = reference_field_n(sensors, field_n_nT)
    have = np.all(np.isfinite(mag), axis=1)
    fault, fault_problems = detector_faults(t, mag, fault_settings)
    return t, mag, C_bn, ins_valid, field_n, have, fault, fault_problems


def detector_faults(time_s, mag_raw_nT, settings: CalibrationSettings | None = None):
    """Detect detector faults in a raw reading.

    Returns
    -------
    fault : ndarray, shape (N,), bool
        Samples to exclude (magnitude out of range, reading stuck).
    problems : list of str
        One message per fault kind found (empty when none).
    """
    s = settings or CalibrationSettings()
    t = np.asarray(time_s, float)
    b = np.asarray(mag_raw_nT, float)
    n = len(t)
    have = np.all(np.isfinite(b), axis=1)
    problems = []
    fault = np.zeros(n, bool)
    norm = np.linalg.norm(np.where(have[:, None], b, 0.0), axis=1)
    lo, hi = s.field_range_nT
    bad = have & ((norm < lo) | (norm > hi))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        problems.append(
            f"detector fault: field magnitude out of range [{lo:g}, {hi:g}] nT on {np.count_nonzero(bad)} samples "
            f"(first at t={t[i]:.1f} s: {norm[i]:.0f} nT)"
        )
        fault |= bad
    # stuck: exactly repeated consecutive readings (noise makes exact repeats
    # impossible in health). Readings may be slower than the frame: compare readings.
    idx = np.flatnonzero(have)
    stuck_total = 0.0
    first = None
    if idx.size > 1:
        same = np.all(b[idx[1:]] == b[idx[:-1]], axis=1)
        for a, e in _runs(same, t):
            i0, i1 = idx[a], idx[e]  # first and last reading of the stuck run
            dur = t[i1] - t[i0]
            if dur >= s.stuck_s:
                fault[i0 : i1 + 1] = True
                stuck_total += dur
                first = first if first is not None else t[i0]
    if first is not None:
        problems.append(f"detector fault: reading stuck for {stuck_total:.1f} s in total (first at t={first:.1f} s)")
    # missing readings, against the detector's own rate (median interval of readings)
    duration = float(t[-1] - t[0]) if n > 1 else 0.0
    if idx.size < 2:
        problems.append("detector fault: no magnetic-detector readings in the record")
        return fault, problems
    period = float(np.median(np.diff(t[idx])))
    expected = duration / period + 1.0 if period > 0 else idx.size
    frac = max(0.0, 1.0 - idx.size / expected)
    gaps = np.r_[t[idx[0]] - t[0], np.diff(t[idx]), t[-1] - t[idx[-1]]]
    k = int(np.argmax(gaps))
    gap = float(gaps[k])
    at = float(t[0] if k == 0 else t[idx[k - 1]])
    if frac > s.max_missing_fraction:
        problems.append(
            f"detector fault: {100 * frac:.0f}% of the readings missing (max {100 * s.max_missing_fraction:.0f}%)"
        )
    elif gap > s.max_missing_gap_s:
        problems.append(f"detector fault: no reading for {gap:.1f} s from t={at:.1f} s (max {s.max_missing_gap_s:g} s)")
    return fault, problems


def _correlation_variance(sensors, C_bn, field_n, s: CalibrationSettings, dt):
    """Per-sample correlated residual variance: (for the gate, for the gain), nT^2."""
    f_norm = np.linalg.norm(field_n, axis=1)
    var = s.anomaly_sigma_nT**2 + (f_norm * s.ins_attitude_sigma_deg * _DEG) ** 2
    v = ground_speed_m_s(sensors)
    v = np.where(np.isfinite(v), v, 0.0)
    tau = s.anomaly_correlation_m / np.maximum(v, s.min_speed_m_s)
    dtp = np.where(dt > 0, dt, np.median(dt[dt > 0]) if np.any(dt > 0) else 1.0)
    inflate = np.maximum(2.0 * tau / dtp, 1.0)
    return var, var * inflate


def _sectors(angle, used, dt, s: CalibrationSettings) -> int:
    sector = np.floor((np.mod(angle, 2 * np.pi)) / (2 * np.pi / s.heading_sectors)).astype(int) % s.heading_sectors
    dwell = np.bincount(sector[used], weights=dt[used], minlength=s.heading_sectors)
    return int(np.count_nonzero(dwell >= s.min_sector_dwell_s))


def _excitation(C_bn, used, t, s: CalibrationSettings, ref_b=None) -> Excitation:
    roll, pitch, heading = euler_from_dcm(C_bn)
    dt = np.r_[0.0, np.diff(t)]
    if not np.any(used):
        return Excitation(0, s.heading_sectors, 0.0, 0.0, 0 if ref_b is not None else None)
    n_sec = _sectors(heading, used, dt, s)
    n_field = _sectors(np.arctan2(ref_b[:, 1], ref_b[:, 0]), used, dt, s) if ref_b is not None else None
    r = roll[used] / _DEG
    p = pitch[used] / _DEG
    return Excitation(
        n_sec,
        s.heading_sectors,
        float(np.percentile(r, 98) - np.percentile(r, 2)),
        float(np.percentile(p, 98) - np.percentile(p, 2)),
        n_field,
    )


def _date_str(sensors) -> str | None:
    y = np.asarray(sensors.decimal_year, float)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return None
    year = float(y[0])
    yi = int(np.floor(year))
    start = _dt.date(yi, 1, 1)
    days = (_dt.date(yi + 1, 1, 1) - start).days
    return (start + _dt.timedelta(days=int((year - yi) * days))).isoformat()


def _prior(previous: Calibration | None, s: CalibrationSettings):
    if previous is None:
        x0 = np.zeros(N_PARAMS)
        P0 = np.diag(np.r_[np.full(3, s.prior_bias_sigma_nT**2), np.full(9, s.prior_matrix_sigma**2)])
    else:
        x0 = np.array(previous.params, float)
        P0 = np.array(previous.covariance, float) + np.diag(
            np.r_[np.full(3, s.drift_bias_sigma_nT**2), np.full(9, s.drift_matrix_sigma**2)]
        )
    return x0, P0


def _potential_solve(sensors, t, y, H, C_bn, field_n, x0, P0, status, noise_model, s: CalibrationSettings):
    """The final estimate with the anomaly as a potential field (docs/calibration.md §2).

    Uses the samples the sequential filter used (its gate decided), one every
    ``potential_step_s``. The vertical anomaly's prior sigma is
    ``potential_sigma_factor`` times the first pass's largest per-axis residual (within
    the anomaly-sigma bounds), or ``anomaly_sigma_nT`` when the first pass did not
    adapt. Returns the sequential estimate unchanged (and says why in ``noise_model``)
    when there is no position or too few samples.
    """
    used = (status == _kf.USED) | (status == _kf.REOPENED)
    pos = local_position_m(sensors)
    idx = np.flatnonzero(used)
    if pos is None or len(idx) < 100:
        noise_model["potential_field"] = "not used: " + ("no position" if pos is None else "fewer than 100 samples")
        return None
    # one sample per step: the first sample of every potential_step_s bin
    tb = np.floor((t[idx] - t[idx[0]]) / s.potential_step_s).astype(np.int64)
    idx = idx[np.r_[True, np.diff(tb) > 0]]
    dt_sel = float(np.median(np.diff(t[idx]))) if len(idx) > 1 else s.potential_step_s
    rms_axis = noise_model.get("residual_rms_axis_nT")
    if noise_model.get("pass") == 2 and rms_axis is not None:
        sig_v = float(np.clip(s.potential_sigma_factor * rms_axis, s.min_anomaly_sigma_nT, s.max_anomaly_sigma_nT))
    else:
        sig_v = s.anomaly_sigma_nT
    north, east, alt = pos
    if np.any(status == _kf.REOPENED):
        # the sequential filter found its prior wrong and re-opened the gate with broader
        # sigmas: the solve starts from the same broadened prior
        P0 = P0 + np.diag(np.r_[np.full(3, s.reopen_bias_sigma_nT**2), np.full(9, s.reopen_matrix_sigma**2)])
    waves = _pf.wave_set(s.potential_waves, 1e3 * s.potential_wavelength_km[0], 1e3 * s.potential_wavelength_km[1])
    sol = _pf.solve_potential(
        y[idx], H[idx], C_bn[idx], attitude_sensitivity(C_bn[idx], field_n[idx]),
        (north[idx], east[idx], alt[idx]), x0, P0,
        waves=waves,
        vertical_sigma_nT=sig_v,
        noise_var_nT2=s.potential_noise_nT_sqrt_s**2 / dt_sel,
        ins_sigma_rad=np.array([s.ins_bias_tilt_sigma_deg, s.ins_bias_tilt_sigma_deg, s.ins_bias_heading_sigma_deg])
        * _DEG,
    )
    noise_model["potential_field"] = {
        "vertical_sigma_nT": sig_v,
        "waves": s.potential_waves,
        "wavelength_km": list(s.potential_wavelength_km),
        "samples": int(len(idx)),
        "noise_per_sample_nT": float(s.potential_noise_nT_sqrt_s / np.sqrt(dt_sel)),
        "anomaly_rms_nT": [float(v) for v in np.sqrt(np.mean(sol.anomaly_n_nT**2, axis=0))],
        "ins_error_deg": [float(v) for v in np.degrees(sol.ins_error_rad)],
    }
    return sol.params, sol.covariance


def _anomaly_state_passes(sensors, y, H, dt, status, C_bn, field_n, x0, P0, r_white, q, s):
    """The filter with the crustal anomaly as three NED Gauss-Markov states (pass 1); with
    ``adapt_anomaly_sigma`` again with the anomaly's sigma from pass 1's residual (pass 2)."""
    v = np.where(np.isfinite(ground_speed_m_s(sensors)), ground_speed_m_s(sensors), 0.0)
    dist = np.maximum(v, 1.0) * dt
    decay = np.exp(-dist / s.anomaly_correlation_m)
    q_aug = s.anomaly_sigma_nT**2 * (1.0 - decay**2)
    aug = (np.ascontiguousarray(np.swapaxes(C_bn, 1, 2)), decay, q_aug, s.anomaly_sigma_nT)
    r_corr = (np.linalg.norm(field_n, axis=1) * s.ins_attitude_sigma_deg * _DEG) ** 2
    x, P, x_hist, sig_hist, nis, status_run = _filter_pass(
        x0, P0, y, H, dt, status, r_white, r_corr + s.anomaly_sigma_nT**2, r_corr * s.ins_inflation, q, s, aug
    )
    noise_model = {"pass": 1, "anomaly_states": True, "anomaly_sigma_nT": s.anomaly_sigma_nT}
    if s.adapt_anomaly_sigma:
        used1 = status_run == _kf.USED
        failed1 = (status_run == _kf.CHI2) | (status_run == _kf.REOPENED)
        rej1 = np.count_nonzero(failed1) / max(np.count_nonzero(used1 | failed1), 1)
        if np.count_nonzero(used1) >= 100:
            # residual of the calibrated reading against the reference (y - H x):
            # the anomaly plus noise, minus what the twelve parameters absorbed
            resid = y[used1] - np.einsum("nij,j->ni", H[used1], x)
            rms_axis = float(np.max(np.sqrt(np.mean(resid**2, axis=0))))
            sig2 = max(s.min_anomaly_sigma_nT, s.anomaly_sigma_factor * rms_axis)
            noise_model["residual_rms_axis_nT"] = rms_axis
            # adapt only on a healthy first pass: a residual too large for an anomaly, or
            # many rejections, is a failure for the storage rule, not a noise level
            if sig2 <= s.max_anomaly_sigma_nT and rej1 <= s.max_rejected_fraction:
                q_aug2 = sig2**2 * (1.0 - decay**2)
                aug2 = (aug[0], decay, q_aug2, sig2)
                x, P, x_hist, sig_hist, nis, status_run = _filter_pass(
                    x0, P0, y, H, dt, status, r_white, r_corr + sig2**2, r_corr * s.ins_inflation, q, s, aug2
                )
                noise_model.update({"pass": 2, "anomaly_sigma_nT": sig2})
            else:
                noise_model["not_adapted"] = (
                    f"first pass rejected {100 * rej1:.1f}%, residual {rms_axis:.0f} nT per axis: sigma kept"
                )
    return x, P, x_hist, sig_hist, nis, status_run, noise_model


def _filter_passes(sensors, t, y, H, dt, status, C_bn, field_n, previous, s):
    """The estimate: the filter passes over the flight, their noise model, and (default)
    the final potential-field solve. Returns (x, P, x0, x_hist, sig_hist, nis, status, noise_model)."""
    r_white = s.sensor_noise_nT**2
    r_gate, r_update = _correlation_variance(sensors, C_bn, field_n, s, dt)
    q = np.r_[np.full(3, s.q_bias_nT2_s), np.full(9, s.q_matrix_1_s)]

    x0, P0 = _prior(previous, s)
    # Default: the crustal anomaly as three NED Gauss-Markov states beside the twelve
    # parameters. Alternative: the anomaly in R, inflated by 2 tau / dt (pass 1), then
    # re-estimated from this flight's residual by batch means (pass 2), so that the
    # covariance stays an honest bound whatever the anomaly's correlation.
    if s.anomaly_states:
        x, P, x_hist, sig_hist, nis, status_run, noise_model = _anomaly_state_passes(
            sensors, y, H, dt, status, C_bn, field_n, x0, P0, r_white, q, s
        )
    else:
        x, P, x_hist, sig_hist, nis, status_run = _filter_pass(x0, P0, y, H, dt, status, r_white, r_gate, r_update, q, s)
        noise_model = {"pass": 1, "anomaly_sigma_nT": s.anomaly_sigma_nT, "anomaly_correlation_m": s.anomaly_correlation_m}
    if s.adaptive_noise and not s.anomaly_states:
        used1 = status_run == _kf.USED
        resid = np.where(used1[:, None], y - np.einsum("nij,j->ni", H, x), np.nan)
        est = _long_run_variance(t, resid, used1, s)
        if est is not None:
            var_inst, lrv = est
            dtp = np.where(dt > 0, dt, np.median(dt[dt > 0]))
            r_gate2 = np.maximum(r_gate, var_inst - r_white)
            # correlated part of the gain variance: long-run variance / dt, never below the white part
            r_update2 = np.maximum(s.lrv_safety * lrv / dtp - r_white, 0.0)
            x, P, x_hist, sig_hist, nis, status_run = _filter_pass(
                x0, P0, y, H, dt, status, r_white, r_gate2, r_update2, q, s
            )
            noise_model = {
                "pass": 2,
                "residual_sigma_nT": float(np.sqrt(var_inst)),
                "long_run_sigma_nT_sqrt_s": float(np.sqrt(lrv)),
                "correlation_time_s": float(lrv / (2.0 * var_inst)) if var_inst > 0 else None,
            }
    if s.anomaly_states and s.potential_field:
        solved = _potential_solve(sensors, t, y, H, C_bn, field_n, x0, P0, status_run, noise_model, s)
        if solved is not None:
            x, P = solved
    return x, P, x0, x_hist, sig_hist, nis, status_run, noise_model


def _provenance(record, flight, s, status, nis, noise_model, exc, residuals, previous) -> dict:
    """Where an in-flight calibration came from (JSON-able)."""
    sensors = record.sensors
    n = len(sensors)
    t = np.asarray(sensors.time_s, float)
    duration = float(t[-1] - t[0])
    used = status == _kf.USED
    res_raw, res_prev, res_after = residuals
    name = flight or record.meta.get("name") or record.meta.get("source") or "unnamed flight"
    provenance = {
        "method": (
            "inflight 12-state Kalman filter"
            + (" (+3 crustal-anomaly states)" if s.anomaly_states else "")
            + " against INS attitude and IGRF (paper section 5)"
        ),
        "flight": str(name),
        "flight_date": _date_str(sensors),
        "duration_s": duration,
        "samples": int(n),
        "samples_used": int(np.count_nonzero(used)),
        "status_counts": {nm: int(np.count_nonzero(status == c)) for c, nm in enumerate(_kf.STATUS_NAMES)},
        "previous": (previous.provenance.get("flight") if previous is not None else None),
        "residuals_raw": res_raw.to_dict(),
        "residuals_after": res_after.to_dict(),
        "noise_model": noise_model,
        "mean_nis": float(np.nanmean(nis[used])) if np.any(used) else None,
        "excitation": exc.to_dict(),
        "settings": s.to_dict(),
    }
    if res_prev is not None:
        provenance["residuals_previous"] = res_prev.to_dict()
    return provenance


def calibrate_inflight(
    record,
    previous: Calibration | None = None,
    settings: CalibrationSettings | None = None,
    *,
    field_n_nT=None,
    flight: str | None = None,
) -> CalibrationResult:
    """Calibrate the magnetic detector over one flight and decide whether to store.

    Parameters
    ----------
    record : FlightRecord
        Sensors (raw ``mag_b_nT``, coarse position and date) and ``ins`` (attitude,
        validity). Truth is never read.
    previous : Calibration, optional
        The calibration in use. It is the filter's starting point (its covariance grown
        by the between-flight drift) and stays in use if the new one is refused.
    settings : CalibrationSettings, optional
    field_n_nT : array_like, shape (3,) or (N, 3), optional
        Reference field in NED instead of IGRF (tests, surveyed fields).
    flight : str, optional
        Name of the flight for the provenance (default: ``record.meta['name']`` or
        ``record.meta['source']``).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    CalibrationError
        The record has no INS attitude, or no position for IGRF.
    """
    s = settings or CalibrationSettings()
    sensors = record.sensors
    n = len(sensors)
    t, mag, C_bn, ins_valid, field_n, have_mag, fault, fault_problems = calibration_inputs(
        record, field_n_nT, s, min_samples=2, what="flight record"
    )

    status = np.full(n, _kf.USED, np.int8)
    status[~have_mag] = _kf.NO_SAMPLE
    status[have_mag & fault] = _kf.FAULT
    status[(status == _kf.USED) & ~ins_valid] = _kf.INS_INVALID

    ref_b = np.einsum("nji,nj->ni", C_bn, field_n)  # C_nb f_n
    y = np.where((status == _kf.USED)[:, None], mag - ref_b, 0.0)
    H = measurement_jacobian(np.where(have_mag[:, None], mag, 0.0))
    dt = np.r_[0.0, np.diff(t)]
    x, P, x0, x_hist, sig_hist, nis, status_run, noise_model = _filter_passes(
        sensors, t, y, H, dt, status, C_bn, field_n, previous, s
    )
    status = status_run
    x_prev = np.vstack([x0[None, :], x_hist[:-1]])
    innov = y - np.einsum("nij,nj->ni", H, x_prev)
    failed = (status == _kf.CHI2) | (status == _kf.REOPENED)  # failed the gate (REOPENED: used anyway)
    processed = (status == _kf.USED) | failed
    innov[~processed] = np.nan

    cal_new = Calibration(params=x.copy(), covariance=0.5 * (P + P.T), kind="inflight", provenance={})
    used = status == _kf.USED
    res_raw = residual_stats(mag - ref_b, used)
    res_prev = residual_stats(previous.apply(mag) - ref_b, used) if previous is not None else None
    res_after = residual_stats(cal_new.apply(mag) - ref_b, used)
    exc = _excitation(C_bn, used, t, s, ref_b)

    reasons, checks = storage_rule(s, t, ins_valid, fault_problems, status, exc, cal_new, H[used])
    stored = not reasons

    provenance = _provenance(record, flight, s, status, nis, noise_model, exc, (res_raw, res_prev, res_after), previous)
    cal_new = Calibration(params=cal_new.params, covariance=cal_new.covariance, kind="inflight", provenance=provenance)
    trace = FilterTrace(t.copy(), x_hist, sig_hist, innov, nis, status)
    return CalibrationResult(
        calibration=cal_new,
        stored=stored,
        reasons=tuple(reasons),
        previous=previous,
        residuals_raw=res_raw,
        residuals_previous=res_prev,
        residuals_after=res_after,
        excitation=exc,
        trace=trace,
        checks=checks,
    )
