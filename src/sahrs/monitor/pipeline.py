"""The monitoring chain of one flight: gyro voting, sensor health, estimator, INS monitor.

::

    gyro channels --vote_gyros--> voted rate --+
    sensors ------------------check_sensors----+--> cleaned SensorData --run_batch--> Estimates
                                                                                       |
    INS (never given to the estimator) ---------------------------monitor_ins <--------+

The estimator reads only the cleaned :class:`sahrs.data.SensorData` (it has no INS
field); the INS enters at the very end, in the monitor.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from sahrs.data import InsData, SensorData
from sahrs.monitor.gyro_vote import GyroVote, GyroVoteSettings, vote_gyros
from sahrs.monitor.health import SensorHealth, SensorHealthSettings, check_sensors
from sahrs.monitor.ins_monitor import InsMonitorResult, InsMonitorSettings, monitor_ins

__all__ = ["MonitorSettings", "MonitoringResult", "clean_sensors", "run_monitoring"]


@dataclass(frozen=True)
class MonitorSettings:
    """Settings of the whole monitoring chain (each part frozen, with its own defaults)."""

    vote: GyroVoteSettings = field(default_factory=GyroVoteSettings)
    health: SensorHealthSettings = field(default_factory=SensorHealthSettings)
    ins: InsMonitorSettings = field(default_factory=InsMonitorSettings)
    check_health: bool = True


@dataclass(frozen=True)
class MonitoringResult:
    """Everything :func:`run_monitoring` produced.

    Attributes
    ----------
    sensors : SensorData
        What the estimator ran on: voted gyro rate, bad samples set to NaN.
    vote : GyroVote or None
        None when the record has no redundant channels.
    health : SensorHealth or None
        None when the health layer was switched off.
    estimates : Estimates
    ins : InsMonitorResult or None
        None when there is no INS to monitor.
    """

    sensors: SensorData
    vote: GyroVote | None
    health: SensorHealth | None
    estimates: object
    ins: InsMonitorResult | None


def clean_sensors(sensors: SensorData, settings: MonitorSettings | None = None):
    """What the estimator should read: the voted gyro rate, bad samples set to NaN.

    Parameters
    ----------
    sensors : SensorData
        As read.
    settings : MonitorSettings, optional
        ``vote`` and ``health`` are used; ``check_health=False`` skips the health layer.

    Returns
    -------
    cleaned : SensorData
        A copy (the caller's arrays are untouched).
    vote : GyroVote or None
        None when the record has no redundant gyro channels.
    health : SensorHealth or None
        None when the health layer is switched off.
    """
    s = settings or MonitorSettings()
    vote = None
    if sensors.gyro_channels_b is not None:
        vote = vote_gyros(sensors.gyro_channels_b, s.vote, sensors.time_s)
        sensors = dataclasses.replace(sensors, gyro_b=vote.rate_b)
    health = None
    if s.check_health:
        sensors, health = check_sensors(sensors, s.health)
    return sensors, vote, health


def run_monitoring(
    sensors: SensorData,
    ins: InsData | None = None,
    *,
    calibration=None,
    settings: MonitorSettings | None = None,
    estimator_settings=None,
    estimates=None,
    gyro_bias=None,
) -> MonitoringResult:
    """Run the monitoring chain over one flight.

    Parameters
    ----------
    sensors : SensorData
    ins : InsData, optional
        Only the monitor reads it.
    calibration : sahrs.calibration.Calibration, optional
        Magnetic detector calibration for the estimator.
    settings : MonitorSettings, optional
    estimator_settings : sahrs.estimator.Settings, optional
    estimates : Estimates, optional
        Existing estimates of this flight: the estimator is not run (voting and the
        health layer still are, for their reports).
    gyro_bias : sahrs.estimator.GyroBias, optional
        An earlier run's gyro-bias memory as the estimator's prior.

    Returns
    -------
    MonitoringResult
    """
    s = settings or MonitorSettings()
    sensors, vote, health = clean_sensors(sensors, s)
    if estimates is None:
        from sahrs.estimator import run_batch

        estimates = run_batch(sensors, calibration=calibration, settings=estimator_settings, gyro_bias=gyro_bias)
    elif len(estimates.time_s) != len(sensors):
        from sahrs.errors import InputError

        raise InputError(
            f"the estimates have {len(estimates.time_s)} rows but the flight record has {len(sensors)}")
    result = None if ins is None else monitor_ins(estimates, ins, s.ins, omega_b=sensors.gyro_b)
    return MonitoringResult(sensors=sensors, vote=vote, health=health, estimates=estimates, ins=result)
