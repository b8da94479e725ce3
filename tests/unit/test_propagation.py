"""Rate propagation (paper §3.1) against exact rotations and kinematic truth."""

import numpy as np
import pytest
from conftest import deg

from sahrs.propagation import propagate
from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, euler_from_dcm, rotation_angle


def test_constant_rate_matches_exact_rotation_to_second_order():
    w = np.array([0.3, -0.2, 0.5])  # rad/s
    for rate in (30.0, 60.0):
        t = np.arange(0, 20.0 + 1e-9, 1.0 / rate)
        C = propagate(np.eye(3), np.tile(w, (t.size, 1)), t)
        exact = dcm_from_rotvec(w * t[-1])
        err = rotation_angle(C[-1], exact)
        # third-order local error ~ |w dt|^3 / 6 per step
        bound = t.size * (np.linalg.norm(w) / rate) ** 3 / 6 * 2
        assert err < bound
        assert np.allclose(C[-1].T @ C[-1], np.eye(3), atol=1e-12)
    # halving the step cuts the error by about four (second order)
    errs = []
    for rate in (30.0, 60.0):
        t = np.arange(0, 20.0 + 1e-9, 1.0 / rate)
        C = propagate(np.eye(3), np.tile(w, (t.size, 1)), t)
        errs.append(rotation_angle(C[-1], dcm_from_rotvec(w * t[-1])))
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_irregular_steps_use_actual_dt(rng):
    w = np.array([0.0, 0.0, 0.2])
    t = np.cumsum(rng.uniform(0.01, 0.06, 600))
    C = propagate(np.eye(3), np.tile(w, (t.size, 1)), t)
    # RK2 + re-orthonormalization: angle error (|w| dt)^3 / 6 per step
    bound = np.sum((0.2 * np.diff(t)) ** 3) / 6 * 1.5
    assert rotation_angle(C[-1], dcm_from_rotvec(w * (t[-1] - t[0]))) < bound


def test_loop_through_vertical_no_gimbal_limit():
    # a full loop: pitch rate only, through +90 and -90 deg pitch
    q = 2 * np.pi / 20.0
    t = np.arange(0, 20.0 + 1e-9, 1 / 30.0)
    C0 = dcm_from_euler(0.0, 0.0, 1.0)
    C = propagate(C0, np.tile([0.0, q, 0.0], (t.size, 1)), t)
    assert rotation_angle(C[-1], C0) < 0.01 * deg
    roll, pitch, heading = euler_from_dcm(C)
    assert pitch.max() > 89 * deg and pitch.min() < -89 * deg


@pytest.mark.parametrize("scenario", ["tour", "roll"])
def test_kinematic_truth_reproduced(scenario):
    from sahrs.bench.kinematic import fly_kinematic

    traj = fly_kinematic(scenario, 3)
    C0 = dcm_from_euler(traj.roll[0], traj.pitch[0], traj.heading[0])
    C = propagate(C0, traj.omega_nb_b, traj.time_s)
    truth = dcm_from_euler(traj.roll, traj.pitch, traj.heading)
    # second-order scheme: the aileron roll (90 deg/s) costs ~0.4 deg, calm flight far less
    calm = traj.segment == "calm"
    err = rotation_angle(C, truth)
    assert np.max(err) < 0.5 * deg
    if scenario == "tour":
        assert np.max(err[: np.argmax(~calm)] if (~calm).any() else err) < 0.01 * deg


def test_instantaneous_sampling_option():
    w = np.array([0.1, 0.2, -0.1])
    t = np.arange(0, 5.0, 1 / 30.0)
    C = propagate(np.eye(3), np.tile(w, (t.size, 1)), t, sampling="instantaneous")
    assert rotation_angle(C[-1], dcm_from_rotvec(w * t[-1])) < 3e-5
    with pytest.raises(ValueError):
        propagate(np.eye(3), np.tile(w, (t.size, 1)), t, sampling="bogus")
    with pytest.raises(ValueError):
        propagate(np.eye(3), np.tile(w, (t.size, 1)), t[::-1])


def test_euler_formulas_are_the_papers():
    from sahrs.propagation import euler_from_dcm_scalar

    C = dcm_from_euler(0.3, -0.4, 2.5)
    r, p, h = euler_from_dcm_scalar(C)
    assert np.allclose((r, p, h), (np.arctan2(C[2, 1], C[2, 2]), -np.arcsin(C[2, 0]), np.arctan2(C[1, 0], C[0, 0])))
