"""Physical plausibility of a record (sahrs.io.plausibility), the streaming sample check
(sahrs.validation) and the calibration file's physics bounds (sahrs.io.calfile).

Each unit mistake is made on a simulated flight and must be refused naming its column
and the likely unit; the same checks must pass every simulated flight and real log
unchanged (no false alarm).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import simulated_flight

from sahrs.errors import CalibrationError, InputError
from sahrs.io import plausibility as pl

pytest.importorskip("sahrs.bench.simulate", reason="simulation bench not built")

FT = 3.28084


def _flip(mag, axis):
    m = np.array(mag, dtype=float)
    m[:, axis] *= -1.0
    return m


MISTAKES = {
    # name: (change of SensorData, column that must be named, word of the message)
    "load factor in m/s^2": (lambda s: dict(load_factor_b=s.load_factor_b * 9.80665), "nz", "m/s^2"),
    "nz sign reversed": (lambda s: dict(load_factor_b=s.load_factor_b * np.array([1.0, 1.0, -1.0])), "nz", "sign"),
    "time in milliseconds": (lambda s: dict(time_s=s.time_s * 1000.0), "time_s", "milliseconds"),
    "time in microseconds": (lambda s: dict(time_s=s.time_s * 1e6), "time_s", "microseconds"),
    "TAS in knots": (lambda s: dict(tas_m_s=s.tas_m_s * 1.943844), "tas_m_s", "knots"),
    "TAS in km/h": (lambda s: dict(tas_m_s=s.tas_m_s * 3.6), "tas_m_s", "km/h"),
    "altitude rate in ft/s": (lambda s: dict(baro_alt_rate_m_s=s.baro_alt_rate_m_s * FT), "baro_alt_rate_m_s", "ft/s"),
    "altitude in feet": (lambda s: dict(baro_alt_m=s.baro_alt_m * FT), "baro_alt_m", "feet"),
    "altitude and its rate in feet": (
        lambda s: dict(baro_alt_m=s.baro_alt_m * FT, baro_alt_rate_m_s=s.baro_alt_rate_m_s * FT),
        "baro_alt_rate_m_s", "ft/s"),
    "altitude in feet, no rate": (
        lambda s: dict(baro_alt_m=s.baro_alt_m * FT, baro_alt_rate_m_s=s.baro_alt_rate_m_s * np.nan),
        "baro_alt_m", "feet"),
    "alpha and beta in radians": (lambda s: dict(alpha=s.alpha / 57.29578, beta=s.beta / 57.29578), "alpha_deg",
                                  "radians"),
    "beta in radians": (lambda s: dict(beta=s.beta / 57.29578), "beta_deg", "radians"),
    "TAS in mph": (lambda s: dict(tas_m_s=s.tas_m_s / 0.44704), "tas_m_s", "mph"),
    "mag_x sign flipped": (lambda s: dict(mag_b_nT=_flip(s.mag_b_nT, 0)), "mag_x_nT", "flipped"),
    "mag_y sign flipped": (lambda s: dict(mag_b_nT=_flip(s.mag_b_nT, 1)), "mag_y_nT", "flipped"),
    "mag_z sign flipped": (lambda s: dict(mag_b_nT=_flip(s.mag_b_nT, 2)), "mag_z_nT", "flipped"),
    "all magnetic axes reversed": (lambda s: dict(mag_b_nT=-s.mag_b_nT), "mag_z_nT", "reversed"),
}


@pytest.fixture(scope="module")
def tour():
    return simulated_flight("tour", 1)


def test_a_simulated_flight_passes(tour):
    assert pl.problems(tour.sensors, tour.ins) == []


@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_unit_mistake_is_refused_naming_column_and_unit(tour, mistake):
    change, column, word = MISTAKES[mistake]
    sensors = dataclasses.replace(tour.sensors, **change(tour.sensors))
    found = pl.problems(sensors, tour.ins)
    assert found, f"{mistake} passed"
    assert column in found[0].columns and column in found[0].message, found[0]
    assert word in found[0].message, found[0].message
    with pytest.raises(InputError, match="^rec: "):
        pl.check_record("rec", sensors, tour.ins)


@pytest.mark.parametrize("scenario, seed", [("tour", 1), ("tour", 2), ("level", 3), ("turn", 4), ("climb", 5),
                                            ("roll", 6)])
def test_no_false_alarm_on_kinematic_flights(scenario, seed):
    rec = simulated_flight(scenario, seed)
    assert pl.problems(rec.sensors, rec.ins) == []


NO_INS_MISTAKES = {
    # found without the INS attitude: the gyros and the magnetometer's kinematics decide
    "TAS in knots": (lambda s: dict(tas_m_s=s.tas_m_s * 1.943844), "tas_m_s", "knots"),
    "TAS in km/h": (lambda s: dict(tas_m_s=s.tas_m_s * 3.6), "tas_m_s", "km/h"),
    "beta in radians": MISTAKES["beta in radians"],
    # the climbs of the leveled flight path (nx = -sin(pitch) - dV/dt / g0) against the barometer's
    "altitude and its rate in feet": MISTAKES["altitude and its rate in feet"],
    "altitude in feet, no rate": MISTAKES["altitude in feet, no rate"],
    "mag_x sign flipped": MISTAKES["mag_x sign flipped"],
    "mag_y sign flipped": MISTAKES["mag_y sign flipped"],
    "mag_z sign flipped": MISTAKES["mag_z sign flipped"],
}


def _no_magnetometer(sensors):
    return dataclasses.replace(sensors, mag_b_nT=np.full(sensors.mag_b_nT.shape, np.nan))


@pytest.mark.parametrize("scenario, seed", [("tour", 2), ("tour", 3), ("tour", 4), ("level", 3), ("turn", 2),
                                            ("turn", 4), ("climb", 5), ("roll", 1), ("roll", 6)])
def test_no_false_alarm_on_family_flights_with_and_without_the_ins(scenario, seed):
    """The randomized sensor family (errors, rates, place from the seed): nothing refused, with
    the INS attitude, without it (the gyro-based checks) and without the magnetometer too."""
    rec = simulated_flight(scenario, seed, sensors="random")
    assert pl.problems(rec.sensors, rec.ins) == []
    assert pl.problems(rec.sensors, None) == []
    assert pl.problems(_no_magnetometer(rec.sensors), None) == []


NO_MAG_MISTAKES = {
    # without the INS attitude and without a magnetometer: the gyro bias fitted with the airspeed scale
    "TAS in knots": NO_INS_MISTAKES["TAS in knots"],
    "TAS in km/h": NO_INS_MISTAKES["TAS in km/h"],
    "TAS in mph": MISTAKES["TAS in mph"],
    "altitude and its rate in feet": MISTAKES["altitude and its rate in feet"],
}


NO_INS_CASES = [(m, "with") for m in NO_INS_MISTAKES] + [(m, "without") for m in NO_MAG_MISTAKES]


@pytest.mark.parametrize("mistake, magnetometer", NO_INS_CASES)
@pytest.mark.parametrize("seed, sensors", [(1, "default"), (2, "random")])
def test_unit_mistake_without_the_ins_is_refused(mistake, magnetometer, seed, sensors):
    """A record without INS attitude columns, with and without a magnetometer: the column named."""
    rec = simulated_flight("tour", seed, sensors=sensors)
    table = NO_INS_MISTAKES if magnetometer == "with" else NO_MAG_MISTAKES
    change, column, word = table[mistake]
    s = rec.sensors if magnetometer == "with" else _no_magnetometer(rec.sensors)
    assert pl.problems(s, None) == []
    found = pl.problems(dataclasses.replace(s, **change(s)), None)
    assert found, f"{mistake} passed"
    assert column in found[0].columns and column in found[0].message, found[0]
    assert word in found[0].message, found[0].message


def _side_slipping_record(rng, n=6000, rate_hz=30.0):
    """A level flight that sideslips and pulls: the load factors from the vanes through the
    dynamic pressure, nz = qbar (C_L0 + C_L_alpha alpha) / (W/S) and ny = qbar C_Y_beta beta
    / (W/S) (C_L_alpha 4.5 /rad, C_Y_beta -0.8 /rad: a ratio of 0.18; W/S 3,000 Pa)."""
    from sahrs.data import SensorData
    from sahrs.io.plausibility.airdata import _isa_density

    t = np.arange(n) / rate_hz
    tas = 180.0 + 20.0 * np.sin(2 * np.pi * t / 97.0)
    qbar = 0.5 * _isa_density(np.full(n, 3000.0)) * tas**2
    alpha = np.radians(3.0 + 2.0 * np.sin(2 * np.pi * t / 23.0))
    beta = np.radians(6.0 * np.sin(2 * np.pi * t / 11.0))
    wing_loading = 3000.0
    nz = qbar * (0.05 + 4.5 * alpha) / wing_loading + rng.normal(0.0, 0.01, n)
    ny = qbar * (-0.8 * beta) / wing_loading + rng.normal(0.0, 0.01, n)
    nx = rng.normal(0.0, 0.01, n)
    nan = np.full(n, np.nan)
    return SensorData(time_s=t, gyro_b=np.zeros((n, 3)), mag_b_nT=np.full((n, 3), np.nan), tas_m_s=tas,
                      alpha=alpha + np.radians(rng.normal(0.0, 0.1, n)), beta=beta + np.radians(rng.normal(0.0, 0.1, n)),
                      baro_alt_m=np.full(n, 3000.0), baro_alt_rate_m_s=nan,
                      load_factor_b=np.column_stack([nx, ny, nz]), lat=np.full(n, np.radians(58.4)),
                      lon=np.full(n, np.radians(15.6)), decimal_year=np.full(n, 2026.5))


def test_beta_in_radians_with_a_large_sideslip_is_refused_by_the_side_force(rng):
    """|beta| up to 6 deg: in radians it reads 0.1 "deg", beyond the small-vane check; the side
    force against the lift tells (and a beta 57 times too large, the reverse mistake)."""
    s = _side_slipping_record(rng)
    assert pl.problems(s, None) == []
    for factor, word in ((1 / 57.29578, "radians? sahrs reads degrees"), (57.29578, "degrees read as radians")):
        found = pl.problems(dataclasses.replace(s, beta=s.beta * factor), None)
        assert found and found[0].columns == ("beta_deg",) and word in found[0].message, found
        assert "side force" in found[0].message


def test_beta_in_radians_on_the_side_slipping_real_logs(flightlogs):
    """The DLR ATTAS rudder and aileron-rudder runs (|beta| up to 6.6 deg): as recorded they
    pass; beta in radians is refused by the side force."""
    pytest.importorskip("scipy")
    from pathlib import Path

    from sahrs.io.logs import read_log

    maps = Path(__file__).resolve().parents[2] / "docs" / "maps"
    for name in ("fAttasRud1.mat", "fAttasAilRud2.mat"):
        path = flightlogs / "dlr-attas" / name
        if not path.exists():
            pytest.skip(f"{path} not found")
        rec = read_log(path, column_map=str(maps / "dlr-attas.json"))
        assert pl.problems(rec.sensors, None) == [], name
        found = pl.problems(dataclasses.replace(rec.sensors, beta=rec.sensors.beta / 57.29578), None)
        assert found and found[0].columns == ("beta_deg",) and "side force" in found[0].message, (name, found)


def test_an_exactly_constant_beta_is_not_radians():
    """An ideal simulation's sideslip vane reads 0 (to rounding): that decides nothing."""
    rec = simulated_flight("tour", 3, sensors="ideal")
    assert not any("beta_deg" in f.columns for f in pl.problems(rec.sensors, None))


def test_no_false_alarm_on_the_real_logs_without_the_ins(flightlogs):
    """Every real log and mapped table, read as recorded, its INS attitude left out."""
    pytest.importorskip("scipy")
    from pathlib import Path

    from sahrs.evaluation.family import _log_entries
    from sahrs.io.logs import read_log

    maps = {m.stem: str(m) for m in (Path(__file__).resolve().parents[2] / "docs" / "maps").glob("*.json")}
    read = 0
    for name, path, cmap, why in _log_entries(flightlogs, maps):
        if why is not None:
            continue
        rec = read_log(path, column_map=cmap)
        assert pl.problems(rec.sensors, None) == [], name
        assert pl.problems(rec.sensors, rec.ins) == [], name
        read += 1
    assert read >= 3


def test_no_false_alarm_on_the_real_logs(flightlogs):
    pytest.importorskip("scipy")
    from sahrs.io.logs import read_log

    logs = [flightlogs / "arduplane-testlog2.mat", flightlogs / "px4-fixedwing-2014",
            flightlogs / "onspeed-vac-decel-run.csv"]
    for path in logs:
        if not path.exists():
            pytest.skip(f"{path} not found")
        rec = read_log(path)
        assert pl.problems(rec.sensors, rec.ins) == [], path.name


def test_a_level_flight_cannot_tell_and_passes(tour):
    """Without turns or climbs the kinematic checks decide nothing (no false refusal)."""
    rec = simulated_flight("level", 1, duration_s=60.0)
    s = dataclasses.replace(rec.sensors, tas_m_s=rec.sensors.tas_m_s * 1.943844)
    assert not any("tas_m_s" in f.columns for f in pl.problems(s, rec.ins))


def test_clock_jump_is_refused_with_its_line(tour, tmp_path):
    from sahrs.io.record import read_record, write_record

    t = tour.sensors.time_s.copy()
    t[len(t) // 2:] += 1.7e9
    rec = dataclasses.replace(tour, sensors=dataclasses.replace(tour.sensors, time_s=t))
    write_record(tmp_path / "jump.csv", rec)
    with pytest.raises(InputError, match=r"line \d+ .*the time jumps by 1.7e\+09 s.*clock jump"):
        read_record(tmp_path / "jump.csv")


def test_gyros_converted_to_deg_s_twice_are_refused(tour):
    """Rates 57 times the INS attitude's (a deg/s column multiplied by 180/pi once more) are
    refused like rates in rad/s; the column as it is passes."""
    t = tour.sensors.time_s
    pl.check_gyro_unit("flight.csv", t, tour.sensors.gyro_b, tour.ins)
    with pytest.raises(InputError, match=r"columns gyro_\*_deg_s: the rates are 5\d.\d times .* converted twice\?"):
        pl.check_gyro_unit("flight.csv", t, tour.sensors.gyro_b * (180.0 / np.pi), tour.ins)


def test_a_degenerate_time_step_decides_nothing_and_warns_nothing(tour):
    """A first step of 1e-160 s (found by the fuzz test) makes the INS rates overflow: the
    gyro-unit check must neither warn (a CLI prints one line, not numpy's warnings) nor refuse."""
    import warnings

    t = tour.sensors.time_s - tour.sensors.time_s[0]
    t[1] = 5.775667357754178e-161
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl.check_gyro_unit("flight.csv", t, tour.sensors.gyro_b, tour.ins)


def test_missing_groups_and_an_unalignable_record(tour):
    s = tour.sensors
    nan = np.full(len(s), np.nan)
    assert pl.missing_groups(s) == []
    bare = dataclasses.replace(s, mag_b_nT=np.full((len(s), 3), np.nan), tas_m_s=nan, lat=nan, lon=nan)
    assert [g for g, _ in pl.missing_groups(bare)] == ["magnetometer", "air data", "position"]
    nz_only = dataclasses.replace(s, load_factor_b=s.load_factor_b * np.array([np.nan, np.nan, 1.0]))
    with pytest.raises(InputError, match="only nz: the estimator aligns its roll from the load factor's ny and nz"):
        pl.check_alignable("rec", nz_only)
    pl.check_alignable("rec", s)


# ------------------------------------------------------------------ streaming sample check


def _frames(rec, n):
    s = rec.sensors
    for k in range(n):
        yield dict(time_s=float(s.time_s[k]), gyro_b=s.gyro_b[k], mag_b_nT=s.mag_b_nT[k], tas_m_s=float(s.tas_m_s[k]),
                   alpha=float(s.alpha[k]), beta=float(s.beta[k]), baro_alt_m=float(s.baro_alt_m[k]),
                   baro_alt_rate_m_s=float(s.baro_alt_rate_m_s[k]), load_factor_b=s.load_factor_b[k],
                   lat=float(s.lat[k]), lon=float(s.lon[k]), decimal_year=float(s.decimal_year[k]))


BAD_CALLS = [
    (dict(time_s=math.inf), "time_s: inf is not finite"),
    (dict(time_s=math.nan), "time_s: nan is not finite"),
    (dict(time_s="soon"), "time_s: not a number"),
    (dict(time_s=1e7), "time jumps by"),
    (dict(time_s=-1.0), "does not increase"),
    (dict(gyro_b=(1e3, 0.0, 0.0)), "gyro_b: value 1000 outside the physical range"),
    (dict(gyro_b=(0.0, math.nan, 0.0)), "gyro_b: .* is not finite"),
    (dict(gyro_b=(0.0, 0.0)), r"gyro_b: expected shape \(3,\), got shape \(2,\)"),
    (dict(gyro_b=[[0.0, 0.0, 0.0]]), r"gyro_b: expected shape \(3,\)"),
    (dict(mag_b_nT=(1.0, 2.0, 3.0, 4.0)), r"mag_b_nT: expected shape \(3,\)"),
    (dict(mag_b_nT=(1e9, 0.0, 0.0)), "mag_b_nT: value 1e\\+09 outside"),
    (dict(tas_m_s=math.inf), "tas_m_s: value inf outside"),
    (dict(tas_m_s=(1.0, 2.0)), "tas_m_s: expected a number"),
    (dict(load_factor_b=(0.0, 0.0, 20.0)), "load_factor_b: value 20 outside"),
    (dict(decimal_year=1800.0), "decimal_year: value 1800 outside"),
    (dict(alpha="x"), "alpha: not a number"),
]


@pytest.mark.parametrize("bad, message", BAD_CALLS, ids=[m for _, m in BAD_CALLS])
def test_streaming_step_refuses_and_recovers(tour, bad, message):
    """A refused step raises InputError and leaves the estimator exactly as it was."""
    from sahrs.estimator import Estimator

    frames = list(_frames(tour, 400))
    clean, dirty = Estimator(), Estimator()
    for k, frame in enumerate(frames):
        a = clean.step(**frame)
        if k == 300:
            with pytest.raises(InputError, match=message):
                dirty.step(**{**frame, **bad})
        b = dirty.step(**frame)
        assert (a.roll == b.roll or (math.isnan(a.roll) and math.isnan(b.roll))) and a.aligned == b.aligned
    assert a.aligned and np.array_equal(a.C_bn, b.C_bn)


# ------------------------------------------------------------------ calibration physics


def _doc(params=None, covariance=None):
    from sahrs.calibration.model import Calibration
    from sahrs.io.calfile import calibration_to_dict

    cal = Calibration.identity()
    doc = calibration_to_dict(cal)
    if params is not None:
        doc["params"] = params
        for value, entry in zip(params, doc["parameters"].values()):
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                entry["value"] = value
    if covariance is not None:
        doc["covariance"] = covariance
    return json.loads(json.dumps(doc))


@pytest.mark.parametrize("change, message", [
    (dict(params=[29000.0, 29000.0, 29000.0] + [0.0] * 9), "implausible hard iron: |x1..x3| = 50229 nT"),
    (dict(params=[0.0] * 3 + [0.25, 0.25, 0.25, 0.19, 0.19, 0.19, 0.19, 0.19, 0.19]), "implausible soft iron"),
    (dict(covariance=(1e30 * np.eye(12)).tolist()), "implausible covariance: sigma of x1_bias_x = 1e\\+15 nT"),
    (dict(params=["1.0"] + [0.0] * 11), "params must hold JSON numbers; got str '1.0'"),
    (dict(params=[True] + [0.0] * 11), "params must hold JSON numbers; got bool"),
    (dict(covariance=[["0"] * 12] * 12), "covariance must hold JSON numbers; got str"),
    (dict(params=[[0.0]] * 12), "params must hold JSON numbers; got list"),
    (dict(params=[0.0] * 11), "params must be 12 numbers; got 11"),
])
def test_implausible_calibration_is_refused(change, message):
    from sahrs.io.calfile import calibration_from_dict

    with pytest.raises(CalibrationError, match=message.replace("|", r"\|").replace("(", r"\(").replace(")", r"\)")):
        calibration_from_dict(_doc(**change), "cal.json")


def test_parameter_values_must_be_numbers():
    from sahrs.io.calfile import calibration_from_dict

    doc = _doc()
    doc["parameters"]["x1_bias_x"]["value"] = "0"
    with pytest.raises(CalibrationError, match="parameters.x1_bias_x.value is not a number"):
        calibration_from_dict(doc, "cal.json")


def test_a_plausible_calibration_passes_the_physics_bounds():
    from sahrs.calibration.model import Calibration
    from sahrs.calibration.model import physics_problems

    p = np.r_[1354.0, 766.0, -174.0, 5e-3, -3e-3, 2e-3, 1e-3, -2e-3, 4e-3, 0.0, 1e-3, -1e-3]
    assert physics_problems(p, Calibration.identity().covariance) == []
