"""``sahrs igrf`` and ``sahrs info`` through sahrs.cli.main.main."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from conftest import deg

from sahrs import igrf
from sahrs.cli.main import main


def _run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_point_prints_elements_and_rates(capsys):
    rc, out, err = _run(capsys, "igrf", "--lat-deg", "58.4", "--lon-deg", "15.6", "--alt-m", "3000", "--date", "2026-12-12")
    assert rc == 0 and err == ""
    e = igrf.magnetic_elements(58.4 * deg, 15.6 * deg, 3000.0, igrf.decimal_year_from_date("2026-12-12"))
    assert "IGRF-14" in out and "decimal year 2026.9452" in out
    for label, value, rate in [("X  north", e.X, e.X_rate), ("Z  down", e.Z, e.Z_rate), ("F  total", e.F, e.F_rate)]:
        (line,) = [ln for ln in out.splitlines() if ln.startswith(label)]
        assert f"{value:.1f} nT" in line and f"{rate:+.1f} nT/yr" in line
    (line,) = [ln for ln in out.splitlines() if ln.startswith("D  declination")]
    assert f"{e.D / deg:+.4f}" in line and "'/yr" in line and " E)" in line
    for label in ("Y  east", "H  horizontal", "I  inclination"):
        assert label in out


def test_point_with_decimal_year_equals_date(capsys):
    _, by_date, _ = _run(capsys, "igrf", "--lat-deg", "58.4", "--lon-deg", "15.6", "--date", "2026-12-12")
    _, by_year, _ = _run(capsys, "igrf", "--lat-deg", "58.4", "--lon-deg", "15.6", "--year", "2026.945205479")
    assert by_date.splitlines()[2:] == by_year.splitlines()[2:]


def test_point_at_pole_and_extrapolation_warning(capsys):
    rc, out, _ = _run(capsys, "igrf", "--lat-deg", "-90", "--lon-deg", "0", "--year", "2032", "--allow-extrapolation")
    assert rc == 0 and "nan" not in out.lower() and "extrapolated" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--lat-deg", "95", "--lon-deg", "0", "--year", "2020"], "--lat-deg must be within -90..90"),
        (["--lat-deg", "nan", "--lon-deg", "0", "--year", "2020"], "--lat-deg"),
        (["--lat-deg", "10", "--lon-deg", "0", "--year", "1899"], "1900.0 to 2030.0"),
        (["--lat-deg", "10", "--lon-deg", "0", "--year", "2031"], "--allow-extrapolation"),
        (["--lat-deg", "10", "--lon-deg", "0", "--date", "2026-02-30"], "not a date"),
        (["--lat-deg", "10", "--lon-deg", "0"], "--date"),
        (["--lat-deg", "10", "--year", "2020"], "--lon-deg"),
        (["--lat-deg", "10", "--lon-deg", "0", "--year", "2020", "--alt-m=-5e5"], "--alt-m"),
        (["--points", "x.csv"], "--out"),
        (["--lat-deg", "10", "--lon-deg", "0", "--year", "2020", "--out", "o.csv"], "--points"),
    ],
)
def test_point_errors(capsys, argv, message):
    rc, out, err = _run(capsys, "igrf", *argv)
    assert rc == 2 and out == ""
    assert err.startswith("sahrs: error: ") and message in err and err.count("\n") == 1


def test_date_and_year_are_exclusive(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["igrf", "--lat-deg", "1", "--lon-deg", "1", "--date", "2020-01-01", "--year", "2020"])
    assert exc.value.code == 2
    assert "not allowed with" in capsys.readouterr().err


def _write(path, header, rows):
    with open(path, "w", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for row in rows:
            fh.write(",".join(str(v) for v in row) + "\n")


GOOD = [
    (2026.95, 58.4, 15.6, 3000.0, "linkoping"),
    (1997.5, -90.0, 0.0, 0.0, "south pole"),
    (1900.0, 90.0, 540.0, 100000.0, "north pole"),
    (2030.0, -23.5, -43.7, 700.0, "sao paulo"),
]


def test_batch_writes_every_row(capsys, tmp_path):
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    _write(src, ["decimal_year", "lat_deg", "lon_deg", "alt_m", "name"], GOOD)
    rc, out, err = _run(capsys, "igrf", "--points", str(src), "--out", str(dst))
    assert rc == 0 and err == "" and "4 points" in out
    with open(dst, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["decimal_year", "lat_deg", "lon_deg", "alt_m", "name", "X_nT", "Y_nT", "Z_nT", "F_nT", "D_deg", "I_deg"]
    for row, (year, lat, lon, alt, name) in zip(rows, GOOD):
        assert row["name"] == name
        b = igrf.field_ned(lat * deg, lon * deg, alt, year)
        got = np.array([float(row[c]) for c in ("X_nT", "Y_nT", "Z_nT")])
        np.testing.assert_allclose(got, b, atol=1e-4)
        assert float(row["F_nT"]) == pytest.approx(np.linalg.norm(b), abs=1e-4)
        assert float(row["D_deg"]) == pytest.approx(math.degrees(math.atan2(b[1], b[0])), abs=1e-6)
        assert float(row["I_deg"]) == pytest.approx(math.degrees(math.atan2(b[2], math.hypot(b[0], b[1]))), abs=1e-6)


def test_batch_matches_official_values(capsys, tmp_path):
    """The NOAA geodetic check values through the CLI (official Fortran within 0.001 nT)."""
    from unit.test_igrf_accuracy import OFFICIAL

    rows = [r for r in OFFICIAL if r["coords"] == "geodetic"]
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    _write(src, ["decimal_year", "lat_deg", "lon_deg", "alt_m"],
           [(r["decimal_year"], r["lat_deg"], r["lon_deg"], float(r["alt_or_radius_km"]) * 1000) for r in rows])
    assert _run(capsys, "igrf", "--points", str(src), "--out", str(dst))[0] == 0
    with open(dst, newline="") as fh:
        out = list(csv.DictReader(fh))
    for r, o in zip(rows, out, strict=True):
        for c in "XYZ":
            assert abs(float(o[f"{c}_nT"]) - float(r[f"{c}_igrf14f"])) <= 0.001


@pytest.mark.parametrize(
    "header, bad_row, message",
    [
        (None, (2020.0, 91.0, 0.0, 0.0), "line 4 (data row 3), column 'lat_deg': latitude 91 is beyond +-90"),
        (None, (2020.0, "nan", 0.0, 0.0), "data row 3), column 'lat_deg': empty cell or not a finite number"),
        (None, (2020.0, 10.0, "", 0.0), "column 'lon_deg': empty cell"),
        (None, (1899.5, 10.0, 0.0, 0.0), "column 'decimal_year': year 1899.5 is outside IGRF-14's span"),
        (None, (2031.0, 10.0, 0.0, 0.0), "--allow-extrapolation"),
        (None, (2020.0, 10.0, 0.0, -2e5), "column 'alt_m': height"),
        (None, (2020.0, "north", 0.0, 0.0), "lat_deg"),
        (["decimal_year", "lat_deg", "alt_m"], (2020.0, 10.0, 0.0), "lon_deg"),
    ],
)
def test_batch_bad_rows(capsys, tmp_path, header, bad_row, message):
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    header = header or ["decimal_year", "lat_deg", "lon_deg", "alt_m"]
    good = [row[: len(header)] for row in GOOD[:2]]
    _write(src, header, good + [bad_row] + good)
    rc, out, err = _run(capsys, "igrf", "--points", str(src), "--out", str(dst))
    assert rc == 2 and out == ""
    assert err.startswith("sahrs: error: ") and message in err and err.count("\n") == 1
    assert not dst.exists()
    assert list(tmp_path.iterdir()) == [src]  # no temporary file left either


def test_batch_error_keeps_previous_output(capsys, tmp_path):
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    dst.write_text("previous\n")
    _write(src, ["decimal_year", "lat_deg", "lon_deg", "alt_m"], [(2020.0, 100.0, 0.0, 0.0)])
    assert _run(capsys, "igrf", "--points", str(src), "--out", str(dst))[0] == 2
    assert dst.read_text() == "previous\n"


def test_batch_missing_or_empty_file(capsys, tmp_path):
    rc, _, err = _run(capsys, "igrf", "--points", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o.csv"))
    assert rc == 2 and "none.csv" in err
    src = tmp_path / "in.csv"
    _write(src, ["decimal_year", "lat_deg", "lon_deg", "alt_m"], [])
    rc, _, err = _run(capsys, "igrf", "--points", str(src), "--out", str(tmp_path / "o.csv"))
    assert rc == 2 and "no data rows" in err
    assert not (tmp_path / "o.csv").exists()


def test_info(capsys):
    rc, out, err = _run(capsys, "info")
    assert rc == 0 and err == ""
    import numba

    assert out.startswith("sahrs ") and f"numpy {np.__version__}" in out and f"numba {numba.__version__}" in out
    assert "optional extras:" in out and "plot" in out
    assert "IGRF-14, valid 1900.0 to 2030.0" in out and igrf.TABLE_SHA256 in out
