"""``sahrs demo``: the whole system on simulated flights, in one command.

It takes about half a minute of CPU with the numba kernels compiled and cached, and
about three times that on the first run after an install, which compiles them
(docs/evaluation.md has the measured figures).

What it does (the paper's cycle of use, §5-§6):

1. **Calibration flight.** A 20-minute calm JSBSim flight (F-16) with an *uncalibrated* magnetic
   detector (hard iron ~2000 nT, scale ±5 %, misalignment ±2°; preset ``uncalibrated``).
   The in-flight 12-state calibration (paper §5) runs against the simulated INS and the
   storage rule decides whether to keep it.
2. **Calm flight and hard flight** with the *same* detector (same installation errors:
   one aircraft), the stored calibration applied: the 9-state EKF runs on each without
   any INS input.
3. **Evaluation** of both against the simulation truth: per-segment errors, the minute
   after the hard maneuvers, the paper's requirements and our targets.
4. **Comparison** with the AHRS filters people use (imufusion, vqf, ahrs Madgwick and
   Mahony) on both flights, when installed.
5. **Report**: ``OUT/index.html`` (self-contained), the flight records (with their
   ``.meta.json``), estimates, calibration file, ``sensors.json`` (the exact sensor
   configuration, installation seed included) and ``evaluation.json``, so that every step
   can be re-run with the ordinary commands (in the report's reproduction block, and
   printed at the end).

Exit status 0 when both flights meet the paper's requirements, 1 otherwise.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["DemoSettings", "DemoResult", "run_demo", "reproduction_commands"]


@dataclass(frozen=True)
class DemoSettings:
    """Flight lengths and seeds of the demo (shorter than the acceptance scenarios).

    ``calibration_s`` must meet the calibration's storage rule (600 s minimum by
    default); 20 minutes leave residual hard-iron errors of a few tens of nT (11 minutes:
    ~150 nT, enough to spoil the heading after hard maneuvering). ``hard_s`` None flies the
    whole hard scenario (maneuvers then >= 2 min calm).
    """

    calibration_s: float = 1200.0
    calm_s: float = 420.0
    hard_s: float | None = None
    seed: int = 2026
    unit_seed: int = 7
    sensors: str = "uncalibrated"
    compare: bool = True
    skip_s: float = 120.0


@dataclass(frozen=True)
class DemoResult:
    out: Path
    calibration_stored: bool
    calibration_reasons: tuple
    results: dict  # "calm"/"hard" -> EvaluationResult
    comparisons: dict  # "calm"/"hard" -> Comparison (may be empty)
    seconds: float
    timings: dict = field(default_factory=dict)

    @property
    def paper_pass(self) -> bool:
        return all(r.paper_pass for r in self.results.values())


def _require_extras() -> None:
    """Fail at once, in one line, when an extra the demo needs is not installed."""
    import importlib.util

    from sahrs.errors import SahrsError

    for module, extra in (("jsbsim", "sim"), ("matplotlib", "plot")):
        if importlib.util.find_spec(module) is None:
            raise SahrsError(f"sahrs demo needs {module}: pip install 'sahrs[{extra}]' (or 'sahrs[all]')")


class _SyncExecutor:
    """The executor interface, running each task at once in this process (one CPU)."""

    def submit(self, fn, *args, **kwargs):
        from concurrent.futures import Future

        fut = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def _simulate_task(scenario, seed, duration, cfg):
    """Worker: one simulated flight."""
    from sahrs.bench import simulate

    return simulate(scenario, seed, duration_s=duration, sensors=cfg)


def _warm_estimator_task(cfg) -> float:
    """Worker: run the estimator once on a short kinematic flight, so that a fresh install
    compiles (and caches) its numba kernels while the other processes fly. Returns seconds."""
    t0 = time.perf_counter()
    from sahrs.bench import simulate
    from sahrs.calibration import Calibration
    from sahrs.estimator import run_batch

    rec = simulate("level", 0, duration_s=20.0, sensors=cfg)
    run_batch(rec.sensors, calibration=Calibration.identity())
    return time.perf_counter() - t0


def _peer_task(name, sensors, calibration):
    from sahrs.evaluation.compare import run_peer

    return run_peer(name, sensors, calibration)


class _Steps:
    """One progress bar over the demo's steps (tqdm), or silence."""

    def __init__(self, total, progress, echo):
        self.bar = None
        self.echo = echo
        if progress:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, desc="sahrs demo", unit="step",
                                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} steps {elapsed}{postfix}")
            except ImportError:  # pragma: no cover
                self.bar = None

    def done(self, what):
        if self.bar is not None:
            self.bar.set_postfix_str(what)
            self.bar.update(1)

    def say(self, text):
        if self.bar is not None:
            self.bar.write(text)
        else:
            self.echo(text)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run_demo(out="sahrs-demo", settings: DemoSettings | None = None, *, progress: bool = True, echo=print,
             workers: int | None = None) -> DemoResult:
    """Run the demo and write ``out/`` atomically; see the module docstring.

    The two other flights are simulated in worker processes while this one flies the
    calibration flight and calibrates (``workers`` processes, default 2 when the machine has
    two CPUs or more; 0 runs everything here); one of them first runs the estimator once on
    a short kinematic flight so that a fresh install compiles its kernels meanwhile. The peers run in the workers while
    the report's plots are drawn here.
    """
    from sahrs.bench import simulate
    from sahrs.bench.sensors import load_sensor_config
    from sahrs.calibration.inflight import calibrate_inflight
    from sahrs.estimator import run_batch
    from sahrs.evaluation.compare import PEERS, compare_estimates, peer_available, skipped_note
    from sahrs.evaluation.evaluate import evaluate
    from sahrs.io.atomic import check_output_dir

    _require_extras()
    s = settings or DemoSettings()
    out = check_output_dir(out)  # before a minute of work: a missing folder, a file or a user's folder
    t_start = time.perf_counter()
    timings = {}
    cfg = load_sensor_config(s.sensors)
    cfg = dataclasses.replace(cfg, mag=dataclasses.replace(cfg.mag, unit_seed=s.unit_seed))  # one aircraft
    workers = (2 if (os.cpu_count() or 1) >= 2 else 0) if workers is None else workers
    peers = [p for p in PEERS if peer_available(p)] if s.compare else []
    echo(f"sahrs demo: one aircraft, magnetic detector uncalibrated (hard iron, scale, misalignment); output in {out}/")
    steps = _Steps(8 + 2 * len(peers), progress, echo)
    if workers:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    else:
        pool = _SyncExecutor()
    try:
        t0 = time.perf_counter()
        plan = (("calm", "calm", s.seed + 1, s.calm_s), ("hard", "hard", s.seed + 2, s.hard_s))
        warm = pool.submit(_warm_estimator_task, cfg)
        futures = {key: pool.submit(_simulate_task, sc, seed, dur, cfg) for key, sc, seed, dur in plan}
        cal_rec = _as_written(simulate("calm", s.seed, duration_s=s.calibration_s, sensors=cfg), "calibration")
        timings["simulate calibration flight"] = time.perf_counter() - t0
        steps.done("calibration flight simulated")
        t1 = time.perf_counter()
        cal_res = calibrate_inflight(cal_rec, None, flight="demo calibration flight")
        timings["calibrate"] = time.perf_counter() - t1
        steps.done("calibrated")
        calibration = cal_res.next_calibration
        if cal_res.stored:
            steps.say(f"in-flight calibration (paper §5): stored, used from the next flight "
                      f"(bias {', '.join(f'{b:.0f}' for b in calibration.bias_nT)} nT)")
        else:
            steps.say("in-flight calibration (paper §5): NOT stored: " + "; ".join(cal_res.reasons))

        timings["estimator warm-up (in parallel)"] = warm.result()
        flights = {}
        for key, *_ in plan:
            rec = _as_written(futures[key].result(), key)
            steps.done(f"{key} flight simulated")
            timings[f"simulate {key} flight (in parallel)"] = time.perf_counter() - t0
            t1 = time.perf_counter()
            est = run_batch(rec.sensors, calibration=calibration)
            timings[f"estimator {key}"] = time.perf_counter() - t1
            res = evaluate(est, rec, skip_s=s.skip_s, name=f"{key} flight")
            flights[key] = (rec, est, res)
            steps.done(f"{key} flight estimated")

        # peers in the workers while the plots are drawn here
        t1 = time.perf_counter()
        peer_futures = {(key, p): pool.submit(_peer_task, p, flights[key][0].sensors, calibration)
                        for key in flights for p in peers}
        sections = _sections(flights, cal_res, s, cal_rec, cfg, out)
        timings["report plots"] = time.perf_counter() - t1
        steps.done("plots drawn")
        comparisons = {}
        if s.compare:
            for key, (rec, est, _res) in flights.items():
                ests = {"sahrs": (est, timings[f"estimator {key}"])}
                for p in peers:
                    pe = peer_futures[(key, p)].result()
                    ests[p] = (pe, pe.seconds)
                    steps.done(f"{p} on the {key} flight")
                notes = [skipped_note(p) for p in PEERS if p not in peers]
                comparisons[key] = compare_estimates(rec, ests, notes=notes, calibration_given=calibration is not None,
                                                     skip_s=s.skip_s)
            timings["peers (in parallel)"] = time.perf_counter() - t1
    finally:
        pool.shutdown(wait=True, cancel_futures=True)

    t0 = time.perf_counter()
    _write_output(out, sections, comparisons, cal_rec, cal_res, flights, cfg)
    timings["write files"] = time.perf_counter() - t0
    steps.done("written")
    steps.close()
    _print_errors(flights, comparisons, s, echo)
    seconds = time.perf_counter() - t_start
    result = DemoResult(out, cal_res.stored, tuple(cal_res.reasons), {k: v[2] for k, v in flights.items()}, comparisons, seconds, timings)
    _print_verdict(result, calibration is not None, echo)
    return result


def _write_output(out, sections, comparisons, cal_rec, cal_res, flights, cfg):
    """The report page (with the comparisons after each flight's segment table) and the
    flight files, written to ``out`` atomically."""
    from sahrs.evaluation.report import comparison_section, write_report

    for key, c in comparisons.items():
        idx = next(i for i, sec in enumerate(sections) if sec.id == f"{key}-segments") + 1
        sections.insert(idx, comparison_section(c.results, notes=c.notes, key=f"{key}-comparison",
                                                title=f"{key} flight: comparison with common AHRS filters",
                                                label=f"{key} flight"))
    files = _artifacts(cal_rec, cal_res, flights, cfg)
    files["evaluation.json"] = json.dumps(
        {
            "calibration": {"stored": cal_res.stored, "reasons": list(cal_res.reasons)},
            "flights": {k: v[2].to_dict() for k, v in flights.items()},
            "comparison": {k: c.to_dict() for k, c in comparisons.items()},
        },
        indent=2,
    )
    write_report(out, sections, title="sahrs demo", subtitle="calibration, calm and hard flights", files=files)


def _print_errors(flights, comparisons, s, echo):
    """Each flight's errors per segment and requirement table, and the peer comparison."""
    from sahrs.evaluation.tables import format_error_table, format_requirement_table

    for key, (_rec, _est, res) in flights.items():
        echo("")
        echo(f"== {key} flight: errors (deg) from {s.skip_s:g} s ==")
        echo(_segment_lines(res))
        echo(format_requirement_table(res))
    for key, c in comparisons.items():
        echo("")
        echo(f"== {key} flight: sahrs and common AHRS filters (gyros + load factor as accelerometer + magnetometer) ==")
        echo(format_error_table(c.results))
        for n in c.notes:
            echo(f"note: {n}")


def _print_verdict(result, calibrated: bool, echo):
    """The paper's verdict on both flights, where the report is, and commands to re-run."""
    out = result.out
    echo("")
    echo(f"paper requirements: {'PASS' if result.paper_pass else 'FAIL'} on both flights"
         if result.paper_pass else "paper requirements: FAIL on " + ", ".join(k for k, r in result.results.items() if not r.paper_pass))
    echo(f"report: {out / 'index.html'}   ({result.seconds:.0f} s)")
    echo("re-run any step yourself, e.g. (every command: the report's reproduction block):")
    cal_opt = f" --calibration {out}/calibration.json" if calibrated else ""
    echo(f"  sahrs run {out}/hard-flight.csv{cal_opt} --out {out}/hard-estimates.csv")
    echo(f"  sahrs evaluate {out}/hard-estimates.csv --reference {out}/hard-flight.csv")
    echo(f"  sahrs compare {out}/calm-flight.csv{cal_opt}")

def reproduction_commands(out, s: DemoSettings, calibration_stored: bool) -> list[str]:
    """The ordinary ``sahrs`` commands that rebuild the demo's files, in an empty folder.

    ``OUT/sensors.json`` holds the sensor configuration with the detector's installation
    seed, so the simulated flights are the demo's to the last digit.
    """
    sensors = f"{out}/sensors.json"
    hard_len = "" if s.hard_s is None else f" --duration-s {s.hard_s:g}"
    cal = " --calibration calibration.json" if calibration_stored else ""
    lines = [
        "# in an empty folder:",
        f"# {sensors} is the preset {s.sensors!r} with the detector installation seed {s.unit_seed}",
        f"sahrs simulate --scenario calm --seed {s.seed} --duration-s {s.calibration_s:g} --sensors {sensors} "
        "--out calibration-flight.csv",
        f"sahrs simulate --scenario calm --seed {s.seed + 1} --duration-s {s.calm_s:g} --sensors {sensors} "
        "--out calm-flight.csv",
        f"sahrs simulate --scenario hard --seed {s.seed + 2}{hard_len} --sensors {sensors} --out hard-flight.csv",
        "sahrs calibrate calibration-flight.csv --out calibration.json --name 'demo calibration flight'",
    ]
    if not calibration_stored:
        lines.append("# (refused by the storage rule: exit status 3, no calibration.json; the flights run without)")
    for key in ("calm", "hard"):
        lines.append(f"sahrs run {key}-flight.csv{cal} --out {key}-estimates.csv")
        lines.append(f"sahrs evaluate {key}-estimates.csv --reference {key}-flight.csv --skip-s {s.skip_s:g}")
    lines.append(f"sahrs report hard-estimates.csv --reference hard-flight.csv{cal} --compare --out hard-report")
    return lines


def _sections(flights, cal_res, s, cal_rec=None, cfg=None, out="sahrs-demo"):
    """The report's sections (without the comparisons)."""
    from sahrs.evaluation.report import (
        Section,
        calibration_section,
        flight_sections,
        monitor_section,
        reproduction_section,
        sensor_budget_section,
    )
    from sahrs.evaluation.tables import fmt

    overview = [
        "<p>One simulated aircraft (JSBSim F-16, Gripen-like sensors), its magnetic detector "
        "uncalibrated as installed. A calibration flight teaches the in-flight calibration "
        "(paper §5), which is stored and used on the next two flights: a calm one and one with "
        "hard maneuvering (4-7 g turns, aileron rolls, a loop, a split-S, a high-alpha pull). "
        "The estimator never sees the INS; the simulation truth is the reference.</p>",
        "<table><tr><th class=\"l\">flight</th><th>length (s)</th><th>calm rms roll / pitch / heading (deg)</th>"
        "<th>hard max roll / pitch (deg)</th><th>hard max rotation (deg)</th><th>paper requirements</th>"
        "<th>targets</th></tr>",
    ]
    for key, (rec, _est, res) in flights.items():
        p = "PASS" if res.paper_pass else "FAIL"
        t = "PASS" if res.target_pass else "FAIL"
        length = rec.sensors.time_s[-1] - rec.sensors.time_s[0]
        c, h = res.segments["calm"], res.segments["hard"]
        calm = " / ".join(fmt(getattr(c, a).rms_deg) for a in ("roll", "pitch", "heading")) if c.n else "-"
        hard = " / ".join(fmt(getattr(h, a).max_deg) for a in ("roll", "pitch")) if h.n else "-"
        overview.append(f"<tr><td class=\"l\"><a href=\"#{key}-summary\">{key} flight</a></td><td>{length:.0f}</td>"
                        f"<td>{calm}</td><td>{hard}</td><td>{fmt(h.rotation.max_deg) if h.n else '-'}</td>"
                        f"<td class=\"{p}\">{p}</td><td class=\"{t}\">{t}</td></tr>")
    overview.append("</table>")
    overview.append(
        f"<p>Calibration: <b>{'stored' if cal_res.stored else 'not stored'}</b>"
        + ("" if cal_res.stored else f" ({'; '.join(cal_res.reasons)})")
        + '. Details: <a href="#calibration">calibration section</a>; every command that rebuilds these files: '
        '<a href="#reproduce">reproduction block</a>.</p>')
    sections = [Section("overview: summary and verdicts", "".join(overview), "overview")]
    sections.append(reproduction_section(
        reproduction_commands(out, s, cal_res.stored),
        seeds={"calibration flight": s.seed, "calm flight": s.seed + 1, "hard flight": s.seed + 2,
               "detector installation (sensors.json mag.unit_seed)": s.unit_seed},
        preset=f"{s.sensors} (installation seed {s.unit_seed})",
        notes=(f"The demo itself: sahrs demo --seed {s.seed} --calm-s {s.calm_s:g}"
               + ("" if s.compare else " --no-compare") + f" --out {out}",
               "The peers (sahrs report --compare) need the optional extra sahrs[peers]."),
    ))
    for key, (rec, est, res) in flights.items():
        sections.extend(flight_sections(est, rec, res, label=f"{key} flight", key=key))
        mon = monitor_section(est, rec, key=f"{key}-monitor", label=f"{key} flight")
        if mon is not None:
            sections.append(mon)
    sections.append(calibration_section(cal_res.calibration, outcome=cal_res, record=cal_rec,
                                        true_params=(cal_rec.meta or {}).get("true_calibration") if cal_rec else None,
                                        title="calibration flight: magnetic detector calibration"))
    if cfg is not None:
        sections.append(sensor_budget_section(
            cfg, intro="The same configuration on the three flights (one aircraft); the detector's installation "
                       f"errors are drawn once from seed {s.unit_seed}. File: sensors.json."))
    return sections


def _segment_lines(res) -> str:
    from sahrs.evaluation.tables import fmt

    lines = [f"{'segment':<8} {'roll rms':>8} {'max':>6} {'pitch rms':>9} {'max':>6} {'head rms':>8} {'max':>6} {'rot max':>7}"]
    for name in ("calm", "hard"):
        st = res.segments[name]
        if st.n == 0:
            continue
        lines.append(
            f"{name:<8} {fmt(st.roll.rms_deg):>8} {fmt(st.roll.max_deg):>6} {fmt(st.pitch.rms_deg):>9} "
            f"{fmt(st.pitch.max_deg):>6} {fmt(st.heading.rms_deg):>8} {fmt(st.heading.max_deg):>6} {fmt(st.rotation.max_deg):>7}"
        )
    for r in res.recoveries:
        rec = "never" if r.recovery_s == float("inf") else f"{r.recovery_s:.0f} s"
        lines.append(f"after the hard maneuvers ({r.hard_start_s:.0f}-{r.hard_end_s:.0f} s): back inside the calm maxima after {rec}")
    return "\n".join(lines)


def _as_written(record, key: str):
    """The record as its CSV file holds it (written and read back, the simulation's meta
    kept): the demo then calibrates, estimates and evaluates exactly what ``sahrs
    calibrate``, ``sahrs run`` and ``sahrs evaluate`` read from the files it writes, so the
    reproduction block's commands give the same numbers to the last digit."""
    import tempfile

    from sahrs.io.record import read_record, write_record

    with tempfile.TemporaryDirectory(prefix="sahrs-demo-") as d:
        path = Path(d) / f"{key}-flight.csv"
        write_record(path, record)
        back = read_record(path)
    return dataclasses.replace(back, meta={**(record.meta or {}), **(back.meta or {})})


def _artifacts(cal_rec, cal_res, flights, cfg=None) -> dict:
    """Flight records (and their ``.meta.json``, as ``sahrs simulate`` writes them),
    estimates, the calibration file and ``sensors.json``, as file name -> text."""
    import tempfile

    def _json_default(obj):  # numpy scalars and arrays in the meta
        if hasattr(obj, "tolist"):
            return obj.tolist()
        raise TypeError(f"not JSON-able: {type(obj).__name__}")

    files = {}
    with tempfile.TemporaryDirectory(prefix="sahrs-demo-") as d:
        d = Path(d)
        from sahrs.io.record import write_record

        records = {"calibration": cal_rec, **{k: v[0] for k, v in flights.items()}}
        for key, rec in records.items():
            write_record(d / f"{key}-flight.csv", rec)
            (d / f"{key}-flight.meta.json").write_text(json.dumps(rec.meta, indent=1, default=_json_default) + "\n")
        from sahrs.io.estimates import record_fingerprint, write_estimates

        for key, (rec, est, _res) in flights.items():  # as ``sahrs run`` writes them: the record's fingerprint
            write_estimates(d / f"{key}-estimates.csv", est, fingerprint=record_fingerprint(rec.sensors))
        from sahrs.io.calfile import save_calibration

        if cal_res.next_calibration is not None:
            save_calibration(d / "calibration.json", cal_res.next_calibration, keep_previous=False)
        if cfg is not None:
            from sahrs.bench.sensors import sensor_config_to_dict

            (d / "sensors.json").write_text(json.dumps(sensor_config_to_dict(cfg), indent=1) + "\n")
        for p in sorted(d.iterdir()):
            if p.is_file():
                files[p.name] = p.read_bytes()
    return files
