"""Validation of one streaming sample (what the flight-record reader checks, for one frame),
and of the fields of a settings class (:func:`check_setting`, :func:`check_settings`).

:meth:`sahrs.estimator.Estimator.step` applies these rules before it touches its state
(the common frame, floats and float64 vectors, in its compiled step with the ranges of
:data:`LIMITS`; any other, and every refusal, through :func:`check_sample`), so a refused
call (an :class:`sahrs.errors.InputError` naming the argument) leaves the estimator
exactly as it was and the next good frame continues the run.

The physical ranges are the flight record's (``docs/flight-record.md``); the reader
(:mod:`sahrs.io.record`) takes them from here in file units. Units of the arguments
are those of :class:`sahrs.data.SensorData` (SI, radians).
"""

from __future__ import annotations

import math

import numpy as np

from sahrs.errors import InputError
from sahrs.igrf.coefficients import VALID_SPAN

__all__ = ["check_sample", "check_setting", "check_settings", "CHECKS", "LIMITS", "MAX_TIME_STEP_S",
           "GYRO_MAX_DEG_S", "MAG_MAX_NT", "N_MAX_G",
           "TAS_MAX_M_S", "ALT_MIN_M", "ALT_MAX_M", "ALT_RATE_MAX_M_S", "ANGLE_MAX_DEG"]

GYRO_MAX_DEG_S = 1000.0
"""Largest body rate a flight-control gyro measures (deg/s)."""
MAG_MAX_NT = 200_000.0
"""Largest magnetic-detector reading (nT; the Earth's field is at most 67,000 nT)."""
N_MAX_G = 15.0
"""Largest load factor on any axis (g)."""
TAS_MAX_M_S = 1500.0
"""Largest true airspeed (m/s; Mach 4.4 at sea level)."""
ALT_MIN_M, ALT_MAX_M = -2000.0, 50_000.0
"""Barometric altitude range (m)."""
ALT_RATE_MAX_M_S = 1000.0
"""Largest barometric altitude rate (m/s)."""
ANGLE_MAX_DEG = 90.0
"""Largest angle of attack or sideslip (deg)."""
MAX_TIME_STEP_S = 86_400.0
"""Longest step between two samples (1 day): beyond it the clock jumped, or the time is
not in seconds; the propagation would integrate the gap (cost proportional to its
length) and no attitude survives a day without a sample."""

_DEG = math.pi / 180.0

LIMITS = {
    # name: (shape, lo, hi, required) in SensorData units
    "gyro_b": ((3,), -GYRO_MAX_DEG_S * _DEG, GYRO_MAX_DEG_S * _DEG, True),
    "mag_b_nT": ((3,), -MAG_MAX_NT, MAG_MAX_NT, False),
    "tas_m_s": ((), 0.0, TAS_MAX_M_S, False),
    "alpha": ((), -ANGLE_MAX_DEG * _DEG, ANGLE_MAX_DEG * _DEG, False),
    "beta": ((), -ANGLE_MAX_DEG * _DEG, ANGLE_MAX_DEG * _DEG, False),
    "baro_alt_m": ((), ALT_MIN_M, ALT_MAX_M, False),
    "baro_alt_rate_m_s": ((), -ALT_RATE_MAX_M_S, ALT_RATE_MAX_M_S, False),
    "load_factor_b": ((3,), -N_MAX_G, N_MAX_G, False),
    "lat": ((), -math.pi / 2, math.pi / 2, False),
    "lon": ((), -2.0 * math.pi, 2.0 * math.pi, False),
    "decimal_year": ((), VALID_SPAN[0], VALID_SPAN[1], False),
}
"""Shape, physical range and whether a value is required (NaN refused), per argument."""


def _refuse_type(name, value, shape):
    try:
        got = np.shape(value)
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: not a number ({type(value).__name__} {value!r:.40})") from None
    expect = "a number" if shape == () else f"shape {shape}"
    raise InputError(f"{name}: expected {expect}, got shape {got if got else arr.shape}")


def _value(name, value, shape, lo, hi, required):
    """Check one argument; plain Python floats on the common path (this runs every frame)."""
    if value is None:
        if required:
            raise InputError(f"{name}: required, got None")
        return
    if type(value) is float:  # the common cases first
        values = (value,)
    elif type(value) is np.ndarray and value.shape == shape and value.dtype == np.float64:
        values = value.tolist() if shape else (float(value),)
    elif shape == ():
        if isinstance(value, (float, int)) and not isinstance(value, bool):
            values = (float(value),)
        elif isinstance(value, (np.floating, np.integer)) or (isinstance(value, np.ndarray) and value.shape == ()):
            values = (float(value),)
        else:
            _refuse_type(name, value, shape)
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name}: not a number ({type(value).__name__} {value!r:.40})") from None
        if arr.shape != shape:
            _refuse_type(name, value, shape)
        values = arr.tolist()
    if type(values) is tuple and len(values) == 1 and shape != ():
        _refuse_type(name, value, shape)
    for v in values:
        if v != v:  # NaN: no sample (refused where the value is required)
            if required:
                raise InputError(f"{name}: {list(values)} is not finite (this value is required every frame)")
            continue
        if not lo <= v <= hi:  # also +-inf
            raise InputError(f"{name}: value {v:g} outside the physical range [{lo:g}, {hi:g}]")


def check_sample(last_time_s: float, time_s, **values) -> float:
    """Validate one frame for :meth:`~sahrs.estimator.Estimator.step`; returns the time as float.

    Parameters
    ----------
    last_time_s : float
        Time of the previous accepted frame (``-inf`` before the first).
    time_s : float
        The frame's time: finite, later than ``last_time_s`` by at most
        :data:`MAX_TIME_STEP_S`.
    **values
        The frame's arguments by name (keys of :data:`LIMITS`); None or NaN for a
        missing sample (not for ``gyro_b``).

    Raises
    ------
    sahrs.errors.InputError
        Naming the argument: not a number, wrong shape, not finite where required,
        outside its physical range; time not finite, not increasing, or jumping.

    Examples
    --------
    >>> check_sample(-math.inf, 0.0, gyro_b=(0.0, 0.0, 0.0))
    0.0
    >>> check_sample(0.0, 1.0, gyro_b=(1e3, 0.0, 0.0))
    Traceback (most recent call last):
    ...
    sahrs.errors.InputError: gyro_b: value 1000 outside the physical range [-17.4533, 17.4533]
    """
    try:
        t = float(time_s)
    except (TypeError, ValueError):
        raise InputError(f"time_s: not a number ({type(time_s).__name__} {time_s!r:.40})") from None
    if not math.isfinite(t):
        raise InputError(f"time_s: {t} is not finite")
    if not t > last_time_s:
        raise InputError(f"time {t} s does not increase (last frame at {last_time_s} s)")
    if math.isfinite(last_time_s) and t - last_time_s > MAX_TIME_STEP_S:
        raise InputError(
            f"time jumps by {t - last_time_s:.6g} s (from {last_time_s} s to {t} s), more than "
            f"{MAX_TIME_STEP_S:g} s: a clock jump or a time not in seconds; start a new Estimator "
            "after such a gap"
        )
    for name, value in values.items():
        if name not in LIMITS:
            raise TypeError(f"unknown sample argument {name!r}")
        _value(name, value, *LIMITS[name])
    return t


CHECKS = (">=0", ">0", "fraction", "[0,1]", "count", "choice")
"""Range rules of a setting: finite and >= 0, finite and > 0, in (0, 1], in [0, 1], an
integer >= 1, one of the given choices."""


def check_setting(label: str, value, check: str = ">=0", choices=(), error=InputError) -> None:
    """Raise ``error`` naming ``label`` unless ``value`` obeys ``check`` (one of :data:`CHECKS`)."""
    if check == "choice":
        if value not in choices:
            raise error(f"{label} must be one of {choices}, not {value!r}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{label} must be a number, not {value!r}")
    if check == "count":
        if not isinstance(value, int) or value < 1:
            raise error(f"{label} must be an integer >= 1, not {value!r}")
        return
    if not math.isfinite(value) or value < 0:
        raise error(f"{label} must be finite and >= 0, not {value!r}")
    if check == ">0" and value <= 0:
        raise error(f"{label} must be > 0, not {value!r}")
    if check == "fraction" and not 0.0 < value <= 1.0:
        raise error(f"{label} must be in (0, 1], not {value!r}")
    if check == "[0,1]" and not value <= 1.0:
        raise error(f"{label} must be in [0, 1], not {value!r}")


def check_settings(obj, checks: dict, error=InputError) -> None:
    """Check the fields of a settings dataclass: ``checks`` maps field name to rule
    (:data:`CHECKS`); messages name ``ClassName.field``."""
    for name, check in checks.items():
        check_setting(f"{type(obj).__name__}.{name}", getattr(obj, name), check, error=error)
