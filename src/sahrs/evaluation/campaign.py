"""Monte Carlo: simulate, run and evaluate many seeds; percentiles of every error figure.

Each run is independent and picklable (:func:`one_run`: scenario and seed in, figures
out), so it runs on a local process pool (default) or on an existing Dask distributed
cluster (``scheduler="tcp://host:8786"``; optional extra ``sahrs[dask]``). A run that
raises is recorded with its error and counted as failed; the campaign goes on.

Percentiles over the runs are taken conservatively (``method="higher"``: the value of
an actual run at or above the percentile), so ``inf`` (an unbounded error, a recovery
that never happened) propagates honestly.
"""

from __future__ import annotations

import math
import os
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from sahrs.errors import InputError

__all__ = ["RunOutcome", "CampaignResult", "one_run", "run_campaign", "SUMMARY_FIGURES", "PERCENTILES"]

PERCENTILES = (50.0, 95.0, 100.0)

#: Length (s) of the flight flown before a pool starts, to load the kernels once.
_WARMUP_S = 20.0

#: The figures summarized by a campaign (those the requirements judge).
SUMMARY_FIGURES = (
    "calm.rms.roll",
    "calm.rms.pitch",
    "calm.rms.heading",
    "calm.max.roll",
    "calm.max.pitch",
    "calm.max.heading",
    "hard.max.roll",
    "hard.max.pitch",
    "hard.max.rotation_vertical",
    "recovery.max_s",
    "consistency.roll",
    "consistency.pitch",
    "consistency.heading",
)


@dataclass(frozen=True)
class RunOutcome:
    """One seed's figures (deg, s or dimensionless; NaN when not formed)."""

    seed: int
    figures: dict
    paper_pass: bool
    target_pass: bool
    seconds: float
    error: str | None = None


@dataclass(frozen=True)
class CampaignResult:
    scenario: str
    runs: tuple
    duration_s: float | None
    seconds: float
    notes: tuple = field(default=())

    @property
    def failed_runs(self) -> tuple:
        return tuple(r for r in self.runs if r.error is not None)

    def percentiles(self, figures=SUMMARY_FIGURES, q=PERCENTILES) -> dict:
        """figure -> tuple of percentiles over the successful runs (NaN runs left out)."""
        out = {}
        ok = [r for r in self.runs if r.error is None]
        for f in figures:
            vals = np.array([r.figures.get(f, math.nan) for r in ok], dtype=float)
            vals = vals[~np.isnan(vals)]
            out[f] = tuple(float(np.percentile(vals, p, method="higher")) if vals.size else math.nan for p in q)
        return out

    def table(self) -> str:
        """The percentile table with the paper's limits and our targets."""
        from sahrs.evaluation.requirements import PAPER, TARGETS
        from sahrs.evaluation.tables import fmt

        ok = [r for r in self.runs if r.error is None]
        pct = self.percentiles()
        paper = {r.figure: r for r in PAPER}
        target = {r.figure: r for r in TARGETS}
        lines = [
            f"campaign: scenario {self.scenario}, {len(self.runs)} runs "
            f"({len(self.failed_runs)} failed to run), {self.seconds:.0f} s wall",
            f"{'figure':<28} {'p50':>7} {'p95':>7} {'max':>7}   {'paper':>7} {'target':>9}  {'runs within target':>18}",
        ]
        for f, (p50, p95, pmax) in pct.items():
            vals = [r.figures.get(f, math.nan) for r in ok]
            t = target.get(f)
            if t is not None:
                # consistency: the limits widened per run (sahrs.evaluation.consistency)
                lim_t = [r.figures.get(f + ".upper", t.limit_for(r.figures.get("heading_scale", 1.0))) for r in ok]
                low_t = [r.figures.get(f + ".lower", t.lower) for r in ok]
                within = sum(
                    1 for v, lt, lo in zip(vals, lim_t, low_t) if not math.isnan(v) and v <= lt and (lo is None or v >= lo)
                )
                n_formed = sum(1 for v in vals if not math.isnan(v))
                tgt = f"{t.lower:g}-{t.limit:g}" if t.lower is not None else f"{t.limit:g}"
                tgt += "*" if t.heading_scaled else ""
                within_s = f"{within}/{n_formed}"
            else:
                tgt, within_s = "", ""
            pp = paper.get(f)
            lines.append(
                f"{f:<28} {fmt(p50):>7} {fmt(p95):>7} {fmt(pmax):>7}   "
                f"{(f'{pp.limit:g}' if pp else ''):>7} {tgt:>9}  {within_s:>18}"
            )
        n_paper = sum(r.paper_pass for r in ok)
        n_target = sum(r.target_pass for r in ok)
        lines.append(f"runs meeting the paper's requirements: {n_paper}/{len(self.runs)}; all targets: {n_target}/{len(self.runs)}")
        lines.append("* heading targets scaled in each run by max(1, 18000 nT / H) of its flight")
        for r in self.failed_runs:
            lines.append(f"  seed {r.seed} failed: {r.error}")
        for n in self.notes:
            lines.append(f"note: {n}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        def num(x):
            return x if isinstance(x, (int, bool)) or (isinstance(x, float) and math.isfinite(x)) else None

        return {
            "scenario": self.scenario,
            "duration_s": self.duration_s,
            "seconds": self.seconds,
            "percentiles": {f: dict(zip(("p50", "p95", "max"), map(num, v))) for f, v in self.percentiles().items()},
            "runs": [
                {
                    "seed": r.seed,
                    "paper_pass": r.paper_pass,
                    "target_pass": r.target_pass,
                    "seconds": r.seconds,
                    "error": r.error,
                    "figures": {k: num(v) for k, v in r.figures.items()},
                }
                for r in self.runs
            ],
            "notes": list(self.notes),
        }


def one_run(scenario: str, seed: int, duration_s: float | None = None, calibration=None,
            skip_s: float = 120.0, sensors: str = "default") -> RunOutcome:
    """Simulate one flight, run the estimator, evaluate. Never raises: errors are recorded."""
    t0 = time.perf_counter()
    try:
        from sahrs.bench import simulate
        from sahrs.estimator import run_batch
        from sahrs.evaluation.evaluate import evaluate

        record = simulate(scenario, seed, duration_s=duration_s, sensors=sensors)
        est = run_batch(record.sensors, calibration=calibration)
        res = evaluate(est, record, skip_s=skip_s, name=f"{scenario} seed {seed}")
        figures = {k: float(v) for k, v in res.figures().items()}
        figures["heading_scale"] = res.heading_scale
        return RunOutcome(int(seed), figures, res.paper_pass, res.target_pass, time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a campaign records a broken run and goes on
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
        if not isinstance(exc, InputError):
            tb = traceback.extract_tb(exc.__traceback__)
            if tb:
                msg += f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})"
        return RunOutcome(int(seed), {}, False, False, time.perf_counter() - t0, msg)


def run_campaign(
    scenario: str,
    runs: int,
    *,
    seed0: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    duration_s: float | None = None,
    calibration=None,
    skip_s: float = 120.0,
    sensors: str = "default",
    progress: bool = True,
    run=one_run,
    connect_timeout_s: float = 10.0,
) -> CampaignResult:
    """Run seeds ``seed0 .. seed0 + runs - 1`` of ``scenario``; see :func:`one_run`.

    Parameters
    ----------
    scenario : str
        A :mod:`sahrs.bench` scenario (calm, hard, mixed, long).
    runs : int
    seed0 : int
    workers : int, optional
        Local processes (default: the number of CPUs); 1 runs in this process. With a pool,
        a short flight is flown here first (loading the numba kernels once, for the
        workers forked after it), then every seed runs in the pool.
    scheduler : str, optional
        Address of a running Dask distributed scheduler; the runs go there instead.
    duration_s : float, optional
        Flight length (default: the scenario's).
    calibration : Calibration, optional
        Magnetic calibration used by every run.
    progress : bool
        A tqdm progress bar.
    run : callable
        The task (default :func:`one_run`); must be picklable for pools and Dask.
    connect_timeout_s : float
        How long to wait for the Dask scheduler before giving up (user error).
    """
    _check_arguments(runs, workers, seed0, duration_s, skip_s, sensors)
    seeds = [int(seed0) + k for k in range(int(runs))]
    args = dict(duration_s=duration_s, calibration=calibration, skip_s=skip_s, sensors=sensors)
    bar = _bar(len(seeds), f"{scenario} runs", progress)
    t0 = time.perf_counter()
    outcomes: dict[int, RunOutcome] = {}

    def done(o: RunOutcome):
        outcomes[o.seed] = o
        if bar is not None:
            bar.update(1)
            n_fail = sum(1 for x in outcomes.values() if not x.paper_pass)
            bar.set_postfix_str(f"paper FAIL {n_fail}")

    try:
        if scheduler:
            note = _run_dask(scheduler, connect_timeout_s, run, scenario, seeds, args, done)
        else:
            note = _run_local(workers, run, scenario, seeds, args, done)
    finally:
        if bar is not None:
            bar.close()
    ordered = tuple(outcomes[s] for s in seeds)
    errors = {o.error for o in ordered}
    if len(errors) == 1 and None not in errors:
        kind, _, message = errors.pop().partition(": ")
        if kind in ("InputError", "OutOfRangeError"):  # the same user error in every run: the arguments
            raise InputError(f"every run failed: {message}")
    return CampaignResult(scenario, ordered, duration_s, time.perf_counter() - t0, (note,))


def _check_arguments(runs, workers, seed0, duration_s, skip_s, sensors):
    """The campaign's arguments, refused as user errors before any run starts."""
    if runs < 1:
        raise InputError(f"--runs must be at least 1, not {runs}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, not {workers}")
    if seed0 < 0:
        raise InputError(f"--seed0 must be >= 0, not {seed0}")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration-s must be a finite number of seconds > 0, not {duration_s:g}")
    if not (math.isfinite(skip_s) and skip_s >= 0):
        raise InputError(f"--skip-s must be a finite number of seconds >= 0, not {skip_s:g}")
    if duration_s is not None and skip_s >= duration_s:
        raise InputError(f"--skip-s {skip_s:g} s leaves nothing of the {duration_s:g} s flights to evaluate")
    from sahrs.bench.family import is_family

    if isinstance(sensors, str) and not is_family(sensors):  # a family is drawn per seed
        from sahrs.bench.sensors import load_sensor_config

        load_sensor_config(sensors)  # a bad preset or file is a user error, not a failure of every run


def _run_dask(scheduler, connect_timeout_s, run, scenario, seeds, args, done):
    """Every seed on the Dask cluster at ``scheduler``; ``done`` gets each outcome."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise InputError("--scheduler needs Dask distributed (pip install 'sahrs[dask]')") from exc
    try:
        client = Client(scheduler, timeout=connect_timeout_s)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from exc
    try:
        futures = [client.submit(run, scenario, s, pure=False, **args) for s in seeds]
        for fut in as_completed(futures):
            done(fut.result())
    finally:
        client.close()
    return f"ran on the Dask cluster at {scheduler}"


def _run_local(workers, run, scenario, seeds, args, done):
    """Every seed in this process (one worker) or on a local process pool."""
    n_workers = min(workers or (os.cpu_count() or 1), len(seeds))
    if n_workers == 1:
        for s in seeds:
            done(run(scenario, s, **args))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # A short flight here first: it loads the numba kernels (compiling and caching
        # them on an empty cache) once, and the forked workers inherit them loaded; its
        # result is not kept. Then every seed runs in the pool.
        run(scenario, seeds[0], **dict(args, duration_s=_WARMUP_S, skip_s=0.0))
        with ProcessPoolExecutor(max_workers=n_workers) as pool:
            futs = [pool.submit(run, scenario, s, **args) for s in seeds]
            for fut in as_completed(futs):
                done(fut.result())
    return f"ran on {n_workers} local process{'es' if n_workers > 1 else ''}"


def _bar(total, desc, progress):
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit="run")
