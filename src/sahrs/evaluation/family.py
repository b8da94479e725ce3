"""Acceptance over families: the estimator over many simulated flights and every real log.

A *plan* lists flights (:class:`FlightSpec`: scenario, duration, sensor family, record
faults such as holes and clock jumps). Each flight has its own seed, and the seeds come
in two disjoint pools (:data:`SPLITS`): **tuning** seeds, on which an estimator may be
tuned, and **acceptance** seeds, on which it is judged and never tuned. The same plan
flown on the two pools gives two families with the same kinds of flight.

Per flight (:func:`run_flight`): simulate, run :func:`sahrs.estimator.run_batch` on the
sensors, :func:`sahrs.evaluation.evaluate` against the truth (errors from ``skip_s`` =
120 s), and from its error series:

* the calm rms and max per axis (``calm.rms.<axis>``, ``calm.max.<axis>``) as
  :func:`evaluate` gives them, except that on a flight with discontinuities the first
  :data:`SETTLE_S` after each (:func:`settling_mask`) are left out: the filter may be
  re-aligning there (infinite sigma), and those frames are judged by the after-gap
  figures below instead (``calm.settling_excluded_frames``: how many were left out);

* ``share3.<axis>``: the share of evaluated frames with ``|error| <= 3 sigma`` (a frame
  without an estimate counts as outside; roll and heading not counted near vertical
  flight, as in :func:`evaluate`);
* ``sigma_median.<axis>``: the median finite reported sigma over those frames (deg): an
  honest sigma must not be bought with a useless one;
* ``nan_after_first``: estimate rows with a NaN angle after the first complete one;
* for each discontinuity of the time axis (a hole or a clock jump: a step above
  :data:`GAP_S`): ``gap.z_at_once.<axis>``, the largest ``|error| / sigma`` in the first
  :data:`AT_ONCE_S` after it, and ``gap.max_after_60s.<axis>``, the largest error
  from 60 s after it for :data:`AFTER_WINDOW_S` (calm frames), to be inside the calm
  maxima.

Flights miss targets (:func:`target_misses`): the calm and hard targets of
:data:`sahrs.evaluation.requirements.TARGETS` (heading scaled by 18,000 nT / H), on
``mixed`` flights also half the paper's limits (:data:`sahrs.evaluation.requirements.PAPER`:
"twice better than the paper"), the 3-sigma share (>= 99 % of frames per axis), no NaN
after the first estimate, and after each discontinuity ``z <= 3`` at once and the calm
maxima 60 s later.

Real logs (:func:`run_real_logs`): every log under a folder that :func:`sahrs.io.logs.read_log`
reads, replayed as recorded (:func:`sahrs.evaluation.replay.replay`, no options), with the
3-sigma share against the log's own autopilot/INS attitude (target >= 95 %).

:func:`summarize` gives the distribution over the flights of a split (median, 95th
percentile and worst; percentiles as in :mod:`sahrs.evaluation.campaign`: the value of an
actual flight), :func:`format_report` the markdown tables of ``scripts/family_acceptance.py``.
"""

from __future__ import annotations

import math
import os
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from sahrs.errors import InputError
from sahrs.evaluation.evaluate import AXES

__all__ = [
    "SPLITS",
    "PLANS",
    "FlightSpec",
    "FlightOutcome",
    "LogOutcome",
    "family_plan",
    "run_flight",
    "run_family",
    "flight_figures",
    "share_within",
    "time_gaps",
    "settling_mask",
    "target_misses",
    "run_real_logs",
    "summarize",
    "format_report",
]


SPLITS = {"tuning": 0, "acceptance": 100_000}
"""First seed of each pool: a plan's flight ``i`` has seed ``SPLITS[split] + i``."""

GAP_S = 1.0
"""A time step longer than this (s) is a discontinuity (a hole or a clock jump)."""
AT_ONCE_S = 10.0
"""Window after a discontinuity in which the error must be inside 3 sigma (s)."""
SETTLE_S = 60.0
"""Time after a discontinuity from which the calm maxima must hold (s)."""
AFTER_WINDOW_S = 240.0
"""Length of the window judged from ``SETTLE_S`` after a discontinuity (s)."""
SHARE_TARGET_SIM = 0.99
SHARE_TARGET_REAL = 0.95


@dataclass(frozen=True)
class FlightSpec:
    """One flight of a plan (the seed is given by the split)."""

    kind: str
    scenario: str
    duration_s: float | None = None
    faults: tuple = ()
    sensors: str = "random"

    def label(self, seed: int) -> str:
        d = "" if self.duration_s is None else f" {self.duration_s / 60:g} min"
        return f"{self.kind} ({self.scenario}{d}) seed {seed}"


def _hole(start_s, minutes):
    return {"kind": "record_hole", "start_s": float(start_s), "duration_s": 60.0 * minutes}


_BASELINE = (
    FlightSpec("calm", "calm", 600.0),
    FlightSpec("calm", "calm", 600.0),
    FlightSpec("hard", "hard"),
    FlightSpec("hard-start", "hard-start"),
    FlightSpec("hard-start", "hard-start"),
    FlightSpec("mixed", "mixed", 1200.0),
    FlightSpec("mixed", "mixed", 1200.0),
    FlightSpec("long", "long", 5400.0),
    FlightSpec("hole 3 min", "calm", 1200.0, (_hole(420.0, 3),)),
    FlightSpec("hole 5 min", "calm", 1500.0, (_hole(420.0, 5),)),
    FlightSpec("clock jump", "calm", 900.0, ({"kind": "clock_jump", "start_s": 450.0, "size": 300.0},)),
    FlightSpec("long + hole", "long", 3600.0, (_hole(1800.0, 3),)),
)

_SMOKE = (
    FlightSpec("tour", "tour", 300.0),
    FlightSpec("hole 1 min", "tour", 420.0, (_hole(200.0, 1),)),
    FlightSpec("clock jump", "tour", 360.0, ({"kind": "clock_jump", "start_s": 200.0, "size": 300.0},)),
)

PLANS = {"baseline": _BASELINE, "smoke": _SMOKE}
"""``baseline``: 12 JSBSim flights of every kind (calm, hard, hard-start, mixed, 90-minute
long, 3- and 5-minute holes, a 300 s clock jump, a 60-minute flight with a hole), about
5 flight hours; ``smoke``: three short kinematic flights (a hole, a jump) for tests."""


def family_plan(plan: str = "baseline", split: str = "acceptance", n: int | None = None):
    """``[(seed, FlightSpec)]`` of a plan on a split's seeds (the first ``n`` flights)."""
    if plan not in PLANS:
        raise InputError(f"unknown plan {plan!r}; choose from {', '.join(PLANS)}")
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}; choose from {', '.join(SPLITS)}")
    specs = PLANS[plan] if n is None else PLANS[plan][: int(n)]
    return [(SPLITS[split] + i, spec) for i, spec in enumerate(specs)]


# ------------------------------------------------------------------------------ figures
def share_within(err, sigma, mask, k: float = 3.0) -> float:
    """Share of the frames of ``mask`` with ``|err| <= k sigma`` (NaN error or sigma: outside).

    An infinite sigma (the estimator says it does not know the angle) counts as within.
    NaN when ``mask`` is empty.
    """
    err = np.asarray(err, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    mask = np.asarray(mask, dtype=bool)
    n = int(mask.sum())
    if n == 0:
        return math.nan
    with np.errstate(invalid="ignore"):
        ok = np.abs(err[mask]) <= k * sigma[mask]
    return float(np.count_nonzero(ok) / n)


def time_gaps(time_s, gap_s: float = GAP_S) -> list[tuple[float, float]]:
    """``(before_s, after_s)`` of every time step longer than ``gap_s``."""
    t = np.asarray(time_s, dtype=float)
    k = np.flatnonzero(np.diff(t) > gap_s)
    return [(float(t[i]), float(t[i + 1])) for i in k]


def _nan_after_first(est) -> int:
    ang = np.column_stack([np.asarray(getattr(est, a), dtype=float) for a in AXES])
    fin = np.all(np.isfinite(ang), axis=1)
    if not fin.any():
        return int(fin.shape[0])
    first = int(np.argmax(fin))
    return int(np.count_nonzero(~fin[first:]))


def flight_figures(est, result) -> dict:
    """Figures of one evaluated flight: ``result.figures()`` plus the 3-sigma shares,
    the NaN count and the discontinuity figures (module docstring)."""
    from sahrs.evaluation.requirements import calm_maxima_deg

    fig = {k: float(v) for k, v in result.figures().items()}
    fig["heading_scale"] = float(result.heading_scale)
    s = result.series
    base = s.evaluated
    for a in AXES:
        m = base if a == "pitch" else base & ~s.vertical
        fig[f"share3.{a}"] = share_within(s.error[a], s.sigma[a], m)
        sg = np.asarray(s.sigma[a], dtype=float)[m]
        sg = sg[np.isfinite(sg)]
        fig[f"sigma_median.{a}"] = float(np.degrees(np.median(sg))) if sg.size else math.nan
    fig["nan_after_first"] = float(_nan_after_first(est))
    t = s.time_s
    gaps = time_gaps(t)
    fig["gaps"] = float(len(gaps))
    calm_max = calm_maxima_deg(result.heading_scale)
    if gaps:
        _calm_without_settling(fig, s, gaps)
    for j, (_, after) in enumerate(gaps):
        nxt = gaps[j + 1][0] if j + 1 < len(gaps) else math.inf
        at_once = (t >= after) & (t < min(after + AT_ONCE_S, nxt + 1e-9))
        later = (t >= after + SETTLE_S) & (t < min(after + SETTLE_S + AFTER_WINDOW_S, nxt + 1e-9))
        later &= s.segment == "calm"
        for a in AXES:
            ok = ~s.vertical if a != "pitch" else np.ones(t.shape, dtype=bool)
            with np.errstate(invalid="ignore", divide="ignore"):
                z = np.abs(s.error[a]) / s.sigma[a]
            zs = z[at_once & ok]
            zs = np.where(np.isnan(zs), np.inf, zs)
            fig[f"gap{j + 1}.z_at_once.{a}"] = float(zs.max()) if zs.size else math.nan
            e = np.degrees(np.abs(s.error[a][later & ok]))
            e = np.where(np.isnan(e), np.inf, e)
            fig[f"gap{j + 1}.max_after_60s.{a}"] = float(e.max()) if e.size else math.nan
            fig[f"gap{j + 1}.limit_after_60s.{a}"] = float(calm_max[a])
    return fig


def settling_mask(time_s, gaps, settle_s: float = SETTLE_S) -> np.ndarray:
    """Frames in the first ``settle_s`` after each discontinuity ``(before_s, after_s)``
    (:func:`time_gaps`); the window ends early at the next discontinuity."""
    t = np.asarray(time_s, dtype=float)
    m = np.zeros(t.shape, dtype=bool)
    for j, (_, after) in enumerate(gaps):
        end = after + settle_s
        if j + 1 < len(gaps):
            end = min(end, gaps[j + 1][0] + 1e-9)
        m |= (t >= after) & (t < end)
    return m


def _calm_without_settling(fig: dict, s, gaps) -> None:
    """The calm rms and max (``calm.rms.<axis>``, ``calm.max.<axis>``) again without the
    first :data:`SETTLE_S` after each discontinuity: those frames are judged by the
    after-gap figures (at once within 3 sigma, the calm maxima from ``SETTLE_S`` on)."""
    from sahrs.evaluation.evaluate import _stats

    err = s.error
    missing = ~(np.isfinite(err["roll"]) & np.isfinite(err["pitch"]) & np.isfinite(err["heading"]))
    calm = s.evaluated & (s.segment == "calm") & ~s.after_hard & ~settling_mask(s.time_s, gaps)
    for a in AXES + ("rotation",):
        m = calm & ~s.vertical if a in ("roll", "heading") else calm
        st = _stats(err[a], m, missing)
        fig[f"calm.rms.{a}"] = st.rms_deg
        fig[f"calm.max.{a}"] = st.max_deg
    fig["calm.settling_excluded_frames"] = float(np.count_nonzero(
        s.evaluated & (s.segment == "calm") & ~s.after_hard & settling_mask(s.time_s, gaps)))  # fmt: skip


def target_misses(fig: dict, share_target: float = SHARE_TARGET_SIM, *, mixed: bool = False) -> list[str]:
    """The targets a flight's figures miss, one short text each (empty: none missed).

    ``mixed``: also half the paper's limits (the mixed-flight target).
    """
    from sahrs.evaluation.requirements import PAPER, TARGETS

    misses = []
    scale = fig.get("heading_scale", 1.0)
    for req in TARGETS:
        if not req.figure.startswith(("calm.", "hard.")):
            continue
        v = fig.get(req.figure, math.nan)
        lim = req.limit_for(scale)
        if not math.isnan(v) and v > lim:
            misses.append(f"{req.figure} {v:.2f} > {lim:.2f}")
    if mixed:
        for req in PAPER:
            v = fig.get(req.figure, math.nan)
            if not math.isnan(v) and v > 0.5 * req.limit:
                misses.append(f"{req.figure} {v:.2f} > {0.5 * req.limit:g} (half the paper's)")
    for a in AXES:
        v = fig.get(f"share3.{a}", math.nan)
        if not math.isnan(v) and v < share_target:
            misses.append(f"3-sigma {a} {100 * v:.1f} % < {100 * share_target:g} %")
    if fig.get("nan_after_first", 0) > 0:
        misses.append(f"NaN estimates after the first: {int(fig['nan_after_first'])}")
    for j in range(int(fig.get("gaps", 0))):
        for a in AXES:
            z = fig.get(f"gap{j + 1}.z_at_once.{a}", math.nan)
            if not math.isnan(z) and z > 3.0:
                misses.append(f"gap {j + 1} {a} {z:.1f} sigma at once > 3")
            e = fig.get(f"gap{j + 1}.max_after_60s.{a}", math.nan)
            lim = fig.get(f"gap{j + 1}.limit_after_60s.{a}", math.inf)
            if not math.isnan(e) and e > lim:
                misses.append(f"gap {j + 1} {a} {e:.1f} deg 60 s after > {lim:.2f}")
    return misses


# ------------------------------------------------------------------------------ running
@dataclass(frozen=True)
class FlightOutcome:
    """One flight of a family (figures as :func:`flight_figures`; error: the run failed)."""

    seed: int
    kind: str
    scenario: str
    label: str
    place: tuple
    duration_s: float
    figures: dict
    misses: tuple
    seconds: float
    error: str | None = None


def cache_name(seed: int, spec: FlightSpec) -> str:
    """File name of a flight's simulated record in a record cache (:func:`simulated_record`):
    the seed and everything of the spec that the simulation reads."""
    import hashlib
    import json

    key = json.dumps([spec.scenario, spec.duration_s, list(spec.faults), spec.sensors], sort_keys=True)
    return f"{spec.scenario}-{seed}-{hashlib.sha1(key.encode()).hexdigest()[:12]}.pkl"


def simulated_record(seed: int, spec: FlightSpec, cache_dir=None):
    """The flight's record (:func:`sahrs.bench.simulate`); with ``cache_dir``, read from it
    when there and stored there otherwise (pickle, for re-running estimators on the same
    flights; delete the folder when the bench changes)."""
    import pickle

    from sahrs.bench import simulate

    path = None if cache_dir is None else os.path.join(cache_dir, cache_name(seed, spec))
    if path is not None and os.path.exists(path):
        with open(path, "rb") as fh:
            return pickle.load(fh)
    record = simulate(spec.scenario, seed, duration_s=spec.duration_s, sensors=spec.sensors,
                      faults=list(spec.faults) or None)
    if path is not None:
        from sahrs.io.atomic import atomic_write

        os.makedirs(cache_dir, exist_ok=True)
        with atomic_write(path, "wb", encoding=None) as fh:
            pickle.dump(record, fh)
    return record


def run_flight(seed: int, spec: FlightSpec, *, skip_s: float = 120.0, settings=None, cache_dir=None) -> FlightOutcome:
    """Simulate (or read from ``cache_dir``: :func:`simulated_record`), estimate and evaluate
    one flight. Never raises: a failure is recorded."""
    t0 = time.process_time()
    label = spec.label(seed)
    try:
        from sahrs.estimator import run_batch
        from sahrs.evaluation.evaluate import evaluate

        record = simulated_record(seed, spec, cache_dir)
        est = run_batch(record.sensors, settings=settings)
        res = evaluate(est, record, skip_s=skip_s, name=label)
        fig = flight_figures(est, res)
        t = record.sensors.time_s
        place = (float(record.meta["start_lat_deg"]), float(record.meta["start_lon_deg"]))
        misses = target_misses(fig, mixed=spec.scenario == "mixed")
        return FlightOutcome(seed, spec.kind, spec.scenario, label, place, float(t[-1] - t[0]), fig,
                             tuple(misses), time.process_time() - t0)
    except Exception as exc:  # noqa: BLE001 - a family records a broken flight and goes on
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
        tb = traceback.extract_tb(exc.__traceback__)
        if tb and not isinstance(exc, InputError):
            msg += f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})"
        return FlightOutcome(seed, spec.kind, spec.scenario, label, (math.nan, math.nan), math.nan, {}, (),
                             time.process_time() - t0, msg)


def run_family(flights, *, skip_s: float = 120.0, settings=None, progress=None, cache_dir=None) -> list[FlightOutcome]:
    """Run ``[(seed, FlightSpec)]`` one after the other; ``progress(i, n, outcome)`` after each."""
    out = []
    for i, (seed, spec) in enumerate(flights):
        o = run_flight(seed, spec, skip_s=skip_s, settings=settings, cache_dir=cache_dir)
        out.append(o)
        if progress is not None:
            progress(i + 1, len(flights), o)
    return out


@dataclass(frozen=True)
class LogOutcome:
    """One real log replayed as recorded (shares of frames within 3 sigma of the reference)."""

    name: str
    frames: int
    counted: int
    share3: dict
    errors_rms_deg: dict
    nan_after_first: int
    seconds: float
    error: str | None = None
    notes: tuple = field(default_factory=tuple)


def _log_entries(folder, maps):
    """(name, path, column map or None, why not readable or None) of every log in
    ``folder``. An entry with a column map in ``maps`` (by its name) is read through it: a
    folder the map cannot read as one table is taken file by file (one log a maneuver)."""
    from sahrs.io.colmap import read_mapped
    from sahrs.io.logs import detect_format

    out = []
    for entry in sorted(os.listdir(folder)):
        path = os.path.join(folder, entry)
        if entry.lower().endswith((".md", ".txt")):
            continue
        cmap = (maps or {}).get(entry)
        if cmap is not None:
            try:
                read_mapped(path, cmap)
            except InputError:
                if os.path.isdir(path):
                    out += [(f"{entry}/{f}", os.path.join(path, f), cmap, None) for f in sorted(os.listdir(path))
                            if _mapped(os.path.join(path, f), cmap)]  # fmt: skip
                    continue
            out.append((entry, path, cmap, None))
            continue
        try:
            detect_format(path)
        except InputError as exc:
            out.append((entry, path, None, str(exc)))
            continue
        out.append((entry, path, None, None))
    return out


def _mapped(path, cmap) -> bool:
    """Can the column map read this file (the maneuver files of a folder, not its notes)?"""
    from sahrs.io.colmap import read_mapped

    try:
        read_mapped(path, cmap)
    except InputError:
        return False
    return True


def run_real_logs(folder, *, maps=None, progress=None) -> list[LogOutcome]:
    """Replay every log under ``folder`` (module docstring), the tables named in ``maps``
    (entry name -> column map file) through their maps; entries the readers do not know
    are reported with the reader's message."""
    import numpy as np

    from sahrs.evaluation.replay import replay
    from sahrs.io.logs import read_log

    out = []
    entries = _log_entries(folder, maps)
    for i, (name, path, cmap, why) in enumerate(entries):
        t0 = time.process_time()
        if why is not None:
            out.append(LogOutcome(name, 0, 0, {}, {}, 0, 0.0, f"not read: {why}"))
        else:
            try:
                res = replay(read_log(path, column_map=cmap))
                est = res.estimates
                counted = np.asarray(res.counted, dtype=bool)
                shares, rms = {}, {}
                for j, a in enumerate(AXES):
                    if res.errors.get(a) is None:  # heading not observable (no magnetometer)
                        continue
                    m = counted & np.isfinite(np.asarray(getattr(est, f"{a}_sigma"), dtype=float)) if a == "heading" else counted
                    shares[a] = share_within(res.error_series[:, j], getattr(est, f"{a}_sigma"), m)
                    rms[a] = float(res.errors[a].rms_deg)
                out.append(LogOutcome(name, int(res.frames), int(counted.sum()), shares, rms, _nan_after_first(est),
                                      time.process_time() - t0, None, tuple(res.notes)))
            except Exception as exc:  # noqa: BLE001 - reported per log
                out.append(LogOutcome(name, 0, 0, {}, {}, 0, time.process_time() - t0,
                                      f"{type(exc).__name__}: {exc}".splitlines()[0]))
        if progress is not None:
            progress(i + 1, len(entries), out[-1])
    return out


# ------------------------------------------------------------------------------ summary
#: Rows of the distribution table: (label, figure, which flights, worst is the min).
_SUMMARY_ROWS = tuple(
    [(f"calm rms {a}", f"calm.rms.{a}", None, False) for a in AXES]
    + [(f"calm max {a}", f"calm.max.{a}", None, False) for a in AXES]
    + [(f"hard max {a}", f"hard.max.{a}", None, False) for a in ("roll", "pitch", "rotation_vertical")]
    + [(f"mixed: calm rms {a}", f"calm.rms.{a}", "mixed", False) for a in AXES]
    + [(f"mixed: calm max {a}", f"calm.max.{a}", "mixed", False) for a in AXES]
    + [(f"mixed: hard max {a}", f"hard.max.{a}", "mixed", False) for a in ("roll", "pitch")]
    + [(f"hard-start: hard max {a}", f"hard.max.{a}", "hard-start", False) for a in ("roll", "pitch")]
    + [(f"frames within 3 sigma, {a}", f"share3.{a}", None, True) for a in AXES]
    + [(f"median reported sigma, {a}", f"sigma_median.{a}", None, False) for a in AXES]
    + [("NaN estimates after the first", "nan_after_first", None, False)]
)


def _pct(vals, q):
    return float(np.percentile(vals, q, method="higher"))


def summarize(outcomes) -> list[dict]:
    """Distribution rows ``{label, n, median, p95, worst}`` over the flights that ran.

    For the shares within 3 sigma "worst" is the smallest and the 95th percentile the
    5th from below (the value 95 % of the flights reach).
    """
    ok = [o for o in outcomes if o.error is None]
    rows = []
    for label, fig, kind, low_worst in _SUMMARY_ROWS:
        vals = np.array([o.figures.get(fig, math.nan) for o in ok if kind is None or o.kind == kind], dtype=float)
        vals = vals[~np.isnan(vals)]
        if not vals.size:
            rows.append({"label": label, "n": 0, "median": math.nan, "p95": math.nan, "worst": math.nan})
            continue
        if low_worst:
            rows.append({"label": label, "n": int(vals.size), "median": float(np.median(vals)),
                         "p95": float(np.percentile(vals, 5.0, method="lower")), "worst": float(vals.min())})
        else:
            rows.append({"label": label, "n": int(vals.size), "median": float(np.median(vals)),
                         "p95": _pct(vals, 95.0), "worst": float(vals.max())})
    # after the discontinuities: the worst over every gap of every flight
    for what, unit in (("z_at_once", "sigma"), ("max_after_60s", "deg")):
        for a in AXES:
            vals = np.array([v for o in ok for k, v in o.figures.items()
                             if k.startswith("gap") and k.endswith(f".{what}.{a}")], dtype=float)
            vals = vals[~np.isnan(vals)]
            label = (f"after a gap: max |error|/sigma in {AT_ONCE_S:g} s, {a}" if what == "z_at_once"
                     else f"after a gap: max error {SETTLE_S:g}-{SETTLE_S + AFTER_WINDOW_S:g} s later, {a}")
            if vals.size:
                rows.append({"label": label, "n": int(vals.size), "median": float(np.median(vals)),
                             "p95": _pct(vals, 95.0), "worst": float(vals.max())})
            else:
                rows.append({"label": label, "n": 0, "median": math.nan, "p95": math.nan, "worst": math.nan})
    return rows


def _f(x, digits=2):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.{digits}f}"


def _share(x):
    return "n/a" if x is None or math.isnan(x) else f"{100 * x:.1f}"


def format_report(results: dict, logs=None) -> str:
    """Markdown: per split the distribution table and the per-flight table; then the logs.

    ``results``: split name -> list of :class:`FlightOutcome`.
    """
    lines = []
    for split, outcomes in results.items():
        n_fail = sum(o.error is not None for o in outcomes)
        n_miss = sum(bool(o.misses) for o in outcomes if o.error is None)
        hours = sum(o.duration_s for o in outcomes if o.error is None) / 3600.0
        lines += [f"### {split} seeds: {len(outcomes)} flights, {hours:.1f} flight hours, "
                  f"{n_miss} miss a target, {n_fail} failed to run", ""]
        lines += ["| figure | flights | median | p95 | worst |", "|---|---|---|---|---|"]
        for r in summarize(outcomes):
            share = r["label"].startswith("frames within")
            fmt = _share if share else (lambda v: _f(v, 0)) if r["label"].startswith("NaN") else _f
            lines.append(f"| {r['label']}{' (%)' if share else ''} | {r['n']} | {fmt(r['median'])} | "
                         f"{fmt(r['p95'])} | {fmt(r['worst'])} |")
        lines += ["", "Deg unless stated; p95 of the shares is the value 95 % of the flights reach.", ""]
        lines += ["| flight | place | calm rms r/p/h | calm max r/p/h | hard max r/p | within 3 sigma r/p/h (%) "
                  "| NaN | targets missed |", "|---|---|---|---|---|---|---|---|"]
        for o in outcomes:
            if o.error is not None:
                lines.append(f"| {o.label} | | | | | | | run failed: {o.error} |")
                continue
            g = o.figures
            place = f"{o.place[0]:.0f}, {o.place[1]:.0f}"
            calm_rms = "/".join(_f(g.get(f"calm.rms.{a}")) for a in AXES)
            calm_max = "/".join(_f(g.get(f"calm.max.{a}")) for a in AXES)
            hard = "/".join(_f(g.get(f"hard.max.{a}")) for a in ("roll", "pitch"))
            share = "/".join(_share(g.get(f"share3.{a}")) for a in AXES)
            miss = "; ".join(o.misses) if o.misses else "none"
            lines.append(f"| {o.label} | {place} | {calm_rms} | {calm_max} | {hard} | {share} | "
                         f"{int(g.get('nan_after_first', 0))} | {miss} |")
        lines.append("")
    if logs is not None:
        lines += ["### real logs, replayed as recorded (no options), against the log's autopilot/INS attitude", ""]
        lines += ["| log | frames counted | rms r/p/h (deg) | within 3 sigma r/p/h (%) | NaN | meets >= 95 % |",
                  "|---|---|---|---|---|---|"]
        for lo in logs:
            if lo.error is not None:
                lines.append(f"| {lo.name} | | | | | {lo.error} |")
                continue
            rms = "/".join(_f(lo.errors_rms_deg.get(a)) for a in AXES)
            share = "/".join(_share(lo.share3.get(a)) for a in AXES)
            meets = all(v >= SHARE_TARGET_REAL for v in lo.share3.values()) and lo.nan_after_first == 0
            lines.append(f"| {lo.name} | {lo.counted} / {lo.frames} | {rms} | {share} | {lo.nan_after_first} | "
                         f"{'yes' if meets else 'no'} |")
        lines += ["", "n/a: not observable in that log (no magnetometer: no heading figure)."]
    return "\n".join(lines)
