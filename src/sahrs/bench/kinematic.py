"""Analytic flight trajectories with exact attitude, rates and load factor (no JSBSim).

For unit tests that need a known, simple truth: straight and level flight, a
constant-rate coordinated turn, a steady climb, an aileron roll, a ground swing (the
aircraft on the ground turned slowly through all headings, for the ground calibration),
and a ``tour`` that strings them together with smooth transitions.

How a trajectory is defined
---------------------------
A :class:`FlightPlan` gives smooth (C2) time functions (:class:`Channel`) of the
air-relative flight path and the aerodynamic angles: track ``chi`` (direction of the
air-relative velocity from true north), flight-path angle ``gamma`` (positive up),
true airspeed ``V``, bank about the velocity vector ``mu`` (or *coordinated*:
computed so that the lateral load factor is zero), angle of attack ``alpha`` and
sideslip ``beta``. The attitude follows exactly::

    C_bn = Rz(chi) Ry(gamma) Rx(mu) Rz(-beta) Ry(alpha)

which makes the body-axis air velocity ``V (cos a cos b, sin b, sin a cos b)``, i.e. the
``alpha``/``beta`` of :mod:`sahrs` conventions. The body rate relative to NED is, for a
product of elementary rotations ``R1(a1) ... R5(a5)`` about axes ``e_i``,
``omega_nb_b = sum_i da_i/dt (R_{i+1} ... R5)^T e_i`` (exact, analytic derivatives).

Dynamics: a flat, non-rotating Earth with gravity ``G0`` down, as in the paper's
equation of motion (§3.2). The load factor is ``n_b = C_nb (g_n - dv_n/dt) / G0`` (with
``g_n = (0, 0, G0)``), so that ``dV_b/dt = C_nb g_n - G0 n_b - omega x V_b`` holds exactly.
Coordinated bank: ``tan(mu) = V chi' cos(gamma) / (G0 cos(gamma) + V gamma')``, which in
a level turn is the textbook ``tan(mu) = V psi' / g``.

The gyros' inertial rate adds the Earth rate and the transport rate of the geodetic
NED frame over the WGS84 ellipsoid (``rotating_earth=True``, default), which is what a
real rate gyro sees in addition; position (lat, lon, alt) is integrated from the
ground velocity (air velocity plus a constant wind).

Sampling follows the :class:`sahrs.bench.trajectory.Trajectory` convention: attitude,
position and air data at the instants, rates and load factor averaged over each
interval ``(t[k-1], t[k]]`` (4-point Gauss-Legendre quadrature, exact to ~1e-12 for
these smooth functions); sample 0 instantaneous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sahrs.bench.trajectory import Trajectory
from sahrs.errors import InputError
from sahrs.rotation import euler_from_dcm, wrap_2pi
from sahrs import G0

__all__ = [
    "Channel",
    "FlightPlan",
    "sample",
    "instant",
    "level_plan",
    "turn_plan",
    "climb_plan",
    "roll_plan",
    "ground_swing_plan",
    "tour_plan",
    "SCENARIOS",
    "fly_kinematic",
    "EARTH_RATE_RAD_S",
]

EARTH_RATE_RAD_S = 7.292115e-5  # WGS84
_DEG = math.pi / 180.0
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)


# --------------------------------------------------------------------------- channels


def _smooth(s):
    """Quintic smootherstep S(s) on [0, 1] and its first two derivatives (s clipped)."""
    s = np.clip(s, 0.0, 1.0)
    s2 = s * s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - s) ** 2, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)


def _smooth_integral(s):
    """Integral of S from 0 to s (s >= 0; linear after 1)."""
    sc = np.clip(s, 0.0, 1.0)
    inside = sc**4 * (2.5 - 3.0 * sc + sc * sc)
    return inside + np.maximum(s - 1.0, 0.0)


@dataclass(frozen=True)
class Channel:
    """A smooth (C2) time function built from a constant, a rate and smooth ramps.

    ``value(t) = initial + rate t + sum delta_i S((t - t_i)/T_i)
    + sum drate_j T_j IS((t - t_j)/T_j)`` with the quintic smootherstep ``S`` and its
    integral ``IS``: a *step* changes the value by ``delta`` over ``T`` seconds, a
    *rate step* changes the rate by ``drate`` over ``T`` seconds (the value then keeps
    changing).

    Attributes
    ----------
    initial : float
        Value at t = 0 (SI / rad).
    rate : float
        Constant rate from t = 0 (per second).
    steps : tuple of (start_s, duration_s, delta)
    rate_steps : tuple of (start_s, duration_s, delta_rate)
    """

    initial: float = 0.0
    rate: float = 0.0
    steps: tuple = ()
    rate_steps: tuple = ()

    def __post_init__(self):
        for t0, T, _ in tuple(self.steps) + tuple(self.rate_steps):
            if not T > 0:
                raise ValueError(f"ramp duration must be > 0, got {T}")

    def evaluate(self, t):
        """Value and its first and second time derivatives at ``t`` (array)."""
        t = np.asarray(t, dtype=float)
        v = self.initial + self.rate * t
        v = np.array(v, dtype=float, copy=True)
        d1 = np.full_like(t, self.rate)
        d2 = np.zeros_like(t)
        for t0, T, delta in self.steps:
            s = (t - t0) / T
            act = (s > 0.0) & (s < 1.0)
            v = v + np.where(s >= 1.0, delta, 0.0)
            if act.any():
                S, dS, ddS = _smooth(s[act])
                v[act] += delta * S
                d1[act] += delta * dS / T
                d2[act] += delta * ddS / T**2
        for t0, T, drate in self.rate_steps:
            s = (t - t0) / T
            act = (s > 0.0) & (s < 1.0)
            after = s >= 1.0
            v = v + np.where(after, drate * T * (s - 0.5), 0.0)
            d1 = d1 + np.where(after, drate, 0.0)
            if act.any():
                S, dS, _ = _smooth(s[act])
                v[act] += drate * T * _smooth_integral(s[act])
                d1[act] += drate * S
                d2[act] += drate * dS / T
        return v, d1, d2


@dataclass(frozen=True)
class FlightPlan:
    """An analytic trajectory: flight path and aerodynamic angles as smooth channels.

    Attributes
    ----------
    name : str
    duration_s : float
    track, flight_path, speed, alpha, beta : Channel
        chi (rad from true north), gamma (rad, up), true airspeed (m/s), alpha, beta (rad).
    bank : Channel or None
        Bank about the velocity vector (rad); None: coordinated (lateral load factor 0).
    bank_offset : Channel
        Added to the coordinated bank when ``bank`` is None (aileron rolls in a
        coordinated flight).
    hard : tuple of (start_s, end_s)
        Intervals labelled ``"hard"`` (others ``"calm"``).
    lat_deg, lon_deg, alt_m : float
        Start position (geodetic; alt above the ellipsoid).
    wind_n_m_s : tuple of 3 floats
        Constant wind (NED, m/s, the direction the air moves to).
    """

    name: str
    duration_s: float
    track: Channel = field(default_factory=Channel)
    flight_path: Channel = field(default_factory=Channel)
    speed: Channel = field(default_factory=lambda: Channel(200.0))
    alpha: Channel = field(default_factory=Channel)
    beta: Channel = field(default_factory=Channel)
    bank: Channel | None = None
    bank_offset: Channel = field(default_factory=Channel)
    hard: tuple = ()
    lat_deg: float = 58.4
    lon_deg: float = 15.6
    alt_m: float = 3000.0
    wind_n_m_s: tuple = (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- exact state


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    R[..., 0, 0] = 1.0
    R[..., 1, 1], R[..., 1, 2], R[..., 2, 1], R[..., 2, 2] = c, -s, s, c
    return R


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    R[..., 1, 1] = 1.0
    R[..., 0, 0], R[..., 0, 2], R[..., 2, 0], R[..., 2, 2] = c, s, -s, c
    return R


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    R[..., 2, 2] = 1.0
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1] = c, -s, s, c
    return R


_EX, _EY, _EZ = np.eye(3)


def instant(plan: FlightPlan, t) -> dict:
    """Exact instantaneous state of a plan at times ``t`` (flat, non-rotating Earth).

    Returns
    -------
    dict of ndarray
        ``C_bn`` (M, 3, 3); ``omega_nb_b`` (M, 3) rad/s; ``v_air_n``, ``v_n`` (ground),
        ``a_n`` (dv_n/dt) (M, 3); ``V_b`` (air velocity in body axes) (M, 3);
        ``load_factor_b`` (M, 3) g; ``bank`` (mu, rad) (M,).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    chi, dchi, ddchi = plan.track.evaluate(t)
    gam, dgam, ddgam = plan.flight_path.evaluate(t)
    V, dV, _ = plan.speed.evaluate(t)
    alp, dalp, _ = plan.alpha.evaluate(t)
    bet, dbet, _ = plan.beta.evaluate(t)
    if plan.bank is None:
        cg, sg = np.cos(gam), np.sin(gam)
        A = V * cg * dchi
        B = G0 * cg + V * dgam
        dA = dV * cg * dchi - V * sg * dgam * dchi + V * cg * ddchi
        dB = -G0 * sg * dgam + dV * dgam + V * ddgam
        off, doff, _ = plan.bank_offset.evaluate(t)
        den = A * A + B * B
        mu = np.arctan2(A, B) + off
        dmu = np.where(den > 0, (dA * B - A * dB) / np.where(den > 0, den, 1.0), 0.0) + doff
    else:
        mu, dmu, _ = plan.bank.evaluate(t)
    R1, R2, R3, R4, R5 = _rz(chi), _ry(gam), _rx(mu), _rz(-bet), _ry(alp)
    T5 = R5
    T4 = R4 @ T5
    T3 = R3 @ T4
    T2 = R2 @ T3
    C_bn = R1 @ T2
    # omega = sum_i a_i' (R_{i+1}...R5)^T e_i
    omega = (
        dalp[:, None] * _EY
        + (-dbet)[:, None] * np.einsum("mji,j->mi", T5, _EZ)
        + dmu[:, None] * np.einsum("mji,j->mi", T4, _EX)
        + dgam[:, None] * np.einsum("mji,j->mi", T3, _EY)
        + dchi[:, None] * np.einsum("mji,j->mi", T2, _EZ)
    )
    cg, sg, cc, sc = np.cos(gam), np.sin(gam), np.cos(chi), np.sin(chi)
    e = np.stack([cg * cc, cg * sc, -sg], axis=-1)
    de_dchi = np.stack([-cg * sc, cg * cc, np.zeros_like(cg)], axis=-1)
    de_dgam = np.stack([-sg * cc, -sg * sc, -cg], axis=-1)
    v_air_n = V[:, None] * e
    a_n = dV[:, None] * e + V[:, None] * (dchi[:, None] * de_dchi + dgam[:, None] * de_dgam)
    v_n = v_air_n + np.asarray(plan.wind_n_m_s, dtype=float)
    g_n = np.array([0.0, 0.0, G0])
    n_b = np.einsum("mji,mj->mi", C_bn, g_n - a_n) / G0
    V_b = np.einsum("mji,mj->mi", C_bn, v_air_n)
    return dict(C_bn=C_bn, omega_nb_b=omega, v_air_n=v_air_n, v_n=v_n, a_n=a_n, V_b=V_b, load_factor_b=n_b, bank=mu)


def _radii(lat):
    e2 = 6.69437999014e-3
    a = 6378137.0
    w = np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    return a * (1.0 - e2) / w**3, a / w  # meridian M, prime vertical N


def sample(plan: FlightPlan, rate_hz: float = 30.0, *, rotating_earth: bool = True, meta: dict | None = None) -> Trajectory:
    """Sample a plan at ``rate_hz`` into a :class:`Trajectory` (interval-average convention).

    Parameters
    ----------
    plan : FlightPlan
    rate_hz : float
        Frame rate (Hz); samples at ``k / rate_hz`` for ``0 <= k / rate_hz <= duration_s``.
    rotating_earth : bool
        Add the Earth rate and the transport rate to the gyros' inertial rate
        (``omega_ib_b``); ``False``: ``omega_ib_b == omega_nb_b``.
    meta : dict, optional
        Extra entries for ``Trajectory.meta``.

    Returns
    -------
    Trajectory
    """
    if not rate_hz > 0:
        raise InputError(f"frame rate must be > 0 Hz, got {rate_hz}")
    if not plan.duration_s > 0:
        raise InputError(f"duration must be > 0 s, got {plan.duration_s}")
    n = int(math.floor(plan.duration_s * rate_hz + 1e-9)) + 1
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    at = instant(plan, t)
    # Quadrature points of each interval (t[k-1], t[k]], k >= 1.
    tq = (t[:-1, None] + 0.5 * dt * (1.0 + _GL_X)[None, :]).ravel()
    q = instant(plan, tq) if n > 1 else None
    omega_nb = _interval_mean(q["omega_nb_b"], at["omega_nb_b"], n) if n > 1 else at["omega_nb_b"]
    n_b = _interval_mean(q["load_factor_b"], at["load_factor_b"], n) if n > 1 else at["load_factor_b"]
    lat, lon, h = _geodetic_position(plan, q, n, dt)
    omega_ib = _inertial_rate_b(plan, at, q, omega_nb, lat, h) if rotating_earth else omega_nb.copy()
    roll, pitch, heading = euler_from_dcm(at["C_bn"])
    tas, alpha, beta = _air_data(at["V_b"])
    segment = np.full(n, "calm", dtype=object)
    for t0, t1 in plan.hard:
        segment[(t >= t0) & (t <= t1)] = "hard"
    tr = Trajectory(
        time_s=t,
        roll=roll,
        pitch=pitch,
        heading=wrap_2pi(heading),
        omega_ib_b=omega_ib,
        omega_nb_b=omega_nb,
        load_factor_b=n_b,
        tas_m_s=tas,
        alpha=alpha,
        beta=beta,
        alt_m=h,
        alt_rate_m_s=-at["v_n"][:, 2],
        lat=lat,
        lon=(lon + np.pi) % (2 * np.pi) - np.pi,
        vel_n_m_s=at["v_n"],
        segment=segment,
        meta={},
    )
    from sahrs.bench.jsbsim_flight import achieved_ranges

    info = {
        "truth": "kinematic",
        "plan": plan.name,
        "frame_rate_hz": float(rate_hz),
        "rotating_earth": bool(rotating_earth),
        "wind_n_m_s": [float(w) for w in plan.wind_n_m_s],
        "duration_s": float(t[-1]),
    }
    info.update(meta or {})
    info["ranges"] = achieved_ranges(tr)
    tr.meta.update(info)
    return tr


def _interval_mean(x_q, x0, n):
    """Frame values (n, ...): the first frame's instant value, then each interval's
    Gauss-Legendre mean of the quadrature values ``x_q`` ((n - 1) * 4, ...)."""
    out = np.empty((n,) + x0.shape[1:])
    out[0] = x0[0]
    if n > 1:
        out[1:] = np.einsum("kj...,j->k...", x_q.reshape((n - 1, 4) + x0.shape[1:]), 0.5 * _GL_W)
    return out


def _geodetic_position(plan, q, n, dt):
    """``(lat, lon, h)`` of the frames from the ground velocity: the exact displacement per
    interval (quadrature), converted with the radii of curvature (two passes for the radii)."""
    lat0, lon0, h0 = plan.lat_deg * _DEG, plan.lon_deg * _DEG, plan.alt_m
    disp = np.zeros((n, 3))
    if n > 1:
        disp[1:] = np.einsum("kjc,j->kc", q["v_n"].reshape(n - 1, 4, 3), 0.5 * _GL_W) * dt
    h = h0 - np.cumsum(disp[:, 2])
    lat = np.full(n, lat0)
    for _ in range(2):
        lat_prev = np.r_[lat0, lat[:-1]]
        h_prev = np.r_[h0, h[:-1]]
        Mp, Np = _radii(lat_prev)
        lat = lat0 + np.cumsum(disp[:, 0] / (Mp + h_prev))
        lon = lon0 + np.cumsum(disp[:, 1] / ((Np + h_prev) * np.cos(lat_prev)))
    return lat, lon, h


def _earth_and_transport_rate_n(lat, h, v_n):
    """Earth rate plus transport rate in NED (rad/s), (M, 3)."""
    M, N = _radii(lat)
    w_ie = EARTH_RATE_RAD_S * np.stack([np.cos(lat), np.zeros_like(lat), -np.sin(lat)], axis=-1)
    w_en = np.stack([v_n[:, 1] / (N + h), -v_n[:, 0] / (M + h), -v_n[:, 1] * np.tan(lat) / (N + h)], axis=-1)
    return w_ie + w_en


def _inertial_rate_b(plan, at, q, omega_nb, lat, h):
    """``omega_ib_b``: the body rate plus the Earth and transport rates in body axes,
    interval-averaged like the body rate."""
    n = lat.shape[0]
    w0 = np.einsum("mji,mj->mi", at["C_bn"], _earth_and_transport_rate_n(lat, h, at["v_n"]))
    if n == 1:
        return omega_nb + w0
    lat_q = np.repeat(np.r_[plan.lat_deg * _DEG, lat[:-1]][: n - 1], 4)
    h_q = np.repeat(np.r_[plan.alt_m, h[:-1]][: n - 1], 4)
    wq_b = np.einsum("mji,mj->mi", q["C_bn"], _earth_and_transport_rate_n(lat_q, h_q, q["v_n"]))
    return omega_nb + _interval_mean(wq_b, w0, n)


def _air_data(V_b):
    """``(tas, alpha, beta)`` of the body air velocity (N, 3); angles 0 at zero airspeed."""
    tas = np.linalg.norm(V_b, axis=1)
    alpha = np.arctan2(V_b[:, 2], V_b[:, 0])
    alpha = np.where(tas > 0, alpha, 0.0)
    beta = np.where(tas > 0, np.arcsin(np.clip(V_b[:, 1] / np.where(tas > 0, tas, 1.0), -1.0, 1.0)), 0.0)
    return tas, alpha, beta


# --------------------------------------------------------------------------- plans


def level_plan(duration_s=120.0, *, tas_m_s=200.0, heading_deg=0.0, alpha_deg=3.0, **where) -> FlightPlan:
    """Straight and level flight: constant attitude, zero body rate, n = (-sin a, 0, cos a)."""
    return FlightPlan(
        "level", float(duration_s), track=Channel(heading_deg * _DEG), speed=Channel(float(tas_m_s)),
        alpha=Channel(alpha_deg * _DEG), **where,
    )


def turn_plan(
    duration_s=120.0, *, tas_m_s=200.0, bank_deg=30.0, heading_deg=0.0, alpha_deg=3.0, **where
) -> FlightPlan:
    """Constant-rate coordinated level turn from t = 0 (positive bank: turn right).

    The turn rate follows from the bank: ``psi' = G0 tan(bank) / V``, so that the
    lateral load factor is zero and ``nz_wind = 1 / cos(bank)``. The body rates are
    constant. (``bank`` is about the velocity vector; with ``alpha_deg=0`` it is the
    Euler roll.)
    """
    rate = G0 * math.tan(bank_deg * _DEG) / tas_m_s
    return FlightPlan(
        "turn", float(duration_s), track=Channel(heading_deg * _DEG, rate), speed=Channel(float(tas_m_s)),
        alpha=Channel(alpha_deg * _DEG), **where,
    )


def climb_plan(
    duration_s=120.0, *, tas_m_s=200.0, gamma_deg=5.0, heading_deg=0.0, alpha_deg=3.0, **where
) -> FlightPlan:
    """Steady straight climb (negative ``gamma_deg``: descent): pitch = gamma + alpha."""
    return FlightPlan(
        "climb", float(duration_s), track=Channel(heading_deg * _DEG), flight_path=Channel(gamma_deg * _DEG),
        speed=Channel(float(tas_m_s)), alpha=Channel(alpha_deg * _DEG), **where,
    )


def roll_plan(
    duration_s=30.0, *, tas_m_s=200.0, roll_time_s=4.0, start_s=10.0, n_rolls=1, heading_deg=0.0,
    alpha_deg=2.0, **where,
) -> FlightPlan:
    """Level flight with ``n_rolls`` full rolls about the velocity vector (labelled hard)."""
    end = start_s + roll_time_s
    if end > duration_s:
        raise InputError(f"the roll ends at {end:g} s, after the {duration_s:g} s duration")
    return FlightPlan(
        "roll", float(duration_s), track=Channel(heading_deg * _DEG), speed=Channel(float(tas_m_s)),
        alpha=Channel(alpha_deg * _DEG), bank=Channel(0.0, steps=((start_s, roll_time_s, 2 * math.pi * n_rolls),)),
        hard=((start_s, end),), **where,
    )


def ground_swing_plan(
    duration_s=None, *, rate_deg_s=1.0, turns=1.0, pitch_deg=1.0, roll_deg=0.5, heading_deg=0.0,
    ramp_s=10.0, alt_m=100.0, **where,
) -> FlightPlan:
    """Aircraft at rest on the ground, turned slowly through all headings (a compass swing).

    The heading rate ramps from 0 to ``rate_deg_s`` in ``ramp_s``, holds, and ramps back
    to 0 so that the aircraft turns ``turns`` full circles; pitch and roll stay at the
    ground attitude. Speed 0 (tas, alpha, beta 0); the load factor is gravity alone.
    Default duration: the swing plus ``ramp_s`` at rest at each end.
    """
    rate = rate_deg_s * _DEG
    angle = 2 * math.pi * turns
    hold = angle / rate - ramp_s  # a rate step up and one down each add rate*ramp/2
    if hold < 0:
        raise InputError("ground swing: the ramps are longer than the swing; lower ramp_s or rate_deg_s")
    t_up, t_down = ramp_s, 2 * ramp_s + hold
    swing_end = t_down + ramp_s
    duration = swing_end + ramp_s if duration_s is None else float(duration_s)
    return FlightPlan(
        "ground-swing", duration,
        track=Channel(heading_deg * _DEG, rate_steps=((t_up, ramp_s, rate), (t_down, ramp_s, -rate))),
        flight_path=Channel(pitch_deg * _DEG), speed=Channel(0.0), bank=Channel(roll_deg * _DEG),
        alt_m=alt_m, **where,
    )


def tour_plan(
    duration_s=300.0, *, tas_m_s=200.0, heading_deg=0.0, bank_deg=30.0, alpha_deg=3.0, **where
) -> FlightPlan:
    """A varied calm flight: level legs, coordinated turns both ways, a climb, a descent,
    a speed change, and one aileron roll (hard) if the duration allows. Repeats every 300 s.
    """
    turn_rate = G0 * math.tan(bank_deg * _DEG) / tas_m_s
    track_steps, gamma_steps, speed_steps, roll_steps, hard = [], [], [], [], []
    t0 = 0.0
    while t0 < duration_s:
        # 0-20 level; 20-50 turn right (ramp 5 s); 60-80 climb 5 deg; 90-130 turn left;
        # 140-160 descent; 170-190 speed +30 m/s; 200-210 roll; 230-260 speed back.
        track_steps += [(t0 + 20, 5, turn_rate), (t0 + 45, 5, -turn_rate), (t0 + 90, 5, -turn_rate), (t0 + 125, 5, turn_rate)]
        gamma_steps += [(t0 + 60, 5, 5 * _DEG), (t0 + 75, 5, -5 * _DEG), (t0 + 140, 5, -5 * _DEG), (t0 + 155, 5, 5 * _DEG)]
        speed_steps += [(t0 + 170, 20, 30.0), (t0 + 230, 30, -30.0)]
        if t0 + 210 <= duration_s:
            roll_steps.append((t0 + 200, 6.0, 2 * math.pi))
            hard.append((t0 + 200, t0 + 206))
        t0 += 300.0
    return FlightPlan(
        "tour", float(duration_s),
        track=Channel(heading_deg * _DEG, rate_steps=tuple(track_steps)),
        flight_path=Channel(0.0, steps=tuple(gamma_steps)),
        speed=Channel(float(tas_m_s), steps=tuple(speed_steps)),
        alpha=Channel(alpha_deg * _DEG),
        bank_offset=Channel(0.0, steps=tuple(roll_steps)),
        hard=tuple(hard),
        **where,
    )


SCENARIOS = {
    "level": level_plan,
    "turn": turn_plan,
    "climb": climb_plan,
    "roll": roll_plan,
    "ground-swing": ground_swing_plan,
    "tour": tour_plan,
}
"""Kinematic scenario name -> plan builder."""


def fly_kinematic(
    scenario: str,
    seed: int,
    *,
    duration_s: float | None = None,
    lat_deg: float = 58.4,
    lon_deg: float = 15.6,
    alt_m: float | None = None,
    rate_hz: float = 30.0,
) -> Trajectory:
    """A kinematic scenario as a :class:`Trajectory`; ``seed`` draws the start heading.

    Parameters
    ----------
    scenario : one of :data:`SCENARIOS`
    seed : int
    duration_s : float, optional
        Default: the plan's own (120 s; ``roll`` 30 s; ``tour`` 300 s; the ground swing
        as long as one full turn at 1 deg/s takes).
    lat_deg, lon_deg, alt_m : start position (alt default 3000 m, ground swing 100 m).
    """
    if scenario not in SCENARIOS:
        raise InputError(f"unknown kinematic scenario {scenario!r}; choose from {', '.join(SCENARIOS)}")
    if not -90.0 <= lat_deg <= 90.0 or not -360.0 <= lon_deg <= 360.0:
        raise InputError(f"position out of range: lat {lat_deg} deg, lon {lon_deg} deg")
    rng = np.random.default_rng([int(seed), 7, 20261212])
    heading = float(rng.uniform(0.0, 360.0))
    kwargs = {"heading_deg": heading, "lat_deg": lat_deg, "lon_deg": lon_deg}
    if alt_m is not None:
        kwargs["alt_m"] = float(alt_m)
    if duration_s is not None:
        if not duration_s > 0:
            raise InputError(f"duration must be > 0 s, got {duration_s}")
        plan = SCENARIOS[scenario](float(duration_s), **kwargs)
    else:
        plan = SCENARIOS[scenario](**kwargs)
    return sample(plan, rate_hz, meta={"scenario": scenario, "seed": int(seed)})
