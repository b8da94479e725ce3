"""IGRF-14 geomagnetic main-field model (paper §4): the reference field b_IGRF^N.

The potential is the spherical-harmonic series of the paper,

    V(r, theta, phi) = a sum_{n=1}^{N} (a/r)^{n+1} sum_{m=0}^{n}
                       (g_n^m cos(m phi) + h_n^m sin(m phi)) P_n^m(cos theta),

with Schmidt semi-normalized Legendre functions, a = 6371.2 km, N = 13 (10 before
2000), and the field is B = -grad V, rotated from geocentric to geodetic (WGS84)
North-East-Down. Coefficients come from the packaged IAGA table (parsed lazily at the
first call), linear in time between the 5-year epochs and extrapolated with the
secular variation after 2025.0; valid 1900.0 to 2030.0. Details: ``docs/igrf.md``.

Main entry points
-----------------
:func:`field_ned`            arrays, broadcasting, parallel compiled kernel
:func:`field_ned_point`      one point per call (the estimator's per-sample call)
:func:`magnetic_elements`    X, Y, Z, H, F, D, I and their annual rates
:func:`decimal_year_from_date`

Inputs in radians and metres, outputs in nT (angles in radians).
"""

from sahrs.igrf.coefficients import (
    EXTRAPOLATION_LIMIT,
    MAX_DEGREE,
    MODEL_NAME,
    TABLE_SHA256,
    VALID_SPAN,
    coefficients_at,
    load_table,
)
from sahrs.igrf.model import (
    MIN_ALTITUDE_M,
    MagneticElements,
    decimal_year_from_date,
    field_geocentric,
    field_ned,
    field_ned_point,
    geocentric_from_geodetic,
    geodetic_from_geocentric,
    magnetic_elements,
    potential,
)
from sahrs.igrf._kernels import REFERENCE_RADIUS_KM, WGS84_A_KM, WGS84_INV_F

from sahrs.igrf import model as _model

__all__ = [
    "MODEL_NAME",
    "VALID_SPAN",
    "EXTRAPOLATION_LIMIT",
    "MAX_DEGREE",
    "TABLE_SHA256",
    "REFERENCE_RADIUS_KM",
    "WGS84_A_KM",
    "WGS84_INV_F",
    *_model.__all__,
    "coefficients_at",
    "load_table",
]
