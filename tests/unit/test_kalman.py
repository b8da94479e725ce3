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


def test_gate_and_gain_with_different_noise(rng):
    """correct3_gated_by: the gate sees H P H^T + R_gate (one sample's variance), the gain
    R (slow errors inflated). Accepted: the update is exactly correct()'s with R; gated
    out: nothing changes; the NIS reported is the gate's."""
    from sahrs.kalman import correct3_gated_by

    n = 13
    for _ in range(5):
        P, H, R_gate, y = _random_problem(rng, n=n, m=3)
        R = 50.0 * R_gate  # the gain's noise, inflated
        work = (np.empty((n, 3)), np.empty((3, 3)), np.zeros((3, 3)), np.empty((n, 3)), np.empty(3))
        S_gate = H @ P @ H.T + R_gate
        nis_gate = y @ np.linalg.solve(S_gate, y)
        # accepted: same as the textbook update with R
        x1, P1 = np.zeros(n), P.copy()
        nis1, nis1_gain, used1 = correct3_gated_by(x1, P1, y, H, R, R_gate, np.inf, *work)
        x2, P2 = np.zeros(n), P.copy()
        nis2, _ = correct(x2, P2, y, H, R, np.inf)
        assert used1 and np.isclose(nis1, nis_gate) and np.isclose(nis1_gain, nis2)
        assert np.allclose(x1, x2, rtol=1e-12, atol=1e-12) and np.allclose(P1, P2, rtol=1e-12, atol=1e-12)
        # an innovation that passes against R but not against R_gate is gated out
        scale = np.sqrt(30.0 / nis_gate)  # NIS 30 against the gate covariance
        ys = scale * y
        x3, P3 = np.zeros(n), P.copy()
        nis3, nis3_gain, used3 = correct3_gated_by(x3, P3, ys, H, R, R_gate, 21.1, *work)
        assert not used3 and np.isclose(nis3, 30.0)
        assert np.isclose(nis3_gain, ys @ np.linalg.solve(H @ P @ H.T + R, ys))
        assert np.all(x3 == 0) and np.array_equal(P3, P)


def test_joseph_with_gain_is_the_covariance_of_any_gain(rng):
    """(I - K H) P (I - K H)^T + K R K^T for a gain computed elsewhere; with the optimal
    gain it is the ordinary update's covariance."""
    from sahrs.kalman import joseph_with_gain

    for m in (1, 2, 3):
        P, H, R, y = _random_problem(rng, m=m)
        K = rng.normal(size=(9, m))
        want = (np.eye(9) - K @ H) @ P @ (np.eye(9) - K @ H).T + K @ R @ K.T
        Pj = P.copy()
        joseph_with_gain(Pj, K, H, R, np.empty((9, m)), np.empty((m, m)), np.empty(m))
        np.testing.assert_allclose(Pj, want, rtol=1e-10, atol=1e-10)
        assert np.array_equal(Pj, Pj.T)
        Kopt = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        Pc, Pj = P.copy(), P.copy()
        correct(np.zeros(9), Pc, y, H, R, np.inf)
        joseph_with_gain(Pj, Kopt, H, R, np.empty((9, m)), np.empty((m, m)), np.empty(m))
        np.testing.assert_allclose(Pj, Pc, rtol=1e-9, atol=1e-9)


def test_joseph_with_gain_covers_the_error_of_a_mistuned_gain(rng):
    """Monte Carlo: a filter that believes P_f, R_f (too small) updates a truth drawn from
    P_t with noise from R_t; the error's covariance is joseph_with_gain(P_t, K_f, H, R_t),
    while the filter's own posterior is too small (normalized errors)."""
    from sahrs.kalman import joseph_with_gain

    n, m, N = 6, 3, 20000
    A = rng.normal(size=(n, n))
    P_t = A @ A.T + np.eye(n)
    H = rng.normal(size=(m, n))
    R_t = np.diag([4.0, 3.0, 5.0])
    P_f, R_f = 0.5 * P_t, 0.2 * R_t
    K = P_f @ H.T @ np.linalg.inv(H @ P_f @ H.T + R_f)
    x = rng.multivariate_normal(np.zeros(n), P_t, size=N)
    v = rng.multivariate_normal(np.zeros(m), R_t, size=N)
    e = x - (x @ H.T + v) @ K.T  # x - x_hat, the prior estimate 0
    P_rep = P_t.copy()
    joseph_with_gain(P_rep, K, H, R_t, np.empty((n, m)), np.empty((m, m)), np.empty(m))
    Pf_post = P_f.copy()
    correct(np.zeros(n), Pf_post, np.zeros(m), H, R_f, np.inf)
    z2 = np.mean(e**2, axis=0) / np.diag(P_rep)
    assert np.all(np.abs(z2 - 1.0) < 5.0 * np.sqrt(2.0 / N)), z2
    assert np.all(np.mean(e**2, axis=0) / np.diag(Pf_post) > 1.5)
