#!/usr/bin/env python
"""Read speed of the autopilot-log readers against the bare library parse, same run.

For each sample log (``../shared/logsamples``, or ``--logs DIR``) and the recorded
flights that have one of these formats, it times, best of ``--repeat`` runs:

* the bare library parse: ``pyulog.ULog(path)`` (every topic) for a ULog;
  ``pymavlink.DFReader.DFReader_binary(path)`` plus ``recv_msg()`` over every message
  for a DataFlash log;
* ``sahrs.io.logs.read_log(path)``: the same library asked only for the topics or
  messages the flight record needs, then the 30 Hz resampling.

and prints the ratio ``sahrs / library`` (below 1: faster than the library's own full
parse). Logs the reader refuses (no IMU, no GPS) are timed up to the refusal.

    python benchmarks/bench_logs.py [--logs DIR] [--repeat 3]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import time
from pathlib import Path

SHARED = Path(os.environ.get("SAHRS_SHARED", Path(__file__).resolve().parents[2] / "shared"))


def best(fn, repeat):
    t = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            fn()
        t = min(t, time.perf_counter() - t0)
    return t


def bare_ulog(path):
    from pyulog import ULog

    ULog(str(path))


def bare_dataflash(path):
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path))
    while r.recv_msg() is not None:
        pass


def ours(path):
    from sahrs.errors import InputError
    from sahrs.io.logs import read_log

    try:
        read_log(path)
    except InputError:
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--logs", type=Path, default=SHARED / "logsamples")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    from sahrs.io.logs import detect_format

    paths = sorted(p for p in args.logs.iterdir() if p.suffix.lower() in (".ulg", ".bin"))
    if not paths:
        print(f"bench_logs: no .ulg/.bin logs in {args.logs}")
        return 2
    ours(paths[0])  # imports and first-call costs out of the timings
    print(f"{'log':44s} {'MB':>5s} {'library s':>10s} {'sahrs s':>8s} {'ratio':>6s}")
    for p in paths:
        fmt = detect_format(p)
        bare = bare_ulog if fmt == "ulog" else bare_dataflash
        t_lib = best(lambda: bare(p), args.repeat)
        t_ours = best(lambda: ours(p), args.repeat)
        print(f"{p.name:44s} {p.stat().st_size / 1e6:5.2f} {t_lib:10.3f} {t_ours:8.3f} {t_ours / t_lib:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
