"""The streaming step in one compiled call: check, load, IGRF schedule, EKF, output row.

:class:`sahrs.estimator.Estimator` keeps everything of a streaming run in one float
vector (:func:`new_buffer`), in parts that are named records:

* ``head`` (:data:`HEAD`): the frame's scalar samples (written by the Python wrapper,
  in the order of :data:`SAMPLE`), the time of the last accepted frame, the physical
  ranges of :data:`sahrs.validation.LIMITS`, the stored calibration's bias and matrix,
  the IGRF schedule of :func:`sahrs.estimator.driver.reference_field`;
* the kernel's records, the same as the batch's: ``inp`` (:data:`~sahrs.estimator.state.INPUT`),
  ``prm`` (:data:`~sahrs.estimator.settings.PARAM_DTYPE`), ``cal``, ``state``, ``work``;
* a block of output rows (:data:`sahrs.estimator.driver.ROW`), one per frame; a
  :class:`~sahrs.estimator.driver.FrameEstimate` reads its own row.

Besides that vector only the sample's three vectors cross into compiled code: numba's
dispatcher types a float64 vector in C but a structured array through Python, and it
unboxes a Python float much faster than a numpy scalar (the wrapper packs the scalars
into the head with :mod:`struct`). :func:`step` returns the offset of the frame's row,
or a negative code for what the wrapper finishes in Python: :data:`REFUSED` (the frame
breaks a rule of :func:`sahrs.validation.check_sample`: nothing was changed),
:data:`IGRF_DUE` (an IGRF evaluation is due at ``head.sched[1:5]``; then
:func:`finish`), :data:`NO_ROOM` (the block of rows is full: :func:`next_block`).
"""

from __future__ import annotations

import math
import struct

import numpy as np
from numba import njit, types

from sahrs.calibration.model import _calibrated
from sahrs.estimator import ekf
from sahrs.estimator.driver import ROW, _schedule_frame
from sahrs.estimator.settings import PARAM_DTYPE
from sahrs.estimator.state import CAL, INPUT, STATE, WORK, new_state, new_work
from sahrs.validation import LIMITS, MAX_TIME_STEP_S

__all__ = ["HEAD", "SAMPLE", "VECTORS", "REFUSED", "IGRF_DUE", "NO_ROOM", "N_ROWS", "pack_sample", "new_buffer",
           "next_block", "step", "finish", "part", "last_time", "due_point", "set_field"]  # fmt: skip

F8 = np.float64

SAMPLE = ("time_s", "tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s", "lat", "lon", "decimal_year")
"""The frame's scalars in ``head.sample``, in this order (:func:`pack_sample`)."""
VECTORS = ("gyro_b", "mag_b_nT", "load_factor_b")
"""The frame's vectors, the arguments of :func:`step` after the buffer, in this order."""
N_SAMPLE = len(SAMPLE)

HEAD = np.dtype([
    ("sample", F8, N_SAMPLE), ("last_t", F8), ("next_row", F8),
    # check_sample's rules: ranges of the scalars (time: none) and of the vectors, which
    # vector is required every frame, the longest step between frames
    ("sample_lo", F8, N_SAMPLE), ("sample_hi", F8, N_SAMPLE), ("vector_lo", F8, 3), ("vector_hi", F8, 3),
    ("vector_required", F8, 3), ("max_step", F8),
    # the stored calibration (calibrated 1: apply bias and M to the magnetic reading)
    ("calibrated", F8), ("cal_bias", F8, 3), ("cal_M", F8, (3, 3)),
    # the gyro-bias prior's mean (rad/s), subtracted from every gyro sample as in the batch
    ("gyro_prior", F8, 3),
    # reference field: fixed (1: the input record's field is the user's) or IGRF on the
    # batch's schedule (interval s, distance m; the schedule's memory)
    ("fixed_field", F8), ("igrf", F8, 2), ("sched", F8, 7),
    # 1: the next call of step finishes the loaded frame (after an IGRF evaluation)
    ("resume", F8),
])  # fmt: skip
"""The streaming wrapper's part of the buffer (see the module docstring)."""

REFUSED = -1
IGRF_DUE = -2
NO_ROOM = -3

N_ROWS = 256
"""Output rows per block: a new buffer (the head and records copied over) every N_ROWS
frames; a FrameEstimate kept keeps its buffer alive (N_ROWS rows of ROW and the records)."""

_PARTS = (("head", HEAD), ("inp", INPUT), ("prm", PARAM_DTYPE), ("cal", CAL), ("state", STATE), ("work", WORK))


def _spans(parts):
    """(start, stop) of each part in the float vector, and where the output rows begin."""
    spans, at = {}, 0
    for name, dtype in parts:
        assert all(dt.base == F8 for dt, _ in dtype.fields.values()), name  # all-float records
        spans[name] = (at, at + dtype.itemsize // 8)
        at += dtype.itemsize // 8
    return spans, at


_SPAN, _ROWS_AT = _spans(_PARTS)
_HEAD, _INP, _PRM, _CAL, _STATE, _WORK = (_SPAN[name] for name, _ in _PARTS)
_ROW_WIDTH = ROW.itemsize // 8
_ROW_OUTPUT = ekf.OUTPUT.itemsize // 8  # a row: the kernel's OUTPUT record, then the time
_ROW_TIME = ROW.fields["time_s"][1] // 8
assert _ROW_TIME == _ROW_OUTPUT and ROW.names[:-1] == ekf.OUTPUT.names
_HEAD_NEXT_ROW = _HEAD[0] + HEAD.fields["next_row"][1] // 8
_HEAD_LAST_T = _HEAD[0] + HEAD.fields["last_t"][1] // 8
_HEAD_SCHED = _HEAD[0] + HEAD.fields["sched"][1] // 8
_HEAD_RESUME = _HEAD[0] + HEAD.fields["resume"][1] // 8
_INP_FIELD = _INP[0] + INPUT.fields["field"][1] // 8

pack_sample = struct.Struct(f"{N_SAMPLE}d").pack_into
"""``pack_sample(buffer, 0, *scalars)``: the frame's scalars (floats, :data:`SAMPLE` order)
into ``head.sample`` (the head is the buffer's first part, the sample its first field)."""
assert _HEAD[0] == 0 and HEAD.fields["sample"][1] == 0


def part(buf, name):
    """The named part of a buffer as an array of one record (a view: writes go to the buffer)."""
    a, b = _SPAN[name]
    dtype = dict(_PARTS)[name]
    return buf[a:b].view(dtype)


def new_buffer(prm, cal, calibration, field_n_nT, igrf) -> np.ndarray:
    """A streaming run's buffer: ``prm`` the parameter record, ``cal`` the calibration
    record, ``calibration`` the :class:`~sahrs.calibration.model.Calibration` or None,
    ``field_n_nT`` a fixed reference field (3,) or None (IGRF), ``igrf`` (interval s,
    distance m) of the IGRF schedule."""
    buf = np.full(_ROWS_AT + N_ROWS * _ROW_WIDTH, np.nan)
    h = part(buf, "head")[0]
    h["last_t"] = -np.inf
    h["next_row"] = 0.0
    h["sample_lo"][0], h["sample_hi"][0] = -np.inf, np.inf
    for i, name in enumerate(SAMPLE[1:], start=1):
        h["sample_lo"][i], h["sample_hi"][i] = LIMITS[name][1:3]
    for i, name in enumerate(VECTORS):
        _shape, h["vector_lo"][i], h["vector_hi"][i], required = LIMITS[name]
        h["vector_required"][i] = 1.0 if required else 0.0
    h["max_step"] = MAX_TIME_STEP_S
    h["gyro_prior"] = cal[0]["gyro_prior"]
    h["calibrated"] = 0.0 if calibration is None else 1.0
    if calibration is not None:
        h["cal_bias"], h["cal_M"] = calibration._terms
    h["fixed_field"] = 0.0 if field_n_nT is None else 1.0
    if field_n_nT is not None:
        part(buf, "inp")[0]["field"] = np.asarray(field_n_nT, dtype=float).reshape(3)
    h["igrf"] = igrf
    h["resume"] = 0.0
    part(buf, "prm")[:] = prm
    part(buf, "cal")[:] = cal
    part(buf, "state")[:] = new_state()
    part(buf, "work")[:] = new_work()
    return buf


def next_block(buf) -> np.ndarray:
    """A new buffer with this one's head and records and an empty block of rows (the
    frames of the old block keep theirs)."""
    new = np.full(buf.shape[0], np.nan)
    new[:_ROWS_AT] = buf[:_ROWS_AT]
    new[_HEAD_NEXT_ROW] = 0.0
    return new


def last_time(buf) -> float:
    """Time of the last accepted frame (-inf before the first)."""
    return float(buf[_HEAD_LAST_T])


def due_point(buf) -> np.ndarray:
    """(lat, lon, alt m, year) of the IGRF evaluation due (after :data:`IGRF_DUE`)."""
    return buf[_HEAD_SCHED + 1:_HEAD_SCHED + 5]


def set_field(buf, field_n_nT) -> None:
    """The reference field (NED, nT) of this frame and the next ones, until the next evaluation."""
    buf[_INP_FIELD:_INP_FIELD + 3] = field_n_nT


# ---------------------------------------------------------------------------- compiled

_calibrated_compiled = njit(cache=True)(_calibrated)


@njit(cache=True, error_model="numpy", inline="always")
def _vector_refused(v, h, i):
    """check_sample's rules for the vector ``i`` of :data:`VECTORS`."""
    if v.shape[0] != 3:
        return True
    for j in range(3):
        x = v[j]
        if x != x:
            if h.vector_required[i] == 1.0:
                return True
        elif not h.vector_lo[i] <= x <= h.vector_hi[i]:  # also +-inf
            return True
    return False


@njit(cache=True, error_model="numpy", inline="always")
def sample_refused(h, gyro, mag, nf):
    """Does :func:`sahrs.validation.check_sample` refuse this frame (its values as floats)?"""
    s = h.sample
    t, last = s[0], h.last_t
    if not (math.isfinite(t) and t > last):
        return True
    if math.isfinite(last) and t - last > h.max_step:
        return True
    if _vector_refused(gyro, h, 0) or _vector_refused(mag, h, 1) or _vector_refused(nf, h, 2):
        return True
    for i in range(1, N_SAMPLE):
        x = s[i]
        if x == x and not h.sample_lo[i] <= x <= h.sample_hi[i]:
            return True
    return False


@njit(cache=True, error_model="numpy", inline="always")
def load_frame(h, fr, gyro, mag, nf):
    """The frame into the kernel's input record (the gyro less the gyro-bias prior's mean
    and the magnetic reading calibrated, as the batch's ``_inputs`` and
    :meth:`~sahrs.calibration.model.Calibration.apply` do)."""
    s = h.sample
    fr.t = s[0]
    for j in range(3):
        fr.gyro[j] = gyro[j] - h.gyro_prior[j]
        fr.nf[j] = nf[j]
    if h.calibrated == 1.0:
        m0, m1, m2 = _calibrated_compiled(mag[0], mag[1], mag[2], h.cal_bias, h.cal_M)
        fr.mag[0] = m0
        fr.mag[1] = m1
        fr.mag[2] = m2
    else:
        for j in range(3):
            fr.mag[j] = mag[j]
    fr.tas = s[1]
    fr.alpha = s[2]
    fr.beta = s[3]
    fr.alt = s[4]
    fr.alt_rate = s[5]


@njit(cache=True, error_model="numpy", inline="always")
def _head(buf):
    return buf[_HEAD[0]:_HEAD[1]].view(HEAD)[0]


@njit(cache=True, error_model="numpy", inline="always")  # one entry point holds the kernel's code
def _run(buf):
    """The EKF on the loaded frame (the batch's kernel and records), its row written;
    returns the row's offset."""
    h = _head(buf)
    k = int(h.next_row)
    at = _ROWS_AT + k * _ROW_WIDTH
    ekf.run_frames(buf[_INP[0]:_INP[1]].view(INPUT), buf[_PRM[0]:_PRM[1]].view(PARAM_DTYPE),
                   buf[_CAL[0]:_CAL[1]].view(CAL), buf[_STATE[0]:_STATE[1]].view(STATE),
                   buf[at:at + _ROW_OUTPUT].view(ekf.OUTPUT), buf[_WORK[0]:_WORK[1]].view(WORK))  # fmt: skip
    t = h.sample[0]
    buf[at + _ROW_TIME] = t
    h.last_t = t
    h.next_row = k + 1
    return at


_VEC = types.Array(types.float64, 1, "C")


@njit(types.int64(_VEC, _VEC, _VEC, _VEC), cache=True, error_model="numpy")
def step(buf, gyro, mag, nf):
    """One frame (scalars in ``head.sample``, the vectors float64 (3,)); returns its row's
    offset in ``buf``, or :data:`REFUSED` / :data:`IGRF_DUE` / :data:`NO_ROOM`."""
    h = _head(buf)
    if _ROWS_AT + (int(h.next_row) + 1) * _ROW_WIDTH > buf.shape[0]:
        return NO_ROOM
    if h.resume == 1.0:  # the frame left at IGRF_DUE, its field now set (finish)
        h.resume = 0.0
        return _run(buf)
    if sample_refused(h, gyro, mag, nf):
        return REFUSED
    load_frame(h, buf[_INP[0]:_INP[1]].view(INPUT)[0], gyro, mag, nf)
    s = h.sample
    if h.fixed_field != 1.0 and _schedule_frame(h.sched, s[0], s[6], s[7], s[4], s[8], h.igrf[0],
                                                h.igrf[1]):  # fmt: skip
        return IGRF_DUE
    return _run(buf)


def finish(buf) -> int:
    """The rest of a frame :func:`step` left at :data:`IGRF_DUE` (after :func:`set_field`);
    returns its row's offset. (The same compiled entry point: one copy of the kernel's
    machine code to compile and cache.)"""
    buf[_HEAD_RESUME] = 1.0
    return step(buf, _UNUSED, _UNUSED, _UNUSED)


_UNUSED = np.full(3, np.nan)
