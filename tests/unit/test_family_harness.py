"""Statistics of the family acceptance harness (sahrs.evaluation.family) on synthetic estimates."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import deg, simulated_flight

from sahrs.bench.faults import apply_faults
from sahrs.errors import InputError
from sahrs.evaluation.evaluate import evaluate
from sahrs.evaluation.family import (
    FlightOutcome,
    family_plan,
    flight_figures,
    format_report,
    settling_mask,
    share_within,
    summarize,
    target_misses,
    time_gaps,
    SPLITS,
)


def test_share_within_counts_a_known_share():
    sigma = np.full(1000, 0.01)
    z = np.r_[np.full(970, 1.0), np.full(20, 4.0), np.full(10, -3.5)]
    assert share_within(z * sigma, sigma, np.ones(1000, bool)) == pytest.approx(0.97)
    assert share_within(z * sigma, sigma, np.abs(z) < 2) == 1.0
    # exactly 3 sigma is within; a NaN error or sigma is outside; an infinite sigma within
    e = np.array([3.0, np.nan, 1.0, 5.0])
    s = np.array([1.0, 1.0, np.nan, np.inf])
    assert share_within(e, s, np.ones(4, bool)) == 0.5
    assert math.isnan(share_within(e, s, np.zeros(4, bool)))


def test_share_within_of_gaussian_errors_is_the_normal_share(rng):
    sigma = rng.uniform(0.5, 2.0, 200_000)
    err = rng.standard_normal(200_000) * sigma
    assert share_within(err, sigma, np.ones(err.size, bool)) == pytest.approx(0.9973, abs=0.0005)
    assert share_within(err, sigma, np.ones(err.size, bool), k=1.0) == pytest.approx(0.6827, abs=0.003)


def test_time_gaps():
    t = np.r_[np.arange(0, 10, 0.1), np.arange(100, 110, 0.1), np.arange(500, 501, 0.1)]
    assert time_gaps(t) == [(pytest.approx(9.9), 100.0), (pytest.approx(109.9), 500.0)]
    assert time_gaps(np.arange(0, 5, 0.5)) == []


def _estimate(record, err_deg, sigma_deg):
    """The truth plus a constant error per axis, with a constant reported sigma."""
    tr = record.truth
    n = len(record)
    return SimpleNamespace(
        time_s=record.sensors.time_s,
        roll=tr.roll + err_deg[0] * deg,
        pitch=tr.pitch + err_deg[1] * deg,
        heading=np.mod(tr.heading + err_deg[2] * deg, 2 * np.pi),
        roll_sigma=np.full(n, sigma_deg[0] * deg),
        pitch_sigma=np.full(n, sigma_deg[1] * deg),
        heading_sigma=np.full(n, sigma_deg[2] * deg),
    )


@pytest.fixture(scope="module")
def holed():
    base = simulated_flight("level", 1, duration_s=900.0)
    return apply_faults(base, [{"kind": "record_hole", "start_s": 300.0, "duration_s": 180.0}])


def test_flight_figures_of_a_known_error(holed):
    # roll off by 0.5 deg at sigma 0.25 (2 sigma: within), pitch 0.5 at 0.1 (5 sigma: outside),
    # heading 3 deg at sigma 2 (within 3 sigma, but beyond the calm maxima)
    est = _estimate(holed, (0.5, 0.5, 3.0), (0.25, 0.1, 2.0))
    res = evaluate(est, holed, skip_s=120.0)
    fig = flight_figures(est, res)
    assert fig["share3.roll"] == 1.0 and fig["share3.pitch"] == 0.0 and fig["share3.heading"] == 1.0
    assert fig["calm.rms.roll"] == pytest.approx(0.5, abs=1e-6)
    assert fig["nan_after_first"] == 0 and fig["gaps"] == 1
    assert fig["gap1.z_at_once.roll"] == pytest.approx(2.0, rel=1e-6)
    assert fig["gap1.z_at_once.pitch"] == pytest.approx(5.0, rel=1e-6)
    assert fig["gap1.max_after_60s.heading"] == pytest.approx(3.0, abs=1e-6)
    misses = target_misses(fig)
    assert "3-sigma pitch 0.0 % < 99 %" in misses
    assert any(m.startswith("gap 1 pitch 5.0 sigma at once") for m in misses)
    assert not any("gap 1 roll" in m for m in misses)
    scale = fig["heading_scale"]
    assert any(m.startswith("calm.max.heading 3.00") for m in misses) == (3.0 > 2.5 * scale)
    assert any(m.startswith("gap 1 heading 3.0 deg 60 s after") for m in misses) == (3.0 > 2.5 * scale)


def test_the_minute_after_a_gap_is_judged_by_the_gap_figures_not_the_calm_ones(holed):
    # 20 deg of roll error in the first 30 s after the hole (a re-alignment), 0.2 deg
    # elsewhere; the sigma says 0.1 deg throughout: the calm figures leave out the first
    # 60 s after the gap, the at-once figure sees it
    est = _estimate(holed, (0.2, 0.2, 0.2), (0.1, 1.0, 1.0))
    t = holed.sensors.time_s
    (before, after), = time_gaps(t)
    assert after - before == pytest.approx(180.0, abs=0.1)
    settling = settling_mask(t, [(before, after)])
    assert t[settling].min() == after and t[settling].max() < after + 60.0
    assert np.count_nonzero(settling) == pytest.approx(60.0 / np.median(np.diff(t)), abs=2)
    bad = (t >= after) & (t < after + 30.0)
    est.roll[bad] += 20.0 * deg
    res = evaluate(est, holed, skip_s=120.0)
    assert res.figures()["calm.max.roll"] == pytest.approx(20.2, abs=1e-6)  # evaluate counts them
    fig = flight_figures(est, res)
    assert fig["calm.max.roll"] == pytest.approx(0.2, abs=1e-6)
    assert fig["calm.rms.roll"] == pytest.approx(0.2, abs=1e-6)
    assert fig["calm.settling_excluded_frames"] > 0
    assert fig["gap1.z_at_once.roll"] == pytest.approx(202.0, rel=1e-6)
    assert fig["gap1.max_after_60s.roll"] == pytest.approx(0.2, abs=1e-6)
    assert not any(m.startswith("calm.") for m in target_misses(fig))
    assert any(m.startswith("gap 1 roll 202.0 sigma at once") for m in target_misses(fig))


def test_mixed_flights_must_halve_the_papers_limits():
    fig = {"calm.max.heading": 6.0, "calm.rms.roll": 0.3, "heading_scale": 1.0}
    assert target_misses(fig) == ["calm.max.heading 6.00 > 2.50"]
    assert target_misses(fig, mixed=True) == ["calm.max.heading 6.00 > 2.50",
                                              "calm.max.heading 6.00 > 5 (half the paper's)"]


def test_nan_after_the_first_estimate_is_counted_and_missed(holed):
    est = _estimate(holed, (0.1, 0.1, 0.1), (1.0, 1.0, 1.0))
    est.roll[:50] = np.nan  # before the first estimate: not counted
    est.pitch[20_000:20_010] = np.nan
    fig = flight_figures(est, evaluate(est, holed, skip_s=120.0))
    assert fig["nan_after_first"] == 10
    assert "NaN estimates after the first: 10" in target_misses(fig)
    assert fig["share3.pitch"] < 1.0  # the frames without an estimate count as outside


def _outcome(seed, kind, figures, error=None):
    return FlightOutcome(seed, kind, kind, f"{kind} seed {seed}", (58.0, 15.0), 600.0, figures, (), 1.0, error)


def test_summary_distribution_median_p95_worst():
    outs = [_outcome(i, "calm", {"calm.rms.roll": float(v), "share3.roll": s})
            for i, (v, s) in enumerate(zip(range(1, 21), np.linspace(0.9, 1.0, 20)))]
    outs.append(_outcome(99, "mixed", {"calm.rms.roll": 100.0}))
    outs.append(_outcome(98, "calm", {}, error="RuntimeError: boom"))
    rows = {r["label"]: r for r in summarize(outs)}
    r = rows["calm rms roll"]
    assert r["n"] == 21 and r["median"] == 11.0 and r["worst"] == 100.0
    assert r["p95"] == 20.0  # the value of an actual flight at or above the 95th percentile
    m = rows["mixed: calm rms roll"]
    assert m["n"] == 1 and m["median"] == m["worst"] == 100.0
    s = rows["frames within 3 sigma, roll"]
    assert s["worst"] == pytest.approx(0.9) and s["p95"] <= s["median"]
    text = format_report({"acceptance": outs})
    assert "run failed: RuntimeError: boom" in text and "| calm rms roll | 21 |" in text


def test_plans_use_disjoint_seed_pools():
    tune = family_plan("baseline", "tuning")
    acc = family_plan("baseline", "acceptance")
    assert len(tune) == len(acc) >= 12
    assert not {s for s, _ in tune} & {s for s, _ in acc}
    assert [spec for _, spec in tune] == [spec for _, spec in acc]
    assert acc[0][0] == SPLITS["acceptance"]
    kinds = {spec.kind for _, spec in acc}
    assert {"calm", "hard", "hard-start", "mixed", "long", "hole 3 min", "hole 5 min", "clock jump"} <= kinds
    assert max(spec.duration_s or 0 for _, spec in acc) >= 5400.0
    assert len(family_plan("smoke", "tuning", 2)) == 2
    with pytest.raises(InputError, match="unknown plan"):
        family_plan("huge")
    with pytest.raises(InputError, match="unknown split"):
        family_plan("baseline", "test")
