"""The search about the field at the initialization (docs/estimator.md section 5): the
second branch's cost gap, and the wait while two branches fit."""

from __future__ import annotations

import numpy as np

from sahrs.estimator.alignment import AMBIGUITY_COST, AMBIGUITY_SEPARATION_DEG, _second_branch_gap


def _wells(*centres_costs, n=360):
    lam = np.arange(n)
    cost = np.full(n, np.inf)
    for c, depth in centres_costs:
        d = np.minimum(np.abs(lam - c), n - np.abs(lam - c))
        cost = np.minimum(cost, depth + 0.01 * d**2)
    return cost


def test_two_separated_minima_give_their_cost_difference():
    cost = _wells((100, 2.0), (250, 5.5))
    assert _second_branch_gap(cost, int(np.argmin(cost))) == 3.5
    assert 3.5 < AMBIGUITY_COST  # such a start waits


def test_one_minimum_or_a_close_one_is_no_second_branch():
    assert _second_branch_gap(_wells((100, 2.0)), 100) == np.inf
    close = _wells((100, 2.0), (100 + AMBIGUITY_SEPARATION_DEG - 5, 2.5))
    assert _second_branch_gap(close, 100) == np.inf


def test_the_grid_is_circular_and_nan_is_never_a_minimum():
    cost = _wells((2, 1.0), (358 - AMBIGUITY_SEPARATION_DEG, 4.0))  # the second well wraps past 0
    assert _second_branch_gap(cost, 2) == 3.0
    cost[200] = np.nan
    assert _second_branch_gap(cost, 2) == 3.0
    assert _second_branch_gap(np.full(360, np.nan), 180) == np.inf
