"""Plain-text tables printed by the CLI (evaluate, compare, campaign, demo)."""

from __future__ import annotations

import math

__all__ = ["fmt", "format_evaluation", "format_error_table", "format_requirement_table", "verdict"]


_SEGMENT_SOURCE = {
    "record": "from the record",
    "classified": "classified by load factor, rates and attitude",
    "record+classified": "from the record, unlabelled samples classified",
}


def fmt(x, digits: int = 2) -> str:
    """A number for a table: ``-`` for NaN, ``inf`` for unbounded."""
    if x is None:
        return "-"
    x = float(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf"
    return f"{x:.{digits}f}"


def verdict(passed) -> str:
    return {True: "PASS", False: "FAIL", None: "N/A"}[passed]


def _limit_text(check) -> str:
    req = check.requirement
    unit = {"deg": "", "s": " s", "": ""}[req.unit]
    if check.lower is not None:
        return f"{check.lower:.2g}-{check.limit:.2g}{unit}"
    return f"<= {check.limit:.3g}{unit}"


def format_requirement_table(result) -> str:
    """One row per figure: value, the paper's limit and verdict, our target and verdict."""
    rows = {}
    order = []
    for c in result.checks:
        key = c.requirement.figure
        if key not in rows:
            rows[key] = {"text": c.requirement.text, "unit": c.requirement.unit, "value": c.value}
            order.append(key)
        rows[key][c.requirement.source] = c
    lines = [f"{'requirement':<46} {'value':>8}   {'paper':<16} {'target'}"]
    for key in order:
        r = rows[key]
        unit = {"deg": " (deg)", "s": " (s)", "": ""}[r["unit"]]
        cells = []
        for src in ("paper", "target"):
            c = r.get(src)
            if c is None:
                cells.append(f"{'':<16}")
            else:
                txt = f"{_limit_text(c)} {verdict(c.passed)}"
                cells.append(f"{txt:<16}")
        lines.append(f"{r['text'] + unit:<46} {fmt(r['value']):>8}   {cells[0]} {cells[1]}".rstrip())
    by_note: dict[str, list[str]] = {}
    for c in result.checks:
        shown = c.passed is not True or c.requirement.figure.startswith("consistency.")  # widened limits
        if c.note and shown and c.requirement.text not in by_note.setdefault(c.note, []):
            by_note[c.note].append(c.requirement.text)
    for note, texts in by_note.items():
        lines.append(f"  {'N/A' if note.startswith('no ') and 'estimate' not in note else 'note'}: {note} ({', '.join(texts)})")
    return "\n".join(lines)


def format_error_table(results: dict, segments=("calm", "hard")) -> str:
    """The error table of several evaluations (one row per estimator and segment).

    ``results`` maps a label (e.g. ``"sahrs"``, ``"imufusion"``) to an EvaluationResult.
    """
    head = (
        f"{'filter':<16} {'segment':<8} {'roll rms':>8} {'max':>7} {'pitch rms':>9} {'max':>7} "
        f"{'head rms':>8} {'max':>7} {'rot max':>7}  paper  target"
    )
    lines = [head, "-" * len(head)]
    for label, res in results.items():
        for seg in segments:
            st = res.segments[seg]
            if st.n == 0:
                continue
            lines.append(
                f"{label:<16} {seg:<8} {fmt(st.roll.rms_deg):>8} {fmt(st.roll.max_deg):>7} "
                f"{fmt(st.pitch.rms_deg):>9} {fmt(st.pitch.max_deg):>7} {fmt(st.heading.rms_deg):>8} "
                f"{fmt(st.heading.max_deg):>7} {fmt(st.rotation.max_deg):>7}  "
                f"{'PASS' if res.paper_pass else 'FAIL':<6} {'PASS' if res.target_pass else 'FAIL'}"
            )
    return "\n".join(lines)


def format_evaluation(result) -> str:
    """Everything ``sahrs evaluate`` prints for one evaluation."""
    head = (
        f"evaluation{': ' + result.name if result.name else ''} against {result.reference_kind} "
        f"(segments {_SEGMENT_SOURCE.get(result.segment_source, result.segment_source)}; "
        f"errors from {result.skip_s:g} s; roll/heading not counted above {result.vertical_deg:g} deg pitch)"
    )
    lines = [head, f"heading targets x{result.heading_scale:.2f} ({result.heading_scale_note})", ""]
    lines.append(
        f"{'segment':<8} {'time s':>7} {'roll rms':>8} {'max':>7} {'pitch rms':>9} {'max':>7} "
        f"{'head rms':>8} {'max':>7} {'rot rms':>7} {'max':>7} {'vert s':>6} {'missing':>7}"
    )
    for name, st in result.segments.items():
        if st.n == 0:
            lines.append(f"{name:<8} {'(none)':>7}")
            continue
        dt = st.duration_s / st.n if st.n else 0.0
        lines.append(
            f"{name:<8} {st.duration_s:7.0f} {fmt(st.roll.rms_deg):>8} {fmt(st.roll.max_deg):>7} "
            f"{fmt(st.pitch.rms_deg):>9} {fmt(st.pitch.max_deg):>7} {fmt(st.heading.rms_deg):>8} "
            f"{fmt(st.heading.max_deg):>7} {fmt(st.rotation.rms_deg):>7} {fmt(st.rotation.max_deg):>7} "
            f"{st.n_vertical * dt:6.0f} {st.missing:7d}"
        )
    lines.append("")
    if result.recoveries:
        lines.append("after each hard segment (max error in the following minute, recovery time):")
        lines.append(f"  {'hard s':>15} {'roll':>6} {'pitch':>6} {'head':>6} {'rot':>6} {'back after s':>12}")
        for r in result.recoveries:
            rec = "never" if math.isinf(r.recovery_s) else f"{r.recovery_s:.1f}"
            lines.append(
                f"  {r.hard_start_s:7.0f}-{r.hard_end_s:<7.0f} {fmt(r.max_roll_deg, 1):>6} "
                f"{fmt(r.max_pitch_deg, 1):>6} {fmt(r.max_heading_deg, 1):>6} "
                f"{fmt(r.max_rotation_deg, 1):>6} {rec:>12}"
            )
    else:
        lines.append("after each hard segment: no hard segment ended after start-up")
    cons = ", ".join(f"{a} {fmt(v)}" for a, v in result.consistency.items())
    lines.append(f"consistency (rms of error / reported sigma, 1 is ideal): {cons}")
    lines.append("")
    lines.append(format_requirement_table(result))
    lines.append("")
    lines.append(
        f"paper requirements: {'PASS' if result.paper_pass else 'FAIL'}   "
        f"targets: {'PASS' if result.target_pass else 'FAIL'}"
    )
    return "\n".join(lines)
