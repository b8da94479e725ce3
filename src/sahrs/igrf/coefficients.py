"""The IGRF-14 coefficient table: parsing and time interpolation (paper §4).

The packaged file ``data/igrf14coeffs.txt`` is the official IAGA V-MOD table, one
row ``g/h n m`` per coefficient and one column per 5-year epoch (1900.0 ... 2025.0),
then the secular-variation column ``2025-30`` (nT/yr). It is read lazily, once, at the
first use (never at import time) and never transcribed by hand.

Time dependence (as the official Fortran ``igrf14syn``): between two epochs every
coefficient is linear in decimal year; after 2025.0 it is extrapolated with the
secular variation. Models before 2000.0 stop at degree 10: their degree 11-13
coefficients are zero, so between 1995.0 and 2000.0 those coefficients ramp linearly
from 0 to their 2000.0 values (the official algorithm; the NOAA web calculator drops
them instead, see ``docs/igrf.md``).
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from sahrs.errors import InputError, OutOfRangeError

__all__ = [
    "MODEL_NAME",
    "MAX_DEGREE",
    "VALID_SPAN",
    "EXTRAPOLATION_LIMIT",
    "TABLE_SHA256",
    "CoefficientTable",
    "load_table",
    "parse_table",
    "coefficients_at",
    "check_years",
]

MODEL_NAME = "IGRF-14"
#: Highest degree of the expansion (models from 2000.0 on).
MAX_DEGREE = 13
#: Decimal years in which the model is defined (official: 1900.0 to 2030.0).
VALID_SPAN = (1900.0, 2030.0)
#: Latest decimal year reachable with ``allow_extrapolation=True`` (secular variation
#: extrapolated 5 years beyond the official end; accuracy degrades by tens of nT/yr).
EXTRAPOLATION_LIMIT = 2035.0
#: sha256 of the packaged table (the same bytes as the IAGA release, Zenodo
#: doi:10.5281/zenodo.14218973).
TABLE_SHA256 = "8f8d88403028fc4ee92c4f38d97b46e0a87e2cfc496045b43c9e26c1d6b0903c"
_TABLE_NAME = "igrf14coeffs.txt"


@dataclass(frozen=True)
class CoefficientTable:
    """Schmidt semi-normalized Gauss coefficients of every epoch, in nT.

    Attributes
    ----------
    epochs : ndarray (E,)
        Decimal years of the main-field models, 1900.0, 1905.0, ..., 2025.0.
    gh : ndarray (E, 2, N+1, N+1)
        ``gh[e, 0, n, m]`` = g_n^m and ``gh[e, 1, n, m]`` = h_n^m (nT) at ``epochs[e]``;
        zero where a model stops at a lower degree (and h_n^0 = 0).
    sv : ndarray (2, N+1, N+1)
        Secular variation after the last epoch (nT/yr), same layout.
    degree : ndarray (E,) int
        Highest degree present in each epoch's model (10 before 2000.0, then 13).
    sv_degree : int
        Highest degree of the secular variation (8).
    sha256 : str
        Digest of the bytes parsed.
    slope : ndarray (E, 2, N+1, N+1)
        Time derivative (nT/yr) in the interval that starts at each epoch:
        ``(gh[e+1] - gh[e]) / 5``, and ``sv`` for the last epoch. The coefficients at
        a year t in interval e are ``gh[e] + (t - epochs[e]) * slope[e]``.
    interval_degree : ndarray (E,) int
        Highest degree needed in each interval (the larger of its two end models).
    """

    epochs: np.ndarray
    gh: np.ndarray
    sv: np.ndarray
    degree: np.ndarray
    sv_degree: int
    sha256: str
    slope: np.ndarray
    interval_degree: np.ndarray


def parse_table(text: str, sha256: str = "") -> CoefficientTable:
    """Parse the text of an IGRF coefficient table (the standard IAGA layout).

    Parameters
    ----------
    text : str
        The whole file: comment lines starting with ``#``, a header line starting with
        ``c/s``, the column line ``g/h n m 1900.0 ... 2025.0 2025-30``, then one row
        per coefficient.
    sha256 : str
        Digest of the bytes, recorded in the result.

    Returns
    -------
    CoefficientTable

    Raises
    ------
    InputError
        If the layout is not the expected one.
    """
    columns = None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#") or fields[0] == "c/s":
            continue
        if fields[0] == "g/h":
            columns = fields[3:]
            continue
        if columns is None:
            raise InputError(f"IGRF table line {lineno}: data before the 'g/h n m' header")
        if fields[0] not in ("g", "h") or len(fields) != 3 + len(columns):
            raise InputError(f"IGRF table line {lineno}: expected 'g|h n m' and {len(columns)} values")
        rows.append((fields[0], int(fields[1]), int(fields[2]), [float(v) for v in fields[3:]]))
    if columns is None or not rows:
        raise InputError("IGRF table: no 'g/h n m' header or no coefficient rows")
    if "-" not in columns[-1]:
        raise InputError("IGRF table: last column must be the secular variation (e.g. '2025-30')")
    epochs = np.array([float(c) for c in columns[:-1]])
    if np.any(np.diff(epochs) != 5.0):
        raise InputError("IGRF table: epochs are not 5 years apart")
    nmax = max(n for _, n, _, _ in rows)
    gh = np.zeros((len(epochs), 2, nmax + 1, nmax + 1))
    sv = np.zeros((2, nmax + 1, nmax + 1))
    degree = np.zeros(len(epochs), dtype=np.int64)
    sv_degree = 0
    seen = set()
    for kind, n, m, values in rows:
        if not (1 <= n <= nmax and 0 <= m <= n) or (kind == "h" and m == 0):
            raise InputError(f"IGRF table: invalid coefficient {kind} {n} {m}")
        if (kind, n, m) in seen:
            raise InputError(f"IGRF table: coefficient {kind} {n} {m} appears twice")
        seen.add((kind, n, m))
        k = 0 if kind == "g" else 1
        gh[:, k, n, m] = values[:-1]
        sv[k, n, m] = values[-1]
        nonzero = np.asarray(values[:-1]) != 0.0
        degree[nonzero] = np.maximum(degree[nonzero], n)
        if values[-1] != 0.0:
            sv_degree = max(sv_degree, n)
    expected = sum(2 * n + 1 for n in range(1, nmax + 1))
    if len(seen) != expected:
        raise InputError(f"IGRF table: {len(seen)} coefficients, expected {expected} to degree {nmax}")
    slope = np.concatenate([np.diff(gh, axis=0) / 5.0, sv[None]], axis=0)
    interval_degree = np.concatenate([np.maximum(degree[:-1], degree[1:]), degree[-1:]])
    for a in (epochs, gh, sv, degree, slope, interval_degree):
        a.setflags(write=False)
    return CoefficientTable(epochs, gh, sv, degree, sv_degree, sha256, slope, interval_degree)


@functools.lru_cache(maxsize=1)
def load_table() -> CoefficientTable:
    """The packaged IGRF-14 table, parsed at the first call and cached.

    Raises
    ------
    InputError
        If the packaged file is missing or its sha256 differs from :data:`TABLE_SHA256`.
    """
    ref = resources.files("sahrs.igrf") / "data" / _TABLE_NAME
    try:
        raw = ref.read_bytes()
    except FileNotFoundError:  # pragma: no cover - broken installation
        raise InputError(f"IGRF coefficient file missing from the installation: {ref}") from None
    digest = hashlib.sha256(raw).hexdigest()
    if digest != TABLE_SHA256:  # pragma: no cover - corrupted installation
        raise InputError(f"IGRF coefficient file {ref} is corrupt (sha256 {digest})")
    table = parse_table(raw.decode("ascii"), digest)
    if table.degree.max() != MAX_DEGREE or table.epochs[0] != VALID_SPAN[0]:
        raise InputError("IGRF coefficient file does not hold the IGRF-14 model")  # pragma: no cover
    return table


def interval_index(year, epochs):
    """Index e of the interval [epochs[e], epochs[e] + 5) holding each year; the last
    epoch for years from it on (secular variation). Years before the first epoch get 0."""
    i = np.floor((np.asarray(year, dtype=np.float64) - epochs[0]) / 5.0).astype(np.int64)
    return np.clip(i, 0, len(epochs) - 1)


def check_years(year, allow_extrapolation: bool = False) -> np.ndarray:
    """Validate decimal years; return them as a float64 array.

    Raises
    ------
    OutOfRangeError
        If a year is NaN or outside :data:`VALID_SPAN` (or beyond
        :data:`EXTRAPOLATION_LIMIT` with ``allow_extrapolation``).
    """
    try:
        y = np.asarray(year, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"year must be decimal years (numbers); got {year!r:.60}") from None
    lo, hi = VALID_SPAN[0], (EXTRAPOLATION_LIMIT if allow_extrapolation else VALID_SPAN[1])
    ok = (y >= lo) & (y <= hi)
    if not np.all(ok):
        bad = y[~ok].flat[0] if y.ndim else y
        raise OutOfRangeError(_year_message(float(bad), allow_extrapolation))
    return y


def _year_message(year: float, allow_extrapolation: bool) -> str:
    hi = EXTRAPOLATION_LIMIT if allow_extrapolation else VALID_SPAN[1]
    msg = f"{MODEL_NAME} is defined from {VALID_SPAN[0]:.1f} to {hi:.1f}; got decimal year {year!r}"
    if not allow_extrapolation and VALID_SPAN[1] < year <= EXTRAPOLATION_LIMIT:
        msg += f" (allow_extrapolation=True extends the secular variation to {EXTRAPOLATION_LIMIT:.1f})"
    return msg


def coefficients_at(year, allow_extrapolation: bool = False, max_degree: int | None = None):
    """Gauss coefficients and their rates of change at decimal years.

    Parameters
    ----------
    year : float or array_like (U,)
        Decimal years, within :data:`VALID_SPAN`.
    allow_extrapolation : bool
        Accept years up to :data:`EXTRAPOLATION_LIMIT` (secular variation).
    max_degree : int, optional
        Truncate the expansion at this degree (default: all degrees of the table).

    Returns
    -------
    gh : ndarray (U, 2, 14, 14)
        g (``[:, 0]``) and h (``[:, 1]``) in nT at each year (rank of ``year`` kept:
        a scalar year gives (2, 14, 14)).
    gh_rate : ndarray, same shape
        Their time derivatives in nT/yr (the interval's slope; at an epoch exactly,
        the slope of the interval that starts there; after 2025.0 the secular
        variation).
    degree : ndarray (U,) int (or int)
        Highest non-zero degree at each year (loops can stop there).

    Raises
    ------
    OutOfRangeError
        For a year outside the span.
    """
    y = check_years(year, allow_extrapolation)
    scalar = y.ndim == 0
    y = np.atleast_1d(y).ravel()
    tab = load_table()
    i = interval_index(y, tab.epochs)
    dt = (y - tab.epochs[i])[:, None, None, None]
    gh = tab.gh[i] + dt * tab.slope[i]
    rate = tab.slope[i].copy()
    degree = tab.interval_degree[i]
    if max_degree is not None:
        if not (1 <= int(max_degree) <= MAX_DEGREE):
            raise InputError(f"max_degree must be 1..{MAX_DEGREE}, got {max_degree}")
        k = int(max_degree)
        gh[:, :, k + 1 :, :] = 0.0
        rate[:, :, k + 1 :, :] = 0.0
        degree = np.minimum(degree, k)
    degree = degree.astype(np.int64)
    if scalar:
        return gh[0], rate[0], int(degree[0])
    return gh, rate, degree
