"""Acceptance of the magnetic detector calibration (issue 5) on simulated flights.

JSBSim calm flights with the ``uncalibrated`` detector preset. The detector
installation (hard iron, scale, misalignment) is one unit per seed (``unit_seed``),
so that a calibration learned on one flight can be used on the next. Flights are
simulated once per module and shared by the tests.

CI budget: the calibration figures use 10 seeds; the next-flight and ground-swing
figures (which need a second 20-minute flight each) use ``N_NEXT`` seeds here. The
full 10-seed run of every figure is ``python scripts/calibration_acceptance.py``
(docs/calibration.md lists its output).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import deg, nT, simulated_flight

pytest.importorskip("jsbsim")

from sahrs.calibration import Calibration, calibrate_inflight, ground_calibrate  # noqa: E402
from sahrs.rotation import wrap_pi  # noqa: E402

pytestmark = pytest.mark.acceptance

SEEDS = tuple(range(10))
N_NEXT = 4
DURATION_S = 1200.0


def _config(seed):
    from sahrs.bench.sensors import SensorConfig

    base = SensorConfig.preset("uncalibrated")
    return dataclasses.replace(base, mag=dataclasses.replace(base.mag, unit_seed=1000 + seed))


@pytest.fixture(scope="module")
def flights():
    out = {}
    for seed in SEEDS:
        rec = simulated_flight("calm", seed, duration_s=DURATION_S, sensors=_config(seed))
        out[seed] = (rec, calibrate_inflight(rec))
    return out


@pytest.fixture(scope="module")
def next_flights():
    return {
        seed: simulated_flight("calm", seed + 500, duration_s=DURATION_S, sensors=_config(seed)) for seed in SEEDS[:N_NEXT]
    }


def _rms(x):
    return float(np.sqrt(np.nanmean(x**2)))


def _heading_rms_deg(record, calibration, start_s=120.0):
    from sahrs.estimator import run_batch

    est = run_batch(record.sensors, calibration)
    m = record.sensors.time_s >= record.sensors.time_s[0] + start_s
    return _rms(wrap_pi(est.heading - record.truth.heading)[m]) / deg


def _reading_figures(rec, res):
    """(raw, calibration error, reading vs true field, white-noise part), nT rms length.

    * calibration error: calibrated minus perfectly calibrated reading (the calibration's
      own error);
    * reading vs true field: calibrated reading minus the true local field (IGRF + crustal
      anomaly) in body axes, the figure the requirement bounds;
    * white-noise part: the perfectly calibrated reading minus the true field, i.e. the
      detector's noise (30 nT per axis): no calibration removes it.
    """
    mag = rec.sensors.mag_b_nT
    ok = np.all(np.isfinite(mag), axis=1)
    true_b = rec.truth.field_b_nT[ok]
    perfect = Calibration(np.array(rec.meta["true_calibration"]), np.eye(12)).apply(mag[ok])
    calib = res.calibration.apply(mag[ok])

    def rms(e):
        return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))

    return rms(mag[ok] - true_b), rms(calib - perfect), rms(calib - true_b), rms(perfect - true_b)


def test_calibrated_reading_within_100_nT_of_true_field(flights):
    """Issue: the calibrated reading within 100 nT rms of the true local field (IGRF +
    crustal anomaly, body axes), from thousands before; asserted literally on every seed.
    Measured: 52-77 nT (calibration's own error 9-55 nT; the detector's white noise,
    52 nT, is the rest). docs/calibration.md section 9 has the table."""
    rows = []
    for seed, (rec, res) in flights.items():
        assert res.stored, (seed, res.reasons)
        before, cal_err, total, noise = _reading_figures(rec, res)
        rows.append((seed, before, cal_err, total, noise))
    print("\nseed  before  calibration-error  reading-vs-true  white-noise (nT)")
    for r in rows:
        print(f"{r[0]:4d} {r[1]:7.0f} {r[2]:10.0f} {r[3]:14.0f} {r[4]:12.0f}")
    for r in rows:
        assert r[1] > 1000 * nT, r
        assert r[2] <= 100 * nT, r
        assert r[3] <= 100 * nT, r


def test_each_parameter_within_three_sigma(flights):
    z = []
    for seed, (rec, res) in flights.items():
        p_true = np.array(rec.meta["true_calibration"])
        sig = np.sqrt(np.diag(res.calibration.covariance))
        z.append((res.calibration.params - p_true) / sig)
    z = np.array(z)
    assert np.all(np.abs(z) <= 3.0), np.abs(z).max(axis=0)
    # honest, not grossly conservative: normalized errors' rms near 1 (with sigmas 3x too
    # large it would be ~0.3)
    assert np.sqrt(np.mean(z**2)) > 0.6, np.sqrt(np.mean(z**2))


def test_next_flight_with_stored_calibration_meets_calm_heading(flights, next_flights):
    """Issue: the next flight, with the stored calibration, meets the calm heading target
    (rms <= 1.0 deg from 120 s), asserted literally. Also asserted: the stored
    calibration costs at most 0.25 deg against the true calibration on the same flight
    (the estimator's own floor). Measured (scripts/calibration_acceptance.py, 10 seeds):
    0.36-0.87 deg with the stored calibration, within 0.04 deg of the true one."""
    rows = []
    for seed, rec2 in next_flights.items():
        stored = flights[seed][1].next_calibration
        assert stored is not None
        h = _heading_rms_deg(rec2, stored)
        truth = Calibration(np.array(rec2.meta["true_calibration"]), stored.covariance)
        h_true = _heading_rms_deg(rec2, truth)
        rows.append((seed, h, h_true))
        assert h <= 1.0, rows[-1]
        assert h <= h_true + 0.25, rows[-1]
    print("\nseed  heading rms with stored calibration / with the true one (deg)")
    for r in rows:
        print(f"{r[0]:4d} {r[1]:6.2f} {r[2]:6.2f}")


def test_estimate_is_independent_of_the_calibration_being_learned(flights, next_flights):
    """The estimator of flight 2 uses flight 1's calibration; learning on flight 2
    (from its INS) changes nothing in flight 2's estimate."""
    from sahrs.data import FlightRecord, InsData
    from sahrs.estimator import run_batch

    seed = SEEDS[0]
    stored = flights[seed][1].calibration
    rec2 = next_flights[seed]
    params_before = stored.params.copy()
    est_a = run_batch(rec2.sensors, stored)
    learning = calibrate_inflight(rec2, stored)  # what flight 2 learns, for flight 3
    bad_ins = InsData(rec2.ins.roll, rec2.ins.pitch, rec2.ins.heading + 0.2, rec2.ins.valid)
    calibrate_inflight(FlightRecord(rec2.sensors, bad_ins, rec2.truth, rec2.meta), stored)
    est_b = run_batch(rec2.sensors, stored)
    np.testing.assert_array_equal(stored.params, params_before)
    np.testing.assert_array_equal(est_a.heading, est_b.heading)
    assert learning.stored and not np.array_equal(learning.calibration.params, stored.params)


def _cli(args):
    from sahrs.cli.main import main

    return main([str(a) for a in args])


def test_bad_flights_refused_and_previous_file_stays(flights, tmp_path, capsys):
    from sahrs.bench import simulate
    from sahrs.bench.faults import apply_faults
    from sahrs.io.calfile import save_calibration
    from sahrs.io.record import write_record

    seed = SEEDS[1]
    rec, res = flights[seed]
    cal = tmp_path / "cal.json"
    save_calibration(cal, res.calibration)
    original = cal.read_bytes()

    short = simulate("calm", seed + 900, duration_s=180.0, sensors=_config(seed))
    half = apply_faults(rec, [{"kind": "ins_invalid", "start_s": t0, "duration_s": 60.0} for t0 in range(30, 1200, 120)])
    stuck = apply_faults(rec, [{"kind": "mag_stuck", "start_s": 400.0, "duration_s": 60.0}])
    cases = {
        "short": (short, "flight too short: 18"),
        "ins_half": (half, "INS invalid 50% of the flight"),
        "stuck": (stuck, "detector fault: reading stuck for 59.9 s"),
    }
    for name, (record, reason) in cases.items():
        path = tmp_path / f"{name}.csv"
        write_record(path, record)
        capsys.readouterr()
        code = _cli(["calibrate", path, "--out", cal])
        out = capsys.readouterr().out
        assert code == 3, (name, out)
        assert "decision: NOT STORED" in out and reason in out, (name, out)
        assert cal.read_bytes() == original, name
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".json" or ".json." in p.name) == ["cal.json"]


def test_ground_calibration_then_first_flight(next_flights):
    """Ground swing, 4 DOF (paper) and 9 DOF (extension), then the first flight."""
    from sahrs.bench import simulate
    from sahrs.calibration import GroundSettings

    rows = []
    for seed, rec2 in next_flights.items():
        swing = simulate("ground-swing", seed, sensors=_config(seed))
        p_true = np.array(swing.meta["true_calibration"])
        row = [seed]
        for dof in (4, 9):
            res = ground_calibrate(swing, GroundSettings(dof=dof))
            assert res.stored, (seed, dof, res.reasons)
            assert res.residuals_after.rms_norm_nT < 0.5 * res.residuals_raw.rms_norm_nT
            sig = np.sqrt(np.diag(res.calibration.covariance))
            assert np.all(np.abs(res.calibration.params - p_true) <= 3.0 * sig), (seed, dof)
            h = _heading_rms_deg(rec2, res.calibration)
            row.append(h)
            assert h <= 3.0, (seed, dof, h)
        rows.append(row)
    print("\nseed  first-flight heading rms after ground calibration, 4 DOF / 9 DOF (deg)")
    for r in rows:
        print(f"{r[0]:4d} {r[1]:6.2f} {r[2]:6.2f}")


def test_maneuvering_flight_accepted_on_field_direction_coverage():
    """A 10-minute hard-maneuvering flight flies only 6 of 12 heading sectors, but its rolls
    and loops turn the field through 10 of 12 azimuth sectors in body axes (what the
    twelve parameters see): stored on that coverage, with a small, honest error."""
    seed = 0
    rec = simulated_flight("hard", seed, duration_s=600.0, sensors=_config(seed))
    res = calibrate_inflight(rec)
    assert res.excitation.heading_sectors < 8 <= res.excitation.field_sectors, res.excitation
    assert res.stored, res.reasons
    mag = rec.sensors.mag_b_nT
    ok = np.all(np.isfinite(mag), axis=1)
    p_true = np.array(rec.meta["true_calibration"])
    err = res.calibration.apply(mag[ok]) - Calibration(p_true, np.eye(12)).apply(mag[ok])
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) <= 50 * nT
    sig = np.sqrt(np.diag(res.calibration.covariance))
    assert np.all(np.abs(res.calibration.params - p_true) <= 3.0 * sig)
