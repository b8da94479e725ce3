"""Fly JSBSim ``long`` flights of several hours and print whether they stay in the envelope.

Usage::

    python scripts/jsbsim_endurance.py [--hours 6] [--seeds 1,2,3]

Per seed: completed or the error raised (the flight loop raises when the aircraft leaves
the safe envelope), when the fuel reserve was reached (``FUEL_RESERVE_LBS``; consumption
stops there), the achieved altitude, airspeed, bank and pitch ranges, and the CPU time.
The figures are in docs/bench-jsbsim.md ("Endurance").
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=6.0)
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds")
    ap.add_argument("--scenario", default="long")
    args = ap.parse_args(argv)
    from sahrs.bench import jsbsim_flight

    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    failed = 0
    print(f"JSBSim {args.scenario} flights of {args.hours:g} h; fuel reserve {jsbsim_flight.FUEL_RESERVE_LBS:g} lbs")
    print("| seed | result | fuel reserve reached at | alt m | tas m/s | max bank deg | pitch deg | CPU s |")
    print("|---|---|---|---|---|---|---|---|")
    for seed in seeds:
        t0 = time.process_time()
        try:
            tr = jsbsim_flight.fly(args.scenario, seed, duration_s=args.hours * 3600.0)
        except RuntimeError as exc:
            failed += 1
            print(f"| {seed} | FAILED: {exc} | | | | | | {time.process_time() - t0:.0f} |", flush=True)
            continue
        r = tr.meta["ranges"]["all"]
        frozen = tr.meta.get("fuel_frozen_s")
        frozen_s = "never" if frozen is None else f"{frozen / 60:.0f} min"
        print(
            f"| {seed} | {tr.meta['duration_s'] / 3600:.2f} h completed | {frozen_s} | "
            f"{r['alt_m'][0]:.0f}-{r['alt_m'][1]:.0f} | {r['tas_m_s'][0]:.0f}-{r['tas_m_s'][1]:.0f} | "
            f"{r['bank_deg']:.1f} | {r['pitch_deg'][0]:.1f}..{r['pitch_deg'][1]:.1f} | {time.process_time() - t0:.0f} |",
            flush=True,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
