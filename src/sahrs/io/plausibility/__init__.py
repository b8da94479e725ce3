"""Physical plausibility of a flight record as a whole: the unit mistakes physics can see.

A column in the wrong unit usually passes the range checks (9.8 "g" is inside +-15 g,
TAS in knots is inside 0-1500 m/s) and the estimator then runs with a wrong input and a
small sigma. Each check below compares a column with what physics says it must be,
over the whole record, and refuses it (an :class:`sahrs.errors.InputError` naming the
column, the measured figure and the likely unit) only when the evidence is strong; a
record that cannot tell (level flight, no turn, too few samples) passes that check.

======================  ==========================================================
column(s)               check
======================  ==========================================================
``time_s``              median step at most 1 s (milliseconds: 33 "s" at 30 Hz);
                        no step longer than a day (a clock jump)
``nx, ny, nz``          median |n| about 1 g (9.8: m/s^2); level flight nz = +1
``gyro_*``              rates against the INS attitude's rotation (rad/s)
``mag_*``               median strength >= 1,000 nT (microtesla, gauss); the body
                        field turns with the gyros as a right-handed triad does
                        (a sign-flipped axis does not, or needs an implausible hard
                        iron), and its dip has the IGRF sign
``tas_m_s``             turn kinematics: g_b - g0 n = dv/dt + omega x v, with the INS
                        attitude; without one |g0 n + dv/dt + omega x v| = g0 with the
                        gyros and their bias from the magnetometer's kinematics, or
                        fitted with the airspeed scale (knots, km/h, mph, ft/s)
``baro_alt_m`` and      their rates agree; the climb angle and the vertical
``baro_alt_rate_m_s``   acceleration agree with the INS attitude and the load factor;
                        without one, the climbs agree with the flight path that nx
                        (pitch and dV/dt), TAS and the vanes give (feet, ft/s)
``alpha_deg``           magnitude over an airborne record (radians)
``beta_deg``            a varying vane within hundredths of a degree while ny varies;
                        the side force's slope on beta against the lift's on alpha,
                        C_Y_beta / C_L_alpha (radians, or 57 times too large)
======================  ==========================================================

:func:`problems` returns the findings; :func:`check_record` raises the first one. The vanes'
checks are in :mod:`sahrs.io.plausibility.airdata`, the magnetometer's axes in
:mod:`sahrs.io.plausibility.magnetometer`.
Every figure is measured on the record itself, in SI and radians
(:class:`sahrs.data.SensorData`).
"""

from __future__ import annotations

import math

import numpy as np

from sahrs.data import InsData, SensorData
from sahrs.errors import InputError
from sahrs.io.plausibility._common import Finding, _integral, _likely_unit, _near, _robust_slope, _running_mean
from sahrs.io.plausibility.airdata import _alpha, _beta
from sahrs.io.plausibility.magnetometer import _mag
from sahrs.validation import MAX_TIME_STEP_S

__all__ = ["Finding", "problems", "check_record", "G0", "MEDIAN_STEP_MAX_S", "missing_groups", "check_alignable"]

G0 = 9.80665
"""Standard gravity (m/s^2): the load factor's unit."""
MEDIAN_STEP_MAX_S = 1.0
"""Longest median time step: a record slower than 1 Hz cannot carry a 30 Hz attitude."""
MAX_SAMPLES = 40_000
"""Longer records are decimated for the statistics (a decision, not a measurement)."""
MAG_MIN_MEDIAN_NT = 1_000.0
"""Median detector strength below which the readings cannot be nT (the Earth's field is >= 22,000 nT)."""
GYRO_CHECK_MIN_RATE_DEG_S = 5.0
GYRO_CHECK_MIN_SAMPLES = 30

_M_PER_FT = 0.3048
_UNITS_OF_SPEED = {  # factor by which the true value is larger than the file's, if read as m/s
    "knots": 0.514444,
    "km/h": 1.0 / 3.6,
    "mph": 0.44704,
    "ft/s": _M_PER_FT,
}


# ------------------------------------------------------------------------------ time


def _time(t: np.ndarray) -> list[Finding]:
    if t.shape[0] < 3:
        return []
    dt = np.diff(t)
    out = []
    med = float(np.median(dt))
    if med > MEDIAN_STEP_MAX_S:
        unit = "milliseconds" if med < 5_000.0 else "microseconds"
        out.append(Finding(("time_s",), (
            f"column time_s: median time step {med:.4g} s (a sample every {med / 60:.3g} min): is the time in "
            f"{unit}? sahrs reads seconds (a 30 Hz record steps 0.0333 s)"), med))
    big = float(dt.max())
    if big > MAX_TIME_STEP_S and not out:
        k = int(np.argmax(dt))
        out.append(Finding(("time_s",), (
            f"column time_s: the time jumps by {big:.6g} s at data row {k + 1} ({t[k]:.6f} s to {t[k + 1]:.6f} s), "
            f"more than {MAX_TIME_STEP_S:g} s: a clock jump; split the record there"), big))
    return out


# ------------------------------------------------------------------------ units of the rates


def check_mag_unit(label: str, mag: np.ndarray) -> None:
    """A detector in microtesla or gauss: median strength far below any geomagnetic field."""
    strength = np.linalg.norm(mag, axis=1)
    ok = np.isfinite(strength)
    if not ok.any():
        return
    median = float(np.median(strength[ok]))
    if median < MAG_MIN_MEDIAN_NT:
        unit = "microtesla" if median > 5.0 else "gauss (or microtesla)"
        raise InputError(
            f"{label}: columns mag_x_nT, mag_y_nT, mag_z_nT: median field strength {median:.3g} nT is far "
            f"below the Earth's (22,000-67,000 nT): are they in {unit}? sahrs reads nT"
        )


def check_gyro_unit(label: str, t: np.ndarray, gyro_b: np.ndarray, ins: InsData) -> None:
    """Gyros in rad/s in the deg/s columns (1/57 of the rotation rate the INS attitude shows),
    or degrees per second converted once more (57 times it). The ratio of a right column is
    0.85-1.15 on the simulated and real flights; the bounds, 0.15 and 1 / 0.15, lie between.

    Decided only where the INS attitude turns faster than :data:`GYRO_CHECK_MIN_RATE_DEG_S`
    for at least :data:`GYRO_CHECK_MIN_SAMPLES` samples (a level flight cannot tell).
    """
    stride = max(1, t.shape[0] // 20_000)  # a decision, not a measurement: 20k samples are plenty
    rows = np.zeros(t.shape[0], bool)
    rows[::stride] = True
    if np.count_nonzero(rows & np.asarray(ins.valid, bool)) < GYRO_CHECK_MIN_SAMPLES:
        return
    with np.errstate(all="ignore"):  # degenerate time steps give inf or NaN rates, which decide nothing
        omega, ok = _ins_rates(t, ins, rows)
        if omega is None or np.count_nonzero(ok) < GYRO_CHECK_MIN_SAMPLES:
            return
        ins_rate = np.linalg.norm(omega, axis=1)
        turning = ins_rate > np.radians(GYRO_CHECK_MIN_RATE_DEG_S)
        if np.count_nonzero(turning) < GYRO_CHECK_MIN_SAMPLES:
            return
        ratio = float(np.median(np.linalg.norm(gyro_b[ok][turning], axis=1) / ins_rate[turning]))
    if ratio < 0.15:
        raise InputError(
            f"{label}: columns gyro_*_deg_s: the rates are {ratio:.3f} times the rotation rate of the INS "
            f"attitude (1/57 = {math.pi / 180:.4f} would be rad/s): are they in rad/s? sahrs reads deg/s"
        )
    if ratio > 1.0 / 0.15:
        raise InputError(
            f"{label}: columns gyro_*_deg_s: the rates are {ratio:.3g} times the rotation rate of the INS "
            f"attitude ({180 / math.pi:.1f} would be deg/s multiplied by 180/pi once more): are they converted "
            "twice? sahrs reads deg/s"
        )


# ------------------------------------------------------------------------ load factor


def check_load_factor(label: str, n_b: np.ndarray) -> None:
    """Raise for a load factor not in g (before the per-row range check, whose +-15 g a
    record in m/s^2 may exceed here and there: the median tells the unit)."""
    found = _load_factor(n_b)
    if found:
        raise InputError(f"{label}: {found[0].message}")


def _load_factor(n_b: np.ndarray) -> list[Finding]:
    present = np.isfinite(n_b).any(axis=0)
    rows = np.isfinite(n_b[:, present]).all(axis=1)
    if not present.any() or np.count_nonzero(rows) < 30:
        return []
    mag = np.linalg.norm(n_b[rows][:, present], axis=1)
    med = float(np.median(mag))
    names = tuple(a for a, p in zip(("nx", "ny", "nz"), present) if p)
    cols = ", ".join(names)
    if med > 3.0:
        likely = " in m/s^2" if 0.6 * G0 < med < 1.6 * G0 else " in another unit"
        return [Finding(names, (
            f"columns {cols}: median load factor {med:.3g} g over the record (no aircraft holds more than 3 g "
            f"for long; 1 g is {G0} m/s^2): are they{likely}? sahrs reads g, n = -(specific force)/g0"), med)]
    if present[2]:
        nz = n_b[np.isfinite(n_b[:, 2]), 2]
        med_z = float(np.median(nz))
        if med_z < -0.5:
            return [Finding(("nz",), (
                f"column nz: median {med_z:.3g} g: level flight reads nz = +1 (the load factor is minus the "
                "specific force over g0, body z down): is its sign (or the axes) reversed?"), med_z)]
        if med < 0.3:
            return [Finding(names, (
                f"columns {cols}: median load factor {med:.3g} g over the record (level flight and the ground "
                "read 1 g): are they in g? sahrs reads g, n = -(specific force)/g0"), med)]
    return []


# ------------------------------------------------------------------- turn kinematics


def _ins_rates(t: np.ndarray, ins: InsData, rows: np.ndarray):
    """Body rates (N, 3) from the INS attitude's ZYX Euler-angle rates on ``rows`` (valid,
    below 70 deg of pitch, where the Euler rates are defined), and the rows used."""
    ok = rows & np.asarray(ins.valid, bool) & (np.abs(np.asarray(ins.pitch, float)) < np.radians(70.0))
    ok &= np.isfinite(ins.roll) & np.isfinite(ins.pitch) & np.isfinite(ins.heading)
    if np.count_nonzero(ok) < 3:
        return None, ok
    tt = t[ok]
    roll, pitch, heading = (np.unwrap(np.asarray(a, float)[ok]) for a in (ins.roll, ins.pitch, ins.heading))
    d_roll, d_pitch, d_heading = (np.gradient(a, tt) for a in (roll, pitch, heading))
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    omega = np.column_stack([
        d_roll - d_heading * sp,
        d_pitch * cr + d_heading * sr * cp,
        -d_pitch * sr + d_heading * cr * cp,
    ])
    return omega, ok


def _tas(s: SensorData, ins: InsData | None, t: np.ndarray, stride: int, gyro_bias_b=None,
         gyros: bool = True) -> list[Finding]:
    """TAS in another unit: by the turn kinematics with the INS attitude, else (``gyros``) with
    the gyros, their bias ``gyro_bias_b`` from the magnetometer's kinematics
    (:func:`_mag_kinematics`) or, where that is None, fitted with the airspeed scale."""
    fit = _tas_fit(s, ins, t, stride)
    if fit is None:
        return _tas_gyros(s, t, stride, gyro_bias_b) if gyros else []
    k, res_k, res_1 = fit
    # a clear fit to a unit's factor only: vanes or a load factor inconsistent with the
    # kinematics (a simulation's idealized roll, a vane that does not see the sideslip) fit
    # some other factor, and an inconsistent record is no unit mistake
    unit = _likely_unit(k, _UNITS_OF_SPEED)
    if unit is None or res_1 < 3.0 * res_k:
        return []
    return [Finding(("tas_m_s",), (
        f"column tas_m_s: the turn kinematics (gravity - load factor = dv/dt + omega x v, with the INS attitude) "
        f"fit an airspeed {k:.3g} times the column's (median residual {res_k:.2g} m/s^2 against {res_1:.2g} "
        f"as it is): is it in {unit}? sahrs reads m/s"), k)]


TAS_GYRO_RATIO = 4.0
"""The no-INS TAS check refuses when the column as it is leaves this many times the
residual of the best airspeed scale (a decision between a right column's ratio near 1
and a unit's, whose scale leaves the kinematics unexplained: the margins on simulated and real flights: docs/flight-record.md, printed by scripts/plausibility_margins.py)."""


TAS_GYRO_RATIO_FITTED_BIAS = 2.5
"""The same ratio where the gyro bias is fitted with each airspeed scale (no magnetometer to
tell it), judged on the rows that pull (|n| at least 0.08 g from 1) at rates below 10 deg/s
(3 s means of a fast roll are no kinematics). Fitting the bias lets a wrong scale explain
part of the kinematics, hence a lower ratio than :data:`TAS_GYRO_RATIO` (the margins on simulated and real flights: docs/flight-record.md, printed by scripts/plausibility_margins.py). Decided only where the residual as it is exceeds
:data:`TAS_FITTED_MIN_RESIDUAL` and the best scale is not the range's lower end
(kinematics too weak to tell pull every scale there)."""
TAS_FITTED_MIN_RESIDUAL = 0.25
"""m/s^2: below this residual of the column as it is the kinematics are too weak to tell a
unit (a decision; a right column's residual is the sensors' noise and the turbulence)."""


TAS_SCALES = np.exp(np.linspace(math.log(0.2), math.log(2.0), 47))
"""Airspeed scales searched by :func:`_tas_residuals_gyros` (1/5 to 2, 5 % apart)."""


def _tas_gyros(s: SensorData, t: np.ndarray, stride: int, gyro_bias_b) -> list[Finding]:
    res = _tas_residuals_gyros(s, t, stride, gyro_bias_b)
    if res is None:
        return []
    res_1, res_best, k_best, by_unit = res
    if gyro_bias_b is not None:
        decided = res_1 > TAS_GYRO_RATIO * res_best and res_1 > 0.5
    else:
        decided = (res_1 > TAS_GYRO_RATIO_FITTED_BIAS * res_best and res_1 > TAS_FITTED_MIN_RESIDUAL
                   and k_best > 1.05 * TAS_SCALES[0])
    if not decided:
        return []
    # the residual is shallow in the scale: name every unit that fits about as well as the best
    fits = sorted((u for u in by_unit if by_unit[u] < 2.0 * res_best), key=by_unit.get)
    hint = " or ".join(fits) if fits else "another unit"
    return [Finding(("tas_m_s",), (
        f"column tas_m_s: the turn kinematics (|g0 load factor + dv/dt + omega x v| = g0, with the gyros and "
        f"their bias {'from the magnetometer' if gyro_bias_b is not None else 'fitted'}) leave a median "
        f"residual of {res_1:.2g} m/s^2 with the column as it "
        f"is, {res_best:.2g} with it scaled by {k_best:.2g}: is it in {hint}? sahrs reads m/s"), k_best)]


def _tas_residuals_gyros(s: SensorData, t: np.ndarray, stride: int, gyro_bias_b):
    """Residuals of ``|g0 n + k (dv/dt + (omega - d) x v)| = g0`` for airspeed scales ``k``.

    Gravity has the strength g0 in any axes, so ``a_b = g_b - g0 n`` needs no attitude
    through its norm. ``v`` is the air-relative velocity in body axes from TAS and the
    vanes, ``omega`` the gyros and ``d`` their turn-on bias (``d x v`` is of the order of
    the turn term itself for a fast aircraft: it must be known, from the magnetometer's
    kinematics, or, where ``gyro_bias_b`` is None, fitted for each ``k`` by Gauss-Newton:
    a constant ``d x v`` cannot stand in for the turn term, which changes sign with the
    turn's direction; then only the rows that pull, ``||n| - 1| > 0.08`` g, at rates below
    10 deg/s count, since elsewhere the fitted bias takes up what a wrong scale leaves).
    Returns ``(median |r| at k = 1, the smallest median over
    scales 1/5..2, its k, {unit: median |r| at its factor})`` (m/s^2) or None where the
    record does not turn or pull enough to tell.
    """
    n_b = np.asarray(s.load_factor_b, float)
    tas = np.asarray(s.tas_m_s, float)
    if not (np.isfinite(n_b).any(axis=0).all() and np.isfinite(tas).any()):
        return None
    idx = np.flatnonzero(np.isfinite(n_b).all(axis=1) & np.isfinite(tas) & (np.nan_to_num(tas) > 20.0))
    if idx.shape[0] < 300:
        return None
    tt = t[idx]
    v_b = _air_velocity(s, idx, tas)
    w = np.asarray(s.gyro_b, float)[idx] - (0.0 if gyro_bias_b is None else np.asarray(gyro_bias_b, float))
    terms = _turn_terms(tt, v_b, w, np.hstack([G0 * n_b[idx], v_b, w]), stride)
    if terms is None:
        return None
    B, other = terms
    gn, v_mean, w_mean = other[:, :3], other[:, 3:6], other[:, 6:]
    if gyro_bias_b is None:  # the rows where the turn term is large and the 3 s means hold
        pulling = np.abs(np.linalg.norm(gn, axis=1) / G0 - 1.0) > 0.08
        pulling &= np.linalg.norm(w_mean, axis=1) < math.radians(10.0)
        if np.count_nonzero(pulling) < 100:
            return None
        B, gn, v_mean = B[pulling], gn[pulling], v_mean[pulling]

    def residual(k):
        a = gn + k * B
        if gyro_bias_b is None:  # (omega - d) x v = omega x v + v x d: Gauss-Newton for d
            d = np.zeros(3)
            for _ in range(3):
                norm = np.linalg.norm(a, axis=1)
                J = k * np.cross(a / norm[:, None], v_mean)  # d|a|/dd, a = gn + k (B + v x d)
                step, *_ = np.linalg.lstsq(J, G0 - norm, rcond=None)
                d = d + step
                a = gn + k * (B + np.cross(v_mean, d))
        return float(np.median(np.abs(np.linalg.norm(a, axis=1) - G0)))

    res = np.array([residual(float(k)) for k in TAS_SCALES])
    best = int(np.argmin(res))
    return residual(1.0), float(res[best]), float(TAS_SCALES[best]), {u: residual(f) for u, f in _UNITS_OF_SPEED.items()}


def _turn_terms(tt: np.ndarray, v_b: np.ndarray, w: np.ndarray, other: np.ndarray, stride: int):
    """The body-axes acceleration ``B = dv/dt + omega x v`` (m/s^2) and ``other`` (N, k) on the
    same rows, both as 3 s running means (airspeed and vane noise differentiated at 30 Hz, and
    gusts, would dominate dv/dt), where ``2 < |B| < 150`` m/s^2 (a turn or a pull-up, not a
    glitch), every ``stride``-th; None where fewer than 100 such rows."""
    step = float(np.median(np.diff(tt)))
    m = max(1, int(round(3.0 / step))) if step > 0 else 1
    if tt.shape[0] < 10 * m:
        return None
    v_b, w, other, tt = (_running_mean(a, m) for a in (v_b, w, other, tt))
    with np.errstate(invalid="ignore", divide="ignore"):
        dv = np.gradient(v_b, tt, axis=0)
    B = dv + np.cross(w, v_b)
    size = np.linalg.norm(B, axis=1)
    good = np.isfinite(B).all(axis=1) & np.isfinite(other).all(axis=1) & (size > 2.0) & (size < 150.0)
    if np.count_nonzero(good) < 100:
        return None
    return B[good][::stride], other[good][::stride]


def _air_velocity(s: SensorData, idx: np.ndarray, tas: np.ndarray) -> np.ndarray:
    """The air-relative velocity in body axes (m/s) on rows ``idx`` from TAS, alpha and beta
    (vanes held between their samples, 0 where the record has none)."""
    from sahrs.data import hold_last  # vanes sampled slower than the frame: hold between samples

    alpha = np.nan_to_num(hold_last(np.asarray(s.alpha, float)))[idx]
    beta = np.nan_to_num(hold_last(np.asarray(s.beta, float)))[idx]
    return tas[idx, None] * np.column_stack([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])


def _tas_fit(s: SensorData, ins: InsData | None, t: np.ndarray, stride: int):
    """Fit the airspeed scale ``k`` in ``g_b - g0 n = k (dv/dt + omega x v)`` over the record.

    ``g_b`` is gravity in body axes and ``omega`` the body rate, both from the INS
    attitude (the gyros carry a turn-on bias that, times the airspeed, is of the order
    of the term itself); ``v`` is the air-relative velocity in body axes from TAS, alpha
    and beta (a constant wind drops out). In level unaccelerated flight both sides
    vanish and nothing is learned; in turns and pull-ups ``omega x v`` is several m/s^2.
    """
    if ins is None:
        return None
    n_b = np.asarray(s.load_factor_b, float)
    tas = np.asarray(s.tas_m_s, float)
    if not (np.isfinite(n_b).any(axis=0).all() and np.isfinite(tas).any()):
        return None
    from sahrs.rotation import down_in_body

    rows = np.isfinite(n_b).all(axis=1) & np.isfinite(tas) & (np.nan_to_num(tas) > 20.0)
    w, ok = _ins_rates(t, ins, rows)
    if w is None or np.count_nonzero(ok) < 300:
        return None
    idx = np.flatnonzero(ok)
    tt = t[idx]
    v_b = _air_velocity(s, idx, tas)
    g_b = G0 * down_in_body(np.asarray(ins.roll, float)[idx], np.asarray(ins.pitch, float)[idx])  # gravity
    terms = _turn_terms(tt, v_b, w, g_b - G0 * n_b[idx], stride)
    if terms is None:
        return None
    B, lhs = terms
    k = float(np.sum(lhs * B) / np.sum(B * B))
    res_k = float(np.median(np.linalg.norm(lhs - k * B, axis=1)))
    res_1 = float(np.median(np.linalg.norm(lhs - B, axis=1)))
    return k, res_k, res_1


# ------------------------------------------------------------------- barometric altitude


def _window_rate(t, h, span_s):
    """Rate of ``h`` from differences over +-span/2 (NaN where the window is incomplete)."""
    ok = np.isfinite(h)
    if np.count_nonzero(ok) < 10:
        return np.full(t.shape, np.nan)
    ti, hi = t[ok], h[ok]
    lo = np.interp(t - span_s / 2, ti, hi, left=np.nan, right=np.nan)
    up = np.interp(t + span_s / 2, ti, hi, left=np.nan, right=np.nan)
    return (up - lo) / span_s


def _through_origin(x, y, min_spread):
    ok = np.isfinite(x) & np.isfinite(y)
    if np.count_nonzero(ok) < 100:
        return None
    x, y = x[ok], y[ok]
    if float(np.sqrt(np.mean(x * x))) < min_spread:
        return None
    return float(np.sum(x * y) / np.sum(x * x))


def _baro(s: SensorData, ins: InsData | None, t: np.ndarray) -> list[Finding]:
    alt = np.asarray(s.baro_alt_m, float)
    rate = np.asarray(s.baro_alt_rate_m_s, float)
    have_alt, have_rate = np.isfinite(alt).sum() >= 100, np.isfinite(rate).sum() >= 100
    out = []
    if have_alt and have_rate:
        dh = _window_rate(t, alt, 2.0)
        k = _through_origin(dh, rate, 2.0)
        if k is not None and not 0.7 < k < 1.4:
            unit = ("ft/s (or baro_alt_m in metres and the rate in feet)" if _near(k, 3.28084, 0.15)
                    else "feet (baro_alt_m) while the rate is in m/s" if _near(k, 1 / 3.28084, 0.15)
                    else "another unit")
            out.append(Finding(("baro_alt_rate_m_s", "baro_alt_m"), (
                f"columns baro_alt_rate_m_s and baro_alt_m disagree: the rate column is {k:.3g} times the rate "
                f"of the altitude column: is one of them in {unit}? sahrs reads m and m/s"), k))
            return out
    if ins is None:
        return out + _flight_path_leveled(s, t, alt, rate, have_alt, have_rate)
    out += _flight_path(s, ins, t, alt, rate, have_alt, have_rate)
    if out or not np.isfinite(s.load_factor_b).all(axis=1).any():
        return out
    # vertical acceleration from the load factor and the INS attitude: hdd = g0 (n_down - 1)
    from sahrs.rotation import down_in_body

    n_b = np.asarray(s.load_factor_b, float)
    ok = np.asarray(ins.valid, bool) & np.isfinite(n_b).all(axis=1)
    if np.count_nonzero(ok) < 300:
        return out
    down_b = down_in_body(np.asarray(ins.roll, float)[ok], np.asarray(ins.pitch, float)[ok])
    n_down = np.einsum("nj,nj->n", down_b, n_b[ok])  # down component of the load factor
    acc = np.full(t.shape, np.nan)
    acc[ok] = G0 * (n_down - 1.0)
    ta = t[ok]
    if ta.shape[0] < 300:
        return out
    # change of the vertical rate over 4 s: predicted (integral of acc) and measured (baro)
    cum = _integral(acc[ok], ta)
    span = 4.0
    tq = ta[(ta > ta[0] + span) & (ta < ta[-1] - span)][::5]
    if tq.shape[0] < 50:
        return out
    predicted = np.interp(tq + span / 2, ta, cum) - np.interp(tq - span / 2, ta, cum)
    for name, series, is_rate in (("baro_alt_m", alt, False), ("baro_alt_rate_m_s", rate, True)):
        if not (have_rate if is_rate else have_alt):
            continue
        vz = series if is_rate else _window_rate(t, alt, 2.0)
        ok_v = np.isfinite(vz)
        if np.count_nonzero(ok_v) < 100:
            continue
        vq_hi = np.interp(tq + span / 2, t[ok_v], vz[ok_v], left=np.nan, right=np.nan)
        vq_lo = np.interp(tq - span / 2, t[ok_v], vz[ok_v], left=np.nan, right=np.nan)
        k = _through_origin(predicted, vq_hi - vq_lo, 4.0)
        if k is not None and _near(k, 3.28084, 0.25):
            unit = "ft/s" if is_rate else "feet"
            out.append(Finding((name,), (
                f"column {name}: its vertical {'rate changes' if is_rate else 'speed changes'} {k:.3g} times as "
                "fast as the load factor and the INS attitude accelerate the aircraft: is it in "
                f"{unit}? sahrs reads {'m/s' if is_rate else 'metres'}"), k))
            break
    return out


def _flight_path(s, ins, t, alt, rate, have_alt, have_rate) -> list[Finding]:
    """The climb angle of the barometric rate against the INS attitude's flight path.

    ``sin(gamma) = hdot / V`` from the barometer and TAS; from the attitude and the
    vanes, ``sin(gamma) = sin(theta) cos(alpha) cos(beta) - cos(theta) (sin(phi) sin(beta)
    + cos(phi) sin(alpha) cos(beta))`` (no vertical wind). Their slope over the record is
    1; an altitude in feet makes it 3.28. Fitted with an intercept (a vane's offset, or
    no vanes at all, shifts but does not tilt the line); decided only where the record
    climbs and descends.
    """
    tas = np.asarray(s.tas_m_s, float)
    if not np.isfinite(tas).any():
        return []
    from sahrs.data import hold_last

    a = np.nan_to_num(hold_last(np.asarray(s.alpha, float)))
    b = np.nan_to_num(hold_last(np.asarray(s.beta, float)))
    v = hold_last(tas)
    phi, th = np.asarray(ins.roll, float), np.asarray(ins.pitch, float)
    sin_g = np.sin(th) * np.cos(a) * np.cos(b) - np.cos(th) * (
        np.sin(phi) * np.sin(b) + np.cos(phi) * np.sin(a) * np.cos(b))
    base = np.asarray(ins.valid, bool) & np.isfinite(sin_g) & (np.nan_to_num(v) > 20.0)
    candidates = (("baro_alt_rate_m_s", rate, have_rate), ("baro_alt_m", _window_rate(t, alt, 2.0), have_alt))
    for name, hdot, present in candidates:
        if not present:
            continue
        ok = base & np.isfinite(hdot)
        if np.count_nonzero(ok) < 300:
            continue
        x, y = sin_g[ok], hdot[ok] / v[ok]
        x, y = x - x.mean(), y - y.mean()
        if float(np.sqrt(np.mean(x * x))) < math.sin(math.radians(1.0)):
            return []  # level flight: cannot tell
        k = float(np.sum(x * y) / np.sum(x * x))
        if _near(k, 3.28084, 0.25):
            unit = "ft/s" if name == "baro_alt_rate_m_s" else "feet"
            both = " (and baro_alt_m, whose rate agrees with it, in feet)" if have_alt and name != "baro_alt_m" else ""
            return [Finding((name,), (
                f"column {name}: its climb angle (rate / TAS) is {k:.3g} times the flight path the INS attitude "
                f"and the vanes give: is it in {unit}{both}? sahrs reads {'m/s' if unit == 'ft/s' else 'metres'}"),
                k)]
    return []


FLIGHT_PATH_SPAN_S = 10.0
"""Length of the windows over which :func:`_flight_path_leveled` compares climbs (s)."""
FLIGHT_PATH_LEVEL_G = 0.3
"""Wings near level for :func:`_flight_path_leveled`: ``||n| - 1|`` below this on 3 s means
(a coordinated turn's ``|n| = 1 / cos(phi)``: bank below 40 deg, where leaving the roll out
of the flight path costs ``V sin(alpha) (1 - cos(phi))``, a tenth of ``V sin(alpha)``; a
pull-up, wings level, stays in; 0.1 g would leave out turns banked beyond 25 deg)."""
FLIGHT_PATH_SEGMENT_S = 3600.0
""":func:`_flight_path_leveled` takes its windows an hour of the record at a time and fits
them together: its memory is an hour's whatever the record's length (a window across two
segments is left out)."""
FLIGHT_PATH_MIN_TAS_M_S = 8.0
"""Slowest airspeed counted by :func:`_flight_path_leveled` (a small UAV cruises at 12 m/s)."""
FLIGHT_PATH_MIN_CORRELATION = 0.8
"""Correlation of the measured and the predicted climbs below which the leveled flight path
decides nothing (a record that holds its altitude or climbs steadily correlates weakly;
the margins on simulated and real flights: docs/flight-record.md, printed by scripts/plausibility_margins.py)."""
FLIGHT_PATH_FEET_TOL = 0.35
"""A slope within a factor ``exp(0.35)`` of 3.28 (2.3..4.7) is feet (the vanes and the
wings-level assumption scatter the slope of a right column about 1; the margins on simulated and real flights: docs/flight-record.md, printed by scripts/plausibility_margins.py)."""


def _flight_path_leveled(s, t, alt, rate, have_alt, have_rate) -> list[Finding]:
    """Altitude or its rate in feet, without an attitude (:func:`_flight_path_leveled_fit`)."""
    fit = _flight_path_leveled_fit(s, t, alt, rate, have_alt, have_rate)
    if fit is None:
        return []
    name, k, r = fit
    if not (r > FLIGHT_PATH_MIN_CORRELATION and _near(k, 3.28084, FLIGHT_PATH_FEET_TOL)):
        return []
    is_rate = name == "baro_alt_rate_m_s"
    unit = "ft/s" if is_rate else "feet"
    both = " (and baro_alt_m, whose rate agrees with it, in feet)" if have_alt and is_rate else ""
    return [Finding((name,), (
        f"column {name}: its climbs over {FLIGHT_PATH_SPAN_S:g} s windows are {k:.3g} times those the "
        f"load factor, TAS and the vanes give (nx = -sin(pitch) - dV/dt / g0; correlation {r:.2f}): is it "
        f"in {unit}{both}? sahrs reads {'m/s' if is_rate else 'metres'}"), k)]


def _flight_path_leveled_fit(s, t, alt, rate, have_alt, have_rate):
    """The barometric climbs against the flight path from the accelerometers, without an attitude.

    Along body x the load factor holds the pitch and the acceleration whatever the roll:
    ``nx = -sin(theta) - a_x / g0``, ``a_x = dV/dt + q V sin(alpha) - r V sin(beta)``, whose
    rate terms are left out (second order with wings level, and the gyros' turn-on bias,
    up to 2 deg/s, would add more than they take away). With wings near level
    (:data:`FLIGHT_PATH_LEVEL_G`), ``hdot = V sin(gamma)``, ``sin(gamma) = sin(theta)
    cos(alpha) cos(beta) - cos(theta) sin(alpha) cos(beta)`` (the roll left out), so over a window
    the climb is ``int(-V nx cos(alpha) cos(beta) - ...) dt - cos(alpha) cos(beta) d(V^2) / (2 g0)``:
    an integral, with no differentiated airspeed. Its slope against the barometric climb (the
    altitude's change, or the rate's integral) over 10 s windows, fitted with an intercept (a
    vane's or an accelerometer's offset shifts the line) and once more without the glitches
    (:func:`_robust_slope`), is 1; an altitude or a rate in feet makes it 3.28. Decided
    only where the two correlate (the record climbs and descends). Returns (the column
    fitted: the rate where present, else the altitude; the slope; the correlation) or None
    where the record has too few level windows.
    """
    from sahrs.data import hold_last

    n_b = np.asarray(s.load_factor_b, float)
    v = hold_last(np.asarray(s.tas_m_s, float))
    if not np.isfinite(v).any():
        return None
    a = np.nan_to_num(hold_last(np.asarray(s.alpha, float)))
    b = np.nan_to_num(hold_last(np.asarray(s.beta, float)))
    cuts = np.searchsorted(t, np.arange(t[0], t[-1], FLIGHT_PATH_SEGMENT_S)[1:])
    edges = list(zip([0, *cuts], [*cuts, t.shape[0]]))
    candidates = (("baro_alt_rate_m_s", rate, have_rate, True), ("baro_alt_m", alt, have_alt, False))
    for name, series, present, is_rate in candidates:
        if not present:
            continue
        h = hold_last(series)
        parts = [_level_climbs(t[i:j], n_b[i:j], v[i:j], a[i:j], b[i:j], h[i:j], is_rate) for i, j in edges]
        parts = [part for part in parts if part is not None]
        if sum(x.shape[0] for x, _ in parts) < 40:
            continue
        k, r = _robust_slope(np.concatenate([x for x, _ in parts]), np.concatenate([y for _, y in parts]))
        return name, k, r  # the first present column decides (a rate whose altitude is in feet agrees with it)
    return None


def _level_climbs(t, n_b, v, a, b, h, is_rate):
    """The climbs of :func:`_flight_path_leveled_fit` over the wings-level windows of one
    segment of the record (its columns, the gaps held): (from the accelerometers, from
    the barometer), or None where the segment has fewer than 300 usable rows."""
    idx = np.flatnonzero(np.isfinite(n_b).all(axis=1) & (np.nan_to_num(v) > FLIGHT_PATH_MIN_TAS_M_S) & np.isfinite(h))
    if idx.shape[0] < 300:
        return None
    tt, n, vv = t[idx], n_b[idx], v[idx]
    ca, sa, cb = np.cos(a[idx]), np.sin(a[idx]), np.cos(b[idx])
    cos_th = np.sqrt(np.clip(1.0 - n[:, 0] ** 2, 0.0, 1.0))
    climb_rate = vv * (-n[:, 0] * ca * cb - cos_th * sa * cb)
    m = max(1, int(round(3.0 / float(np.median(np.diff(tt))))))  # 3 s means of V for V^2 (its noise squared)
    v_mean = np.interp(tt, _running_mean(tt, m), _running_mean(vv, m)) if tt.shape[0] > m else vv
    energy = v_mean ** 2 / (2.0 * G0)
    cum_rate = _integral(climb_rate, tt)
    measured = _integral(h[idx], tt) if is_rate else h[idx]
    n_mean = np.column_stack([np.interp(tt, _running_mean(tt, m), _running_mean(n[:, j], m)) for j in range(3)]) \
        if tt.shape[0] > m else n  # a small UAV's vibration shakes the single samples by 0.1 g and more
    turning = _integral((np.abs(np.linalg.norm(n_mean, axis=1) - 1.0) > FLIGHT_PATH_LEVEL_G).astype(float), tt)
    i0 = np.searchsorted(tt, np.arange(tt[0], tt[-1] - FLIGHT_PATH_SPAN_S, 0.5))
    i1 = np.searchsorted(tt, tt[i0] + FLIGHT_PATH_SPAN_S)
    keep = i1 < tt.shape[0]
    i0, i1 = i0[keep], i1[keep]
    level = (turning[i1] - turning[i0]) < 0.05 * FLIGHT_PATH_SPAN_S
    i0, i1 = i0[level], i1[level]
    x = cum_rate[i1] - cum_rate[i0] - 0.5 * ((ca * cb)[i0] + (ca * cb)[i1]) * (energy[i1] - energy[i0])
    return x, measured[i1] - measured[i0]


# ---------------------------------------------------------------------------- entry


def problems(sensors: SensorData, ins: InsData | None = None) -> list[Finding]:
    """Every implausible column of a record (empty when all pass or cannot tell).

    Parameters
    ----------
    sensors : SensorData
        In SI and radians.
    ins : InsData or None
        The INS attitude when the record has one (it decides the altitude's unit).
    """
    t = np.asarray(sensors.time_s, float)
    found = _time(t)
    if found:  # every other check differentiates over time
        return found
    stride = max(1, t.shape[0] // MAX_SAMPLES)
    with np.errstate(all="ignore"):  # degenerate records give NaN figures, which decide nothing
        found += _load_factor(np.asarray(sensors.load_factor_b, float))
        found += _alpha(sensors)
        if not found:
            found += _beta(sensors)
        if not found:
            mag_found, gyro_bias_b = _mag(sensors, t)
            found += _tas(sensors, ins, t, stride, gyro_bias_b, gyros=not mag_found)
            found += _baro(sensors, ins, t)
            found += mag_found
    return found


def check_record(label: str, sensors: SensorData, ins: InsData | None = None) -> None:
    """Raise :class:`sahrs.errors.InputError` for the first implausible column (see :func:`problems`)."""
    found = problems(sensors, ins)
    if found:
        raise InputError(f"{label}: {found[0].message}")


# ------------------------------------------------------------------------- sensor groups

_EFFECTS = {
    "magnetometer": "no magnetic-vector update: the heading is not observed (sigma inf) and the load-factor roll "
                    "carries a yaw-rate bias only the heading could separate (roll sigma widened for it)",
    "air data": "no air-data pitch nor load-factor roll: the rotation about the magnetic field is not observed "
                "(roll and pitch sigmas widened to the bound the field's dip sets, heading sigma inf)",
    "position": "no IGRF reference field: the magnetic vector cannot be used, the magnetometer is left out and the "
                "record runs as one without it (heading sigma inf, roll sigma widened)",
}


def missing_groups(sensors: SensorData) -> list[tuple[str, str]]:
    """Sensor groups the record lacks entirely, each with what that does to the estimate.

    The groups and the rule (:func:`sahrs.estimator.missing.absent_groups`): a group is
    missing when none of its samples is finite (air data: when any of TAS, alpha, beta or
    the barometric altitude has no sample, since the pitch and the roll need all of them).
    The estimator then runs with honest sigmas (:mod:`sahrs.estimator.missing`).
    """
    from sahrs.estimator.missing import absent_groups

    return [(name, _EFFECTS[name]) for name in absent_groups(sensors)]


def check_alignable(label: str, sensors: SensorData) -> None:
    """Refuse a record the estimator can never align: its roll needs the load factor's ny and nz."""
    n_b = np.asarray(sensors.load_factor_b, float)
    have = [bool(np.isfinite(n_b[:, a]).any()) for a in range(3)]
    if not (have[1] and have[2]):
        present = [name for name, h in zip(("nx", "ny", "nz"), have) if h]
        what = "only " + ", ".join(present) if present else "no load factor"
        raise InputError(
            f"{label}: the record has {what}: the estimator aligns its roll from the load factor's ny and nz "
            "(with the air data), so it would never produce an estimate; add the columns ny and nz"
        )
