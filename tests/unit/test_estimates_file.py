"""The estimates file: round trip, and bad files refused with file, line and column."""

import numpy as np
import pytest

from sahrs.errors import InputError
from sahrs.io.estimates import read_estimates, write_estimates


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    from sahrs.bench import simulate
    from sahrs.estimator import run_batch

    rec = simulate("level", 1, duration_s=20.0)
    est = run_batch(rec.sensors)
    path = tmp_path_factory.mktemp("est") / "est.csv"
    write_estimates(path, est)
    return path, est


def test_round_trip(good):
    path, est = good
    back = read_estimates(path)
    ok = np.isfinite(est.roll)
    assert np.max(np.abs(back.roll[ok] - est.roll[ok])) < 1e-6
    assert np.array_equal(back.status, est.status)
    ok = np.isfinite(est.air_data_bias[:, 0])
    assert ok.any() and np.max(np.abs(back.air_data_bias[ok] - est.air_data_bias[ok])) < 1e-4


def test_file_without_the_air_data_columns_reads_them_as_nan(good, tmp_path):
    """Estimates files written before the air-data error columns existed still read."""
    from sahrs.io.estimates import AIR_BIAS_COLUMNS

    path, est = good
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h not in AIR_BIAS_COLUMNS]
    old = tmp_path / "old.csv"
    old.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in lines) + "\n")
    back = read_estimates(old)
    assert back.air_data_bias.shape == (len(est), 4) and np.all(np.isnan(back.air_data_bias))
    assert np.array_equal(back.status, est.status)


def test_integrity_flags_round_trip_and_are_optional(tmp_path):
    from dataclasses import replace

    from sahrs.bench import simulate
    from sahrs.estimator import Integrity, run_batch
    from sahrs.io.estimates import INTEGRITY_COLUMN

    est = run_batch(simulate("level", 2, duration_s=20.0).sensors)
    flags = np.zeros(len(est), np.int8)
    flags[5:9] = Integrity.COAST | Integrity.REALIGN_GAP
    est = replace(est, integrity=flags)
    path = tmp_path / "est.csv"
    write_estimates(path, est)
    assert np.array_equal(read_estimates(path).integrity, flags)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h != INTEGRITY_COLUMN]
    old = tmp_path / "old.csv"
    old.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in lines) + "\n")
    assert not read_estimates(old).integrity.any()
    bad = _edit(path, tmp_path, 3, INTEGRITY_COLUMN, "300")
    with pytest.raises(InputError, match="integrity column"):
        read_estimates(bad)


def _edit(path, tmp_path, row, column, value):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    out = tmp_path / "bad.csv"
    out.write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize(
    "row,column,value,message",
    [
        (5, "time_s", "", r"line 6 \(data row 5\), column 'time_s': empty"),
        (5, "time_s", "0.0", r"column 'time_s': time 0 s does not increase"),
        (50, "roll_deg", "720", r"line 51 \(data row 50\), column 'roll_deg': 720 is outside -360..360"),
        (50, "pitch_sigma_deg", "-1", r"column 'pitch_sigma_deg': -1 is outside 0..inf"),
    ],
)
def test_bad_cells_are_named(good, tmp_path, row, column, value, message):
    with pytest.raises(InputError, match=message):
        read_estimates(_edit(good[0], tmp_path, row, column, value))


def test_header_only(good, tmp_path):
    out = tmp_path / "h.csv"
    out.write_text(good[0].read_text().splitlines()[0] + "\n")
    with pytest.raises(InputError, match="no data rows"):
        read_estimates(out)


def test_fingerprint_written_read_and_checked(good, tmp_path):
    """The fingerprint tells the record apart from another flight of one scenario with the same
    time column, survives the record's CSV round trip and is checked on the rows a cut
    reference still has."""
    import dataclasses

    from sahrs.bench import simulate
    from sahrs.io.estimates import check_fingerprint, read_fingerprint, record_fingerprint
    from sahrs.io.record import read_record, write_record

    _, est = good
    rec, other = simulate("level", 1, duration_s=20.0), simulate("level", 3, duration_s=20.0)
    assert np.array_equal(rec.sensors.time_s, other.sensors.time_s)
    write_record(tmp_path / "rec.csv", rec)
    read = read_record(tmp_path / "rec.csv")
    path = tmp_path / "fp.csv"
    write_estimates(path, est, fingerprint=record_fingerprint(read.sensors))
    assert read_fingerprint(path) == record_fingerprint(read.sensors)
    assert len(read_estimates(path)) == len(est)  # the comment line is skipped by the reader
    assert check_fingerprint(path, read) is True
    assert check_fingerprint(path, rec) is True  # the in-memory record: within the file's 6 decimals
    with pytest.raises(InputError, match=r"computed from another flight record: at [0-9.]+ s its record's gyros"):
        check_fingerprint(path, other)
    # a reference with every other row: checked on the rows it has
    half = dataclasses.replace(read, sensors=dataclasses.replace(
        read.sensors, time_s=read.sensors.time_s[::2], gyro_b=read.sensors.gyro_b[::2]))
    assert check_fingerprint(path, half) is True
    g = read.sensors.gyro_b.copy()
    g[::2, 1] += np.radians(0.01)  # 0.01 deg/s on every row
    with pytest.raises(InputError, match="computed from another flight record"):
        check_fingerprint(path, dataclasses.replace(read, sensors=dataclasses.replace(read.sensors, gyro_b=g)))
    # a reference on another time base: nothing to check
    shifted = dataclasses.replace(read, sensors=dataclasses.replace(read.sensors, time_s=read.sensors.time_s + 0.01))
    assert check_fingerprint(path, shifted) is False
    assert read_fingerprint(good[0]) is None and check_fingerprint(good[0], other) is False
    bad = tmp_path / "bad.csv"
    bad.write_text("# record_fingerprint: 1/2/x\n" + good[0].read_text())
    with pytest.raises(InputError, match="record_fingerprint line is malformed"):
        check_fingerprint(bad, rec)
