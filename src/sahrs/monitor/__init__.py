"""INS cross-monitoring, reversion, redundant-gyro voting and sensor health (paper §1-2).

The SAHRS exists to cross-monitor the INS, to take over when the INS fails, and to let
the pilot land (paper §1). This package does the first two, and keeps bad sensor data
away from the estimator:

* :func:`vote_gyros` -- mid-value selection of the three flight-control gyro channels
  with fault isolation (:mod:`sahrs.monitor.gyro_vote`);
* :func:`check_sensors` -- stuck outputs, spikes and dropouts, removed (set to NaN)
  before the estimator (:mod:`sahrs.monitor.health`);
* :func:`monitor_ins` -- INS versus SAHRS every frame, alarm, diagnosis and display
  source (:mod:`sahrs.monitor.ins_monitor`);
* :func:`clean_sensors` -- voting and the health layer, what ``sahrs run`` and
  :func:`run_monitoring` give the estimator (:mod:`sahrs.monitor.pipeline`);
* :class:`StreamingHealth`, :class:`MonitoredEstimator` -- the health layer frame by
  frame, before the streaming estimator (:mod:`sahrs.monitor.health_stream`);
* :func:`run_monitoring` -- the chain over a flight (:mod:`sahrs.monitor.pipeline`).

Core code: numpy and numba only, no I/O. See ``docs/monitor.md``.
"""

from sahrs.monitor.gyro_vote import GyroEvent, GyroVote, GyroVoteSettings, vote_gyros
from sahrs.monitor.health import (
    SENSORS,
    HealthEvent,
    HealthFlag,
    SensorHealth,
    SensorHealthSettings,
    check_sensors,
)
from sahrs.monitor.ins_monitor import (
    Distrust,
    InsAlarm,
    InsMonitorResult,
    InsMonitorSettings,
    MonitorStatus,
    Reason,
    Source,
    monitor_ins,
)
from sahrs.monitor.health_stream import MonitoredEstimator, StreamingHealth
from sahrs.monitor.pipeline import MonitoringResult, MonitorSettings, clean_sensors, run_monitoring

__all__ = [
    "GyroEvent", "GyroVote", "GyroVoteSettings", "vote_gyros",
    "SENSORS", "HealthEvent", "HealthFlag", "SensorHealth", "SensorHealthSettings", "check_sensors",
    "Distrust", "InsAlarm", "InsMonitorResult", "InsMonitorSettings", "MonitorStatus", "Reason",
    "Source", "monitor_ins",
    "MonitoringResult", "MonitorSettings", "clean_sensors", "run_monitoring",
    "MonitoredEstimator", "StreamingHealth",
]
