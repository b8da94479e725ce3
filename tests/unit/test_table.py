"""sahrs.io.table: round trips, formatting, and every kind of bad input."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from sahrs.errors import InputError
from sahrs.io.table import read_table, write_table


def _write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


def test_round_trip_all_kinds(tmp_path, rng):
    n = 1000
    cols = {
        "time_s": np.arange(n) / 30.0,
        "x": rng.normal(size=n) * 1e4,
        "small": rng.normal(size=n) * 1e-3,
        "count": rng.integers(-1000, 1000, size=n),
        "flag": rng.random(n) > 0.5,
        "label": np.where(np.arange(n) % 7 < 3, "calm", "hard").astype(object),
    }
    cols["x"][::5] = np.nan
    p = tmp_path / "t.csv"
    write_table(p, cols, {"time_s": 9, "x": 3, "small": 9})
    t = read_table(p, required=("time_s",), strings=("label",))
    assert list(t) == list(cols)
    assert np.max(np.abs(t["time_s"] - cols["time_s"])) <= 0.5e-9
    assert np.array_equal(np.isnan(t["x"]), np.isnan(cols["x"]))
    assert np.nanmax(np.abs(t["x"] - cols["x"])) <= 0.5e-3 * (1 + 1e-9)
    assert np.max(np.abs(t["small"] - cols["small"])) <= 0.5e-9 * (1 + 1e-6)
    assert np.array_equal(t["count"], cols["count"])
    assert np.array_equal(t["flag"], cols["flag"].astype(float))
    assert list(t["label"]) == list(cols["label"])
    assert t.n_rows == n and t.lines[0] == 2 and t.lines[-1] == n + 1


def test_format_matches_python_formatting(tmp_path, rng):
    """Every cell is what Python's own fixed-point formatting gives (peer check)."""
    v = np.r_[rng.normal(size=500) * 10.0 ** rng.integers(-3, 6, size=500), 0.0, -0.0, 1e-12, -1e-12, 0.5, 2.5]
    p = tmp_path / "f.csv"
    write_table(p, {"v": v}, {"v": 4})
    with open(p) as fh:
        rows = list(csv.reader(fh))[1:]
    ours = [r[0] for r in rows]
    ref = [f"{x:.4f}" for x in v]
    # Identical except for the sign of values that round to zero and rare ties at the
    # last digit (we round |x|*10^d half up; Python rounds the exact binary value).
    mismatch = [
        (a, b) for a, b in zip(ours, ref) if a != b and not (b.lstrip("-") == a.lstrip("-") and float(a) == 0)
    ]
    for a, b in mismatch:
        assert abs(float(a) - float(b)) <= 1.0001e-4
    assert len(mismatch) <= 2
    assert ours[-6:] == ["0.0000", "0.0000", "0.0000", "0.0000", "0.5000", "2.5000"]


def test_nan_inf_ints_text(tmp_path):
    p = tmp_path / "s.csv"
    write_table(
        p,
        {
            "a": np.array([np.nan, np.inf, -np.inf, 1.25]),
            "i": np.array([0, -7, 123456789012, 3]),
            "s": np.array(["x,y", 'say "hi"', "", None], dtype=object),
        },
        {"a": 2},
    )
    text = p.read_text()
    assert text.splitlines() == ["a,i,s", ',0,"x,y"', 'inf,-7,"say ""hi"""', "-inf,123456789012,", "1.25,3,"]
    t = read_table(p, strings=("s",))
    assert np.isnan(t["a"][0]) and t["a"][1] == np.inf and t["a"][2] == -np.inf
    assert list(t["s"]) == ["x,y", 'say "hi"', "", ""]


def test_huge_values_fall_back_exactly(tmp_path):
    v = np.array([1.5e20, -3.25e17, 1.0])
    p = tmp_path / "h.csv"
    write_table(p, {"v": v}, {"v": 3})
    assert np.allclose(read_table(p)["v"], v, rtol=1e-15)


def test_reader_tolerates_spreadsheet_habits(tmp_path):
    text = "\ufeff# exported by a tool\r\n time_s , \"a\" ,b\r\n\r\n0, 1.5 ,\"2\"\r\n# comment\r\n1,NaN,-INF\r\n2,1e3,+.5\r\n"
    t = read_table(_write(tmp_path, text), required=("time_s", "a"))
    assert list(t) == ["time_s", "a", "b"]
    assert np.array_equal(t["time_s"], [0, 1, 2])
    assert t["a"][0] == 1.5 and np.isnan(t["a"][1]) and t["a"][2] == 1000.0
    assert t["b"][1] == -np.inf and t["b"][2] == 0.5
    assert list(t.lines) == [4, 6, 7]
    assert t.where(1, "a") == "line 6 (data row 2), column 'a'"


def test_parsing_is_exact_for_fixed_decimals(tmp_path, rng):
    v = np.round(rng.normal(size=2000) * 1000, 6)
    p = _write(tmp_path, "v\n" + "\n".join(f"{x:.6f}" for x in v) + "\n")
    assert np.array_equal(read_table(p)["v"], np.array([float(f"{x:.6f}") for x in v]))
    long = "v\n3.14159265358979323846264338\n-0.000000000000000000012345\n123456789012345678901234\n"
    got = read_table(_write(tmp_path, long, "l.csv"))["v"]
    assert np.allclose(got, [3.14159265358979323846, -1.2345e-20, 1.23456789012345678e23], rtol=1e-15)


def test_one_pass_numbers_are_the_general_parser_s(rng):
    """The one-pass path of the common cell (sign, up to 18 digits, a point) gives the
    general parser's value bit for bit, and leaves every other cell to it."""
    from sahrs.io import csv_parse
    from sahrs.io.table import _POW10

    cells = ["0", "-0", "+.5", "5.", "-0.000000", "  12.5  ", "007", "123456789012345678", "1234567890.12345678",
             ".123456789012345678", "-9007199254740993", "0.1", "2026.413699", "58.4028761"]
    cells += [f"{x:.{d}f}" for x, d in zip(rng.normal(size=400) * 10.0 ** rng.integers(-6, 9, 400),
                                           rng.integers(0, 12, 400))]
    cells += ["", " ", "-", ".", "+", "1e5", "1.5E-3", "nan", "inf", "1234567890123456789", "0.0000000000000000001",
              "1.2.3", "12a", '"1"', "1 2", "--1"]
    plain = re.compile(r"\s*[+-]?\d*(\.\d*)?\s*")
    for text in cells:
        digits = sum(ch.isdigit() for ch in text)
        buf = np.frombuffer(text.encode() or b" ", dtype=np.uint8)[: len(text)]
        matched, value, end = csv_parse._plain_number(buf, 0, len(text), _POW10)
        if not (plain.fullmatch(text) and 1 <= digits <= 18):
            assert not matched, text
            continue
        a, b = len(text) - len(text.lstrip()), len(text.rstrip())
        ok, expected = csv_parse._parse_float(buf, a, b, _POW10)
        assert matched and ok and end == len(text), text
        assert np.float64(value).tobytes() == np.float64(expected).tobytes(), text
        if int(re.sub(r"\D", "", text)) < 2**53:  # one rounding: correctly rounded
            assert value == float(text), text
        else:  # the mantissa rounded to a double first: within one unit in the last place
            assert abs(value - float(text)) <= np.spacing(abs(float(text))), text


def test_columns_and_strings_selection(tmp_path):
    p = _write(tmp_path, "a,notes,b\n1,hello world,2\n3,,4\n")
    t = read_table(p, columns=("a", "b"))
    assert list(t) == ["a", "b"] and t.header == ["a", "notes", "b"]
    t = read_table(p, strings=("notes",))
    assert list(t["notes"]) == ["hello world", ""]


def test_header_only_gives_zero_rows(tmp_path):
    t = read_table(_write(tmp_path, "a,b\n"))
    assert t.n_rows == 0 and t["a"].shape == (0,)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty file (no header row)"),
        ("\n# only a comment\n\n", "empty file (no header row)"),
        ("a,b\n1,2\n3,x7\n", "line 3, column 'b': not a number: 'x7'"),
        ("a,b\n1,2\n3,1.2.3\n", "line 3, column 'b': not a number: '1.2.3'"),
        ("a,b\n1,2\n3\n", "line 3: 1 cells but the header has 2 columns (first missing: 'b')"),
        ("a,b\n1,2,3\n", "line 2: more cells than the 2 header columns"),
        ("a,b\n1,\"2\n", "line 2, column 'b': unterminated or misplaced quote"),
        ("a,a\n1,2\n", "column 'a' appears twice in the header"),
        ("a,,b\n1,2,3\n", "empty column name in the header"),
        ("a,c\n1,2\n", "missing required column 'b'"),
    ],
)
def test_bad_input_messages(tmp_path, text, message):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_table(p, required=("a", "b") if "c" in text else (), name="flight record")
    assert message in str(err.value)
    assert str(err.value).startswith(f"flight record {p}")


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_table(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is a folder"):
        read_table(tmp_path)


def test_write_is_atomic_and_validates(tmp_path):
    p = tmp_path / "out.csv"
    p.write_text("old\n")
    with pytest.raises(ValueError, match="different lengths"):
        write_table(p, {"a": np.zeros(3), "b": np.zeros(4)})
    with pytest.raises(ValueError, match="invalid column name"):
        write_table(p, {"a,b": np.zeros(3)})
    with pytest.raises(ValueError, match="1-D"):
        write_table(p, {"a": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="unknown columns"):
        write_table(p, {"a": np.zeros(3)}, {"b": 2})
    assert p.read_text() == "old\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.csv"]
    with pytest.raises(InputError, match="output folder does not exist"):
        write_table(tmp_path / "no" / "x.csv", {"a": np.zeros(3)})


def test_inputs_not_modified(tmp_path):
    a = np.array([1.0, np.nan, 3.0])
    before = a.copy()
    write_table(tmp_path / "a.csv", {"a": a})
    assert np.array_equal(a, before, equal_nan=True)


def test_blocks_give_the_bytes_of_one_piece(tmp_path, rng, monkeypatch):
    """Rows are formatted a block at a time (bounded memory): the file must not depend
    on the block size, and a generator of blocks writes the same file."""
    import sahrs.io.table as table
    from sahrs.io.table import write_table_blocks

    n = 1003
    cols = {
        "time_s": np.arange(n) / 30.0,
        "x": rng.normal(size=n) * 1e4,
        "count": rng.integers(-1000, 1000, size=n),
        "flag": rng.random(n) > 0.5,
        "label": np.where(np.arange(n) % 7 < 3, "calm", "hard, gusty").astype(object),
    }
    cols["x"][::5] = np.nan
    whole = tmp_path / "whole.csv"
    write_table(whole, cols, {"x": 3})
    monkeypatch.setattr(table, "BLOCK_ROWS", 10)
    small = tmp_path / "small.csv"
    write_table(small, cols, {"x": 3})
    assert small.read_bytes() == whole.read_bytes()
    gen = tmp_path / "gen.csv"
    write_table_blocks(gen, list(cols), ({k: v[i:i + 97] for k, v in cols.items()} for i in range(0, n, 97)), {"x": 3})
    assert gen.read_bytes() == whole.read_bytes()
    header_only = tmp_path / "empty.csv"
    write_table_blocks(header_only, ["a", "b"], iter(()))
    assert header_only.read_text() == "a,b\n"


def test_a_bad_block_leaves_no_file(tmp_path):
    from sahrs.io.table import write_table_blocks

    p = tmp_path / "t.csv"

    def blocks():
        yield {"a": np.zeros(3), "b": np.ones(3)}
        yield {"a": np.zeros(3), "c": np.ones(3)}

    with pytest.raises(ValueError, match="differ from the header"):
        write_table_blocks(p, ["a", "b"], blocks())
    assert not p.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("chunk", [1, 5, 64])
def test_reading_in_pieces_gives_the_table_of_one_piece(tmp_path, rng, monkeypatch, chunk):
    """The file is parsed a few bytes and rows at a time (bounded memory): the columns,
    the line numbers and every error message must not depend on the piece size."""
    import sahrs.io.table as table

    n = 300
    cols = {
        "time_s": np.arange(n) / 30.0,
        "x": rng.normal(size=n) * 1e4,
        "label": np.where(np.arange(n) % 7 < 3, "calm", "hard, gusty").astype(object),
        "many": np.array([f"v{i}" for i in range(n)], dtype=object),  # more distinct cells than a piece codes
    }
    cols["x"][::5] = np.nan
    p = tmp_path / "t.csv"
    write_table(p, cols, {"x": 3})
    text = p.read_bytes().replace(b"\n", b"\r\n", 40)
    text = b"\xef\xbb\xbf# a tool\n\n" + text.replace(b"\r\n", b"\r\n# note\n\n", 3)
    p.write_bytes(text)
    bad = [
        (b"a,b\n1,2\n3,x7\n", "line 3, column 'b': not a number: 'x7'"),
        (b"a,b\n1,2\n3\n", "line 3: 1 cells but the header has 2 columns"),
        (b"# c\n\na,b\n1,2\n\n1,\"2\n", "line 6, column 'b': unterminated or misplaced quote"),
        (b"a,b\r1,2\r3,x\r", "line 3, column 'b': not a number: 'x'"),
        (b"# only\n# comments", "empty file (no header row)"),
    ]
    whole = read_table(p, strings=("label", "many"))
    messages = []
    for k, (data, _) in enumerate(bad):
        q = _write(tmp_path, data, f"bad{k}.csv")
        with pytest.raises(InputError) as err:
            read_table(q)
        messages.append(str(err.value))
    monkeypatch.setattr(table, "READ_CHUNK_BYTES", chunk)
    monkeypatch.setattr(table, "_PARSE_ROWS", 3)
    pieces = read_table(p, strings=("label", "many"))
    assert list(pieces) == list(whole) == list(cols)
    for name in ("time_s", "x"):
        assert np.array_equal(pieces[name], whole[name], equal_nan=True)
    assert list(pieces["label"]) == list(whole["label"]) == list(cols["label"])
    assert list(pieces["many"]) == list(cols["many"])
    assert np.array_equal(pieces.lines, whole.lines) and pieces.n_rows == n
    for k, (data, message) in enumerate(bad):
        with pytest.raises(InputError) as err:
            read_table(tmp_path / f"bad{k}.csv")
        assert str(err.value) == messages[k] and message in messages[k]


def test_header_after_long_comments_and_a_line_longer_than_a_piece(tmp_path, monkeypatch):
    """A header after more comment lines than the first look covers, and a cell longer than
    a piece of the file: the table of a short file."""
    import sahrs.io.table as table

    monkeypatch.setattr(table, "READ_CHUNK_BYTES", 4096)
    long_text = "x" * 20000
    text = "# comment line\n" * 10000 + f"a,label\n1.5,{long_text}\n2.5,b\n"
    t = read_table(_write(tmp_path, text), strings=("label",))
    assert list(t["a"]) == [1.5, 2.5] and list(t["label"]) == [long_text, "b"]
    assert list(t.lines) == [10002, 10003]


def test_a_pipe_is_read_and_a_file_that_grows_while_read_is_refused(tmp_path, monkeypatch):
    """A FIFO (``sahrs run <(zcat f.csv.gz)``) cannot be read twice: it is read once into
    memory. A file with more lines on the second pass than on the first is refused."""
    import os
    import threading

    import sahrs.io.inputs as inputs

    text = b"a,b\n1,2\n3,4\n"
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_bytes(text))
    writer.start()
    t = read_table(fifo)
    writer.join()
    assert list(t["a"]) == [1.0, 3.0] and list(t["b"]) == [2.0, 4.0]

    p = _write(tmp_path, text)
    real = inputs.read_into
    calls = []

    def growing(fh, view, path, what):  # the second pass sees two more lines
        calls.append(fh.tell())
        if len(calls) == 3 and fh.tell() == 0:
            view[: len(text) + 8] = text + b"5,6\n7,8\n"
            fh.seek(len(text))
            return len(text) + 8
        return real(fh, view, path, what)

    monkeypatch.setattr(inputs, "read_into", growing)
    with pytest.raises(InputError, match="t.csv: the file changed while it was read"):
        read_table(p)
