"""``sahrs replay``: real logs end to end through the estimator, and bad input.

Bounds on the errors are the measured figures of docs/real-flights.md with a margin,
justified there: they are not the estimator's simulated targets (the reference is the
autopilot's own estimate, and these are UAV sensors).
"""

from __future__ import annotations

import dataclasses
import functools
import json

import numpy as np
import pytest

from sahrs.cli.main import main
from sahrs.errors import InputError
from sahrs.io import logs

LOGS = {
    "ardupilot-mat": "arduplane-testlog2.mat",
    "px4-text": "px4-fixedwing-2014",
    "onspeed-csv": "onspeed-vac-decel-run.csv",
}


def _estimator():
    import sahrs.estimator as est

    if not hasattr(est, "run_batch"):
        pytest.skip("sahrs.estimator.run_batch not available yet")
    return est


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------- bad input


def test_missing_log_is_one_line_exit_2(capsys, tmp_path):
    code, out, err = run_cli(capsys, "replay", str(tmp_path / "missing.mat"))
    assert code == 2
    assert err.startswith("sahrs: error: log not found") and err.count("\n") == 1
    assert "Traceback" not in err


def test_wrong_format_is_one_line_exit_2(capsys, flightlogs):
    code, _, err = run_cli(capsys, "replay", str(flightlogs / LOGS["ardupilot-mat"]), "--format", "px4-text")
    assert code == 2 and "not a folder" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", str(flightlogs / LOGS["px4-text"]), "--format", "onspeed-csv")
    assert code == 2 and "is a folder" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", str(flightlogs / LOGS["ardupilot-mat"]), "--format", "onspeed-csv")
    assert code == 2 and "not a text csv" in err and err.count("\n") == 1


def test_unrecognized_file_and_bad_options(capsys, tmp_path, flightlogs):
    junk = tmp_path / "junk.csv"
    junk.write_text("a,b\n1,2\n")
    code, _, err = run_cli(capsys, "replay", str(junk))
    assert code == 2 and "unrecognized log format" in err and err.count("\n") == 1
    log = str(flightlogs / LOGS["onspeed-csv"])
    code, _, err = run_cli(capsys, "replay", log, "--max-pitch-deg", "120")
    assert code == 2 and "--max-pitch-deg" in err
    code, _, err = run_cli(capsys, "replay", log, "--out", str(tmp_path / "no" / "such" / "est.csv"))
    assert code == 2 and "output folder does not exist" in err
    assert not (tmp_path / "no").exists()
    with pytest.raises(SystemExit) as exc:
        main(["replay", log, "--format", "matlab"])
    assert exc.value.code == 2


# --------------------------------------------------------------------------- end to end

# The substitutes that let the estimator form the air-data pitch and load-factor roll on
# these logs (docs/real-flights.md, "Replay configurations"): beta = 0, alpha = 0 where
# not recorded, air data valid above 8 m/s (UAV envelope), latest air data every frame
# (optional since the blocks count samples against the air-data rate: tested without).
SUBSTITUTES = dict(assume_beta_zero=True, assume_alpha_zero=True)


@functools.lru_cache(maxsize=None)
def _replay(path: str, substitutes: bool = False, mag_fit: str = "sphere", start_s: float = 0.0, hold: bool = True):
    from sahrs.evaluation.profiles import PROFILES, profile_settings
    from sahrs.evaluation.replay import replay

    profile, settings = PROFILES["fighter"], None
    if substitutes:
        profile = dataclasses.replace(profile, hold_air_data=hold, **SUBSTITUTES)
        settings = profile_settings(profile).replace(tas_min_m_s=8.0)
    return replay(logs.read_log(path), mag_fit=mag_fit, start_s=start_s, profile=profile, settings=settings)


@pytest.mark.parametrize("fmt", list(LOGS))
def test_replay_as_recorded_forms_no_air_data_measurement_without_alpha_beta(flightlogs, fmt):
    """Faithful replay: no alpha or no beta -> no air-data pitch or load-factor roll is used."""
    est = _estimator()
    res = _replay(str(flightlogs / LOGS[fmt]))
    assert res.frames == len(res.estimates.time_s) == len(res.record)
    assert set(res.usage) == set(est.MEASUREMENTS)
    for group in ("pitch", "roll"):
        assert res.usage[group].get("used", 0) == 0
        assert sum(res.usage[group].values()) == res.frames
    assert any("cannot be formed" in n for n in res.notes)
    # never a counted frame without an estimate
    assert np.all(np.isfinite(res.error_series[res.counted]))


def test_replay_arduplane_with_substitutes(flightlogs):
    """ArduPlane, 320 s of flight with aerobatics, sphere-fitted magnetometer.

    Measured (docs/real-flights.md, estimator of 2026-12-12): rms roll 6.7, pitch 4.7,
    heading 19.3 deg; p95 14.7 / 11.0. Bounds ~1.5x (p95 ~1.2x): the reference is ArduPilot's DCM (a few deg), alpha = 0 biases the air-data
    pitch by the real alpha (several deg in pull-ups), and at the dip of -69 deg every
    degree of tilt error moves the magnetic heading by up to tan(69) = 2.6 deg.
    """
    _estimator()
    res = _replay(str(flightlogs / LOGS["ardupilot-mat"]), True)
    e = res.errors
    assert res.counted.sum() > 17000  # counted from the initialization at 20 s (17,728 measured)
    assert e["roll"].rms_deg < 10 and e["pitch"].rms_deg < 8 and e["heading"].rms_deg < 30
    assert e["roll"].p95_deg < 18 and e["pitch"].p95_deg < 16
    # all three measurement groups were used
    for group in ("mag", "pitch", "roll"):
        assert res.usage[group].get("used", 0) > 1000
    # a gross failure would show: errors of the size of the attitude itself
    ref_rms = np.sqrt(np.mean(res.record.ins.roll[res.counted] ** 2)) / (np.pi / 180)
    assert ref_rms > 4 * e["roll"].rms_deg


def test_replay_arduplane_air_data_at_its_own_instants(flightlogs):
    """ArduPlane without --hold-air-data: its 10 Hz air data now form averaging blocks (they
    count samples against the sensor's own rate), so the estimator aligns (measured at
    30 s) and uses the pitch and roll blocks (1,453 / 837 frames used). Measured rms roll
    8.3, pitch 6.5, heading 26.8 deg: a little worse than held, where each sample enters
    a block three times (smaller spread term, more weight on the air data). Bounds ~1.5x.
    """
    _estimator()
    res = _replay(str(flightlogs / LOGS["ardupilot-mat"]), True, hold=False)
    e = res.errors
    assert res.estimates.aligned.sum() > 17000
    assert any(n.startswith("roll/pitch aligned and heading known") for n in res.notes)
    assert res.usage["pitch"].get("used", 0) > 1000 and res.usage["roll"].get("used", 0) > 500
    assert e["roll"].rms_deg < 12.5 and e["pitch"].rms_deg < 10 and e["heading"].rms_deg < 40


def test_replay_onspeed_with_substitutes(flightlogs):
    """OnSpeed stall run: measured alpha, beta = 0, no magnetometer; VN-300 reference.

    Measured: rms roll 2.8, pitch 3.5 deg (max 7.6 / 9.4 deg at the stall break, where the
    coordinated-flight and constant-alpha assumptions fail). Heading unknown: the
    estimator aligns roll and pitch (at 4 s) and reports heading_sigma = inf.
    """
    _estimator()
    res = _replay(str(flightlogs / LOGS["onspeed-csv"]), True)
    e = res.errors
    assert e["heading"] is None and any("not observable" in n for n in res.notes)
    assert np.all(np.isinf(res.estimates.heading_sigma[np.isfinite(res.estimates.roll)]))
    assert any("roll/pitch aligned from" in n and "heading unknown" in n for n in res.notes)
    assert res.usage["pitch"].get("used", 0) > 500 and res.usage["roll"].get("used", 0) > 300
    assert res.counted.sum() > 800
    assert e["roll"].rms_deg < 4 and e["pitch"].rms_deg < 6
    assert e["roll"].max_deg < 12 and e["pitch"].max_deg < 16


def test_replay_px4_with_substitutes_runs_and_reports(flightlogs):
    """PX4: poorly calibrated, launch-disturbed magnetometer (robustness case).

    The replay completes, estimates stay finite after initialization and the
    disturbance test rejects magnetic samples. The accuracy is checked separately.
    """
    _estimator()
    res = _replay(str(flightlogs / LOGS["px4-text"]), True)
    est = res.estimates
    started = np.isfinite(est.roll)
    assert started.sum() > 3000
    assert np.all(np.isfinite(np.asarray(est.heading)[started]))
    assert res.usage["mag"].get("disturbance", 0) > 0


def test_replay_px4_accuracy(flightlogs):
    """PX4 from the log start (initialization during the magnetically disturbed launch).

    Measured (estimator of 2026-12-12): rms roll 6.4, pitch 8.3, heading 17.2 deg. The
    launch no longer corrupts the start (the pre-alignment, the disturbance test and the
    re-opening gates recover within seconds); bounds ~1.3x. The pitch carries the real
    angle of attack (alpha = 0 substituted), the heading the reference's own drift.
    """
    _estimator()
    res = _replay(str(flightlogs / LOGS["px4-text"]), True)
    e = res.errors
    assert e["roll"].rms_deg < 8.5 and e["pitch"].rms_deg < 11 and e["heading"].rms_deg < 23


def test_replay_px4_in_flight_start_after_the_launch(flightlogs):
    """PX4 with the estimator switched on at 40 s, after the magnetically disturbed launch.

    alpha = 0 puts the real angle of attack into the pitch, and the reference's own heading
    drifts by several deg/s from its gyros (docs/real-flights.md has the figures); bounds
    ~1.5x. The raw magnetometer (no sphere fit) is worse: the fit is what makes the magnetic
    vector usable here.
    """
    _estimator()
    res = _replay(str(flightlogs / LOGS["px4-text"]), True, "sphere", 40.0)
    e = res.errors
    # counted from the initialization (25.5 s after the switch-on: the 4 s pre-alignment
    # needs a steady window with magnetic samples first); 2,537 frames measured
    assert res.counted.sum() > 2400
    assert e["roll"].rms_deg < 7 and e["pitch"].rms_deg < 11 and e["heading"].rms_deg < 21
    assert res.usage["mag"]["used"] > 1700
    raw = _replay(str(flightlogs / LOGS["px4-text"]), True, "none", 40.0)
    # the raw detector gives clearly larger roll and heading errors
    assert raw.errors["roll"].rms_deg > 1.2 * e["roll"].rms_deg
    assert raw.errors["heading"].rms_deg > 1.1 * e["heading"].rms_deg
    with pytest.raises(InputError, match="beyond the end"):
        _replay(str(flightlogs / LOGS["px4-text"]), True, "sphere", 400.0)


def test_cli_errors_after_reading(capsys, flightlogs, tmp_path):
    """User errors found after the log is read: still one line, exit 2, no output file."""
    _estimator()
    px4 = str(flightlogs / LOGS["px4-text"])
    out = tmp_path / "est.csv"
    code, _, err = run_cli(capsys, "replay", px4, "--mag-fit", "ellipsoid", "--out", str(out))
    assert code == 2 and "ill-conditioned" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", px4, "--start-s", "1000", "--out", str(out))
    assert code == 2 and "beyond the end of the log" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", px4, "--tas-min-m-s", "-1")
    assert code == 2 and "--tas-min-m-s" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_deprecated_substitution_keywords_fold_into_the_profile(flightlogs):
    """The former replay() keywords still work, with a DeprecationWarning, and give the same
    estimates as the substitutions put in the profile and the air-data bound in the settings."""
    _estimator()
    from sahrs.evaluation.replay import replay

    record = logs.read_log(flightlogs / LOGS["onspeed-csv"])
    with pytest.warns(DeprecationWarning, match="replay"):
        old = replay(record, profile="fighter", assume_beta_zero=True, tas_min_m_s=8.0, hold_air_data=True)
    new = _replay(str(flightlogs / LOGS["onspeed-csv"]), substitutes=True)
    assert "air data valid above 8 m/s (Settings.tas_min_m_s overridden)" in old.notes
    # the OnSpeed log records alpha, so the profile's alpha = 0 substitutes nothing there
    for name in ("roll", "pitch", "heading", "roll_sigma"):
        np.testing.assert_array_equal(getattr(old.estimates, name), getattr(new.estimates, name))
    with pytest.raises(TypeError, match="hold_airdata"):
        replay(record, profile="fighter", hold_airdata=True)
    with pytest.warns(DeprecationWarning), pytest.raises(InputError, match="--tas-min-m-s"):
        replay(record, profile="fighter", tas_min_m_s=-1.0)


def test_cli_outputs_and_json(capsys, tmp_path, flightlogs):
    _estimator()
    from sahrs.io.estimates import read_estimates
    from sahrs.io.record import read_record

    log = str(flightlogs / LOGS["onspeed-csv"])
    est_path, rec_path, png = tmp_path / "est.csv", tmp_path / "flight.csv", tmp_path / "replay.png"
    code, out, err = run_cli(
        capsys, "replay", log, "--profile", "fighter", "--assume-beta-zero", "--tas-min-m-s", "8", "--hold-air-data",
        "--out", str(est_path), "--record-out", str(rec_path), "--json", "--plot", str(png),
    )  # fmt: skip
    assert code == 0, err
    d = json.loads(out)
    assert d["format"] == "onspeed-csv" and d["errors_deg"]["heading"] is None
    assert d["errors_deg"]["roll"]["rms_deg"] < 4
    est = read_estimates(est_path)
    assert len(est.time_s) == d["frames"]
    rec = read_record(rec_path)
    assert len(rec) == d["frames"] and rec.ins is not None
    # the record holds the log as recorded: measured alpha, no substituted beta
    assert np.all(rec.sensors.alpha[np.isfinite(rec.sensors.alpha)] > 0)
    assert np.all(np.isnan(rec.sensors.beta))
    assert png.stat().st_size > 10_000
    # the table form names the three axes and the measurement groups
    code, out, _ = run_cli(capsys, "replay", log, "--assume-beta-zero", "--tas-min-m-s", "8")
    assert code == 0 and "roll" in out and "heading" in out and "measurements" in out


# --------------------------------------------------------------------------- profiles chosen from the data

REPO_MAPS = __import__("pathlib").Path(__file__).resolve().parents[2] / "docs" / "maps"


@functools.lru_cache(maxsize=None)
def _replay_default(path: str, colmap: str | None = None):
    from sahrs.evaluation.replay import replay

    return replay(logs.read_log(path, column_map=colmap))


def _no_nan_after_init(res):
    est = res.estimates
    first = int(np.argmax(np.isfinite(est.roll)))
    for name in ("roll", "pitch", "heading"):
        assert np.all(np.isfinite(np.asarray(getattr(est, name))[first:])), name


def test_default_replay_arduplane_small_uav_profile(flightlogs):
    """No options: the small-UAV profile, chosen from the airspeed; the issue's target
    (rms 5 / 5 / 10 deg; measured figures in docs/real-flights.md)."""
    _estimator()
    res = _replay_default(str(flightlogs / LOGS["ardupilot-mat"]))
    assert res.profile == "small-uav" and any("chosen from the data: airspeed" in n for n in res.notes)
    assert any(n.startswith("ASSUMED in-flight start") for n in res.notes)
    e = res.errors
    assert e["roll"].rms_deg <= 5 and e["pitch"].rms_deg <= 5 and e["heading"].rms_deg <= 10
    assert res.counted.sum() > 9000  # from the initialization after the take-off
    _no_nan_after_init(res)


def test_default_replay_px4_small_uav_profile(flightlogs):
    """No options on the PX4 2014 log: short of the issue's 5 / 5 / 15 (the pitch error is
    the real angle of attack, the reference heading follows its own magnetometer); bounds
    ~1.15x the figures measured in docs/real-flights.md."""
    _estimator()
    res = _replay_default(str(flightlogs / LOGS["px4-text"]))
    assert res.profile == "small-uav"
    e = res.errors
    assert e["roll"].rms_deg < 7.6 and e["pitch"].rms_deg < 8.3 and e["heading"].rms_deg < 20.3
    _no_nan_after_init(res)


def test_default_replay_seaplane_through_its_column_map(flightlogs):
    """The MIT seaplane's CSVs through docs/maps/mit-seaway-flight3.json, no options: the
    issue's target (3 / 3 / 8 deg rms); the battery current's interference is regressed
    out of the magnetometer."""
    _estimator()
    res = _replay_default(str(flightlogs / "mit-seaway-flight3"), str(REPO_MAPS / "mit-seaway-flight3.json"))
    assert res.profile == "small-uav"
    assert any("regressed out" in n for n in res.notes)
    e = res.errors
    assert e["roll"].rms_deg <= 3 and e["pitch"].rms_deg <= 3 and e["heading"].rms_deg <= 8
    _no_nan_after_init(res)


def test_profile_option_and_printed_output(capsys, flightlogs):
    _estimator()
    log = str(flightlogs / LOGS["onspeed-csv"])
    code, out, err = run_cli(capsys, "replay", log)
    assert code == 0, err
    assert "profile: light" in out and "note: profile light chosen from the data" in out
    assert "ASSUMED beta = 0" in out
    code, out, err = run_cli(capsys, "replay", log, "--profile", "fighter", "--json")
    d = json.loads(out)
    assert d["profile"] == "fighter" and not any("ASSUMED" in n for n in d["notes"])
    with pytest.raises(SystemExit):
        main(["replay", log, "--profile", "glider"])


def test_implausible_magnetometer_fit_is_refused(tmp_path):
    """Readings far from any Earth field (a small sphere around 46,000 nT of offset): the
    sphere fit's scale would be ~ -9, beyond the calibration file's plausibility bounds."""
    _estimator()
    import math

    from logwriters import write_ulog

    from sahrs.evaluation.replay import replay

    n = 3000
    t = [1_000_000 + 20_000 * k for k in range(n)]  # 60 s at 50 Hz
    rng = np.random.default_rng(7)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    mag = np.array([0.46, 0.0, 0.0]) + 0.05 * u  # gauss
    imu = [("uint64_t", "timestamp", 1), ("float", "gyro_rad", 3), ("float", "accelerometer_m_s2", 3)]
    write_ulog(tmp_path / "m.ulg", [
        ("sensor_combined", 0, imu, [(k, 0.0, 0.0, 0.0, 0.0, 0.0, -9.80665) for k in t]),
        ("sensor_mag", 0, [("uint64_t", "timestamp", 1), ("float", "x", 1), ("float", "y", 1), ("float", "z", 1)],
         [(k, *m) for k, m in zip(t, mag)]),
        ("airspeed", 0, [("uint64_t", "timestamp", 1), ("float", "true_airspeed_m_s", 1)], [(k, 15.0) for k in t]),
        ("vehicle_gps_position", 0, [("uint64_t", "timestamp", 1), ("int32_t", "lat", 1), ("int32_t", "lon", 1),
                                     ("uint8_t", "fix_type", 1), ("uint64_t", "time_utc_usec", 1)],
         [(k, 473977000, 85455000, 3, 1_700_000_000_000_000) for k in t[::10]]),
        ("vehicle_attitude", 0, [("uint64_t", "timestamp", 1), ("float", "q", 4)], [(k, 1.0, 0, 0, 0) for k in t]),
    ])  # fmt: skip
    res = replay(logs.read_log(tmp_path / "m.ulg"))
    assert res.mag_fit == "refused" and res.calibration is None
    assert any("magnetometer fit REFUSED (implausible" in n for n in res.notes)
    assert res.errors["heading"] is None  # no magnetometer used: heading unknown
    assert math.isfinite(res.errors["roll"].rms_deg)


def test_profile_names_repeated_in_the_cli_are_the_profiles():
    from sahrs.cli import replay as cli_replay
    from sahrs.cli.main import build_parser
    from sahrs.evaluation.profiles import PROFILE_NAMES

    assert cli_replay.PROFILE_NAMES == PROFILE_NAMES
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for command in ("replay", "run"):
        action = next(a for a in sub.choices[command]._actions if a.dest == "profile")
        assert tuple(action.choices) == PROFILE_NAMES


def test_replay_estimates_carry_the_fingerprint_of_the_converted_record(capsys, tmp_path, flightlogs):
    """Without --record-out too: `sahrs evaluate` accepts the log's record (`sahrs import`) and
    refuses another one with the same time column."""
    _estimator()
    from sahrs.io.record import read_record, write_record

    log = str(flightlogs / LOGS["onspeed-csv"])
    est, rec = tmp_path / "est.csv", tmp_path / "flight.csv"
    code, _, err = run_cli(capsys, "replay", log, "--assume-beta-zero", "--out", str(est))
    assert code == 0, err
    assert est.read_text().splitlines()[0].startswith("# record_fingerprint: ")
    code, _, err = run_cli(capsys, "import", log, "--out", str(rec), "--quiet")
    assert code == 0, err
    code, out, err = run_cli(capsys, "evaluate", str(est), "--reference", str(rec), "--skip-s", "0")
    assert code in (0, 1) and "rms roll" in out and "fingerprint" not in err, err
    other = read_record(rec)
    gyro_b = other.sensors.gyro_b + np.radians(0.01)  # another gyro triad, a bias of 0.01 deg/s apart
    other = dataclasses.replace(other, sensors=dataclasses.replace(other.sensors, gyro_b=gyro_b))
    write_record(tmp_path / "other.csv", other)
    code, _, err = run_cli(capsys, "evaluate", str(est), "--reference", str(tmp_path / "other.csv"))
    assert code == 2 and err.startswith("sahrs: error:") and len(err.strip().splitlines()) == 1, err
    assert "computed from another flight record" in err
