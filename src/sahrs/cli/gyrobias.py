"""``--gyro-bias`` and ``--gyro-bias-out``: the gyro-bias memory options of the commands that
run the estimator (``sahrs run``, ``replay``, ``monitor``; docs/estimator.md section 5a)."""

from __future__ import annotations

import sys


def add_options(p, *, output: bool = True) -> None:
    """The memory to start from and (``output``) the memory to write."""
    p.add_argument("--gyro-bias", metavar="MEMORY.json",
                   help="gyro-bias memory of an earlier run (--gyro-bias-out) as the estimator's gyro-bias prior; "
                        "default: none (zero, sigma gyro_bias_sigma_deg_s)")
    if output:
        p.add_argument("--gyro-bias-out", metavar="MEMORY.json",
                       help="write this run's gyro-bias memory (its last estimate and sigma) for the next run; "
                            "may be the --gyro-bias file (updated in place)")


def read_memory(path, settings=None):
    """The memory in ``path`` (None: none), checked against the estimator's bound of
    ``settings`` (the defaults when None); InputError naming the problem."""
    if not path:
        return None
    import math

    from sahrs.estimator import Settings
    from sahrs.estimator.memory import check_gyro_bias
    from sahrs.io.gyrobias import read_gyro_bias

    bound = math.radians((settings or Settings()).gyro_bias_max_deg_s)
    return check_gyro_bias(read_gyro_bias(path), bound)


def check_memory_output(path, *, out=None, inputs=()) -> None:
    """Before any work: ``--gyro-bias-out`` writable, not one of ``inputs`` (the memory read
    may be updated in place, so it is not among them) and not the same file as ``out``."""
    if not path:
        return
    from pathlib import Path

    from sahrs.errors import InputError
    from sahrs.io.atomic import check_output

    check_output(path, inputs=inputs, option="--gyro-bias-out")
    if out is not None and Path(path).resolve() == Path(out).resolve():
        raise InputError(f"--gyro-bias-out and --out name the same file {out}")


def write_memory(path, memory, *, source, end_time_s, command: str, quiet: bool) -> None:
    """Write ``memory`` (a :class:`~sahrs.estimator.GyroBias`, or None: the run never
    initialized or ends re-aligning, and a warning says that none is written)."""
    if memory is None:
        print(f"sahrs {command}: warning: the estimator never initialized or ends re-aligning (its bias estimate is "
              f"not trusted): no gyro-bias memory written to {path}", file=sys.stderr)
        return
    import numpy as np

    from sahrs.io.gyrobias import write_gyro_bias

    write_gyro_bias(path, memory, source=str(source), end_time_s=end_time_s)
    if not quiet:
        b, s = np.degrees(memory.bias_b), np.degrees(memory.sigma_b)
        print(f"sahrs {command}: gyro-bias memory {path}: "
              + ", ".join(f"{a} {v:+.3f} +- {e:.3f}" for a, v, e in zip("xyz", b, s)) + " deg/s", file=sys.stderr)


def last_known_time(estimates) -> float | None:
    """Time of the estimates' last frame with a known gyro-bias sigma (None: none)."""
    from sahrs.estimator.memory import last_known_frame

    k = last_known_frame(estimates)
    return None if k is None else float(estimates.time_s[k])
