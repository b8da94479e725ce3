#!/usr/bin/env python
"""Benchmark of the in-flight calibration's potential-field solve against its dense form.

A simulated flight (default: the JSBSim ``calm`` scenario, 20 minutes) is calibrated
by :func:`sahrs.calibration.calibrate_inflight`; the inputs of its final solve are
kept and :func:`sahrs.calibration.potential.solve_potential` is timed on them beside
the peer: the same Kalman update of all samples written out literally (the full
design ``A = [H, C_nb Phi, -D]``, three rows per sample, normal equations
``A^T W A`` by BLAS, the priors as information, ``numpy.linalg.solve``). Prints the
best CPU time of each (this process, one BLAS thread as ``sahrs calibrate`` runs it), their ratio and the largest
differences of the results, then the wall and CPU time of the whole
``sahrs calibrate`` command on the flight (a new process), and with ``--peer-src`` the
same command from another source tree, and the ratio.

    python benchmarks/bench_calibrate.py [--scenario calm] [--minutes 20] [--repeat 3] [--peer-src DIR/src]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def dense_solve(y, H, C_bn, D_ins, position_m, x0, P0, *, waves, vertical_sigma_nT, noise_var_nT2, ins_sigma_rad):
    """The peer: the information-form solve with the design written out in full."""
    from sahrs.calibration.model import N_PARAMS
    from sahrs.calibration.potential import anomaly_design

    north_m, east_m, alt_m = position_m
    n = y.shape[0]
    J = waves.k.shape[0]
    alt_ref = float(np.mean(alt_m))
    w = 1.0 / np.sqrt(np.broadcast_to(np.asarray(noise_var_nT2, float), (n,)))
    n_x = N_PARAMS + 2 * J + 3
    N = np.zeros((n_x, n_x))
    b = np.zeros(n_x)
    for i0 in range(0, n, 1000):
        i1 = min(n, i0 + 1000)
        Phi = anomaly_design(north_m[i0:i1], east_m[i0:i1], alt_m[i0:i1], waves, alt_ref)
        A = np.concatenate([H[i0:i1], np.einsum("nji,njk->nik", C_bn[i0:i1], Phi), -D_ins[i0:i1]], axis=2)
        Aw = (A * w[i0:i1, None, None]).reshape(-1, n_x)
        N += Aw.T @ Aw
        b += Aw.T @ (y[i0:i1] * w[i0:i1, None]).reshape(-1)
    I0 = np.linalg.inv(P0)
    N[:N_PARAMS, :N_PARAMS] += I0
    b[:N_PARAMS] += I0 @ x0
    sig_w = vertical_sigma_nT / (waves.k * np.sqrt(J))
    d = np.arange(N_PARAMS, n_x)
    N[d, d] += 1.0 / np.r_[sig_w, sig_w, np.maximum(ins_sigma_rad, 1e-12)] ** 2
    theta = np.linalg.solve(N, b)
    cov = np.linalg.inv(N)[:N_PARAMS, :N_PARAMS]
    return theta[:N_PARAMS], cov


def best_cpu(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        c0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c0)
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="calm")
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--peer-src", help="a source tree (its src/ folder) whose sahrs calibrate is timed beside this "
                    "one, e.g. the code before the speed-up: git archive 2b02803^ src | tar -x -C /tmp/orig")
    args = ap.parse_args(argv)

    import sahrs.calibration.potential as pot
    from sahrs.bench.simulate import simulate
    from sahrs.calibration import calibrate_inflight
    from sahrs.io.record import write_record

    rec = simulate(args.scenario, 1, duration_s=args.minutes * 60.0)
    captured = {}
    solve = pot.solve_potential

    def keep(*a, **k):
        captured["args"] = (a, k)
        return solve(*a, **k)

    pot.solve_potential = keep
    try:
        calibrate_inflight(rec)
    finally:
        pot.solve_potential = solve
    if "args" not in captured:
        raise SystemExit("the calibration did not reach the potential-field solve on this flight")
    a, k = captured["args"]
    a = tuple(tuple(np.asarray(u, float) for u in v) if isinstance(v, tuple) else np.asarray(v, float) for v in a)
    n, J = a[0].shape[0], k["waves"].k.shape[0]
    print(f"potential-field solve: {args.scenario} {args.minutes:g} min, {n} samples, {J} waves "
          f"({12 + 2 * J + 3} unknowns), load average {os.getloadavg()[0]:.1f}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):  # as sahrs calibrate runs it
        t_ours, sol = best_cpu(lambda: solve(*a, **k), args.repeat)
        t_peer, (params, cov) = best_cpu(lambda: dense_solve(*a, **k), args.repeat)
    sig = np.sqrt(np.diag(cov))
    print(f"  sahrs solve_potential      {t_ours:7.3f} s CPU")
    print(f"  dense information form     {t_peer:7.3f} s CPU   ratio dense/sahrs = {t_peer / t_ours:.1f}x")
    print(f"  largest difference: parameters {np.max(np.abs(sol.params - params) / sig):.1e} sigma, "
          f"covariance {np.max(np.abs(sol.covariance - cov)) / np.max(np.abs(cov)):.1e} (relative)")

    with tempfile.TemporaryDirectory(prefix="bench_calibrate.") as tmp:
        path = Path(tmp) / "flight.csv"
        write_record(path, rec)
        trees = {"sahrs": None}
        if args.peer_src:
            trees["peer"] = str(Path(args.peer_src).resolve())
        runs = {name: [] for name in trees}
        for k in range(args.repeat + 1):  # interleaved, so that both see the same load
            for name, src in trees.items():
                r = _run_command(src, path, Path(tmp) / f"cal-{name}.json")
                if k:  # the first run warms numba's cache
                    runs[name].append(r)
        best = {name: (min(r[0] for r in v), min(r[1] for r in v)) for name, v in runs.items()}
        for name, (wall, cpu) in best.items():
            label = "sahrs calibrate" if name == "sahrs" else f"peer {trees[name]}"
            print(f"  {label} (new process): {wall:.2f} s wall, {cpu:.2f} s CPU (best of {args.repeat})")
        if "peer" in best:
            print(f"  ratio peer/sahrs: {best['peer'][0] / best['sahrs'][0]:.2f}x wall, "
                  f"{best['peer'][1] / best['sahrs'][1]:.2f}x CPU (target >= 2 against the code before the "
                  "potential-field speed-up)")


def _run_command(src, path, out):
    """Wall and CPU time of ``sahrs calibrate`` on ``path`` run from the source tree
    ``src`` (None: this one) in a new process, with a fresh ``--out`` (an existing file
    would be the prior of the run)."""
    from bench_estimator import _as_installed  # this folder is the script's sys.path[0]

    env = _as_installed(os.environ)  # both trees timed with their bytecode cache, as installed
    if src is not None:
        env["PYTHONPATH"] = src
    out.unlink(missing_ok=True)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "sahrs", "calibrate", str(path), "--out", str(out)],
                         capture_output=True, env=env)
    if res.returncode not in (0, 3):
        raise SystemExit(res.stderr.decode())
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter() - w0, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime

if __name__ == "__main__":
    main()
