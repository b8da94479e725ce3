"""Honest sigmas when a whole sensor group is absent (docs/estimator.md, "Missing sensor groups").

Without a magnetometer, without a position (no IGRF reference field, so the magnetic
vector cannot be used either) or without air data, some direction of the state is not
observable. The EKF's covariance does not show it: its linearization lets the measurements
that remain "explain" the unobservable direction (the load-factor roll's ``r u`` term
learns a yaw-rate bias that only the heading could separate from a roll error; the
magnetic vector alone fixes two of the three attitude angles), so the reported sigma
stays small while the error grows. :func:`widen_for_missing_groups` adds, frame by frame,
the variance of what the absent group would have fixed (a consider-state term) to the
reported sigmas:

* **no magnetic reference** (no magnetometer, or no position): heading unobservable
  (sigma ``inf``); roll ``sigma^2 += |d phi_m / d omega|^2 s_b^2``, the load-factor
  roll's sensitivity to the rate biases (``d phi_m / d r = u Z / (Y^2+Z^2)``, about |V|/g,
  the largest, with ``phi_m = atan2(Y, Z)``) times the bias the filter cannot learn
  without a heading (:data:`UNOBSERVED_RATE_BIAS_DEG_S`); pitch, through the
  vanes' share of the air-data pitch and the pitch drift a roll error makes of the body
  rates, ``sigma^2 += (|alpha| + |beta| + T |(q, r)|)^2`` times that roll variance
  (:data:`PITCH_DRIFT_TIME_S`);
* **no air data** (magnetic vector usable): the rotation about the field vector is not
  observable; it moves the vertical on a cone of half-angle ``90 deg - |dip|`` about the
  field, so roll and pitch are off by at most ``2 (90 deg - |dip|)``: each gets the sigma
  ``(2/3)(90 deg - |dip|)`` (the bound at three sigma); heading unobservable (``inf``);
* **neither** a magnetic reference nor air data: roll, pitch and heading ``inf`` (gyros
  alone after the alignment).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sahrs.data import SensorData, hold_last

__all__ = ["GROUPS", "GROUP_FIELDS", "without_group", "absent_groups", "usable_sensors", "widen_for_missing_groups", "run_with_missing_groups",
           "run_blocks_with_missing_groups",
           "UNOBSERVED_RATE_BIAS_DEG_S", "PITCH_DRIFT_TIME_S"]

GROUPS = ("magnetometer", "air data", "position")
"""The sensor groups a record may lack entirely."""

UNOBSERVED_RATE_BIAS_DEG_S = 1.0
"""1-sigma of the yaw- and roll-rate bias error the filter keeps without a heading
reference (deg/s): what the alignment and the load-factor roll leave of the turn-on bias.
Tuned on JSBSim calm seeds 1-3 without the magnetometer (docs/estimator.md, "Missing
sensor groups"; ``scripts/missing_groups.py``)."""

PITCH_DRIFT_TIME_S = 10.0
"""How long a pitch drift made by a roll error lasts before the air-data pitch blocks
remove it (s): on JSBSim calm seed 3 without the magnetometer, a 13 deg roll error in a
2 deg/s turn grew the pitch error at 0.45 deg/s for 9 s."""


def absent_groups(sensors: SensorData) -> tuple[str, ...]:
    """The groups of :data:`GROUPS` the record lacks entirely (no finite sample).

    Air data counts as absent when any of TAS, alpha, beta or the barometric altitude has
    no sample (the pitch and the roll measurements need all of them); the position when
    latitude or longitude has none.
    """

    def none(x):
        return not np.isfinite(np.asarray(x, float)).any()

    out = []
    if none(sensors.mag_b_nT):
        out.append("magnetometer")
    if any(none(getattr(sensors, f)) for f in ("tas_m_s", "alpha", "beta", "baro_alt_m")):
        out.append("air data")
    if none(sensors.lat) or none(sensors.lon):
        out.append("position")
    return tuple(out)


GROUP_FIELDS = {
    "magnetometer": ("mag_b_nT",),
    "air data": ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s"),
    "position": ("lat", "lon"),
}
"""The :class:`SensorData` fields of each group of :data:`GROUPS`."""


def without_group(sensors: SensorData, group: str) -> SensorData:
    """``sensors`` with every reading of ``group`` (one of :data:`GROUPS`) set to NaN."""
    if group not in GROUP_FIELDS:
        raise ValueError(f"unknown sensor group {group!r}: one of {', '.join(GROUPS)}")
    return dataclasses.replace(sensors, **{f: np.full(np.shape(getattr(sensors, f)), np.nan) for f in GROUP_FIELDS[group]})


def usable_sensors(sensors: SensorData) -> SensorData:
    """The sensors with the readings of a flagged group that cannot be used honestly removed.

    Without a position there is no reference field: the magnetic vector cannot be formed,
    and the magnetometer's only remaining use, the pre-alignment gyro bias (the body field
    turning with the gyros), then enters the start with a sigma that nothing later checks
    (on simulated flights roll errors of 40 deg against a 5 deg sigma). Its readings are
    dropped, and the record runs as one without a magnetometer.
    """
    if "position" in absent_groups(sensors) and np.isfinite(np.asarray(sensors.mag_b_nT, float)).any():
        return without_group(sensors, "magnetometer")
    return sensors


def run_with_missing_groups(sensors: SensorData, calibration=None, settings=None, *, gyro_bias=None):
    """:func:`sahrs.estimator.run_batch` for a record that lacks sensor groups, with honest sigmas.

    Returns ``(estimates, absent groups)``: the groups that cannot be used dropped
    (:func:`usable_sensors`), the estimator run, the sigmas widened
    (:func:`widen_for_missing_groups`). A record with every group is run unchanged.
    ``gyro_bias``: a gyro-bias memory as the prior (:func:`sahrs.estimator.run_batch`).
    """
    from sahrs.estimator.driver import reference_field, run_batch

    absent = absent_groups(sensors)
    if not absent:
        return run_batch(sensors, calibration, settings, gyro_bias=gyro_bias), absent
    used = usable_sensors(sensors)
    est = run_batch(used, calibration, settings, gyro_bias=gyro_bias)
    return widen_for_missing_groups(est, used, reference_field(used, settings)), absent


def run_blocks_with_missing_groups(sensors: SensorData, calibration=None, settings=None, *, gyro_bias=None):
    """:func:`run_with_missing_groups` a block of frames at a time.

    Returns ``(iterator of the Estimates of consecutive blocks of rows, absent groups)``.
    A record with every group is run block by block
    (:func:`sahrs.estimator.run_batch_blocks`: one block's estimates in memory at a
    time); one that lacks a group is run whole (the widening holds samples across the
    record) and its estimates handed out in blocks.
    """
    from sahrs.estimator.driver import _BATCH_FRAMES, run_batch_blocks

    absent = absent_groups(sensors)
    if not absent:
        return run_batch_blocks(sensors, calibration, settings, gyro_bias=gyro_bias), absent
    est, absent = run_with_missing_groups(sensors, calibration, settings, gyro_bias=gyro_bias)
    return est.blocks(_BATCH_FRAMES), absent


def _roll_rate_sensitivity(sensors: SensorData, gyro_bias_b) -> np.ndarray:
    """d phi_m / d(p, q, r) (N, 3) (s) of the load-factor roll, frame by frame.

    :func:`sahrs.estimator.measurements.roll_from_load_factor` on TAS, alpha, beta and the
    load factor held between their samples, and the rates corrected by the filter's bias
    estimate ``gyro_bias_b`` (N, 3) as the measurement is formed (a 1 deg/s pitch-rate bias
    alone would halve the denominator at 200 m/s). NaN where it cannot be formed.
    """
    from sahrs.estimator.measurements import roll_from_load_factor

    tas = hold_last(sensors.tas_m_s)
    alpha = np.nan_to_num(hold_last(sensors.alpha))
    beta = np.nan_to_num(hold_last(sensors.beta))
    ny, nz = hold_last(sensors.load_factor_b[:, 1]), hold_last(sensors.load_factor_b[:, 2])
    rates = np.asarray(sensors.gyro_b, float) - np.nan_to_num(np.asarray(gyro_bias_b, float))
    out = np.full(rates.shape, np.nan)
    drate = np.zeros(3)
    for k in np.flatnonzero(np.isfinite(tas) & np.isfinite(ny) & np.isfinite(nz)):
        phi = roll_from_load_factor(tas[k], alpha[k], beta[k], ny[k], nz[k], rates[k, 0], rates[k, 1], rates[k, 2],
                                    drate)
        if np.isfinite(phi):
            out[k] = drate
    return out


def widen_for_missing_groups(est, sensors: SensorData, field_n_nT=None, *,
                             rate_bias_sigma_deg_s: float = UNOBSERVED_RATE_BIAS_DEG_S):
    """The estimates with the sigmas widened for the record's absent sensor groups.

    Parameters
    ----------
    est : Estimates
        Output of :func:`sahrs.estimator.run_batch` on ``sensors``.
    sensors : SensorData
        The record's sensors (the groups found absent by :func:`absent_groups`).
    field_n_nT : (N, 3) array or None
        The reference field in NED (nT) the estimator used (None: IGRF along the track,
        :func:`sahrs.estimator.reference_field`); NaN rows mean no reference.
    rate_bias_sigma_deg_s : float
        The unobservable rate-bias sigma of the no-heading-reference term.

    Returns
    -------
    Estimates
        ``est`` itself when no group is absent; otherwise a copy with wider
        ``roll_sigma``, ``pitch_sigma``, ``heading_sigma`` (module docstring).
    """
    absent = absent_groups(sensors)
    if not absent:
        return est
    if field_n_nT is None:
        from sahrs.estimator.driver import reference_field

        field_n_nT = reference_field(sensors)
    field = np.asarray(field_n_nT, float)
    no_mag_reference = "magnetometer" in absent or "position" in absent or not np.isfinite(field).all(axis=1).any()
    no_air = "air data" in absent
    roll_s = np.array(est.roll_sigma, float)
    pitch_s = np.array(est.pitch_sigma, float)
    heading_s = np.array(est.heading_sigma, float)
    if no_mag_reference and no_air:
        roll_s[:] = pitch_s[:] = heading_s[:] = np.inf
    elif no_mag_reference:
        s_b = math.radians(rate_bias_sigma_deg_s)
        extra = np.sum(_roll_rate_sensitivity(sensors, est.gyro_bias_b) ** 2, axis=1) * s_b**2
        extra = np.where(np.isfinite(extra), extra, np.inf)
        roll_s = np.sqrt(roll_s**2 + extra)
        # the roll error reaches the pitch twice: through the vanes' share of the air-data pitch
        # (d theta_m / d phi = -alpha sin(phi) + beta cos(phi), at most |alpha| + |beta|), and through
        # the propagation (d theta/dt = q cos(phi) - r sin(phi): a roll error turns the body rates into a
        # pitch drift of |(q, r)| per radian, which the pitch blocks remove over PITCH_DRIFT_TIME_S)
        vanes = np.abs(np.nan_to_num(hold_last(sensors.alpha))) + np.abs(np.nan_to_num(hold_last(sensors.beta)))
        g = np.asarray(sensors.gyro_b, float) - np.nan_to_num(np.asarray(est.gyro_bias_b, float))
        drift = PITCH_DRIFT_TIME_S * np.hypot(g[:, 1], g[:, 2])
        pitch_s = np.sqrt(pitch_s**2 + (vanes + drift) ** 2 * extra)
        heading_s[:] = np.inf
    else:  # no air data: the rotation about the field vector is not observable
        f = _hold_rows(field)
        with np.errstate(invalid="ignore"):
            dip = np.arcsin(np.clip(np.abs(f[:, 2]) / np.linalg.norm(f, axis=1), 0.0, 1.0))
        tilt = (2.0 / 3.0) * (0.5 * np.pi - dip)
        tilt = np.where(np.isfinite(tilt), tilt, np.inf)
        roll_s = np.sqrt(roll_s**2 + tilt**2)
        pitch_s = np.sqrt(pitch_s**2 + tilt**2)
        heading_s[:] = np.inf
    keep = ~np.isfinite(np.asarray(est.roll, float))  # no estimate yet: sigma stays as the filter gave it
    roll_s[keep], pitch_s[keep], heading_s[keep] = est.roll_sigma[keep], est.pitch_sigma[keep], est.heading_sigma[keep]
    return dataclasses.replace(est, roll_sigma=roll_s, pitch_sigma=pitch_s, heading_sigma=heading_s)


def _hold_rows(x: np.ndarray) -> np.ndarray:
    return np.column_stack([hold_last(x[:, a]) for a in range(x.shape[1])])
