"""IGRF-14 coefficient table: integrity, parsing, time interpolation, validity span."""

from __future__ import annotations

import datetime as dt
import hashlib
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest
from conftest import SHARED, deg

from sahrs import igrf
from sahrs.errors import InputError, OutOfRangeError
from sahrs.igrf.coefficients import parse_table

SHA256 = "8f8d88403028fc4ee92c4f38d97b46e0a87e2cfc496045b43c9e26c1d6b0903c"


def _packaged_bytes():
    return (resources.files("sahrs.igrf") / "data" / "igrf14coeffs.txt").read_bytes()


def test_packaged_table_sha256():
    assert hashlib.sha256(_packaged_bytes()).hexdigest() == SHA256
    assert igrf.TABLE_SHA256 == SHA256 == igrf.load_table().sha256


def test_packaged_table_is_the_shared_release():
    shared = SHARED / "igrf" / "igrf14coeffs.txt"
    if not shared.exists():
        pytest.skip(f"shared IGRF data not found at {shared}")
    assert shared.read_bytes() == _packaged_bytes()


def test_table_structure():
    tab = igrf.load_table()
    np.testing.assert_array_equal(tab.epochs, np.arange(1900.0, 2025.1, 5.0))
    assert tab.gh.shape == (26, 2, 14, 14)
    assert list(tab.degree[tab.epochs < 2000]) == [10] * 20
    assert list(tab.degree[tab.epochs >= 2000]) == [13] * 6
    assert tab.sv_degree == 8
    assert np.all(tab.gh[:, 1, :, 0] == 0.0)  # no h_n^0
    assert np.all(tab.gh[:, :, 0, :] == 0.0)  # no degree 0
    # Spot values read from the file (first and last rows of the table).
    assert tab.gh[0, 0, 1, 0] == -31543.0 and tab.gh[-1, 0, 1, 0] == -29350.0 and tab.sv[0, 1, 0] == 12.6
    assert tab.gh[20, 1, 13, 13] == -0.9  # h 13 13 at 2000.0
    assert not tab.gh.flags.writeable


def test_table_rows_match_the_text():
    """Every number of the text lands in its (g/h, n, m, epoch) slot."""
    tab = igrf.load_table()
    checked = 0
    for line in _packaged_bytes().decode().splitlines():
        f = line.split()
        if not f or f[0] not in ("g", "h"):
            continue
        k, n, m = (0 if f[0] == "g" else 1), int(f[1]), int(f[2])
        np.testing.assert_array_equal(tab.gh[:, k, n, m], [float(v) for v in f[3:-1]])
        assert tab.sv[k, n, m] == float(f[-1])
        checked += 1
    assert checked == 195


@pytest.mark.parametrize(
    "text, message",
    [
        ("g 1 0 1 2\n", "before the 'g/h n m' header"),
        ("g/h n m 1900.0 1905.0 1905-10\ng 1 0 1 2\n", "expected"),
        ("g/h n m 1900.0 1905.0 1905-10\ng 1 0 1 2 3\ng 1 0 1 2 3\n", "twice"),
        ("g/h n m 1900.0 1905.0 1905-10\nh 1 0 1 2 3\n", "invalid coefficient"),
        ("g/h n m 1900.0 1907.0 1905-10\ng 1 0 1 2 3\n", "5 years"),
        ("g/h n m 1900.0 1905.0 1905-10\ng 1 0 1 2 3\n", "expected 3"),
        ("# nothing\n", "no 'g/h n m' header"),
    ],
)
def test_parse_errors_are_clear(text, message):
    with pytest.raises(InputError, match=message):
        parse_table(text)


def test_parse_small_table():
    text = "g/h n m 1900.0 1905.0 1905-10\ng 1 0 1 2 3\ng 1 1 4 5 6\nh 1 1 7 8 9\n"
    tab = parse_table(text)
    assert tab.gh.shape == (2, 2, 2, 2) and tab.sv[1, 1, 1] == 9.0 and tab.sv_degree == 1


def test_interpolation_is_linear_between_epochs():
    tab = igrf.load_table()
    for e in range(len(tab.epochs) - 1):
        gh, rate, _ = igrf.coefficients_at(tab.epochs[e])
        np.testing.assert_array_equal(gh, tab.gh[e])
        np.testing.assert_allclose(rate, (tab.gh[e + 1] - tab.gh[e]) / 5.0, atol=1e-12)
        gh, _, _ = igrf.coefficients_at(tab.epochs[e] + 2.0)
        np.testing.assert_allclose(gh, 0.6 * tab.gh[e] + 0.4 * tab.gh[e + 1], atol=1e-9)


def test_secular_variation_after_2025():
    tab = igrf.load_table()
    gh, rate, deg_ = igrf.coefficients_at(2028.5)
    np.testing.assert_allclose(gh, tab.gh[-1] + 3.5 * tab.sv, atol=1e-9)
    np.testing.assert_array_equal(rate, tab.sv)
    assert deg_ == 13


def test_degree_per_date():
    assert igrf.coefficients_at(1950.0)[2] == 10
    assert igrf.coefficients_at(1994.99)[2] == 10
    assert igrf.coefficients_at(1995.0)[2] == 13  # degrees 11-13 ramp in from 1995.0
    assert igrf.coefficients_at(2010.0, max_degree=10)[2] == 10
    gh, _, _ = igrf.coefficients_at(1997.5)
    tab = igrf.load_table()
    np.testing.assert_allclose(gh[:, 11:], 0.5 * tab.gh[20, :, 11:], atol=1e-12)
    with pytest.raises(InputError, match="max_degree"):
        igrf.coefficients_at(2000.0, max_degree=14)


@pytest.mark.parametrize("year", [1899.999, 2030.001, float("nan"), -np.inf, 2100.0])
def test_out_of_span_is_an_error(year):
    with pytest.raises(OutOfRangeError, match="1900.0 to 2030.0"):
        igrf.field_ned(0.0, 0.0, 0.0, year)
    with pytest.raises(OutOfRangeError):
        igrf.field_ned_point(0.0, 0.0, 0.0, year)
    with pytest.raises(OutOfRangeError):
        igrf.magnetic_elements(0.0, 0.0, 0.0, np.array([2000.0, year]))


def test_extrapolation_is_opt_in_and_bounded():
    assert igrf.VALID_SPAN == (1900.0, 2030.0)
    with pytest.raises(OutOfRangeError, match="allow_extrapolation=True"):
        igrf.field_ned(0.0, 0.0, 0.0, 2032.0)
    b = igrf.field_ned(0.0, 0.0, 0.0, 2032.0, allow_extrapolation=True)
    p = igrf.field_ned_point(0.0, 0.0, 0.0, 2032.0, allow_extrapolation=True)
    np.testing.assert_allclose(b, p, atol=1e-9)
    # Linear in time with the secular variation beyond 2030 as before it.
    b30, b34 = (igrf.field_ned(0.0, 0.0, 0.0, y, allow_extrapolation=True) for y in (2030.0, 2034.0))
    np.testing.assert_allclose(b, b30 + 0.5 * (b34 - b30), atol=1e-6)
    with pytest.raises(OutOfRangeError, match="2035.0"):
        igrf.field_ned(0.0, 0.0, 0.0, 2035.5, allow_extrapolation=True)
    # A year accepted with the opt-in is not cached for calls without it.
    with pytest.raises(OutOfRangeError):
        igrf.field_ned_point(0.0, 0.0, 0.0, 2032.0)


@pytest.mark.parametrize(
    "date, year",
    [
        ("2026-12-12", 2026 + 345 / 365),
        (dt.date(2000, 1, 1), 2000.0),
        (dt.date(2024, 12, 31), 2024 + 365 / 366),
        ("1912-05-31", 1912.412568),
        (dt.datetime(2025, 7, 2, 12, 0, 0), 2025 + 182.5 / 365),
        ("2025-07-02T12:00:00", 2025 + 182.5 / 365),
        (dt.datetime(2025, 7, 2, 14, 0, 0, tzinfo=dt.timezone(dt.timedelta(hours=2))), 2025 + 182.5 / 365),
    ],
)
def test_decimal_year_from_date(date, year):
    assert igrf.decimal_year_from_date(date) == pytest.approx(year, abs=1e-6)


@pytest.mark.parametrize("bad", ["2026-13-01", "yesterday", "", 2026.5, None])
def test_decimal_year_rejects_non_dates(bad):
    with pytest.raises(InputError, match="not a date"):
        igrf.decimal_year_from_date(bad)


def test_table_is_read_lazily_not_at_import():
    code = (
        "import sahrs.igrf as m; from sahrs.igrf.coefficients import load_table;"
        "assert load_table.cache_info().currsize == 0;"
        "m.field_ned(0.1, 0.2, 0.0, 2020.0);"
        "assert load_table.cache_info().currsize == 1"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_core_imports_no_io():
    import ast
    from pathlib import Path

    for path in Path(igrf.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for name in names:
                    assert not name.startswith(("sahrs.io", "sahrs.cli", "sahrs.bench", "sahrs.evaluation")), path


def test_model_name_and_span_exported():
    assert igrf.MODEL_NAME == "IGRF-14"
    assert igrf.MAX_DEGREE == 13
    assert deg > 0  # conftest units importable


def test_docstring_examples_run():
    import doctest

    import sahrs.igrf.model as model

    result = doctest.testmod(model, raise_on_error=False, verbose=False)
    assert result.attempted >= 1 and result.failed == 0


def test_docs_example_runs(capsys):
    import re
    from pathlib import Path

    doc = Path(__file__).resolve().parents[2] / "docs" / "igrf.md"
    if not doc.exists():
        pytest.skip("docs/igrf.md not found")
    blocks = re.findall(r"```python\n(.*?)```", doc.read_text(), flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, str(doc), "exec"), {})
    out = capsys.readouterr().out.split()
    assert abs(float(out[0]) - 6.73) < 0.01 and abs(float(out[1]) - 51508.9) < 0.1
