"""Airframe profiles: named sets of estimator settings and air-data assumptions.

The estimator's defaults (:class:`sahrs.estimator.Settings`) are a fighter's: an
air-data envelope above 30 m/s, vanes for alpha and beta, a calibrated strapdown
magnetic detector and flight-control gyros. A profile changes, by field name, what
differs on another class of aircraft, and says what to do where the aircraft has no
vanes. Each profile is the same for every flight of its class (they are judged on all
the logs of docs/real-flights.md together, never tuned to one).

* ``fighter`` (the default): the settings as they are.
* ``transport``: a jet transport with vanes, 60-260 m/s, gentle maneuvers.
* ``light``: a light aircraft (25-90 m/s), often without vanes.
* ``small-uav``: a small fixed-wing UAV (8-35 m/s), hobby-grade MEMS gyros and
  magnetometer close to the motor and battery, no vanes.

**Assumptions** (printed as ``ASSUMED ...`` wherever they are made): without vanes the
``light`` and ``small-uav`` profiles take beta = 0 (coordinated flight, as the paper's
roll measurement assumes; the roll gate still checks ``|ny|``) and alpha = 0 (the
air-data pitch becomes the flight-path angle, so the pitch error contains the real
angle of attack); ``small-uav`` also delivers the latest airspeed and baro altitude
every frame (as a 30 Hz avionics bus does) instead of only at the air-data instants,
and switches the estimator on in the air (:func:`takeoff_time`): on the ground or the
water such an aircraft has no air-data measurement, and the magnetic vector alone leaves
the rotation about the field unobserved (the estimator's tilt drifts there), so the
replay starts it as an in-flight start (paper §3: initialization without an INS).

:func:`choose_profile` picks one from the data (airspeed range, vanes present, load
factor, sensor rates) and gives its reasons; :func:`apply_profile` turns a profile into
the settings and the substituted sensors for :func:`sahrs.estimator.run_batch`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Profile", "PROFILES", "PROFILE_NAMES", "choose_profile", "apply_profile", "profile_settings",
           "hold_air_data", "substitute_air_data"]  # fmt: skip


@dataclass(frozen=True)
class Profile:
    """A class of aircraft: ``settings`` overrides (Settings field -> value) and assumptions."""

    name: str
    description: str
    settings: dict = field(default_factory=dict)
    assume_alpha_zero: bool = False
    assume_beta_zero: bool = False
    hold_air_data: bool = False
    start_in_air: bool = False

    def assumptions(self) -> list[str]:
        out = []
        if self.assume_alpha_zero:
            out.append("alpha = 0 where no angle of attack is recorded")
        if self.assume_beta_zero:
            out.append("beta = 0 where no sideslip is recorded (coordinated flight)")
        if self.hold_air_data:
            out.append("air data held between samples (latest value every frame)")
        if self.start_in_air:
            out.append("estimator switched on in the air (airspeed above the envelope for 5 s)")
        return out

    def summary(self) -> str:
        sets = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.settings.items())
        return f"{self.name} ({self.description})" + (f"; settings {sets}" if sets else "; default settings")


PROFILES = {
    "fighter": Profile("fighter", "the estimator's defaults: vanes, air data above 30 m/s"),
    "transport": Profile(
        "transport",
        "jet transport, vanes, 60-260 m/s",
        settings=dict(tas_min_m_s=50.0, roll_rate_max_deg_s=8.0, alpha_max_deg=25.0),
    ),
    "light": Profile(
        "light",
        "light aircraft, 25-90 m/s, vanes optional",
        settings=dict(tas_min_m_s=20.0, alpha_max_deg=25.0, gyro_noise_deg_s_rthz=0.03, gyro_bias_walk_deg_s_rts=0.01),
        assume_alpha_zero=True,
        assume_beta_zero=True,
    ),
    "small-uav": Profile(
        "small-uav",
        "small fixed-wing UAV, 8-35 m/s, MEMS sensors, no vanes",
        settings=dict(
            tas_min_m_s=8.0,
            gyro_noise_deg_s_rthz=0.05,
            gyro_bias_walk_deg_s_rts=0.02,
            mag_noise_nT=300.0,
            field_error_nT=800.0,
            mag_bias_sigma_nT=1000.0,
            mag_bias_walk_nT_rts=10.0,
            mag_strength_tol=0.15,
            mag_dip_tol_deg=10.0,
            alpha_bias_sigma_deg=3.0,
            alpha_sigma_deg=2.0,
            roll_ny_max_g=0.1,
        ),
        assume_alpha_zero=True,
        assume_beta_zero=True,
        hold_air_data=True,
        start_in_air=True,
    ),
}
PROFILE_NAMES = tuple(PROFILES)


def profile_settings(profile: Profile, base=None):
    """The estimator settings of ``profile`` (its overrides on ``base`` or the defaults)."""
    from sahrs.estimator import Settings

    return dataclasses.replace(base or Settings(), **profile.settings)


def _rate_hz(t, values) -> float:
    ok = np.all(np.isfinite(np.asarray(values, dtype=float).reshape(len(t), -1)), axis=1)
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return float(np.count_nonzero(ok) / span) if span > 0 else 0.0


def choose_profile(sensors, meta: dict | None = None) -> tuple[Profile, str]:
    """The profile for these sensors and why (one line).

    Rules, in order, on the airspeed samples in the air (above 5 m/s: 50th and 95th
    percentiles), whether alpha/beta are recorded, the load factor's 99th percentile and
    the IMU and magnetometer rates:

    * no airspeed in the air: ``small-uav`` if the IMU rate (``meta["imu_rate_hz"]``,
      given by the log readers) is 100 Hz or more (an autopilot's MEMS IMU), else
      ``fighter`` (nothing tells the class: the defaults are kept);
    * median airspeed below 25 m/s: ``small-uav``;
    * median below 60 m/s: ``light``;
    * else ``fighter``: a transport in calm flight looks like a fighter in calm flight
      (speed, vanes and load factor alike), so ``transport`` is only chosen by name.
    """
    meta = meta or {}
    t = np.asarray(sensors.time_s, dtype=float)
    tas = np.asarray(sensors.tas_m_s, dtype=float)
    air = tas[np.isfinite(tas) & (tas > 5.0)]
    vanes = bool(np.any(np.isfinite(sensors.alpha)))
    mag_hz = _rate_hz(t, sensors.mag_b_nT)
    nz = np.asarray(sensors.load_factor_b, dtype=float)[:, 2]
    nz99 = float(np.nanpercentile(np.abs(nz), 99)) if np.any(np.isfinite(nz)) else float("nan")
    imu_hz = meta.get("imu_rate_hz")
    rates = f"IMU {imu_hz:.0f} Hz, " if imu_hz else ""
    rates += f"magnetometer {mag_hz:.0f} Hz" if mag_hz > 0 else "no magnetometer"
    vane_text = "vanes recorded" if vanes else "no vanes"
    if air.size < 30:
        if imu_hz and imu_hz >= 100.0:
            return PROFILES["small-uav"], f"no airspeed in flight; {rates} (autopilot-class sensors)"
        return PROFILES["fighter"], f"no airspeed in flight; {rates}: no class can be told, defaults kept"
    p50, p95 = np.percentile(air, [50, 95])
    speed = f"airspeed {p50:.0f} m/s median, {p95:.0f} m/s p95 in the air"
    if p50 < 25.0:
        return PROFILES["small-uav"], f"{speed}; {vane_text}; {rates}"
    if p50 < 60.0:
        return PROFILES["light"], f"{speed}; {vane_text}; {rates}"
    return PROFILES["fighter"], (f"{speed}; {vane_text}; |nz| p99 {nz99:.1f} g: the defaults "
                                 "(a transport is not told from a fighter in calm flight: --profile transport)")


def takeoff_time(sensors, tas_min_m_s: float, hold_s: float = 5.0) -> float | None:
    """First time (s) from which 90 % of the airspeed samples of the next ``hold_s`` seconds
    are above ``tas_min_m_s``; None if never."""
    t = np.asarray(sensors.time_s, dtype=float)
    v = np.asarray(sensors.tas_m_s, dtype=float)
    ok = np.isfinite(v)
    if not np.any(ok):
        return None
    ts, above = t[ok], (v[ok] > tas_min_m_s).astype(float)
    cum = np.r_[0.0, np.cumsum(above)]
    j = np.searchsorted(ts, ts + hold_s, side="right")
    full = ts + hold_s <= ts[-1]
    count = j - np.arange(ts.size)
    frac = (cum[j] - cum[:-1]) / np.maximum(count, 1)
    hit = np.flatnonzero(full & (frac >= 0.9) & (above > 0))
    return float(ts[hit[0]]) if hit.size else None


def hold_air_data(s):
    """Sensors with airspeed, baro altitude and the air-data angles held between samples."""
    from sahrs.io.logs import hold_samples

    changes = {}
    for name in ("tas_m_s", "baro_alt_m", "alpha", "beta"):
        v = getattr(s, name)
        ok = np.isfinite(v)
        if np.any(ok):
            held = hold_samples(s.time_s[ok], v[ok], s.time_s)
            held[s.time_s < s.time_s[ok][0]] = np.nan  # nothing before the first sample
            changes[name] = held
    return dataclasses.replace(s, **changes)


def substitute_air_data(s, beta_zero: bool, alpha_zero: bool):
    """Sensors with 0 in place of unrecorded alpha/beta at the air-data samples, and notes."""
    notes = []
    changes = {}
    air = np.isfinite(s.tas_m_s)
    if alpha_zero and np.all(np.isnan(s.alpha)):
        changes["alpha"] = np.where(air, 0.0, np.nan)
        notes.append("ASSUMED alpha = 0 (not recorded): the pitch error contains the real angle of attack")
    alpha = changes.get("alpha", s.alpha)
    if beta_zero and np.all(np.isnan(s.beta)):
        changes["beta"] = np.where(air | np.isfinite(alpha), 0.0, np.nan)
        notes.append("ASSUMED beta = 0 (not recorded): coordinated flight, as the roll gate's |ny| test checks")
    return (dataclasses.replace(s, **changes) if changes else s), notes


def apply_profile(sensors, profile: Profile, settings=None):
    """``(sensors, settings, notes)`` for the estimator under ``profile``.

    ``settings`` (optional) replaces the profile's settings entirely (a settings file
    built on the profile, :func:`settings_from_file`); the assumptions still apply.
    """
    notes = []
    if profile.hold_air_data:
        sensors = hold_air_data(sensors)
        notes.append("ASSUMED air data held between samples (latest value every frame, as a 30 Hz bus delivers it)")
    sensors, assumed = substitute_air_data(sensors, profile.assume_beta_zero, profile.assume_alpha_zero)
    notes.extend(assumed)
    return sensors, settings if settings is not None else profile_settings(profile), notes


def settings_from_file(path, profile: Profile):
    """A settings JSON file read on top of the profile's settings (the file's keys win)."""
    from sahrs.io.jsonconfig import dataclass_from_dict, read_json

    from sahrs.estimator import Settings

    return dataclass_from_dict(Settings, read_json(path, "settings file"), f"settings file {path}",
                               base=profile_settings(profile))  # fmt: skip


def profile_for_record(record, name: str | None = None, settings_path=None):
    """``(sensors, settings, note)`` for ``sahrs run``: the profile ``name`` or the one chosen
    from the record, its assumptions applied to the sensors, a settings file (optional) read
    on top of its settings, and one line saying which profile and why.

    A profile that starts in the air (:func:`takeoff_time`) returns the sensors from the
    take-off on (the note says so): ``sahrs run`` then pads the estimates of the rows before
    it with rows that hold no estimate (:meth:`sahrs.estimator.Estimates.padded_before`).
    """
    from sahrs.errors import InputError

    if name is None:
        profile, why = choose_profile(record.sensors, record.meta)
        why = f"chosen from the data: {why}"
    elif name in PROFILES:
        profile, why = PROFILES[name], "given"
    else:
        raise InputError(f"--profile must be one of {', '.join(PROFILES)}, got {name!r}")
    settings = settings_from_file(settings_path, profile) if settings_path else None
    sensors, settings, notes = apply_profile(record.sensors, profile, settings)
    if profile.start_in_air:
        tas_min = (settings or profile_settings(profile)).tas_min_m_s
        t_air = takeoff_time(record.sensors, tas_min)
        t0 = float(record.sensors.time_s[0])
        if t_air is not None and t_air - t0 > 1.0:
            from sahrs.evaluation.replay import keep_rows

            sensors = keep_rows(sensors, sensors.time_s >= t_air)
            notes.append(f"ASSUMED in-flight start: estimator switched on {t_air - t0:.1f} s after the record start, "
                         f"where the airspeed stays above {tas_min:g} m/s (no estimate before it)")  # fmt: skip
    note = f"profile {profile.summary()}, {why}" + "".join(f"; {n}" for n in notes)
    return sensors, settings, note
