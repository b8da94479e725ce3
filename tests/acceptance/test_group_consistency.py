"""A drifting pitot and a magnetic disturbance, caught by the consistency of the groups
(sahrs.monitor.consistency, the magnetic step hold in sahrs.monitor.health), on a
simulated calm JSBSim flight: flagged, never used, and the SAHRS stays on its targets."""

import numpy as np
import pytest
from conftest import deg, simulated_flight

from sahrs.bench.faults import Fault, apply_faults
from sahrs.estimator import MEASUREMENTS, Status, run_batch
from sahrs.evaluation.evaluate import evaluate
from sahrs.monitor import HealthFlag, MonitorSettings, SensorHealthSettings, clean_sensors

pytestmark = pytest.mark.acceptance

SEED = 4
PITOT_S, MAG_S = 150.0, 270.0  # each fault lasts 60 s


@pytest.fixture(scope="module")
def flights():
    rec = simulated_flight("calm", SEED, duration_s=420.0, sensors="triplex")
    faulty = apply_faults(rec, [Fault("pitot_blocked", PITOT_S, 60.0, size=-1.0),
                                Fault("mag_disturbance", MAG_S, 60.0, axis="x", size=3000.0)])
    return rec, faulty


def _max_errors(rec, sensors):
    s = evaluate(run_batch(sensors), rec).series
    out = {}
    for name, t0 in (("pitot", PITOT_S), ("mag", MAG_S)):
        w = (s.time_s >= t0) & (s.time_s <= t0 + 90.0)
        out[name] = {k: float(np.nanmax(np.abs(s.error[k][w]))) / deg for k in ("roll", "pitch", "heading")}
    return out


def test_fault_free_flight_has_no_inconsistency(flights):
    rec, _ = flights
    _, _, health = clean_sensors(rec.sensors)
    assert not any(e.kind == "inconsistent" for e in health.events)


def test_pitot_drift_and_magnetic_disturbance_caught(flights):
    rec, faulty = flights
    sensors, _, health = clean_sensors(faulty.sensors)
    t = sensors.time_s
    tas = health.flagged("tas", HealthFlag.INCONSISTENT)
    first = t[tas][0]
    assert PITOT_S < first < PITOT_S + 25.0  # 16 m/s over 20 s at 1 m/s per s
    assert not tas[(t < PITOT_S) | (t > PITOT_S + 62.0)].any()
    mag_bad = health.flagged("mag", HealthFlag.INCONSISTENT) | health.flagged("mag", HealthFlag.SPIKE)
    during = (t >= MAG_S) & (t < MAG_S + 60.0) & np.isfinite(faulty.sensors.mag_b_nT[:, 0])
    assert mag_bad[during].all()
    assert not mag_bad[(t < MAG_S) | (t > MAG_S + 61.0)].any()
    est = run_batch(sensors)
    assert not np.any(est.status[during, MEASUREMENTS.index("mag")] == Status.USED)
    # the SAHRS stays inside the unscaled calm maxima (1.5 / 1.0 / 2.5 deg) through both
    # faults, and its heading is better than without the consistency checks
    after = _max_errors(rec, sensors)
    off = MonitorSettings(health=SensorHealthSettings(mag_hold_nT=0.0, tas_consistency_m_s=0.0))
    before = _max_errors(rec, clean_sensors(faulty.sensors, off)[0])
    for name in ("pitot", "mag"):
        assert after[name]["roll"] <= 1.5 and after[name]["pitch"] <= 1.0, (name, after[name])
        assert after[name]["heading"] <= 2.5, (name, after[name])
        assert after[name]["heading"] < before[name]["heading"], (name, before[name], after[name])
