"""Speed of the JSBSim truth flights: simulated seconds per wall-clock second, per scenario.

Target (issue 3): >= 100x faster than real time on one core. Measured in CPU seconds of
this (single-threaded) process, so that other jobs on a shared machine do not distort
the figures. Printed per scenario at
the default 120 Hz integration and, as the peer measured in the same run, at 240 Hz
(substeps=8) and for JSBSim alone (the same F-16 trimmed and stepped with no autopilot
and no recording), so the overhead of the Python autopilot and recorder is visible.

Usage::

    python benchmarks/bench_jsbsim.py            # calm, hard, mixed (~20 s)
    python benchmarks/bench_jsbsim.py --all      # also long (60 min simulated)
"""

from __future__ import annotations

import argparse
import math
import time

import jsbsim

from sahrs.bench import jsbsim_flight as jf


def bare_jsbsim(duration_s: float, hz: float) -> float:
    """Wall time of JSBSim alone: trimmed F-16 stepped for ``duration_s`` at ``hz``."""
    with jf._SilentLogger(jsbsim):
        fdm = jf._load_f16(jsbsim, jsbsim.get_default_root_dir(), 1.0 / hz)
        jf._trim(fdm, math.radians(58.4), math.radians(15.6), 5000.0, 200.0, 0.0)
        n = int(duration_s * hz)
        t0 = time.process_time()
        for _ in range(n):
            fdm.run()
        return time.process_time() - t0


def timed(scenario: str, seed: int, substeps: int | None) -> tuple[float, float]:
    """(simulated s, CPU s of this process): CPU time, so other jobs on the machine do not count."""
    t0 = time.process_time()
    tr = jf.fly(scenario, seed, substeps=substeps)
    return float(tr.time_s[-1]), time.process_time() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all", action="store_true", help="include the 60-minute 'long' scenario")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scenarios = ["calm", "hard", "mixed"] + (["long"] if args.all else [])
    print(f"JSBSim {jsbsim.__version__}; simulated seconds per CPU second (one core); seed {args.seed}")
    print(f"{'scenario':10s} {'sim s':>8s} {'120 Hz x':>10s} {'240 Hz x':>10s}")
    for sc in scenarios:
        sim, wall = timed(sc, args.seed, None)
        sim2, wall2 = timed(sc, args.seed, 8)
        print(f"{sc:10s} {sim:8.0f} {sim / wall:10.0f} {sim2 / wall2:10.0f}")
    for hz in (120.0, 240.0):
        wall = bare_jsbsim(300.0, hz)
        print(f"peer: JSBSim alone (no autopilot, no recording) at {hz:.0f} Hz: {300.0 / wall:.0f}x real time")


if __name__ == "__main__":
    main()
