#!/usr/bin/env python
"""Peak memory of ``sahrs run`` per row of the flight record, and a long record run.

Target (issue 16): peak resident memory <= 400 bytes per row above the interpreter's
base, and a 24-hour record (2.6 million rows at 30 Hz) runs. Kinematic ``tour``
flights (default sensors, INS and truth columns) of 1 minute (the base) and of
``--hours`` are simulated; each record is run by ``sahrs run`` in a new process that
reports its peak resident set (``VmHWM``, Linux). Bytes per row is the slope between the
1-minute and the long record (what grows with the flight), printed with the record's
own size on disk per row (the CSV: the peer every figure is a ratio to) and the wall
and CPU time of each run.

    python benchmarks/bench_memory.py [--hours 2 24] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

# The child's peak resident set is VmHWM of /proc/self/status: getrusage's ru_maxrss
# would carry over the peak of the (large) parent process it was forked from.
_CHILD = (
    "import sys, time\n"
    "from sahrs.cli.main import main\n"
    "w, c = time.perf_counter(), time.process_time()\n"
    "rc = main(['run', sys.argv[1], '--out', sys.argv[2], '--quiet'])\n"
    "w, c = time.perf_counter() - w, time.process_time() - c\n"
    "hwm = [ln.split()[1] for ln in open('/proc/self/status') if ln.startswith('VmHWM')][0]\n"
    "print(rc, hwm, w, c)\n"
)


def run(record: Path, out: Path):
    res = subprocess.run([sys.executable, "-c", _CHILD, str(record), str(out)], capture_output=True, text=True)
    fields = res.stdout.split()
    if res.returncode != 0 or not fields or fields[0] != "0":
        raise SystemExit(f"sahrs run failed on {record}:\n{res.stderr}")
    rc, rss_kb, wall, cpu = fields
    return int(rss_kb) * 1024, float(wall), float(cpu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, nargs="+", default=[2.0, 24.0], help="lengths of the long records")
    ap.add_argument("--keep", help="folder for the records (default: a temporary one, removed)")
    args = ap.parse_args(argv)

    from sahrs.bench.simulate import simulate
    from sahrs.io.record import write_record

    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_memory."))
    tmp.mkdir(parents=True, exist_ok=True)

    def record(hours):
        path = tmp / f"flight_{hours:g}h.csv"
        if not path.exists():
            write_record(path, simulate("tour", 1, duration_s=hours * 3600.0))
        return path, sum(1 for _ in open(path)) - 1

    minute, n0 = record(1.0 / 60.0)
    run(minute, tmp / "warm.csv")  # numba cache loaded once before the measured runs
    rss0, w0, c0 = run(minute, tmp / "est0.csv")
    print(f"sahrs run, peak resident memory (load average {os.getloadavg()[0]:.1f})")
    print(f"  base: 1-minute record ({n0} rows): {rss0 / 2**20:.0f} MB peak, {w0:.2f} s wall, {c0:.2f} s CPU")
    print("  record        rows   CSV B/row   peak MB  above base B/row  ratio to CSV   wall s   CPU s")
    for hours in args.hours:
        rec, n = record(hours)
        csv_per_row = rec.stat().st_size / n
        rss, wall, cpu = run(rec, tmp / f"est_{hours:g}h.csv")
        per_row = (rss - rss0) / (n - n0)
        print(f"  {hours:5g} h  {n:10d}  {csv_per_row:10.0f}  {rss / 2**20:8.0f}  {per_row:16.0f}  {per_row / csv_per_row:12.2f}"
              f"  {wall:7.1f} {cpu:7.1f}")
    print("target: <= 400 B/row above the base; every record runs")
    if not args.keep:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
