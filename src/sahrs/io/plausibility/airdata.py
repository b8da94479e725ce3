"""Plausibility of the vanes: alpha and beta in radians, or 57 times too large.

Part of :mod:`sahrs.io.plausibility` (the table of checks is there).
"""

from __future__ import annotations

import math

import numpy as np

from sahrs.data import SensorData
from sahrs.io.plausibility._common import Finding, _robust_slope, _running_mean


AIRBORNE_TAS_M_S = 30.0
"""Airspeed above which a vane reading is judged (in the air)."""


def _airborne_vane(s: SensorData, vane: np.ndarray):
    """The vane's readings (rad) and where they are finite and airborne (TAS above
    :data:`AIRBORNE_TAS_M_S` when the record has airspeed); None for fewer than 300."""
    vane = np.asarray(vane, float)
    ok = np.isfinite(vane)
    tas = np.asarray(s.tas_m_s, float)
    if np.isfinite(tas).any():
        ok &= np.nan_to_num(tas) > AIRBORNE_TAS_M_S
    return None if np.count_nonzero(ok) < 300 else (vane, ok)


# ----------------------------------------------------------------------------- alpha


def _alpha(s: SensorData) -> list[Finding]:
    found = _airborne_vane(s, s.alpha)
    if found is None:
        return []
    alpha, ok = found
    top = float(np.percentile(np.abs(np.degrees(alpha[ok])), 99.0))
    if top < 0.4:
        beta = " (and beta_deg)" if np.isfinite(s.beta).any() else ""
        return [Finding(("alpha_deg", "beta_deg"), (
            f"column alpha_deg{beta}: |alpha| stays below {top:.3g} deg over the airborne record (99th "
            "percentile; lift needs a few degrees in level flight, more in turns): radians? sahrs reads "
            "degrees"), top)]
    return []


BETA_RADIANS_TOP_DEG = 0.05
"""|beta| (99th percentile, deg) below which a varying sideslip vane cannot be in degrees:
its noise and the gusts alone move a vane by 0.1 deg and more; in radians the same
readings are 57 times smaller."""


def _beta(s: SensorData) -> list[Finding]:
    """beta_deg in radians on its own (alpha in degrees): a varying vane that stays within
    hundredths of a degree while the lateral load factor varies (an exactly constant vane,
    e.g. an ideal simulation's zero sideslip, decides nothing); with a larger sideslip, the
    side force against the lift (:func:`_beta_side_force`)."""
    return _beta_small(s) or _beta_side_force(s)


def _beta_small(s: SensorData) -> list[Finding]:
    found = _airborne_vane(s, s.beta)
    if found is None:
        return []
    beta, ok = found
    b_deg = np.degrees(beta[ok])
    top, spread = float(np.percentile(np.abs(b_deg), 99.0)), float(np.std(b_deg))
    if not (spread > 1e-4 and top < BETA_RADIANS_TOP_DEG):  # below 1e-4 deg: constant (rounding only)
        return []
    ny = np.asarray(s.load_factor_b, float)[:, 1][ok]
    ny = ny[np.isfinite(ny)]
    if ny.shape[0] < 300 or float(np.std(ny)) < 0.002:
        return []
    return [Finding(("beta_deg",), (
        f"column beta_deg: |beta| stays below {top:.3g} deg (99th percentile; spread {spread:.2g} deg) over the "
        f"airborne record while the lateral load factor varies by {float(np.std(ny)):.2g} g (a sideslip vane's "
        "noise and the gusts alone move it by 0.1 deg and more): radians? sahrs reads degrees"), top)]


SIDE_FORCE_RATIO_MAX = 1.0
"""Largest plausible ratio of the side-force slope to the lift slope, |C_Y_beta| / C_L_alpha
(about 0.05 for a light aircraft to 0.3 for a fighter with its fuselage): above it, a
beta column in radians (57 times the ratio; the margins on simulated and real flights:
docs/flight-record.md, printed by scripts/plausibility_margins.py)."""
SIDE_FORCE_RATIO_MIN = 0.01
"""Smallest plausible ratio: below it, a beta column 57 times too large (degrees read as
radians, e.g. through a column map's unit)."""
SIDE_FORCE_MIN_CORRELATION = 0.8
"""Both fits (lift on alpha, side force on beta) must correlate this well to decide: a
record whose vanes barely move, or an idealized simulation whose ny does not follow beta,
cannot tell."""


def _isa_density(alt_m: np.ndarray) -> np.ndarray:
    """Air density (kg/m^3) of the ISA troposphere at a pressure altitude (m), clipped to
    -500..11,000 m (the ratio it serves needs it only to within tens of percent)."""
    h = np.clip(np.nan_to_num(np.asarray(alt_m, float)), -500.0, 11_000.0)
    return 1.225 * (1.0 - 2.25577e-5 * h) ** 4.2559


def _beta_side_force(s: SensorData) -> list[Finding]:
    """beta in radians (or 57 times too large) by :func:`_side_force_ratio`."""
    fit = _side_force_ratio(s)
    if fit is None:
        return []
    ratio, r_side, r_lift = fit
    if not (r_lift > SIDE_FORCE_MIN_CORRELATION and r_side > SIDE_FORCE_MIN_CORRELATION):
        return []
    if SIDE_FORCE_RATIO_MIN <= ratio <= SIDE_FORCE_RATIO_MAX:
        return []
    unit, large = ("radians? sahrs reads degrees", "larger") if ratio > SIDE_FORCE_RATIO_MAX else (
        "degrees read as radians (a column map's unit)?", "smaller")
    return [Finding(("beta_deg",), (
        f"column beta_deg: the side force follows it with {ratio:.3g} times the slope with which the lift follows "
        f"alpha (ny and nz over the dynamic pressure, correlations {r_side:.2f} and {r_lift:.2f}; an airframe's "
        f"C_Y_beta / C_L_alpha is a few tenths, 57 times {large} with the wrong angle unit): is it in {unit}"),
        ratio)]


def _side_force_ratio(s: SensorData):
    """beta against the side force it makes, scaled by the lift that alpha makes.

    Over a record the load factors follow the vanes through the dynamic pressure
    ``qbar = rho V^2 / 2``: ``nz / qbar = (C_L0 + C_L_alpha alpha) / (W/S)`` and ``ny / qbar
    = (C_Y0 + C_Y_beta beta) / (W/S)`` (control surfaces add scatter, not slope). The wing
    loading W/S is unknown, but the ratio of the two slopes is ``C_Y_beta / C_L_alpha``,
    an aerodynamic ratio of a few tenths at most; a beta column in radians makes it 57
    times larger, one in degrees read as radians 57 times smaller. Fitted on 0.5 s means
    with intercepts (vane offsets, trim side force). Returns (|side-force slope| / lift
    slope, |correlation| of the side-force fit, correlation of the lift fit) or None where
    the record has no airborne vanes or a lift that does not grow with alpha.
    """
    from sahrs.data import hold_last

    n_b = np.asarray(s.load_factor_b, float)
    v = hold_last(np.asarray(s.tas_m_s, float))
    alpha, beta = (hold_last(np.asarray(x, float)) for x in (s.alpha, s.beta))
    ok = np.isfinite(n_b[:, 1:]).all(axis=1) & (np.nan_to_num(v) > AIRBORNE_TAS_M_S) & np.isfinite(alpha) & np.isfinite(beta)
    if np.count_nonzero(ok) < 300:
        return None
    t = np.asarray(s.time_s, float)[ok]
    m = max(1, int(round(0.5 / float(np.median(np.diff(t))))))
    qbar = 0.5 * _isa_density(hold_last(np.asarray(s.baro_alt_m, float))[ok]) * v[ok] ** 2
    ny_q, nz_q, a, b = _running_mean(np.column_stack([n_b[ok, 1] / qbar, n_b[ok, 2] / qbar, alpha[ok], beta[ok]]),
                                     m).T
    lift, r_lift = _robust_slope(a, nz_q)
    side, r_side = _robust_slope(b, ny_q)
    if not (lift > 0 and math.isfinite(side)):
        return None
    return abs(side) / lift, abs(r_side), r_lift
