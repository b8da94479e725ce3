"""The allocation-free Joseph-form update ``sahrs.kalman.correct_work`` used by the EKF
kernel: same results as the shared ``correct`` (textbook-checked in test_kalman.py)."""

import numpy as np
import pytest

from sahrs.kalman import correct, correct_work


@pytest.mark.parametrize("m", [1, 3])
def test_correct_work_matches_correct(rng, m):
    for _ in range(20):
        A = rng.normal(size=(9, 9))
        P = A @ A.T + np.eye(9) * rng.uniform(1e-6, 1.0)
        H = rng.normal(size=(m, 9))
        R = np.diag(rng.uniform(0.1, 2.0, m))
        y = rng.normal(size=m)
        x1, P1 = rng.normal(size=9), P.copy()
        x2, P2 = x1.copy(), P.copy()
        r1 = correct(x1, P1, y, H, R, np.inf)
        work = (np.empty((9, m)), np.empty((m, m)), np.empty((m, m)), np.empty((9, m)), np.empty(m))
        r2 = correct_work(x2, P2, y, H, R, np.inf, *work)
        assert r1[1] and r2[1] and np.isclose(r1[0], r2[0], rtol=1e-12)
        assert np.allclose(x1, x2, atol=1e-12) and np.allclose(P1, P2, atol=1e-10)
        assert np.array_equal(P2, P2.T)


def test_correct_work_gate_and_non_pd(rng):
    P = np.eye(9)
    H = np.zeros((1, 9))
    H[0, 0] = 1.0
    R = np.eye(1)
    x = np.zeros(9)
    work = (np.empty((9, 1)), np.empty((1, 1)), np.empty((1, 1)), np.empty((9, 1)), np.empty(1))
    nis, used = correct_work(x, P, np.array([10.0]), H, R, 9.0, *work)
    assert not used and np.isclose(nis, 50.0) and np.all(x == 0) and np.array_equal(P, np.eye(9))
    nis, used = correct_work(x, np.zeros((9, 9)), np.array([1.0]), H, np.zeros((1, 1)), np.inf, *work)
    assert not used and np.isnan(nis)
