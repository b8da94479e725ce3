"""Replay every real flight log and print the error tables of docs/real-flights.md.

Usage::

    python scripts/replay_all.py [--logs /work/shared/flightlogs] [--json out.json] [--plots DIR]

For each log it runs the configurations documented in docs/real-flights.md:

* ``profile chosen from the data``: what ``sahrs replay LOG`` does with no options (the
  airframe profile of :mod:`sahrs.evaluation.profiles`, its assumptions and settings);
* ``as recorded``: the fighter profile (the estimator's defaults), no substitutions;
* ``substitutes``: beta = 0 and (UAVs) alpha = 0 where the log records none, air data
  valid above 8 m/s (the UAVs' envelope; the fighter default is 30 m/s), with the air
  data at its own instants or held to every frame (as a 30 Hz bus delivers it);
* the held configuration with the raw magnetometer (``--mag-fit none``, robustness
  case) where the log has one.

It prints one markdown table per configuration (rms / max / p95 of |error| in deg,
|reference pitch| > 60 deg excluded) and the measurement usage, so that the figures in
the docs can be regenerated with one command.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

from sahrs.evaluation.profiles import PROFILES, profile_settings

DEFAULT_LOGS = Path(os.environ.get("SAHRS_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "flightlogs"

REPO = Path(__file__).resolve().parents[1]
LOGS = (
    ("arduplane-testlog2.mat", "ArduPlane TestLog2", None),
    ("px4-fixedwing-2014", "PX4 fixed-wing 2014", None),
    ("onspeed-vac-decel-run.csv", "OnSpeed decel run", None),
    ("mit-seaway-flight3", "MIT seaplane (column map)", REPO / "docs" / "maps" / "mit-seaway-flight3.json"),
    ("dlr-attas/fAttasAil1.mat", "ATTAS aileron (column map)", REPO / "docs" / "maps" / "dlr-attas.json"),
    ("dlr-attas/fAttasElv1.mat", "ATTAS elevator (column map)", REPO / "docs" / "maps" / "dlr-attas.json"),
    ("dlr-attas/fAttasRud1.mat", "ATTAS rudder (column map)", REPO / "docs" / "maps" / "dlr-attas.json"),
)

# the fighter profile with beta = 0 and alpha = 0 where not recorded, air data valid above 8 m/s
_FIGHTER = PROFILES["fighter"]
SUBSTITUTES = dict(profile=dataclasses.replace(_FIGHTER, assume_beta_zero=True, assume_alpha_zero=True),
                   settings=profile_settings(_FIGHTER).replace(tas_min_m_s=8.0))  # fmt: skip
HELD = dict(SUBSTITUTES, profile=dataclasses.replace(SUBSTITUTES["profile"], hold_air_data=True))

CONFIGS = (
    ("profile chosen from the data (no options)", dict(profile=None)),
    ("as recorded", dict(profile="fighter")),
    ("substitutes, air data at its own instants", dict(SUBSTITUTES)),
    ("substitutes, air data held (default substitute configuration)", dict(HELD)),
    ("substitutes, air data held, raw magnetometer", dict(HELD, mag_fit="none")),
    ("substitutes, air data held, in-flight start 40 s after the log start (PX4: after the launch)",
     dict(HELD, start_s=40.0), ("px4-fixedwing-2014",)),
)


def _fmt(x):
    return "n/a" if x is None else f"{x:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--logs", type=Path, default=DEFAULT_LOGS)
    ap.add_argument("--json", type=Path, default=None, help="write all results as JSON")
    ap.add_argument("--plots", type=Path, default=None, help="folder for one PNG per log and configuration")
    args = ap.parse_args(argv)
    if not args.logs.is_dir():
        print(f"replay_all: no flight logs at {args.logs}", file=sys.stderr)
        return 2

    from sahrs.evaluation.replay import plot_replay as _plot, replay
    from sahrs.io.logs import read_log

    results = {}
    for name, config, *only in CONFIGS:
        print(f"\n### {name}\n")
        print("| log | frames counted | roll rms | roll max | roll p95 | pitch rms | pitch max | pitch p95 "
              "| heading rms | heading max | heading p95 | mag used | pitch used | roll used | run s |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for fname, label, colmap in LOGS:
            if only and fname not in only[0]:
                continue
            if colmap is not None and config.get("profile", 0) is not None:
                continue  # the mapped tables: only the default configuration
            record = read_log(args.logs / fname, column_map=colmap)
            has_mag = record.meta.get("magnetometer") != "none"
            if config.get("mag_fit") == "none" and not has_mag:
                continue
            t0 = time.perf_counter()
            res = replay(record, **config)
            dt = time.perf_counter() - t0
            d = res.to_dict()
            results[f"{fname} | {name}"] = d
            e = res.errors
            cells = [f"{label} [{res.profile}]", f"{d['counted_frames']} / {d['frames']}"]
            for axis in ("roll", "pitch", "heading"):
                s = e[axis]
                cells += [_fmt(s.rms_deg if s else None), _fmt(s.max_deg if s else None), _fmt(s.p95_deg if s else None)]
            for group in ("mag", "pitch", "roll"):
                u = d["usage"][group]
                cells.append(str(u.get("used", 0)))
            cells.append(f"{dt:.1f}")
            print("| " + " | ".join(cells) + " |")
            if args.plots:
                args.plots.mkdir(parents=True, exist_ok=True)
                tag = "".join(c if c.isalnum() else "-" for c in name.split(" (")[0]).strip("-")
                tag = "-".join(filter(None, tag.split("-")))
                _plot(res, args.plots / f"{Path(fname).stem}-{tag}.png")
        print()
        for key, d in results.items():
            if key.endswith(f"| {name}"):
                print(f"- {key.split(' | ')[0]}: usage {d['usage']}; excluded {d['excluded']}; notes: {'; '.join(d['notes'])}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
