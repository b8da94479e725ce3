"""sahrs.io.record: the flight-record contract (issue 3), round trips and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import deg

from sahrs.data import FlightRecord, InsData, SensorData, TruthData
from sahrs.errors import InputError
from sahrs.io.record import COLUMNS, read_record, write_record

N = 90


def _record(rng, channels=False, with_truth=True) -> FlightRecord:
    t = np.arange(N) / 30.0
    nan1 = np.full(N, np.nan)
    mag = rng.normal(size=(N, 3)) * 20000
    mag[1::3] = np.nan  # 10 Hz detector
    gyro = rng.normal(size=(N, 3)) * 0.3
    ch = gyro[:, None, :] + rng.normal(size=(N, 3, 3)) * 0.01 if channels else None
    s = SensorData(
        time_s=t,
        gyro_b=np.median(ch, axis=1) if channels else gyro,
        mag_b_nT=mag,
        tas_m_s=np.full(N, 200.0),
        alpha=np.full(N, 3 * deg),
        beta=np.zeros(N),
        baro_alt_m=np.full(N, 3000.0),
        baro_alt_rate_m_s=nan1,
        load_factor_b=np.tile([-0.05, 0.0, 1.0], (N, 1)),
        lat=np.full(N, 58.4 * deg),
        lon=np.full(N, 15.6 * deg),
        decimal_year=np.full(N, 2026.41),
        gyro_channels_b=ch,
    )
    ins = InsData(
        roll=np.full(N, 0.1), pitch=np.full(N, 0.05), heading=np.full(N, -0.5), valid=np.arange(N) < 60
    )
    truth = None
    if with_truth:
        truth = TruthData(
            roll=np.full(N, 0.1),
            pitch=np.full(N, 0.05),
            heading=np.full(N, 6.0),
            segment=np.where(np.arange(N) < 45, "calm", "hard").astype(object),
            field_b_nT=rng.normal(size=(N, 3)) * 30000,
            gyro_bias_b=np.tile([0.01, -0.02, 0.005], (N, 1)),
        )
    return FlightRecord(s, ins, truth)


def test_round_trip(tmp_path, rng):
    rec = _record(rng)
    p = tmp_path / "f.csv"
    write_record(p, rec)
    back = read_record(p)
    s, b = rec.sensors, back.sensors
    assert np.max(np.abs(b.time_s - s.time_s)) < 1e-6
    assert np.max(np.abs(b.gyro_b - s.gyro_b)) < 1e-6 * deg
    assert np.array_equal(np.isnan(b.mag_b_nT), np.isnan(s.mag_b_nT))
    assert np.nanmax(np.abs(b.mag_b_nT - s.mag_b_nT)) <= 0.005
    assert np.allclose(b.alpha, 3 * deg, atol=1e-5 * deg)
    assert np.isnan(b.baro_alt_rate_m_s).all()
    assert np.allclose(b.lat, 58.4 * deg) and np.allclose(b.decimal_year, 2026.41)
    assert b.gyro_channels_b is None
    assert np.array_equal(back.ins.valid, rec.ins.valid)
    assert np.allclose(back.ins.heading, -0.5 + 2 * np.pi, atol=1e-5 * deg)  # written 0-360
    assert np.allclose(back.truth.heading, 6.0, atol=1e-6 * deg)
    assert list(back.truth.segment) == list(rec.truth.segment)
    assert np.allclose(back.truth.field_b_nT, rec.truth.field_b_nT, atol=0.005)
    assert np.allclose(back.truth.gyro_bias_b, rec.truth.gyro_bias_b, atol=1e-6 * deg)
    assert back.meta["date_source"] == "column" and back.meta["unknown_columns"] == []
    header = p.read_text().splitlines()[0].split(",")
    assert "baro_alt_rate_m_s" not in header  # all-NaN sensor left out
    assert {c for c in header} <= {c.name for c in COLUMNS}


def test_redundant_channels_and_mid_value(tmp_path, rng):
    rec = _record(rng, channels=True)
    p = tmp_path / "f.csv"
    write_record(p, rec)
    back = read_record(p)
    assert back.sensors.gyro_channels_b.shape == (N, 3, 3)
    assert np.allclose(back.sensors.gyro_channels_b, rec.sensors.gyro_channels_b, atol=1e-6 * deg)
    # Without the voted columns, gyro_b is the per-axis median of the three channels.
    text = p.read_text().splitlines()
    header = text[0].split(",")
    keep = [i for i, h in enumerate(header) if h not in ("gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s")]
    q = tmp_path / "g.csv"
    q.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in text) + "\n")
    back2 = read_record(q)
    expected = np.median(back.sensors.gyro_channels_b, axis=1)
    assert np.allclose(back2.sensors.gyro_b, expected, atol=1e-12)
    # A failed channel (empty) is outvoted by the two others.
    lines = q.read_text().splitlines()
    h2 = lines[0].split(",")
    j = h2.index("gyro2_x_deg_s")
    cells = lines[5].split(",")
    cells[j] = ""
    lines[5] = ",".join(cells)
    q.write_text("\n".join(lines) + "\n")
    back3 = read_record(q)
    c = back3.sensors.gyro_channels_b[4, :, 0]
    assert np.isnan(c[1]) and np.isclose(back3.sensors.gyro_b[4, 0], np.nanmedian(c))


def _minimal(rows, header="time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,decimal_year"):
    return header + "\n" + "\n".join(rows) + "\n"


def test_minimal_record_and_unknown_columns(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text(_minimal(["0,1,2,3,2026.5,hello", "0.1,1,2,3,2026.5,x"], header="time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,decimal_year,notes"))
    r = read_record(p)
    assert len(r) == 2 and r.ins is None and r.truth is None
    assert np.allclose(r.sensors.gyro_b[0], np.array([1, 2, 3]) * deg)
    assert np.isnan(r.sensors.mag_b_nT).all() and np.isnan(r.sensors.lat).all()
    assert r.meta["unknown_columns"] == ["notes"]


def test_position_and_date_hold_last_value(tmp_path):
    p = tmp_path / "h.csv"
    p.write_text(
        _minimal(
            ["0,0,0,0,,", "1,0,0,0,2026.5,58", "2,0,0,0,,", "3,0,0,0,,59"],
            header="time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,decimal_year,lat_deg",
        )
    )
    s = read_record(p).sensors
    assert np.isnan(s.lat[0]) and np.allclose(s.lat[1:] / deg, [58, 58, 59])
    assert np.allclose(s.decimal_year, 2026.5)


def test_date_argument(tmp_path):
    p = tmp_path / "d.csv"
    p.write_text("time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s\n0,0,0,0\n1,0,0,0\n")
    with pytest.raises(InputError, match="no date"):
        read_record(p)
    r = read_record(p, date="2026-01-01")
    assert np.allclose(r.sensors.decimal_year, 2026.0) and r.meta["date_source"] == "argument"
    q = tmp_path / "e.csv"
    q.write_text(_minimal(["0,0,0,0,2026.5"]))
    with pytest.raises(InputError, match="disagrees"):
        read_record(q, date="2020-01-01")


BASE = "time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,decimal_year,alpha_deg,nz,lat_deg,ins_roll_deg,ins_pitch_deg,ins_heading_deg,ins_valid"
GOOD = "{t},0.5,0,0,2026.5,3,1,58,0,0,10,1"


@pytest.mark.parametrize(
    "header, rows, message",
    [
        ("time_s,gyro_x_deg_s,gyro_z_deg_s,decimal_year", ["0,1,2,2026"], "missing required column 'gyro_y_deg_s'"),
        (BASE, [GOOD.format(t=0), ",0.5,0,0,2026.5,3,1,58,0,0,10,1"], "line 3 (data row 2), column 'time_s': time is empty"),
        (BASE, [GOOD.format(t=0), GOOD.format(t=1), GOOD.format(t=0.5)], "line 4 (data row 3), column 'time_s': time not strictly increasing"),
        (BASE, [GOOD.format(t=0), GOOD.format(t=0)], "line 3 (data row 2), column 'time_s': time not strictly increasing"),
        (BASE, [GOOD.format(t=0), "1,0.5,,0,2026.5,3,1,58,0,0,10,1"], "line 3 (data row 2), column 'gyro_y_deg_s': gyro rate is empty or NaN"),
        (BASE, [GOOD.format(t=0), "1,0.5,0,0,2026.5,abc,1,58,0,0,10,1"], "line 3, column 'alpha_deg': not a number: 'abc'"),
        (BASE, [GOOD.format(t=0), "1,0.5,0,0,2026.5,91,1,58,0,0,10,1"], "line 3 (data row 2), column 'alpha_deg': value 91 deg outside the physical range [-90, 90]"),
        (BASE, [GOOD.format(t=0), "1,0.5,0,0,2026.5,3,16,58,0,0,10,1"], "column 'nz': value 16 g outside"),
        (BASE, [GOOD.format(t=0), "1,0.5,0,0,2026.5,3,1,91,0,0,10,1"], "column 'lat_deg': value 91 deg outside"),
        (BASE, [GOOD.format(t=0), "1,1001,0,0,2026.5,3,1,58,0,0,10,1"], "column 'gyro_x_deg_s': value 1001 deg/s outside"),
        (BASE, [GOOD.format(t=0), "1,0.5,0,0,2026.5,3,1,58,0,0,10,2"], "column 'ins_valid': must be 1 or 0"),
        (BASE, [GOOD.format(t=0), "1,0.5,0,0,2026.5,3,inf,58,0,0,10,1"], "column 'nz': value inf g outside"),
        (BASE, [], "no data rows"),
        ("", [], "empty file"),
        (BASE + ",mag_x_nT,mag_y_nT", [GOOD.format(t=0) + ",1,2"], "column 'mag_z_nT' missing while 'mag_x_nT' is present"),
        (BASE + ",segment", [GOOD.format(t=0) + ",calm"], "truth columns present without 'true_roll_deg'"),
        ("time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s,decimal_year", ["0,0,0,0,2035"], "column 'decimal_year': value 2035"),
    ],
)
def test_bad_records(tmp_path, header, rows, message):
    p = tmp_path / "bad.csv"
    p.write_text(header + ("\n" if header else "") + "\n".join(rows) + ("\n" if rows else ""))
    with pytest.raises(InputError) as err:
        read_record(p)
    assert message in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_write_failure_leaves_nothing(tmp_path, rng):
    rec = _record(rng)
    bad = FlightRecord(
        SensorData(**{**rec.sensors.__dict__, "tas_m_s": np.zeros(N + 1)}), rec.ins, rec.truth
    )
    with pytest.raises(ValueError):
        write_record(tmp_path / "x.csv", bad)
    assert list(tmp_path.iterdir()) == []


def test_docs_list_every_column_and_preset():
    from conftest import REPO

    from sahrs.bench.sensors import PRESETS

    doc = (REPO / "docs" / "flight-record.md").read_text()
    for col in COLUMNS:
        if col.name.startswith(("gyro2_", "gyro3_", "gyro1_y", "gyro1_z", "true_gyro_bias_y", "true_gyro_bias_z")):
            continue  # written as ranges "gyro1_x_deg_s ... gyro3_z_deg_s"
        assert f"`{col.name}`" in doc, col.name
    for name in PRESETS:
        assert f"| `{name}` |" in doc


@pytest.mark.parametrize("date, message", [("1850-01-01", "outside the span"), ("June", "expected YYYY-MM-DD")])
def test_bad_date_argument(tmp_path, date, message):
    p = tmp_path / "d.csv"
    p.write_text("time_s,gyro_x_deg_s,gyro_y_deg_s,gyro_z_deg_s\n0,0,0,0\n")
    with pytest.raises(InputError, match=message):
        read_record(p, date=date)


def test_without_truth_the_same_sensors_and_the_same_checks(tmp_path, rng):
    """read_record(truth=False): the sensors and INS of a full read, no truth, and a bad
    truth column refused with the message of a full read."""
    rec = _record(rng)
    rec.meta["fault"] = np.where(np.arange(N) < 10, "mag_spike", "").astype(object)
    p = tmp_path / "f.csv"
    write_record(p, rec)
    full, lean = read_record(p), read_record(p, truth=False)
    assert full.truth is not None and "fault" in full.meta
    assert lean.truth is None and "fault" not in lean.meta
    for name in ("time_s", "gyro_b", "mag_b_nT", "alpha", "load_factor_b", "lat", "decimal_year"):
        assert np.array_equal(getattr(lean.sensors, name), getattr(full.sensors, name), equal_nan=True), name
    assert np.array_equal(lean.ins.heading, full.ins.heading) and np.array_equal(lean.ins.valid, full.ins.valid)
    lines = p.read_text().splitlines()
    header = lines[0].split(",")
    for column, cell, message in (("true_pitch_deg", "95", "outside the physical range"),
                                  ("true_field_y_nT", "x", "not a number")):
        j = header.index(column)
        cells = lines[5].split(",")
        cells[j] = cell
        bad = tmp_path / f"bad_{column}.csv"
        bad.write_text("\n".join(lines[:5] + [",".join(cells)] + lines[6:]) + "\n")
        errors = []
        for truth in (True, False):
            with pytest.raises(InputError, match=message) as err:
                read_record(bad, truth=truth)
            errors.append(str(err.value))
        assert errors[0] == errors[1]
    j = header.index("true_field_z_nT")
    partial = tmp_path / "partial.csv"
    partial.write_text("\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != j) for line in lines) + "\n")
    for truth in (True, False):
        with pytest.raises(InputError, match="'true_field_z_nT' missing while 'true_field_x_nT' is present"):
            read_record(partial, truth=truth)
