"""sahrs.bench.kinematic: exact trajectories checked against independent relations.

Authorities: the textbook coordinated-turn relation tan(phi) = V psi'/g, Euler-angle
kinematics, finite differences of the attitude and velocity, and the paper's
equation of motion (§3.2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import deg

from sahrs.bench import kinematic as km
from sahrs.errors import InputError
from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, rotation_angle, skew, wrap_pi

G0 = 9.80665


def _integrate(tr):
    """C_bn[k] = C_bn[k-1] exp(omega_nb_b[k] dt): the interval-average convention."""
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    dt = np.diff(tr.time_s)
    Ck = C[0].copy()
    err = np.zeros(len(tr))
    steps = dcm_from_rotvec(tr.omega_nb_b[1:] * dt[:, None])
    for k in range(1, len(tr)):
        Ck = Ck @ steps[k - 1]
        err[k] = rotation_angle(Ck, C[k])
    return err


def test_channel_derivatives_match_finite_differences():
    ch = km.Channel(0.3, 0.01, steps=((1.0, 2.0, 0.5), (2.5, 1.0, -0.2)), rate_steps=((0.5, 3.0, 0.1),))
    t = np.linspace(0.0, 6.0, 601)
    h = 1e-5
    v, d1, d2 = ch.evaluate(t)
    vp, d1p, _ = ch.evaluate(t + h)
    vm, d1m, _ = ch.evaluate(t - h)
    assert np.allclose(d1, (vp - vm) / (2 * h), atol=1e-8)
    assert np.allclose(d2, (d1p - d1m) / (2 * h), atol=1e-4)  # O(h) at the ramp ends (C2)
    # A step changes the value by delta, a rate step the slope by its delta.
    assert math.isclose(ch.evaluate(np.array([10.0]))[0][0], 0.3 + 0.1 + 0.5 - 0.2 + 0.1 * (10.0 - 0.5 - 1.5), rel_tol=1e-12)
    with pytest.raises(ValueError):
        km.Channel(steps=((0.0, 0.0, 1.0),))


def test_level_flight():
    tr = km.sample(km.level_plan(10.0, heading_deg=40.0, alpha_deg=4.0))
    assert np.allclose(tr.omega_nb_b, 0.0, atol=1e-15)
    assert np.allclose(tr.pitch, 4 * deg) and np.allclose(tr.roll, 0.0) and np.allclose(tr.heading, 40 * deg)
    assert np.allclose(tr.load_factor_b, [-math.sin(4 * deg), 0.0, math.cos(4 * deg)], atol=1e-12)
    assert np.allclose(tr.alpha, 4 * deg) and np.allclose(tr.beta, 0.0) and np.allclose(tr.tas_m_s, 200.0)
    assert np.allclose(tr.alt_rate_m_s, 0.0) and np.allclose(tr.alt_m, 3000.0)
    assert set(tr.segment) == {"calm"} and tr.time_s[1] == pytest.approx(1 / 30)


@pytest.mark.parametrize("bank_deg, tas", [(30.0, 200.0), (-60.0, 150.0), (10.0, 250.0)])
def test_coordinated_turn_bank_rate_and_load_factor(bank_deg, tas):
    tr = km.sample(km.turn_plan(60.0, tas_m_s=tas, bank_deg=bank_deg, heading_deg=350.0, alpha_deg=0.0))
    phi = bank_deg * deg
    psi_dot = np.diff(np.unwrap(tr.heading)) / np.diff(tr.time_s)
    # Textbook coordinated turn: tan(phi) = V psi' / g.
    assert np.allclose(np.tan(tr.roll), tas * psi_dot.mean() / G0, rtol=1e-10)
    assert np.allclose(tr.roll, phi, atol=1e-12) and np.allclose(tr.pitch, 0.0, atol=1e-12)
    assert np.allclose(psi_dot, psi_dot[0], rtol=1e-9)
    # Euler kinematics with theta = 0: omega = psi' (0, sin phi, cos phi); constant.
    assert np.allclose(tr.omega_nb_b, psi_dot[0] * np.array([0.0, math.sin(phi), math.cos(phi)]), atol=1e-12)
    # Coordinated: no lateral load factor, nz = 1 / cos(phi).
    assert np.allclose(tr.load_factor_b, [0.0, 0.0, 1.0 / math.cos(phi)], atol=1e-12)


def test_turn_with_alpha_bank_is_about_the_velocity_vector():
    plan = km.turn_plan(20.0, bank_deg=45.0, alpha_deg=5.0)
    st = km.instant(plan, np.array([3.0]))
    assert np.allclose(st["bank"], 45 * deg)
    assert abs(st["load_factor_b"][0, 1]) < 1e-12  # still coordinated
    assert np.allclose(np.tan(st["bank"]), 200.0 * (G0 * math.tan(45 * deg) / 200.0) / G0)


def test_steady_climb():
    tr = km.sample(km.climb_plan(30.0, tas_m_s=180.0, gamma_deg=8.0, alpha_deg=3.0))
    assert np.allclose(tr.pitch, 11 * deg)
    assert np.allclose(tr.alt_rate_m_s, 180.0 * math.sin(8 * deg))
    assert tr.alt_m[-1] - tr.alt_m[0] == pytest.approx(30.0 * 180.0 * math.sin(8 * deg), rel=1e-9)
    # In a steady climb the specific force is gravity's reaction: n_b = C_nb (0, 0, 1).
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    assert np.allclose(tr.load_factor_b, np.einsum("nji,j->ni", C, [0.0, 0.0, 1.0]), atol=1e-12)


@pytest.mark.parametrize("scenario", sorted(km.SCENARIOS))
def test_integrating_rates_reproduces_attitude(scenario):
    tr = km.fly_kinematic(scenario, 3, duration_s=60.0 if scenario not in ("ground-swing", "roll") else None)
    err = _integrate(tr)
    # Constant-axis motions integrate exactly; the tour's coning is second order.
    assert err.max() < (2e-4 * deg if scenario == "tour" else 1e-9 * deg)


def test_integration_error_is_second_order():
    plan = km.tour_plan(60.0)
    e30 = _integrate(km.sample(plan, 30.0)).max()
    e60 = _integrate(km.sample(plan, 60.0)).max()
    assert e30 > 0 and 3.0 < e30 / e60 < 5.0


def test_rates_match_finite_difference_of_attitude(rng):
    plan = km.tour_plan(300.0, heading_deg=123.0)
    t = rng.uniform(1.0, 299.0, 50)
    h = 1e-5
    st = km.instant(plan, t)
    Cp = km.instant(plan, t + h)["C_bn"]
    Cm = km.instant(plan, t - h)["C_bn"]
    W = np.swapaxes(st["C_bn"], 1, 2) @ (Cp - Cm) / (2 * h)
    assert np.allclose(W, skew(st["omega_nb_b"]), atol=1e-8)


def test_paper_equation_of_motion_holds(rng):
    """Paper §3.2: dV/dt = C_nb (0, 0, g) - n g - omega x V (body axes)."""
    plan = km.tour_plan(300.0, heading_deg=77.0)
    t = rng.uniform(1.0, 299.0, 200)
    h = 1e-4
    st = km.instant(plan, t)
    dV = (km.instant(plan, t + h)["V_b"] - km.instant(plan, t - h)["V_b"]) / (2 * h)
    C_nb = np.swapaxes(st["C_bn"], 1, 2)
    rhs = C_nb @ np.array([0.0, 0.0, G0]) - st["load_factor_b"] * G0 - np.cross(st["omega_nb_b"], st["V_b"])
    assert np.allclose(dV, rhs, atol=1e-5)


def test_paper_roll_relations_in_steady_coordinated_turn():
    """Rows 2 and 3 of the equation of motion under the paper's assumptions."""
    tr = km.sample(km.turn_plan(30.0, bank_deg=40.0, alpha_deg=4.0))
    p, q, r = tr.omega_nb_b[5:].T
    V, a, phi, th = tr.tas_m_s[5:], tr.alpha[5:], tr.roll[5:], tr.pitch[5:]
    nz = tr.load_factor_b[5:, 2]
    assert np.allclose(G0 * np.sin(phi) * np.cos(th), V * (r * np.cos(a) - p * np.sin(a)), atol=1e-9)
    assert np.allclose(G0 * np.cos(phi) * np.cos(th), G0 * nz - q * V * np.cos(a), atol=1e-9)
    # The corrected roll measurement (q in the denominator) recovers the roll.
    phi_m = np.arctan2(V * (r * np.cos(a) - p * np.sin(a)), G0 * nz - q * V * np.cos(a))
    assert np.allclose(phi_m, phi, atol=1e-9)


def test_inertial_rate_adds_earth_and_transport_rate():
    tr = km.sample(km.ground_swing_plan(None, heading_deg=0.0, pitch_deg=0.0, roll_deg=0.0, lat_deg=58.4))
    still = tr.time_s < 5.0
    lat = 58.4 * deg
    expected = km.EARTH_RATE_RAD_S * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    assert np.allclose(tr.omega_ib_b[still], expected, atol=1e-15)
    assert np.allclose(tr.omega_nb_b[still], 0.0, atol=1e-15)
    # In flight: transport rate of 200 m/s east at 3000 m ~ 3e-5 rad/s about north.
    tr2 = km.sample(km.level_plan(5.0, heading_deg=90.0, alpha_deg=0.0))
    diff = tr2.omega_ib_b[1] - tr2.omega_nb_b[1]
    # body x = east, y = -north (heading 90), z = down
    M, N = km._radii(np.array([58.4 * deg]))
    w_n = km.EARTH_RATE_RAD_S * math.cos(lat) + 200.0 / (N[0] + 3000.0)
    w_d = -km.EARTH_RATE_RAD_S * math.sin(lat) - 200.0 * math.tan(lat) / (N[0] + 3000.0)
    assert np.allclose(diff, [0.0, -w_n, w_d], rtol=1e-6, atol=1e-12)
    no_earth = km.sample(km.level_plan(5.0), rotating_earth=False)
    assert np.array_equal(no_earth.omega_ib_b, no_earth.omega_nb_b)


def test_position_and_hdot():
    tr = km.sample(km.level_plan(120.0, heading_deg=0.0, alpha_deg=0.0, lat_deg=58.4, alt_m=3000.0))
    M, _ = km._radii(np.array([0.5 * (tr.lat[0] + tr.lat[-1])]))
    assert tr.lat[-1] - tr.lat[0] == pytest.approx(200.0 * 120.0 / (M[0] + 3000.0), rel=1e-7)
    assert np.allclose(tr.lon, 15.6 * deg)
    tr = km.sample(km.tour_plan(300.0))
    assert np.allclose(tr.alt_rate_m_s, -tr.vel_n_m_s[:, 2])
    # altitude is the integral of hdot (trapezoid on the 30 Hz samples, smooth profile)
    integ = tr.alt_m[0] + np.r_[0, np.cumsum(0.5 * (tr.alt_rate_m_s[1:] + tr.alt_rate_m_s[:-1]) / 30.0)]
    assert np.allclose(tr.alt_m, integ, atol=0.01)


def test_wind_changes_ground_velocity_not_air_data():
    plan = km.level_plan(10.0, heading_deg=0.0, alpha_deg=2.0)
    windy = km.FlightPlan(**{**plan.__dict__, "wind_n_m_s": (0.0, 20.0, 0.0)})
    a, b = km.sample(plan), km.sample(windy)
    assert np.allclose(a.tas_m_s, b.tas_m_s) and np.allclose(a.alpha, b.alpha)
    assert np.allclose(b.vel_n_m_s[:, 1], 20.0)
    assert b.lon[-1] > a.lon[-1]


def test_roll_and_ground_swing():
    tr = km.sample(km.roll_plan(20.0, start_s=5.0, roll_time_s=4.0, alpha_deg=0.0))
    hard = tr.segment == "hard"
    assert hard.sum() == pytest.approx(4 * 30 + 1, abs=1)
    total = np.sum(tr.omega_nb_b[1:, 0]) / 30.0
    assert total == pytest.approx(2 * math.pi, rel=1e-9)
    assert np.abs(wrap_pi(tr.roll[-1])) < 1e-9
    sw = km.sample(km.ground_swing_plan(rate_deg_s=2.0, turns=1.0, pitch_deg=1.0, roll_deg=-0.5))
    turned = np.unwrap(sw.heading)
    assert turned[-1] - turned[0] == pytest.approx(2 * math.pi, rel=1e-9)
    assert np.allclose(sw.tas_m_s, 0.0) and np.allclose(sw.alt_rate_m_s, 0.0)
    assert np.allclose(sw.pitch, 1 * deg) and np.allclose(sw.roll, -0.5 * deg)
    assert np.abs(sw.omega_nb_b[-1]).max() < 1e-12 and np.abs(sw.omega_nb_b[0]).max() < 1e-12
    assert np.allclose(np.linalg.norm(sw.load_factor_b, axis=1), 1.0)


def test_fly_kinematic_seeds_and_errors():
    a = km.fly_kinematic("turn", 1, duration_s=5.0)
    b = km.fly_kinematic("turn", 1, duration_s=5.0)
    c = km.fly_kinematic("turn", 2, duration_s=5.0)
    assert np.array_equal(a.heading, b.heading) and not np.allclose(a.heading, c.heading)
    assert a.meta["scenario"] == "turn" and a.meta["seed"] == 1 and "all" in a.meta["ranges"]
    with pytest.raises(InputError, match="unknown kinematic scenario 'loop'"):
        km.fly_kinematic("loop", 1)
    with pytest.raises(InputError, match="duration must be > 0"):
        km.fly_kinematic("level", 1, duration_s=-1.0)
    with pytest.raises(InputError, match="after the"):
        km.roll_plan(5.0, start_s=10.0)
