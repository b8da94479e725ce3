"""Fast CSV tables: the one reader and writer behind every file sahrs writes.

Flight records, estimates and monitor outputs are plain CSV: one header row, one row
per sample, ``,`` separated, ``.`` decimal point, UTF-8. An **empty cell means NaN**
(no sample). Numbers are written with a fixed number of decimals per column, integers
and booleans as integers, text columns (e.g. ``segment``) as text, quoted only when
they contain a comma, a quote or a line break.

Both directions run in numba kernels (compiled once, cached on disk; the parsing ones
in :mod:`sahrs.io.csv_parse`), several times faster than :func:`numpy.savetxt` /
:func:`numpy.genfromtxt` (``benchmarks/bench_record.py`` prints the ratios).

Reading accepts what spreadsheets and other tools produce: ``\\r\\n`` line ends, a
UTF-8 byte-order mark, spaces around cells, quoted cells, blank lines, comment lines
starting with ``#``, ``nan``/``inf`` spelled in any case. Everything else that is
wrong (missing required column, a cell that is not a number, a row with too few or
too many cells, an empty file) raises :class:`sahrs.errors.InputError` with one line
naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numba
import numpy as np

from sahrs._numba import init_target

init_target()  # before the first kernel: numba's target without scipy (sahrs._numba)

from sahrs.errors import InputError
from sahrs.io import csv_parse
from sahrs.io.atomic import atomic_write

__all__ = ["write_table", "write_table_blocks", "read_table", "Table", "DEFAULT_DECIMALS", "BLOCK_ROWS"]

DEFAULT_DECIMALS = 6
"""Decimals of float columns not named in ``decimals``."""

# Column kinds shared by the kernels.
_SKIP, _FLOAT, _INT, _STR = csv_parse.SKIP, csv_parse.FLOAT, csv_parse.INT, csv_parse.STR

_POW10 = np.array([10.0**k for k in range(23)])  # exactly representable powers of ten
_POW10_INT = np.array([10**k for k in range(19)], dtype=np.int64)


# --------------------------------------------------------------------------- writing


@numba.njit(cache=True)
def _write_uint(buf, pos, value):
    """Write a non-negative int64 in decimal at ``buf[pos:]``; return the new position."""
    if value == 0:
        buf[pos] = 48
        return pos + 1
    n = 0
    v = value
    while v > 0:
        n += 1
        v //= 10
    end = pos + n
    v = value
    for i in range(n):
        buf[end - 1 - i] = 48 + v % 10
        v //= 10
    return end


@numba.njit(cache=True)
def _format_kernel(values, kinds, decimals, codes, pool, pool_off, buf, pow10, pow10_int):
    """Format a table of cells into ``buf``; return the number of bytes used.

    values : (C, N) float64, the numeric columns (kind FLOAT or INT), NaN -> empty
    codes : (S, N) int64, the string columns (kind STR) in their order: index into the pool
    """
    ncol = kinds.shape[0]
    nrow = values.shape[1] if ncol > 0 else 0
    pos = 0
    for i in range(nrow):
        s = 0
        for c in range(ncol):
            k = kinds[c]
            if k == _STR:
                code = codes[s, i]
                s += 1
                a = pool_off[code]
                b = pool_off[code + 1]
                for j in range(a, b):
                    buf[pos] = pool[j]
                    pos += 1
            else:
                v = values[c, i]
                if v != v:
                    pass  # NaN: empty cell
                elif v == np.inf:
                    buf[pos] = 105
                    buf[pos + 1] = 110
                    buf[pos + 2] = 102
                    pos += 3
                elif v == -np.inf:
                    buf[pos] = 45
                    buf[pos + 1] = 105
                    buf[pos + 2] = 110
                    buf[pos + 3] = 102
                    pos += 4
                elif k == _INT:
                    iv = np.int64(v)
                    if iv < 0:
                        buf[pos] = 45
                        pos += 1
                        iv = -iv
                    pos = _write_uint(buf, pos, iv)
                else:
                    d = decimals[c]
                    a = abs(v)
                    scaled = np.int64(np.floor(a * pow10[d] + 0.5))
                    if v < 0 and scaled != 0:
                        buf[pos] = 45
                        pos += 1
                    if d == 0:
                        pos = _write_uint(buf, pos, scaled)
                    else:
                        p = pow10_int[d]
                        pos = _write_uint(buf, pos, scaled // p)
                        buf[pos] = 46
                        pos += 1
                        frac = scaled % p
                        for j in range(d):
                            buf[pos + d - 1 - j] = 48 + frac % 10
                            frac //= 10
                        pos += d
            buf[pos] = 44 if c < ncol - 1 else 10
            pos += 1
    return pos


def _quote(text: str) -> str:
    if any(ch in text for ch in ',"\n\r') or text != text.strip():
        return '"' + text.replace('"', '""') + '"'
    return text


def _string_codes(column) -> tuple[np.ndarray, list[bytes]]:
    """Codes into a pool of encoded, quoted strings for one text column."""
    index: dict = {}
    codes = np.empty(len(column), dtype=np.int64)
    for i, x in enumerate(column):
        code = index.get(x)
        if code is None:
            code = index[x] = len(index)
        codes[i] = code
    pool = [_quote("" if x is None else str(x)).encode("utf-8") for x in index]
    return codes, pool


def _check_names(names, decimals) -> None:
    for name in names:
        if not isinstance(name, str) or not name or any(ch in name for ch in ',"\n\r'):
            raise ValueError(f"invalid column name {name!r}")
    unknown = set(decimals) - set(names)
    if unknown:
        raise ValueError(f"decimals given for unknown columns: {sorted(unknown)}")


def _block_arrays(names, block: dict) -> list:
    """The 1-D arrays of one block of rows, in the order of ``names``, checked."""
    if list(block) != names:
        raise ValueError(f"block columns {list(block)} differ from the header {names}")
    arrays = [np.asarray(block[name]) for name in names]
    for name, arr in zip(names, arrays):
        if arr.ndim != 1:
            raise ValueError(f"column {name!r} must be 1-D, got shape {arr.shape}")
    if len({arr.shape[0] for arr in arrays}) > 1:
        raise ValueError(f"columns of different lengths: {dict(zip(names, (a.shape[0] for a in arrays)))}")
    return arrays


def _format_block(names, arrays, decimals) -> memoryview:
    """The CSV text (bytes) of one block of rows (no header)."""
    nrow = arrays[0].shape[0] if arrays else 0
    ncol = len(names)
    kinds = np.zeros(ncol, dtype=np.int64)
    decs = np.zeros(ncol, dtype=np.int64)
    values = np.zeros((ncol, nrow))
    codes = []  # of the text columns, in their order
    pool: list[bytes] = []
    widths = np.zeros(ncol, dtype=np.int64)
    for c, (name, arr) in enumerate(zip(names, arrays)):
        if arr.dtype.kind == "b" or arr.dtype.kind in "iu":
            if arr.dtype.kind == "u" and nrow and int(arr.max()) >= 2**53:
                raise ValueError(f"column {name!r}: integers too large")
            if arr.dtype.kind == "i" and nrow and int(np.abs(arr).max()) >= 2**53:
                raise ValueError(f"column {name!r}: integers too large")
            kinds[c] = _INT
            values[c] = arr
            widths[c] = 18
        elif arr.dtype.kind == "f":
            d = int(decimals.get(name, DEFAULT_DECIMALS))
            if not 0 <= d <= 15:
                raise ValueError(f"decimals for {name!r} must be 0-15, got {d}")
            v = arr.astype(float, copy=False)
            finite = v[np.isfinite(v)]
            maxabs = float(np.abs(finite).max()) if finite.size else 0.0
            if maxabs * 10.0**d >= 1e18:
                # Beyond int64 fixed point: format these (rare) cells in Python.
                text = np.array(["" if np.isnan(x) else f"{x:.{d}f}" for x in v], dtype=object)
                arr_codes, arr_pool = _string_codes(text)
                kinds[c] = _STR
                codes.append(arr_codes + len(pool))
                pool.extend(arr_pool)
                widths[c] = max(len(s) for s in arr_pool)
            else:
                kinds[c] = _FLOAT
                decs[c] = d
                values[c] = v
                widths[c] = len(str(int(maxabs))) + d + 2
        elif arr.dtype.kind in "OUS":
            if arr.dtype.kind == "S":
                arr = np.char.decode(arr, "utf-8")
            arr_codes, arr_pool = _string_codes(arr)
            kinds[c] = _STR
            codes.append(arr_codes + len(pool))
            pool.extend(arr_pool)
            widths[c] = max((len(s) for s in arr_pool), default=0)
        else:
            raise ValueError(f"column {name!r}: unsupported dtype {arr.dtype}")
    pool_bytes = np.frombuffer(b"".join(pool) or b"\0", dtype=np.uint8)
    pool_off = np.zeros(len(pool) + 1, dtype=np.int64)
    pool_off[1:] = np.cumsum([len(s) for s in pool]) if pool else []
    size = int(nrow * (widths.sum() + ncol + 2))
    buf = np.empty(max(size, 1), dtype=np.uint8)
    codes = np.array(codes, dtype=np.int64).reshape(len(codes), nrow)
    used = _format_kernel(values, kinds, decs, codes, pool_bytes, pool_off, buf, _POW10, _POW10_INT)
    return memoryview(buf[:used])


#: Rows formatted at a time: the memory of writing is a few block-sized buffers
#: (about 1 KB per row of a block), whatever the length of the table.
BLOCK_ROWS = 8192


def write_table_blocks(path, names, blocks, decimals: dict | None = None, comments=()) -> None:
    """Write a table given as consecutive blocks of rows, atomically.

    Parameters
    ----------
    path : str or Path
        Output file; replaced only when the whole table is written.
    names : sequence of str
        The column names, in the order to write.
    blocks : iterable of dict[str, array_like]
        Each a block of consecutive rows: ``names`` -> 1-D arrays of one length (as
        :func:`write_table`'s ``columns``). Blocks are formatted and written one at a
        time, so a producer that builds each block on demand (a generator) keeps
        memory bounded by the block size.
    decimals : dict[str, int] or None
        As in :func:`write_table`.
    comments : sequence of str
        Lines written before the header, each prefixed with ``# `` (metadata that
        :func:`read_table` skips as comments; one line each, no line breaks).

    Raises
    ------
    ValueError, sahrs.errors.InputError
        As :func:`write_table`.
    """
    decimals = {} if decimals is None else dict(decimals)
    names = list(names)
    _check_names(names, decimals)
    if any("\n" in c or "\r" in c for c in comments):
        raise ValueError("a comment line holds a line break")
    header = ("".join(f"# {c}\n" for c in comments) + ",".join(names) + "\n").encode("utf-8")
    with atomic_write(path, "wb") as fh:
        fh.write(header)
        for block in blocks:
            fh.write(_format_block(names, _block_arrays(names, block), decimals))


def write_table(path, columns: dict, decimals: dict | None = None) -> None:
    """Write columns to a CSV file, atomically (see :mod:`sahrs.io.atomic`).

    The rows are formatted :data:`BLOCK_ROWS` at a time (bounded memory).

    Parameters
    ----------
    path : str or Path
        Output file; replaced only when the whole table is written.
    columns : dict[str, array_like]
        Column name -> 1-D array, all of the same length, in the order to write.
        float arrays are written with fixed decimals and NaN as an empty cell; integer
        and bool arrays as integers (``True`` -> 1); str/object arrays as text
        (``None`` -> empty).
    decimals : dict[str, int] or None
        Decimals per float column (0-15); others get :data:`DEFAULT_DECIMALS`.

    Raises
    ------
    ValueError
        Column names with ``,`` ``"`` or line breaks, arrays not 1-D or of different
        lengths (programming errors, not user input).
    sahrs.errors.InputError
        The output folder does not exist.
    """
    names = list(columns)
    _check_names(names, {} if decimals is None else decimals)
    arrays = _block_arrays(names, columns)
    nrow = arrays[0].shape[0] if arrays else 0
    blocks = ({name: arr[i : i + BLOCK_ROWS] for name, arr in zip(names, arrays)}
              for i in range(0, nrow, BLOCK_ROWS))
    write_table_blocks(path, names, blocks, decimals)


# --------------------------------------------------------------------------- reading

def _decode_cell(buf, span, label: str, line: int, col: str) -> str:
    try:
        s = buf[span[0] : span[1]].tobytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{label}: line {line}, column {col!r}: not UTF-8 text") from None
    return s.replace('""', '"') if span[2] else s


class Table(dict):
    """Columns read from a CSV file: ``dict[str, ndarray]`` plus where rows came from.

    Attributes
    ----------
    path : Path
        The file read.
    lines : ndarray of int, shape (N,)
        1-based line number in the file of each data row (for messages).
    header : list[str]
        All column names of the file in file order (read or not).
    """

    def __init__(self, columns: dict, path: Path, lines: np.ndarray, header: list[str]):
        super().__init__(columns)
        self.path = path
        self.lines = lines
        self.header = header

    @property
    def n_rows(self) -> int:
        return int(self.lines.shape[0])

    def where(self, row: int, column: str | None = None) -> str:
        """``"line 57 (data row 55), column 'alpha_deg'"`` for messages."""
        text = f"line {int(self.lines[row])} (data row {row + 1})"
        if column is not None:
            text += f", column {column!r}"
        return text


def _split_header(text: str) -> list[str]:
    names = []
    for name in next(csv.reader([text], skipinitialspace=True)):
        name = name.strip()
        if len(name) >= 2 and name[0] == name[-1] == '"':
            name = name[1:-1].replace('""', '"').strip()
        names.append(name)
    return names


def read_table(
    path,
    required=(),
    name: str = "file",
    *,
    columns=None,
    strings=(),
) -> Table:
    """Read a CSV table: numeric columns as float arrays (empty cell -> NaN).

    Parameters
    ----------
    path : str or Path
    required : iterable of str
        Columns that must be present.
    name : str
        What the file is, for messages (``"flight record"``, ``"estimates"``).
    columns : iterable of str or None
        Columns to parse; all others are skipped unread (so unknown columns of any
        content are ignored). ``None`` parses every column.
    strings : iterable of str
        Columns returned as text (object arrays of ``str``, empty cell -> ``""``)
        instead of numbers.

    Returns
    -------
    Table
        ``dict[str, ndarray]`` of the columns present (float64 (N,), or object (N,)
        for ``strings``), in file order, with ``.lines`` and ``.where(row, column)``
        for error messages.

    Raises
    ------
    sahrs.errors.InputError
        Missing file, empty file, no header, duplicate or missing required column,
        non-numeric cell, ragged row, unterminated quote; the message names the file,
        the line and the column.
    """
    from sahrs.io.inputs import open_input

    path = Path(path)
    label = f"{name} {path}"
    with open_input(path, name) as fh:
        if not fh.seekable():  # a pipe or FIFO: read once into memory (the reader makes two passes)
            fh = io.BytesIO(_read_rest(fh, path, name))
        return _read_open_table(fh, path, label, name, required, columns, strings)


def _read_rest(fh, path: Path, name: str) -> bytes:
    """What is left of the unseekable file ``fh`` (a pipe), as bytes."""
    from sahrs.io.inputs import read_into

    out = bytearray()
    piece = bytearray(READ_CHUNK_BYTES)
    while got := read_into(fh, memoryview(piece), path, name):
        out += piece[:got]
    return bytes(out)


#: Bytes of the file parsed at a time: the memory of reading is the parsed columns
#: plus a few buffers of this size, whatever the length of the file.
READ_CHUNK_BYTES = 1 << 22


def _read_open_table(fh, path: Path, label: str, name: str, required, columns, strings) -> Table:
    """:func:`read_table` on the open file ``fh``: a first pass counts the lines (the
    most rows there can be, so that every column is allocated once, at its length), the
    second parses :data:`READ_CHUNK_BYTES` at a time, whole lines, into the columns,
    through buffers allocated once (buffers freed and allocated again at each piece
    fragment the heap, and the memory stays with the process)."""
    from sahrs.io.inputs import read_into

    raw = bytearray(2 * READ_CHUNK_BYTES)  # the file's bytes not yet parsed: raw[start:stop]
    n_lf = n_cr = 0
    while got := read_into(fh, memoryview(raw)[:READ_CHUNK_BYTES], path, name):
        n_lf += raw.count(b"\n", 0, got)
        if not n_lf:
            n_cr += raw.count(b"\r", 0, got)
    cr_only = n_lf == 0 and n_cr > 0  # line ends CR only (classic Mac OS): read them as LF
    fh.seek(0)
    buf = np.frombuffer(raw, dtype=np.uint8)  # the same bytes, for the kernels
    start = stop = 0
    eof = False

    def fill():
        """Move the unparsed bytes to the front of the buffer and read more after them."""
        nonlocal raw, buf, start, stop, eof
        buf[: stop - start] = buf[start:stop]
        start, stop = 0, stop - start
        if stop + READ_CHUNK_BYTES > len(raw):  # a line longer than the buffer so far
            del buf
            raw = raw[:stop] + bytearray(len(raw) + READ_CHUNK_BYTES - stop)
            buf = np.frombuffer(raw, dtype=np.uint8)
        got = read_into(fh, memoryview(raw)[stop : stop + READ_CHUNK_BYTES], path, name)
        if cr_only:
            raw[stop : stop + got] = raw[stop : stop + got].replace(b"\r", b"\n")
        stop += got
        eof = got == 0

    limit = 1 << 16  # the header is looked for in the first ``limit`` bytes
    while True:
        head = bytes(raw[: min(stop, limit)])
        if _header_complete(head):
            break
        if stop > limit:
            limit *= 4
        elif eof:
            break
        else:
            fill()
    header, pos, line = _read_header(head, label)
    missing = [col for col in required if col not in header]
    if missing:
        raise InputError(
            f"{label}: missing required column{'s' if len(missing) > 1 else ''} "
            + ", ".join(repr(m) for m in missing)
        )
    strings = set(strings)
    wanted = None if columns is None else set(columns) | set(required) | strings
    kinds, slot, nnum, nstr = _column_kinds(header, wanted, strings)
    maxrows = max((n_cr if cr_only else n_lf) + 1 - head.count(b"\n", 0, pos), 0)
    del head
    numbers = [np.empty(maxrows) for _ in range(nnum)]
    texts = [np.empty(maxrows, dtype=object) for _ in range(nstr)]
    text_names = [col for c, col in enumerate(header) if kinds[c] == _STR]  # in slot order
    lines = np.empty(maxrows, dtype=np.int64)
    rows = _PARSE_ROWS
    values = np.empty((nnum, rows))
    spans = np.zeros((nstr, rows, 3), dtype=np.int64)
    part_lines = np.empty(rows, dtype=np.int64)
    err = np.zeros(5, dtype=np.int64)
    nrows = 0
    start = min(pos, stop)
    line += 1  # of the first data line
    while True:
        end = stop if eof else raw.rfind(b"\n", start, stop) + 1  # after the last whole line
        while start < end:  # (end 0: no whole line yet)
            k, start, next_line = csv_parse.parse_rows(buf[:end], start, line, kinds, slot, values, spans,
                                                       part_lines, err, _POW10)
            if int(err[0]) != csv_parse.OK:
                _raise_parse_error(err, buf[:end].tobytes(), header, label)
            if nrows + k > maxrows:  # more lines than the first pass counted
                raise InputError(f"{label}: the file changed while it was read")
            for s in range(nnum):
                numbers[s][nrows : nrows + k] = values[s, :k]
            for s in range(nstr):
                texts[s][nrows : nrows + k] = _text_column(buf[:end], spans[s, :k], part_lines, label, text_names[s])
            lines[nrows : nrows + k] = part_lines[:k]
            nrows += k
            line = next_line
        if eof:
            break
        fill()
    out = {}
    for c, col in enumerate(header):
        if kinds[c] == _FLOAT:
            out[col] = numbers[slot[c]][:nrows]
        elif kinds[c] == _STR:
            out[col] = texts[slot[c]][:nrows]
    return Table(out, path, lines[:nrows], header)


_PARSE_ROWS = 4096
"""Rows parsed per call of the kernel (the size of its output buffers)."""


def _header_complete(head: bytes) -> bool:
    """Whether ``head`` (the start of a file) holds a whole line that is neither blank
    nor a comment (the header)."""
    pos = 3 if head.startswith(b"\xef\xbb\xbf") else 0
    while True:
        eol = head.find(b"\n", pos)
        if eol < 0:
            return False
        text = head[pos:eol].strip()
        if text and not text.startswith(b"#"):
            return True
        pos = eol + 1


def _read_header(raw: bytes, label: str):
    """(column names, position of the first data line, line number of the header): the
    header is the first line that is neither blank nor a comment, after a UTF-8 BOM."""
    pos = 3 if raw.startswith(b"\xef\xbb\xbf") else 0
    line = 1
    header_text = None
    while pos < len(raw):
        eol = raw.find(b"\n", pos)
        eol = len(raw) if eol < 0 else eol
        text = raw[pos:eol].rstrip(b"\r")
        stripped = text.strip()
        pos = eol + 1
        if stripped and not stripped.startswith(b"#"):
            try:
                header_text = text.decode("utf-8")
            except UnicodeDecodeError:
                raise InputError(f"{label}: line {line}: header is not UTF-8 text") from None
            break
        line += 1
    if header_text is None:
        raise InputError(f"{label}: empty file (no header row)")
    try:
        header = _split_header(header_text)
    except csv.Error as exc:
        raise InputError(f"{label}: line {line}: header is not a CSV row ({exc})") from None
    seen = set()
    for col in header:
        if not col:
            raise InputError(f"{label}: line {line}: empty column name in the header")
        if col in seen:
            raise InputError(f"{label}: line {line}: column {col!r} appears twice in the header")
        seen.add(col)
    return header, pos, line


def _column_kinds(header, wanted, strings):
    """(kind per column: skipped, number or text; its slot among its kind; the numbers
    of numeric and text columns)."""
    kinds = np.zeros(len(header), dtype=np.int64)
    slot = np.zeros(len(header), dtype=np.int64)
    nnum = nstr = 0
    for c, col in enumerate(header):
        if wanted is not None and col not in wanted:
            continue
        if col in strings:
            kinds[c], slot[c] = _STR, nstr
            nstr += 1
        else:
            kinds[c], slot[c] = _FLOAT, nnum
            nnum += 1
    return kinds, slot, nnum, nstr


def _raise_parse_error(err, raw: bytes, header, label: str):
    """The :class:`InputError` for the kernel's error record ``err``."""
    code = int(err[0])
    where = f"{label}: line {int(err[1])}"
    col = header[int(err[2])] if int(err[2]) < len(header) else None
    if code == csv_parse.E_NUMBER:
        cell = raw[int(err[3]) : int(err[4])].decode("utf-8", "replace")
        if len(cell) > 40:
            cell = cell[:37] + "..."
        raise InputError(f"{where}, column {col!r}: not a number: {cell!r}")
    if code == csv_parse.E_FEW:
        raise InputError(
            f"{where}: {int(err[2])} cells but the header has {len(header)} columns "
            f"(first missing: {col!r})"
        )
    if code == csv_parse.E_MANY:
        raise InputError(f"{where}: more cells than the {len(header)} header columns")
    raise InputError(f"{where}, column {col!r}: unterminated or misplaced quote")


def _text_column(buf, sp, lines, label: str, col: str) -> np.ndarray:
    """A text column's cells (object array of ``str``) from their spans ``sp`` into the
    bytes ``buf``: decoded once per distinct value when there are few."""
    nrows = sp.shape[0]
    codes, first, count = csv_parse.categorize(buf, sp, 256)
    if count >= 0:
        uniques = np.empty(count, dtype=object)
        for u in range(count):
            uniques[u] = _decode_cell(buf, sp[first[u]], label, int(lines[first[u]]), col)
        return uniques[codes] if nrows else np.empty(0, dtype=object)
    texts = np.empty(nrows, dtype=object)
    for i in range(nrows):
        texts[i] = _decode_cell(buf, sp[i], label, int(lines[i]), col)
    return texts
