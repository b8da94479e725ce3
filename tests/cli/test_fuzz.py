"""Fuzzing the readers and the command line with hypothesis: never a traceback.

Records (valid, mutated cells and headers, wrong units, truncated, re-encoded) and
calibration files (mutated leaves, types, keys, truncated, nested) go through
:func:`sahrs.io.record.read_record`, :func:`sahrs.io.calfile.load_calibration` and the
``run``, ``calibrate`` and ``monitor`` entry points (in-process, :func:`sahrs.cli.main.main`).
Every outcome must be an answer or a one-line user error: exit status 0, 2 or 3 (a
calibration refused), never a traceback or an internal error, and no output file unless
the command succeeded (and then a whole one).

The CI run is small and reproducible (``derandomize=True``). A long campaign:
``SAHRS_FUZZ_EXAMPLES=2000 python3 -m pytest tests/cli/test_fuzz.py`` multiplies every
test's example count to that number (docs/flight-record.md).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
pytest.importorskip("sahrs.bench.simulate", reason="simulation bench not built")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from sahrs.cli.main import main  # noqa: E402
from sahrs.errors import SahrsError  # noqa: E402

LONG = int(os.environ.get("SAHRS_FUZZ_EXAMPLES", "0"))


def _settings(ci_examples: int):
    return settings(max_examples=max(LONG, ci_examples) if LONG else ci_examples, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture], database=None)


# ------------------------------------------------------------------------------ the base files


def _base():
    from conftest import simulated_flight

    from sahrs.calibration.model import Calibration
    from sahrs.io.calfile import calibration_to_dict
    from sahrs.io.record import write_record

    d = Path(tempfile.mkdtemp(prefix="sahrs-fuzz-"))
    write_record(d / "flight.csv", simulated_flight("turn", 7, duration_s=20.0))
    cal = json.dumps(calibration_to_dict(Calibration.identity(), created_utc="2026-12-22T00:00:00Z"), indent=1)
    return d, (d / "flight.csv").read_text(), cal


BASE_DIR, RECORD, CALIBRATION = _base()
HEADER = RECORD.splitlines()[0].split(",")
ROWS = RECORD.splitlines()[1:]

TOKENS = ["", "nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e-320", "abc", "0x10", '"', '""', "1,2", " ", "+",
          "-", "1e", "9" * 40, "-0", "1.5.2", "\t", "'", "\\", "é", "\x00", "1_000", "Infinity", "true"]
FACTORS = [1000.0, 1e-3, 57.29578, 1 / 57.29578, 3.28084, 1.943844, 9.80665, -1.0, 0.0, 1e6, 1e-9]


@st.composite
def mutated_record(draw):
    rows = [r.split(",") for r in ROWS]
    header = list(HEADER)
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["cell", "cell", "cell", "drop_row", "dup_row", "swap", "rename", "drop_col",
                                     "dup_col", "extra", "short"]))
        if kind == "cell":
            i = draw(st.integers(0, len(rows) - 1))
            if rows[i]:
                j = draw(st.integers(0, len(rows[i]) - 1))
                rows[i][j] = draw(st.sampled_from(TOKENS) | st.floats(allow_nan=True).map(repr))
        elif kind == "drop_row" and len(rows) > 1:
            del rows[draw(st.integers(0, len(rows) - 1))]
        elif kind == "dup_row":
            i = draw(st.integers(0, len(rows) - 1))
            rows.insert(i, list(rows[i]))
        elif kind == "swap" and len(rows) > 1:
            i, k = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, len(rows) - 1))
            rows[i], rows[k] = rows[k], rows[i]
        elif kind == "rename":
            j = draw(st.integers(0, len(header) - 1))
            header[j] = draw(st.sampled_from(HEADER + ["", "x", "time_s ", "TIME_S", "gyro_x_deg_s"]))
        elif kind == "drop_col" and len(header) > 1:
            j = draw(st.integers(0, len(header) - 1))
            del header[j]
            for r in rows:
                if j < len(r):
                    del r[j]
        elif kind == "dup_col":
            j = draw(st.integers(0, len(header) - 1))
            header.append(header[j])
            for r in rows:
                r.append(r[j] if j < len(r) else "")
        elif kind == "extra":
            rows[draw(st.integers(0, len(rows) - 1))].append("1")
        elif kind == "short":
            r = rows[draw(st.integers(0, len(rows) - 1))]
            if r:
                r.pop()
    return (",".join(header) + "\n" + "\n".join(",".join(r) for r in rows) + "\n").encode("utf-8", "surrogatepass")


@st.composite
def wrong_unit_record(draw):
    names = draw(st.lists(st.sampled_from(HEADER), min_size=1, max_size=3, unique=True))
    factor = draw(st.sampled_from(FACTORS))
    idx = [HEADER.index(n) for n in names]
    out = [",".join(HEADER)]
    for line in ROWS:
        cells = line.split(",")
        for k in idx:
            try:
                cells[k] = repr(float(cells[k]) * factor) if cells[k] else cells[k]
            except ValueError:
                pass
        out.append(",".join(cells))
    return ("\n".join(out) + "\n").encode()


@st.composite
def truncated_record(draw):
    data = RECORD.encode()
    return data[: draw(st.integers(0, len(data)))]


@st.composite
def reencoded_record(draw):
    kind = draw(st.sampled_from(["utf16", "utf16le", "latin1", "bom", "crlf", "cr", "nul", "bytes", "mixed"]))
    if kind == "utf16":
        return RECORD.encode("utf-16")
    if kind == "utf16le":
        return RECORD.encode("utf-16-le")
    if kind == "latin1":
        return RECORD.replace("segment", "ségment").encode("latin-1")
    if kind == "bom":
        return b"\xef\xbb\xbf" + RECORD.encode()
    if kind == "crlf":
        return RECORD.replace("\n", "\r\n").encode()
    if kind == "cr":
        return RECORD.replace("\n", "\r").encode()
    if kind == "nul":
        data = bytearray(RECORD.encode())
        for _ in range(draw(st.integers(1, 5))):
            data[draw(st.integers(0, len(data) - 1))] = 0
        return bytes(data)
    if kind == "mixed":
        lines = RECORD.split("\n")
        return "\n".join(line + ("\r" if k % 3 == 0 else "") for k, line in enumerate(lines)).encode()
    return draw(st.binary(min_size=0, max_size=2000))


RECORDS = st.one_of(st.just(RECORD.encode()), mutated_record(), wrong_unit_record(), truncated_record(),
                    reencoded_record())


def _json_values():
    return st.recursive(
        st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats(allow_nan=False)
        | st.text(max_size=8) | st.sampled_from(["1.0", "NaN", "inf", "1e400"]),
        lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=5), children, max_size=3),
        max_leaves=10,
    )


@st.composite
def calibration_text(draw):
    doc = json.loads(CALIBRATION)
    kind = draw(st.sampled_from(["leaf", "leaf", "drop", "truncate", "nest", "scale", "bytes"]))
    if kind == "truncate":
        return CALIBRATION[: draw(st.integers(0, len(CALIBRATION)))].encode()
    if kind == "nest":
        depth = draw(st.sampled_from([10, 1000, 100_000]))
        return ("[" * depth + "]" * depth).encode()
    if kind == "bytes":
        return draw(st.binary(max_size=500))
    if kind == "drop":
        key = draw(st.sampled_from(sorted(doc)))
        del doc[key]
    elif kind == "scale":
        k = draw(st.integers(0, 11))
        doc["params"][k] = draw(st.floats(allow_nan=False, allow_infinity=False, width=64))
        doc["covariance"][k][k] = draw(st.sampled_from([1e30, -1.0, 0.0, 1e-30, 25e6]))
    else:
        path = draw(st.sampled_from(["format", "schema_version", "model", "kind", "params", "covariance",
                                     "parameters", "provenance", "params.3", "covariance.0", "covariance.2.2",
                                     "parameters.x1_bias_x.value", "parameters.x4_scale_x"]))
        parts = path.split(".")
        node = doc
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node[p]
        last = int(parts[-1]) if isinstance(node, list) else parts[-1]
        node[last] = draw(_json_values())
    return json.dumps(doc, allow_nan=True).encode()


# ------------------------------------------------------------------------------ the checks


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def _assert_clean(code, err, allowed):
    assert "Traceback" not in err and "internal error" not in err, err
    assert code in allowed, (code, err)
    if code == 2:
        lines = [line for line in err.splitlines() if not line.startswith("sahrs run: warning:")]
        assert len(lines) == 1 and lines[0].startswith("sahrs: error: "), err


@contextlib.contextmanager
def _folder():
    d = Path(tempfile.mkdtemp(prefix="sahrs-fuzz-case-"))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


@_settings(300)
@given(data=RECORDS)
def test_reader_answers_or_refuses_in_one_line(data):
    from sahrs.io.record import read_record

    with _folder() as d:
        (d / "f.csv").write_bytes(data)
        try:
            rec = read_record(d / "f.csv", date="2026-06-01")
        except SahrsError as exc:
            assert "\n" not in str(exc).strip(), str(exc)
        else:
            assert len(rec.sensors) > 0


@_settings(40)
@given(data=RECORDS)
def test_run_never_tracebacks_nor_leaves_partial_output(data):
    from sahrs.io.estimates import read_estimates

    with _folder() as d:
        (d / "f.csv").write_bytes(data)
        out = d / "out"
        out.mkdir()
        code, _, err = _cli(["run", d / "f.csv", "--out", out / "e.csv", "--date", "2026-06-01", "--quiet"])
        _assert_clean(code, err, (0, 2))
        if code == 0:
            assert sorted(p.name for p in out.iterdir()) == ["e.csv"]
            read_estimates(out / "e.csv")
        else:
            assert list(out.iterdir()) == []


@_settings(15)
@given(data=RECORDS, command=st.sampled_from(["calibrate", "monitor"]))
def test_calibrate_and_monitor_never_traceback(data, command):
    with _folder() as d:
        (d / "f.csv").write_bytes(data)
        out = d / "out"
        out.mkdir()
        target = out / ("c.json" if command == "calibrate" else "m.csv")
        code, _, err = _cli([command, d / "f.csv", "--out", target, "--date", "2026-06-01"])
        _assert_clean(code, err, (0, 2, 3))
        names = sorted(p.name for p in out.iterdir())
        assert names == ([target.name] if code == 0 else []), (code, names, err)


@_settings(120)
@given(data=calibration_text())
def test_calibration_file_loads_or_refuses_in_one_line(data):
    from sahrs.io.calfile import load_calibration

    with _folder() as d:
        (d / "cal.json").write_bytes(data)
        try:
            load_calibration(d / "cal.json")
        except SahrsError as exc:
            assert "\n" not in str(exc).strip(), str(exc)


@_settings(25)
@given(data=calibration_text())
def test_run_with_a_fuzzed_calibration_never_tracebacks(data):
    with _folder() as d:
        (d / "cal.json").write_bytes(data)
        out = d / "out"
        out.mkdir()
        code, _, err = _cli(["run", BASE_DIR / "flight.csv", "--out", out / "e.csv", "--calibration", d / "cal.json",
                             "--quiet"])
        _assert_clean(code, err, (0, 2))
        assert sorted(p.name for p in out.iterdir()) == (["e.csv"] if code == 0 else [])
