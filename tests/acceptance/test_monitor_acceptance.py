"""Acceptance of the monitoring chain (issue 7) on simulated JSBSim flights, 10 seeds each.

The scenario code is :mod:`sahrs.evaluation.monitor_acceptance` (whose table
``scripts/monitor_acceptance.py`` prints); the flights are simulated once per session there (memoized) and
shared by every test below. Where the fault-free estimate already misses a target on
some seed (an estimator matter, not the monitor's), the faulted run is held to "no
worse than fault-free" on that seed instead; the INS faults are judged on the seeds
(at least 10 of 14) where the fault-free SAHRS is inside its own calm roll and pitch
targets around
the fault time, since against a SAHRS that misses them no monitor can tell which
source is wrong.
"""

import math

import pytest

pytest.importorskip("jsbsim")

pytestmark = pytest.mark.acceptance

SEEDS = range(10)
CALM_SEEDS = range(14)  # four spare: the INS faults are judged where the fault-free SAHRS is healthy


@pytest.fixture(scope="module")
def acc():
    from sahrs.evaluation import monitor_acceptance

    return monitor_acceptance


def _limit(target, clean, margin=0.25):
    """Inside the target, or within ``margin`` of the fault-free run where that is at or
    beyond the target (the faulted run is judged, not the estimator)."""
    return max(target, clean + margin)


def _healthy(rows):
    """Rows of seeds whose fault-free SAHRS is inside its own targets around the fault."""
    ok = [r for r in rows if r["sahrs_ok"]]
    assert len(ok) >= 10, f"only {len(ok)} seeds with a healthy SAHRS: {[r['seed'] for r in ok]}"
    return ok


def test_ins_step_detected_within_2_s(acc):
    rows = _healthy([acc.ins_step(s) for s in CALM_SEEDS])
    assert not any(r["early"] for r in rows)
    assert all(r["reason"] == "JUMP" for r in rows), rows
    assert max(r["latency_s"] for r in rows) <= 2.0, rows


def test_ins_freeze_detected_within_5_s_of_a_3_deg_change(acc):
    rows = _healthy([acc.ins_freeze(s) for s in CALM_SEEDS])
    assert not any(r["early"] for r in rows)
    assert all(r["reason"] == "FROZEN" for r in rows), rows
    assert max(r["latency_s"] for r in rows) <= 5.0, rows


def test_ins_drift_detected_before_4_deg(acc):
    rows = _healthy([acc.ins_drift(s) for s in CALM_SEEDS])
    assert not any(r["early"] for r in rows)
    assert all(math.isfinite(r["latency_s"]) for r in rows), rows
    assert max(r["ins_error_deg"] for r in rows) < 4.0, rows


def test_no_false_alarm_on_fault_free_flights(acc):
    rows = [acc.false_alarms("calm", s, acc.CALM_S) for s in CALM_SEEDS] + [acc.false_alarms("hard", s) for s in SEEDS]
    assert sum(r["hours"] for r in rows) > 3.0
    assert sum(r["ins_declared"] for r in rows) == 0, [r for r in rows if r["ins_declared"]]
    assert sum(r["false"] for r in rows) == 0, [r for r in rows if r["false"]]


@pytest.mark.parametrize("kind", ["hardover", "drift_slow"])
def test_gyro_channel_failure_isolated_and_estimate_inside_targets(acc, kind):
    rows = [acc.gyro_fault(s, kind) for s in SEEDS]
    assert all(r["wrong_exclusions"] == 0 for r in rows), rows
    assert max(r["latency_s"] for r in rows) <= 1.0, rows
    for r in rows:
        for key, target in (("calm.max.roll", 1.5), ("calm.max.pitch", 1.0), ("hard.max.roll", 6.0),
                            ("hard.max.pitch", 3.0), ("hard.max.rotation_vertical", 6.0)):
            clean = r["clean." + key]
            if math.isnan(r[key]) and math.isnan(clean):
                continue
            assert r[key] <= _limit(target, clean), (r["seed"], key, r[key], clean)


@pytest.mark.parametrize("kind", ["mag_stuck", "mag_spikes", "mag_disturbance"])
def test_magnetic_detector_fault_rejected_and_flagged(acc, kind):
    rows = [acc.sensor_fault(s, kind) for s in CALM_SEEDS]
    for r in rows:  # on every seed: the faulty samples are flagged and never used
        assert r["flagged_fraction"] >= 0.9, r
        assert r["detected_s"] <= {"mag_stuck": 2.0, "mag_spikes": 5.0, "mag_disturbance": 0.5}[kind], r


def test_magnetic_disturbance_coasted_through(acc):
    """A 3000 nT disturbance along body x for 60 s (an electrical load switched on, say),
    with the per-sample magnetic gate (``Settings(mag_gate="per-sample")``): the innovation
    steps, the gate holds the samples out until it steps back, the heading coasts on the
    gyros. The default gate lets it pull the SAHRS 10-22 deg off (docs/monitor.md).
    Measured: 0.25-3.03 deg on 14 seeds, against 0.28-2.87 with the detector stuck for the
    same minute."""
    stuck = {r["seed"]: r for r in (acc.sensor_fault(s, "mag_stuck") for s in CALM_SEEDS)}
    for r in _healthy([acc.sensor_fault(s, "mag_disturbance") for s in CALM_SEEDS]):
        # as good as losing the detector for the same minute (the best any estimator can
        # do without it): within 3 deg, or within 0.25 deg of the stuck detector's figure
        assert r["during.max.heading"] <= _limit(3.0, stuck[r["seed"]]["during.max.heading"]), r
        assert r["after.inside_calm"], r


def test_magnetic_spikes_heading_kept(acc):
    for r in _healthy([acc.sensor_fault(s, "mag_spikes") for s in CALM_SEEDS]):
        assert r["during.max.heading"] <= 3.0, r
        assert r["after.inside_calm"], r


def test_magnetic_stuck_heading_kept(acc):
    """Without magnetic samples for 60 s the heading drifts with the z-gyro bias error: this
    figure measures the estimator as much as the monitor (earlier estimator versions
    missed it by 0.2-0.6 deg on 1-3 of 13 seeds)."""
    for r in _healthy([acc.sensor_fault(s, "mag_stuck") for s in CALM_SEEDS]):
        assert r["during.max.heading"] <= 3.0, r
        assert r["after.inside_calm"], r


@pytest.mark.parametrize("kind", ["pitot_blocked", "alpha_stuck"])
def test_air_data_lost_detected_and_pitch_kept(acc, kind):
    rows = [acc.sensor_fault(s, kind) for s in CALM_SEEDS]
    for r in rows:
        assert r["detected_s"] <= 2.0 and r["flagged_fraction"] >= 0.9, r
    for r in _healthy(rows):
        assert r["during.max.pitch"] <= 3.0, r


@pytest.mark.parametrize("kind", ["pitot_drift", "mag_disturbance"])
def test_slow_sensor_fault_never_fails_the_healthy_ins(acc, kind):
    """A drifting pitot or a magnetic disturbance slow enough for the estimator's default
    gates (the health layer's consistency checks hold them out): the monitor must never
    blame the healthy INS."""
    rows = [acc.slow_sensor_fault(s, kind) for s in SEEDS]
    assert sum(r["ins_declared"] for r in rows) == 0, [r for r in rows if r["ins_declared"]]


@pytest.mark.parametrize("name", ["arduplane-testlog2.mat", "px4-fixedwing-2014"])
def test_real_flights_never_fail_the_autopilot_attitude(flightlogs, name):
    """Real recorded flights (docs/real-flights.md), the autopilot's attitude standing in
    for the INS: whatever the SAHRS's accuracy on these small aircraft (no alpha, noisy
    magnetometers), the healthy reference must never be declared failed."""
    from sahrs.io.logs import read_log
    from sahrs.monitor import run_monitoring

    rec = read_log(flightlogs / name)
    assert rec.ins is not None
    res = run_monitoring(rec.sensors, rec.ins)
    assert not res.ins.ins_failed.any(), [e.describe() for e in res.ins.events][:5]
    assert all(e.distrust.name == "SAHRS" for e in res.ins.alarms)
