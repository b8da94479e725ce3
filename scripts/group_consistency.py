"""Consistency between groups on the bench: a drifting pitot and a magnetic disturbance.

    nice -n 10 python scripts/group_consistency.py            # 10 calm seeds per fault
    nice -n 10 python scripts/group_consistency.py --false    # also calm/hard/mixed fault-free

For each calm seed (7 min, three gyro channels) a fault of 60 s at 180 + 3 seed s, as
sahrs.evaluation.monitor_acceptance.slow_sensor_fault injects it: pitot drifting -1 m/s
per s, or 3000 nT along body x. Printed per seed: time from the fault's start to the
first flagged sample (spike or inconsistent), samples flagged outside the fault, and
the SAHRS's max roll / pitch / heading error over the fault and the 60 s after, with
the consistency checks off ("before") and on ("after"). With --false: the inconsistent
events on the fault-free acceptance flights (calm 0-13, hard 0-9, mixed 100-109).
"""

import argparse
import math

import numpy as np

from sahrs.bench.faults import Fault, apply_faults
from sahrs.bench.simulate import simulate
from sahrs.estimator import run_batch
from sahrs.evaluation.evaluate import evaluate
from sahrs.monitor import HealthFlag, MonitorSettings, SensorHealthSettings, clean_sensors

DEG = math.pi / 180.0
OFF = MonitorSettings(health=SensorHealthSettings(mag_hold_nT=0.0, tas_consistency_m_s=0.0))


def fault_row(kind, seed):
    rec = simulate("calm", seed, duration_s=420.0, sensors="triplex")
    t_f = 180.0 + 3.0 * seed
    fault = {"pitot_drift": Fault("pitot_blocked", t_f, 60.0, size=-1.0),
             "mag_disturbance": Fault("mag_disturbance", t_f, 60.0, axis="x", size=3000.0)}[kind]
    faulty = apply_faults(rec, [fault])
    sensor = "tas" if kind == "pitot_drift" else "mag"
    row = f"{kind:16s} seed {seed:2d}"
    for name, st in (("before", OFF), ("after", MonitorSettings())):
        sens, _, h = clean_sensors(faulty.sensors, st)
        t = sens.time_s
        fl = h.flagged(sensor, HealthFlag.INCONSISTENT) | h.flagged(sensor, HealthFlag.SPIKE)
        det = t[fl & (t >= t_f) & (t < t_f + 60.0)]
        outside = int((fl & ~((t >= t_f) & (t <= t_f + 62.0))).sum())
        s = evaluate(run_batch(sens), rec).series
        w = (s.time_s >= t_f) & (s.time_s <= t_f + 120.0)
        mx = [float(np.nanmax(np.abs(s.error[k][w]))) / DEG for k in ("roll", "pitch", "heading")]
        when = f"{det[0] - t_f:5.1f} s" if det.size else "  none "
        row += f" | {name}: flagged after {when}, outside {outside:4d}, max r/p/h {mx[0]:5.2f} {mx[1]:5.2f} {mx[2]:5.2f}"
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--false", action="store_true", help="also the fault-free acceptance flights")
    args = ap.parse_args()
    for kind in ("pitot_drift", "mag_disturbance"):
        for seed in range(args.seeds):
            print(fault_row(kind, seed), flush=True)
    if args.false:
        flights = ([("calm", s, 420.0) for s in range(14)] + [("hard", s, None) for s in range(10)]
                   + [("mixed", s, None) for s in range(100, 110)])
        total = hours = 0.0
        for sc, seed, d in flights:
            rec = simulate(sc, seed, duration_s=d, sensors="triplex")
            _, _, h = clean_sensors(rec.sensors)
            ev = [e for e in h.events if e.kind == "inconsistent"]
            total += len(ev)
            hours += (rec.sensors.time_s[-1] - rec.sensors.time_s[0]) / 3600.0
            print(f"{sc} seed {seed}: {len(ev)} inconsistent event(s)", *[e.describe() for e in ev], flush=True)
        print(f"fault-free: {len(flights)} flights, {hours:.2f} h, {int(total)} inconsistent event(s)")


if __name__ == "__main__":
    main()
