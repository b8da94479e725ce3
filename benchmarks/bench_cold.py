"""Cold start: the CPU the first run after an install spends compiling the estimator.

Simulates a 60-second kinematic tour, then runs, each in a new process with an empty
numba cache (``NUMBA_CACHE_DIR`` a new temporary folder) and timed by that process's CPU
clock around the first call only:

* sahrs: the first ``run_batch`` of the record (every kernel it needs compiled);
* the peer: a simple numba EKF of the paper on the same frames (DCM propagation, a
  nine-state error-state EKF with the magnetic vector, air-data pitch and load-factor
  roll, chi-square gates; nine compiled functions on plain arrays, defined below; a
  compile-time peer: it uses the magnetometer uncalibrated, so its heading is poor);

and prints both CPU times and their ratio (issue 16's target: sahrs <= 0.6x the peer).
With ``--profile`` the sahrs process also prints the compile CPU per kernel (exclusive of
the kernels it calls, from numba's ``numba:compile`` event) and every kernel compiled
for more than one signature, with the arguments whose types differ.

    python benchmarks/bench_cold.py [--repeat 2] [--profile] [--top 15]
"""

from __future__ import annotations

import argparse
import collections
import math
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

# ----------------------------------------------------------------------------- the peer


@njit(cache=True)
def _peer_rk2(C, w, dt):
    """C_bn over one step of the body rate w (second-order series of the rotation)."""
    A = np.eye(3)
    wx, wy, wz = w[0] * dt, w[1] * dt, w[2] * dt
    S = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    A += S + 0.5 * (S @ S)
    Cn = C @ A
    # one Gram-Schmidt-like orthonormalization step
    E = Cn @ Cn.T - np.eye(3)
    return Cn - 0.5 * (E @ Cn)


@njit(cache=True)
def _peer_euler(C):
    return math.atan2(C[2, 1], C[2, 2]), -math.asin(max(-1.0, min(1.0, C[2, 0]))), math.atan2(C[1, 0], C[0, 0])


@njit(cache=True)
def _peer_predict(P, C, dt, q_gyro, q_bias, q_mag):
    """P <- F P F^T + Q; attitude error in NED, d(theta)/dt = -C_bn d(bias)."""
    F = np.eye(9)
    F[0:3, 3:6] = -C * dt
    Q = np.zeros((9, 9))
    for i in range(3):
        Q[i, i] = q_gyro * dt
        Q[3 + i, 3 + i] = q_bias * dt
        Q[6 + i, 6 + i] = q_mag * dt
    Pn = F @ P @ F.T + Q
    P[:, :] = 0.5 * (Pn + Pn.T)


@njit(cache=True)
def _peer_update(x, P, y, H, R, gate):
    """Gated Joseph-form update (Cholesky of S); returns True when applied."""
    S = H @ P @ H.T + R
    L = np.linalg.cholesky(S)
    z = np.linalg.solve(L, y)
    if z @ z > gate:
        return False
    K = P @ H.T @ np.linalg.inv(S)
    x += K @ y
    IKH = np.eye(P.shape[0]) - K @ H
    P[:, :] = IKH @ P @ IKH.T + K @ R @ K.T
    return True


@njit(cache=True)
def _peer_fold(C, bias, mb, x):
    """Apply the error state: C_bn <- (I + [dtheta x]) C_bn, biases += their errors."""
    a = x[0:3]
    S = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    C[:, :] = (np.eye(3) + S) @ C
    E = C @ C.T - np.eye(3)
    C[:, :] = C - 0.5 * (E @ C)
    bias += x[3:6]
    mb += x[6:9]
    x[:] = 0.0


@njit(cache=True)
def _peer_euler_rows(C, H, row, which):
    """H[row, 0:3]: d(Euler angle ``which``) / d(attitude error), central differences."""
    h = 1e-6
    for k in range(3):
        a = np.zeros(3)
        a[k] = h
        S = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        ep = _peer_euler((np.eye(3) + S) @ C)
        em = _peer_euler((np.eye(3) - S) @ C)
        H[row, k] = (ep[which] - em[which]) / (2.0 * h)


@njit(cache=True)
def _peer_mag(x, P, C, mb, mag, field):
    """Magnetic vector: m_b = C_bn^T f_n + mb, H = [C^T [f_n x], 0, I]."""
    f = field
    Fx = np.array([[0.0, -f[2], f[1]], [f[2], 0.0, -f[0]], [-f[1], f[0], 0.0]])
    H = np.zeros((3, 9))
    H[:, 0:3] = C.T @ Fx
    H[:, 6:9] = np.eye(3)
    y = mag - (C.T @ f + mb)
    return _peer_update(x, P, y, H, np.eye(3) * 300.0**2, 16.3)


@njit(cache=True)
def _peer_air(x, P, C, tas, alpha, beta, hdot, ny, nz):
    """Air-data pitch asin(hdot/V) + alpha cos(roll) + beta sin(roll), load-factor roll
    atan2(ny, nz) (coordinated, steady flight): two scalar updates."""
    roll, pitch, _ = _peer_euler(C)
    H = np.zeros((1, 9))
    if tas > 20.0 and abs(hdot) < tas:
        theta = math.asin(hdot / tas) + alpha * math.cos(roll) + beta * math.sin(roll)
        _peer_euler_rows(C, H, 0, 1)
        _peer_update(x, P, np.array([theta - pitch]), H, np.eye(1) * 0.02**2, 9.0)
    if math.isfinite(ny) and math.isfinite(nz) and abs(ny) < 0.2:
        phi = math.atan2(-ny, -nz) if nz < 0.0 else math.atan2(ny, nz)
        d = phi - roll
        d = math.atan2(math.sin(d), math.cos(d))
        _peer_euler_rows(C, H, 0, 0)
        _peer_update(x, P, np.array([d]), H, np.eye(1) * 0.03**2, 9.0)


@njit(cache=True)
def peer_run(t, gyro, mag, tas, alpha, beta, hdot, nf, field):
    """The peer over N frames: (N, 3) roll, pitch, heading (rad)."""
    n = t.shape[0]
    out = np.full((n, 3), np.nan)
    C = np.eye(3)
    bias = np.zeros(3)
    mb = np.zeros(3)
    x = np.zeros(9)
    P = np.diag(np.array([0.1, 0.1, 1.0, 1e-5, 1e-5, 1e-5, 1e6, 1e6, 1e6]))
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        C[:, :] = _peer_rk2(C, gyro[k] - bias, dt)
        _peer_predict(P, C, dt, 1e-6, 1e-12, 1.0)
        if math.isfinite(mag[k, 0]):
            if _peer_mag(x, P, C, mb, mag[k], field[k]):
                _peer_fold(C, bias, mb, x)
        if math.isfinite(tas[k]) and math.isfinite(alpha[k]) and math.isfinite(hdot[k]):
            _peer_air(x, P, C, tas[k], alpha[k], beta[k], hdot[k], nf[k, 1], nf[k, 2])
            _peer_fold(C, bias, mb, x)
        out[k, 0], out[k, 1], out[k, 2] = _peer_euler(C)
    return out


# ----------------------------------------------------------------------------- children


class _Profile:
    """numba:compile listener: exclusive compile CPU and argument types per kernel."""

    def __init__(self):
        self.stack, self.cpu, self.count, self.sigs = [], collections.Counter(), collections.Counter(), {}

    def on_start(self, ev):
        now = time.process_time()
        if self.stack:
            self.cpu[self.stack[-1][0]] += now - self.stack[-1][1]
        f = ev.data["dispatcher"].py_func
        name = f"{f.__module__.split('.')[-1]}.{f.__name__}"
        self.count[name] += 1
        self.sigs.setdefault(name, []).append([str(a) for a in ev.data["args"]])
        self.stack.append([name, now])

    def on_end(self, ev):
        now = time.process_time()
        name, t0 = self.stack.pop()
        self.cpu[name] += now - t0
        if self.stack:
            self.stack[-1][1] = now

    def report(self, top):
        n = sum(self.count.values())
        print(f"compiled {len(self.cpu)} kernels, {n} specializations; the {top} costliest (CPU s, exclusive):")
        for name, s in self.cpu.most_common(top):
            print(f"  {s:6.2f}  x{self.count[name]}  {name}")
        for name, sigs in self.sigs.items():
            if len(sigs) < 2:
                continue
            print(f"  {name} compiled {len(sigs)} times; arguments that differ:")
            for i in range(max(len(s) for s in sigs)):
                types = [s[i] if i < len(s) else "-" for s in sigs]
                if len(set(types)) > 1:
                    print(f"    arg {i}: " + " | ".join(x[-60:] for x in types))


def _child(which, data, profile, top):
    with open(data, "rb") as fh:
        s, field = pickle.load(fh)
    from sahrs._numba import init_target

    init_target()  # numba's CPU target loaded before the clock starts, for both
    prof = None
    if profile:
        from numba.core import event

        prof = _Profile()
        listener = type("L", (event.Listener,), {"on_start": prof.on_start, "on_end": prof.on_end})()
        event.register("numba:compile", listener)
    if which == "sahrs":
        from sahrs.estimator import run_batch

        t0 = time.process_time()
        run_batch(s)
        cpu = time.process_time() - t0
    else:
        args = (s.time_s, s.gyro_b, s.mag_b_nT, s.tas_m_s, s.alpha, s.beta, s.baro_alt_rate_m_s, s.load_factor_b, field)
        args = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in args)
        t0 = time.process_time()
        peer_run(*args)
        cpu = time.process_time() - t0
    print(f"CPU {cpu:.3f}")
    if prof is not None:
        prof.report(top)
    return 0


def _cold(which, data, profile=False, top=15):
    """CPU seconds of the first call in a new process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, __file__, "--child", which, "--data", str(data), "--top", str(top)]
        if profile:
            cmd.append("--profile")
        out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    lines = out.splitlines()
    return float(lines[0].split()[1]), "\n".join(lines[1:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="cold runs of each, alternating (best kept)")
    ap.add_argument("--profile", action="store_true", help="per-kernel compile CPU of the sahrs run")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--child", choices=("sahrs", "peer"), help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return _child(args.child, args.data, args.profile, args.top)

    from sahrs.bench.simulate import simulate
    from sahrs.estimator import driver

    rec = simulate("tour", 1, duration_s=60.0)
    field = driver.reference_field(rec.sensors)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "record.pkl"
        data.write_bytes(pickle.dumps((rec.sensors, field)))
        best = {"sahrs": math.inf, "peer": math.inf}
        for r in range(args.repeat):
            for which in ("peer", "sahrs"):
                cpu, text = _cold(which, data, args.profile and which == "sahrs" and r == 0, args.top)
                print(f"run {r + 1}: {which:5s} cold first call {cpu:6.2f} s CPU", flush=True)
                if text:
                    print(text, flush=True)
                best[which] = min(best[which], cpu)
    ratio = best["sahrs"] / best["peer"]
    print(f"\nsahrs cold first run_batch: {best['sahrs']:.2f} s CPU; the peer's (simple numba EKF): "
          f"{best['peer']:.2f} s CPU; sahrs/peer {ratio:.2f}x (target <= 0.6x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
