"""Tiny writers of PX4 ULog, ArduPilot DataFlash and MAVLink tlog files for reader tests.

They write what the sample logs in ../shared/logsamples lack (a real fixed-wing ULog,
DataFlash logs with every message and both time formats, a telemetry log), with
known contents, so that the readers can be checked against exact values. Only the
parts of each format the readers need: ULog header, flags, formats, subscriptions and
data messages (ULog spec, docs.px4.io "ULog File Format"); DataFlash FMT (+ UNIT,
MULT, FMTU) and data messages packed with pymavlink's own format table; tlog records
(8-byte big-endian microseconds since 1970, then the MAVLink packet built by pymavlink).
"""

from __future__ import annotations

import struct

_ULOG_TYPES = {"uint64_t": "Q", "float": "f", "int32_t": "i", "uint8_t": "B", "double": "d", "int64_t": "q",
               "uint16_t": "H", "int16_t": "h"}  # fmt: skip


def write_ulog(path, topics, *, cut_bytes: int = 0) -> None:
    """``topics``: list of ``(name, multi_id, [(ctype, field, count)], rows)``; rows are
    tuples in field order, the first the timestamp (us)."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))

    def msg(kind, payload):
        out.extend(struct.pack("<HB", len(payload), ord(kind)) + payload)

    msg("B", bytes(40))  # flag bits: no incompatible flags
    done = set()
    for name, _, fields, _ in topics:
        if name not in done:
            done.add(name)
            spec = "".join(f"{t}[{n}] {f};" if n > 1 else f"{t} {f};" for t, f, n in fields)
            msg("F", f"{name}:{spec}".encode())
    for i, (name, multi, _, _) in enumerate(topics):
        msg("A", struct.pack("<BH", multi, i) + name.encode())
    fmts = ["<" + "".join(_ULOG_TYPES[t] * n for t, _, n in fields) for _, _, fields, _ in topics]
    events = sorted((rows[j][0], i, j) for i, (_, _, _, rows) in enumerate(topics) for j in range(len(rows)))
    for _, i, j in events:
        msg("D", struct.pack("<H", i) + struct.pack(fmts[i], *topics[i][3][j]))
    with open(path, "wb") as fh:
        fh.write(bytes(out[: len(out) - cut_bytes]))


def write_dataflash(path, messages, *, units=None, cut_bytes: int = 0) -> None:
    """``messages``: list of ``(name, format, "Col1,Col2,...", rows)`` (rows in time order
    per message; all rows are interleaved by their first field). ``units``:
    ``{name: "unit ids"}`` with ids from ``UNITS`` below, written as FMTU messages."""
    from pymavlink.DFReader import FORMAT_TO_STRUCT

    head = b"\xa3\x95"
    out = bytearray()

    def struct_of(fmt):
        return "<" + "".join(FORMAT_TO_STRUCT[c][0] for c in fmt)

    def pack(fmt, values):
        vals = []
        for c, v in zip(fmt, values):
            mult = FORMAT_TO_STRUCT[c][1]
            if isinstance(v, str):
                v = v.encode()
            elif mult is not None:
                v = int(round(v / mult))
            elif c in "bBhHiIqQM":
                v = int(v)
            vals.append(v)
        return struct.pack(struct_of(fmt), *vals)

    defs = [("FMT", "BBnNZ", "Type,Length,Name,Format,Columns")]
    if units:
        defs += [("UNIT", "QbZ", "TimeUS,Id,Label"), ("MULT", "Qbd", "TimeUS,Id,Mult"),
                 ("FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")]  # fmt: skip
    defs += [(n, f, c) for n, f, c, _ in messages]
    ids = {}
    for k, (name, fmt, cols) in enumerate(defs):
        ids[name] = 0x80 if name == "FMT" else 0x81 + k
        length = 3 + struct.calcsize(struct_of(fmt))
        out += head + bytes([0x80]) + pack("BBnNZ", (ids[name], length, name, fmt, cols))
    if units:
        for uid, label in UNITS.items():
            out += head + bytes([ids["UNIT"]]) + pack("QbZ", (0, ord(uid), label))
        out += head + bytes([ids["MULT"]]) + pack("Qbd", (0, ord("-"), 0.0))
        for name, uids in units.items():
            out += head + bytes([ids["FMTU"]]) + pack("QBNN", (0, ids[name], uids, "-" * len(uids)))
    rows = sorted((row[0], name, fmt, row) for name, fmt, _, rs in messages for row in rs)
    for _, name, fmt, row in rows:
        out += head + bytes([ids[name]]) + pack(fmt, row)
    with open(path, "wb") as fh:
        fh.write(bytes(out[: len(out) - cut_bytes]))


UNITS = {"s": "s", "E": "rad/s", "o": "m/s/s", "G": "mGauss", "n": "m/s", "m": "m", "d": "deg", "h": "degheading",
         "D": "deglatitude", "U": "deglongitude", "A": "A", "-": "", "#": "instance"}  # fmt: skip


def write_tlog(path, messages) -> None:
    """``messages``: list of ``(unix_time_s, name, dict of fields)``, written in that order."""
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with open(path, "wb") as fh:
        for t, name, fields in messages:
            msg = getattr(mavlink, f"MAVLink_{name.lower()}_message")(**fields)
            fh.write(struct.pack(">Q", int(round(t * 1e6))) + msg.pack(mav))
