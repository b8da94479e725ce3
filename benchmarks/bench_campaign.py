#!/usr/bin/env python
"""Benchmark of ``sahrs campaign`` on a local pool: 2 workers against 1, same run.

Runs the command in new processes, alternately with ``--workers 1`` (every seed in one
process) and ``--workers N``, and prints the best wall time of each, their ratio
(target >= 1.8 on 2 workers) and the load average before and after (other jobs on the
cores lower the ratio: a figure taken at a load above the number of cores says more
about the machine than about the pool). With ``--peer-src`` the same pair is timed for
another source tree (e.g. an older commit: ``git archive REV src | tar -x -C DIR``).
The numba cache is warmed by one run of each tree first. The default is the campaign of
docs/evaluation.md (``sahrs campaign --scenario hard --runs 10 --workers 2``); the pool's
serial part (the start-up and the short flight that loads the kernels before the workers
fork, about 0.8 s) weighs more in a smaller campaign (``--runs 4 --duration-s 300``).

    python benchmarks/bench_campaign.py [--scenario hard] [--runs 10] [--duration-s S]
        [--workers 2] [--repeat 2] [--peer-src DIR/src]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _campaign(src, workers, a, out):
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    cmd = [sys.executable, "-m", "sahrs", "campaign", "--scenario", a.scenario, "--runs", str(a.runs),
           "--workers", str(workers), "--quiet", "--json-out", str(out)]
    if a.duration_s is not None:
        cmd += ["--duration-s", str(a.duration_s)]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode not in (0, 1):
        raise SystemExit(res.stderr)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="hard")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration-s", type=float, default=None, help="flight length (default: the scenario's)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--peer-src", help="another source tree (its src/ folder) timed the same way")
    a = ap.parse_args(argv)
    trees = {"sahrs": None}
    if a.peer_src:
        trees["peer"] = str(Path(a.peer_src).resolve())
    load0 = os.getloadavg()[0]
    length = f" --duration-s {a.duration_s:g}" if a.duration_s is not None else ""
    print(f"sahrs campaign --scenario {a.scenario} --runs {a.runs}{length}: "
          f"--workers 1 against --workers {a.workers}, {os.cpu_count()} CPUs, load average {load0:.1f}")
    best = {}
    with tempfile.TemporaryDirectory(prefix="bench_campaign.") as tmp:
        out = Path(tmp) / "campaign.json"
        for src in trees.values():
            _campaign(src, 1, argparse.Namespace(**dict(vars(a), runs=1)), out)  # numba cache warm
        for _ in range(a.repeat):  # interleaved, so that every figure sees the same load
            for name, src in trees.items():
                for w in (1, a.workers):
                    t = _campaign(src, w, a, out)
                    best[name, w] = min(best.get((name, w), float("inf")), t)
    for name in trees:
        t1, tn = best[name, 1], best[name, a.workers]
        label = "sahrs" if name == "sahrs" else f"peer {trees[name]}"
        print(f"  {label}: {t1:.1f} s wall on 1 worker, {tn:.1f} s on {a.workers}: "
              f"ratio {t1 / tn:.2f}x (target >= 1.8 on 2 workers)")
    print(f"  load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
