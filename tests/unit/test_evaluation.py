"""sahrs.evaluation: metrics, segments, requirement table, against synthetic flights with known errors."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import deg

from sahrs.data import FlightRecord, InsData, SensorData, TruthData
from sahrs.errors import InputError
from sahrs.evaluation import PAPER, TARGETS, SegmentRule, classify_segments, evaluate
from sahrs.evaluation.segments import runs
from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, euler_from_dcm

G0 = 9.80665


# ----------------------------------------------------------------------- synthetic data
def synthetic_record(duration_s=600.0, rate_hz=30.0, hard=((300.0, 340.0),), labels=True, lat_deg=58.4,
                     ins=False, pitch_deg=None):
    """A record with a known truth; the sensors carry only what segment classification reads."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    n = len(t)
    roll = np.radians(30.0) * np.sin(2 * np.pi * t / 200.0)
    pitch = np.radians(3.0) * np.sin(2 * np.pi * t / 90.0) if pitch_deg is None else np.radians(pitch_deg(t))
    heading = np.radians(10.0) + 0.004 * t
    seg = np.full(n, "calm", dtype=object)
    nz = 1.0 / np.cos(roll)
    gyro = np.zeros((n, 3))
    for a, b in hard:
        m = (t >= a) & (t < b)
        seg[m] = "hard"
        nz[m] = 5.0
        gyro[m, 1] = np.radians(20.0)
    z = np.zeros(n)
    sensors = SensorData(
        time_s=t, gyro_b=gyro, mag_b_nT=np.full((n, 3), np.nan), tas_m_s=z + 200.0, alpha=z, beta=z,
        baro_alt_m=z + 3000.0, baro_alt_rate_m_s=z, load_factor_b=np.c_[z, z, nz],
        lat=z + np.radians(lat_deg), lon=z + np.radians(15.6), decimal_year=z + 2026.4,
    )
    truth = TruthData(roll=roll, pitch=pitch, heading=heading, segment=seg if labels else None)
    ins_data = InsData(roll=roll.copy(), pitch=pitch.copy(), heading=heading.copy(), valid=np.ones(n, bool)) if ins else None
    return FlightRecord(sensors=sensors, truth=None if ins else truth, ins=ins_data)


@dataclass(frozen=True)
class FakeEstimates:
    """The attributes of sahrs.estimator.Estimates that evaluation reads."""

    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    roll_sigma: np.ndarray
    pitch_sigma: np.ndarray
    heading_sigma: np.ndarray


def estimates_with(record, roll_err=0.0, pitch_err=0.0, heading_err=0.0, sigma=(0.2 * deg, 0.2 * deg, 0.5 * deg)):
    ref = record.truth if record.truth is not None else record.ins
    n = len(record)

    def arr(x):
        return np.broadcast_to(np.asarray(x, float), (n,)).copy()

    return FakeEstimates(
        time_s=record.sensors.time_s.copy(),
        roll=ref.roll + arr(roll_err),
        pitch=ref.pitch + arr(pitch_err),
        heading=ref.heading + arr(heading_err),
        roll_sigma=arr(sigma[0]),
        pitch_sigma=arr(sigma[1]),
        heading_sigma=arr(sigma[2]),
    )


def noisy_estimates(record, std=(0.2 * deg, 0.2 * deg, 0.5 * deg), seed=7):
    rng = np.random.default_rng(seed)
    n = len(record)
    return estimates_with(record, *(s * rng.standard_normal(n) for s in std), sigma=std)


def check(result, figure, source):
    (c,) = [c for c in result.checks if c.requirement.figure == figure and c.requirement.source == source]
    return c


# ----------------------------------------------------------------------- requirements
def test_requirement_tables_are_the_paper_and_issue_4():
    paper = {r.figure: r.limit for r in PAPER}
    assert paper["calm.rms.roll"] == 2 and paper["calm.rms.pitch"] == 2 and paper["calm.rms.heading"] == 5
    assert paper["calm.max.roll"] == 10 and paper["calm.max.pitch"] == 5 and paper["calm.max.heading"] == 10
    assert paper["hard.max.roll"] == 30 and paper["hard.max.pitch"] == 20
    tgt = {r.figure: r for r in TARGETS}
    assert [tgt[f"calm.rms.{a}"].limit for a in ("roll", "pitch", "heading")] == [0.4, 0.5, 1.0]
    assert [tgt[f"calm.max.{a}"].limit for a in ("roll", "pitch", "heading")] == [1.5, 1.0, 2.5]
    assert tgt["hard.max.roll"].limit == 6 and tgt["hard.max.pitch"].limit == 3
    assert tgt["hard.max.rotation_vertical"].limit == 6 and tgt["recovery.max_s"].limit == 60
    assert (tgt["consistency.roll"].lower, tgt["consistency.roll"].limit) == (0.25, 2.0)
    assert tgt["calm.max.heading"].heading_scaled and not tgt["calm.max.roll"].heading_scaled


# ----------------------------------------------------------------------- metrics
def test_perfect_estimates_pass_everything():
    rec = synthetic_record()
    res = evaluate(estimates_with(rec), rec, heading_scale=1.0)
    for seg in ("calm", "hard"):
        st = res.segments[seg]
        assert st.n > 0
        assert st.roll.max_deg < 1e-9 and st.pitch.max_deg < 1e-9 and st.heading.max_deg < 1e-9
        assert st.rotation.max_deg < 1e-5
    # consistency of zero errors is 0: outside 1/4-2, so the targets fail on that alone
    assert res.paper_pass
    assert check(res, "consistency.roll", "target").passed is False
    assert all(c.passed is not False for c in res.checks if not c.requirement.figure.startswith("consistency"))


def test_known_constant_errors_are_measured_and_judged():
    rec = synthetic_record()
    res = evaluate(estimates_with(rec, roll_err=0.5 * deg, pitch_err=-0.3 * deg, heading_err=1.2 * deg), rec,
                   heading_scale=1.0)
    calm = res.segments["calm"]
    assert calm.roll.rms_deg == pytest.approx(0.5, abs=1e-9) and calm.roll.max_deg == pytest.approx(0.5, abs=1e-9)
    assert calm.pitch.rms_deg == pytest.approx(0.3, abs=1e-9)
    assert calm.heading.rms_deg == pytest.approx(1.2, abs=1e-9)
    assert res.paper_pass
    assert check(res, "calm.rms.roll", "target").passed is False  # 0.5 > 0.4
    assert check(res, "calm.rms.pitch", "target").passed is True  # 0.3 <= 0.5
    assert check(res, "calm.rms.heading", "target").passed is False  # 1.2 > 1.0
    assert not res.target_pass


def test_noisy_estimates_rms_and_consistency():
    rec = synthetic_record(duration_s=1200.0, hard=())
    res = evaluate(noisy_estimates(rec), rec, heading_scale=1.0)
    calm = res.segments["calm"]
    assert calm.roll.rms_deg == pytest.approx(0.2, rel=0.03)
    assert calm.heading.rms_deg == pytest.approx(0.5, rel=0.03)
    for a in ("roll", "pitch", "heading"):
        assert res.consistency[a] == pytest.approx(1.0, rel=0.03)
    # sigmas reported three times too small: inconsistent
    est = noisy_estimates(rec)
    est3 = FakeEstimates(est.time_s, est.roll, est.pitch, est.heading, est.roll_sigma / 3, est.pitch_sigma / 3,
                         est.heading_sigma / 3)
    res3 = evaluate(est3, rec, heading_scale=1.0)
    assert res3.consistency["roll"] == pytest.approx(3.0, rel=0.05)
    assert check(res3, "consistency.roll", "target").passed is False


def test_heading_errors_wrap_around_north():
    rec = synthetic_record(hard=())
    truth = rec.truth
    heading = np.full(len(rec), np.radians(359.9))
    rec = FlightRecord(rec.sensors, truth=TruthData(truth.roll, truth.pitch, heading, truth.segment))
    est = estimates_with(rec)
    est = FakeEstimates(est.time_s, est.roll, est.pitch, np.full(len(rec), np.radians(0.1)) - 2 * np.pi * 3,
                        est.roll_sigma, est.pitch_sigma, est.heading_sigma)
    res = evaluate(est, rec, heading_scale=1.0)
    assert res.segments["calm"].heading.max_deg == pytest.approx(0.2, abs=1e-6)


def test_start_up_is_not_counted():
    rec = synthetic_record(hard=())
    err = np.where(rec.sensors.time_s < 120.0, 20 * deg, 0.1 * deg)
    res = evaluate(estimates_with(rec, roll_err=err), rec, heading_scale=1.0)
    assert res.segments["calm"].roll.max_deg == pytest.approx(0.1, abs=1e-9)
    res0 = evaluate(estimates_with(rec, roll_err=err), rec, skip_s=0.0, heading_scale=1.0)
    assert res0.segments["calm"].roll.max_deg == pytest.approx(20.0, abs=1e-9)
    assert not res0.paper_pass  # 20 deg > 10 deg calm max


def test_missing_estimate_counts_as_unbounded():
    rec = synthetic_record(hard=())
    gap = (rec.sensors.time_s > 200) & (rec.sensors.time_s < 201)
    err = np.where(gap, np.nan, 0.0)
    res = evaluate(estimates_with(rec, roll_err=err), rec, heading_scale=1.0)
    assert math.isinf(res.segments["calm"].roll.max_deg)
    assert res.segments["calm"].missing == gap.sum() > 0
    assert not res.paper_pass
    assert "no estimate" in check(res, "calm.max.roll", "paper").note
    json.dumps(res.to_dict())  # inf as null, still valid JSON


def test_vertical_flight_uses_the_rotation_angle():
    # a loop-like pitch excursion through 85 deg inside the hard segment
    def pitch_deg(t):
        return np.where((t > 305) & (t < 335), 85.0 * np.sin(np.pi * (t - 305) / 30.0), 2.0)

    rec = synthetic_record(pitch_deg=pitch_deg)
    tr = rec.truth
    C_ref = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    # estimate = reference rotated by 1 deg about the body z axis: near vertical, Euler roll
    # and heading errors are large (1/cos(pitch), tan(pitch)) although the attitude is 1 deg off
    C_est = C_ref @ dcm_from_rotvec(np.array([0.0, 0.0, 1.0 * deg]))
    r, p, h = euler_from_dcm(C_est)
    n = len(rec)
    est = FakeEstimates(rec.sensors.time_s, r, p, h, np.full(n, 0.01), np.full(n, 0.01), np.full(n, 0.01))
    res = evaluate(est, rec, heading_scale=1.0)
    hard = res.segments["hard"]
    assert hard.n_vertical > 0
    assert hard.rotation_vertical.max_deg == pytest.approx(1.0, abs=1e-6)
    assert hard.rotation.max_deg == pytest.approx(1.0, abs=1e-6)
    # counted roll/heading stay below 60 deg pitch, where 1 deg of yaw is at most 2 deg of Euler
    assert hard.roll.max_deg < math.tan(math.radians(60.0)) + 1e-3
    assert hard.heading.max_deg < 1.0 / math.cos(math.radians(60.0)) + 1e-3
    res_all = evaluate(est, rec, heading_scale=1.0, vertical_deg=89.9)
    assert res_all.segments["hard"].heading.max_deg > 5.0  # without exclusion, the Euler figures blow up
    assert check(res, "hard.max.rotation_vertical", "target").passed is True


def test_recovery_after_hard_segment():
    rec = synthetic_record(hard=((300.0, 340.0),))
    t = rec.sensors.time_s
    # roll error 4 deg during the hard segment, 3 deg for 25 s after it, then 0.1 deg
    err = np.where((t >= 300) & (t < 340), 4 * deg, np.where((t >= 340) & (t < 365), 3 * deg, 0.1 * deg))
    res = evaluate(estimates_with(rec, roll_err=err), rec, heading_scale=1.0)
    (r,) = res.recoveries
    assert r.hard_end_s == pytest.approx(340.0 - 1 / 30, abs=1e-6)
    assert r.recovery_s == pytest.approx(25.0, abs=0.1)
    assert r.max_roll_deg == pytest.approx(3.0)
    assert check(res, "recovery.max_s", "target").passed is True
    # the minute after is judged there, not in the calm figures
    assert res.segments["calm"].roll.max_deg == pytest.approx(0.1)
    assert res.segments["hard"].roll.max_deg == pytest.approx(4.0)
    # never back inside the calm maxima
    err2 = np.where(t >= 300, 3 * deg, 0.1 * deg)
    res2 = evaluate(estimates_with(rec, roll_err=err2), rec, heading_scale=1.0)
    assert math.isinf(res2.recoveries[0].recovery_s)
    assert check(res2, "recovery.max_s", "target").passed is False
    # 80 s to get back: too slow
    err3 = np.where((t >= 300) & (t < 420), 3 * deg, 0.1 * deg)
    res3 = evaluate(estimates_with(rec, roll_err=err3), rec, heading_scale=1.0)
    assert res3.recoveries[0].recovery_s == pytest.approx(80.0, abs=0.1)
    assert check(res3, "recovery.max_s", "target").passed is False


def test_heading_targets_scale_with_weak_horizontal_field():
    rec = synthetic_record(hard=(), lat_deg=58.4)
    res = evaluate(estimates_with(rec, heading_err=2.7 * deg), rec, heading_scale=1.4)
    c = check(res, "calm.max.heading", "target")
    assert c.limit == pytest.approx(2.5 * 1.4) and c.passed is True
    assert check(res, "calm.max.heading", "paper").limit == 10.0  # the paper's are never scaled


def test_heading_scale_from_igrf():
    from sahrs.igrf import magnetic_elements

    for lat in (58.4, 70.0):
        rec = synthetic_record(hard=(), lat_deg=lat)
        res = evaluate(estimates_with(rec), rec)
        H = float(magnetic_elements(math.radians(lat), math.radians(15.6), 3000.0, 2026.4).H)
        assert res.horizontal_field_nT == pytest.approx(H, rel=1e-6)
        assert res.heading_scale == pytest.approx(max(1.0, 18000.0 / H))
    assert res.heading_scale > 1.4  # 70 deg N: H ~ 11-12000 nT


def test_time_alignment_by_interpolation():
    rec = synthetic_record(hard=())
    t10 = np.arange(0.05, 599.0, 0.1)  # 10 Hz, offset
    tr = rec.truth
    t = rec.sensors.time_s
    ones = np.ones_like(t10)
    est = FakeEstimates(
        t10,
        np.interp(t10, t, tr.roll),
        np.interp(t10, t, tr.pitch),
        np.interp(t10, t, tr.heading),
        0.01 * ones, 0.01 * ones, 0.01 * ones,
    )
    res = evaluate(est, rec, heading_scale=1.0)
    assert res.segments["calm"].roll.max_deg < 0.01
    assert res.segments["calm"].heading.max_deg < 0.01
    with pytest.raises(InputError, match="do not overlap"):
        evaluate(FakeEstimates(t10 + 1e4, est.roll, est.pitch, est.heading, *(3 * [0.01 * ones])), rec)


def test_ins_reference_and_reference_kind():
    rec = synthetic_record(hard=(), ins=True)
    valid = np.ones(len(rec), bool)
    valid[(rec.sensors.time_s > 300) & (rec.sensors.time_s < 310)] = False
    rec = FlightRecord(rec.sensors, ins=InsData(rec.ins.roll, rec.ins.pitch, rec.ins.heading, valid))
    err = np.where(~valid, 30 * deg, 0.1 * deg)  # large errors only where the INS is invalid
    res = evaluate(estimates_with(rec, roll_err=err), rec, heading_scale=1.0)
    assert res.reference_kind == "ins" and res.segment_source == "classified"
    assert res.segments["calm"].roll.max_deg == pytest.approx(0.1)
    with pytest.raises(InputError, match="no truth columns"):
        evaluate(estimates_with(rec), rec, reference_kind="truth")
    bare = FlightRecord(rec.sensors)
    with pytest.raises(InputError, match="neither truth nor INS"):
        evaluate(estimates_with(rec), bare)
    with pytest.raises(InputError, match="nothing to evaluate"):
        evaluate(estimates_with(rec), rec, skip_s=1e5)


def test_result_to_dict_and_table():
    rec = synthetic_record()
    res = evaluate(noisy_estimates(rec), rec, name="synthetic")
    d = json.loads(json.dumps(res.to_dict()))
    assert d["paper_pass"] is True
    assert {r["source"] for r in d["requirements"]} == {"paper", "target"}
    assert d["segments"]["calm"]["roll"]["rms_deg"] == pytest.approx(res.segments["calm"].roll.rms_deg)
    text = res.format_table()
    assert "calm rms roll" in text and "PASS" in text and "after each hard segment" in text


# ----------------------------------------------------------------------- segments
def test_classification_rule():
    t = np.arange(0.0, 300.0, 1 / 30)
    n = len(t)
    bank = np.radians(30.0)
    lf = np.c_[np.zeros(n), np.zeros(n), np.full(n, 1 / math.cos(bank))]  # a sustained 30 deg turn: calm
    gyro = np.c_[np.zeros(n), np.full(n, 0.05 * math.sin(bank)), np.full(n, 0.05 * math.cos(bank))]
    hard = (t >= 100) & (t < 120)
    lf[hard, 2] = 4.0
    # turbulence spike (0.2 s of 2 g) is not a maneuver
    spike = (t >= 200) & (t < 200.2)
    lf[spike, 2] = 2.5
    seg = classify_segments(t, lf, gyro)
    (a, b), = runs(seg == "hard")
    assert t[a] == pytest.approx(98.0, abs=0.6) and t[b - 1] == pytest.approx(122.0, abs=0.6)
    # two pulls 5 s apart are one hard segment; the rates alone also classify
    gyro2 = gyro.copy()
    gyro2[(t >= 130) & (t < 140), 0] = np.radians(90.0)
    seg2 = classify_segments(t, lf, gyro2)
    assert len(runs(seg2 == "hard")) == 1
    # the attitude criterion: inverted flight at 1 g is hard
    roll = np.where((t > 250) & (t < 270), np.pi, 0.0)
    seg3 = classify_segments(t, np.c_[np.zeros(n), np.zeros(n), np.ones(n)], np.zeros((n, 3)), roll=roll)
    assert np.all(seg3[(t > 252) & (t < 268)] == "hard") and np.all(seg3[t < 240] == "calm")
    assert classify_segments(t, lf, gyro, rule=SegmentRule(nz_max_g=5.0))[hard].tolist().count("hard") == 0


def test_unlabelled_record_is_classified():
    rec = synthetic_record(labels=False)
    res = evaluate(estimates_with(rec), rec, heading_scale=1.0)
    assert res.segment_source == "classified"
    assert res.segments["hard"].duration_s == pytest.approx(44.0, abs=1.0)  # 40 s widened by 2 s each side


def test_empty_segment_labels_are_classified():
    rec = synthetic_record(hard=((300.0, 340.0),))
    seg = rec.truth.segment.copy()
    seg[rec.sensors.time_s > 250.0] = ""  # labels missing from 250 s on
    rec = FlightRecord(rec.sensors, truth=TruthData(rec.truth.roll, rec.truth.pitch, rec.truth.heading, seg))
    res = evaluate(estimates_with(rec), rec, heading_scale=1.0)
    assert res.segment_source == "record+classified"
    assert res.segments["hard"].duration_s == pytest.approx(44.0, abs=1.0)


def test_consistency_effective_samples_and_band():
    """sahrs.evaluation.consistency: N_eff of white noise ~ N, of an AR(1) ~ N (1-a)/(1+a);
    the interval covers 99 % of the rms of N_eff independent N(0, 1) samples (Monte Carlo)."""
    from sahrs.evaluation.consistency import consistency_band, effective_samples, rms_band

    rng = np.random.default_rng(7)
    z = rng.standard_normal(20000)
    assert 0.8 * z.size < effective_samples(z) <= 1.25 * z.size
    a = 0.9
    ar = np.empty(20000)
    ar[0] = 0.0
    e = rng.standard_normal(ar.size) * np.sqrt(1 - a * a)
    for i in range(1, ar.size):
        ar[i] = a * ar[i - 1] + e[i]
    assert effective_samples(ar) == pytest.approx(ar.size * (1 - a) / (1 + a), rel=0.25)
    for k in (3, 10, 40):
        lo, hi = rms_band(k)
        r = np.sqrt(np.mean(rng.standard_normal((40000, k)) ** 2, axis=1))
        assert np.mean((r >= lo) & (r <= hi)) == pytest.approx(0.99, abs=0.006), k
    # a constant error of 0.3 sigma is one independent error: inside a wide interval
    b = consistency_band(np.full(5000, 0.3))
    assert b.n_eff == pytest.approx(1.0, abs=0.01) and b.passed and b.lower < 0.3
    # the same kind of errors, 5000 independent ones: a sigma 5x too large fails, 3x passes
    w = consistency_band(0.2 * rng.standard_normal(5000))
    assert w.n_eff > 3000 and not w.passed and (w.lower, w.upper) == (0.25, 2.0)
    assert consistency_band(0.33 * rng.standard_normal(5000)).passed


def test_consistency_check_widened_with_a_note():
    """The requirement row of a short flight carries the widened limits and says why."""
    from conftest import simulated_flight

    from sahrs.estimator import run_batch

    rec = simulated_flight("calm", 3, duration_s=360.0)
    est = run_batch(rec.sensors)
    res = evaluate(est, rec, skip_s=120.0)
    for c in res.checks:
        if c.requirement.figure.startswith("consistency."):
            band = res.consistency_bands[c.requirement.figure.split(".")[1]]
            assert c.limit == max(2.0, band.hi) and c.lower == min(0.25, band.lo)
            assert c.passed == band.passed
            assert ("N_eff" in c.note) == ((c.limit, c.lower) != (2.0, 0.25))
