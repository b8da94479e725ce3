#!/usr/bin/env python
"""Peak memory of ``sahrs run`` per row of the flight record, and a long record run.

Target (issue 16): peak resident memory <= 400 bytes per row above the interpreter's
base, and a 24-hour record (2.6 million rows at 30 Hz) runs. A kinematic ``tour``
flight of ``--minutes`` is simulated once (default sensors, INS and truth columns) and
repeated, time shifted, into records of 1 minute (the base) and of ``--hours``; the
``ins_*`` columns are left out of the copies (``sahrs run`` never reads them, and the
record's check of the gyro against the INS attitude rate would see the jumps at the
joins). Each record is run by ``sahrs run`` in a new process that reports its peak
resident set (``VmHWM``, Linux). Bytes per row is the slope between the 1-minute and
the long record (what grows with the flight), printed with the record's own size on
disk per row (the CSV: the peer every figure is a ratio to) and the wall and CPU time
of each run. ``--stages`` runs the longest record once more and prints the peak
resident set between the entries and exits of the stages of ``sahrs run`` (the
functions of ``_STAGES``), to find the one that sets the peak.

    python benchmarks/bench_memory.py [--minutes 60] [--hours 2 24] [--keep DIR] [--stages]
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


_STAGES = (
    "sahrs.io.table:read_table", "sahrs.io.record:read_record", "sahrs.io.record:_check_values",
    "sahrs.io.plausibility:check_record", "sahrs.io.plausibility:_load_factor", "sahrs.io.plausibility.magnetometer:_mag_kinematics",
    "sahrs.io.plausibility.magnetometer:_dip", "sahrs.io.plausibility:_baro", "sahrs.evaluation.profiles:profile_for_record",
    "sahrs.monitor.pipeline:clean_sensors", "sahrs.monitor.pipeline:check_sensors", "sahrs.estimator.driver:_prepare",
    "sahrs.io.estimates:write_estimates_blocks",
)
"""module:function of the stages ``--stages`` reports (those missing in this version are skipped)."""

# The peak between two stage events: VmHWM, then reset to the current resident set
# (writing 5 to /proc/self/clear_refs, Linux).
_STAGES_CHILD = (
    "import functools, importlib, sys\n"
    "def status(key):\n"
    "    return [int(ln.split()[1]) // 1024 for ln in open('/proc/self/status') if ln.startswith(key)][0]\n"
    "def mark(label):\n"
    "    print(f'  {label:52s} {status(\"VmHWM\"):7d} {status(\"VmRSS\"):7d}')\n"
    "    open('/proc/self/clear_refs', 'w').write('5')\n"
    "def wrap(fn, name):\n"
    "    @functools.wraps(fn)\n"
    "    def w(*a, **k):\n"
    "        mark('> ' + name)\n"
    "        try:\n"
    "            return fn(*a, **k)\n"
    "        finally:\n"
    "            mark('< ' + name)\n"
    "    return w\n"
    "for target in sys.argv[3:]:\n"
    "    mod, name = target.split(':')\n"
    "    m = importlib.import_module(mod)\n"
    "    if hasattr(m, name):\n"
    "        setattr(m, name, wrap(getattr(m, name), target))\n"
    "from sahrs.cli.main import main\n"
    "print('  stage event (> entry, < exit)                         peak MB  now MB (peak: since the line above)')\n"
    "mark('start')\n"
    "rc = main(['run', sys.argv[1], '--out', sys.argv[2], '--quiet'])\n"
    "mark('end')\n"
)


def repeat_record(src: Path, dst: Path, rows: int) -> int:
    """Write the first ``rows`` data rows of ``src`` repeated end to end (time_s shifted
    so that it keeps increasing), without the ``ins_*`` columns; return the row count."""
    with open(src) as fh:
        header = fh.readline().rstrip("\n").split(",")
        lines = [ln.rstrip("\n").split(",") for ln in fh]
    assert header[0] == "time_s"
    keep = [i for i, c in enumerate(header) if not c.startswith("ins_")]
    times = [float(r[0]) for r in lines]
    rest = [",".join(r[i] for i in keep[1:]) for r in lines]
    period = times[-1] - times[0] + (times[1] - times[0])
    n = 0
    with open(dst, "w") as fh:
        fh.write(",".join(header[i] for i in keep) + "\n")
        k = 0
        while n < rows:
            m = min(len(lines), rows - n)
            shift = k * period
            fh.writelines(f"{times[i] + shift:.6f},{rest[i]}\n" for i in range(m))
            n += m
            k += 1
    return n


def run(record: Path, out: Path):
    res = subprocess.run([sys.executable, "-c", _CHILD, str(record), str(out)], capture_output=True, text=True)
    fields = res.stdout.split()
    if res.returncode != 0 or not fields or fields[0] != "0":
        raise SystemExit(f"sahrs run failed on {record}:\n{res.stderr}")
    rc, rss_kb, wall, cpu = fields
    return int(rss_kb) * 1024, float(wall), float(cpu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the simulated flight that is repeated")
    ap.add_argument("--hours", type=float, nargs="+", default=[2.0, 24.0], help="lengths of the long records")
    ap.add_argument("--keep", help="folder for the records (default: a temporary one, removed)")
    ap.add_argument("--stages", action="store_true", help="then the peak of each stage on the longest record")
    args = ap.parse_args(argv)

    from sahrs.bench.simulate import simulate
    from sahrs.io.record import write_record

    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_memory."))
    tmp.mkdir(parents=True, exist_ok=True)

    flight = tmp / "flight.csv"
    if not flight.exists():
        write_record(flight, simulate("tour", 1, duration_s=args.minutes * 60.0))
    rate = 30.0  # rows per second of the simulated record

    def record(hours):
        path = tmp / f"flight_{hours:g}h.csv"
        return path, repeat_record(flight, path, int(round(hours * 3600.0 * rate)))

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
        print(f"  {hours:5g} h  {n:10d}  {csv_per_row:10.0f}  {rss / 2**20:8.0f}  {per_row:16.0f}"
              f"  {per_row / csv_per_row:12.2f}  {wall:7.1f} {cpu:7.1f}")
    print("target: <= 400 B/row above the base; every record runs")
    if args.stages:
        rec, _ = record(max(args.hours))
        print(f"stages of sahrs run on the {max(args.hours):g} h record:")
        sys.stdout.flush()
        subprocess.run([sys.executable, "-c", _STAGES_CHILD, str(rec), str(tmp / "est_stages.csv"), *_STAGES],
                       check=True)
    if not args.keep:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
