"""The monitor's output table: one column per quantity of a MonitoringResult (degrees at the edge).

``sahrs monitor`` writes it as CSV (:func:`sahrs.io.table.write_table`); the columns are
documented in ``docs/monitor.md``.
"""

from __future__ import annotations

import math

import numpy as np

from sahrs.monitor.health import SENSORS
from sahrs.monitor.ins_monitor import Distrust, MonitorStatus, Reason, Source

__all__ = ["monitor_table"]

_DEG = math.pi / 180.0


def monitor_table(result, time_s, fault=None) -> tuple[dict, dict]:
    """Columns of the monitor CSV (degrees at the edge) from a MonitoringResult.

    Returns ``(columns, decimals)`` for :func:`sahrs.io.table.write_table`; the columns
    are documented in ``docs/monitor.md``. ``fault``: per-frame fault labels or None.
    """
    n = len(time_s)
    cols: dict = {"time_s": np.asarray(time_s, float)}
    est = result.estimates
    m = result.ins
    if m is not None:
        cols["monitor_status"] = np.array([MonitorStatus(int(v)).name.lower() for v in m.status], dtype=object)
        cols["alarm"] = (m.status == MonitorStatus.ALARM).astype(np.int8)
        cols["ins_failed"] = m.ins_failed.astype(np.int8)
        cols["source"] = np.array([Source(int(v)).name.lower() for v in m.source], dtype=object)
        cols["distrust"] = np.array([Distrust(int(v)).name.lower() for v in m.distrust], dtype=object)
        cols["reason"] = np.array([Reason(int(v)).name.lower() if v else "" for v in m.reason], dtype=object)
        for name in ("roll", "pitch", "heading", "attitude"):
            cols[f"diff_{name}_deg"] = getattr(m, f"diff_{name}") / _DEG
            cols[f"threshold_{name}_deg"] = getattr(m, f"threshold_{name}") / _DEG
        cols["jump_deg"] = m.jump / _DEG
        cols["threshold_jump_deg"] = m.threshold_jump / _DEG
        cols["sahrs_suspect"] = m.sahrs_suspect.astype(np.int8)
        cols["display_roll_deg"] = m.display_roll / _DEG
        cols["display_pitch_deg"] = m.display_pitch / _DEG
        cols["display_heading_deg"] = np.mod(m.display_heading / _DEG, 360.0)
    else:
        cols["source"] = np.full(n, "sahrs", dtype=object)
    cols["sahrs_roll_deg"] = np.asarray(est.roll) / _DEG
    cols["sahrs_pitch_deg"] = np.asarray(est.pitch) / _DEG
    cols["sahrs_heading_deg"] = np.mod(np.asarray(est.heading) / _DEG, 360.0)
    if result.vote is not None:
        v = result.vote
        cols["gyro_excluded"] = (v.excluded.astype(np.int16) + 1).astype(np.int8)  # 0 none, 1..3
        cols["gyro_channels_used"] = v.n_used
        cols["gyro_dual_disagree"] = v.dual_disagree.astype(np.int8)
    if result.health is not None:
        for name in SENSORS:
            cols[f"health_{name}"] = result.health.flags[name].astype(np.int8)
    if fault is not None:
        cols["fault"] = np.asarray(fault, dtype=object)
    events = np.full(n, "", dtype=object)

    def add(i, text):
        events[i] = text if not events[i] else events[i] + "; " + text

    if m is not None:
        for e in m.events:
            add(e.index, e.describe().split("  ", 1)[1])
    if result.vote is not None:
        for e in result.vote.events:
            add(e.index, e.describe().split("  ", 1)[1])
    if result.health is not None:
        t = np.asarray(time_s, float)
        for e in result.health.events:
            add(int(np.searchsorted(t, e.start_s)), e.describe().split("  ", 1)[1])
    cols["event"] = events
    decimals = {k: 3 for k in cols if k.endswith("_deg")}
    return cols, decimals
