"""The estimates file: the estimator's output as CSV, one row per input frame.

Columns (degrees at the edge, as every sahrs file)::

    time_s, roll_deg, pitch_deg, heading_deg (true, 0-360), mag_heading_deg (0-360),
    roll_sigma_deg, pitch_sigma_deg, heading_sigma_deg,
    gyro_bias_x_deg_s, gyro_bias_y_deg_s, gyro_bias_z_deg_s,
    mag_bias_x_nT, mag_bias_y_nT, mag_bias_z_nT,
    aligned (1/0), mag_status, pitch_status, roll_status (sahrs.estimator.Status codes),
    mag_nis, pitch_nis, roll_nis (empty when no update was formed),
    alpha_bias_deg, beta_bias_deg, ny_bias_g, roll_scale (the air-data error states;
    optional when reading: files written before them read as NaN),
    integrity (sahrs.estimator.Integrity bits: coasted over a gap, re-aligning after a gap
    or a divergence, sigma widened; optional when reading: 0)

A comment line before the header, ``# record_fingerprint: ...``, names the flight
record the estimates were computed from (:func:`record_fingerprint`: a few rows' time
and gyros); ``sahrs evaluate`` refuses estimates whose fingerprint disagrees with the
reference (:func:`check_fingerprint`). Files without it (written by older versions, or
from sensors that came from no record file) are read as before.

A sigma of ``inf`` marks frames while the filter re-aligns (the held attitude is not
trusted).

Empty cells mean NaN (before the first attitude exists). The direction cosine matrix is
not written; :func:`read_estimates` rebuilds it from the Euler angles.
"""

from __future__ import annotations

import numpy as np

from sahrs.errors import InputError
from sahrs.estimator import MEASUREMENTS, Estimates
from sahrs.io.table import BLOCK_ROWS, read_table, write_table_blocks
from sahrs.rotation import dcm_from_euler

__all__ = ["write_estimates", "write_estimates_blocks", "read_estimates", "COLUMNS", "AIR_BIAS_COLUMNS", "INTEGRITY_COLUMN",
           "record_fingerprint", "read_fingerprint", "check_fingerprint", "FINGERPRINT_KEY",
           "FINGERPRINT_SAMPLES"]

COLUMNS = (
    "time_s", "roll_deg", "pitch_deg", "heading_deg", "mag_heading_deg",
    "roll_sigma_deg", "pitch_sigma_deg", "heading_sigma_deg",
    "gyro_bias_x_deg_s", "gyro_bias_y_deg_s", "gyro_bias_z_deg_s",
    "mag_bias_x_nT", "mag_bias_y_nT", "mag_bias_z_nT",
    "aligned", "mag_status", "pitch_status", "roll_status", "mag_nis", "pitch_nis", "roll_nis",
)  # fmt: skip

AIR_BIAS_COLUMNS = ("alpha_bias_deg", "beta_bias_deg", "ny_bias_g", "roll_scale")
"""Written after COLUMNS; optional when reading."""

INTEGRITY_COLUMN = "integrity"
"""Written last; optional when reading (0: nothing happened)."""

FINGERPRINT_KEY = "record_fingerprint"
"""The key of the estimates file's comment line that holds the record's fingerprint."""

FINGERPRINT_SAMPLES = 24
"""Rows of the record in its fingerprint, evenly spread from the first to the last."""
FINGERPRINT_TOL_S = 5e-5
"""Times within this of each other are the same row (the record's time has 6 decimals)."""
FINGERPRINT_TOL_DEG_S = 1e-4
"""Gyro readings of one row agree within this (written with 6 decimals in deg/s); two
flights' gyros differ by their noise, hundredths of a deg/s and more."""


_DECIMALS = {
    "time_s": 4, "roll_deg": 4, "pitch_deg": 4, "heading_deg": 4, "mag_heading_deg": 4,
    "roll_sigma_deg": 4, "pitch_sigma_deg": 4, "heading_sigma_deg": 4,
    "gyro_bias_x_deg_s": 5, "gyro_bias_y_deg_s": 5, "gyro_bias_z_deg_s": 5,
    "mag_bias_x_nT": 2, "mag_bias_y_nT": 2, "mag_bias_z_nT": 2,
    "mag_nis": 4, "pitch_nis": 4, "roll_nis": 4,
    "alpha_bias_deg": 4, "beta_bias_deg": 4, "ny_bias_g": 5, "roll_scale": 5,
}  # fmt: skip


def _columns(est: Estimates, rows: slice) -> dict:
    """The file's columns (degrees, 0-360 headings) of the rows ``rows``."""
    deg = np.degrees
    cols = {
        "time_s": est.time_s[rows],
        "roll_deg": deg(est.roll[rows]),
        "pitch_deg": deg(est.pitch[rows]),
        "heading_deg": deg(est.heading[rows]) % 360.0,
        "mag_heading_deg": deg(est.mag_heading[rows]) % 360.0,
        "roll_sigma_deg": deg(est.roll_sigma[rows]),
        "pitch_sigma_deg": deg(est.pitch_sigma[rows]),
        "heading_sigma_deg": deg(est.heading_sigma[rows]),
    }
    for j, ax in enumerate("xyz"):
        cols[f"gyro_bias_{ax}_deg_s"] = deg(est.gyro_bias_b[rows, j])
    for j, ax in enumerate("xyz"):
        cols[f"mag_bias_{ax}_nT"] = np.asarray(est.mag_bias_b_nT[rows, j], float)
    cols["aligned"] = np.asarray(est.aligned[rows], dtype=bool)
    for g, name in enumerate(MEASUREMENTS):
        cols[f"{name}_status"] = np.asarray(est.status[rows, g], dtype=np.int64)
    for g, name in enumerate(MEASUREMENTS):
        cols[f"{name}_nis"] = np.asarray(est.nis[rows, g], float)
    ab = np.asarray(est.air_data_bias[rows], float)
    cols["alpha_bias_deg"] = deg(ab[:, 0])
    cols["beta_bias_deg"] = deg(ab[:, 1])
    cols["ny_bias_g"] = ab[:, 2]
    cols["roll_scale"] = ab[:, 3]
    flags = est.integrity if est.integrity is not None else np.zeros(len(est.time_s), np.int8)
    cols[INTEGRITY_COLUMN] = np.asarray(flags[rows], dtype=np.int64)
    return cols


def record_fingerprint(sensors) -> str:
    """The fingerprint of the flight record a set of estimates is computed from.

    :data:`FINGERPRINT_SAMPLES` rows spread evenly over the record, each as
    ``time_s/gyro_x/gyro_y/gyro_z`` (s, deg/s, 6 decimals), separated by spaces: the
    columns every record has. Samples rather than a hash, so that a reference holding
    only some of the rows (a record decimated or cut) is still checked on the rows it has.
    """
    t = np.asarray(sensors.time_s, dtype=float)
    g = np.degrees(np.asarray(sensors.gyro_b, dtype=float))
    rows = np.unique(np.round(np.linspace(0, t.shape[0] - 1, FINGERPRINT_SAMPLES)).astype(int)) if t.size else []
    return " ".join(f"{t[k]:.6f}/{g[k, 0]:.6f}/{g[k, 1]:.6f}/{g[k, 2]:.6f}" for k in rows)


def _parse_fingerprint(path, text: str) -> np.ndarray:
    """(M, 4) of time_s and gyro deg/s from a fingerprint line; InputError when malformed."""
    try:
        rows = [[float(x) for x in item.split("/")] for item in text.split()]
        out = np.array(rows, dtype=float)
    except ValueError:
        out = np.empty((0, 0))
    if out.ndim != 2 or out.shape[0] == 0 or out.shape[1] != 4 or not np.isfinite(out).all():
        raise InputError(f"estimates file {path}: the {FINGERPRINT_KEY} line is malformed (expected "
                         "time_s/gyro_x/gyro_y/gyro_z samples separated by spaces)")
    return out


def write_estimates(path, est: Estimates, *, fingerprint: str | None = None) -> None:
    """Write :class:`~sahrs.estimator.Estimates` as CSV (atomic: no partial file on error).

    ``fingerprint`` (:func:`record_fingerprint` of the input record) is written as a
    comment line before the header. Converted and written a block of rows at a time:
    memory beyond the estimates themselves stays bounded (:data:`sahrs.io.table.BLOCK_ROWS`).
    """
    write_estimates_blocks(path, est.blocks(BLOCK_ROWS), fingerprint=fingerprint)


def write_estimates_blocks(path, blocks, *, fingerprint: str | None = None) -> None:
    """Write the :class:`~sahrs.estimator.Estimates` of consecutive blocks of rows as
    one estimates CSV, atomically (the file of :func:`write_estimates` on the blocks put
    together; no file when the iterator raises). Each block is converted and written as
    it comes: a producer that makes them on demand
    (:func:`sahrs.estimator.run_batch_blocks`) keeps one block in memory."""
    comments = () if fingerprint is None else (f"{FINGERPRINT_KEY}: {fingerprint}",)
    write_table_blocks(path, COLUMNS + AIR_BIAS_COLUMNS + (INTEGRITY_COLUMN,),
                       (_columns(est, slice(None)) for est in blocks), decimals=_DECIMALS, comments=comments)


def read_fingerprint(path) -> str | None:
    """The record fingerprint of an estimates file's leading comment lines, or None."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(4096)
    except OSError as exc:
        raise InputError(f"estimates file {path}: cannot read ({exc.strerror or exc})") from None
    for line in raw.splitlines():
        text = line.strip().lstrip(b"\xef\xbb\xbf")
        if not text:
            continue
        if not text.startswith(b"#"):
            return None  # the header: no fingerprint before it
        key, _, value = text[1:].decode("utf-8", "replace").partition(":")
        if key.strip() == FINGERPRINT_KEY:
            return value.strip()
    return None


def check_fingerprint(path, reference) -> bool:
    """Refuse (InputError) estimates computed from another record than ``reference``.

    ``reference`` is the :class:`~sahrs.data.FlightRecord` the estimates are judged
    against. The fingerprint's samples at times the reference also has must carry the
    reference's gyro readings. Returns False (nothing checked) for a file without a
    fingerprint or when none of its times is a row of the reference, True when checked.
    """
    stored = read_fingerprint(path)
    if stored is None:
        return False
    samples = _parse_fingerprint(path, stored)
    t_ref = np.asarray(reference.sensors.time_s, dtype=float)
    g_ref = np.degrees(np.asarray(reference.sensors.gyro_b, dtype=float))
    k = np.clip(np.searchsorted(t_ref, samples[:, 0]), 1, max(t_ref.shape[0] - 1, 1))
    k = np.where(np.abs(t_ref[k - 1] - samples[:, 0]) <= np.abs(t_ref[k] - samples[:, 0]), k - 1, k)
    same_time = np.abs(t_ref[k] - samples[:, 0]) <= FINGERPRINT_TOL_S
    if not same_time.any():
        return False
    differ = same_time & (np.abs(g_ref[k] - samples[:, 1:]) > FINGERPRINT_TOL_DEG_S).any(axis=1)
    if differ.any():
        j = int(np.flatnonzero(differ)[0])
        raise InputError(
            f"estimates file {path}: computed from another flight record: at {samples[j, 0]:.6f} s its record's "
            f"gyros read {', '.join(f'{x:.4f}' for x in samples[j, 1:])} deg/s, the reference's "
            f"{', '.join(f'{x:.4f}' for x in g_ref[k[j]])} ({np.count_nonzero(differ)} of "
            f"{np.count_nonzero(same_time)} fingerprint rows differ): run `sahrs run` on the reference's record")
    return True


def read_estimates(path) -> Estimates:
    """Read an estimates CSV written by :func:`write_estimates` (angles back to rad)."""
    t = read_table(path, required=COLUMNS, name="estimates file")
    rad = np.radians
    n = t["time_s"].shape[0]
    if n == 0:
        raise InputError(f"estimates file {path}: no data rows (header only)")
    time_s = t["time_s"]
    bad = np.flatnonzero(~np.isfinite(time_s))
    if bad.size:
        raise InputError(f"estimates file {path}: {t.where(int(bad[0]), 'time_s')}: empty or not a number")
    back = np.flatnonzero(np.diff(time_s) <= 0.0)
    if back.size:
        k = int(back[0]) + 1
        raise InputError(
            f"estimates file {path}: {t.where(k, 'time_s')}: time {time_s[k]:g} s does not increase "
            f"(previous row: {time_s[k - 1]:g} s)"
        )
    # physical ranges of the angles (NaN allowed: no estimate yet); sigmas >= 0
    for name, lo, hi in (("roll_deg", -360.0, 360.0), ("pitch_deg", -90.0, 90.0), ("heading_deg", -360.0, 360.0),
                         ("mag_heading_deg", -360.0, 360.0), ("roll_sigma_deg", 0.0, np.inf),
                         ("pitch_sigma_deg", 0.0, np.inf), ("heading_sigma_deg", 0.0, np.inf)):
        v = t[name]
        with np.errstate(invalid="ignore"):
            out = np.flatnonzero(np.isfinite(v) & ((v < lo) | (v > hi)) | (v == -np.inf))
        if out.size:
            row = int(out[0])
            raise InputError(
                f"estimates file {path}: {t.where(row, name)}: {v[row]:g} is outside {lo:g}..{hi:g}"
            )
    for name in ("aligned", "mag_status", "pitch_status", "roll_status"):
        v = t[name]
        if np.any(~np.isfinite(v)):
            row = int(np.flatnonzero(~np.isfinite(v))[0])
            raise InputError(f"estimates file {path}: {t.where(row, name)}: empty or not a number")
    status = np.stack([t[f"{m}_status"] for m in MEASUREMENTS], axis=1)
    if np.any((status < 0) | (status > 6) | (status != np.round(status))):
        raise InputError(f"estimates file {path}: a status column holds a code outside 0..6")
    roll, pitch = (rad(t["roll_deg"]) + np.pi) % (2 * np.pi) - np.pi, rad(t["pitch_deg"])
    nan = np.full(n, np.nan)
    air = np.stack([t.get(c, nan) for c in AIR_BIAS_COLUMNS], axis=1)
    air[:, :2] = rad(air[:, :2])
    heading = (rad(t["heading_deg"]) + np.pi) % (2 * np.pi) - np.pi
    flags = t.get(INTEGRITY_COLUMN, np.zeros(n))
    if np.any(~np.isfinite(flags) | (flags < 0) | (flags > 127) | (flags != np.round(flags))):
        raise InputError(f"estimates file {path}: the integrity column holds a value outside 0..127")
    return Estimates(
        time_s=np.asarray(t["time_s"], float),
        roll=roll,
        pitch=pitch,
        heading=heading,
        mag_heading=(rad(t["mag_heading_deg"]) + np.pi) % (2 * np.pi) - np.pi,
        roll_sigma=rad(t["roll_sigma_deg"]),
        pitch_sigma=rad(t["pitch_sigma_deg"]),
        heading_sigma=rad(t["heading_sigma_deg"]),
        C_bn=dcm_from_euler(roll, pitch, heading).reshape(n, 3, 3),
        gyro_bias_b=rad(np.stack([t[f"gyro_bias_{a}_deg_s"] for a in "xyz"], axis=1)),
        mag_bias_b_nT=np.stack([t[f"mag_bias_{a}_nT"] for a in "xyz"], axis=1),
        aligned=t["aligned"] == 1.0,
        status=status.astype(np.int8),
        nis=np.stack([t[f"{m}_nis"] for m in MEASUREMENTS], axis=1),
        air_data_bias=air,
        integrity=flags.astype(np.int8),
    )
