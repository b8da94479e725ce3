"""IGRF-14 physical and numerical properties: B = -grad V by finite differences, poles,
scalar/vector agreement, longitude wrap, continuity at epochs, intensity bounds,
geodetic <-> geocentric conversion, shapes and input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import deg, nT
from hypothesis import given, settings
from hypothesis import strategies as st

from sahrs import igrf
from sahrs.errors import InputError

A_KM = igrf.WGS84_A_KM
E2 = 1.0 - (1.0 - 1.0 / igrf.WGS84_INV_F) ** 2

SETTINGS = settings(derandomize=True, max_examples=60, deadline=None, database=None)
lat_st = st.floats(-89.9, 89.9).map(lambda d: d * deg)
lat_any = st.floats(-90.0, 90.0).map(lambda d: d * deg)
lon_st = st.floats(-180.0, 180.0).map(lambda d: d * deg)
alt_st = st.floats(0.0, 600e3)
year_st = st.floats(1900.0, 2030.0)


def _radii(lat, alt_m):
    """Meridian and prime-vertical radii of curvature plus height (m)."""
    s2 = math.sin(lat) ** 2
    a = A_KM * 1e3
    n = a / math.sqrt(1.0 - E2 * s2)
    m = a * (1.0 - E2) / (1.0 - E2 * s2) ** 1.5
    return m + alt_m, n + alt_m


@SETTINGS
@given(lat_st, lon_st, alt_st, year_st)
def test_field_is_minus_gradient_of_potential(lat, lon, alt, year):
    """Central differences of V in geodetic North, East, Down steps of ~5 m."""
    rm, rn = _radii(lat, alt)
    dn, de, dh = 5.0, 5.0, 5.0
    dlat, dlon = dn / rm, de / (rn * math.cos(lat))
    v = igrf.potential(
        np.array([lat + dlat, lat - dlat, lat, lat, lat, lat]),
        np.array([lon, lon, lon + dlon, lon - dlon, lon, lon]),
        np.array([alt, alt, alt, alt, alt + dh, alt - dh]),
        year,
    )
    grad_minus = np.array([-(v[0] - v[1]) / (2 * dn), -(v[2] - v[3]) / (2 * de), (v[4] - v[5]) / (2 * dh)])
    b = igrf.field_ned(lat, lon, alt, year)
    np.testing.assert_allclose(b, grad_minus, atol=2e-3 * nT)


@SETTINGS
@given(lat_any, lon_st, alt_st, year_st)
def test_scalar_and_vectorized_agree(lat, lon, alt, year):
    b1 = igrf.field_ned_point(lat, lon, alt, year)
    b2 = igrf.field_ned(np.array([lat, 0.3]), np.array([lon, 0.1]), np.array([alt, 0.0]), year)[0]
    b3 = igrf.field_ned(lat, lon, alt, np.array([year]))[0]
    np.testing.assert_allclose(b1, b2, atol=1e-9 * nT)
    np.testing.assert_allclose(b1, b3, atol=1e-9 * nT)
    e = igrf.magnetic_elements(lat, lon, alt, year)
    np.testing.assert_allclose([e.X, e.Y, e.Z], b1, atol=1e-9 * nT)


def test_parallel_batch_equals_serial_points(rng):
    n = 6000  # above the parallel threshold
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    alt = rng.uniform(0, 1e5, n)
    year = rng.uniform(1900, 2030, n)
    b = igrf.field_ned(lat, lon, alt, year)  # many years: one coefficient set each
    for i in range(0, n, 97):
        np.testing.assert_allclose(b[i], igrf.field_ned_point(lat[i], lon[i], alt[i], year[i]), atol=1e-9)
    b1 = igrf.field_ned(lat, lon, alt, 2026.95)
    for i in range(0, n, 97):
        np.testing.assert_allclose(b1[i], igrf.field_ned_point(lat[i], lon[i], alt[i], 2026.95), atol=1e-9)


@SETTINGS
@given(lat_any, st.floats(-180.0, 180.0), alt_st, year_st)
def test_longitude_wraps(lat, lon_deg, alt, year):
    lons = np.array([lon_deg, lon_deg + 360.0, lon_deg - 360.0, lon_deg + 720.0]) * deg
    b = igrf.field_ned(lat, lons, alt, year)
    np.testing.assert_allclose(b, np.broadcast_to(b[0], b.shape), atol=1e-6 * nT)


def test_longitude_wrap_named_values():
    b = igrf.field_ned(0.7, np.array([-180.0, 180.0, 540.0]) * deg, 1000.0, 2026.95)
    np.testing.assert_allclose(b[1], b[0], atol=1e-6 * nT)
    np.testing.assert_allclose(b[2], b[0], atol=1e-6 * nT)


@pytest.mark.parametrize("epoch", np.arange(1905.0, 2030.1, 5.0))
def test_continuous_at_epochs(rng, epoch):
    lat = np.arcsin(rng.uniform(-1, 1, 50))
    lon = rng.uniform(-np.pi, np.pi, 50)
    alt = rng.uniform(0, 5e5, 50)
    eps = 1e-9
    lo = igrf.field_ned(lat, lon, alt, epoch - eps, allow_extrapolation=True)
    at = igrf.field_ned(lat, lon, alt, epoch, allow_extrapolation=True)
    hi = igrf.field_ned(lat, lon, alt, epoch + eps, allow_extrapolation=True)
    assert np.abs(lo - at).max() < 1e-4 * nT and np.abs(hi - at).max() < 1e-4 * nT


def _surface_range(years, step_deg=1.0):
    lat, lon = np.meshgrid(np.arange(-90.0, 90.1, step_deg) * deg, np.arange(-180.0, 180.0, step_deg) * deg, indexing="ij")
    lo, hi = np.inf, 0.0
    for year in years:
        f = np.linalg.norm(igrf.field_ned(lat, lon, 0.0, float(year)), axis=-1)
        lo, hi = min(lo, f.min()), max(hi, f.max())
    return lo, hi


def test_surface_intensity_bounds():
    """F on the ellipsoid (1-degree grid): within 22,000-67,000 nT for 2010-2027.

    Over the whole span the model leaves that band, as the real field did: the maximum
    passed 67,000 nT before 2009, the field was ~7 % stronger in 1900 (maximum 69,400 nT south of Australia) and the South Atlantic
    Anomaly deepens by ~33 nT/yr (minimum 21,900 nT in 2030).
    """
    lo, hi = _surface_range([*range(2010, 2028, 3), 2027])
    assert 22_000 * nT < lo < 22_100 * nT and 66_900 * nT < hi < 67_000 * nT
    lo, hi = _surface_range(range(1900, 2031, 10), step_deg=2.0)
    assert 21_800 * nT < lo < 22_000 * nT and 69_000 * nT < hi < 69_500 * nT


@SETTINGS
@given(lat_any, lon_st, st.floats(2010.0, 2027.0))
def test_surface_intensity_random(lat, lon, year):
    f = np.linalg.norm(igrf.field_ned_point(lat, lon, 0.0, year))
    assert 22_000 * nT <= f <= 67_000 * nT


@pytest.mark.parametrize("pole", [90.0, -90.0])
@pytest.mark.parametrize("year", [1900.0, 1997.5, 2026.95, 2030.0])
def test_poles_are_the_limit_of_nearby_latitudes(pole, year):
    """At exactly +-90 deg the East component is finite and equals its limit along the
    meridian; approaching from 1e-3, 1e-5, 1e-7 deg the difference shrinks linearly."""
    lons = np.array([0.0, 15.6, 90.0, -120.0, 180.0]) * deg
    at = igrf.field_ned(pole * deg, lons, 10_000.0, year)
    assert np.all(np.isfinite(at))
    errs = []
    for d in (1e-3, 1e-5, 1e-7):
        near = igrf.field_ned((pole - math.copysign(d, pole)) * deg, lons, 10_000.0, year)
        errs.append(np.abs(near - at).max())
    assert errs[2] < 1e-3 * nT and errs[1] < 2e-2 * nT
    assert errs[0] > 10 * errs[1] > 100 * errs[2] * 0.9
    # The horizontal field at a pole is one vector: in the frame of meridian lon it is
    # the lon-0 vector rotated by +lon (north pole) or -lon (south pole); Z is unique.
    c = at[:, 0] + 1j * at[:, 1]
    sign = 1.0 if pole > 0 else -1.0
    np.testing.assert_allclose(c, c[0] * np.exp(1j * sign * lons), atol=1e-6 * nT)
    np.testing.assert_allclose(at[:, 2], at[0, 2], atol=1e-6 * nT)
    p = igrf.field_ned_point(pole * deg, 15.6 * deg, 10_000.0, year)
    np.testing.assert_allclose(p, at[1], atol=1e-9 * nT)


def test_pole_elements_are_finite():
    e = igrf.magnetic_elements(np.array([90.0, -90.0]) * deg, 0.3, 0.0, 2026.95)
    for name in ("X", "Y", "Z", "H", "F", "D", "I", "X_rate", "Y_rate", "Z_rate", "D_rate", "I_rate"):
        assert np.all(np.isfinite(getattr(e, name))), name


@SETTINGS
@given(lat_any, st.floats(-100e3, 3000e3))
def test_geodetic_geocentric_round_trip(lat, alt):
    lat_gc, r = igrf.geocentric_from_geodetic(lat, alt)
    back_lat, back_alt = igrf.geodetic_from_geocentric(lat_gc, r)
    assert abs(back_alt - alt) < 1e-6
    assert abs(back_lat - lat) * 6.4e6 < 1e-6
    # Cartesian check of the forward conversion.
    a = A_KM * 1e3
    n = a / math.sqrt(1 - E2 * math.sin(lat) ** 2)
    p, z = (n + alt) * math.cos(lat), (n * (1 - E2) + alt) * math.sin(lat)
    assert abs(r - math.hypot(p, z)) < 1e-6 and abs(lat_gc - math.atan2(z, p)) < 1e-13


def test_geodetic_field_is_rotated_geocentric_field(rng):
    lat = np.arcsin(rng.uniform(-1, 1, 200))
    lon = rng.uniform(-np.pi, np.pi, 200)
    alt = rng.uniform(0, 8e5, 200)
    lat_gc, r = igrf.geocentric_from_geodetic(lat, alt)
    gc = igrf.field_geocentric(lat_gc, lon, r / 1000.0, 2015.3)
    delta = lat - lat_gc  # rotation from the geocentric to the geodetic vertical
    x = gc[:, 0] * np.cos(delta) + gc[:, 2] * np.sin(delta)
    z = gc[:, 2] * np.cos(delta) - gc[:, 0] * np.sin(delta)
    np.testing.assert_allclose(igrf.field_ned(lat, lon, alt, 2015.3), np.stack([x, gc[:, 1], z], -1), atol=1e-8)


def test_rates_are_time_derivatives():
    lat, lon, alt = 58.4 * deg, 15.6 * deg, 3000.0
    for year in (1923.4, 1997.5, 2012.0, 2027.0):
        e = igrf.magnetic_elements(lat, lon, alt, year)
        dt = 0.01
        ep, em = (igrf.magnetic_elements(lat, lon, alt, year + s * dt) for s in (1, -1))
        for name in ("X", "Y", "Z", "H", "F"):
            fd = (getattr(ep, name) - getattr(em, name)) / (2 * dt)
            assert abs(getattr(e, f"{name}_rate") - fd) < 1e-4, name
        for name in ("D", "I"):
            fd = (getattr(ep, name) - getattr(em, name)) / (2 * dt)
            assert abs(getattr(e, f"{name}_rate") - fd) < 1e-9, name


def test_elements_definitions():
    e = igrf.magnetic_elements(58.4 * deg, 15.6 * deg, 3000.0, 2026.95)
    assert isinstance(e.F, float)
    assert e.H == pytest.approx(math.hypot(e.X, e.Y))
    assert e.F == pytest.approx(math.sqrt(e.X**2 + e.Y**2 + e.Z**2))
    assert e.D == pytest.approx(math.atan2(e.Y, e.X)) and e.I == pytest.approx(math.atan2(e.Z, e.H))
    # Linkoping, 2026: declination about +7 deg (east), dip about 73 deg.
    assert 5 * deg < e.D < 9 * deg and 71 * deg < e.I < 75 * deg


def test_shapes_broadcast():
    lat = np.linspace(-1.5, 1.5, 4)[:, None]
    lon = np.linspace(-3, 3, 5)[None, :]
    b = igrf.field_ned(lat, lon, 0.0, 2020.0)
    assert b.shape == (4, 5, 3)
    years = np.array([1950.0, 2000.0, 2020.0, 2029.0, 1950.0])
    b2 = igrf.field_ned(lat, lon, 0.0, years)
    assert b2.shape == (4, 5, 3)
    for j, year in enumerate(years):
        np.testing.assert_allclose(b2[:, j], igrf.field_ned(lat[:, 0], lon[0, j], 0.0, year), atol=1e-9)
    np.testing.assert_allclose(b2[:, 2], b[:, 2], atol=1e-9)
    assert igrf.field_ned(0.1, 0.2, 0.0, 2020.0).shape == (3,)
    assert igrf.field_ned(np.zeros(0), 0.0, 0.0, 2020.0).shape == (0, 3)
    e = igrf.magnetic_elements(lat, lon, 0.0, years)
    assert e.F.shape == (4, 5) and e.D_rate.shape == (4, 5)
    assert igrf.potential(lat, lon, 0.0, 2020.0).shape == (4, 5)


def test_inputs_not_mutated():
    lat = np.array([0.1, 0.2])
    lon = np.array([0.3, 0.4])
    igrf.field_ned(lat, lon, 0.0, 2020.0)
    np.testing.assert_array_equal(lat, [0.1, 0.2])
    np.testing.assert_array_equal(lon, [0.3, 0.4])


@pytest.mark.parametrize(
    "args, message",
    [
        ((1.6, 0.0, 0.0), "latitude"),
        ((np.array([0.0, np.nan]), 0.0, 0.0), r"latitude.*index 1"),
        ((0.0, np.inf, 0.0), "longitude"),
        ((0.0, 0.0, np.nan), "altitude"),
        ((0.0, 0.0, -200e3), "altitude"),
    ],
)
def test_bad_positions_are_clear_errors(args, message):
    with pytest.raises(InputError, match=message):
        igrf.field_ned(*args, 2020.0)
    if np.ndim(args[0]) == 0:
        with pytest.raises(InputError, match=message):
            igrf.field_ned_point(*args, 2020.0)


def test_shapes_that_do_not_broadcast():
    with pytest.raises(InputError, match="broadcast"):
        igrf.field_ned(np.zeros(3), np.zeros(4), 0.0, 2020.0)


def test_point_accepts_ints_and_numpy_scalars():
    a = igrf.field_ned_point(0, 0, 0, 2020)
    b = igrf.field_ned_point(np.float64(0.0), np.float32(0.0), np.int64(0), np.float64(2020.0))
    np.testing.assert_allclose(a, b)
    assert a is not igrf.field_ned_point(0, 0, 0, 2020)  # a new array each call


def test_non_numeric_inputs_are_input_errors():
    with pytest.raises(InputError, match="lat must be numbers"):
        igrf.field_ned("north", 0.0, 0.0, 2020.0)
    with pytest.raises(InputError, match="year must be"):
        igrf.field_ned(0.0, 0.0, 0.0, "next year")
    with pytest.raises(InputError, match="year must be"):
        igrf.field_ned_point(0.0, 0.0, 0.0, "soon")


def test_per_point_years_equal_per_date_calls(rng):
    """Arrays of years (each point its own date, coefficients interpolated in the
    kernel) give the same field, rates and truncation as one call per date."""
    n = 300
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    alt = rng.uniform(0, 5e5, n)
    year = np.concatenate([rng.uniform(1900, 2030, n - 4), [1995.0, 2000.0, 2025.0, 2030.0]])
    for max_degree in (None, 10):
        b = igrf.field_ned(lat, lon, alt, year, max_degree=max_degree)
        e = igrf.magnetic_elements(lat, lon, alt, year, max_degree=max_degree)
        for i in range(0, n, 13):
            np.testing.assert_allclose(b[i], igrf.field_ned(lat[i], lon[i], alt[i], year[i], max_degree=max_degree), atol=1e-9)
            ei = igrf.magnetic_elements(lat[i], lon[i], alt[i], year[i], max_degree=max_degree)
            np.testing.assert_allclose([e.X_rate[i], e.Y_rate[i], e.Z_rate[i]], [ei.X_rate, ei.Y_rate, ei.Z_rate], atol=1e-12)
    gc = igrf.field_geocentric(lat, lon, 7000.0, year)
    pv = igrf.potential(lat, lon, alt, year)
    for i in range(0, n, 29):
        np.testing.assert_allclose(gc[i], igrf.field_geocentric(lat[i], lon[i], 7000.0, year[i]), atol=1e-9)
        assert pv[i] == pytest.approx(float(igrf.potential(lat[i], lon[i], alt[i], year[i])), abs=1e-6)


@pytest.mark.parametrize("n", [1, 31, 32, 33, 95, 5000])
def test_blocked_batch_equals_point_by_point(rng, n):
    """The batch kernels (blocks of points with the points innermost, then point by
    point for a remainder) give every point's field as the single-point kernel, poles
    included, at one date, for runs of equal years, with truncation, and for rates
    (a one-point call runs the single-point kernel)."""
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lat[:: max(1, n // 4)] = np.pi / 2
    lon = rng.uniform(-np.pi, np.pi, n)
    alt = rng.uniform(0, 5e5, n)
    runs = np.repeat(rng.uniform(1900, 2030, n // 40 + 1), 40)[:n]
    for year in (2026.95, runs):
        for max_degree in (None, 10):
            b = igrf.field_ned(lat, lon, alt, year, max_degree=max_degree)
            years = np.broadcast_to(year, (n,))
            ref = [igrf.field_ned(a, o, h, y, max_degree=max_degree) for a, o, h, y in zip(lat, lon, alt, years)]
            np.testing.assert_allclose(b, ref, atol=1e-9 * nT, rtol=0)
        rate = igrf.magnetic_elements(lat, lon, alt, year)
        for i in range(0, n, 7):
            ri = igrf.magnetic_elements(lat[i], lon[i], alt[i], float(np.broadcast_to(year, (n,))[i]))
            np.testing.assert_allclose([rate.X_rate[i], rate.Y_rate[i], rate.Z_rate[i]],
                                       [ri.X_rate, ri.Y_rate, ri.Z_rate], atol=1e-12, rtol=0)
