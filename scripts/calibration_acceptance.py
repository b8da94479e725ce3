"""Full acceptance run of the magnetic detector calibration (issue 5), all figures.

    python scripts/calibration_acceptance.py [--seeds 10]

For each seed: a 20-minute JSBSim calm flight with the ``uncalibrated`` detector
(one installation per seed, ``unit_seed = 1000 + seed``) is calibrated in flight; a
second calm flight (seed + 500) is run through the estimator with the stored
calibration; a ground swing (kinematic ``ground-swing`` scenario) is calibrated with
4 and 9 degrees of freedom and the second flight run as a first flight with it.
Also: a standard ellipsoid fit on the first flight's readings (for comparison), and
the refusal of a 3-minute flight, of the first flight with the INS invalid half the
time and with a stuck detector. docs/calibration.md quotes the output.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from sahrs.bench import simulate
from sahrs.bench.faults import apply_faults
from sahrs.bench.sensors import SensorConfig
from sahrs.calibration import (
    Calibration,
    CalibrationSettings,
    GroundSettings,
    calibrate_inflight,
    ellipsoid_fit,
    ground_calibrate,
)
from sahrs.errors import CalibrationError
from sahrs.estimator import run_batch
from sahrs.rotation import wrap_pi


def config(seed):
    base = SensorConfig.preset("uncalibrated")
    return dataclasses.replace(base, mag=dataclasses.replace(base.mag, unit_seed=1000 + seed))


def rms_norm(e):
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def heading_rms_deg(rec, cal, start_s=120.0):
    est = run_batch(rec.sensors, cal)
    m = rec.sensors.time_s >= rec.sensors.time_s[0] + start_s
    return float(np.degrees(np.sqrt(np.nanmean(wrap_pi(est.heading - rec.truth.heading)[m] ** 2))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    t0 = time.time()
    print("seed | before  cal-err  vs-true  noise  max|z| rms-z  stored | sequential only: cal-err vs-true | "
          "ellipsoid(sphere/full) vs-true | "
          "next-flight hdg (true cal) | ground 4dof: after  1st-flight hdg | 9dof: after  1st-flight hdg | uncal hdg")
    rows = []
    Z = []
    for seed in range(args.seeds):
        a = simulate("calm", seed, duration_s=1200.0, sensors=config(seed))
        b = simulate("calm", seed + 500, duration_s=1200.0, sensors=config(seed))
        g = simulate("ground-swing", seed, sensors=config(seed))
        r = calibrate_inflight(a)
        p = np.array(a.meta["true_calibration"])
        mag = a.sensors.mag_b_nT
        ok = np.all(np.isfinite(mag), axis=1)
        tb = a.truth.field_b_nT[ok]
        cal_b = r.calibration.apply(mag[ok])
        before = rms_norm(mag[ok] - tb)
        cal_err = rms_norm(cal_b - Calibration(p, np.eye(12)).apply(mag[ok]))
        total = rms_norm(cal_b - tb)
        zz = (r.calibration.params - p) / np.sqrt(np.diag(r.calibration.covariance))
        Z.append(zz)
        z = np.abs(zz).max()
        perfect = Calibration(p, np.eye(12)).apply(mag[ok])
        noise = rms_norm(perfect - tb)  # detector white noise: no calibration removes it
        # the sequential filter alone (Gauss-Markov anomaly states, no potential-field solve)
        seq = calibrate_inflight(a, settings=CalibrationSettings(potential_field=False)).calibration.apply(mag[ok])
        seq_err, seq_total = rms_norm(seq - perfect), rms_norm(seq - tb)
        fmag = float(np.median(np.linalg.norm(r.calibration.apply(mag[ok]), axis=1)))
        ell = []
        for shape in ("sphere", "full"):
            try:
                ell.append(f"{rms_norm(ellipsoid_fit(mag[ok], fmag, shape).apply(mag[ok]) - tb):6.0f}")
            except CalibrationError:
                ell.append("  fail")
        nxt = heading_rms_deg(b, r.next_calibration)
        nxt_true = heading_rms_deg(b, Calibration(p, r.calibration.covariance))
        g4 = ground_calibrate(g)
        g9 = ground_calibrate(g, GroundSettings(dof=9))
        h4 = heading_rms_deg(b, g4.calibration)
        h9 = heading_rms_deg(b, g9.calibration)
        h0 = heading_rms_deg(b, None)
        rows.append((before, cal_err, total, z, nxt, h4, h9, h0, nxt_true, noise, seq_err, seq_total))
        print(f"{seed:4d} | {before:6.0f} {cal_err:7.0f} {total:8.0f} {noise:6.0f} {z:7.2f} "
              f"{np.sqrt(np.mean(zz**2)):5.2f}  {str(r.stored):6} | {seq_err:7.0f} {seq_total:7.0f} | "
              f"{ell[0]} / {ell[1]}                  | {nxt:5.2f} ({nxt_true:4.2f}) | "
              f"{g4.residuals_after.rms_norm_nT:6.0f} {h4:10.2f}        | {g9.residuals_after.rms_norm_nT:6.0f} {h9:10.2f}"
              f"        | {h0:6.2f}", flush=True)
    R = np.array(rows)
    Z = np.array(Z)
    print(f"max over seeds: cal-err {R[:, 1].max():.0f} nT, vs-true {R[:, 2].max():.0f} nT "
          f"(<= 100 on {int(np.sum(R[:, 2] <= 100))}/{len(R)}; sequential filter alone: cal-err {R[:, 10].max():.0f}, "
          f"vs-true {R[:, 11].max():.0f}, <= 100 on {int(np.sum(R[:, 11] <= 100))}), "
          f"|z| {R[:, 3].max():.2f}, rms z over all parameters {np.sqrt(np.mean(Z**2)):.2f}, "
          f"next-flight heading {R[:, 4].max():.2f} deg (<= 1.0 on {int(np.sum(R[:, 4] <= 1.0))}/{len(R)}; "
          f"stored minus true-calibration heading rms at most {np.max(R[:, 4] - R[:, 8]):+.2f} deg), ground-4dof first flight {R[:, 5].max():.2f} deg "
          f"(median {np.median(R[:, 5]):.2f}, <= 3 on {int(np.sum(R[:, 5] <= 3.0))}/{len(R)}), ground-9dof {R[:, 6].max():.2f} deg (median {np.median(R[:, 6]):.2f})")
    seed = 1
    a = simulate("calm", seed, duration_s=1200.0, sensors=config(seed))
    short = simulate("calm", seed + 900, duration_s=180.0, sensors=config(seed))
    half = apply_faults(a, [{"kind": "ins_invalid", "start_s": t, "duration_s": 60.0} for t in range(30, 1200, 120)])
    stuck = apply_faults(a, [{"kind": "mag_stuck", "start_s": 400.0, "duration_s": 60.0}])
    jump = apply_faults(a, [{"kind": "mag_disturbance", "start_s": 600.0, "axis": "x", "size": 3000.0}])
    for name, rec in (("3-minute flight", short), ("INS invalid half the time", half), ("detector stuck 60 s", stuck),
                      ("detector step 3000 nT", jump)):
        res = calibrate_inflight(rec)
        print(f"{name}: stored={res.stored}; " + " | ".join(res.reasons))
    print(f"total {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
