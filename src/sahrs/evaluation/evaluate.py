"""Errors of an attitude estimate against a reference, per segment, and the requirement table.

:func:`evaluate` is what ``sahrs evaluate`` prints. The metrics (all in degrees at the
edges, radians inside):

* **Alignment by time.** The estimate is taken at the reference record's sample times:
  directly when both time bases agree (the usual case: one estimate per input row),
  else by linear interpolation (roll and heading unwrapped first). Reference samples
  outside the estimate's time span, or with an invalid INS flag, are not counted.
* **Errors.** ``e = wrap_pi(estimate - reference)`` for roll, pitch and heading, and the
  single rotation angle ``rotation_angle(C_ref, C_est)`` between the two attitudes
  (``C_ref = dcm_from_euler(reference)``; ``C_est`` from the estimate's ``C_bn`` when it
  has one). Errors are counted from ``skip_s`` after the first sample (start-up).
* **Near vertical flight** (``|reference pitch| > vertical_deg``, 60 deg by default) Euler
  roll and heading are ill-defined: those samples are left out of the roll and heading
  figures, and the rotation angle over them is the figure instead
  (``<segment>.max.rotation_vertical``).
* **Segments.** ``calm`` and ``hard`` from the record's ``segment`` labels, else from
  :func:`sahrs.evaluation.segments.classify_segments`. The ``recovery_s`` (60 s) after
  each hard segment is judged on its own (below) and is not part of the calm figures.
* **After each hard segment**: the maximum errors in the minute after it, and the
  *recovery time*, from the end of the segment to the last sample (before the next hard
  segment) outside the targets' calm maxima; ``inf`` when the errors never get back.
* **Consistency**: the rms of ``error / reported sigma`` per axis (1 when the reported
  1-sigma means what it says), judged against 1/4-2 widened to the interval a correct
  sigma gives with the flight's number of independent errors
  (:mod:`sahrs.evaluation.consistency`).
* A sample after start-up without an estimate (NaN) counts as an unbounded error: the
  rms and max of its segment are ``inf`` (and the count is reported as ``missing``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sahrs.data import FlightRecord
from sahrs.evaluation.consistency import consistency_band
from sahrs.errors import InputError
from sahrs.evaluation.requirements import (
    HEADING_FIELD_REF_NT,
    REQUIREMENTS,
    Requirement,
    calm_maxima_deg,
)
from sahrs.evaluation.segments import CALM, HARD, SegmentRule, classify_segments, runs
from sahrs.rotation import dcm_from_euler, rotation_angle, wrap_pi

__all__ = [
    "AxisStats",
    "SegmentStats",
    "Recovery",
    "Check",
    "ErrorSeries",
    "EvaluationResult",
    "evaluate",
    "reference_attitude",
    "AXES",
]

AXES = ("roll", "pitch", "heading")
_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class AxisStats:
    """rms and max of the absolute error over ``n`` samples (deg); NaN when ``n == 0``."""

    rms_deg: float
    max_deg: float
    n: int


@dataclass(frozen=True)
class SegmentStats:
    """Figures of one segment class (``calm``, ``hard`` or ``all``).

    ``rotation`` is over every sample; ``rotation_vertical`` only over the samples near
    vertical flight (``n_vertical`` of them), where it replaces roll and heading.
    ``missing`` counts samples with a reference but no estimate.
    """

    name: str
    duration_s: float
    n: int
    n_vertical: int
    missing: int
    roll: AxisStats
    pitch: AxisStats
    heading: AxisStats
    rotation: AxisStats
    rotation_vertical: AxisStats


@dataclass(frozen=True)
class Recovery:
    """The minute after one hard segment (times in s from the record's start)."""

    hard_start_s: float
    hard_end_s: float
    window_s: float
    max_roll_deg: float
    max_pitch_deg: float
    max_heading_deg: float
    max_rotation_deg: float
    recovery_s: float


@dataclass(frozen=True)
class Check:
    """One requirement judged: ``passed`` is None when the figure could not be formed."""

    requirement: Requirement
    value: float
    limit: float
    passed: bool | None
    note: str = ""
    lower: float | None = None  # the lower limit applied (two-sided figures), else None


@dataclass(frozen=True)
class ErrorSeries:
    """Time series behind the figures (rad), for plots. Arrays (N,) on the reference times."""

    time_s: np.ndarray
    reference: dict  # roll, pitch, heading (rad)
    estimate: dict  # roll, pitch, heading (rad)
    sigma: dict  # roll, pitch, heading (rad) or all-NaN
    error: dict  # roll, pitch, heading, rotation (rad)
    segment: np.ndarray  # object: calm / hard
    evaluated: np.ndarray  # bool: counted (after start-up, valid reference)
    vertical: np.ndarray  # bool: near vertical flight
    after_hard: np.ndarray  # bool: inside a recovery window


@dataclass(frozen=True)
class EvaluationResult:
    """What :func:`evaluate` found. ``to_dict()`` is the ``--json`` form."""

    name: str
    reference_kind: str
    segment_source: str
    skip_s: float
    vertical_deg: float
    horizontal_field_nT: float
    heading_scale: float
    heading_scale_note: str
    segments: dict
    recoveries: tuple
    consistency: dict
    checks: tuple
    series: ErrorSeries = field(repr=False, compare=False)
    consistency_bands: dict = field(default_factory=dict)  # axis -> ConsistencyBand

    # -- summaries -------------------------------------------------------------------------
    def figures(self) -> dict[str, float]:
        """Flat figures: ``"calm.rms.roll"``, ``"hard.max.rotation_vertical"``, ``"recovery.max_s"``, ..."""
        out: dict[str, float] = {}
        for name, seg in self.segments.items():
            for axis in AXES + ("rotation", "rotation_vertical"):
                st = getattr(seg, axis)
                out[f"{name}.rms.{axis}"] = st.rms_deg
                out[f"{name}.max.{axis}"] = st.max_deg
        rec = [r.recovery_s for r in self.recoveries]
        out["recovery.max_s"] = max(rec) if rec else math.nan
        for key, name in (("roll", "roll"), ("pitch", "pitch"), ("heading", "heading"), ("rotation", "rotation")):
            vals = [getattr(r, f"max_{name}_deg") for r in self.recoveries]
            out[f"recovery.max.{key}"] = max(vals) if vals else math.nan
        for axis, v in self.consistency.items():
            out[f"consistency.{axis}"] = v
        for axis, b in self.consistency_bands.items():
            out[f"consistency.{axis}.n_eff"] = b.n_eff
            out[f"consistency.{axis}.lower"] = b.lower
            out[f"consistency.{axis}.upper"] = b.upper
        return out

    def passed(self, source: str = "paper") -> bool:
        """True when no requirement of ``source`` (``paper``/``target``/``all``) fails."""
        return all(c.passed is not False for c in self.checks if source in ("all", c.requirement.source))

    @property
    def paper_pass(self) -> bool:
        return self.passed("paper")

    @property
    def target_pass(self) -> bool:
        return self.passed("target")

    def to_dict(self) -> dict:
        """JSON-able summary (infinities and NaN as None)."""

        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        def axis(st: AxisStats):
            return {"rms_deg": num(st.rms_deg), "max_deg": num(st.max_deg), "n": st.n}

        return {
            "name": self.name,
            "reference_kind": self.reference_kind,
            "segment_source": self.segment_source,
            "skip_s": self.skip_s,
            "vertical_deg": self.vertical_deg,
            "horizontal_field_nT": num(self.horizontal_field_nT),
            "heading_scale": self.heading_scale,
            "segments": {
                name: {
                    "duration_s": seg.duration_s,
                    "n": seg.n,
                    "n_vertical": seg.n_vertical,
                    "missing": seg.missing,
                    **{a: axis(getattr(seg, a)) for a in AXES + ("rotation", "rotation_vertical")},
                }
                for name, seg in self.segments.items()
            },
            "recoveries": [
                {
                    "hard_start_s": r.hard_start_s,
                    "hard_end_s": r.hard_end_s,
                    "window_s": r.window_s,
                    "max_roll_deg": num(r.max_roll_deg),
                    "max_pitch_deg": num(r.max_pitch_deg),
                    "max_heading_deg": num(r.max_heading_deg),
                    "max_rotation_deg": num(r.max_rotation_deg),
                    "recovery_s": num(r.recovery_s) if math.isfinite(r.recovery_s) else "never",
                }
                for r in self.recoveries
            ],
            "consistency": {k: num(v) for k, v in self.consistency.items()},
            "requirements": [
                {
                    "figure": c.requirement.figure,
                    "text": c.requirement.text,
                    "source": c.requirement.source,
                    "value": num(c.value),
                    "limit": c.limit,
                    "lower": c.lower,
                    "unit": c.requirement.unit,
                    "result": {True: "PASS", False: "FAIL", None: "N/A"}[c.passed],
                    "note": c.note,
                }
                for c in self.checks
            ],
            "paper_pass": self.paper_pass,
            "target_pass": self.target_pass,
        }

    def format_table(self) -> str:
        """The human-readable tables that ``sahrs evaluate`` prints."""
        from sahrs.evaluation.tables import format_evaluation

        return format_evaluation(self)


# ----------------------------------------------------------------------------------------
def reference_attitude(record: FlightRecord, kind: str = "auto"):
    """The reference attitude of a record: ``(kind, roll, pitch, heading, valid)``.

    ``kind`` is ``"truth"`` (simulation truth columns), ``"ins"`` (INS columns, with their
    validity flag) or ``"auto"`` (truth when present, else INS).
    """
    if kind not in ("auto", "truth", "ins"):
        raise InputError(f"reference kind must be truth, ins or auto, not {kind!r}")
    if kind == "auto":
        kind = "truth" if record.truth is not None else "ins"
    if kind == "truth":
        if record.truth is None:
            raise InputError("the reference has no truth columns (true_roll_deg ...); use --reference-kind ins")
        src = record.truth
        valid = np.ones(len(record), dtype=bool)
    else:
        if record.ins is None:
            raise InputError("the reference has neither truth nor INS attitude columns (ins_roll_deg ...)")
        src = record.ins
        valid = np.asarray(src.valid, dtype=bool).copy()
    roll, pitch, heading = (np.asarray(getattr(src, a), dtype=float) for a in AXES)
    valid &= np.isfinite(roll) & np.isfinite(pitch) & np.isfinite(heading)
    return kind, roll, pitch, heading, valid


MIN_COVERAGE = 0.9
"""Fraction of the reference's time span the estimates must cover."""
MAX_BEYOND = 0.02
"""Fraction of the reference's time span the estimates may run beyond it (at least 1 s)."""
MAX_STEP_RATIO = 10.0
"""Largest ratio of the estimates' median time step to the reference's."""


def _check_coverage(t_est, t_ref) -> None:
    """The estimates cover the reference's span at its rate, else they belong to another record.

    Estimates of another flight, of a part of it, or with the time in another unit
    would be scored on a fraction of the reference or interpolated over long gaps;
    estimates running well beyond the reference's span are of another (longer) record.
    """
    span = float(t_ref[-1] - t_ref[0])
    if span > 0:
        overlap = min(float(t_est[-1]), float(t_ref[-1])) - max(float(t_est[0]), float(t_ref[0]))
        if overlap < MIN_COVERAGE * span:
            raise InputError(
                f"the estimates ({t_est[0]:.3f}-{t_est[-1]:.3f} s) cover {100 * max(overlap, 0) / span:.0f}% of the "
                f"reference's time span ({t_ref[0]:.3f}-{t_ref[-1]:.3f} s; at least {100 * MIN_COVERAGE:.0f}% "
                "needed): estimates of another record, or time in another unit?"
            )
        beyond = max(float(t_est[-1]) - float(t_ref[-1]), float(t_ref[0]) - float(t_est[0]))
        if beyond > max(MAX_BEYOND * span, 1.0):
            raise InputError(
                f"the estimates ({t_est[0]:.3f}-{t_est[-1]:.3f} s) run {beyond:.1f} s beyond the reference "
                f"({t_ref[0]:.3f}-{t_ref[-1]:.3f} s): estimates of another record?"
            )
    if t_est.size > 1 and t_ref.size > 1:
        step_est, step_ref = float(np.median(np.diff(t_est))), float(np.median(np.diff(t_ref)))
        if step_est > MAX_STEP_RATIO * step_ref:
            raise InputError(
                f"the estimates step {step_est:.4g} s, the reference {step_ref:.4g} s: the estimates must come at "
                "the reference's rate (one per record row, as `sahrs run` writes them); time in another unit?"
            )


def _align(est, t_ref):
    """The estimate on the reference times: dict of arrays and the ``inside`` mask."""
    t_est = np.asarray(est.time_s, dtype=float)
    if t_est.ndim != 1 or t_est.size == 0:
        raise InputError("the estimates have no rows")
    if not np.all(np.isfinite(t_est)):
        k = int(np.flatnonzero(~np.isfinite(t_est))[0])
        raise InputError(f"estimates: time_s is empty or not finite at data row {k + 1}")
    if np.any(np.diff(t_est) <= 0):
        k = int(np.flatnonzero(np.diff(t_est) <= 0)[0]) + 1
        raise InputError(
            f"estimates: time_s not strictly increasing at data row {k + 1} "
            f"({float(t_est[k]):.6f} s after {float(t_est[k - 1]):.6f} s)"
        )
    sig = {}
    for a in AXES:
        s = getattr(est, f"{a}_sigma", None)
        sig[a] = np.full(t_est.shape, np.nan) if s is None else np.asarray(s, dtype=float)
    C = getattr(est, "C_bn", None)
    ang = {a: np.asarray(getattr(est, a), dtype=float) for a in AXES}
    if t_est.shape == t_ref.shape and np.allclose(t_est, t_ref, rtol=0.0, atol=1e-6):
        if C is None:
            C = dcm_from_euler(ang["roll"], ang["pitch"], ang["heading"])
        return ang, sig, np.asarray(C, dtype=float), np.ones(t_ref.shape, dtype=bool)
    inside = (t_ref >= t_est[0] - 1e-9) & (t_ref <= t_est[-1] + 1e-9)
    if not inside.any():
        raise InputError(
            f"the estimates ({t_est[0]:.3f}-{t_est[-1]:.3f} s) and the reference "
            f"({t_ref[0]:.3f}-{t_ref[-1]:.3f} s) do not overlap in time"
        )
    _check_coverage(t_est, t_ref)
    out = {}
    for a in AXES:
        x = ang[a]
        ok = np.isfinite(x)
        if a == "pitch":
            xi = np.interp(t_ref, t_est[ok], x[ok]) if ok.any() else np.full(t_ref.shape, np.nan)
        else:
            xi = wrap_pi(np.interp(t_ref, t_est[ok], np.unwrap(x[ok]))) if ok.any() else np.full(t_ref.shape, np.nan)
        # a reference sample whose nearest estimate is NaN stays NaN (no estimate there)
        nearest = np.clip(np.searchsorted(t_est, t_ref), 0, len(t_est) - 1)
        xi = np.where(ok[nearest], xi, np.nan)
        out[a] = xi
    sig_i = {a: np.interp(t_ref, t_est, sig[a]) for a in AXES}
    C_i = dcm_from_euler(out["roll"], out["pitch"], out["heading"])
    return out, sig_i, C_i, inside


def _stats(err, mask, missing_mask) -> AxisStats:
    """rms/max of |err| over ``mask``; samples of ``missing_mask`` count as unbounded."""
    n = int(mask.sum())
    if n == 0:
        return AxisStats(math.nan, math.nan, 0)
    if np.any(missing_mask & mask):
        return AxisStats(math.inf, math.inf, n)
    e = np.abs(err[mask]) * _DEG
    return AxisStats(float(np.sqrt(np.mean(e**2))), float(e.max()), n)


def _horizontal_field(record: FlightRecord):
    """(H in nT, note): from IGRF at the median position, else from the truth field."""
    s = record.sensors
    try:
        from sahrs.igrf import magnetic_elements

        lat = float(np.nanmedian(s.lat))
        lon = float(np.nanmedian(s.lon))
        alt = float(np.nanmedian(s.baro_alt_m)) if np.isfinite(s.baro_alt_m).any() else 0.0
        year = float(np.nanmedian(s.decimal_year))
        if all(map(math.isfinite, (lat, lon, year))):
            H = float(magnetic_elements(lat, lon, alt, year).H)
            return H, f"H = {H:.0f} nT from IGRF at {math.degrees(lat):.1f} deg N, {math.degrees(lon):.1f} deg E"
    except (ImportError, AttributeError):
        pass
    except InputError as exc:  # e.g. date outside the model's span
        return math.nan, f"horizontal field unknown ({exc}); heading targets unscaled"
    t = record.truth
    if t is not None and t.field_b_nT is not None:
        C = dcm_from_euler(t.roll, t.pitch, t.heading)
        f_n = np.einsum("nij,nj->ni", C, np.asarray(t.field_b_nT, float))
        H = float(np.nanmedian(np.hypot(f_n[:, 0], f_n[:, 1])))
        if math.isfinite(H):
            return H, f"H = {H:.0f} nT from the true field"
    return math.nan, "horizontal field unknown; heading targets unscaled"


def evaluate(
    est,
    reference: FlightRecord,
    *,
    skip_s: float = 120.0,
    reference_kind: str = "auto",
    vertical_deg: float = 60.0,
    recovery_s: float = 60.0,
    segment_rule: SegmentRule | None = None,
    heading_scale: float | None = None,
    name: str = "",
    requirements: tuple[Requirement, ...] | None = None,
) -> EvaluationResult:
    """Errors of ``est`` against ``reference``, per segment, judged against the requirements.

    Parameters
    ----------
    est : Estimates or any object with ``time_s``, ``roll``, ``pitch``, ``heading``
        (arrays (N,), rad) and optionally ``roll_sigma``, ``pitch_sigma``,
        ``heading_sigma`` (rad) and ``C_bn`` (N, 3, 3). Peer filters' outputs qualify.
    reference : FlightRecord
        With truth and/or INS attitude; its ``segment`` labels when present.
    skip_s : float
        Start-up excluded from every figure (s after the first reference sample).
    reference_kind : {"auto", "truth", "ins"}
    vertical_deg : float
        ``|pitch|`` above which roll and heading are not counted (rotation angle instead).
    recovery_s : float
        Length of the window judged after each hard segment (s).
    segment_rule : SegmentRule, optional
        Classification used when the record has no segment labels.
    heading_scale : float, optional
        Override of ``max(1, 18000 nT / H)`` (otherwise from IGRF or the true field).
    name : str
        Label for tables (e.g. the file name or the filter's name).
    requirements : tuple of Requirement, optional
        What to judge; default :data:`sahrs.evaluation.requirements.REQUIREMENTS`: the
        paper's §6 limits (calm rms and max roll, pitch, heading; hard max roll, pitch and
        rotation angle near vertical) and our targets (the same, tighter, plus the recovery
        after hard segments and the consistency of the reported sigmas).

    Returns
    -------
    EvaluationResult
    """
    _check_options(skip_s, vertical_deg, recovery_s)
    kind, r_roll, r_pitch, r_heading, valid = reference_attitude(reference, reference_kind)
    t = np.asarray(reference.sensors.time_s, dtype=float)
    ang, sig, C_est, inside = _align(est, t)
    segment, segment_source = _segments(reference, t, r_roll, r_pitch, segment_rule)
    evaluated = valid & inside & (t >= t[0] + skip_s)
    if not evaluated.any():
        raise InputError(
            f"nothing to evaluate: no valid reference sample {skip_s:g} s after the start "
            f"(record {t[0]:.1f}-{t[-1]:.1f} s); shorten --skip"
        )
    vertical = np.abs(r_pitch) > math.radians(vertical_deg)
    err, missing = _errors(ang, C_est, r_roll, r_pitch, r_heading)
    heading_scale, H, h_note = _heading_scale(reference, heading_scale)
    masks = _Masks(evaluated, vertical, missing, segment == HARD, np.zeros(len(t), dtype=bool))
    recoveries = _recoveries(t, err, masks, calm_maxima_deg(heading_scale), recovery_s)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    segments = {
        CALM: _segment_stats(CALM, evaluated & (segment == CALM) & ~masks.after_hard, err, masks, dt),
        HARD: _segment_stats(HARD, evaluated & masks.hard, err, masks, dt),
        "all": _segment_stats("all", evaluated, err, masks, dt),
    }
    consistency, bands = _consistency(err, sig, masks)
    result = EvaluationResult(
        name=name,
        reference_kind=kind,
        segment_source=segment_source,
        skip_s=float(skip_s),
        vertical_deg=float(vertical_deg),
        horizontal_field_nT=float(H),
        heading_scale=float(heading_scale),
        heading_scale_note=h_note,
        segments=segments,
        recoveries=recoveries,
        consistency=consistency,
        consistency_bands=bands,
        checks=(),
        series=ErrorSeries(
            time_s=t,
            reference={"roll": r_roll, "pitch": r_pitch, "heading": r_heading},
            estimate=ang,
            sigma=sig,
            error=err,
            segment=segment,
            evaluated=evaluated,
            vertical=vertical,
            after_hard=masks.after_hard,
        ),
    )
    checks = _checks(result, REQUIREMENTS if requirements is None else requirements, heading_scale)
    return _replace_checks(result, checks)


def _check_options(skip_s: float, vertical_deg: float, recovery_s: float) -> None:
    if not (math.isfinite(skip_s) and skip_s >= 0):
        raise InputError(f"skip_s must be a finite number >= 0, not {skip_s}")
    if not (0 < vertical_deg <= 90):
        raise InputError(f"vertical_deg must be in (0, 90] deg, not {vertical_deg}")
    if not (math.isfinite(recovery_s) and recovery_s > 0):
        raise InputError(f"recovery_s must be a finite number > 0, not {recovery_s}")


def _heading_scale(reference: FlightRecord, heading_scale: float | None):
    """(heading scale, H in nT, note): ``max(1, 18000 nT / H)`` unless given."""
    if heading_scale is not None:
        return heading_scale, math.nan, f"heading scale {heading_scale:g} given"
    H, h_note = _horizontal_field(reference)
    return (max(1.0, HEADING_FIELD_REF_NT / H) if math.isfinite(H) and H > 0 else 1.0), H, h_note


@dataclass(frozen=True)
class _Masks:
    """Per-sample masks of an evaluation (N,) bool; ``after_hard`` is filled by
    :func:`_recoveries` with the recovery windows."""

    evaluated: np.ndarray
    vertical: np.ndarray
    missing: np.ndarray
    hard: np.ndarray
    after_hard: np.ndarray


def _segments(reference: FlightRecord, t, r_roll, r_pitch, segment_rule):
    """(segment labels (N,) object, their source): the record's labels, its empty or
    unknown ones classified by the rule, or all classified."""
    labels = reference.truth.segment if reference.truth is not None else None
    s = reference.sensors
    if labels is not None and len(labels) == len(t):
        segment = np.asarray(labels, dtype=object).copy()
        segment_source = "record"
        unknown = ~np.isin(segment, (CALM, HARD))
        if unknown.any():  # empty or unknown labels: classified by the rule
            classified = classify_segments(t, s.load_factor_b, s.gyro_b, r_roll, r_pitch, segment_rule)
            segment[unknown] = classified[unknown]
            segment_source = "record+classified" if not unknown.all() else "classified"
        return segment, segment_source
    return classify_segments(t, s.load_factor_b, s.gyro_b, r_roll, r_pitch, segment_rule), "classified"


def _errors(ang, C_est, r_roll, r_pitch, r_heading):
    """(errors dict roll, pitch, heading, rotation (rad), missing (N,) bool: no estimate)."""
    C_ref = dcm_from_euler(r_roll, r_pitch, r_heading)
    err = {
        "roll": wrap_pi(ang["roll"] - r_roll),
        "pitch": wrap_pi(ang["pitch"] - r_pitch),
        "heading": wrap_pi(ang["heading"] - r_heading),
    }
    with np.errstate(invalid="ignore"):
        err["rotation"] = rotation_angle(C_ref, C_est)
    missing = ~(np.isfinite(err["roll"]) & np.isfinite(err["pitch"]) & np.isfinite(err["heading"]))
    return err, missing


def _recoveries(t, err, m: _Masks, calm_max_deg: dict, recovery_s: float) -> tuple:
    """The minute after each hard segment that has evaluated samples (marks ``m.after_hard``)."""
    calm_max = {a: math.radians(v) for a, v in calm_max_deg.items()}
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    evaluated, vertical, missing = m.evaluated, m.vertical, m.missing
    recoveries = []
    hard_runs = runs(m.hard)
    for k, (a, b) in enumerate(hard_runs):
        if not evaluated[a:b].any() or b >= len(t):
            continue
        t_end = t[b - 1]
        nxt = hard_runs[k + 1][0] if k + 1 < len(hard_runs) else len(t)
        post = np.zeros(len(t), dtype=bool)
        post[b:nxt] = True
        post &= evaluated
        window = post & (t <= t_end + recovery_s)
        m.after_hard[window] = True
        if not window.any():
            continue
        nv = window & ~vertical
        with np.errstate(invalid="ignore"):
            outside = post & (
                missing
                | (~vertical & (np.abs(err["roll"]) > calm_max["roll"]))
                | (np.abs(err["pitch"]) > calm_max["pitch"])
                | (~vertical & (np.abs(err["heading"]) > calm_max["heading"]))
            )
        idx = np.flatnonzero(outside)
        post_idx = np.flatnonzero(post)
        if idx.size == 0:
            rec = 0.0
        elif idx[-1] == post_idx[-1] and t[post_idx[-1]] - t_end > recovery_s:
            rec = math.inf  # still outside when the calm stretch ends
        else:
            rec = float(t[idx[-1]] - t_end + dt)
        recoveries.append(
            Recovery(
                hard_start_s=float(t[a] - t[0]),
                hard_end_s=float(t_end - t[0]),
                window_s=float(min(recovery_s, t[post_idx[-1]] - t_end)),
                max_roll_deg=_stats(err["roll"], nv, missing).max_deg,
                max_pitch_deg=_stats(err["pitch"], window, missing).max_deg,
                max_heading_deg=_stats(err["heading"], nv, missing).max_deg,
                max_rotation_deg=_stats(err["rotation"], window, missing).max_deg,
                recovery_s=rec,
            )
        )
    return tuple(recoveries)


def _segment_stats(nm: str, mask, err, m: _Masks, dt: float) -> SegmentStats:
    """The figures of the samples of ``mask``: roll and heading away from the vertical."""
    nv = mask & ~m.vertical
    vert = mask & m.vertical
    missing = m.missing
    return SegmentStats(
        name=nm,
        duration_s=float(mask.sum() * dt),
        n=int(mask.sum()),
        n_vertical=int(vert.sum()),
        missing=int((mask & missing).sum()),
        roll=_stats(err["roll"], nv, missing),
        pitch=_stats(err["pitch"], mask, missing),
        heading=_stats(err["heading"], nv, missing),
        rotation=_stats(err["rotation"], mask, missing),
        rotation_vertical=_stats(err["rotation"], vert, missing),
    )


def _consistency(err, sig, m: _Masks):
    """(rms of error / sigma per axis, its consistency band per axis)."""
    consistency = {}
    bands = {}
    for a in AXES:
        ok = m.evaluated & ~m.missing & np.isfinite(sig[a]) & (sig[a] > 0)
        if a != "pitch":
            ok &= ~m.vertical
        if ok.any():
            bands[a] = consistency_band(err[a][ok] / sig[a][ok])
            consistency[a] = bands[a].value
        else:
            consistency[a] = math.nan
    return consistency, bands


def _checks(result: EvaluationResult, requirements, heading_scale: float) -> tuple:
    """Each requirement judged on the result's figures (consistency limits widened to
    what a correct sigma gives on this flight)."""
    figures = result.figures()
    bands, segments = result.consistency_bands, result.segments
    checks = []
    for req in requirements:
        value = figures.get(req.figure, math.nan)
        limit = req.limit_for(heading_scale)
        lower = req.lower
        note = ""
        band = bands.get(req.figure.split(".")[1]) if req.figure.startswith("consistency.") else None
        if band is not None:  # widened to what a correct sigma gives on this flight
            limit, lower = max(limit, band.upper), min(lower, band.lower)
            if (limit, lower) != (req.limit, req.lower):
                note = f"N_eff {band.n_eff:.1f}: a correct sigma gives {band.lo:.2f}-{band.hi:.2f} (99 %)"
        if math.isnan(value):
            passed = None
            note = _why_na(req.figure, segments)
        else:
            passed = bool(value <= limit and (lower is None or value >= lower))
            if math.isinf(value):
                note = "no estimate for some samples" if not req.figure.startswith("recovery") else "never back"
        checks.append(Check(req, float(value), float(limit), passed, note, lower))
    return tuple(checks)


def _why_na(figure: str, segments) -> str:
    seg = figure.split(".")[0]
    if figure.endswith("rotation_vertical"):
        return "no vertical flight"
    if seg == "recovery":
        return "no hard segment ended"
    if seg == "consistency":
        return "no sigma reported"
    if seg in segments and segments[seg].n == 0:
        return f"no {seg} segment"
    return "not formed"


def _replace_checks(result: EvaluationResult, checks: tuple) -> EvaluationResult:
    from dataclasses import replace

    return replace(result, checks=checks)
