"""The numba kernels that parse CSV bytes for :func:`sahrs.io.table.read_table`.

Byte-level only (no files, no messages): cells split on ``,`` with spaces trimmed,
quoted cells with doubled quotes, blank and ``#`` comment lines skipped, numbers from
their first 18 significant digits, correctly rounded where those digits are below 2^53
(15 digits always) and the exponent within 22, else to a few units in the last place
(``nan``/``inf`` in any case), text cells kept as
spans into the buffer. Errors come back as codes with their line and column, which the
reader turns into one-line messages.
"""

from __future__ import annotations

import numba
import numpy as np

from sahrs._numba import init_target

init_target()  # before the first kernel: numba's target without scipy (sahrs._numba)

__all__ = ["parse_rows", "categorize", "SKIP", "FLOAT", "INT", "STR", "OK", "E_NUMBER", "E_FEW", "E_MANY", "E_QUOTE"]

# Column kinds shared with the writer's kernel (sahrs.io.table).
SKIP, FLOAT, INT, STR = 0, 1, 2, 3

OK, E_NUMBER, E_FEW, E_MANY, E_QUOTE = 0, 1, 2, 3, 4
"""The error codes of :func:`parse_rows` (``err[0]``)."""


@numba.njit(cache=True, inline="always")
def _is_space(ch):
    return ch == 32 or ch == 9


@numba.njit(cache=True)
def _lower(ch):
    if 65 <= ch <= 90:
        return ch + 32
    return ch


@numba.njit(cache=True)
def _match_word(buf, a, b, word):
    """Case-insensitive match of buf[a:b] against ascii codes ``word``."""
    if b - a != word.shape[0]:
        return False
    for i in range(b - a):
        if _lower(buf[a + i]) != word[i]:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _digits(buf, i, b, mant, ndig, exp10, frac):
    """The run of decimal digits at ``buf[i:b]`` into the mantissa (its first 18
    significant digits; later integer digits raise the exponent, fraction digits kept
    lower it). Returns (end, mant, ndig, exp10, any digit)."""
    seen = False
    while i < b and 48 <= buf[i] <= 57:
        seen = True
        if ndig < 18:
            mant = mant * 10 + (buf[i] - 48)
            if mant > 0:
                ndig += 1
            if frac:
                exp10 -= 1
        elif not frac:
            exp10 += 1
        i += 1
    return i, mant, ndig, exp10, seen


@numba.njit(cache=True, inline="always")
def _parse_float(buf, a, b, pow10):
    """Parse buf[a:b] (already trimmed) as a float. Returns (ok, value)."""
    if a >= b:
        return True, np.nan
    neg = False
    if buf[a] == 45 or buf[a] == 43:
        neg = buf[a] == 45
        a += 1
        if a >= b:
            return False, 0.0
    first = _lower(buf[a])
    if first == 110 or first == 105:  # nan / inf / infinity
        if _match_word(buf, a, b, np.array([110, 97, 110], dtype=np.uint8)):
            return True, np.nan
        if _match_word(buf, a, b, np.array([105, 110, 102], dtype=np.uint8)) or _match_word(
            buf, a, b, np.array([105, 110, 102, 105, 110, 105, 116, 121], dtype=np.uint8)
        ):
            return True, -np.inf if neg else np.inf
        return False, 0.0
    i, mant, ndig, exp10, seen_digit = _digits(buf, a, b, np.int64(0), 0, 0, False)
    if i < b and buf[i] == 46:
        i, mant, ndig, exp10, seen_frac = _digits(buf, i + 1, b, mant, ndig, exp10, True)
        seen_digit = seen_digit or seen_frac
    if not seen_digit:
        return False, 0.0
    if i < b and (buf[i] == 101 or buf[i] == 69):
        i += 1
        eneg = False
        if i < b and (buf[i] == 45 or buf[i] == 43):
            eneg = buf[i] == 45
            i += 1
        if i >= b:
            return False, 0.0
        e = 0
        while i < b and 48 <= buf[i] <= 57:
            if e < 100000:
                e = e * 10 + (buf[i] - 48)
            i += 1
        exp10 += -e if eneg else e
    if i != b:
        return False, 0.0
    return True, _value(mant, exp10, neg, pow10)


@numba.njit(cache=True, inline="always")
def _value(mant, exp10, neg, pow10):
    """``(-1)^neg mant 10^exp10`` (exact for |exp10| <= 22 and mant < 2^53: one rounding)."""
    value = float(mant)
    if mant == 0:
        value = 0.0
    elif 0 <= exp10 <= 22:
        value = value * pow10[exp10]
    elif -22 <= exp10 < 0:
        value = value / pow10[-exp10]
    else:
        value = value * 10.0**exp10
    return -value if neg else value


@numba.njit(cache=True, inline="always")
def _plain_number(buf, p, end, pow10):
    """The common cell in one pass: spaces, an optional sign, at most 18 digits with an
    optional decimal point (no exponent), spaces, then the comma or the line end.
    Returns (matched, value, position of the comma or line end); not matched: anything
    else (quotes, exponents, nan/inf, more digits, text), for :func:`_cell` and
    :func:`_parse_float`, which give the same value for what this matches (all digits
    are significant-or-leading within 18, so the mantissa is never cut). Its digit loops
    leave out :func:`_digits`' per-digit bookkeeping of significant digits, which that
    bound makes unnecessary and which costs about a fifth of the parse."""
    while p < end and _is_space(buf[p]):
        p += 1
    neg = False
    if p < end and (buf[p] == 45 or buf[p] == 43):
        neg = buf[p] == 45
        p += 1
    mant = np.int64(0)
    count = 0
    exp10 = 0
    while p < end and 48 <= buf[p] <= 57:
        mant = mant * 10 + (buf[p] - 48)
        count += 1
        p += 1
    if p < end and buf[p] == 46:
        p += 1
        while p < end and 48 <= buf[p] <= 57:
            mant = mant * 10 + (buf[p] - 48)
            count += 1
            exp10 -= 1
            p += 1
    if count == 0 or count > 18:
        return False, 0.0, p
    while p < end and _is_space(buf[p]):
        p += 1
    if p < end and buf[p] != 44:
        return False, 0.0, p
    return True, _value(mant, exp10, neg, pow10), p


@numba.njit(cache=True)
def parse_rows(buf, start, first_line, kinds, slot, values, spans, lines, err, pow10):
    """Parse data lines of ``buf`` from ``start`` into the rows of ``values`` (nnum,
    maxrows), ``spans`` (nstr, maxrows, 3: text start, end, quoted) and ``lines``
    (maxrows,), until the end of ``buf`` or ``maxrows`` rows.

    Returns (rows parsed, position reached, its line number); on an error, ``err`` =
    (code, line, column, cell_start, cell_end).
    """
    ncol = kinds.shape[0]
    maxrows = lines.shape[0]
    n = buf.shape[0]
    pos = start
    line = first_line
    row = 0
    while pos < n and row < maxrows:
        end, nxt = _line_extent(buf, pos)
        if _blank_or_comment(buf, pos, end):
            pos = nxt
            line += 1
            continue
        c = 0
        p = pos
        while True:
            if c < ncol and kinds[c] == FLOAT:
                matched, v, q = _plain_number(buf, p, end, pow10)
                if matched:
                    values[slot[c], row] = v
                    c += 1
                    p = q
                    if p < end:  # at the comma
                        p += 1
                        continue
                    break
            good, quoted, a, b, p = _cell(buf, p, end)
            if not good:
                _fail(err, E_QUOTE, line, c, 0, 0)
                return row, pos, line
            if c >= ncol:
                _fail(err, E_MANY, line, c, 0, 0)
                return row, pos, line
            k = kinds[c]
            if k == FLOAT:
                ok, v = _parse_float(buf, a, b, pow10)
                if not ok:
                    _fail(err, E_NUMBER, line, c, a, b)
                    return row, pos, line
                values[slot[c], row] = v
            elif k == STR:
                spans[slot[c], row, 0] = a
                spans[slot[c], row, 1] = b
                spans[slot[c], row, 2] = 1 if quoted else 0
            c += 1
            if p < end and buf[p] == 44:
                p += 1
                continue
            break
        if c < ncol:
            _fail(err, E_FEW, line, c, 0, 0)
            return row, pos, line
        lines[row] = line
        row += 1
        pos = nxt
        line += 1
    return row, pos, line


@numba.njit(cache=True, inline="always")
def _line_extent(buf, pos):
    """(end of the line's text without CR, start of the next line) from ``pos``."""
    n = buf.shape[0]
    eol = pos
    while eol < n and buf[eol] != 10:
        eol += 1
    end = eol
    if end > pos and buf[end - 1] == 13:
        end -= 1
    return end, eol + 1


@numba.njit(cache=True, inline="always")
def _blank_or_comment(buf, pos, end):
    j = pos
    while j < end and _is_space(buf[j]):
        j += 1
    return j == end or buf[j] == 35


@numba.njit(cache=True, inline="always")
def _cell(buf, p, end):
    """One cell starting at ``p``: (well formed, quoted, text start, text end, position
    after the cell: at the comma or the line end). A quoted cell's text is inside its
    quotes (doubled quotes kept); an unquoted one's without surrounding spaces."""
    while p < end and _is_space(buf[p]):
        p += 1
    if p < end and buf[p] == 34:
        q = p + 1
        a = q
        while q < end:
            if buf[q] == 34:
                if q + 1 < end and buf[q + 1] == 34:
                    q += 2
                    continue
                break
            q += 1
        if q >= end:  # not closed
            return False, True, a, q, q
        b = q
        p = q + 1
        while p < end and _is_space(buf[p]):
            p += 1
        return not (p < end and buf[p] != 44), True, a, b, p
    a = p
    while p < end and buf[p] != 44:
        p += 1
    b = p
    while b > a and _is_space(buf[b - 1]):
        b -= 1
    return True, False, a, b, p


@numba.njit(cache=True, inline="always")
def _fail(err, code, line, column, a, b):
    err[0] = code
    err[1] = line
    err[2] = column
    err[3] = a
    err[4] = b


@numba.njit(cache=True)
def categorize(buf, spans, max_unique):
    """Codes of equal cells of a text column: (codes (N,), first row of each code, count).

    Returns count = -1 when there are more than ``max_unique`` distinct cells.
    """
    n = spans.shape[0]
    codes = np.empty(n, dtype=np.int64)
    first = np.empty(max_unique, dtype=np.int64)
    count = 0
    for i in range(n):
        a, b, q = spans[i, 0], spans[i, 1], spans[i, 2]
        found = -1
        for u in range(count):
            j = first[u]
            a2, b2 = spans[j, 0], spans[j, 1]
            if b2 - a2 != b - a or spans[j, 2] != q:
                continue
            same = True
            for k in range(b - a):
                if buf[a + k] != buf[a2 + k]:
                    same = False
                    break
            if same:
                found = u
                break
        if found < 0:
            if count == max_unique:
                return codes, first, -1
            first[count] = i
            found = count
            count += 1
        codes[i] = found
    return codes, first, count
