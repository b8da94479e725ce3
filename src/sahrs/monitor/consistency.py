"""Airspeed against the accelerometers: a pitot drifting slowly enough to pass every gate.

Along the air-relative velocity (unit vector in body axes
``u_b = (cos a cos b, sin b, sin a cos b)``, ``a`` angle of attack, ``b`` sideslip) the
rate of true airspeed ``V`` in still or steady air is the specific force plus gravity
along ``u_b``. With the load factor of this project, ``n_b = C_nb (g_n - dv_n/dt) / G0``
(docs/flight-record.md), ``dv_n/dt = g_n - G0 C_bn n_b``, and ``g_n . v_n = G0 v_down =
-G0 hdot``, so::

    dV/dt = u_b . dv_b/dt = -G0 (n_b . u_b) - G0 hdot / V

(in wings-level steady flight ``n_b . u_b ~ n_x - ... `` and ``hdot / V = sin(gamma)``:
the textbook ``dV/dt = g (T - D)/W - g sin(gamma)``). No attitude is needed: the load
factor, the vanes and the barometric rate are independent of the pitot. Integrated over a
window of ``window_s`` the residual ``e = V(t) - V(t - W) - integral(dV/dt)`` is the
pitot's own error change plus the along-track wind change and the integrated
accelerometer and vane errors. The vane errors (bias, lag) tilt ``u_b``, so in a pull
at ``n`` g they grow to ``G0 |n| sigma`` along it: the allowance is ``threshold_m_s``
plus ``direction_sigma_deg`` (in rad) times the integral over the window of
``G0 max(|n| - 1, 0)`` (the calm-flight part is in the threshold). A residual above the
allowance flags the airspeed
(:attr:`HealthFlag.INCONSISTENT`) and holds it out until it comes back within
``release_m_s`` of the dead-reckoned airspeed of the last consistent sample (the fault
ends), or the held samples agree with each other within ``release_m_s`` over a whole
window (a lasting wind change, or a constant offset: no longer a drift), or for at most
``hold_max_s``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["G0", "tas_consistency"]

G0 = 9.80665
"""Standard gravity, m/s^2 (the load factor's unit)."""


@njit(cache=True)
def _tas_kernel(t, tas, alpha, beta, hdot, n_b, window_s, threshold, release, hold_max, dir_sigma):
    n = t.shape[0]
    flags = np.zeros(n, np.bool_)
    c_hist = np.zeros(n)  # V - integral(dV/dt) at the airspeed samples
    t_hist = np.zeros(n)
    m_hist = np.zeros(n)  # integral of the maneuver load max(|n| - 1, 0) g, m/s
    maneuver = 0.0
    n_hist = 0
    j = 0
    integral = 0.0
    have = False
    a_v = 0.0  # last predicted dV/dt
    la = np.nan
    lb = np.nan
    lh = np.nan
    lv = np.nan
    ln0 = np.nan
    ln1 = np.nan
    ln2 = np.nan
    held = False
    hold_t0 = 0.0
    c_ref = 0.0
    n_hold = 0
    for k in range(n):
        if have and k > 0:
            integral += a_v * (t[k] - t[k - 1])
            maneuver += max(np.sqrt(ln0 * ln0 + ln1 * ln1 + ln2 * ln2) - 1.0, 0.0) * 9.80665 * (t[k] - t[k - 1])
        if np.isfinite(alpha[k]):
            la = alpha[k]
        if np.isfinite(beta[k]):
            lb = beta[k]
        if np.isfinite(hdot[k]):
            lh = hdot[k]
        if np.isfinite(n_b[k, 0]) and np.isfinite(n_b[k, 1]) and np.isfinite(n_b[k, 2]):
            ln0 = n_b[k, 0]
            ln1 = n_b[k, 1]
            ln2 = n_b[k, 2]
        if np.isfinite(tas[k]) and tas[k] > 1.0:
            lv = tas[k]
        b = lb if np.isfinite(lb) else 0.0  # no sideslip vane: coordinated flight
        have = np.isfinite(la) and np.isfinite(lh) and np.isfinite(ln0) and np.isfinite(lv)
        if have:
            nu = ln0 * np.cos(la) * np.cos(b) + ln1 * np.sin(b) + ln2 * np.sin(la) * np.cos(b)
            a_v = -9.80665 * nu - 9.80665 * lh / lv
        if not (have and np.isfinite(tas[k])):
            continue
        c = tas[k] - integral
        while j < n_hist - 1 and t_hist[j + 1] <= t[k] - window_s:
            j += 1
        full = n_hist > 0 and 0.5 * window_s <= t[k] - t_hist[j] <= 2.0 * window_s
        allow = threshold + dir_sigma * (maneuver - m_hist[j]) if n_hist > 0 else threshold
        if held:
            # released by a step back to the dead-reckoned airspeed of the last consistent
            # sample, or once the held samples agree with each other over a whole window
            # (a lasting change of the wind, or an offset the estimator's gates judge)
            if abs(c - c_ref) <= release:
                held = False
                n_hist = n_hold  # the held samples are no reference for later windows
                j = min(j, max(n_hist - 1, 0))
            elif ((t[k] - hold_t0 >= window_s and full and abs(c - c_hist[j]) <= release)
                    or t[k] - hold_t0 > hold_max):
                held = False
            else:
                flags[k] = True
        elif full and abs(c - c_hist[j]) > allow:
            held = True
            hold_t0 = t[k]
            c_ref = c_hist[j]
            n_hold = n_hist
            flags[k] = True
        c_hist[n_hist] = c
        t_hist[n_hist] = t[k]
        m_hist[n_hist] = maneuver
        n_hist += 1
    return flags


def tas_consistency(time_s, tas_m_s, alpha, beta, baro_alt_rate_m_s, load_factor_b, *,
                    window_s=20.0, threshold_m_s=16.0, release_m_s=10.0, hold_max_s=300.0,
                    direction_sigma_deg=2.0):
    """Airspeed samples inconsistent with the accelerometers (bool per frame).

    All inputs per frame, NaN where no sample; radians for the vane angles, g for the
    load factor. Without angle-of-attack, barometric-rate or load-factor samples nothing
    is flagged (the check needs them).
    """
    t = np.ascontiguousarray(time_s, dtype=float)
    n_b = np.ascontiguousarray(np.asarray(load_factor_b, float).reshape(t.shape[0], 3))
    args = [np.ascontiguousarray(np.asarray(a, float)) for a in (tas_m_s, alpha, beta, baro_alt_rate_m_s)]
    if t.shape[0] == 0:
        return np.zeros(0, bool)
    return _tas_kernel(t, *args, n_b, float(window_s), float(threshold_m_s), float(release_m_s), float(hold_max_s),
                       np.deg2rad(direction_sigma_deg))
