"""The gyro-bias memory on the DLR ATTAS maneuvers (docs/real-flights.md, "ATTAS: the gyro
biases and the gyro-bias memory").

Usage::

    python scripts/gyro_bias_memory.py [--logs /work/shared/flightlogs]

The six ATTAS files are maneuvers of one flight test, 25-90 s each, without a
magnetometer. Prints, as markdown:

1. the gyro biases each file's INS attitude implies (a diagnostic that uses the
   reference: the mean of the gyro rates less the body rates of the reference attitude's
   increments), to show that they are one set of biases;
2. the roll and pitch errors (rms / max, deg, from 10 s after the start as ``sahrs
   replay`` counts them) and the share of frames within 3 sigma: each file from a cold
   start (the default), and chained through the gyro-bias memory in the files' order and
   in the reverse order (each maneuver replayed with the memory the one before it wrote,
   ``sahrs replay --gyro-bias``; no INS data enter the estimator).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_LOGS = Path(os.environ.get("SAHRS_SHARED", REPO.parent / "shared")) / "flightlogs"
FILES = ("Ail1", "AilRud1", "AilRud2", "Elv1", "Elv2", "Rud1")
MAP = REPO / "docs" / "maps" / "dlr-attas.json"


def reference_bias_deg_s(record) -> np.ndarray:
    """Mean of (gyro - body rate of the reference attitude's increments), deg/s."""
    from sahrs.rotation import dcm_from_euler

    s, ins = record.sensors, record.ins
    C = np.array([dcm_from_euler(a, b, c) for a, b, c in zip(ins.roll, ins.pitch, ins.heading)])
    dC = np.einsum("nji,njk->nik", C[:-1], C[1:])  # C_k^T C_k+1 = I + [w dt]x
    w = np.stack([dC[:, 2, 1] - dC[:, 1, 2], dC[:, 0, 2] - dC[:, 2, 0], dC[:, 1, 0] - dC[:, 0, 1]], axis=1)
    w /= 2.0 * np.diff(s.time_s)[:, None]
    return np.degrees(np.mean(0.5 * (s.gyro_b[1:] + s.gyro_b[:-1]) - w, axis=0))


def _cell(result) -> str:
    from sahrs.evaluation.family import share_within

    counted = np.asarray(result.counted, dtype=bool)
    e = result.errors
    shares = [share_within(result.error_series[:, j], getattr(result.estimates, f"{a}_sigma"), counted)
              for j, a in enumerate(("roll", "pitch"))]
    return (f"{e['roll'].rms_deg:.2f} / {e['roll'].max_deg:.2f}, {e['pitch'].rms_deg:.2f} / {e['pitch'].max_deg:.2f}"
            f" ({100 * min(shares):.0f} %)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--logs", type=Path, default=DEFAULT_LOGS)
    args = ap.parse_args(argv)
    folder = args.logs / "dlr-attas"
    if not folder.is_dir():
        print(f"gyro_bias_memory: no ATTAS logs at {folder}", file=sys.stderr)
        return 2
    from sahrs.estimator import gyro_bias_memory
    from sahrs.evaluation.replay import replay
    from sahrs.io.logs import read_log

    records = {f: read_log(folder / f"fAttas{f}.mat", column_map=MAP) for f in FILES}
    print("| file | length s | gyro bias from the INS attitude x / y / z (deg/s, diagnostic) |")
    print("|---|---|---|")
    for f, rec in records.items():
        b = reference_bias_deg_s(rec)
        print(f"| {f} | {rec.sensors.time_s[-1] - rec.sensors.time_s[0]:.0f} | {' / '.join(f'{v:.3f}' for v in b)} |")
    print()
    runs = {"cold start": {f: replay(rec) for f, rec in records.items()}}
    for label, order in (("chained, file order", FILES), ("chained, reverse order", FILES[::-1])):
        memory, out = None, {}
        for f in order:
            out[f] = replay(records[f], gyro_bias=memory)
            memory = gyro_bias_memory(out[f].estimates)
        runs[label] = out
    print("roll rms / max, pitch rms / max (deg), and the smaller share of frames within 3 sigma (roll, pitch):")
    print()
    print("| file | " + " | ".join(runs) + " |")
    print("|---|" + "---|" * len(runs))
    for f in FILES:
        print(f"| {f} | " + " | ".join(_cell(r[f]) for r in runs.values()) + " |")
    for label in list(runs)[1:]:
        last = (FILES if "file order" in label else FILES[::-1])[-1]
        m = gyro_bias_memory(runs[label][last].estimates)
        print(f"\nmemory after the {label} ({last}): " + ", ".join(
            f"{a} {v:+.3f} +- {s:.3f}" for a, v, s in zip("xyz", np.degrees(m.bias_b), np.degrees(m.sigma_b)))
            + " deg/s")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
