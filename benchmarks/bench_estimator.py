"""Speed of the SAHRS estimator: batch kernel, streaming step, ``sahrs run`` end to end.

Prints microseconds per 30 Hz frame for the batch replay (kernel only, start-up
excluded, best of several runs), the full ``run_batch`` (IGRF schedule and input packing
included), the streaming ``Estimator.step``, and for peers on the same data in the
same run: vqf (C++, batch update) and imufusion (C, per-sample update from Python),
with ratios. Then times ``sahrs run`` on a 60-minute record file (start-up, reading,
estimating and writing included) as a subprocess.

    python benchmarks/bench_estimator.py [--minutes 60] [--stream-frames 20000]
    python benchmarks/bench_estimator.py --accuracy [--seeds 1-10] [--scenarios calm,hard]

``--accuracy`` prints instead the accuracy/consistency table on simulated JSBSim flights
(the figures of tests/test_estimator_acceptance.py, all from ``sahrs.evaluation.evaluate``:
mean and worst over seeds; heading figures divided by its heading scale max(1, 18000 nT/H),
so that they compare with the unscaled targets 1.0 / 2.5 deg)::

    python benchmarks/bench_estimator.py --accuracy --seeds 1-10 --scenarios calm,hard
    python benchmarks/bench_estimator.py --accuracy --seeds 1-10 --scenarios mixed

Targets (issue 4): batch <= 1 us/frame, streaming <= 10 us/call, ``sahrs run`` on a
60-minute record <= 1.5 s wall; (issue 16) streaming step <= 2x vqf's per-sample update
from Python. The streaming figures are the best of two passes of fresh estimators over
``--stream-frames`` frames, as the peers' are.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _takes_period(imufusion) -> bool:
    try:
        imufusion.Ahrs(1.0 / 30.0)
        return True
    except TypeError:
        return False


def _seeds(text):
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def accuracy(args) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "acceptance"))
    from test_estimator_acceptance import flight_metrics

    from sahrs.bench.simulate import simulate
    from sahrs.estimator import run_batch

    keys = [
        "calm_rms_roll", "calm_rms_pitch", "calm_rms_heading", "calm_max_roll", "calm_max_pitch",
        "calm_max_heading", "hard_max_roll", "hard_max_pitch", "hard_max_angle", "hard_max_angle_vertical", "recovery_s",
        "nees_roll", "nees_pitch", "nees_heading", "aligned_s",
    ]  # fmt: skip
    for scenario in args.scenarios.split(","):
        rows = []
        for seed in _seeds(args.seeds):
            opts = {"duration_s": args.calm_s} if scenario == "calm" else {}
            rec = simulate(scenario, seed, **opts)
            m = flight_metrics(run_batch(rec.sensors), rec)
            rows.append(m)
            print(f"{scenario} seed {seed:3d}: " + " ".join(f"{k}={m.get(k, np.nan):.2f}" for k in keys), flush=True)
        print(f"\n{scenario}: {'figure':18s} {'mean':>8s} {'worst':>8s}   (deg; recovery s; nees = rms of error/sigma: mean, min..max)")
        for k in keys:
            vals = np.array([r.get(k, np.nan) for r in rows], float)
            if np.all(np.isnan(vals)):
                continue
            if k.startswith("nees"):  # both ends matter (target 0.5-2 on every flight)
                print(f"{scenario}: {k:18s} {np.nanmean(vals):8.2f} {np.nanmin(vals):8.2f}..{np.nanmax(vals):.2f}")
            else:
                print(f"{scenario}: {k:18s} {np.nanmean(vals):8.2f} {np.nanmax(vals):8.2f}")
        print()
    return 0


def _as_installed(environ) -> dict:
    """The environment of a timed ``sahrs`` process as on a user's install: with Python's
    bytecode cache (pip writes it at install). A machine that sets PYTHONDONTWRITEBYTECODE
    would time the compiling of every sahrs module at each start (about 0.2 s here)."""
    env = dict(environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="record length (default 60)")
    ap.add_argument("--stream-frames", type=int, default=20000, help="frames timed through the streaming API")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--accuracy", action="store_true", help="print the accuracy table instead of speed")
    ap.add_argument("--seeds", default="1-10", help="seeds for --accuracy, e.g. 1-10 or 1,2,5")
    ap.add_argument("--scenarios", default="calm,hard", help="scenarios for --accuracy")
    ap.add_argument("--calm-s", type=float, default=360.0, help="calm flight length for --accuracy (s)")
    args = ap.parse_args(argv)
    if args.accuracy:
        return accuracy(args)

    from sahrs.bench.simulate import simulate
    from sahrs.estimator import Estimator, Settings, run_batch
    from sahrs.estimator import driver, ekf, state
    from sahrs.estimator.settings import REPORTED_OFF

    print(f"simulating a {args.minutes:g}-minute kinematic tour (30 Hz, default sensors) ...", flush=True)
    rec = simulate("tour", 1, duration_s=args.minutes * 60.0)
    s = rec.sensors
    n = len(s)
    run_batch(s)  # compile / load caches

    # --- batch kernel only
    field = driver.reference_field(s)
    prm = driver._params(Settings())
    cal = driver._cal_record(None, Settings())
    inp = driver._inputs(s, field, None, cal)
    out = np.empty(n, state.OUTPUT)
    work = state.new_work()

    def kernel():
        ekf.run_frames(inp, prm, cal, state.new_state(), out, work)

    t_kernel = _best(kernel, args.repeat)
    # the same kernel reporting the filter's own covariance (no second covariance recursion)
    prm_own = driver._params(Settings(**REPORTED_OFF))
    t_kernel_own = _best(lambda: ekf.run_frames(inp, prm_own, cal, state.new_state(), out, work), args.repeat)
    t_batch = _best(lambda: run_batch(s), max(2, args.repeat // 2))

    # --- streaming
    m = min(args.stream_frames, n)
    rows = [
        (s.time_s[i], s.gyro_b[i], s.mag_b_nT[i], s.tas_m_s[i], s.alpha[i], s.beta[i], s.baro_alt_m[i],
         s.baro_alt_rate_m_s[i], s.load_factor_b[i], s.lat[i], s.lon[i], s.decimal_year[i])
        for i in range(m)
    ]  # fmt: skip
    Estimator().step(*rows[0])  # warm (start-up excluded, as for the batch)

    def stream():
        est = Estimator()
        for r in rows:
            est.step(*r)

    def stream_read():  # and read what a display shows of each frame
        est = Estimator()
        for r in rows:
            fe = est.step(*r)
            fe.roll, fe.pitch, fe.heading, fe.heading_sigma

    t_stream = _best(stream, 2)
    t_stream_read = _best(stream_read, 2)

    # --- peers on the same data
    gyr = np.ascontiguousarray(s.gyro_b)
    acc = np.ascontiguousarray(-s.load_factor_b * 9.80665)  # specific force, m/s^2
    mag = s.mag_b_nT.copy()
    ok = np.isfinite(mag[:, 0])
    idx = np.maximum.accumulate(np.where(ok, np.arange(n), 0))
    mag = np.ascontiguousarray(mag[idx] / 1000.0)  # held, uT
    peers = {}
    try:
        import vqf

        def run_vqf():
            v = vqf.VQF(1.0 / 30.0)
            v.updateBatch(gyr, acc, mag)

        peers["vqf (C++, batch)"] = _best(run_vqf, args.repeat) / n
        kv = min(n, 50000)

        def run_vqf_steps():
            v = vqf.VQF(1.0 / 30.0)
            for i in range(kv):
                v.update(gyr[i], acc[i], mag[i])

        peers["vqf (C++, per sample from Python)"] = _best(run_vqf_steps, 2) / kv
    except ImportError:
        print("vqf not installed (pip install sahrs[peers])")
    try:
        import imufusion

        gyr_deg = np.degrees(gyr)
        acc_g = -s.load_factor_b
        k = min(n, 50000)

        def run_fusion():
            a = imufusion.Ahrs(1.0 / 30.0) if _takes_period(imufusion) else imufusion.Ahrs()
            for i in range(k):
                a.update(gyr_deg[i], acc_g[i], mag[i])

        peers["imufusion (C, per sample from Python)"] = _best(run_fusion, 2) / k
    except ImportError:
        print("imufusion not installed (pip install sahrs[peers])")

    # --- sahrs run end to end
    from sahrs.io.record import write_record

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "flight.csv"
        write_record(path, rec)
        out_csv = Path(tmp) / "est.csv"
        cmd = [sys.executable, "-m", "sahrs", "run", str(path), "--out", str(out_csv), "--quiet"]
        env = _as_installed(os.environ)
        subprocess.run(cmd, check=True, env=env)  # warm the caches once
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env=env)
            walls.append(time.perf_counter() - t0)
        t_cli = min(walls)

    us = 1e6
    print(f"\nrecord: {n} frames ({n / 30 / 60:.1f} min at 30 Hz)")
    print(f"sahrs batch kernel     : {t_kernel / n * us:7.3f} us/frame  ({t_kernel:.3f} s for the record; target <= 1 us)")
    print(f"sahrs kernel, P_rep off: {t_kernel_own / n * us:7.3f} us/frame  (the reported covariance costs "
          f"{t_kernel / t_kernel_own:.2f}x)")
    print(f"sahrs run_batch (all)  : {t_batch / n * us:7.3f} us/frame  ({t_batch:.3f} s)")
    print(f"sahrs streaming step   : {t_stream / m * us:7.3f} us/call   (target <= 2x vqf per sample from Python)")
    print(f"sahrs step + 4 reads   : {t_stream_read / m * us:7.3f} us/call   (roll, pitch, heading, heading_sigma)")
    for name, t in peers.items():
        print(f"peer {name:34s}: {t * us:7.3f} us/sample; sahrs batch kernel is {t / (t_kernel / n):.2f}x its speed "
              f"({t / (t_kernel_own / n):.2f}x with P_rep off)")
        if "per sample" in name:
            print(f"     sahrs streaming step is {t_stream / m / t:.2f}x its time ({t_stream_read / m / t:.2f}x with "
                  "the 4 reads)")
    print(f"sahrs run (CLI, 60-min file read+estimate+write, subprocess): {t_cli:.2f} s wall (target <= 1.5 s)")
    # The targets came with anchors measured on another machine, per sample from
    # Python: vqf 0.95 us, imufusion 1.75 us. Scaled by this machine's speed on the same
    # measurement, the 1 us / 10 us targets become:
    anchors = {"vqf (C++, per sample from Python)": 0.95e-6, "imufusion (C, per sample from Python)": 1.75e-6}
    for name, ref in anchors.items():
        if name in peers:
            f = peers[name] / ref
            print(f"targets scaled by {name.split(' ')[0]} ({peers[name] * us:.2f} us here, {ref * us:.2f} us at the anchor): "
                  f"batch <= {f:.2f} us (sahrs {t_kernel / n * us:.3f}), streaming <= {10 * f:.1f} us "
                  f"(sahrs {t_stream / m * us:.1f}), sahrs run <= {1.5 * f:.2f} s (sahrs {t_cli:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
