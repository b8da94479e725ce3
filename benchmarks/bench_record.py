#!/usr/bin/env python
"""Benchmark of the flight-record I/O (sahrs.io.table / sahrs.io.record) against peers.

Target (issue 3): a 60-minute, 30 Hz flight record (~108k rows) read in well under a
second, and written in well under a second. The record is a simulated kinematic
``tour`` flight with the default sensors (33 columns incl. INS and truth; NaN between
the 10 Hz detector and 15 Hz air-data samples). Peers, measured in the same run on the
same data: ``numpy.savetxt`` (writing, same fixed decimals) and ``csv.writer``;
``numpy.genfromtxt`` (reading, empty -> NaN), ``numpy.loadtxt`` (C parser; empty cells
need a converter) and ``csv.reader`` + ``float``. Best of ``--repeat`` wall-clock runs;
compiled kernels come from numba's cache (the first call is excluded).

Then the fixed start-up cost of a warm ``sahrs run`` (new process, 1-minute record)
beside new processes that import numba, or numpy only (the peer).

    python benchmarks/bench_record.py [--minutes 60] [--repeat 5] [--quick-peers]
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def best(fn, repeat):
    """Best wall-clock and best CPU time (s) of ``repeat`` runs.

    CPU time of this single-threaded process is what the ratios use: on a shared
    machine other jobs inflate wall-clock time but not CPU time.
    """
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick-peers", action="store_true", help="run the slow peers once only")
    args = ap.parse_args(argv)

    from sahrs.bench.simulate import simulate
    from sahrs.io.record import read_record, write_record
    from sahrs.io.table import read_table, write_table

    rec = simulate("tour", 1, duration_s=args.minutes * 60.0)
    tmp = Path(tempfile.mkdtemp(prefix="bench_record."))
    path = tmp / "flight.csv"
    write_record(path, rec)  # warm-up (numba cache load)
    read_record(path)
    table = read_table(path, strings=("segment",))
    n_rows, n_cols = table.n_rows, len(table)
    size_mb = path.stat().st_size / 1e6
    print(f"record: {n_rows} rows x {n_cols} columns, {size_mb:.1f} MB ({args.minutes:g} min at 30 Hz)")

    t_write = best(lambda: write_record(path, rec), args.repeat)
    t_read = best(lambda: read_record(path), args.repeat)
    t_read_table = best(lambda: read_table(path, strings=("segment",)), args.repeat)
    num_names = [c for c in table if c != "segment"]
    numeric = np.column_stack([table[c] for c in num_names])
    from sahrs.io.record import COLUMNS

    decimals = {c.name: c.decimals for c in COLUMNS}
    t_write_table = best(
        lambda: write_table(tmp / "t.csv", {c: table[c] for c in num_names}, {c: decimals.get(c, 6) for c in num_names}),
        args.repeat,
    )

    peer_repeat = 1 if args.quick_peers else max(1, args.repeat // 2)
    fmt = [f"%.{decimals.get(c, 6)}f" for c in num_names]
    numeric_path = tmp / "t.csv"

    def savetxt():
        np.savetxt(tmp / "peer.csv", numeric, fmt=fmt, delimiter=",", header=",".join(num_names), comments="")

    def csv_write():
        with open(tmp / "peer2.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(num_names)
            for row in numeric.tolist():
                w.writerow(["" if x != x else f"{x:.6f}" for x in row])

    def genfromtxt():
        return np.genfromtxt(numeric_path, delimiter=",", skip_header=1)

    def loadtxt():
        text = numeric_path.read_bytes().replace(b",,", b",nan,").replace(b",,", b",nan,").replace(b",\n", b",nan\n")
        return np.loadtxt(io.BytesIO(text), delimiter=",", skiprows=1)

    def csv_read():
        with open(numeric_path, newline="") as fh:
            r = csv.reader(fh)
            next(r)
            return np.array([[float(x) if x else np.nan for x in row] for row in r])

    t_savetxt = best(savetxt, peer_repeat)
    t_csvw = best(csv_write, peer_repeat)
    t_gen = best(genfromtxt, peer_repeat)
    t_load = best(loadtxt, peer_repeat)
    t_csvr = best(csv_read, peer_repeat)
    # the peers read what we wrote: same numbers
    ours = read_table(numeric_path)
    assert np.allclose(np.column_stack([ours[c] for c in num_names]), loadtxt(), equal_nan=True, atol=0)

    print(f"numeric table for the peers: {n_rows} rows x {len(num_names)} columns")
    print("write                            wall       CPU    rows/s (CPU)  ratio (CPU)")
    for name, (w, t) in (
        ("sahrs write_record", t_write),
        ("sahrs write_table (numeric)", t_write_table),
        ("numpy.savetxt (numeric)", t_savetxt),
        ("csv.writer (numeric)", t_csvw),
    ):
        print(f"  {name:28s} {w * 1e3:7.0f} ms {t * 1e3:7.0f} ms {n_rows / t:11.0f}  {t / t_write_table[1]:8.1f}x")
    print("read                             wall       CPU    rows/s (CPU)  ratio (CPU)")
    for name, (w, t) in (
        ("sahrs read_record", t_read),
        ("sahrs read_table (all)", t_read_table),
        ("numpy.genfromtxt (numeric)", t_gen),
        ("numpy.loadtxt (numeric)", t_load),
        ("csv.reader+float (numeric)", t_csvr),
    ):
        print(f"  {name:28s} {w * 1e3:7.0f} ms {t * 1e3:7.0f} ms {n_rows / t:11.0f}  {t / t_read_table[1]:8.1f}x")
    print("(ratio = time / sahrs table time on the same file; > 1: the peer is slower)")
    print(
        f"target: read and write well under 1 s -> read_record {t_read[0]:.3f} s wall ({t_read[1]:.3f} s CPU), "
        f"write_record {t_write[0]:.3f} s wall ({t_write[1]:.3f} s CPU)"
    )
    _startup(tmp)
    for p in tmp.iterdir():
        os.unlink(p)
    tmp.rmdir()


def _child_cpu(args, repeat=3):
    """Best wall and CPU time (s) of a new process running ``args``."""
    import resource
    import subprocess
    import sys

    from bench_estimator import _as_installed  # this folder is the script's sys.path[0]

    env = _as_installed(os.environ)
    walls, cpus = [], []
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, capture_output=True, env=env)
        walls.append(time.perf_counter() - w0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    return min(walls), min(cpus)


def _startup(tmp):
    """Fixed cost of a warm ``sahrs run`` (kernels in numba's cache): a new process on
    a 1-minute record, beside a new process importing numpy only (the peer: the least
    any numpy program pays) and one importing numba."""
    from sahrs.bench.simulate import simulate
    from sahrs.io.record import write_record

    short = tmp / "one_minute.csv"
    write_record(short, simulate("tour", 1, duration_s=60.0))
    out = tmp / "est.csv"
    _child_cpu(["-m", "sahrs", "run", str(short), "--out", str(out), "--quiet"], repeat=1)  # warm the cache
    run = _child_cpu(["-m", "sahrs", "run", str(short), "--out", str(out), "--quiet"])
    imp = _child_cpu(["-c", "import sahrs.io.record, sahrs.estimator"])
    nb = _child_cpu(["-c", "import numba"])
    np_only = _child_cpu(["-c", "import numpy"])
    print("start-up (new process, best of 3)       wall       CPU   ratio to numpy (CPU)")
    for name, (w, c) in (("sahrs run, 1-minute record", run), ("import sahrs.io.record, estimator", imp),
                         ("import numba", nb), ("import numpy (peer)", np_only)):
        print(f"  {name:36s} {w * 1e3:7.0f} ms {c * 1e3:7.0f} ms  {c / np_only[1]:8.1f}x")


if __name__ == "__main__":
    main()
