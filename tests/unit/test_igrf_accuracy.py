"""IGRF-14 against authorities: published check values and an independent
high-precision transliteration of the official algorithm (scripts/build_igrf_reference.py)."""

from __future__ import annotations

import csv
import datetime as dt
from pathlib import Path

import numpy as np
import pytest
from conftest import deg, nT

from sahrs import igrf

DATA = Path(__file__).resolve().parents[1] / "data"


def _rows(name):
    with open(DATA / name, newline="") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    return list(csv.DictReader(lines))


OFFICIAL = _rows("igrf_official_values.csv")
GEOCENTRIC = [r for r in OFFICIAL if r["coords"] == "geocentric"]
NOAA = [r for r in OFFICIAL if r["source"].startswith("NOAA")]
NOAA_1995_2000 = [r for r in NOAA if 1995.0 <= float(r["decimal_year"]) < 2000.0]
NOAA_OTHER = [r for r in NOAA if r not in NOAA_1995_2000]


def _vec(row, suffix):
    return np.array([float(row[f"{c}_{suffix}"]) for c in "XYZ"])


def _ours(row, **kw):
    year = float(row["decimal_year"])
    lat = float(row["lat_deg"]) * deg
    lon = float(row["lon_deg"]) * deg
    km = float(row["alt_or_radius_km"])
    if row["coords"] == "geocentric":
        return igrf.field_geocentric(lat, lon, km, year, **kw)
    return igrf.field_ned(lat, lon, km * 1000.0, year, **kw)


def test_official_file_is_complete():
    assert len(OFFICIAL) == 89
    assert len(GEOCENTRIC) == 10 and len(NOAA) == 78 and len(NOAA_1995_2000) == 3


@pytest.mark.parametrize("row", GEOCENTRIC, ids=lambda r: f"{r['decimal_year']}-r{r['alt_or_radius_km']}")
def test_iaga_geocentric_values_match_official_fortran(row):
    err = np.abs(_ours(row) - _vec(row, "igrf14f")).max()
    assert err <= 0.01 * nT


@pytest.mark.parametrize("row", OFFICIAL, ids=lambda r: f"{r['coords']}-{r['date']}-{r['lat_deg']}")
def test_every_official_row_matches_official_fortran(row):
    # The Fortran columns are given to 1e-6 nT: we agree far inside the 0.01 nT bar.
    assert np.abs(_ours(row) - _vec(row, "igrf14f")).max() <= 0.001 * nT


def test_iaga_published_values_within_their_resolution():
    # The published values (2 decimals) of the IAGA reference code agree with ours
    # within 0.01 nT, except its 2025 radius-6900 km case, computed by the reference
    # code with a preliminary 2025 model: the official Fortran differs there by 0.077 nT
    # just as we do (and we match the Fortran within 0.001 nT, test above).
    for row in GEOCENTRIC:
        err = np.abs(_ours(row) - _vec(row, "exp")).max()
        fortran = float(row["max_abs_diff_nT"])
        if row["decimal_year"].startswith("2025"):
            assert fortran > 0.05 and abs(err - fortran) < 0.001
        else:
            assert err <= 0.01 * nT


def test_gmt_2030_geodetic_value():
    (row,) = [r for r in OFFICIAL if r["date"] == "2030-01-01"]
    assert np.abs(_ours(row) - _vec(row, "exp")).max() <= 0.002 * nT


@pytest.mark.parametrize("row", NOAA_OTHER, ids=lambda r: f"{r['source'].split(':')[-1].strip()}-{r['date']}")
def test_noaa_calculator_outside_1995_2000(row):
    """Within the calculator's 0.1 nT resolution, or as close as the official Fortran.

    Four Addis Ababa rows (dates xxxx-08-02) differ from the official Fortran itself by
    0.10-0.14 nT (column max_abs_diff_nT); test_noaa_outliers_are_a_date_offset shows
    why. Every other row is within 0.1 nT.
    """
    err = np.abs(_ours(row) - _vec(row, "exp")).max()
    fortran = float(row["max_abs_diff_nT"])
    assert err <= max(0.1 * nT, fortran + 0.001 * nT)
    if fortran <= 0.1:
        assert err <= 0.1 * nT


def test_noaa_outliers_are_a_date_offset():
    """The rows off by more than 0.1 nT are matched within 0.05 nT by the same point
    evaluated less than one day later: the calculator was given a slightly different
    time than the listed date (the field changes by up to 0.25 nT a day there)."""
    outliers = [r for r in NOAA_OTHER if float(r["max_abs_diff_nT"]) > 0.1]
    assert len(outliers) == 4
    for row in outliers:
        year = float(row["decimal_year"]) + np.linspace(0.0, 1.0, 97) / 365.0
        b = igrf.field_ned(float(row["lat_deg"]) * deg, float(row["lon_deg"]) * deg,
                           float(row["alt_or_radius_km"]) * 1e3, year)
        err = np.abs(b - _vec(row, "exp")).max(axis=1)
        assert err[0] > 0.1 * nT and err.min() < 0.05 * nT


@pytest.mark.parametrize("row", NOAA_1995_2000, ids=lambda r: r["date"])
def test_noaa_1995_2000_drops_degrees_11_to_13(row):
    """Between 1995 and 2000 the NOAA calculator differs from the official model by
    5-23 nT: it truncates the expansion at degree 10 (the 1995 model's degree) instead
    of letting degrees 11-13 ramp in linearly towards the 2000 model. Truncating our
    model at degree 10 reproduces the calculator within its resolution."""
    full = _ours(row)
    truncated = _ours(row, max_degree=10)
    noaa = _vec(row, "exp")
    assert np.abs(full - _vec(row, "igrf14f")).max() <= 0.001 * nT  # official algorithm
    assert np.abs(full - noaa).max() > 5.0 * nT  # the calculator differs ...
    assert np.abs(truncated - noaa).max() <= 0.1 * nT  # ... by dropping degrees 11-13


def test_noaa_dates_are_decimal_years():
    for row in NOAA:
        year = igrf.decimal_year_from_date(dt.date.fromisoformat(row["date"]))
        assert abs(year - float(row["decimal_year"])) < 1e-6


# Independent high-precision reference (mpmath, exact constants, official algorithm).
REFERENCE = np.genfromtxt(DATA / "igrf_reference_mp.csv", delimiter=",", names=True, skip_header=2)


def _reference_inputs():
    r = REFERENCE
    return r["lat_deg"] * deg, r["lon_deg"] * deg, r["alt_m"], r["decimal_year"]


def test_reference_covers_the_domain():
    r = REFERENCE
    assert len(r) == 1000
    assert r["decimal_year"].min() == 1900.0 and r["decimal_year"].max() == 2030.0
    assert np.sum(np.abs(r["lat_deg"]) == 90.0) >= 40  # poles exactly
    assert np.sum((r["decimal_year"] >= 1995) & (r["decimal_year"] < 2000)) >= 20
    assert r["alt_m"].min() == 0.0 and r["alt_m"].max() >= 800e3


def test_against_high_precision_reference():
    """Bar: 0.01 nT anywhere, poles included. We hold 1e-6 nT (double rounding),
    so that any change of the algorithm shows."""
    b = igrf.field_ned(*_reference_inputs())
    ref = np.stack([REFERENCE["X_nT"], REFERENCE["Y_nT"], REFERENCE["Z_nT"]], axis=-1)
    err = np.abs(b - ref).max(axis=1)
    assert err.max() <= 1e-6 * nT
    poles = np.abs(REFERENCE["lat_deg"]) == 90.0
    assert np.all(np.isfinite(b[poles])) and err[poles].max() <= 1e-6 * nT


def test_secular_variation_against_reference():
    e = igrf.magnetic_elements(*_reference_inputs())
    ours = np.stack([e.X_rate, e.Y_rate, e.Z_rate], axis=-1)
    ref = np.stack([REFERENCE[f"{c}_rate_nT_yr"] for c in "XYZ"], axis=-1)
    assert np.abs(ours - ref).max() <= 1e-6 * nT


def test_point_path_against_reference():
    lat, lon, alt, year = _reference_inputs()
    ref = np.stack([REFERENCE["X_nT"], REFERENCE["Y_nT"], REFERENCE["Z_nT"]], axis=-1)
    for i in range(0, len(lat), 7):
        b = igrf.field_ned_point(lat[i], lon[i], alt[i], year[i])
        assert np.abs(b - ref[i]).max() <= 1e-6 * nT


def test_scalar_arguments_equal_the_batch_path():
    """field_ned with Python floats takes the single-point path: the same field as the
    array path to 1e-9 nT at every reference point, and the same errors."""
    from sahrs.errors import InputError, OutOfRangeError

    lat, lon, alt, year = _reference_inputs()
    batch = igrf.field_ned(lat, lon, alt, year)
    for i in range(len(lat)):
        b = igrf.field_ned(float(lat[i]), float(lon[i]), float(alt[i]), float(year[i]))
        assert b.shape == (3,)
        assert np.abs(b - batch[i]).max() <= 1e-9 * nT
    np.testing.assert_allclose(igrf.field_ned(1, 0, 0, 2020), igrf.field_ned(np.array(1.0), 0.0, 0.0, 2020.0),
                               atol=1e-9 * nT, rtol=0)
    for args, error in (((2.0, 0.0, 0.0, 2020.0), InputError), ((0.1, float("nan"), 0.0, 2020.0), InputError),
                        ((0.1, 0.2, -2e5, 2020.0), InputError), ((0.1, 0.2, 0.0, 2031.0), OutOfRangeError),
                        ((0.1, 0.2, 0.0, float("nan")), OutOfRangeError)):
        with pytest.raises(error) as scalar:
            igrf.field_ned(*args)
        with pytest.raises(error) as array:
            igrf.field_ned(*(np.array([a]) for a in args))
        assert str(scalar.value).split(" (at index")[0] == str(array.value).split(" (at index")[0]
