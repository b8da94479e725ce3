"""Attitude mathematics: round trips, paper formulas, properties."""

import numpy as np
import pytest
from conftest import deg

from sahrs.rotation import (
    dcm_from_euler,
    dcm_from_rotvec,
    euler_from_dcm,
    orthonormalize,
    rotation_angle,
    rotvec_from_dcm,
    skew,
    small_rotation_paper,
    wrap_2pi,
    wrap_pi,
)


def test_euler_round_trip_stack(rng):
    n = 500
    roll = rng.uniform(-np.pi, np.pi, n)
    pitch = rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    C = dcm_from_euler(roll, pitch, heading)
    assert C.shape == (n, 3, 3)
    r, p, h = euler_from_dcm(C)
    assert np.max(np.abs(wrap_pi(r - roll))) < 1e-9
    assert np.max(np.abs(p - pitch)) < 1e-9
    assert np.max(np.abs(wrap_pi(h - heading))) < 1e-9


def test_dcm_is_zyx_product():
    r, p, h = 0.3, -0.4, 2.2
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(h), -np.sin(h), 0], [np.sin(h), np.cos(h), 0], [0, 0, 1]])
    assert np.allclose(dcm_from_euler(r, p, h), Rz @ Ry @ Rx)
    # body x-axis points along the heading in the horizontal plane when level
    C = dcm_from_euler(0.0, 0.0, 90 * deg)
    assert np.allclose(C @ [1, 0, 0], [0, 1, 0])


def test_skew_is_cross(rng):
    a, b = rng.normal(size=(2, 3))
    assert np.allclose(skew(a) @ b, np.cross(a, b))
    A = rng.normal(size=(4, 3))
    assert skew(A).shape == (4, 3, 3)


def test_rotvec_round_trip(rng):
    rv = rng.normal(size=(200, 3))
    rv *= (rng.uniform(0, np.pi - 1e-3, 200) / np.linalg.norm(rv, axis=1))[:, None]
    C = dcm_from_rotvec(rv)
    assert np.allclose(np.swapaxes(C, 1, 2) @ C, np.eye(3), atol=1e-12)
    assert np.allclose(rotvec_from_dcm(C), rv, atol=1e-8)
    assert np.allclose(rotvec_from_dcm(dcm_from_rotvec([0, 0, np.pi])), [0, 0, np.pi], atol=1e-6) or np.allclose(
        rotvec_from_dcm(dcm_from_rotvec([0, 0, np.pi])), [0, 0, -np.pi], atol=1e-6
    )
    assert rotvec_from_dcm(np.eye(3)).shape == (3,)


def test_rotation_angle_small_and_vertical():
    C = dcm_from_euler(0.2, 89.99 * deg, 1.0)
    D = C @ dcm_from_rotvec([1e-7, 0, 0])
    assert rotation_angle(C, D) == pytest.approx(1e-7, rel=1e-6)
    assert rotation_angle(C, C @ dcm_from_rotvec([0, 0.5, 0])) == pytest.approx(0.5)


def test_orthonormalize_reduces_error(rng):
    C = dcm_from_euler(0.1, 0.2, 0.3) + 1e-4 * rng.normal(size=(3, 3))
    e0 = np.abs(C.T @ C - np.eye(3)).max()
    Cn = orthonormalize(C)
    assert np.abs(Cn.T @ Cn - np.eye(3)).max() < 1e-3 * e0


def test_paper_correction_matrix_is_i_minus_skew():
    x = np.array([0.01, -0.02, 0.03])
    expected = np.array([[1, x[2], -x[1]], [-x[2], 1, x[0]], [x[1], -x[0], 1]])
    assert np.allclose(small_rotation_paper(x), expected)


def test_wraps():
    assert wrap_pi(np.pi) == pytest.approx(-np.pi)
    assert wrap_2pi(-0.5) == pytest.approx(2 * np.pi - 0.5)
    a = np.array([0.1, 7.0])
    wrap_pi(a)
    assert a[1] == 7.0  # input untouched
