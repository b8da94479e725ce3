#!/usr/bin/env python
"""Acceptance figures of the monitoring chain (issue 7) on simulated JSBSim flights.

For every seed: a fault-free flight is simulated (three redundant gyro channels), the
estimator and the monitor run once on it, then each fault is injected with
:func:`sahrs.bench.faults.apply_faults` and the chain is run again (the INS faults
need no new estimator run: the estimator never reads the INS). Prints one table row
per fault kind: detection latency and errors during the fault, mean and worst over
seeds, and PASS/FAIL against the targets.

    python scripts/monitor_acceptance.py                 # 10 seeds, as CI does (~2 min)
    python scripts/monitor_acceptance.py --hours 10      # plus >= 10 h fault-free (~5 min)

The scenarios are :mod:`sahrs.evaluation.monitor_acceptance`, what
``tests/acceptance/test_monitor_acceptance.py`` runs (on the same flights), so that the
test and the figures in the notes cannot drift apart.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from sahrs.evaluation.monitor_acceptance import (
    CALM_S,
    false_alarms,
    gyro_fault,
    ins_drift,
    ins_freeze,
    ins_step,
    sensor_fault,
    slow_sensor_fault,
)


# ---------------------------------------------------------------------------- reporting
def _fmt(rows, key, worst=max):
    vals = [r[key] for r in rows]
    return f"{np.mean(vals):7.2f} {worst(vals):7.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--hours", type=float, default=0.0,
                    help="also fly this many fault-free hours (calm, hard, mixed in thirds)")
    args = ap.parse_args(argv)
    seeds = range(args.seeds)
    t0 = time.time()
    ok = True

    def line(name, rows, key, limit, extra="", judged_only=True):
        nonlocal ok
        if judged_only and rows and "sahrs_ok" in rows[0]:
            bad = [r["seed"] for r in rows if not r["sahrs_ok"]]
            rows = [r for r in rows if r["sahrs_ok"]]
            extra += f" [{len(rows)} seeds" + (f"; excluded {bad}: fault-free SAHRS off its targets]" if bad else "]")
            ok &= len(rows) >= 10
        vals = [r[key] for r in rows]
        passed = max(vals) <= limit
        ok &= passed
        print(f"{name:38s} {np.mean(vals):8.2f} {max(vals):8.2f}   <= {limit:<6g} {'PASS' if passed else 'FAIL'} {extra}")

    print(f"{'figure (seeds in brackets)':38s} {'mean':>8s} {'worst':>8s}   limit")
    calm_seeds = range(args.seeds + 4)  # spare seeds for the INS faults (see sahrs_healthy)
    rows = [ins_step(s) for s in calm_seeds]
    line("INS step 3 deg: detection latency s", rows, "latency_s", 2.0,
         f"reasons {sorted({r['reason'] for r in rows})}")
    rows = [ins_freeze(s) for s in calm_seeds]
    line("INS freeze: s after a 3 deg change", rows, "latency_s", 5.0,
         f"reasons {sorted({r['reason'] for r in rows})}")
    rows = [ins_drift(s) for s in calm_seeds]
    line("INS drift 1 deg/min: latency s", rows, "latency_s", 240.0)
    line("INS drift: INS error at detection deg", rows, "ins_error_deg", 4.0)
    for kind in ("hardover", "drift_fast", "drift_slow"):
        rows = [gyro_fault(s, kind) for s in seeds]
        label = ("gyro drift_slow: isolated s after 7 deg/s" if kind == "drift_slow"
                 else f"gyro {kind}: isolation latency s")
        line(label, rows, "latency_s", 1.0,
             f"wrong exclusions {sum(r['wrong_exclusions'] for r in rows)}; after fault start: "
             f"mean {np.mean([r['after_start_s'] for r in rows]):.2f} worst {max(r['after_start_s'] for r in rows):.2f} s")
        for k, lim in (("calm.max.roll", 1.5), ("calm.max.pitch", 1.0), ("hard.max.roll", 6.0),
                       ("hard.max.pitch", 3.0)):
            clean_worst = max(r["clean." + k] for r in rows)
            line(f"  gyro {kind}: {k} deg", rows, k, lim, f"(fault-free worst {clean_worst:.2f})")
    by_kind = {}
    for kind in ("mag_stuck", "mag_spikes", "mag_disturbance", "pitot_blocked", "alpha_stuck"):
        rows = by_kind[kind] = [sensor_fault(s, kind) for s in calm_seeds]
        line(f"{kind}: detected after s", rows, "detected_s", 2.0 if kind != "mag_spikes" else 60.0,
             f"[all {len(rows)} seeds]", judged_only=False)
        print(f"{'  ' + kind + ': flagged fraction':38s} {np.mean([r['flagged_fraction'] for r in rows]):8.3f} "
              f"{min(r['flagged_fraction'] for r in rows):8.3f} (min)")
        if kind == "mag_disturbance":
            # held out, the heading coasts on the gyros: judged against the same minute
            # with the detector lost (stuck), which is the best any estimator can do
            for r, r_stuck in zip(rows, by_kind["mag_stuck"]):
                r["excess_over_stuck"] = r["during.max.heading"] - max(3.0 - 0.25, r_stuck["during.max.heading"])
            line(f"  {kind}: heading error during deg", rows, "during.max.heading", math.inf,
                 f"(fault-free worst {max(r['clean.during.max.heading'] for r in rows if r['sahrs_ok']):.2f}; "
                 "judged on the next line)")
            line(f"  {kind}: minus max(2.75, detector stuck)", rows, "excess_over_stuck", 0.25)
        elif kind.startswith("mag"):
            line(f"  {kind}: heading error during deg", rows, "during.max.heading", 3.0,
                 f"(fault-free worst {max(r['clean.during.max.heading'] for r in rows if r['sahrs_ok']):.2f})")
            judged = [r for r in rows if r["sahrs_ok"]]
            n_in = sum(r["after.inside_calm"] for r in judged)
            print(f"{'  ' + kind + ': inside calm maxima 60 s after':38s} {n_in}/{len(judged)} seeds")
            ok &= n_in == len(judged) and len(judged) >= 10
        else:
            line(f"  {kind}: pitch error during deg", rows, "during.max.pitch", 3.0,
                 f"(fault-free worst {max(r['clean.during.max.pitch'] for r in rows if r['sahrs_ok']):.2f})")

    for kind in ("pitot_drift", "mag_disturbance"):
        rows = [slow_sensor_fault(s, kind) for s in seeds]
        n_decl = sum(r["ins_declared"] for r in rows)
        ok &= n_decl == 0
        print(f"{kind + ' (default gates)':38s} SAHRS error up to {max(r['max_rotation_error_deg'] for r in rows):.1f} deg; "
              f"alarms {sum(r['alarms'] for r in rows)} (SAHRS blamed {sum(r['sahrs_blamed'] for r in rows)}), "
              f"healthy INS declared failed on {n_decl}/{len(rows)} seeds {'PASS' if n_decl == 0 else 'FAIL'}")

    fa = [false_alarms("calm", s, CALM_S) for s in calm_seeds] + [false_alarms("hard", s) for s in seeds]
    hours = args.hours
    if hours > 0:
        extra_h = max(0.0, hours - sum(r["hours"] for r in fa))
        k = 100
        while extra_h > 0:
            for sc, dur in (("calm", 600.0), ("hard", None), ("mixed", None)):
                r = false_alarms(sc, k, dur)
                fa.append(r)
                extra_h -= r["hours"]
                print(f"  ... {sc} seed {k}: {r['hours']:.2f} h, false {r['false']}, "
                      f"true SAHRS faults {r['true_sahrs']} ({time.time() - t0:.0f} s)", file=sys.stderr)
            k += 1
    total_h = sum(r["hours"] for r in fa)
    n_false = sum(r["false"] for r in fa)
    n_true = sum(r["true_sahrs"] for r in fa)
    n_ins = sum(r["ins_declared"] for r in fa)
    print(f"fault-free: {total_h:.2f} flight hours ({len(fa)} flights): false alarms {n_false}, "
          f"INS falsely declared failed {n_ins}, alarms on true SAHRS faults {n_true} "
          f"{'PASS' if n_false == 0 and n_ins == 0 else 'FAIL'}")
    ok &= n_false == 0 and n_ins == 0
    print(f"total {time.time() - t0:.0f} s; {'ALL PASS' if ok else 'SOME FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
