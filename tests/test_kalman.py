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


def test_three_measurement_path_equals_the_general_loop(rng):
    """correct_work's unrolled path for m = 3 (the magnetic vector) gives the general
    loop's result (taken from m = 3 split into an equivalent m = 4 problem with a
    decoupled dummy row) and the textbook Joseph form, also for a sub-optimal R."""
    from sahrs.kalman import correct_work

    for n in (3, 9, 13, 15):
        P, H, R, y = _random_problem(rng, n=n, m=3)
        R[0, 1] = R[1, 0] = 0.1
        x3, P3 = np.zeros(n), P.copy()
        w = (np.empty((n, 3)), np.empty((3, 3)), np.zeros((3, 3)), np.empty((n, 3)), np.empty(3))
        nis3, used3 = correct_work(x3, P3, y, H, R, np.inf, *w)
        # the same update by the general loop: m = 4 with a 4th measurement of zero weight
        H4, R4, y4 = np.vstack([H, np.zeros(n)]), np.eye(4), np.r_[y, 0.0]
        R4[:3, :3] = R
        x4, P4 = np.zeros(n), P.copy()
        w4 = (np.empty((n, 4)), np.empty((4, 4)), np.zeros((4, 4)), np.empty((n, 4)), np.empty(4))
        nis4, used4 = correct_work(x4, P4, y4, H4, R4, np.inf, *w4)
        assert used3 and used4 and np.isclose(nis3, nis4)
        assert np.allclose(x3, x4, rtol=1e-12, atol=1e-12) and np.allclose(P3, P4, rtol=1e-12, atol=1e-12)
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        joseph = (np.eye(n) - K @ H) @ P @ (np.eye(n) - K @ H).T + K @ R @ K.T
        assert np.allclose(P3, joseph, atol=1e-10) and np.array_equal(P3, P3.T)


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
