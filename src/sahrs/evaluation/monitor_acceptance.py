"""Acceptance scenarios of the monitoring chain on simulated JSBSim flights.

For every seed: a fault-free flight is simulated (three redundant gyro channels), the
estimator and the monitor run once on it, then each fault is injected with
:func:`sahrs.bench.faults.apply_faults` and the chain is run again (the INS faults need
no new estimator run: the estimator never reads the INS). Each scenario function returns
one row (detection latency, errors during the fault); ``scripts/monitor_acceptance.py``
prints the table of them and ``tests/acceptance/test_monitor_acceptance.py`` judges them,
on the same (memoized) flights.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from sahrs.bench.faults import Fault, apply_faults
from sahrs.estimator import Settings
from sahrs.evaluation.evaluate import evaluate
from sahrs.evaluation.requirements import calm_maxima_deg
from sahrs.monitor import Distrust, HealthFlag, run_monitoring
from sahrs.rotation import dcm_from_euler, rotation_angle

DEG = math.pi / 180.0
CALM_S = 420.0  # calm flights: fault at 150-250 s, 60 s recovery, calm targets after
HARD_TARGET = {"roll": 6.0, "pitch": 3.0, "rotation_vertical": 6.0}


@functools.lru_cache(maxsize=None)
def flight(scenario: str, seed: int, duration_s: float | None = None):
    """A simulated flight with three gyro channels (memoized)."""
    from sahrs.bench.simulate import simulate

    return simulate(scenario, seed, duration_s=duration_s, sensors="triplex")


@functools.lru_cache(maxsize=None)
def clean_run(scenario: str, seed: int, duration_s: float | None = None):
    rec = flight(scenario, seed, duration_s)
    return run_monitoring(rec.sensors, rec.ins)


def _errors(est, rec):
    """Evaluation of ``est`` against the truth (figures and per-frame series)."""
    return evaluate(est, rec, skip_s=120.0)


def sahrs_healthy(scenario, seed, duration_s, t0, t1) -> bool:
    """The fault-free SAHRS is inside the calm roll and pitch maxima (issue 4) over [t0, t1].

    The INS faults are judged on seeds where this holds: against a SAHRS that misses
    its own targets, no monitor can tell a healthy INS from a faulty one.
    """
    rec = flight(scenario, seed, duration_s)
    ev = _errors(clean_run(scenario, seed, duration_s).estimates, rec)
    s = ev.series
    w = (s.time_s >= t0) & (s.time_s <= t1)
    nv = w & ~s.vertical
    calm = calm_maxima_deg(ev.heading_scale)
    return bool(np.all(np.abs(s.error["roll"][nv]) <= calm["roll"] * DEG)
                and np.all(np.abs(s.error["pitch"][w]) <= calm["pitch"] * DEG))


def _first_alarm(res, after_s=-math.inf):
    for e in res.ins.events:
        if e.kind == "alarm" and e.time_s >= after_s:
            return e
    return None


# ----------------------------------------------------------------------------- INS faults
def ins_step(seed: int) -> dict:
    rec = flight("calm", seed, CALM_S)
    clean = clean_run("calm", seed, CALM_S)
    t_f = 200.0 + 7.0 * seed
    axis = "roll" if seed % 2 == 0 else "pitch"
    size = 3.0 if seed % 4 < 2 else -3.0
    faulty = apply_faults(rec, [Fault("ins_step", t_f, size=size, axis=axis)])
    res = run_monitoring(faulty.sensors, faulty.ins, estimates=clean.estimates)
    a = _first_alarm(res)
    ok = a is not None and a.time_s >= t_f and a.distrust == Distrust.INS
    return {"seed": seed, "latency_s": (a.time_s - t_f) if ok else math.inf,
            "reason": a.reason.name if a else "none", "early": a is not None and a.time_s < t_f,
            "sahrs_ok": sahrs_healthy("calm", seed, CALM_S, t_f - 30.0, t_f + 10.0)}


def _freeze_start(rec, seed):
    """A freeze time after which the true attitude changes by > 3 deg within 60 s."""
    tr = rec.truth
    t = rec.sensors.time_s
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    for t_f in np.arange(150.0 + 9.0 * seed, t[-1] - 80.0, 5.0):
        i0 = np.searchsorted(t, t_f)
        w = (t >= t_f) & (t <= t_f + 60.0)
        moved = rotation_angle(C[i0], C[w]) > 3.0 * DEG
        if moved.any():
            return t_f, float(t[w][np.argmax(moved)])
    raise RuntimeError("no attitude change in this flight")


def ins_freeze(seed: int) -> dict:
    rec = flight("calm", seed, CALM_S)
    clean = clean_run("calm", seed, CALM_S)
    t_f, t_moved = _freeze_start(rec, seed)
    faulty = apply_faults(rec, [Fault("ins_freeze", t_f)])
    res = run_monitoring(faulty.sensors, faulty.ins, estimates=clean.estimates)
    a = _first_alarm(res)
    ok = a is not None and a.time_s >= t_f and a.distrust == Distrust.INS
    return {"seed": seed, "latency_s": (a.time_s - t_moved) if ok else math.inf,
            "reason": a.reason.name if a else "none", "early": a is not None and a.time_s < t_f,
            "sahrs_ok": sahrs_healthy("calm", seed, CALM_S, t_f - 30.0, t_moved + 10.0)}


def ins_drift(seed: int) -> dict:
    rec = flight("calm", seed, CALM_S)
    clean = clean_run("calm", seed, CALM_S)
    t_f = 150.0 + 5.0 * seed
    axis = "pitch" if seed % 2 == 0 else "roll"
    rate = 1.0 if seed % 4 < 2 else -1.0
    faulty = apply_faults(rec, [Fault("ins_drift", t_f, size=rate, axis=axis)])
    res = run_monitoring(faulty.sensors, faulty.ins, estimates=clean.estimates)
    a = _first_alarm(res)
    ok = a is not None and a.time_s >= t_f and a.distrust == Distrust.INS
    if ok:
        i = np.searchsorted(rec.sensors.time_s, a.time_s)
        err = abs(getattr(faulty.ins, axis)[i] - getattr(rec.truth, axis)[i]) / DEG
    else:
        err = math.inf
    return {"seed": seed, "latency_s": (a.time_s - t_f) if ok else math.inf, "ins_error_deg": err,
            "reason": a.reason.name if a else "none", "early": a is not None and a.time_s < t_f,
            "sahrs_ok": sahrs_healthy("calm", seed, CALM_S, t_f - 30.0, t_f + 240.0)}


# ------------------------------------------------------------------------ false alarms
def false_alarms(scenario: str, seed: int, duration_s: float | None = None) -> dict:
    """Alarms on a fault-free flight, split into false ones and true SAHRS faults.

    An alarm that declares the INS failed is always false here (the INS is healthy).
    An alarm that distrusts the SAHRS is a true detection when the SAHRS error then
    exceeds the estimator's own targets (calm maxima in calm flight, hard maxima in
    hard maneuvering), else false.
    """
    rec = flight(scenario, seed, duration_s)
    res = clean_run(scenario, seed, duration_s)
    ev = _errors(res.estimates, rec)
    s = ev.series
    calm_max = calm_maxima_deg(ev.heading_scale)
    n_false = n_true = n_ins = 0
    for e in res.ins.events:
        if e.kind == "ins_failed":
            n_ins += 1
        if e.kind != "alarm":
            continue
        if e.distrust == Distrust.INS:
            n_false += 1
            continue
        w = (s.time_s >= e.time_s - 5.0) & (s.time_s <= e.time_s)
        rot = np.nanmax(s.error["rotation"][w]) / DEG
        hard = (s.segment[w] == "hard").any()
        lim = HARD_TARGET["roll"] if hard else max(calm_max.values())
        if rot > lim or abs(np.nanmax(np.abs(s.error["pitch"][w]))) / DEG > (
                HARD_TARGET["pitch"] if hard else calm_max["pitch"]):
            n_true += 1
        else:
            n_false += 1
    return {"scenario": scenario, "seed": seed, "hours": float(rec.sensors.time_s[-1] - rec.sensors.time_s[0]) / 3600,
            "false": n_false, "ins_declared": n_ins, "true_sahrs": n_true}


# --------------------------------------------------------------------------- gyro faults
def gyro_fault(seed: int, kind: str) -> dict:
    """One channel hard-over (+20 deg/s) or drifting on a hard flight."""
    rec = flight("hard", seed)
    clean = clean_run("hard", seed)
    channel = seed % 3 + 1
    axis = "xyz"[seed % 3]
    t_f = 130.0 + 15.0 * seed
    if kind == "hardover":
        f = Fault("gyro_hardover", t_f, channel=channel, axis=axis, size=20.0)
        t_ref = t_f
    elif kind == "drift_fast":
        f = Fault("gyro_drift", t_f, channel=channel, axis=axis, size=10.0)
        t_ref = t_f
    else:  # slow drift, 0.5 deg/s per s: latency counted from when the drift reaches
        # 7 deg/s, the largest error that can hide under the voter's bound (3 deg/s)
        # plus the largest learnt channel offset (4 deg/s)
        f = Fault("gyro_drift", t_f, channel=channel, axis=axis, size=0.5)
        t_ref = t_f + 7.0 / 0.5
    faulty = apply_faults(rec, [f])
    res = run_monitoring(faulty.sensors, faulty.ins)
    ex = [e for e in res.vote.events if e.kind == "excluded"]
    right = bool(ex) and ex[0].channel == channel - 1 and ex[0].time_s >= t_f
    latency = (ex[0].time_s - t_ref) if right else math.inf
    ev_f = _errors(res.estimates, rec).figures()
    ev_c = _errors(clean.estimates, rec).figures()
    keys = ("calm.max.roll", "calm.max.pitch", "calm.max.heading", "hard.max.roll", "hard.max.pitch",
            "hard.max.rotation_vertical")
    return {"seed": seed, "kind": kind, "latency_s": latency, "after_start_s": (ex[0].time_s - t_f) if right else math.inf,
            "wrong_exclusions": len(ex) - (1 if right else 0),
            **{k: ev_f[k] for k in keys}, **{"clean." + k: ev_c[k] for k in keys}}


# ------------------------------------------------------------------------ sensor faults
def sensor_fault(seed: int, kind: str) -> dict:
    """Magnetic detector stuck/spiking/disturbed (3000 nT along body x), or air data lost
    (pitot blocked, vane stuck), 60 s."""
    rec = flight("calm", seed, CALM_S)
    t_f = 180.0 + 3.0 * seed
    t_e = t_f + 60.0
    fault = {
        "mag_stuck": Fault("mag_stuck", t_f, 60.0),
        "mag_spikes": Fault("mag_spikes", t_f, 60.0, size=10000.0, rate_hz=2.0, seed=seed),
        "mag_disturbance": Fault("mag_disturbance", t_f, 60.0, axis="x", size=3000.0),
        "pitot_blocked": Fault("pitot_blocked", t_f, 60.0),
        "alpha_stuck": Fault("alpha_stuck", t_f, 60.0),
    }[kind]
    faulty = apply_faults(rec, [fault])
    # the disturbance is judged with the per-sample magnetic gate (docs/estimator.md
    # section 4); the default gate lets it through (slow_sensor_fault)
    est_settings = Settings(mag_gate="per-sample") if kind == "mag_disturbance" else None
    res = run_monitoring(faulty.sensors, faulty.ins, estimator_settings=est_settings)
    ev = _errors(res.estimates, rec)
    s = ev.series
    sc = _errors(clean_run("calm", seed, CALM_S).estimates, rec).series
    t = s.time_s
    during = (t >= t_f) & (t < t_e)
    after = t >= t_e + 60.0
    h = res.health
    out = {"seed": seed, "kind": kind}
    sensor = {"mag_stuck": "mag", "mag_spikes": "mag", "mag_disturbance": "mag", "pitot_blocked": "tas",
              "alpha_stuck": "alpha"}[kind]
    raw = {"mag": faulty.sensors.mag_b_nT, "tas": faulty.sensors.tas_m_s, "alpha": faulty.sensors.alpha}[sensor]
    has = np.isfinite(raw).all(axis=1) if raw.ndim == 2 else np.isfinite(raw)
    mag_status = res.estimates.status[:, 0]
    if kind == "mag_spikes":
        hit = during & has & (np.linalg.norm(faulty.sensors.mag_b_nT - rec.sensors.mag_b_nT, axis=1) > 1.0)
        rejected = h.flagged("mag") | np.isin(mag_status, (3, 4, 5))
        out["flagged_fraction"] = float(rejected[hit].mean()) if hit.any() else math.nan
        out["detected_s"] = float(t[hit & rejected][0] - t_f) if (hit & rejected).any() else math.inf
    elif kind == "mag_disturbance":
        # the health layer's jump test, then the estimator's gate (a step of the
        # innovation: coasted through on the gyros)
        k = during & has
        rejected = h.flagged("mag") | np.isin(mag_status, (3, 4, 5))
        out["flagged_fraction"] = float(rejected[k].mean()) if k.any() else math.nan
        out["detected_s"] = float(t[k & rejected][0] - t_f) if (k & rejected).any() else math.inf
    else:
        flag = h.flagged(sensor, HealthFlag.STUCK)
        k = during & has
        out["flagged_fraction"] = float(flag[k].mean()) if k.any() else math.nan
        out["detected_s"] = float(t[k & flag][0] - t_f) if (k & flag).any() else math.inf
    nv = ~s.vertical
    calm = calm_maxima_deg(ev.heading_scale)
    # judged where the fault-free SAHRS is inside its calm targets through the fault
    # window and after it (else the figure measures the estimator, not the fault)
    w = (t >= t_f - 30.0) & (t <= t[-1])
    out["sahrs_ok"] = bool(np.all(np.abs(sc.error["roll"][w & nv]) <= calm["roll"] * DEG)
                           and np.all(np.abs(sc.error["pitch"][w]) <= calm["pitch"] * DEG)
                           and np.all(np.abs(sc.error["heading"][w & nv]) <= calm["heading"] * DEG))
    for prefix, ser in (("", s), ("clean.", sc)):
        e = ser.error
        out[prefix + "during.max.heading"] = float(np.nanmax(np.abs(e["heading"][during & nv]))) / DEG
        out[prefix + "during.max.pitch"] = float(np.nanmax(np.abs(e["pitch"][during]))) / DEG
        out[prefix + "during.max.roll"] = float(np.nanmax(np.abs(e["roll"][during & nv]))) / DEG
        out[prefix + "after.max.roll"] = float(np.nanmax(np.abs(e["roll"][after & nv]))) / DEG
        out[prefix + "after.max.pitch"] = float(np.nanmax(np.abs(e["pitch"][after]))) / DEG
        out[prefix + "after.max.heading"] = float(np.nanmax(np.abs(e["heading"][after & nv]))) / DEG
        out[prefix + "after.inside_calm"] = bool(
            out[prefix + "after.max.roll"] <= calm["roll"] and out[prefix + "after.max.pitch"] <= calm["pitch"]
            and out[prefix + "after.max.heading"] <= calm["heading"])
    return out


def slow_sensor_fault(seed: int, kind: str) -> dict:
    """Sensor faults the default chi-square gates do not catch (drifting pitot 1 m/s per s,
    3000 nT magnetic disturbance, 60 s): the SAHRS is pulled off; the monitor must not
    take the healthy INS for the failed source. (The per-sample magnetic gate holds the
    disturbance out: ``sensor_fault``.)"""
    rec = flight("calm", seed, CALM_S)
    t_f = 180.0 + 3.0 * seed
    fault = {"pitot_drift": Fault("pitot_blocked", t_f, 60.0, size=-1.0),
             "mag_disturbance": Fault("mag_disturbance", t_f, 60.0, axis="x", size=3000.0)}[kind]
    faulty = apply_faults(rec, [fault])
    res = run_monitoring(faulty.sensors, faulty.ins)
    alarms = [e for e in res.ins.events if e.kind == "alarm"]
    s = _errors(res.estimates, rec).series
    w = (s.time_s >= t_f) & (s.time_s <= t_f + 120.0)
    return {"seed": seed, "kind": kind, "alarms": len(alarms),
            "ins_declared": int(bool(res.ins.ins_failed.any())),
            "sahrs_blamed": sum(e.distrust == Distrust.SAHRS for e in alarms),
            "max_rotation_error_deg": float(np.nanmax(s.error["rotation"][w])) / DEG}
