"""The shared Kalman core against textbook formulas, and its gate."""

import numpy as np

from sahrs.kalman import correct, predict


def _random_problem(rng, n=9, m=3):
    A = rng.normal(size=(n, n))
    P = A @ A.T + np.eye(n)
    H = rng.normal(size=(m, n))
    R = np.diag(rng.uniform(0.5, 2.0, m))
    y = rng.normal(size=m)
    return P, H, R, y


def test_correct_matches_textbook(rng):
    P, H, R, y = _random_problem(rng)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    x, Pc = np.zeros(9), P.copy()
    nis, used = correct(x, Pc, y, H, R, np.inf)
    assert used
    assert np.isclose(nis, y @ np.linalg.solve(S, y))
    assert np.allclose(x, K @ y)
    assert np.allclose(Pc, (np.eye(9) - K @ H) @ P, atol=1e-10)
    assert np.allclose(Pc, Pc.T)


def test_gate_rejects_without_touching_state(rng):
    P, H, R, y = _random_problem(rng)
    x, Pc = np.zeros(9), P.copy()
    nis, used = correct(x, Pc, 1e3 * y, H, R, 11.34)
    assert not used and nis > 11.34
    assert np.all(x == 0) and np.array_equal(Pc, P)


def test_not_positive_definite_is_reported(rng):
    P = np.zeros((2, 2))
    H = np.eye(2)
    R = -np.eye(2)
    nis, used = correct(np.zeros(2), P, np.ones(2), H, R, np.inf)
    assert not used and np.isnan(nis)


def test_predict(rng):
    n = 6
    A = rng.normal(size=(n, n))
    P = A @ A.T
    F = rng.normal(size=(n, n))
    Q = np.diag(rng.uniform(size=n))
    P0 = P.copy()
    predict(P, F, Q)
    assert np.allclose(P, F @ P0 @ F.T + Q)
    assert np.array_equal(P, P.T)


def test_nis_is_chi_square_distributed(rng):
    """Consistency: with y drawn from N(0, S) the mean NIS is m."""
    P, H, R, _ = _random_problem(rng, n=4, m=2)
    S = H @ P @ H.T + R
    L = np.linalg.cholesky(S)
    nis = []
    for _ in range(2000):
        y = L @ rng.normal(size=2)
        v, _ = correct(np.zeros(4), P.copy(), y, H, R, np.inf)
        nis.append(v)
    assert abs(np.mean(nis) - 2.0) < 0.15
