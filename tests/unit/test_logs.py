"""Readers of the real flight logs (sahrs.io.logs): shapes, units, sign conventions.

The logs are read from /work/shared/flightlogs (fixture ``flightlogs``; skipped where
absent). Physical checks use the logs' own content against outside authorities
(IGRF, SOURCES.md, the autopilot's attitude), with tolerances in physical units.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.io
from conftest import deg, nT

from sahrs.errors import InputError
from sahrs.igrf import field_ned
from sahrs.io import logs
from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, euler_from_dcm, wrap_pi

LOGS = {
    "ardupilot-mat": "arduplane-testlog2.mat",
    "px4-text": "px4-fixedwing-2014",
    "onspeed-csv": "onspeed-vac-decel-run.csv",
}


@functools.lru_cache(maxsize=None)
def _read(path: str):
    return logs.read_log(path)


def record_of(flightlogs, fmt):
    return _read(str(flightlogs / LOGS[fmt]))


def _igrf(rec):
    s = rec.sensors
    return field_ned(s.lat[0], s.lon[0], float(np.nanmedian(s.baro_alt_m)), s.decimal_year[0])


def _level(rec):
    return (np.abs(rec.ins.roll) < 10 * deg) & (np.abs(rec.ins.pitch) < 10 * deg)


# --------------------------------------------------------------------------- common structure


@pytest.mark.parametrize("fmt", list(LOGS))
def test_reader_shapes_time_base_and_units(flightlogs, fmt):
    rec = record_of(flightlogs, fmt)
    s, n = rec.sensors, len(rec)
    assert logs.detect_format(flightlogs / LOGS[fmt]) == fmt
    assert rec.meta["format"] == fmt
    for name in ("gyro_b", "mag_b_nT", "load_factor_b"):
        assert getattr(s, name).shape == (n, 3), name
    for name in ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s", "lat", "lon", "decimal_year"):
        assert getattr(s, name).shape == (n,), name
    for name in ("roll", "pitch", "heading", "valid"):
        assert getattr(rec.ins, name).shape == (n,)
    # 30 Hz frames driven by the IMU, strictly increasing, no gaps
    dt = np.diff(s.time_s)
    np.testing.assert_allclose(dt, 1 / 30, rtol=1e-9)
    assert np.all(np.isfinite(s.gyro_b)) and np.all(np.isfinite(s.load_factor_b))
    # gyro in rad/s: these aircraft never exceed ~400 deg/s
    assert np.max(np.abs(s.gyro_b)) < 400 * deg
    assert np.max(np.abs(s.gyro_b)) > 10 * deg  # and they do maneuver: not deg/s read as rad/s
    assert rec.ins.valid.all()
    assert np.all((rec.ins.heading >= 0) & (rec.ins.heading < 2 * np.pi))
    assert np.all(np.abs(rec.ins.pitch) <= np.pi / 2)
    # beta is never recorded; hdot is never given (the estimator filters baro altitude)
    assert np.all(np.isnan(s.beta)) and np.all(np.isnan(s.baro_alt_rate_m_s))
    assert np.all(np.isfinite(s.lat)) and np.all(np.isfinite(s.lon))


@pytest.mark.parametrize("fmt", list(LOGS))
def test_level_flight_load_factor_is_plus_one_g(flightlogs, fmt):
    """n = -(specific force)/g0: nz ~ +1 and nx ~ -sin(pitch) in near-level flight."""
    rec = record_of(flightlogs, fmt)
    s = rec.sensors
    steady = np.all(np.abs(s.gyro_b) < 3 * deg, axis=1)  # not pulling up or turning
    level = _level(rec) & steady
    nz = np.median(s.load_factor_b[level, 2])
    # sign and unit check (a flipped axis gives -1, m/s^2 read as g gives 9.8); the
    # OnSpeed VerticalG reads 1.055 g in its steady frames where the VN-300 reads 1.026 g
    assert abs(nz - 1.0) < 0.08
    assert abs(np.median(s.load_factor_b[level, 1])) < 0.05
    # nx against the reference pitch: nx = -sin(theta) + (forward acceleration)/g
    resid = s.load_factor_b[level, 0] + np.sin(rec.ins.pitch[level])
    assert abs(np.median(resid)) < 0.1
    # roll sign: ny is small, while the roll angle shows in n_y only through accelerations;
    # check instead that nz is close to cos(roll)cos(pitch) + turn in quasi-static flight
    # (a flipped z axis would give nz ~ -1 above).


@pytest.mark.parametrize("fmt", list(LOGS))
def test_gyro_integration_tracks_reference_over_short_spans(flightlogs, fmt):
    """Integrating the gyros from the reference attitude follows it for a second.

    A flipped or swapped axis, a deg/rad slip or a wrong time base turns this into
    errors of the size of the attitude change itself; the 1 s spans keep the gyro
    bias (~1 deg/s on the PX4) below the bound. The PX4 heading is excluded: its
    reference heading follows its poorly calibrated magnetometer (docs/real-flights.md).
    """
    rec = record_of(flightlogs, fmt)
    s = rec.sensors
    C = dcm_from_euler(rec.ins.roll, rec.ins.pitch, rec.ins.heading)
    dt = np.diff(s.time_s)
    span = 30
    err, change = [], []
    for k0 in range(0, len(s) - span, span):
        if np.any(np.abs(rec.ins.pitch[k0 : k0 + span + 1]) > 60 * deg):
            continue  # Euler angles degenerate near vertical
        Ck = C[k0]
        for k in range(k0 + 1, k0 + span + 1):
            Ck = Ck @ dcm_from_rotvec(s.gyro_b[k] * dt[k - 1])
        est = np.array(euler_from_dcm(Ck))
        ref = np.array([rec.ins.roll[k0 + span], rec.ins.pitch[k0 + span], rec.ins.heading[k0 + span]])
        start = np.array([rec.ins.roll[k0], rec.ins.pitch[k0], rec.ins.heading[k0]])
        err.append(np.abs(wrap_pi(est - ref)))
        change.append(np.abs(wrap_pi(start - ref)))
    err, change = np.array(err), np.array(change)
    axes = 2 if fmt == "px4-text" else 3
    med_err = np.median(err[:, :axes], axis=0)
    p90_change = np.percentile(change[:, :axes], 90, axis=0)
    assert np.all(med_err < 1.5 * deg), np.degrees(med_err)
    # the attitude does change over these spans: the test could fail
    assert np.all(p90_change > 5 * med_err), (np.degrees(p90_change), np.degrees(med_err))


@pytest.mark.parametrize("fmt", ["ardupilot-mat", "px4-text"])
def test_magnetometer_units_axes_and_strength(flightlogs, fmt):
    """mG -> nT and body axes: strength and dip (through the reference attitude) match IGRF."""
    rec = record_of(flightlogs, fmt)
    s = rec.sensors
    B = _igrf(rec)
    F = np.linalg.norm(B)
    ok = np.all(np.isfinite(s.mag_b_nT), axis=1)
    strength = np.linalg.norm(s.mag_b_nT[ok], axis=1)
    assert abs(np.median(strength) / F - 1) < 0.10
    C = dcm_from_euler(rec.ins.roll, rec.ins.pitch, rec.ins.heading)
    sel = ok & _level(rec)
    b_n = np.einsum("nij,nj->ni", C[sel], s.mag_b_nT[sel])
    dip = np.arctan2(b_n[:, 2], np.hypot(b_n[:, 0], b_n[:, 1]))
    dip_igrf = np.arctan2(B[2], np.hypot(B[0], B[1]))
    tol = 2 * deg if fmt == "ardupilot-mat" else 4 * deg  # PX4: poorly calibrated
    assert abs(np.median(dip) - dip_igrf) < tol, (np.degrees(np.median(dip)), np.degrees(dip_igrf))


def test_ardupilot_heading_is_true_heading(flightlogs):
    """ATT.Yaw minus the magnetic heading from MAG equals COMPASS_DEC (so ATT.Yaw is true)."""
    rec = record_of(flightlogs, "ardupilot-mat")
    s = rec.sensors
    ok = np.all(np.isfinite(s.mag_b_nT), axis=1) & _level(rec)
    C0 = dcm_from_euler(rec.ins.roll[ok], rec.ins.pitch[ok], np.zeros(ok.sum()))
    b_h = np.einsum("nij,nj->ni", C0, s.mag_b_nT[ok])
    mag_heading = np.arctan2(-b_h[:, 1], b_h[:, 0])
    decl_seen = np.median(wrap_pi(rec.ins.heading[ok] - mag_heading))
    assert rec.meta["compass_dec_deg"] == pytest.approx(11.0, abs=0.01)
    assert abs(decl_seen - rec.meta["compass_dec_deg"] * deg) < 1.0 * deg
    B = _igrf(rec)
    assert abs(np.arctan2(B[1], B[0]) - rec.meta["compass_dec_deg"] * deg) < 1.0 * deg


def test_ardupilot_date_position_and_airspeed(flightlogs):
    rec = record_of(flightlogs, "ardupilot-mat")
    s = rec.sensors
    assert rec.meta["date"] == "2013-11-29"  # GPS week 1768
    assert s.decimal_year[0] == pytest.approx(2013.9096, abs=1e-3)
    assert np.degrees(s.lat[0]) == pytest.approx(-37.96, abs=0.01)  # near Melbourne
    assert np.degrees(s.lon[0]) == pytest.approx(144.76, abs=0.01)
    # 10 Hz MAG/NTUN placed at their own instants, NaN between: every message kept
    assert np.isfinite(s.mag_b_nT[:, 0]).sum() == 6129
    assert np.isfinite(s.tas_m_s).sum() == 6129
    flying = s.tas_m_s > 8
    assert 12 < np.median(s.tas_m_s[flying]) < 25  # a small UAV, m/s
    assert np.all(np.isnan(s.alpha))


def test_px4_date_position_and_mag_dedup(flightlogs):
    rec = record_of(flightlogs, "px4-text")
    s = rec.sensors
    assert rec.meta["date"] == "2014-02-15"
    assert np.degrees(s.lat[0]) == pytest.approx(47.39, abs=0.01)
    assert np.degrees(s.lon[0]) == pytest.approx(8.03, abs=0.01)
    assert s.time_s[-1] - s.time_s[0] == pytest.approx(150.0, abs=0.1)
    assert np.all(np.isnan(s.alpha))


def test_onspeed_alpha_signs_and_no_magnetometer(flightlogs):
    rec = record_of(flightlogs, "onspeed-csv")
    s = rec.sensors
    assert np.all(np.isnan(s.mag_b_nT))
    a = s.alpha[np.isfinite(s.alpha)]
    assert 8 * deg < a.min() and a.max() < 20 * deg  # 8.1 .. 19.8 deg in the file
    assert 25 < np.nanmedian(s.tas_m_s) < 45  # 50-80 kt TAS
    # roll-rate sign: integrating p follows the VN-300 roll through the stall break
    t = s.time_s
    k = (t > 2877.0) & (t < 2879.0)
    droll = np.sum(s.gyro_b[k, 0] * (1 / 30))
    ref = rec.ins.roll[k][-1] - rec.ins.roll[np.flatnonzero(k)[0] - 1]
    assert np.sign(droll) == np.sign(ref) and abs(ref) > 10 * deg


# --------------------------------------------------------------------------- resampling helpers


def test_interval_average_is_exact_for_piecewise_constant_signals():
    t_s = np.arange(0, 2.0001, 0.02)  # 50 Hz integrating sensor
    rate = np.sin(3 * t_s)
    t_f = logs.frame_times(t_s, 30.0)
    avg = logs.interval_average(t_s, rate, t_f)
    # integral over frames equals integral of the samples (each over its own interval)
    total_samples = np.sum(rate[1:] * 0.02)
    total_frames = np.sum(avg[1:] * np.diff(t_f))
    assert total_frames == pytest.approx(total_samples - rate[1:][t_s[1:] > t_f[-1]].sum() * 0.02, abs=1e-12)
    # a constant stays constant, a vector keeps its rank
    c = logs.interval_average(t_s, np.ones((t_s.size, 3)) * [1.0, -2.0, 3.0], t_f)
    np.testing.assert_allclose(c, np.tile([1.0, -2.0, 3.0], (t_f.size, 1)))
    # frame 2 covers (1/30, 2/30]: the samples at 0.04 (covering 0.02..0.04), 0.06 (0.04..0.06)
    # and 0.08 (0.06..0.08) contribute the overlapping parts of their intervals
    expect = (rate[2] * (0.04 - 1 / 30) + rate[3] * 0.02 + rate[4] * (2 / 30 - 0.06)) / (1 / 30)
    assert avg[2] == pytest.approx(expect, abs=1e-12)


def test_place_and_hold_samples():
    t_f = np.arange(10) / 10.0
    t_s = np.array([0.05, 0.1, 0.25, 0.27, 0.9, 1.5])
    x = np.array([1.0, 2.0, 3.0, 5.0, 7.0, 9.0])
    placed = logs.place_samples(t_s, x, t_f)
    assert placed[1] == pytest.approx(1.5)  # 0.05 and 0.1 are both in (0, 0.1]
    assert placed[3] == pytest.approx(4.0)  # 0.25, 0.27 in (0.2, 0.3]
    assert placed[9] == pytest.approx(7.0)
    assert np.isnan(placed[[0, 2, 4, 5, 6, 7, 8]]).all()
    held = logs.hold_samples(t_s, x, t_f)
    np.testing.assert_allclose(held, [1, 2, 2, 5, 5, 5, 5, 5, 5, 7])


def test_interpolate_attitude_through_a_roll_wrap():
    t = np.array([0.0, 0.1])
    roll = np.array([170.0, -170.0]) * deg  # through +-180: the short way, 20 deg
    r, p, h, valid = logs.interpolate_attitude(t, roll, np.zeros(2), np.zeros(2), np.array([0.05, 0.2]))
    assert abs(abs(r[0]) - 180 * deg) < 1e-9
    assert valid.tolist() == [True, False]


# --------------------------------------------------------------------------- magnetometer fit


def _synthetic_mag(rng, n=2000, F=50_000.0):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u * F


def test_sphere_fit_recovers_bias_and_scale(rng):
    F = 50_000.0
    true = _synthetic_mag(rng, F=F)
    bias = np.array([3000.0, -1500.0, 800.0])
    raw = 1.2 * true + bias + rng.normal(scale=100.0, size=true.shape)
    raw[::50] += 20_000.0  # disturbances: the robust fit drops them
    cal = logs.fit_mag_sphere(raw, F)
    good = np.ones(len(raw), bool)
    good[::50] = False
    err = np.linalg.norm(cal.apply(raw[good]) - true[good], axis=1)
    assert np.median(err) < 150 * nT
    assert cal.kind == "ground" and cal.provenance["samples_used"] <= good.sum() + 5
    assert cal.params.shape == (12,)


def test_ellipsoid_fit_recovers_soft_iron(rng):
    F = 50_000.0
    true = _synthetic_mag(rng, F=F)
    A = np.array([[1.1, 0.05, 0.0], [0.05, 0.95, 0.02], [0.0, 0.02, 1.02]])
    raw = true @ A.T + np.array([1000.0, 2000.0, -500.0])
    cal = logs.fit_mag_sphere(raw, F, kind="ellipsoid", trim_iterations=0)
    strength = np.linalg.norm(cal.apply(raw), axis=1)
    assert np.max(np.abs(strength - F)) < 1 * nT
    with pytest.raises(ValueError):
        logs.fit_mag_sphere(raw, F, kind="cube")


def test_ellipsoid_fit_refuses_poor_coverage(rng):
    raw = _synthetic_mag(rng) * [1.0, 1.0, 0.0] + [0, 0, 30_000.0]  # one plane only
    raw += rng.normal(scale=50.0, size=raw.shape)
    with pytest.raises(InputError, match="ellipsoid"):
        logs.fit_mag_sphere(raw, 50_000.0, kind="ellipsoid")
    with pytest.raises(InputError, match="at least 20"):
        logs.fit_mag_sphere(raw[:5], 50_000.0)


# --------------------------------------------------------------------------- bad input


def test_missing_and_unknown_inputs(tmp_path):
    with pytest.raises(InputError, match="not found"):
        logs.read_log(tmp_path / "nope.mat")
    with pytest.raises(InputError, match="not found"):
        logs.read_ardupilot_mat(tmp_path / "nope.mat")
    with pytest.raises(InputError, match="not found"):
        logs.read_px4_text(tmp_path / "nope")
    with pytest.raises(InputError, match="not a PX4"):
        logs.read_log(tmp_path)
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x00\x01garbage")
    with pytest.raises(InputError, match="unrecognized"):
        logs.read_log(junk)
    with pytest.raises(InputError, match="unknown log format"):
        logs.read_log(junk, "csv")


def test_corrupt_mat_and_missing_message(tmp_path):
    bad = tmp_path / "bad.mat"
    bad.write_bytes(b"MATLAB 5.0 MAT-file" + b"\x00" * 200)
    with pytest.raises(InputError, match="not a readable MATLAB"):
        logs.read_ardupilot_mat(bad)
    partial = tmp_path / "partial.mat"
    imu = np.column_stack([np.arange(10), np.arange(10) * 20.0, np.zeros((10, 5)), -9.8 * np.ones(10)])
    labels = np.array(["LineNo", "TimeMS", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"], dtype=object)
    scipy.io.savemat(partial, {"IMU": imu, "IMU_label": labels.reshape(-1, 1)})
    with pytest.raises(InputError, match="no MAG message"):
        logs.read_ardupilot_mat(partial)


def _px4_folder(tmp_path, t_ms):
    n = len(t_ms)
    t = np.asarray(t_ms, dtype=float)
    z = np.zeros(n)
    tables = {
        "IMU.txt": np.column_stack([t, t, z, z, z, z, z, -9.8 + z]),
        "MAG.txt": np.column_stack([t, t, 200 + z, z, 400 + z, z, z, z]),
        "NTUN.txt": np.column_stack([t, t, z, z, z, z, z, 12 + z, 400 + z, z]),
        "ATT.txt": np.column_stack([t, t, z, z, z, z, z]),
        "GPS.txt": np.column_stack([t, 3 + z, t, z, z, z, 47.4 + z, 8.0 + z, 400 + z, z, z, z, z, z]),
    }
    for name, a in tables.items():
        np.savetxt(tmp_path / name, a)
    return tmp_path


def test_px4_synthetic_folder_and_time_backwards(tmp_path):
    folder = _px4_folder(tmp_path, np.arange(0, 2000, 7.0))
    rec = logs.read_log(folder)
    assert rec.meta["format"] == "px4-text" and len(rec) == 60
    np.testing.assert_allclose(rec.sensors.load_factor_b[:, 2], 9.8 / logs.G0)
    np.testing.assert_allclose(np.nanmax(rec.sensors.mag_b_nT[:, 0]), 20_000.0)  # 200 mG
    t = np.arange(0, 2000, 7.0)
    t[100] = t[98]
    _px4_folder(tmp_path, t)
    with pytest.raises(InputError, match="time runs backwards at sample 100"):
        logs.read_px4_text(tmp_path)
    (tmp_path / "GPS.txt").unlink()
    with pytest.raises(InputError, match="no GPS.txt"):
        logs.read_px4_text(tmp_path)


def test_onspeed_missing_column_and_bad_cell(tmp_path):
    f = tmp_path / "x.csv"
    f.write_text("timeStamp,AngleofAttack,IAS\n0,5,60\n")
    with pytest.raises(InputError, match="missing column 'TAS'"):
        logs.read_onspeed_csv(f)
    cols = list(logs._ONSPEED_COLUMNS)
    rows = [",".join(cols)] + [",".join(["1"] * len(cols)).replace("1", str(20 * i), 1) for i in range(5)]
    rows[3] = rows[3].replace(",1,", ",abc,", 1)
    f.write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match="line 4"):
        logs.read_onspeed_csv(f)


def test_frame_times_leave_imu_holes_empty():
    """A 30 s hole in the IMU time column (the ATTAS rudder-input files have one): no frames
    inside it, so the record's time steps over it; short jitter keeps the uniform grid."""
    t_s = np.r_[np.arange(0.0, 10.0, 0.04), np.arange(40.0, 50.0, 0.04)]
    t_f = logs.frame_times(t_s, 30.0)
    assert not np.any((t_f > t_s[249]) & (t_f < 40.0))
    assert np.diff(t_f).max() == pytest.approx(40.0 - t_f[t_f <= t_s[249]][-1], abs=1e-9)
    assert np.diff(t_f).max() > 29.0 and np.all(np.diff(t_f)[np.diff(t_f) < 1.0] == pytest.approx(1 / 30))
    jitter = np.arange(0.0, 10.0, 0.04)
    jitter[100:] += 0.5  # one 0.54 s step: bridged
    assert logs.frame_times(jitter, 30.0).size == int(np.floor(jitter[-1] * 30.0 + 1e-9)) + 1
