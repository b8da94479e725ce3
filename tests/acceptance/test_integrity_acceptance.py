"""Acceptance of the integrity supervisor on JSBSim flights of the randomized sensor family:
a calm flight with a hole in the record, one with a clock jump, and a start in hard
maneuvering (issue 13 targets; acceptance seeds of sahrs.evaluation.family.SPLITS).

Every figure comes from :func:`sahrs.evaluation.family.flight_figures` (the family harness's
authority): the error within 3 sigma in the 10 s after a discontinuity, the calm maxima from
60 s after it, the share of frames within 3 sigma, NaN estimates after the first.
"""

from __future__ import annotations

import numpy as np
import pytest

from sahrs.estimator import Integrity, run_batch

SEED = 100_000 + 20  # acceptance pool, not a seed of the baseline plan


def _figures(rec):
    from sahrs.evaluation.evaluate import evaluate
    from sahrs.evaluation.family import flight_figures

    est = run_batch(rec.sensors)
    return est, flight_figures(est, evaluate(est, rec, skip_s=120.0))


def _hole_flight(kind):
    from sahrs.bench import simulate

    fault = ({"kind": "record_hole", "start_s": 240.0, "duration_s": 120.0} if kind == "hole"
             else {"kind": "clock_jump", "start_s": 240.0, "size": 300.0})  # fmt: skip
    return simulate("calm", SEED, duration_s=540.0, sensors="random", faults=[fault])


@pytest.mark.acceptance
@pytest.mark.parametrize("kind", ["hole", "clock jump"])
def test_after_a_discontinuity_within_3_sigma_at_once_and_calm_after_60_s(kind):
    est, fig = _figures(_hole_flight(kind))
    assert fig["gaps"] == 1
    assert fig["nan_after_first"] == 0
    k = int(np.flatnonzero(np.diff(est.time_s) > 1.0)[0]) + 1
    assert est.integrity[k] & Integrity.COAST and est.integrity[k] & Integrity.REALIGN_GAP
    for a in ("roll", "pitch", "heading"):
        assert fig[f"gap1.z_at_once.{a}"] <= 3.0, a
        assert fig[f"gap1.max_after_60s.{a}"] <= fig[f"gap1.limit_after_60s.{a}"], a


@pytest.mark.acceptance
def test_start_in_hard_maneuvers_hard_targets_and_no_nan():
    from conftest import simulated_flight

    est, fig = _figures(simulated_flight("hard-start", SEED, sensors="random"))
    assert fig["nan_after_first"] == 0
    assert fig["hard.max.roll"] <= 6.0
    assert fig["hard.max.pitch"] <= 3.0


@pytest.mark.acceptance
def test_a_start_in_a_turn_with_two_fitting_branches_waits_for_the_right_one():
    """A start in a steady 29 deg turn with a 1.7 deg/s yaw-rate bias along the field (the
    family's tuning seed 9, the case the ambiguity wait was built on): both branches of the
    search about the field fit, the initialization waits, and from the first aligned frame
    the roll is right and inside 3 sigma. Without the wait it starts on the mirror branch
    (tens of degrees off at a sigma of tenths)."""
    pytest.importorskip("jsbsim")
    from sahrs.bench import simulate
    from sahrs.estimator import Settings
    from sahrs.rotation import wrap_pi

    rec = simulate("calm", 9, duration_s=150.0, sensors="random")
    for wait_s, ok in ((Settings().init_ambiguity_wait_s, True), (0.0, False)):
        est = run_batch(rec.sensors, settings=Settings(init_ambiguity_wait_s=wait_s))
        first = est.aligned & (est.time_s < est.time_s[0] + 120.0)
        err = np.abs(wrap_pi(est.roll - rec.truth.roll))[first]
        inside = np.mean(err <= 3.0 * est.roll_sigma[first])
        assert (np.degrees(err.max()) < 2.0 and inside == 1.0) == ok, (wait_s, np.degrees(err.max()), inside)
