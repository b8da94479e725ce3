"""Golden outputs of the estimator and the in-flight calibration, to check a refactor.

    python scripts/estimator_golden.py save [--dir /tmp/sahrs-golden]
    python scripts/estimator_golden.py compare [--dir /tmp/sahrs-golden]

``save`` simulates a few flights (JSBSim calm/hard/mixed, kinematic tour; cached in the
directory as pickles), runs the in-flight calibration on each and the estimator with and
without the calibration, with the default and the per-sample magnetic gate and with
instantaneous gyro sampling, and stores every output array. ``compare`` runs the same
again with the code as it is and prints, per case and field, the largest difference
(angles in deg); it exits 1 when an angle differs by more than 1e-9 deg or any other
output by more than 1e-9 relative, or a status or alignment flag changes. Nothing is
committed: the outputs live in the directory given (default /tmp/sahrs-golden).

Run both with numba caches that match the code (a new ``NUMBA_CACHE_DIR`` per source tree,
or ``find src -name '*.nb[ic]' -delete`` after an edit): a kernel whose own file did not
change keeps the machine code of the callees it was compiled with (docs/design.md), and a
comparison against such stale kernels shows differences, even NaN rows, that the code does
not have.
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
import sys
from pathlib import Path

import numpy as np

FLIGHTS = (("calm", 1, 360.0), ("hard", 2, None), ("mixed", 3, None), ("tour", 4, None))
ANGLES = {"roll", "pitch", "heading", "mag_heading", "roll_sigma", "pitch_sigma", "heading_sigma"}


def _record(directory: Path, scenario, seed, duration):
    path = directory / f"record-{scenario}-{seed}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    from sahrs.bench import simulate

    rec = simulate(scenario, seed, **({"duration_s": duration} if duration else {}))
    path.write_bytes(pickle.dumps(rec))
    return rec


def outputs(directory: Path) -> dict:
    from sahrs.calibration import calibrate_inflight
    from sahrs.estimator import Estimator, Settings, run_batch

    out = {}
    for scenario, seed, duration in FLIGHTS:
        rec = _record(directory, scenario, seed, duration)
        cal = calibrate_inflight(rec)
        key = f"{scenario}-{seed}"
        out[f"{key}/calibration"] = {
            "params": np.asarray(cal.calibration.params), "covariance": np.asarray(cal.calibration.covariance),
            "stored": np.array(bool(cal.stored)),
        }  # fmt: skip
        cases = {
            "default": (None, Settings()),
            "cal": (cal.calibration, Settings()),
            "cal-per-sample": (cal.calibration, Settings(mag_gate="per-sample")),
            "per-sample": (None, Settings(mag_gate="per-sample")),
            "instantaneous": (cal.calibration, Settings(gyro_sampling="instantaneous")),
        }
        for name, (c, s) in cases.items():
            est = run_batch(rec.sensors, c, s)
            out[f"{key}/{name}"] = {f.name: np.asarray(getattr(est, f.name)) for f in dataclasses.fields(est)}
        # streaming over the first 3000 frames, with the calibration and the per-sample gate
        s = Settings(mag_gate="per-sample")
        e = Estimator(s, cal.calibration)
        sen = rec.sensors
        rows = []
        for k in range(min(3000, len(sen))):
            fe = e.step(sen.time_s[k], sen.gyro_b[k], sen.mag_b_nT[k], sen.tas_m_s[k], sen.alpha[k], sen.beta[k],
                        sen.baro_alt_m[k], sen.baro_alt_rate_m_s[k], sen.load_factor_b[k], sen.lat[k], sen.lon[k],
                        sen.decimal_year[k])  # fmt: skip
            rows.append(np.r_[fe.roll, fe.pitch, fe.heading, fe.heading_sigma, fe.gyro_bias_b, fe.status, fe.nis])
        out[f"{key}/stream"] = {"rows": np.array(rows)}
    return out


def compare(old: dict, new: dict) -> bool:
    ok = True
    for case, fields in old.items():
        worst = []
        for name, a in fields.items():
            b = new[case][name]
            if a.shape != b.shape:
                print(f"{case} {name}: shape {a.shape} -> {b.shape}")
                ok = False
                continue
            if a.dtype.kind in "biu":
                d = int(np.sum(a != b))
                if d:
                    ok = False
                    worst.append(f"{name}: {d} differ")
                continue
            fa, fb = np.isfinite(a), np.isfinite(b)
            if not np.array_equal(fa, fb) or not np.array_equal(a[~fa], b[~fb], equal_nan=True):
                ok = False
                worst.append(f"{name}: finiteness differs")
                continue
            if not fa.any():
                continue
            d = np.abs(a[fa] - b[fb])
            if name in ANGLES:
                m = float(np.degrees(d.max()))
                bad = m > 1e-9
                unit = "deg"
            else:
                m = float((d / np.maximum(np.abs(a[fa]), 1e-12)).max()) if d.max() > 0 else 0.0
                bad = m > 1e-9
                unit = "rel"
            if m > 0:
                worst.append(f"{name}: {m:.3g} {unit}")
            ok &= not bad
        print(f"{case}: " + ("identical" if not worst else "; ".join(worst)))
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("save", "compare"))
    ap.add_argument("--dir", default="/tmp/sahrs-golden")
    args = ap.parse_args(argv)
    d = Path(args.dir)
    d.mkdir(parents=True, exist_ok=True)
    new = outputs(d)
    if args.what == "save":
        (d / "golden.pkl").write_bytes(pickle.dumps(new))
        print(f"saved {len(new)} cases to {d / 'golden.pkl'}")
        return 0
    old = pickle.loads((d / "golden.pkl").read_bytes())
    ok = compare(old, new)
    print("SAME" if ok else "DIFFERENT")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
