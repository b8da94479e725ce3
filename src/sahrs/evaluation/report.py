"""The HTML report: one self-contained page (plots embedded as base64 PNG), readable offline.

A report is a list of :class:`Section` (title + HTML body), so that other parts can add
their own (the INS monitor's alarms, a campaign's percentiles) without touching this
module: build the sections, append yours, and call :func:`write_report`.

Sections built here, for one flight (:func:`flight_sections`):

* summary: PASS/FAIL of the paper's requirements and of our targets;
* the paper's Figures 1-3 analogues: estimated roll, pitch, heading against the reference;
* errors with the reported ±1σ/±3σ bands, and the rotation-angle error;
* gyro-bias and magnetic-bias estimates (truth dashed in simulation);
* a timeline of which measurements were used or rejected (status codes of
  :class:`sahrs.estimator.Status`) with the normalized innovations;
* the requirement table (paper and targets side by side) and the per-segment figures;
* optional: the calibration summary (:func:`calibration_section`), the peer comparison
  (:func:`comparison_section`), the INS monitor's alarms and injected faults
  (:func:`monitor_section`), any table of events (:func:`table_section`).
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sahrs.evaluation.tables import _SEGMENT_SOURCE, fmt, verdict

__all__ = [
    "Section",
    "flight_sections",
    "requirement_table_html",
    "segment_table_html",
    "calibration_section",
    "comparison_section",
    "table_section",
    "monitor_section",
    "render_html",
    "write_report",
    "build_report",
]


@dataclass(frozen=True)
class Section:
    """One part of the page. ``body`` is HTML (already escaped where it holds user text)."""

    title: str
    body: str
    id: str = ""


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#1d3557;color:#fff;padding:16px 28px}
header h1{margin:0;font-size:22px} header p{margin:4px 0 0;opacity:.85;font-size:13px}
main{max-width:1120px;margin:0 auto;padding:10px 28px 40px}
nav{font-size:13px;margin:10px 0} nav a{margin-right:12px;color:#1d3557}
section{background:#fff;border:1px solid #e3e3e3;border-radius:6px;padding:12px 18px;margin:14px 0}
h2{font-size:18px;margin:4px 0 10px;color:#1d3557} h3{font-size:15px;margin:12px 0 6px}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:right} th{background:#f0f3f7}
td.l,th.l{text-align:left}
.PASS{color:#0a7d28;font-weight:600} .FAIL{color:#c0161b;font-weight:700} .NA{color:#888}
.badge{display:inline-block;padding:3px 10px;border-radius:12px;margin-right:8px;font-weight:600;color:#fff}
.badge.PASS{background:#2a9d45;color:#fff} .badge.FAIL{background:#c0161b;color:#fff}
img{max-width:100%;height:auto;display:block;margin:6px 0}
figure{margin:0 0 8px}
.note{font-size:12px;color:#555}
"""


def _e(text) -> str:
    return html.escape(str(text))


def _cell(passed) -> str:
    v = verdict(passed)
    cls = "NA" if v == "N/A" else v
    return f'<td class="{cls}">{v}</td>'


def _img(fig, alt: str) -> str:
    from sahrs.evaluation.plots import to_data_uri

    uri = to_data_uri(fig)
    fig.clear()
    return f'<img alt="{_e(alt)}" src="{uri}">'


# ---------------------------------------------------------------------------------------
def requirement_table_html(result) -> str:
    """The requirement table: value, the paper's limit and verdict, the target and verdict."""
    rows: dict[str, dict] = {}
    for c in result.checks:
        r = rows.setdefault(c.requirement.figure, {"text": c.requirement.text, "unit": c.requirement.unit, "value": c.value})
        r[c.requirement.source] = c
    out = [
        '<table class="requirements"><tr><th class="l">requirement</th><th>value</th>'
        "<th>paper limit</th><th>paper</th><th>target</th><th>target</th><th class=\"l\">note</th></tr>"
    ]
    for fig, r in rows.items():
        unit = {"deg": " (deg)", "s": " (s)", "": ""}[r["unit"]]
        cells = []
        notes = []
        for src in ("paper", "target"):
            c = r.get(src)
            if c is None:
                cells.append("<td></td><td></td>")
                continue
            lim = f"{c.lower:.2g}–{c.limit:.2g}" if c.lower is not None else f"≤ {c.limit:.3g}"
            cells.append(f"<td>{lim}</td>{_cell(c.passed)}")
            if c.note:
                notes.append(c.note)
        out.append(
            f'<tr><td class="l">{_e(r["text"] + unit)}</td><td>{fmt(r["value"])}</td>{"".join(cells)}'
            f'<td class="l note">{_e("; ".join(sorted(set(notes))))}</td></tr>'
        )
    out.append("</table>")
    return "".join(out)


def segment_table_html(result) -> str:
    """Per-segment rms/max errors and the minute after each hard segment."""
    out = [
        "<table><tr><th class=\"l\">segment</th><th>time (s)</th><th>roll rms</th><th>roll max</th>"
        "<th>pitch rms</th><th>pitch max</th><th>heading rms</th><th>heading max</th>"
        "<th>rotation rms</th><th>rotation max</th><th>near vertical (s)</th><th>missing</th></tr>"
    ]
    for name, st in result.segments.items():
        dt = st.duration_s / st.n if st.n else 0.0
        out.append(
            f'<tr><td class="l">{_e(name)}</td><td>{st.duration_s:.0f}</td>'
            + "".join(
                f"<td>{fmt(getattr(st, a).rms_deg)}</td><td>{fmt(getattr(st, a).max_deg)}</td>"
                for a in ("roll", "pitch", "heading", "rotation")
            )
            + f"<td>{st.n_vertical * dt:.0f}</td><td>{st.missing}</td></tr>"
        )
    out.append("</table><p class=\"note\">Errors in degrees; roll and heading not counted where "
               f"|pitch| &gt; {result.vertical_deg:g}° (the rotation angle stands in there). "
               "The minute after each hard segment is judged separately (below), not in the calm figures.</p>")
    if result.recoveries:
        out.append(
            "<h3>After each hard segment</h3><table><tr><th>hard from (s)</th><th>to (s)</th>"
            "<th>roll max</th><th>pitch max</th><th>heading max</th><th>rotation max</th><th>back inside calm maxima after (s)</th></tr>"
        )
        for r in result.recoveries:
            rec = "never" if math.isinf(r.recovery_s) else f"{r.recovery_s:.1f}"
            out.append(
                f"<tr><td>{r.hard_start_s:.0f}</td><td>{r.hard_end_s:.0f}</td><td>{fmt(r.max_roll_deg)}</td>"
                f"<td>{fmt(r.max_pitch_deg)}</td><td>{fmt(r.max_heading_deg)}</td><td>{fmt(r.max_rotation_deg)}</td><td>{rec}</td></tr>"
            )
        out.append("</table>")
    cons = ", ".join(f"{a} {fmt(v)}" for a, v in result.consistency.items())
    out.append(f'<p>Consistency (rms of error / reported σ; 1 is ideal, 0.5–2 required): {cons}</p>')
    return "".join(out)


def _badges(result) -> str:
    p = "PASS" if result.paper_pass else "FAIL"
    t = "PASS" if result.target_pass else "FAIL"
    return f'<span class="badge {p}">paper requirements {p}</span><span class="badge {t}">targets {t}</span>'


def flight_sections(est, record, result, *, label: str = "", key: str = "flight", figure_start: int = 1) -> list[Section]:
    """The sections of one evaluated flight (see the module docstring)."""
    from sahrs.evaluation import plots

    series = result.series
    ref_label = "truth" if result.reference_kind == "truth" else "INS"
    prefix = f"{label}: " if label else ""
    sections = [
        Section(
            f"{prefix}summary",
            f"<p>{_badges(result)}</p><p class=\"note\">Reference: {_e(ref_label)}; segments "
            f"{_SEGMENT_SOURCE.get(result.segment_source, result.segment_source)}; "
            f"errors counted from {result.skip_s:g} s; heading targets ×{result.heading_scale:.2f} "
            f"({_e(result.heading_scale_note)}).</p>" + requirement_table_html(result),
            f"{key}-summary",
        )
    ]
    figs = []
    for k, axis in enumerate(("roll", "pitch", "heading")):
        caption = f"Figure {figure_start + k}. {axis.capitalize()} estimate ({ref_label} dashed)"
        img = _img(plots.attitude_figure(series, axis, reference_label=ref_label, figure_no=figure_start + k), caption)
        figs.append(f"<figure>{img}<figcaption class=\"note\">{_e(caption)}</figcaption></figure>")
    sections.append(
        Section(
            f"{prefix}attitude and heading against {ref_label} (paper Figures 1–3)",
            "".join(figs) + '<p class="note">Hard maneuvering shaded orange; the start-up not counted shaded grey.</p>',
            f"{key}-attitude",
        )
    )
    sections.append(
        Section(
            f"{prefix}errors and reported uncertainty",
            _img(plots.error_figure(series), "errors with sigma bands")
            + '<p class="note">Estimate minus reference (black) inside the estimator\'s reported ±1σ (dark) and '
            "±3σ (light) bands; about 68 % and 99.7 % of the error should fall inside them. "
            "Bottom: the attitude error as one rotation angle (defined in vertical flight too).</p>",
            f"{key}-errors",
        )
    )
    sections.append(Section(f"{prefix}errors per segment", segment_table_html(result), f"{key}-segments"))
    gb = getattr(est, "gyro_bias_b", None)
    mb = getattr(est, "mag_bias_b_nT", None)
    if gb is not None and mb is not None:
        true_gb = record.truth.gyro_bias_b if record.truth is not None else None
        sections.append(
            Section(
                f"{prefix}bias estimates",
                _img(plots.bias_figure(est.time_s, gb, mb, true_gyro_bias_b=true_gb,
                                       true_time_s=record.sensors.time_s), "bias estimates"),
                f"{key}-biases",
            )
        )
    status = getattr(est, "status", None)
    if status is not None:
        st = np.asarray(status)
        groups = _measurement_groups()
        counts = "".join(
            f"<tr><td class=\"l\">{_e(g)}</td>"
            + "".join(f"<td>{100.0 * np.mean(st[:, k] == c):.1f}</td>" for c in sorted(plots.STATUS_NAMES))
            + "</tr>"
            for k, g in enumerate(groups)
        )
        table = (
            "<table><tr><th class=\"l\">measurement</th>"
            + "".join(f"<th>{_e(plots.STATUS_NAMES[c])} %</th>" for c in sorted(plots.STATUS_NAMES))
            + "</tr>"
            + counts
            + "</table>"
        )
        sections.append(
            Section(
                f"{prefix}measurements used and rejected",
                _img(
                    plots.status_figure(
                        est.time_s, st, getattr(est, "nis", None), groups, fault_spans=_fault_spans(est, record)
                    ),
                    "measurement timeline",
                )
                + '<p class="note">Each column of the strip is a short time bin coloured by its most frequent status '
                "other than “no sample” (a sensor slower than the 30 Hz frame is not missing). Below: the normalized "
                "innovation squared of each update formed. Table: share of frames in each status.</p>"
                + table,
                f"{key}-measurements",
            )
        )
    return sections


def _measurement_groups():
    try:
        from sahrs.estimator import MEASUREMENTS

        return tuple(MEASUREMENTS)
    except ImportError:
        return ("mag", "pitch", "roll")


def calibration_section(calibration, *, title: str = "magnetic detector calibration", outcome=None) -> Section:
    """Summary of a :class:`sahrs.calibration.Calibration` (paper §5): parameters with 1σ.

    ``outcome`` (optional) is a calibration result with ``stored`` and ``reasons``.
    """
    p = np.asarray(calibration.params, dtype=float)
    cov = np.asarray(calibration.covariance, dtype=float)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) if cov.shape == (12, 12) else np.full(12, np.nan)
    names = ["bias x", "bias y", "bias z"] + [f"x{k}" for k in range(4, 13)]
    kinds = ["nT"] * 3 + ["scale"] * 3 + ["misalignment"] * 6
    rows = []
    for k in range(12):
        if k < 3:
            val, sig, unit = f"{p[k]:.1f}", f"{sd[k]:.1f}", "nT"
        else:
            val, sig, unit = f"{p[k] * 1e3:.2f}", f"{sd[k] * 1e3:.2f}", "‰"
        rows.append(
            f"<tr><td class=\"l\">x{k + 1}</td><td class=\"l\">{_e(names[k] if k < 3 else kinds[k])}</td>"
            f"<td>{val}</td><td>{sig}</td><td class=\"l\">{unit}</td></tr>"
        )
    prov = getattr(calibration, "provenance", {}) or {}
    prov_rows = "".join(f"<tr><td class=\"l\">{_e(k)}</td><td class=\"l\">{_e(_short(v))}</td></tr>" for k, v in prov.items())
    body = [f"<p>Kind: <b>{_e(calibration.kind)}</b>.</p>"]
    if outcome is not None:
        stored = getattr(outcome, "stored", None)
        reasons = getattr(outcome, "reasons", ()) or ()
        body.append(
            f"<p>Stored: <b>{'yes' if stored else 'no'}</b>"
            + (f" ({_e('; '.join(map(str, reasons)))})" if reasons else "")
            + "</p>"
        )
    body.append(
        "<table><tr><th class=\"l\">state</th><th class=\"l\">meaning</th><th>value</th><th>1σ</th><th class=\"l\">unit</th></tr>"
        + "".join(rows)
        + "</table>"
    )
    if prov_rows:
        body.append("<h3>Provenance</h3><table>" + prov_rows + "</table>")
    return Section(title, "".join(body), "calibration")


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (dict, list, tuple)):
        s = json.dumps(v, default=str)
        return s if len(s) <= 300 else s[:297] + "..."
    return str(v)


def comparison_section(results: dict, *, notes=(), title: str = "comparison with common AHRS filters",
                       key: str = "comparison", plot: bool = True) -> Section:
    """The same error table for sahrs and each peer filter (``label -> EvaluationResult``)."""
    head = (
        "<tr><th class=\"l\">filter</th><th class=\"l\">segment</th><th>roll rms</th><th>roll max</th>"
        "<th>pitch rms</th><th>pitch max</th><th>heading rms</th><th>heading max</th><th>rotation max</th>"
        "<th>paper</th><th>target</th></tr>"
    )
    rows = []
    for label, res in results.items():
        for seg in ("calm", "hard"):
            st = res.segments[seg]
            if st.n == 0:
                continue
            rows.append(
                f"<tr><td class=\"l\">{_e(label)}</td><td class=\"l\">{seg}</td>"
                f"<td>{fmt(st.roll.rms_deg)}</td><td>{fmt(st.roll.max_deg)}</td>"
                f"<td>{fmt(st.pitch.rms_deg)}</td><td>{fmt(st.pitch.max_deg)}</td>"
                f"<td>{fmt(st.heading.rms_deg)}</td><td>{fmt(st.heading.max_deg)}</td>"
                f"<td>{fmt(st.rotation.max_deg)}</td>{_cell(res.paper_pass)}{_cell(res.target_pass)}</tr>"
            )
    body = '<table class="comparison">' + head + "".join(rows) + "</table>"
    if plot and results:
        from sahrs.evaluation import plots

        body += _img(plots.comparison_figure(results), "sahrs and the peers against the reference")
        body += ('<p class="note">The peers take the load factor (the accelerometer) as the direction of '
                 "gravity: in a sustained coordinated turn it points along the body z axis and they show wings "
                 "level; their heading errors follow from that tilt error.</p>")
    if notes:
        body += "<ul class=\"note\">" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>"
    return Section(title, body, key)


def table_section(title: str, columns, rows, *, intro: str = "", key: str = "") -> Section:
    """A generic table section (e.g. monitor alarms and faults): ``rows`` of cell values."""
    head = "".join(f"<th class=\"l\">{_e(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td class=\"l\">{_e(_short(v))}</td>" for v in r) + "</tr>" for r in rows)
    html_ = (f"<p>{_e(intro)}</p>" if intro else "") + f"<table><tr>{head}</tr>{body}</table>"
    if not rows:
        html_ += "<p class=\"note\">none</p>"
    return Section(title, html_, key or title.lower().replace(" ", "-"))


def _fault_spans(est, record) -> list:
    """Injected-fault spans of a simulated record (``meta["fault"]``), on the estimates' time base."""
    from sahrs.evaluation import plots

    labels = (record.meta or {}).get("fault")
    if labels is None or len(labels) != len(record.sensors.time_s):
        return []
    return plots.label_spans(record.sensors.time_s, labels)


def monitor_section(est, record, *, key: str = "monitor", label: str = "") -> Section | None:
    """INS cross-monitoring alarms (:func:`sahrs.monitor.ins_monitor.monitor_ins`) and injected faults.

    None when the record has no INS attitude (nothing to monitor) and no fault list.
    """
    from sahrs.evaluation import plots

    rows = []
    notes = []
    figure = ""
    spans = _fault_spans(est, record)
    if record.ins is not None and len(record.ins.roll) == len(est.time_s):
        try:
            from sahrs.monitor.ins_monitor import monitor_ins
        except ImportError:
            monitor_ins = None
            notes.append("INS monitor not available in this installation")
        if monitor_ins is not None:
            try:
                res = monitor_ins(est, record.ins, omega_b=record.sensors.gyro_b)
                rows = [(f"{e.time_s:.2f}", e.kind, re.sub(r"^t=\s*[-+\d.]+ s\s+", "", e.describe())) for e in res.events]
                failed = np.asarray(res.ins_failed, dtype=bool)
                figure = _img(plots.monitor_figure(res, fault_spans=spans), "INS monitor timeline")
                notes.append(
                    f"{len(rows)} event(s); INS declared failed or invalid during {100.0 * failed.mean():.1f} % of the flight"
                    if rows else "no alarm: the INS and the SAHRS agreed throughout"
                )
            except Exception as exc:  # noqa: BLE001 - a report section must not sink the report
                notes.append(f"INS monitor could not run: {type(exc).__name__}: {exc}")
    faults = (record.meta or {}).get("faults") or []
    if record.ins is None and not faults and not spans:
        return None
    body = figure + "".join(f"<p class=\"note\">{_e(n)}</p>" for n in notes)
    if rows:
        body += table_section("", ["time (s)", "event", "description"], rows).body
    if faults:
        body += "<h3>Injected faults (simulation)</h3>" + table_section(
            "", ["fault"], [(json.dumps(f, default=str),) for f in faults]).body
    elif spans:
        body += "<h3>Injected faults (simulation)</h3>" + table_section(
            "", ["start (s)", "end (s)", "fault"], [(f"{a:.2f}", f"{b:.2f}", lab) for a, b, lab in spans]).body
    prefix = f"{label}: " if label else ""
    return Section(f"{prefix}INS monitor alarms and faults", body, key)


def render_html(title: str, sections, *, subtitle: str = "") -> str:
    """The whole page, one string (no external resource)."""
    from sahrs import __version__

    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    ids = []
    parts = []
    for k, sec in enumerate(sections):
        sid = sec.id or f"s{k}"
        while sid in ids:
            sid += "_"
        ids.append(sid)
        parts.append(f'<section id="{_e(sid)}"><h2>{_e(sec.title)}</h2>{sec.body}</section>')
    nav = "".join(f'<a href="#{_e(i)}">{_e(s.title)}</a>' for i, s in zip(ids, sections))
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{_e(title)}</title>"
        f"<style>{_CSS}</style></head><body><header><h1>{_e(title)}</h1>"
        f"<p>{_e(subtitle + ' · ' if subtitle else '')}sahrs {__version__} · {stamp}</p></header>"
        f"<main><nav>{nav}</nav>{''.join(parts)}</main></body></html>\n"
    )


def write_report(out_dir, sections, *, title: str = "sahrs report", subtitle: str = "", files: dict | None = None) -> Path:
    """Write ``out_dir/index.html`` (and ``files``: name -> str/bytes) atomically; return the page's path.

    The folder appears whole or not at all (:func:`sahrs.io.atomic.atomic_dir`); an
    existing one is replaced only by a complete new one.
    """
    from sahrs.io.atomic import atomic_dir

    page = render_html(title, sections, subtitle=subtitle)
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)  # a report folder is for sharing, not private like a temp dir
        (tmp / "index.html").write_text(page, encoding="utf-8")
        for name, content in (files or {}).items():
            target = tmp / name
            if isinstance(content, bytes):
                target.write_bytes(content)
            else:
                target.write_text(content, encoding="utf-8")
    return out_dir / "index.html"


def build_report(
    est,
    record,
    result,
    *,
    calibration=None,
    calibration_outcome=None,
    comparison: dict | None = None,
    comparison_notes=(),
    extra_sections=(),
    label: str = "",
    monitor: bool = True,
) -> list[Section]:
    """All the sections of a one-flight report, in page order; append your own before writing.

    With ``monitor`` (default) and a record that has INS attitude, the INS cross-monitor
    runs and its alarms are listed (with any injected faults of a simulation).
    """
    sections = flight_sections(est, record, result, label=label)
    if comparison:
        sections.insert(1, comparison_section(comparison, notes=comparison_notes))
    if monitor:
        sec = monitor_section(est, record, label=label)
        if sec is not None:
            sections.append(sec)
    if calibration is not None:
        sections.append(calibration_section(calibration, outcome=calibration_outcome))
    sections.extend(extra_sections)
    return sections
