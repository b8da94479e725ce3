#!/usr/bin/env python
"""Benchmark of sahrs.igrf against a peer (ppigrf) in the same run.

Targets: a batch of 100,000 points at one date >= 2.5 million points/s on the 2-core
machine, and on one core >= 1.8x the point-by-point scalar kernel (the batch kernel runs
blocks of points with the points innermost; the peer, in the same run, is the scalar
kernel of the single-point path looped over the same points); one point per call from
Python, :func:`field_ned_point` or :func:`field_ned` with floats, <= 3 us and >= 40x
pyIGRF14 (a pure-Python IGRF-14 code, when installed).
Prints points/s and us/call for sahrs, ppigrf and pyIGRF14, their ratios, the largest
differences (sanity checks that the codes compute the same field), and the start-up
cost of a new process (compiled kernels loaded from numba's cache).

    python benchmarks/bench_igrf.py [--points 100000] [--repeat 15] [--calls 200000]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import statistics
import subprocess
import sys
import time

import numpy as np


def _best_and_median(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--calls", type=int, default=200_000)
    ap.add_argument("--peer-calls", type=int, default=200)
    args = ap.parse_args(argv)

    import numba

    from sahrs import igrf

    date = dt.datetime(2026, 12, 12)
    year = igrf.decimal_year_from_date(date)
    rng = np.random.default_rng(20261212)
    n = args.points
    lat_deg = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    lon_deg = rng.uniform(-180.0, 180.0, n)
    alt_m = rng.uniform(0.0, 20_000.0, n)
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)

    print(f"IGRF-14 benchmark: {n} points at {date:%Y-%m-%d} (decimal year {year:.4f}), "
          f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads, "
          f"load average {os.getloadavg()[0]:.1f} (figures drop when other jobs share the cores)")

    # --- batch -------------------------------------------------------------------
    igrf.field_ned(lat, lon, alt_m, year)  # warm-up (loads the cached kernels)
    best, med = _best_and_median(lambda: igrf.field_ned(lat, lon, alt_m, year), args.repeat)
    sahrs_batch = n / best
    print(f"batch  sahrs.igrf.field_ned : {sahrs_batch / 1e6:7.2f} M points/s best, "
          f"{n / med / 1e6:.2f} median (target >= 2.5)")

    # --- one core: blocks of points against the scalar kernel point by point ------------
    from sahrs.igrf import _kernels
    from sahrs.igrf.coefficients import coefficients_at

    gh, _, nmax = coefficients_at(year)
    out_blocks, out_points = np.empty((n, 3)), np.empty((n, 3))
    blocks = lambda: _kernels._ned_range(lat, lon, alt_m, gh, nmax, out_blocks, 0, n)  # noqa: E731
    points = lambda: _kernels._ned_points(lat, lon, alt_m, gh, nmax, out_points, 0, n)  # noqa: E731
    blocks(), points()
    t_blocks, t_points = [], []
    for _ in range(args.repeat):  # interleaved, so that both see the same load
        t_blocks.append(_best_and_median(blocks, 1)[0])
        t_points.append(_best_and_median(points, 1)[0])
    print(f"core   blocks {n / min(t_blocks) / 1e6:5.2f} M points/s, scalar point by point "
          f"{n / min(t_points) / 1e6:5.2f}: ratio {min(t_points) / min(t_blocks):.2f}x (target >= 1.8); "
          f"max |diff| = {np.abs(out_blocks - out_points).max():.1e} nT")

    try:
        import ppigrf
    except ImportError:  # pragma: no cover - dev extra
        ppigrf = None
        print("ppigrf not installed (pip install ppigrf): no peer figures")
    if ppigrf is not None:
        t0 = time.perf_counter()
        be, bn, bu = ppigrf.igrf(lon_deg, lat_deg, alt_m / 1000.0, date)
        t_peer = time.perf_counter() - t0
        peer_batch = n / t_peer
        print(f"batch  ppigrf.igrf          : {peer_batch / 1e6:7.3f} M points/s   "
              f"ratio sahrs/ppigrf = {sahrs_batch / peer_batch:.0f}x")
        # Agreement at an epoch (2020-01-01), where the two codes' different conversions
        # of a date to a time (ppigrf: its own day count) cannot differ.
        m = min(n, 10_000)
        epoch = dt.datetime(2020, 1, 1)
        be, bn, bu = ppigrf.igrf(lon_deg[:m], lat_deg[:m], alt_m[:m] / 1000.0, epoch)
        peer = np.stack([bn[0], be[0], -bu[0]], axis=-1)
        diff = np.abs(igrf.field_ned(lat[:m], lon[:m], alt_m[:m], 2020.0) - peer).max()
        print(f"       agreement with ppigrf at 2020-01-01, {m} points: max |diff| = {diff:.4f} nT")

    # --- single point -------------------------------------------------------------
    calls = args.calls
    pts = [(float(a), float(b), float(c)) for a, b, c in zip(lat[:1000], lon[:1000], alt_m[:1000])]

    def per_call(f):
        f(0.5, 0.3, 1000.0, year)
        reps = []
        for _ in range(5):
            t0 = time.perf_counter()
            k = 0
            while k < calls:
                for a, b, c in pts:
                    f(a, b, c, year)
                k += len(pts)
            reps.append((time.perf_counter() - t0) / k)
        return min(reps), statistics.median(reps)

    sahrs_point, med = per_call(igrf.field_ned_point)
    print(f"point  sahrs.igrf.field_ned_point: {sahrs_point * 1e6:6.2f} us/call best, "
          f"{med * 1e6:.2f} median (target <= 3)")
    sahrs_scalar, med = per_call(igrf.field_ned)
    print(f"point  sahrs.igrf.field_ned (floats): {sahrs_scalar * 1e6:6.2f} us/call best, "
          f"{med * 1e6:.2f} median (target <= 3)")
    try:
        import pyIGRF14
    except ImportError:  # pragma: no cover - optional peer
        pyIGRF14 = None
        print("pyIGRF14 not installed (pip install pyIGRF14): no single-point peer figures")
    if pyIGRF14 is not None:
        m = args.peer_calls
        t0 = time.perf_counter()
        for a, b, c in zip(lat_deg[:m], lon_deg[:m], alt_m[:m]):
            pyIGRF14.igrf_value(a, b, c / 1000.0, year)
        peer_point = (time.perf_counter() - t0) / m
        _, _, _, x, y, z, _ = pyIGRF14.igrf_value(lat_deg[0], lon_deg[0], alt_m[0] / 1000.0, 2020.0)
        diff = np.abs(igrf.field_ned(float(lat[0]), float(lon[0]), float(alt_m[0]), 2020.0) - [x, y, z]).max()
        print(f"point  pyIGRF14.igrf_value           : {peer_point * 1e6:8.0f} us/call   "
              f"ratio pyIGRF14/sahrs field_ned = {peer_point / sahrs_scalar:.0f}x (target >= 40); "
              f"|diff| at 2020.0 = {diff:.3f} nT")
    if ppigrf is not None:
        m = args.peer_calls
        t0 = time.perf_counter()
        for a, b, c in zip(lat_deg[:m], lon_deg[:m], alt_m[:m]):
            ppigrf.igrf(b, a, c / 1000.0, date)
        peer_point = (time.perf_counter() - t0) / m
        print(f"point  ppigrf.igrf (1 point)     : {peer_point * 1e6:8.0f} us/call   "
              f"ratio ppigrf/sahrs = {peer_point / sahrs_point:.0f}x")

    # --- start-up -------------------------------------------------------------------
    code = (
        "import time; t=time.perf_counter(); import sahrs.igrf as m; "
        "m.field_ned_point(0.1, 0.2, 0.0, 2026.9); m.field_ned([0.1]*5000, 0.2, 0.0, 2026.9); "
        "print(time.perf_counter()-t)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    print(f"start  new process: import + first point + first batch = {float(out.stdout) * 1e3:.0f} ms "
          "(kernels from numba's on-disk cache)")


if __name__ == "__main__":
    main()
