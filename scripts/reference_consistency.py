"""How far each real log's reference attitude is from its own sensors (docs/real-flights.md,
"Why PX4 2014 misses its target").

Usage::

    python scripts/reference_consistency.py [--logs /work/shared/flightlogs]

For the UAV logs, in the air (TAS above 8 m/s, every 15th frame):

* the reference attitude propagated with the log's gyros for 1 s and 10 s against the
  reference then (rms roll / pitch / heading, deg): a reference that moves more than its
  gyros turn it carries errors of its own;
* the apparent angle of attack, reference pitch minus ``asin(hdot / TAS)`` (hdot from the
  baro altitude smoothed over 1 s), wings level (|roll| < 20 deg): what the alpha = 0
  assumption of the small-UAV profile puts into the pitch.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_LOGS = Path(os.environ.get("SAHRS_SHARED", REPO.parent / "shared")) / "flightlogs"
LOGS = (
    ("ArduPlane TestLog2", "arduplane-testlog2.mat", None),
    ("PX4 fixed-wing 2014", "px4-fixedwing-2014", None),
    ("MIT seaplane", "mit-seaway-flight3", REPO / "docs" / "maps" / "mit-seaway-flight3.json"),
)


def _filled(t, x):
    ok = np.isfinite(x)
    return np.interp(t, t[ok], x[ok])


def propagation_rms_deg(record, frames: int, air) -> np.ndarray:
    """rms (roll, pitch, heading) of the gyro-propagated reference against the reference
    ``frames`` later, from every 15th frame in ``air`` (|pitch| < 57 deg, reference valid)."""
    from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, euler_from_dcm

    s, ins = record.sensors, record.ins
    errs = []
    for k in air[::15]:
        if k + frames >= len(s) or not np.all(ins.valid[k:k + frames + 1]) or abs(ins.pitch[k]) > 1.0:
            continue
        C = dcm_from_euler(ins.roll[k], ins.pitch[k], ins.heading[k])
        for j in range(k + 1, k + frames + 1):
            C = C @ dcm_from_rotvec(s.gyro_b[j] * (s.time_s[j] - s.time_s[j - 1]))
        est = euler_from_dcm(C)
        ref = (ins.roll[k + frames], ins.pitch[k + frames], ins.heading[k + frames])
        errs.append([np.angle(np.exp(1j * (a - b))) for a, b in zip(est, ref)])
    return np.degrees(np.sqrt(np.mean(np.square(errs), axis=0)))


def apparent_alpha_deg(record, air) -> np.ndarray:
    """Reference pitch minus asin(hdot / TAS), wings level, at the frames in ``air``."""
    from scipy.ndimage import uniform_filter1d

    s, ins = record.sensors, record.ins
    t = s.time_s
    tas = _filled(t, s.tas_m_s)
    hdot = np.gradient(uniform_filter1d(_filled(t, s.baro_alt_m), 30), t)
    sel = air[(np.abs(ins.roll[air]) < np.radians(20)) & ins.valid[air] & (np.abs(ins.pitch[air]) < np.radians(40))]
    return np.degrees(ins.pitch[sel] - np.arcsin(np.clip(hdot[sel] / tas[sel], -1.0, 1.0)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--logs", type=Path, default=DEFAULT_LOGS)
    args = ap.parse_args(argv)
    if not args.logs.is_dir():
        print(f"reference_consistency: no flight logs at {args.logs}", file=sys.stderr)
        return 2
    from sahrs.io.logs import read_log

    print("| log | reference vs gyro propagation, 1 s: roll / pitch / heading rms | 10 s | apparent alpha median (p5-p95) |")
    print("|---|---|---|---|")
    for label, name, colmap in LOGS:
        rec = read_log(args.logs / name, column_map=colmap)
        air = np.flatnonzero(_filled(rec.sensors.time_s, rec.sensors.tas_m_s) > 8.0)
        one, ten = propagation_rms_deg(rec, 30, air), propagation_rms_deg(rec, 300, air)
        alpha = apparent_alpha_deg(rec, air)
        p5, p50, p95 = np.percentile(alpha, [5, 50, 95])
        print(f"| {label} | {' / '.join(f'{v:.1f}' for v in one)} | {' / '.join(f'{v:.1f}' for v in ten)} "
              f"| {p50:.1f} ({p5:.1f} to {p95:.1f}) |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
