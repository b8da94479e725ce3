"""The HTML report: one self-contained page (plots embedded as base64 PNG), readable offline.

A report is a list of :class:`Section` (title + HTML body), so that other parts can add
their own (the INS monitor's alarms, a campaign's percentiles) without touching this
module: build the sections, append yours, and call :func:`write_report`.

Sections built here, for one flight (:func:`flight_sections`), in the order a flight-test
engineer reads them:

* summary: PASS/FAIL of the paper's requirements and of our targets, the requirement
  table, and the consistency of the reported sigmas with the band each is judged by;
* the flight profile: altitude, airspeed, alpha, load factor and bank, with the
  maneuvers labelled on the time axis (:func:`sahrs.evaluation.plots.profile_figure`);
* the paper's Figures 1-3 analogues: estimated roll, pitch, heading against the
  reference, drawn without false 360-degree jumps, near-vertical flight hatched;
* errors: the rotation angle first, then roll, pitch, heading with the reported
  +-1 sigma / +-3 sigma bands; the errors per segment and after each hard segment;
* gyro-bias and magnetic-bias estimates (truth dashed in simulation);
* a timeline of which measurements were used or rejected (status codes of
  :class:`sahrs.estimator.Status`) with the normalized innovations.

Optional sections: the calibration as an engineering table with residual plots
(:func:`calibration_section`), the peer comparison (:func:`comparison_section`), the INS
monitor (:func:`monitor_section`), the sensor error budget (:func:`sensor_budget_section`),
a reproduction block (:func:`reproduction_section`), any table (:func:`table_section`).

Figures are numbered when the page is rendered (:func:`render_html`), in page order; each
has its title drawn in the image (and as the image's ``alt`` text) and a caption that
says how to read it, never the title again (:func:`figure_html`). The page itself
(sections, figures, rendering, writing) is :mod:`sahrs.evaluation.page`, re-exported here.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

from sahrs.evaluation.page import Section, _e, _titled, figure_html, page_figures, render_html, write_report
from sahrs.evaluation.tables import _SEGMENT_SOURCE, fmt, verdict

__all__ = [
    "Section",
    "flight_sections",
    "figure_html",
    "page_figures",
    "consistency_table_html",
    "profile_section",
    "sensor_budget_section",
    "reproduction_section",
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


def _cell(passed) -> str:
    v = verdict(passed)
    cls = "NA" if v == "N/A" else v
    return f'<td class="{cls}">{v}</td>'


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
    return "".join(out)


def consistency_table_html(result) -> str:
    """Consistency of the reported sigmas, each axis with the band it is judged by.

    The band 1/4-2 is widened to the 99 % interval a correct sigma gives with the flight's
    number of independent errors N_eff (:mod:`sahrs.evaluation.consistency`).
    """
    bands = getattr(result, "consistency_bands", {}) or {}
    if not bands:
        cons = ", ".join(f"{a} {fmt(v)}" for a, v in result.consistency.items())
        return f'<p class="note">Consistency (rms of error / reported σ, 1 is ideal): {_e(cons)}</p>'
    rows = []
    for axis, b in bands.items():
        ok = None if not math.isfinite(b.value) else b.passed
        widened = b.lower < 0.5 or b.upper > 2.0
        rows.append(
            f'<tr><td class="l">{_e(axis)}</td><td>{fmt(b.value)}</td><td>{b.n_eff:.1f}</td>'
            f"<td>{fmt(b.lo)}–{fmt(b.hi)}</td><td>{fmt(b.lower)}–{fmt(b.upper)}"
            f"{' (widened)' if widened else ''}</td>{_cell(ok)}</tr>"
        )
    return (
        "<h3>Consistency of the reported σ</h3>"
        '<table class="consistency"><tr><th class="l">axis</th><th>rms(error / σ)</th><th>N<sub>eff</sub></th>'
        "<th>99 % interval of a correct σ</th><th>accepted</th><th>verdict</th></tr>"
        + "".join(rows)
        + "</table><p class=\"note\">1 is ideal. The target band 0.5–2 is widened to the 99 % interval that a "
        "correct σ gives with N<sub>eff</sub> independent errors: an attitude estimator's errors are correlated over "
        "minutes, so a short flight holds only a few (N<sub>eff</sub> from the autocorrelation of error / σ).</p>"
    )


def _badges(result) -> str:
    p = "PASS" if result.paper_pass else "FAIL"
    t = "PASS" if result.target_pass else "FAIL"
    return f'<span class="badge {p}">paper requirements {p}</span><span class="badge {t}">targets {t}</span>'


def _ref_label(result) -> str:
    return "truth" if result.reference_kind == "truth" else "INS"


def profile_section(record, result=None, *, label: str = "", key: str = "flight") -> Section:
    """The flight profile with the maneuvers (from the record's ``meta``) on the time axis."""
    from sahrs.evaluation import plots

    maneuvers = plots.maneuver_spans(record.meta)
    series = result.series if result is not None else None
    ref = _ref_label(result) if result is not None else "reference"
    fig = plots.profile_figure(record, series, maneuvers=maneuvers, reference_label=ref)
    how = ("the maneuver schedule flown (JSBSim bench): orange boxes are the hard maneuvers (also shaded below), "
           "blue the calm legs, grey the set-ups between maneuvers" if maneuvers else
           "the calm (blue) and hard (orange) segments the evaluation used (no maneuver schedule in this record)")
    caption = (f"Top strip: {how}. Barometric altitude, true airspeed, angle of attack and normal load factor are the "
               f"measured air data and load factor the estimator used (1 s moving average); bank is the {_e(ref)} roll.")
    prefix = f"{label}: " if label else ""
    return Section(f"{prefix}flight profile", figure_html(fig, _titled("Flight profile and maneuvers", label), caption), f"{key}-profile")


def flight_sections(est, record, result, *, label: str = "", key: str = "flight") -> list[Section]:
    """The sections of one evaluated flight (see the module docstring)."""
    sections = [
        _summary_section(result, label, key),
        profile_section(record, result, label=label, key=key),
        _attitude_section(result, label, key),
        _errors_section(result, label, key),
        Section(f"{label + ': ' if label else ''}errors per segment", segment_table_html(result), f"{key}-segments"),
    ]
    for optional in (_bias_section(est, record, label, key), _measurement_section(est, record, label, key)):
        if optional is not None:
            sections.append(optional)
    return sections


def _summary_section(result, label, key) -> Section:
    """PASS/FAIL badges, the requirement table and the consistency of the sigmas."""
    ref_label = _ref_label(result)
    prefix = f"{label}: " if label else ""
    return Section(
        f"{prefix}summary",
        f"<p>{_badges(result)}</p><p class=\"note\">Reference: {_e(ref_label)}; segments "
        f"{_SEGMENT_SOURCE.get(result.segment_source, result.segment_source)}; "
        f"errors counted from {result.skip_s:g} s; heading targets ×{result.heading_scale:.2f} "
        f"({_e(result.heading_scale_note)}).</p>" + requirement_table_html(result) + consistency_table_html(result),
        f"{key}-summary",
    )


def _attitude_section(result, label, key) -> Section:
    """Roll, pitch and heading against the reference (the paper's Figures 1-3)."""
    from sahrs.evaluation import plots

    series = result.series
    ref_label = _ref_label(result)
    prefix = f"{label}: " if label else ""
    vd = result.vertical_deg
    n_vert = int(np.sum(series.vertical))
    vert_note = (f" Hatched: |pitch| &gt; {vd:g}°, where Euler roll and heading are ill-conditioned (a loop "
                 "flips both by 180° at the vertical) and are not counted; the rotation angle of the next section is "
                 "the figure there." if n_vert else "")
    captions = {
        "roll": "The estimate is drawn as the reference plus the wrapped error, so the distance between the lines is "
                "the counted error (no false 360° jump at ±180°)." + vert_note,
        "pitch": "Pitch is defined everywhere and counted in vertical flight too.",
        "heading": "True heading on 0–360°; both lines break together where the reference crosses north, and the "
                   "distance between them is the wrapped error." + vert_note,
    }
    figs = []
    for axis in ("roll", "pitch", "heading"):
        fig = plots.attitude_figure(series, axis, reference_label=ref_label, vertical_deg=vd)
        figs.append(figure_html(fig, _titled(f"{axis.capitalize()}: sahrs estimate and {ref_label} (dashed)", label),
                                captions[axis]))
    return Section(
        f"{prefix}attitude and heading against {ref_label} (paper Figures 1–3)",
        "".join(figs) + '<p class="note">Orange: hard maneuvering; grey: the start-up, not counted.</p>',
        f"{key}-attitude",
    )


def _errors_section(result, label, key) -> Section:
    """The rotation-angle error, and each angle's error inside its reported sigma bands."""
    from sahrs.evaluation import plots

    prefix = f"{label}: " if label else ""
    return Section(
        f"{prefix}errors and reported uncertainty",
        figure_html(
            plots.error_figure(result.series, vertical_deg=result.vertical_deg),
            _titled("Attitude error: rotation angle, and roll, pitch, heading inside the reported ±1σ / ±3σ",
                    label),
            "Top: the whole attitude error as one rotation angle, defined in every attitude. Below: the wrapped "
            "error of each angle (black) against the estimator's own ±1σ (dark) and ±3σ (light); about 68 % and "
            "99.7 % of it should fall inside. Roll and heading errors are not drawn where they are not counted "
            "(hatched).",
        ),
        f"{key}-errors",
    )


def _bias_section(est, record, label, key) -> Section | None:
    """Gyro-bias and magnetic-bias estimates (truth dashed in simulation); None without them."""
    from sahrs.evaluation import plots

    prefix = f"{label}: " if label else ""
    gb = getattr(est, "gyro_bias_b", None)
    mb = getattr(est, "mag_bias_b_nT", None)
    if gb is None or mb is None:
        return None
    true_gb = record.truth.gyro_bias_b if record.truth is not None else None
    return Section(
        f"{prefix}bias estimates",
        figure_html(
            plots.bias_figure(est.time_s, gb, mb, true_gyro_bias_b=true_gb, true_time_s=record.sensors.time_s),
            _titled("Gyro-bias and residual magnetic-bias estimates", label),
            "Top: states x4–x6 in deg/s" + (", the simulated true bias dashed in the same colour" if true_gb
                                            is not None else "") +
            ". Bottom: x7–x9, the magnetic bias left after the stored calibration, in nT.",
        ),
        f"{key}-biases",
    )


def _measurement_section(est, record, label, key) -> Section | None:
    """The status timeline of the measurements with the normalized innovations; None without it."""
    from sahrs.evaluation import plots

    prefix = f"{label}: " if label else ""
    status = getattr(est, "status", None)
    if status is None:
        return None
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
        + "</table><p class=\"note\">Share of frames in each status.</p>"
    )
    return Section(
        f"{prefix}measurements used and rejected",
        figure_html(
            plots.status_figure(
                est.time_s, st, getattr(est, "nis", None), groups, fault_spans=_fault_spans(est, record)
            ),
            _titled("Measurement status and normalized innovations", label),
            "Each column of the strip is a short time bin coloured by its most frequent status other than "
            "“no sample” (a sensor slower than the 30 Hz frame is not missing). Below: the normalized "
            "innovation squared of each update formed (χ² with one degree of freedom when the model holds).",
        )
        + table,
        f"{key}-measurements",
    )


def _measurement_groups():
    try:
        from sahrs.estimator import MEASUREMENTS

        return tuple(MEASUREMENTS)
    except ImportError:
        return ("mag", "pitch", "roll")


_PARAM_TEXT = (
    ("x1", "hard-iron bias x"), ("x2", "hard-iron bias y"), ("x3", "hard-iron bias z"),
    ("x4", "scale error x (M_xx)"), ("x5", "scale error y (M_yy)"), ("x6", "scale error z (M_zz)"),
    ("x7", "misalignment M_xy"), ("x8", "misalignment M_xz"), ("x9", "misalignment M_yz"),
    ("x10", "misalignment M_yx"), ("x11", "misalignment M_zx"), ("x12", "misalignment M_zy"),
)


def _num(v, sig: int = 4) -> str:
    """A value for an engineering table: ``sig`` significant digits, no exponent for
    ordinary magnitudes, ``-`` for None/NaN."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return f"{int(v):d}"
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf"
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if -4 <= mag < 7:
        text = f"{x:.{max(0, sig - 1 - mag)}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text
    return f"{x:.{sig - 1}e}"


def _flatten(d, prefix=""):
    """Nested dicts as ``("a.b", value)`` pairs; None values left out (nothing to say)."""
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _flatten(v, key + ".")
        elif v is not None:
            yield key, v


def _value_text(v) -> str:
    if isinstance(v, (list, tuple, np.ndarray)):
        arr = list(np.ravel(np.asarray(v, dtype=object)))
        if len(arr) <= 4 and all(isinstance(x, (int, float, np.number)) for x in arr):
            return ", ".join(_num(x) for x in arr)
        if all(isinstance(x, str) for x in arr) and len(arr) <= 6:
            return "; ".join(arr)
        return f"{len(arr)} values"
    if isinstance(v, (float, int, np.number, bool)):
        return _num(v)
    return str(v)


def _kv_table(pairs, head=("item", "value")) -> str:
    rows = "".join(f'<tr><td class="l">{_e(k)}</td><td class="l">{_e(_value_text(v))}</td></tr>' for k, v in pairs)
    return f'<table><tr><th class="l">{_e(head[0])}</th><th class="l">{_e(head[1])}</th></tr>{rows}</table>'


def calibration_section(calibration, *, title: str = "magnetic detector calibration", outcome=None,
                        record=None, true_params=None, key: str = "calibration") -> Section:
    """The calibration (paper §5) as an engineering table, with residual plots.

    The twelve parameters with value, 1σ and unit (biases in nT; scale errors and
    misalignments, dimensionless, in 10⁻³ with the misalignment also as an angle), the
    simulated true values and the normalized error where ``true_params`` are known; the
    storage decision; the residual against the reference field before and after
    (``outcome``: a :class:`sahrs.calibration.CalibrationResult`); with ``record`` (the
    calibration flight) the residual over time (:func:`plots.calibration_residual_figure`).
    """
    p = np.asarray(calibration.params, dtype=float)
    cov = np.asarray(calibration.covariance, dtype=float)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) if cov.shape == (12, 12) else np.full(12, np.nan)
    truth = None if true_params is None else np.asarray(true_params, dtype=float)
    head = ('<tr><th class="l">state</th><th class="l">parameter</th><th>value</th><th>1σ</th><th class="l">unit</th>'
            "<th>as angle (deg)</th>" + ("<th>true (simulation)</th><th>error / σ</th>" if truth is not None else "")
            + "</tr>")
    rows = []
    for k, (state, text) in enumerate(_PARAM_TEXT):
        scale, unit = (1.0, "nT") if k < 3 else (1e3, "10⁻³")
        angle = f"{math.degrees(p[k]):.3f}" if k >= 6 else ""
        cells = (f'<tr><td class="l">{state}</td><td class="l">{_e(text)}</td><td>{p[k] * scale:.{1 if k < 3 else 2}f}</td>'
                 f'<td>{sd[k] * scale:.{1 if k < 3 else 2}f}</td><td class="l">{unit}</td><td>{angle}</td>')
        if truth is not None:
            z = (p[k] - truth[k]) / sd[k] if sd[k] > 0 else math.nan
            cells += f"<td>{truth[k] * scale:.{1 if k < 3 else 2}f}</td><td>{fmt(z, 1)}</td>"
        rows.append(cells + "</tr>")
    body = [f"<p>Kind: <b>{_e(calibration.kind)}</b> "
            "(model b<sub>m</sub> = b<sub>r</sub> − [x1 x2 x3]<sup>T</sup> − M b<sub>r</sub>, paper §5).</p>"]
    if outcome is not None:
        stored = getattr(outcome, "stored", None)
        reasons = getattr(outcome, "reasons", ()) or ()
        prev = getattr(outcome, "previous", None)
        body.append(
            f"<p>Storage rule: <b>{'stored, used from the next flight' if stored else 'not stored'}</b>"
            + (f" ({_e('; '.join(map(str, reasons)))})" if reasons else "")
            + ". Previous calibration: "
            + ("none (the first calibration of this detector: the filter started from its prior)" if prev is None
               else f"{_e(prev.kind)}")
            + ".</p>"
        )
    body.append('<table class="calibration">' + head + "".join(rows) + "</table>")
    if truth is not None:
        body.append('<p class="note">error / σ: (estimate − true) / 1σ; |error / σ| below 3 for every parameter '
                    "means the reported σ holds.</p>")
    if outcome is not None and getattr(outcome, "residuals_raw", None) is not None:
        res_rows = []
        for name, r in (("raw reading", outcome.residuals_raw), ("previous calibration", outcome.residuals_previous),
                        ("this calibration", outcome.residuals_after)):
            if r is None:
                continue
            res_rows.append(
                f'<tr><td class="l">{name}</td>' + "".join(f"<td>{x:.1f}</td>" for x in np.asarray(r.rms_nT, float))
                + f"<td>{r.rms_norm_nT:.1f}</td><td>{r.max_norm_nT:.1f}</td><td>{int(r.n_samples)}</td></tr>"
            )
        body.append(
            "<h3>Residual against the reference field (body axes)</h3>"
            '<table><tr><th class="l">reading</th><th>rms x (nT)</th><th>rms y (nT)</th><th>rms z (nT)</th>'
            "<th>rms |r| (nT)</th><th>max |r| (nT)</th><th>samples</th></tr>" + "".join(res_rows) + "</table>"
        )
    if record is not None and getattr(record, "ins", None) is not None:
        try:
            fig = _plots().calibration_residual_figure(record, calibration, previous=getattr(outcome, "previous", None))
        except Exception as exc:  # noqa: BLE001 - a figure must not sink the report
            body.append(f'<p class="note">residual figure not drawn: {_e(type(exc).__name__)}: {_e(exc)}</p>')
        else:
            body.append(figure_html(
                fig, "Detector residual before and after calibration",
                "The reference is the IGRF field rotated into body axes by the INS attitude; the residual left after "
                "calibration is the crustal anomaly the model cannot hold plus the detector's white noise. Top: its "
                "length, logarithmic; bottom: per body axis after calibration."))
    if outcome is not None and getattr(outcome, "checks", None):
        body.append("<h3>Storage-rule checks (measured)</h3>" + _kv_table(_flatten(outcome.checks), ("check", "value")))
    prov = [(k, v) for k, v in _flatten(getattr(calibration, "provenance", {}) or {})]
    if prov:
        groups = list(dict.fromkeys(k.split(".")[0] for k, _ in prov))
        shown = ", ".join(groups[:6]) + (", ..." if len(groups) > 6 else "")
        body.append(f"<details><summary>Provenance ({len(prov)} items: {_e(shown)})</summary>"
                    + _kv_table(prov) + "</details>")
    return Section(title, "".join(body), key)


def _plots():
    from sahrs.evaluation import plots

    return plots


def _short(v) -> str:
    if isinstance(v, float):
        return _num(v)
    if isinstance(v, (dict, list, tuple)):
        s = json.dumps(v, default=str)
        return s if len(s) <= 300 else s[:297] + "..."
    return str(v)


_UNITS = (("_deg_s", "deg/s"), ("_m_s", "m/s"), ("_nT", "nT"), ("_deg", "deg"), ("_hz", "Hz"), ("_km", "km"),
          ("_g", "g"), ("_m", "m"), ("_s", "s"))


def _budget_rows(d: dict):
    for k, v in d.items():
        if isinstance(v, (dict, list)) or k in ("name", "description", "unit_seed"):
            continue
        unit = ""
        qty = k
        for suffix, u in _UNITS:
            if k.endswith(suffix):
                qty, unit = k[: -len(suffix)], u
                break
        qty = qty.replace("_", " ")
        if k == "rate_hz" and v is None:
            v, unit = "every frame (30 Hz)", ""
        if v is None:
            continue
        if not unit and ("scale" in k) and isinstance(v, float):  # dimensionless scale errors
            v, unit = 100.0 * v, "%"
        yield qty, v, unit


def sensor_budget_section(config, *, title: str = "sensor error budget", key: str = "sensors",
                          intro: str = "") -> Section:
    """The sensor error models of a simulation, one table row per parameter.

    ``config`` is a :class:`sahrs.bench.sensors.SensorConfig` or its dict
    (``sensor_config_to_dict``, also ``record.meta["sensors"]``). Units come from the
    parameter names (``_deg_s``, ``_nT``, ...); ``sigma`` is a 1σ draw per flight (or per
    installation), ``max`` a uniform bound, ``noise`` white noise per sample.
    """
    if not isinstance(config, dict):
        from sahrs.bench.sensors import sensor_config_to_dict

        config = sensor_config_to_dict(config)
    rows = []
    for group, sub in config.items():
        if not isinstance(sub, dict):
            continue
        for qty, v, unit in _budget_rows(sub):
            rows.append(f'<tr><td class="l">{_e(group.replace("_", " "))}</td><td class="l">{_e(qty)}</td>'
                        f'<td>{_e(_value_text(v))}</td><td class="l">{_e(unit)}</td></tr>')
    head = (f"<p>Preset <b>{_e(config.get('name', '?'))}</b>"
            + (f": {_e(config.get('description'))}" if config.get("description") else "") + "</p>")
    body = (head + (f"<p>{intro}</p>" if intro else "")
            + '<table class="budget"><tr><th class="l">sensor</th><th class="l">error</th><th>value</th>'
            '<th class="l">unit</th></tr>' + "".join(rows) + "</table>"
            '<p class="note">sigma: standard deviation of a constant drawn once per flight (or per installation); '
            "max: bound of a uniform draw; noise: white noise per sample; lag: first-order time constant; drift: "
            "Gauss-Markov with the given correlation time. Reasoning for each value: docs/flight-record.md.</p>")
    return Section(title, body, key)


def reproduction_section(commands, *, seeds: dict | None = None, preset: str = "", notes=(),
                         title: str = "reproduce this report", key: str = "reproduce") -> Section:
    """The exact commands that rebuild every file of the report, the seeds, the preset and
    the versions of the software that made it."""
    import platform
    from importlib import metadata

    from sahrs import __version__

    versions = [("sahrs", __version__), ("Python", platform.python_version())]
    for dist in ("numpy", "numba", "jsbsim", "matplotlib", "imufusion", "vqf", "ahrs"):
        try:
            versions.append((dist, metadata.version(dist)))
        except metadata.PackageNotFoundError:
            pass
    body = ['<pre class="repro">' + _e("\n".join(commands)) + "</pre>"]
    facts = []
    if seeds:
        facts += [(f"seed: {k}", v) for k, v in seeds.items()]
    if preset:
        facts.append(("sensor preset", preset))
    facts.append(("platform", f"{platform.system()} {platform.machine()}"))
    body.append(_kv_table(facts + [(f"version: {k}", v) for k, v in versions], ("item", "value")))
    body += [f'<p class="note">{_e(n)}</p>' for n in notes]
    return Section(title, "".join(body), key)


def comparison_section(results: dict, *, notes=(), title: str = "comparison with common AHRS filters",
                       key: str = "comparison", plot: bool = True, label: str = "") -> Section:
    """Error statistics of sahrs and each peer filter (``label -> EvaluationResult``), with a
    readable figure (one panel per filter, common logarithmic scale)."""
    head = (
        "<tr><th class=\"l\">filter</th><th class=\"l\">segment</th><th>roll rms</th><th>roll max</th>"
        "<th>pitch rms</th><th>pitch max</th><th>heading rms</th><th>heading max</th><th>rotation rms</th>"
        "<th>rotation max</th><th>paper</th><th>target</th></tr>"
    )
    rows = []
    for name, res in results.items():
        for seg in ("calm", "hard"):
            st = res.segments[seg]
            if st.n == 0:
                continue
            own = ' class="own"' if name == "sahrs" else ""
            rows.append(
                f"<tr{own}><td class=\"l\">{_e(name)}</td><td class=\"l\">{seg}</td>"
                f"<td>{fmt(st.roll.rms_deg)}</td><td>{fmt(st.roll.max_deg)}</td>"
                f"<td>{fmt(st.pitch.rms_deg)}</td><td>{fmt(st.pitch.max_deg)}</td>"
                f"<td>{fmt(st.heading.rms_deg)}</td><td>{fmt(st.heading.max_deg)}</td>"
                f"<td>{fmt(st.rotation.rms_deg)}</td><td>{fmt(st.rotation.max_deg)}</td>"
                f"{_cell(res.paper_pass)}{_cell(res.target_pass)}</tr>"
            )
    body = ('<table class="comparison">' + head + "".join(rows) + "</table>"
            '<p class="note">Errors in degrees from the end of the start-up, per segment; the same evaluation for '
            "every filter (roll and heading not counted near vertical flight, where the rotation angle is).</p>")
    if plot and results:
        from sahrs.evaluation import plots

        body += figure_html(
            plots.comparison_figure(results), _titled("Rotation-angle and roll error of each filter", label),
            "One panel per filter on the same logarithmic scale (0.1°–180°); orange: hard maneuvering. The peers take "
            "the load factor (the accelerometer) as the direction of gravity: in a sustained coordinated turn it "
            "points along the body z axis and they show wings level; their heading errors follow from that tilt.")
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


def _monitor_margin(res) -> tuple[float, str]:
    """The largest compared difference as a fraction of its threshold, and its axis."""
    best, axis = 0.0, ""
    for name in ("roll", "pitch", "heading", "attitude"):
        d = np.abs(np.asarray(getattr(res, f"diff_{name}"), dtype=float))
        thr = np.asarray(getattr(res, f"threshold_{name}"), dtype=float)
        on = np.isfinite(thr) & np.isfinite(d) & (thr > 0)
        if on.any():
            r = float(np.max(d[on] / thr[on]))
            if r > best:
                best, axis = r, name
    return best, axis


def monitor_section(est, record, *, key: str = "monitor", label: str = "") -> Section | None:
    """INS cross-monitoring (:func:`sahrs.monitor.ins_monitor.monitor_ins`) and injected faults.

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
                marks = [m for m, present in (("alarms dashed", bool(res.events)), ("injected faults red", bool(spans)),
                                              ("INS declared failed shaded", bool(failed.any()))) if present]
                fig_title = "INS − SAHRS differences against the monitor's thresholds" + (
                    f" ({', '.join(marks)})" if marks else "")
                figure = figure_html(
                    plots.monitor_figure(res, fault_spans=spans), _titled(fig_title, label),
                    "Each axis is drawn only where the monitor compares it (threshold solid). Near vertical flight "
                    "(hatched) Euler roll and heading are ill-conditioned and not compared, so their differences "
                    "are not drawn there; the attitude difference as one rotation angle (bottom) is compared "
                    "instead. Grey: nothing compared yet (the SAHRS aligning, the monitor's start-up). The "
                    "threshold is dotted where not in force.")
                ratio, axis = _monitor_margin(res)
                if rows:
                    notes.append(f"{len(rows)} event(s); INS declared failed or invalid during "
                                 f"{100.0 * failed.mean():.1f} % of the flight")
                else:
                    notes.append(
                        "No alarm: wherever an axis was compared, the INS and the SAHRS differed by less than its "
                        f"threshold (largest: {100.0 * ratio:.0f} % of the {axis} threshold"
                        f"{', the rotation angle near vertical' if axis == 'attitude' else ''}).")
            except Exception as exc:  # noqa: BLE001 - a report section must not sink the report
                notes.append(f"INS monitor could not run: {type(exc).__name__}: {exc}")
    faults = (record.meta or {}).get("faults") or []
    if record.ins is None and not faults and not spans:
        return None
    body = "".join(f"<p>{_e(n)}</p>" for n in notes) + figure
    if rows:
        body += table_section("", ["time (s)", "event", "description"], rows).body
    if faults:
        body += "<h3>Injected faults (simulation)</h3>" + table_section(
            "", ["fault"], [(json.dumps(f, default=str),) for f in faults]).body
    elif spans:
        body += "<h3>Injected faults (simulation)</h3>" + table_section(
            "", ["start (s)", "end (s)", "fault"], [(f"{a:.2f}", f"{b:.2f}", lab) for a, b, lab in spans]).body
    prefix = f"{label}: " if label else ""
    what = "INS cross-monitoring" + (" and injected faults" if faults or spans else "")
    return Section(f"{prefix}{what}", body, key)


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
    sensors=None,
) -> list[Section]:
    """All the sections of a one-flight report, in page order; append your own before writing.

    With ``monitor`` (default) and a record that has INS attitude, the INS cross-monitor
    runs and its alarms are listed (with any injected faults of a simulation). The sensor
    error budget comes from ``sensors`` (a SensorConfig or its dict), else from
    ``record.meta["sensors"]`` when the record is simulated.
    """
    sections = flight_sections(est, record, result, label=label)
    if comparison:
        at = next((i + 1 for i, sec in enumerate(sections) if sec.id.endswith("-segments")), len(sections))
        sections.insert(at, comparison_section(comparison, notes=comparison_notes, label=label))
    if monitor:
        sec = monitor_section(est, record, label=label)
        if sec is not None:
            sections.append(sec)
    if calibration is not None:
        sections.append(calibration_section(calibration, outcome=calibration_outcome))
    budget = sensors if sensors is not None else (record.meta or {}).get("sensors")
    if isinstance(budget, dict) or (budget is not None and not isinstance(budget, str)):
        sections.append(sensor_budget_section(budget))
    sections.extend(extra_sections)
    return sections
