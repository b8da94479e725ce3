"""validation.plain_sample_ok, the streaming step's fast path: it never accepts a frame that
check_sample refuses, and it accepts the common frame (floats and float64 arrays in range)."""

import math

import numpy as np
import pytest

from sahrs.errors import InputError
from sahrs.validation import LIMITS, check_sample, plain_sample_ok

SCALARS = ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s", "lat", "lon", "decimal_year")
VECTORS = ("gyro_b", "mag_b_nT", "load_factor_b")


def _good():
    return {
        "gyro_b": np.array([0.01, -0.02, 0.03]), "mag_b_nT": np.array([15000.0, 200.0, 45000.0]),
        "load_factor_b": np.array([0.0, 0.01, -1.0]), "tas_m_s": 200.0, "alpha": 0.05, "beta": np.float64(0.0),
        "baro_alt_m": 5000.0, "baro_alt_rate_m_s": 1.0, "lat": 1.0, "lon": 0.3, "decimal_year": 2026.5,
    }  # fmt: skip


def _both(last, t, values):
    fast = plain_sample_ok(last, t, tuple(values[n] for n in VECTORS), tuple(values[n] for n in SCALARS))
    try:
        check_sample(last, t, **values)
        slow = True
    except InputError:
        slow = False
    return fast, slow


def test_the_common_frame_takes_the_fast_path():
    assert _both(-math.inf, 0.0, _good()) == (True, True)
    assert _both(0.0, np.float64(0.1), _good()) == (True, True)
    missing = {**_good(), "mag_b_nT": None, "load_factor_b": np.full(3, np.nan), "tas_m_s": math.nan}
    assert _both(0.0, 0.1, missing) == (True, True)


@pytest.mark.parametrize(
    "last, t, change",
    [
        (0.0, 0.0, {}),  # time not increasing
        (0.0, math.inf, {}),
        (0.0, math.nan, {}),
        (0.0, 1e6, {}),  # a clock jump beyond a day
        (0.0, 0.1, {"gyro_b": np.array([math.nan, 0.0, 0.0])}),
        (0.0, 0.1, {"gyro_b": None}),
        (0.0, 0.1, {"gyro_b": np.array([100.0, 0.0, 0.0])}),  # rad/s beyond 1000 deg/s
        (0.0, 0.1, {"mag_b_nT": np.array([1e6, 0.0, 0.0])}),
        (0.0, 0.1, {"mag_b_nT": np.array([math.inf, 0.0, 0.0])}),
        (0.0, 0.1, {"load_factor_b": np.array([0.0, 0.0, 98.0])}),
        (0.0, 0.1, {"tas_m_s": -1.0}),
        (0.0, 0.1, {"tas_m_s": math.inf}),
        (0.0, 0.1, {"alpha": 3.0}),
        (0.0, 0.1, {"decimal_year": 1800.0}),
        (0.0, 0.1, {"lat": True}),  # not a number for check_sample
        (0.0, 0.1, {"gyro_b": np.zeros(4)}),
    ],
)
def test_a_refused_frame_never_takes_the_fast_path(last, t, change):
    fast, slow = _both(last, t, {**_good(), **change})
    assert not slow and not fast


def test_random_frames_agree_where_the_fast_path_decides():
    rng = np.random.default_rng(20261222)
    decided = 0
    for _ in range(3000):
        values = _good()
        for name in rng.choice(list(LIMITS), size=3, replace=False):
            shape, lo, hi, _required = LIMITS[name]
            span = hi - lo
            pick = rng.integers(4)
            x = [lo + span * rng.uniform(-0.2, 1.2, shape), np.full(shape, np.nan),
                 np.full(shape, np.inf), lo + span * rng.uniform(0, 1, shape)][pick]  # fmt: skip
            values[name] = float(x) if shape == () else np.asarray(x, float)
        fast, slow = _both(0.0, float(rng.choice([0.1, -1.0, 2e5])), values)
        assert slow or not fast
        decided += fast
    assert decided > 100  # the fast path does decide a share of them (the test is not vacuous)
