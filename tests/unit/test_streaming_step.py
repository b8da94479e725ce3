"""The streaming step's compiled path (sahrs.estimator.stream): it refuses exactly the frames
check_sample refuses, takes every form check_sample accepts to the same numbers, equals the
batch bit for bit (with a calibration too, and across blocks of output rows), and returns
FrameEstimates that keep their frame's values."""

import math
import pickle

import numpy as np
import pytest

from sahrs.errors import InputError
from sahrs.estimator import Estimator, FrameEstimate, run_batch
from sahrs.estimator.stream import N_SAMPLE
from sahrs.validation import LIMITS, check_sample

SCALARS = ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s", "lat", "lon", "decimal_year")


@pytest.fixture(scope="module")
def flight():
    from sahrs.bench.simulate import simulate

    return simulate("tour", 3, duration_s=60.0)


def _frame(s, k, **change):
    f = dict(time_s=s.time_s[k], gyro_b=s.gyro_b[k], mag_b_nT=s.mag_b_nT[k], tas_m_s=s.tas_m_s[k], alpha=s.alpha[k],
             beta=s.beta[k], baro_alt_m=s.baro_alt_m[k], baro_alt_rate_m_s=s.baro_alt_rate_m_s[k],
             load_factor_b=s.load_factor_b[k], lat=s.lat[k], lon=s.lon[k], decimal_year=s.decimal_year[k])  # fmt: skip
    return {**f, **change}


def _good():
    return {
        "gyro_b": np.array([0.01, -0.02, 0.03]), "mag_b_nT": np.array([15000.0, 200.0, 45000.0]),
        "load_factor_b": np.array([0.0, 0.01, -1.0]), "tas_m_s": 200.0, "alpha": 0.05, "beta": np.float64(0.0),
        "baro_alt_m": 5000.0, "baro_alt_rate_m_s": 1.0, "lat": 1.0, "lon": 0.3, "decimal_year": 2026.5,
    }  # fmt: skip


def _verdicts(est, last, t, values):
    """(check_sample accepts, step accepts); a refused step must leave ``est`` unchanged."""
    try:
        check_sample(last, t, **values)
        slow = True
    except InputError:
        slow = False
    before = est._buf.copy()
    try:
        est.step(t, **values)
        fast = True
    except InputError:
        fast = False
        # all but the scalars of the refused frame (the head's first field, scratch)
        np.testing.assert_array_equal(est._buf[N_SAMPLE:], before[N_SAMPLE:])
    return slow, fast


@pytest.mark.parametrize(
    "dt, change",
    [
        (0.0, {}),  # time not increasing
        (math.inf, {}),
        (math.nan, {}),
        (1e6, {}),  # a clock jump beyond a day
        (0.1, {"gyro_b": np.array([math.nan, 0.0, 0.0])}),
        (0.1, {"gyro_b": None}),
        (0.1, {"gyro_b": np.array([100.0, 0.0, 0.0])}),  # rad/s beyond 1000 deg/s
        (0.1, {"mag_b_nT": np.array([1e6, 0.0, 0.0])}),
        (0.1, {"mag_b_nT": np.array([math.inf, 0.0, 0.0])}),
        (0.1, {"load_factor_b": np.array([0.0, 0.0, 98.0])}),
        (0.1, {"tas_m_s": -1.0}),
        (0.1, {"tas_m_s": math.inf}),
        (0.1, {"alpha": 3.0}),
        (0.1, {"decimal_year": 1800.0}),
        (0.1, {"lat": True}),  # not a number for check_sample
        (0.1, {"tas_m_s": np.bool_(True)}),
        (0.1, {"gyro_b": np.zeros(4)}),
        (0.1, {"gyro_b": np.zeros((1, 3))}),
        (0.1, {"mag_b_nT": [1.0, 2.0]}),
    ],
)
def test_a_refused_frame_is_refused_and_changes_nothing(dt, change):
    est = Estimator()
    est.step(0.0, **_good())
    assert _verdicts(est, 0.0, 0.0 + dt, {**_good(), **change}) == (False, False)
    est.step(0.1, **_good())  # and the estimator goes on


def test_random_frames_get_check_samples_verdict():
    rng = np.random.default_rng(20261222)
    est, last, accepted = Estimator(), -math.inf, 0
    for _ in range(1500):
        values = _good()
        for name in rng.choice(list(LIMITS), size=3, replace=False):
            shape, lo, hi, _required = LIMITS[name]
            span = hi - lo
            x = [lo + span * rng.uniform(-0.2, 1.2, shape), np.full(shape, np.nan), np.full(shape, np.inf),
                 lo + span * rng.uniform(0, 1, shape)][rng.integers(4)]  # fmt: skip
            values[name] = float(x) if shape == () else np.asarray(x, float)
        base = 0.0 if last == -math.inf else last
        t = base + float(rng.choice([0.1, -1.0, 2e5]))
        slow, fast = _verdicts(est, last, t, values)
        assert slow == fast
        if fast:
            last, accepted = t, accepted + 1
    assert 100 < accepted < 1400  # both verdicts are drawn (the test is not vacuous)


def _other_forms(frame, k):
    """The frame in forms check_sample accepts: lists, tuples, strided or read-only arrays, 0-d
    arrays, None for NaN."""
    f = dict(frame)
    f["gyro_b"] = [np.asarray(f["gyro_b"]).tolist(), np.repeat(f["gyro_b"], 2)[::2]][k % 2]
    ro = np.array(f["mag_b_nT"])
    ro.flags.writeable = False
    f["mag_b_nT"] = None if np.isnan(ro).all() else ro
    f["tas_m_s"] = None if np.isnan(f["tas_m_s"]) else f["tas_m_s"]
    f["time_s"] = float(f["time_s"])
    f["decimal_year"] = np.array(f["decimal_year"])  # 0-d
    f["load_factor_b"] = tuple(np.asarray(f["load_factor_b"]).tolist())
    return f


def test_other_forms_give_the_same_numbers(flight):
    s = flight.sensors
    plain, other = Estimator(), Estimator()
    for k in range(600):
        a = plain.step(**_frame(s, k))
        b = other.step(**_other_forms(_frame(s, k), k))
        assert np.array_equal(np.array(a[1:8]), np.array(b[1:8]), equal_nan=True), k
        assert np.array_equal(a.C_bn, b.C_bn, equal_nan=True) and np.array_equal(a.status, b.status)
    assert a.aligned
    with pytest.raises(InputError, match="tas_m_s: expected a number"):
        other.step(**_frame(s, 600, tas_m_s=np.zeros(1)))


def _same(fe, est, i):
    for name in ("roll", "pitch", "heading", "mag_heading", "roll_sigma", "pitch_sigma", "heading_sigma"):
        a, b = getattr(fe, name), getattr(est, name)[i]
        assert a == b or (math.isnan(a) and math.isnan(b)), (name, i)
    for name in ("C_bn", "gyro_bias_b", "gyro_bias_sigma_b", "mag_bias_b_nT", "nis", "air_data_bias", "status"):
        assert np.array_equal(getattr(fe, name), getattr(est, name)[i], equal_nan=True), (name, i)
    assert fe.aligned == est.aligned[i] and fe.integrity == est.integrity[i] and fe.time_s == est.time_s[i]


def test_calibrated_streaming_equals_batch_and_frames_keep_their_rows(flight):
    """With a stored calibration (applied in the compiled step), over more frames than a
    block of output rows: every frame kept equals the batch's row at the end."""
    from sahrs.calibration.model import Calibration, params_from_matrix
    from sahrs.estimator.stream import N_ROWS

    s = flight.sensors
    M = np.array([[0.02, -0.01, 0.003], [0.004, -0.015, 0.01], [-0.002, 0.006, 0.03]])
    cal = Calibration(params_from_matrix(np.array([900.0, -400.0, 250.0]), M),
                      np.diag(np.r_[np.full(3, 30.0**2), np.full(9, 1e-6)]))  # fmt: skip
    n = N_ROWS + 300
    batch = run_batch(s, cal)
    est = Estimator(calibration=cal)
    kept = [est.step(**_frame(s, k)) for k in range(n)]
    assert batch.aligned[n - 1]
    for i, fe in enumerate(kept):
        _same(fe, batch, i)


def test_frame_estimate_is_a_named_tuple_alike(flight):
    est = Estimator()
    fe = est.step(**_frame(flight.sensors, 0))
    assert len(fe) == 17 and list(fe._asdict()) == list(FrameEstimate._fields) and fe[0] == fe.time_s
    time_s, roll, *_rest, integrity, bias_sigma = fe
    assert time_s == fe.time_s and integrity == fe.integrity == 0
    again = pickle.loads(pickle.dumps(fe))
    assert np.array_equal(np.array(again[1:8]), np.array(fe[1:8]), equal_nan=True) and again.status.dtype == np.int8
    with pytest.raises(AttributeError):
        fe.roll = 0.0
    for array in (fe.C_bn, fe.gyro_bias_b, fe.mag_bias_b_nT):  # views of the estimator's row: read-only
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    made = FrameEstimate(*fe)
    with pytest.raises(ValueError, match="read-only"):
        made.C_bn[0, 0] = 1.0
    assert made.aligned is False and made.integrity == 0 and made.C_bn.shape == (3, 3)
    assert fe._replace(roll=0.5).roll == 0.5 and math.isnan(fe.roll)
    with pytest.raises(TypeError, match="missing"):
        FrameEstimate(0.0, 1.0)
    assert "roll=nan" in repr(fe)
