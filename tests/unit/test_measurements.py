"""The five measurements (paper §3.2): analytic H against finite differences, and the
measurement functions against exact kinematics."""

import math

import numpy as np
import pytest
from conftest import deg

from sahrs.estimator.measurements import (
    G0,
    N_STATES,
    euler_jacobians,
    mag_innovation,
    pitch_from_air_data,
    roll_from_load_factor,
)
from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, euler_from_dcm, wrap_pi


def corrected(C, x_att):
    """C(x): the paper's correction C (I - [x]x), exact rotation form."""
    return C @ dcm_from_rotvec(-np.asarray(x_att))


def fd(fun, n, h=1e-6):
    f0 = np.atleast_1d(fun(np.zeros(n)))
    J = np.zeros((f0.size, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        J[:, i] = (np.atleast_1d(fun(e)) - np.atleast_1d(fun(-e))) / (2 * h)
    return J


ATTITUDES = [(0.3, -0.2, 2.0), (-1.2, 0.6, -0.5), (2.8, 1.2, 0.1), (0.0, -1.4, 3.0)]


@pytest.mark.parametrize("att", ATTITUDES)
def test_euler_jacobians_fd(att):
    C = dcm_from_euler(*att)
    Jr, Jp, Jh = np.empty(3), np.empty(3), np.empty(3)
    euler_jacobians(C, Jr, Jp, Jh)

    def eul(x):
        r, p, h = euler_from_dcm(corrected(C, x))
        return np.array([wrap_pi(r - att[0]), p - att[1], wrap_pi(h - att[2])])

    J = fd(eul, 3)
    assert np.allclose(np.vstack([Jr, Jp, Jh]), J, atol=1e-6)


@pytest.mark.parametrize("att", ATTITUDES)
def test_mag_jacobian_fd(att, rng):
    C = dcm_from_euler(*att)
    f = np.array([15600.0, 1800.0, 49000.0])
    m = rng.normal(0, 100, 3)
    b = C.T @ f + m + rng.normal(0, 50, 3)
    y, H = np.empty(3), np.empty((3, N_STATES))
    mag_innovation(C, b, m, f, y, H)
    assert np.allclose(y, f - C @ (b - m))

    def h(x):  # prediction C(x) (b - m(x)); y = f - h  =>  H = dh/dx
        return corrected(C, x[0:3]) @ (b - m - x[6:9])

    assert np.allclose(H, fd(h, N_STATES, h=1e-4), rtol=1e-6, atol=1e-6)


def air_relative_velocity(tas, alpha, beta):
    return tas * np.array([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])


@pytest.mark.parametrize("att", [(0.3, 0.1, 1.0), (-1.0, 0.5, 2.0), (0.2, -0.7, -1.0)])
@pytest.mark.parametrize("ab", [(0.05, 0.0), (0.2, -0.05), (-0.05, 0.08)])
def test_pitch_from_air_data_exact(att, ab):
    alpha, beta = ab
    tas = 180.0
    C = dcm_from_euler(*att)
    v_n = C @ air_relative_velocity(tas, alpha, beta)
    hdot = -v_n[2]
    theta, dtheta = pitch_from_air_data(tas, alpha, beta, hdot, att[0])
    assert abs(theta - att[1]) < 1e-9
    # the derivative with respect to the roll that enters the formula
    e = 1e-6
    num = (pitch_from_air_data(tas, alpha, beta, hdot, att[0] + e)[0] - pitch_from_air_data(tas, alpha, beta, hdot, att[0] - e)[0]) / (2 * e)
    assert abs(dtheta - num) < 1e-6


def test_pitch_reduces_to_paper_formula_at_small_angles():
    tas, alpha, beta, roll, hdot = 200.0, 2 * deg, 0.5 * deg, 10 * deg, 8.0
    theta, _ = pitch_from_air_data(tas, alpha, beta, hdot, roll)
    paper = math.asin(hdot / tas) + alpha * math.cos(roll) + beta * math.sin(roll)
    assert abs(theta - paper) < 0.02 * deg


@pytest.mark.parametrize("att", ATTITUDES[:3])
def test_pitch_jacobian_fd(att):
    tas, alpha, beta = 200.0, 0.06, 0.01
    C = dcm_from_euler(*att)
    hdot = 30.0
    from sahrs.estimator.measurements import pitch_jacobian

    _, dth = pitch_from_air_data(tas, alpha, beta, hdot, att[0])
    H = np.empty(N_STATES)
    from sahrs.estimator.measurements import air_data_sensitivities

    sens = np.empty(6)
    air_data_sensitivities(tas, alpha, beta, hdot, att[0], 0.0, 1.0, 0.0, 0.0, 0.0, sens)
    pitch_jacobian(C, dth, H, sens[0], sens[1])

    def g(x):  # theta(x) - theta_m(phi(x), alpha - x_alpha, beta - x_beta)
        r, p, _ = euler_from_dcm(corrected(C, x[0:3]))
        return p - pitch_from_air_data(tas, alpha - x[9], beta - x[10], hdot, r)[0]

    assert np.allclose(H, fd(g, N_STATES)[0], atol=1e-6)


def test_roll_from_load_factor_steady_turn_exact():
    """A steady coordinated level turn of the kinematic generator: phi_m = roll."""
    from sahrs.bench.kinematic import fly_kinematic

    traj = fly_kinematic("turn", 1, duration_s=30.0)
    k = 300
    d = np.empty(3)
    p, q, r = traj.omega_nb_b[k]
    nx, ny, nz = traj.load_factor_b[k]
    phi = roll_from_load_factor(traj.tas_m_s[k], traj.alpha[k], traj.beta[k], ny, nz, p, q, r, d)
    assert abs(wrap_pi(phi - traj.roll[k])) < 0.05 * deg
    # the paper's printed formula (no q in the denominator) is wrong by degrees here
    V, a = traj.tas_m_s[k], traj.alpha[k]
    printed = math.atan2(V * (r * math.cos(a) - p * math.sin(a)), G0 * nz - V * math.cos(a))
    assert abs(wrap_pi(printed - traj.roll[k])) > 5 * deg


@pytest.mark.parametrize("rates", [(0.0, 0.02, 0.05), (0.1, -0.05, 0.2), (-0.3, 0.1, -0.1)])
def test_roll_jacobian_fd(rates):
    from sahrs.estimator.measurements import roll_jacobian

    tas, alpha, beta, ny, nz = 190.0, 0.08, 0.01, 0.02, 1.3
    C = dcm_from_euler(0.5, 0.1, 1.0)
    d = np.empty(3)
    roll_from_load_factor(tas, alpha, beta, ny, nz, *rates, d)
    H = np.empty(N_STATES)
    from sahrs.estimator.measurements import air_data_sensitivities

    sens = np.empty(6)
    air_data_sensitivities(tas, alpha, beta, 30.0, 0.5, ny, nz, *rates, sens)
    roll_jacobian(C, d, H, sens)
    w = np.asarray(rates)

    def g(x):
        # phi(x) - phi_m with the rates omega_m - b - x_b (omega_m - b = rates), the vanes
        # corrected by their biases x[9:11], the lateral load factor by x[11] and Y by its
        # relative error x[12]
        r, _, _ = euler_from_dcm(corrected(C, x[0:3]))
        p, q, rr = w - x[3:6]
        a, b = alpha - x[9], beta - x[10]
        u = tas * np.array([math.cos(a) * math.cos(b), math.sin(b), math.sin(a) * math.cos(b)])
        Y = (G0 * (ny - x[11]) + rr * u[0] - p * u[2]) / (1.0 + x[12])
        Z = G0 * nz + p * u[1] - q * u[0]
        return wrap_pi(r - math.atan2(Y, Z))

    assert np.allclose(H, fd(g, N_STATES)[0], atol=1e-6)
    # the physical check: Y from roll_from_load_factor
    dd = np.empty(3)
    assert abs(g(np.zeros(N_STATES)) - wrap_pi(euler_from_dcm(C)[0] - roll_from_load_factor(tas, alpha, beta, ny, nz, *w, dd))) < 1e-12


def test_roll_equation_of_motion_with_sideslip():
    """Rows y and z of dV/dt = C_nb g - n g - omega x V with dV/dt = 0 give phi exactly."""
    att = (0.7, 0.2, 0.0)
    C = dcm_from_euler(*att)
    tas, alpha, beta = 150.0, 0.1, 0.03
    V = air_relative_velocity(tas, alpha, beta)
    w = np.array([0.05, 0.08, 0.12])
    n = (C.T @ np.array([0, 0, G0]) - np.cross(w, V)) / G0  # dV/dt = 0
    d = np.empty(3)
    phi = roll_from_load_factor(tas, alpha, beta, n[1], n[2], *w, d)
    assert abs(phi - att[0]) < 1e-12
