"""Replay of real flight logs through the estimator: errors against the autopilot (``sahrs replay``).

Reads any log :func:`sahrs.io.logs.read_log` reads (PX4 ULog, ArduPilot DataFlash,
MAVLink tlog, the ArduPlane ``.mat``, the PX4 2014 text folder, OnSpeed ``.csv``, a flight
record, any table through a column map), chooses an airframe profile from the data
(:mod:`sahrs.evaluation.profiles`: settings and stated assumptions), runs
:func:`sahrs.estimator.run_batch` on the sensors only (never the reference), and prints the roll, pitch and heading errors against the
autopilot's own attitude (rms, max, percentiles of the absolute error), leaving out
frames where ``|reference pitch| > 60 deg`` (Euler roll and heading ill-defined) and
frames before the estimator's initialization (heading only where it is known: finite
``heading_sigma``), plus how often each measurement
group was used or rejected and why.

The magnetometer of these UAVs has its own errors. By default the replay first
calibrates it with an **attitude-free** robust sphere fit of the log's own raw readings
(hard-iron bias and one scale, scaled to the IGRF strength; :func:`sahrs.io.magfit.fit_mag_sphere`),
the counterpart of the paper's 4-DOF ground calibration that needs no INS; ``--mag-fit none``
replays the raw readings (robustness case), ``--calibration FILE`` uses a stored calibration.
Details and measured figures: ``docs/real-flights.md``.

:func:`replay` does the work; :mod:`sahrs.cli.replay` parses the command line, calls it
and prints the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sahrs.io.logs import FORMATS as LOG_FORMATS

__all__ = ["AxisErrors", "ReplayResult", "replay", "attitude_errors", "plot_replay", "MAG_FITS", "LOG_FORMATS"]

MAG_FITS = ("sphere", "ellipsoid", "none")
_DEG = math.pi / 180.0
PERCENTILES = (50, 95, 99)


@dataclass(frozen=True)
class AxisErrors:
    """Statistics of one axis' error (degrees): of e and of |e|."""

    n: int
    mean_deg: float
    rms_deg: float
    max_deg: float
    p50_deg: float
    p95_deg: float
    p99_deg: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _axis_errors(err_rad) -> AxisErrors | None:
    import numpy as np
    e = np.asarray(err_rad, dtype=float)
    if e.size == 0:
        return None
    if not np.all(np.isfinite(e)):
        inf = float("inf")
        return AxisErrors(int(e.size), float("nan"), inf, inf, inf, inf, inf)
    a = np.abs(e) / _DEG
    p = np.percentile(a, PERCENTILES)
    return AxisErrors(
        n=int(e.size),
        mean_deg=float(np.mean(e) / _DEG),
        rms_deg=float(np.sqrt(np.mean(a**2))),
        max_deg=float(np.max(a)),
        p50_deg=float(p[0]),
        p95_deg=float(p[1]),
        p99_deg=float(p[2]),
    )


def attitude_errors(est, ins, mask):
    """Per-frame errors (rad) ``wrap_pi(estimate - reference)``, shape (N, 3), and stats.

    Parameters
    ----------
    est : sahrs.estimator.Estimates
    ins : sahrs.data.InsData
        Reference on the same frames.
    mask : ndarray (N,) bool
        Frames counted.

    Returns
    -------
    (errors (N, 3) rad, {"roll": AxisErrors | None, "pitch": ..., "heading": ...})
    """
    import numpy as np
    from sahrs.rotation import wrap_pi

    e = np.column_stack(
        [
            wrap_pi(np.asarray(est.roll) - ins.roll),
            np.asarray(est.pitch) - ins.pitch,
            wrap_pi(np.asarray(est.heading) - ins.heading),
        ]
    )
    stats = {axis: _axis_errors(e[mask, i]) for i, axis in enumerate(("roll", "pitch", "heading"))}
    return e, stats


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay` (errors in degrees at the edges of this object)."""

    source: str
    format: str
    record: object  # FlightRecord
    estimates: object  # Estimates
    calibration: object | None  # Calibration used, or None (raw readings)
    mag_fit: str
    errors: dict  # axis -> AxisErrors | None
    error_series: object  # ndarray (N, 3), rad
    counted: object  # ndarray (N,), bool
    frames: int
    excluded: dict  # reason -> frames
    usage: dict  # group -> {status name: frames}
    notes: tuple = field(default_factory=tuple)
    profile: str = "fighter"
    profile_summary: str = ""
    settings: object = None  # Settings used

    def to_dict(self) -> dict:
        import numpy as np
        cal = None
        if self.calibration is not None:
            cal = {"kind": self.calibration.kind, "provenance": self.calibration.provenance}
        return {
            "source": self.source,
            "format": self.format,
            "frames": self.frames,
            "duration_s": float(self.record.sensors.time_s[-1] - self.record.sensors.time_s[0]),
            "counted_frames": int(np.count_nonzero(self.counted)),
            "excluded": self.excluded,
            "profile": self.profile,
            "profile_settings": self.profile_summary,
            "mag_fit": self.mag_fit,
            "calibration": cal,
            "errors_deg": {k: (v.to_dict() if v is not None else None) for k, v in self.errors.items()},
            "usage": self.usage,
            "reference": self.record.meta.get("reference", ""),
            "date": self.record.meta.get("date", ""),
            "notes": list(self.notes),
        }

    def format_table(self) -> str:
        d = self.to_dict()
        lines = [
            f"sahrs replay: {self.source} ({self.format}), {self.frames} frames, "
            f"{d['duration_s']:.1f} s, date {d['date']}",
            f"reference: {d['reference']}",
            f"profile: {self.profile_summary}",
            f"magnetometer: {self._cal_text()}",
            f"errors vs reference over {d['counted_frames']} frames"
            + "".join(f"; {v} {k}" for k, v in self.excluded.items() if v)
            + " (deg)",
            f"  {'':8s} {'rms':>7s} {'max':>7s} {'p50':>7s} {'p95':>7s} {'p99':>7s} {'mean':>7s}",
        ]
        for axis in ("roll", "pitch", "heading"):
            s = self.errors[axis]
            if s is None:
                lines.append(f"  {axis:8s} {'n/a':>7s}")
                continue
            lines.append(
                f"  {axis:8s} {s.rms_deg:7.2f} {s.max_deg:7.2f} {s.p50_deg:7.2f} {s.p95_deg:7.2f} "
                f"{s.p99_deg:7.2f} {s.mean_deg:+7.2f}"
            )
        names = sorted({k for u in self.usage.values() for k in u}, key=_status_order)
        lines.append("measurements (frames per status):")
        lines.append(f"  {'':6s} " + " ".join(f"{n:>11s}" for n in names))
        for group, u in self.usage.items():
            lines.append(f"  {group:6s} " + " ".join(f"{u.get(n, 0):11d}" for n in names))
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)

    def _cal_text(self) -> str:
        if self.calibration is None:
            return "raw readings (no calibration)"
        prov = self.calibration.provenance or {}
        if "residual_rms_nT" in prov:
            return (
                f"{prov.get('method', self.calibration.kind)}: {prov.get('samples_used', '?')} of "
                f"{prov.get('samples', '?')} samples, strength residual {prov['residual_rms_nT']:.0f} nT rms"
            )
        return f"calibration file ({self.calibration.kind})"


def _status_order(name: str) -> int:
    from sahrs.estimator import Status

    try:
        return int(Status[name.upper()])
    except KeyError:
        return 99


def _field_strength(sensors) -> float:
    import numpy as np
    from sahrs.igrf import field_ned

    alt = float(np.nanmedian(sensors.baro_alt_m)) if np.any(np.isfinite(sensors.baro_alt_m)) else 0.0
    lat = float(np.nanmedian(sensors.lat))
    lon = float(np.nanmedian(sensors.lon))
    return float(np.linalg.norm(field_ned(lat, lon, alt, float(sensors.decimal_year[0]))))


def _resolve_profile(profile, record):
    """The :class:`~sahrs.evaluation.profiles.Profile` to replay under, and the note saying why."""
    from sahrs.errors import InputError
    from sahrs.evaluation.profiles import PROFILES, choose_profile

    if profile is None:
        profile, why = choose_profile(record.sensors, record.meta)
        return profile, f"profile {profile.name} chosen from the data: {why}"
    if isinstance(profile, str):
        if profile not in PROFILES:
            raise InputError(f"--profile must be one of {', '.join(PROFILES)}, got {profile!r}")
        profile = PROFILES[profile]
    return profile, f"profile {profile.name} given"


def _settings_note(settings, profile) -> str:
    """The note naming the fields where ``settings`` differ from the profile's; empty when none."""
    if settings is None:
        return ""
    import dataclasses

    from sahrs.evaluation.profiles import profile_settings

    base = profile_settings(profile)
    changed = [f"{f.name}={getattr(settings, f.name)}" for f in dataclasses.fields(settings)
               if getattr(settings, f.name) != getattr(base, f.name)]  # fmt: skip
    return f"settings differ from the profile's: {', '.join(changed)}" if changed else ""


_DEPRECATED_ASSUMPTIONS = ("assume_beta_zero", "assume_alpha_zero", "hold_air_data")


def _deprecated_options(profile, settings, options: dict):
    """``(profile, settings, note)`` with the former keywords of :func:`replay` folded in:
    the substitutions added to the profile's assumptions, ``tas_min_m_s`` into the settings
    (``note`` says so; empty without it). A DeprecationWarning when any is given."""
    import dataclasses
    import warnings

    from sahrs.errors import InputError
    from sahrs.evaluation.profiles import profile_settings

    unknown = sorted(set(options) - set(_DEPRECATED_ASSUMPTIONS) - {"tas_min_m_s"})
    if unknown:
        raise TypeError(f"replay() got unexpected keyword argument(s) {', '.join(unknown)}")
    if not options:
        return profile, settings, ""
    warnings.warn(
        f"replay({', '.join(f'{k}=' for k in options)}...) is deprecated: put the substitutions in the profile "
        "(dataclasses.replace(profile, hold_air_data=True)) and tas_min_m_s in the settings",
        DeprecationWarning,
        stacklevel=3,
    )
    flags = {k: True for k in _DEPRECATED_ASSUMPTIONS if options.get(k)}
    if flags:
        profile = dataclasses.replace(profile, **flags)
    tas_min_m_s = options.get("tas_min_m_s")
    if tas_min_m_s is None:
        return profile, settings, ""
    if not (math.isfinite(tas_min_m_s) and tas_min_m_s > 0):
        raise InputError(f"--tas-min-m-s must be > 0, got {tas_min_m_s}")
    settings = (settings if settings is not None else profile_settings(profile)).replace(tas_min_m_s=float(tas_min_m_s))
    return profile, settings, f"air data valid above {tas_min_m_s:g} m/s (Settings.tas_min_m_s overridden)"


def replay(
    record,
    *,
    mag_fit: str = "sphere",
    calibration=None,
    settings=None,
    max_pitch_deg: float = 60.0,
    skip_s: float = 0.0,
    start_s: float = 0.0,
    profile=None,
    motor_model: bool = True,
    gyro_bias=None,
    **deprecated,
) -> ReplayResult:
    """Replay one flight record (from :mod:`sahrs.io.logs`) through the estimator.

    Parameters
    ----------
    record : FlightRecord
        Sensors and the reference attitude (``ins``); the estimator sees only
        ``record.sensors``.
    mag_fit : {"sphere", "ellipsoid", "none"}
        Attitude-free calibration of the raw magnetometer from this log's readings
        (ignored when ``calibration`` is given or the log has no magnetometer).
    calibration : Calibration, optional
        A stored calibration to use instead.
    settings : sahrs.estimator.Settings, optional
        Estimator settings, replacing the profile's (build them on the profile with
        :func:`sahrs.evaluation.profiles.settings_from_file`).
    profile : str or sahrs.evaluation.profiles.Profile, optional
        Airframe profile (:mod:`sahrs.evaluation.profiles`); chosen from the data when None
        (:func:`sahrs.evaluation.profiles.choose_profile`, its reason is in the notes). Its
        assumptions (alpha = 0, beta = 0 where not recorded; air data held every frame) say
        what is substituted for what the log lacks: add one with ``dataclasses.replace(
        PROFILES["fighter"], hold_air_data=True)``; the air-data bound is ``settings.tas_min_m_s``.
    motor_model : bool
        Regress out magnetic interference that follows the logged motor current or
        throttle (``record.meta["motor"]``), kept only where it lowers the strength
        residual by 10 % or more.
    gyro_bias : sahrs.estimator.GyroBias, optional
        An earlier run's gyro-bias memory as the prior (:func:`sahrs.estimator.run_batch`).
    max_pitch_deg : float
        Frames with ``|reference pitch|`` above this are not counted.
    start_s : float
        Switch the estimator on this many seconds after the log start (an in-flight
        start): earlier frames are not given to it at all (unlike ``skip_s``, which only
        leaves them out of the statistics).
    skip_s : float
        Frames in the first ``skip_s`` seconds are not counted (start-up).
    **deprecated
        ``assume_beta_zero``, ``assume_alpha_zero``, ``hold_air_data`` (added to the profile)
        and ``tas_min_m_s`` (into the settings), with a DeprecationWarning.

    Returns
    -------
    ReplayResult
    """
    import numpy as np
    from sahrs.errors import InputError
    from sahrs.estimator import run_batch

    if mag_fit not in MAG_FITS:
        raise InputError(f"--mag-fit must be one of {', '.join(MAG_FITS)}, got {mag_fit!r}")
    if record.ins is None:
        raise InputError("the record has no reference attitude (ins columns) to compare against")
    from sahrs.evaluation.profiles import apply_profile

    profile, note = _resolve_profile(profile, record)
    notes = [note]
    settings_note = _settings_note(settings, profile)
    profile, settings, tas_note = _deprecated_options(profile, settings, deprecated)
    record, start_s = _switch_on(record, start_s, profile, settings, notes)
    s, settings, assumed = apply_profile(record.sensors, profile, settings)
    notes.extend(([settings_note] if settings_note else []) + assumed + ([tas_note] if tas_note else []))
    s, calibration, have_mag, cal_label, motor_sigma = _magnetometer(
        s, record, calibration, mag_fit, motor_model, start_s, notes)
    _check_observable(s, record, have_mag, cal_label, notes)
    settings = _fit_field_error(settings, calibration, cal_label, notes)
    s, settings = _motor_noise(s, settings, motor_sigma, notes)

    est = run_batch(s, calibration=calibration, settings=settings, gyro_bias=gyro_bias)
    counted, errors, stats, excluded, started, heading_known = _count(
        est, record.ins, s.time_s, max_pitch_deg, skip_s, have_mag)
    _start_notes(est, s.time_s, started, heading_known, notes)
    return ReplayResult(
        source=str(record.meta.get("source", "")), format=str(record.meta.get("format", "")), record=record,
        estimates=est, calibration=calibration, mag_fit=cal_label, errors=stats, error_series=errors,
        counted=counted, frames=len(s), excluded=excluded, usage=_usage(est), notes=tuple(notes),
        profile=profile.name, profile_summary=profile.summary(), settings=settings,
    )


def _count(est, ins, time_s, max_pitch_deg, skip_s, have_mag):
    """``(counted, errors, stats, excluded, started, heading_known)``: the frames counted
    against the reference, the errors and their statistics, the frames left out per reason."""
    import numpy as np

    # Counted from the estimator's initialization (first finite estimate), not from its
    # "aligned" flag: stricter (the convergence is included), and it still counts where
    # the estimator never declares alignment (no magnetometer: heading never set).
    started = np.isfinite(np.asarray(est.roll)) & np.isfinite(np.asarray(est.pitch))
    steep = np.abs(ins.pitch) > max_pitch_deg * _DEG
    early = time_s < time_s[0] + skip_s
    invalid = ~np.asarray(ins.valid, dtype=bool)
    counted = started & ~steep & ~early & ~invalid
    errors, stats = attitude_errors(est, ins, counted)
    # heading unknown (the estimator's heading_sigma is inf: no magnetic detector, or not
    # set yet): those frames carry gyro drift from an arbitrary start, not a heading error
    heading_known = np.isfinite(np.asarray(est.heading_sigma, dtype=float))
    if not have_mag or not np.any(counted & heading_known):
        stats["heading"] = None  # not observable: the figure would be gyro drift from an arbitrary start
    elif not np.all(heading_known[counted]):
        stats["heading"] = _axis_errors(errors[counted & heading_known, 2])
    excluded = {
        f"|pitch|>{max_pitch_deg:g}deg": int(np.count_nonzero(steep)),
        "before initialization": int(np.count_nonzero(~started)),
        "reference invalid": int(np.count_nonzero(invalid)),
        f"first {skip_s:g}s": int(np.count_nonzero(early)),
    }
    return counted, errors, stats, excluded, started, heading_known


def _switch_on(record, start_s, profile, settings, notes):
    """``(record, start_s)`` from where the estimator is switched on: ``start_s`` after the
    log start, else (a profile that starts in the air) where the airspeed stays above the
    air-data bound, else the log start. Says so in ``notes``."""
    from sahrs.errors import InputError

    if start_s:
        if not (math.isfinite(start_s) and start_s > 0):
            raise InputError(f"--start-s must be >= 0, got {start_s}")
        record = _from_time(record, start_s)
        notes.append(f"estimator switched on {start_s:g} s after the log start")
    elif profile.start_in_air:
        from sahrs.evaluation.profiles import profile_settings, takeoff_time

        tas_min = (settings or profile_settings(profile)).tas_min_m_s
        t_air = takeoff_time(record.sensors, tas_min)
        t0 = float(record.sensors.time_s[0])
        if t_air is None:
            notes.append(f"airspeed never above {tas_min:g} m/s for 5 s: estimator switched on at the log start")
        elif t_air - t0 > 1.0:
            record = _from_time(record, t_air - t0)
            start_s = t_air - t0
            notes.append(f"ASSUMED in-flight start: estimator switched on {t_air - t0:.1f} s after the log start, "
                         f"where the airspeed stays above {tas_min:g} m/s (profile {profile.name})")  # fmt: skip
    return record, start_s


def _magnetometer(s, record, calibration, mag_fit, motor_model, start_s, notes):
    """``(sensors, calibration, have_mag, label, motor_sigma)``: the motor interference
    regressed out and the attitude-free fit made when no calibration is given (``label`` the
    calibration's source: file, sphere, ellipsoid, none or refused; ``motor_sigma`` the
    correction's sigma per frame, or None). Says so in ``notes``."""
    import numpy as np

    have_mag = bool(np.any(np.all(np.isfinite(s.mag_b_nT), axis=1)))
    cal_label = "file" if calibration is not None else (mag_fit if have_mag else "none")
    motor = record.meta.get("motor")
    motor_sigma = None
    if calibration is None and have_mag and motor is not None and motor_model and mag_fit != "none":
        s, motor_note, motor_sigma = _motor_interference(s, motor, record, start_s)
        notes.append(motor_note)
    if calibration is None and have_mag and mag_fit != "none":
        from sahrs.calibration import plausibility_problems
        from sahrs.io.magfit import fit_mag_sphere

        n_mag = int(np.count_nonzero(np.all(np.isfinite(s.mag_b_nT), axis=1)))
        if n_mag < 20:
            notes.append(f"magnetometer fit impossible ({n_mag} samples, at least 20 needed): raw readings used")
            calibration, cal_label = None, "none"
            problems = []
        else:
            calibration = fit_mag_sphere(s.mag_b_nT, _field_strength(s), kind=mag_fit)
            problems = plausibility_problems(calibration.params)
        if problems:
            import dataclasses

            notes.append(f"magnetometer fit REFUSED ({problems[0]}): the readings are not a magnetometer in the "
                         "Earth's field; magnetometer not used (heading unknown)")  # fmt: skip
            s = dataclasses.replace(s, mag_b_nT=np.full_like(s.mag_b_nT, np.nan))
            calibration, have_mag, cal_label, motor_sigma = None, False, "refused", None
    return s, calibration, have_mag, cal_label, motor_sigma


def _fit_field_error(settings, calibration, cal_label, notes):
    """Settings whose magnetic field error is at least the in-flight fit's own residual.

    The attitude-free fit leaves each calibrated reading off the IGRF strength by its
    residual (rms over the samples it kept). That residual is the radial component of the
    reading's error; an error of the same size along the two other axes is the least the
    reading carries (an isotropic error of sigma per axis has a radial rms of sigma), and it
    is slowly varying (interference, soft iron the sphere cannot model), so it goes into the
    correlated ``field_error_nT``. A stored calibration file is taken at its own word.
    """
    if calibration is None or cal_label not in ("sphere", "ellipsoid"):
        return settings
    resid = float(calibration.provenance.get("residual_rms_nT", 0.0))
    if resid > settings.field_error_nT:
        notes.append(f"magnetic field error {settings.field_error_nT:.0f} -> {resid:.0f} nT per axis: the in-flight "
                     "fit's strength residual (Settings.field_error_nT raised to it)")  # fmt: skip
        settings = settings.replace(field_error_nT=resid)
    return settings


def _check_observable(s, record, have_mag, cal_label, notes):
    """Refuse a log where nothing bounds the attitude; note what cannot be formed."""
    import numpy as np

    from sahrs.errors import InputError

    if not have_mag and not np.any(np.isfinite(s.tas_m_s)):
        why = "its magnetometer fit is implausible" if cal_label == "refused" else "it has no magnetometer"
        raise InputError(
            f"{record.meta.get('source', 'log')}: nothing bounds the attitude: {why} and it has no airspeed "
            "(the estimator needs the magnetic vector or the air data)"
        )
    if not have_mag and cal_label != "refused":
        notes.append("no magnetometer in this log: heading is not observable (heading errors are gyro drift)")
    if np.all(np.isnan(s.alpha)):
        notes.append("no angle of attack: air-data pitch and load-factor roll cannot be formed")
    elif np.all(np.isnan(s.beta)):
        notes.append("no sideslip: air-data pitch and load-factor roll cannot be formed")


def _start_notes(est, time_s, started, heading_known, notes):
    """Notes on when the estimator initialized and aligned, and frames it left without an estimate."""
    import numpy as np

    n = time_s.shape[0]
    aligned = np.asarray(est.aligned, dtype=bool)
    if not np.any(started):
        notes.append(
            "the estimator never initialized (it needs the air-data pitch and load-factor roll, or the "
            "magnetic vector and load factor for its fallback); another --profile may assume what the log "
            "lacks (docs/real-flights.md)"
        )
    if np.any(started):
        after = np.arange(n) >= int(np.argmax(started))
        nan_after = int(np.count_nonzero(after & ~(np.isfinite(np.asarray(est.roll))
                                                   & np.isfinite(np.asarray(est.pitch)))))  # fmt: skip
        if nan_after:
            notes.append(f"WARNING: {nan_after} frames without a roll/pitch estimate after the initialization")
    if np.any(started):
        t_init = float(time_s[np.argmax(started)] - time_s[0])
        notes.append(f"estimator initialized {t_init:.1f} s after it was switched on")
    if np.any(aligned):
        t_al = float(time_s[np.argmax(aligned)] - time_s[0])
        known = aligned & heading_known
        if np.any(known):
            t_h = float(time_s[np.argmax(known)] - time_s[0])
            what = "roll/pitch aligned" + (f" from {t_al:.1f} s, heading known from {t_h:.1f} s" if t_h > t_al
                                           else f" and heading known from {t_al:.1f} s")
        else:
            what = f"roll/pitch aligned from {t_al:.1f} s; heading unknown (heading_sigma = inf: no magnetic vector)"
        notes.append(f"{what}; aligned in {np.count_nonzero(aligned)} frames")
    else:
        notes.append("the estimator never declared itself aligned")


def _usage(est) -> dict:
    """Frames per status (lower-case :class:`sahrs.estimator.Status` name) of each measurement group."""
    import numpy as np

    from sahrs.estimator import MEASUREMENTS, Status

    status = np.asarray(est.status)
    usage = {}
    for j, group in enumerate(MEASUREMENTS):
        values, counts = np.unique(status[:, j], return_counts=True)
        usage[group] = {Status(int(v)).name.lower(): int(c) for v, c in zip(values, counts)}
    return usage


def _from_time(record, start_s: float):
    """The record without its first ``start_s`` seconds (sensors and reference)."""
    import numpy as np
    import dataclasses

    from sahrs.errors import InputError

    s = record.sensors
    keep = s.time_s >= s.time_s[0] + start_s
    if np.count_nonzero(keep) < 2:
        raise InputError(f"--start-s {start_s:g} is beyond the end of the log ({s.time_s[-1] - s.time_s[0]:.1f} s)")
    return dataclasses.replace(record, sensors=keep_rows(s, keep), ins=keep_rows(record.ins, keep))


def keep_rows(obj, keep):
    """A per-row dataclass (SensorData, InsData) with only the rows where ``keep`` is True."""
    import dataclasses

    import numpy as np

    return dataclasses.replace(
        obj,
        **{
            f.name: getattr(obj, f.name)[keep]
            for f in dataclasses.fields(obj)
            if isinstance(getattr(obj, f.name), np.ndarray) and getattr(obj, f.name).shape[:1] == keep.shape
        },
    )


def _motor_interference(s, motor, record, start_s):
    """``(sensors, note, sigma)``: the sensors with the motor-following magnetic interference
    regressed out (:func:`sahrs.io.magfit.fit_mag_interference`), a note, and the 1-sigma
    per axis and frame (nT) the correction leaves (None when nothing is corrected).

    That sigma has two parts: the fitted ``k``'s own uncertainty at the frame's signal
    (``|I - mean I| sqrt(trace C_k / 3)``), and the signal's timing: the logged signal is
    held between its samples, so a reading taken while it changes is corrected with the
    last sample instead of a value somewhere up to the next one; uniform in between, that
    is ``|k| / sqrt(3) * |I_next - I_held| / sqrt(12)`` per axis.
    """
    import dataclasses

    import numpy as np

    from sahrs.io.magfit import fit_mag_interference, interference_problems

    values = np.asarray(motor["values"], dtype=float)
    if values.shape[0] != len(s):  # the record was cut (--start-s)
        t_all = record.sensors.time_s
        values = np.interp(s.time_s, t_all, values) if values.shape[0] == len(t_all) else values[-len(s):]
    label = motor["label"]
    ok = np.all(np.isfinite(s.mag_b_nT), axis=1) & np.isfinite(values)
    spread = np.ptp(values[ok]) if np.any(ok) else 0.0
    if np.count_nonzero(ok) < 20 or spread <= 0:
        return s, f"motor signal {label} does not vary: no magnetic interference model", None
    field = _field_strength(s)
    fit = fit_mag_interference(s.mag_b_nT, values, field)
    k_txt = (f"k = ({', '.join(f'{v:.0f}' for v in fit.k_nT)}) +- ({', '.join(f'{v:.0f}' for v in fit.k_sigma_nT)}) "
             f"nT per {_unit(label)}")  # fmt: skip
    problems = interference_problems(fit, values[ok], field)
    if problems:
        return s, f"magnetic interference from {label}: not modelled, fit {problems[0]} ({k_txt})", None
    if fit.after_nT > 0.9 * fit.before_nT:
        return s, (f"magnetic interference from {label}: not modelled (strength residual "
                   f"{fit.before_nT:.0f} -> {fit.after_nT:.0f} nT rms, under 10 % better; {k_txt})"), None  # fmt: skip
    s = dataclasses.replace(s, mag_b_nT=np.where(ok[:, None], fit.corrected, s.mag_b_nT))
    held = np.where(np.isfinite(values), values, fit.signal_mean)
    changed = np.r_[np.flatnonzero(np.diff(held) != 0) + 1, held.size - 1]
    next_value = held[changed[np.searchsorted(changed, np.arange(held.size), side="right").clip(max=changed.size - 1)]]
    timing = float(np.linalg.norm(fit.k_nT)) / np.sqrt(3.0) * np.abs(next_value - held) / np.sqrt(12.0)
    sigma = np.hypot(fit.uncertainty_nT(held), timing)
    return s, (f"magnetic interference from {label} regressed out: {k_txt}, strength residual "
               f"{fit.before_nT:.0f} -> {fit.after_nT:.0f} nT rms"), sigma  # fmt: skip


def _unit(label: str) -> str:
    """The motor signal's unit from its label (``"BAT.Curr (A)"``: A; else throttle)."""
    from sahrs.io.record import motor_column

    return "A" if motor_column(label) == "motor_current_a" else "unit throttle"


def _motor_noise(s, settings, sigma, notes):
    """Gate and noise of the interference correction (:func:`_motor_interference`).

    A reading whose correction sigma exceeds the estimator's field error (its whole budget
    for a slowly varying error) is dropped; the mean square over the readings kept is added
    to ``field_error_nT`` (the estimator takes one noise for the whole flight).
    """
    import dataclasses

    import numpy as np

    if sigma is None:
        return s, settings
    have = np.all(np.isfinite(s.mag_b_nT), axis=1)
    gate = have & (sigma > settings.field_error_nT)
    keep = have & ~gate
    extra = float(np.sqrt(np.mean(sigma[keep] ** 2))) if np.any(keep) else 0.0
    if np.any(gate):
        s = dataclasses.replace(s, mag_b_nT=np.where(gate[:, None], np.nan, s.mag_b_nT))
    fe = float(np.hypot(settings.field_error_nT, extra))
    notes.append(f"interference correction: {np.count_nonzero(gate)} of {np.count_nonzero(have)} magnetometer "
                 f"samples gated (correction sigma above the {settings.field_error_nT:.0f} nT field error), "
                 f"rms correction sigma {extra:.0f} nT: field error {settings.field_error_nT:.0f} -> {fe:.0f} nT")  # fmt: skip
    return s, settings.replace(field_error_nT=fe)


# --------------------------------------------------------------------------- CLI


def plot_replay(result: ReplayResult, path) -> None:
    import numpy as np
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sahrs.io.atomic import atomic_write

    s, ins, est = result.record.sensors, result.record.ins, result.estimates
    t = s.time_s - s.time_s[0]
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    def wrapped(y_deg, period):
        # headings in [0, 360) and roll in [-180, 180): break the line at the wraps
        lo = 0.0 if period == "heading" else -180.0
        y = (np.asarray(y_deg, dtype=float) - lo) % 360.0 + lo
        jump = np.r_[False, np.abs(np.diff(y)) > 180.0]
        return np.where(jump, np.nan, y)

    for ax, name, ref, val in zip(
        axes[:3], ("roll", "pitch", "heading"), (ins.roll, ins.pitch, ins.heading), (est.roll, est.pitch, est.heading)
    ):
        ax.plot(t, wrapped(np.degrees(ref), name), "k--", lw=0.8, label="autopilot (reference)")
        ax.plot(t, wrapped(np.degrees(np.asarray(val)), name), "C0", lw=0.8, label="sahrs")
        ax.set_ylabel(f"{name} (deg)")
    axes[0].legend(loc="upper right", fontsize=8)
    e = np.where(result.counted[:, None], np.degrees(result.error_series), np.nan)
    for i, name in enumerate(("roll", "pitch", "heading")):
        if result.errors[name] is not None:  # heading: not observable without a magnetometer
            axes[3].plot(t, e[:, i], lw=0.8, label=name)
    axes[3].set_ylabel("error (deg)")
    axes[3].set_xlabel("time since log start (s)")
    if not result.counted.any():
        axes[3].text(0.5, 0.5, "no estimate (the estimator did not initialize)", transform=axes[3].transAxes,
                     ha="center", va="center")
    else:
        axes[3].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"sahrs replay: {result.source}", fontsize=10)
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
