"""Sigmas with a whole sensor group removed: raw filter against sahrs.estimator.missing.

    nice -n 10 python scripts/missing_groups.py --seeds 1-3            # the tuning seeds
    nice -n 10 python scripts/missing_groups.py --seeds 4-6            # the check seeds

For each JSBSim calm flight (600 s, default sensors) and each group (magnetometer, air
data, position) removed from the sensors, prints per axis the share of the frames after
120 s with |error| <= 3 sigma, for the EKF's own sigma (``run_batch``) and the widened one
(``run_with_missing_groups``), the rms error and the median widened sigma (deg), as a
markdown table.
"""

import argparse

import numpy as np

from sahrs.bench.simulate import simulate
from sahrs.estimator import run_batch
from sahrs.estimator.missing import run_with_missing_groups, without_group

AXES = ("roll", "pitch", "heading")


def seeds(text):
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seeds, default=seeds("1-3"))
    p.add_argument("--scenario", default="calm")
    p.add_argument("--duration-s", type=float, default=600.0)
    args = p.parse_args()
    print("| flight | absent | roll within 3 sigma (%) raw -> widened | pitch | heading | rms roll / pitch / heading "
          "(deg) | median sigma roll / pitch / heading (deg) |")
    print("|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        rec = simulate(args.scenario, seed, duration_s=args.duration_s)
        for group in ("magnetometer", "air data", "position"):
            s = without_group(rec.sensors, group)
            raw = run_batch(s)
            est, _ = run_with_missing_groups(s)
            after = est.time_s > est.time_s[0] + 120.0
            shares, rms, med = [], [], []
            for axis in AXES:
                def error(x):
                    return np.abs((getattr(x, axis) - getattr(rec.truth, axis) + np.pi) % (2 * np.pi) - np.pi)

                e, e0 = error(est), error(raw)  # without a position the magnetometer is left out: other estimates
                m, m0 = after & np.isfinite(e), after & np.isfinite(e0)
                s0, s1 = getattr(raw, f"{axis}_sigma")[m0], getattr(est, f"{axis}_sigma")[m]
                shares.append(f"{100 * np.mean(e0[m0] <= 3 * s0):.1f} -> {100 * np.mean(e[m] <= 3 * s1):.1f}")
                rms.append(f"{np.degrees(np.sqrt(np.mean(e[m] ** 2))):.1f}")
                med.append(f"{np.degrees(np.median(s1)):.1f}")
            print(f"| {args.scenario} {seed} | {group} | " + " | ".join(shares) + f" | {' / '.join(rms)} | "
                  f"{' / '.join(med)} |", flush=True)


if __name__ == "__main__":
    main()
