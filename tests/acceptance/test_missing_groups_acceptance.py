"""JSBSim calm flights with a whole sensor group removed: |error| <= 3 sigma on >= 99 % of the
frames after the start-up (sahrs.estimator.missing; the check seeds, not the tuning seeds 1-3)."""

from __future__ import annotations


import numpy as np
import pytest
from conftest import simulated_flight

from sahrs.estimator import missing

pytestmark = pytest.mark.acceptance


@pytest.mark.parametrize("seed", [4, 5, 6])
@pytest.mark.parametrize("group", ["magnetometer", "air data", "position"])
def test_honest_sigmas_without_a_group(seed, group):
    pytest.importorskip("jsbsim")
    rec = simulated_flight("calm", seed, duration_s=600.0)
    est, absent = missing.run_with_missing_groups(missing.without_group(rec.sensors, group))
    assert group in absent
    after = est.time_s > est.time_s[0] + 120.0
    for axis in ("roll", "pitch", "heading"):
        e = np.abs((getattr(est, axis) - getattr(rec.truth, axis) + np.pi) % (2 * np.pi) - np.pi)
        m = after & np.isfinite(e)
        assert m.any()
        share = float(np.mean(e[m] <= 3.0 * getattr(est, f"{axis}_sigma")[m]))
        assert share >= 0.99, (group, seed, axis, share)
