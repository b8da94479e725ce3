"""Batch and streaming front ends of the SAHRS EKF; both run :func:`sahrs.estimator.ekf.run_frames`.

The estimator reads only :class:`sahrs.data.SensorData` (which has no INS field: the
attitude stays independent of the INS, paper §2), an optional stored magnetic
calibration (paper §5) and :class:`~sahrs.estimator.settings.Settings`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from sahrs.calibration.model import Calibration
from sahrs.data import SensorData
from sahrs.errors import InputError
from sahrs.estimator import ekf, state
from sahrs.estimator.memory import GyroBias, check_gyro_bias
from sahrs.estimator.settings import PARAM_DTYPE, Settings
from sahrs.validation import check_sample

__all__ = ["Status", "Integrity", "MEASUREMENTS", "Estimates", "FrameEstimate", "Estimator", "run_batch", "run_batch_blocks",
           "reference_field"]

MEASUREMENTS = ("mag", "pitch", "roll")
"""Measurement groups, the columns of ``Estimates.status`` and ``Estimates.nis``."""


class Status(enum.IntEnum):
    """Why a measurement group was or was not used in a frame."""

    USED = 0
    """Used: the update was applied (pitch/roll: the sample entered the averaging block,
    or, on the frame that closes a block, the block's update was applied)."""
    NO_SAMPLE = 1
    """The sensor has no new sample in this frame (NaN, slower rate, dropout)."""
    CONDITIONS = 2
    """The measurement's assumptions do not hold (roll gating, vertical flight, fast
    rotation) or too few valid samples in the block."""
    CHI2 = 3
    """Rejected by the chi-square gate on its normalized innovation."""
    DISTURBANCE = 4
    """Magnetic sample rejected: strength or dip disagrees with IGRF."""
    INVALID = 5
    """Input NaN in part, out of range, or no reference field (position/date)."""
    ALIGNING = 6
    """Before alignment (initialization without INS still running)."""


class Integrity(enum.IntFlag):
    """Bits of ``Estimates.integrity``: what the integrity supervisor did in a frame
    (:mod:`sahrs.estimator.supervisor`)."""

    COAST = state.IF_COAST
    """The step to this frame was longer than ``gap_coast_s`` (a hole or a clock jump):
    coasted with the covariance grown over it, or re-aligning (below)."""
    REALIGN_GAP = state.IF_REALIGN_GAP
    """Re-aligning after a gap too long to coast (set until the filter is initialized
    again; meanwhile the held attitude is reported with an infinite sigma)."""
    DIVERGED = state.IF_DIVERGED
    """Re-aligning after a divergence (non-finite state, bias beyond its physical bound);
    set until the filter is initialized again."""
    WIDENED = state.IF_WIDENED
    """A measurement group's NIS statistic was above its chi-square band: the covariance
    was widened in this frame."""
    AIR_RESET = state.IF_AIR_RESET
    """An air-data error estimate (vane bias, lateral load-factor bias) was beyond
    ``air_bias_reset_sigmas`` of its prior: what the filter had learnt of the air-data
    errors was dropped, back to their priors, in this frame."""


@dataclass(frozen=True)
class Estimates:
    """Estimator output, one row per input frame (angles in rad, true heading).

    Attributes
    ----------
    time_s : (N,)
    roll, pitch, heading : (N,)
        ZYX Euler angles (paper §3.1 formulas); heading true, in [-pi, pi). NaN before
        the provisional attitude exists.
    mag_heading : (N,)
        Magnetic heading: heading minus the IGRF declination.
    roll_sigma, pitch_sigma, heading_sigma : (N,)
        1-sigma from the filter covariance (rad).
    C_bn : (N, 3, 3)
    gyro_bias_b : (N, 3)
        Gyro-bias estimate (rad/s).
    gyro_bias_sigma_b : (N, 3) or None
        Its 1-sigma per axis (rad/s; inf while re-aligning, NaN before the first
        attitude; None for estimates read from a file, which does not carry it): with
        ``gyro_bias_b``, the gyro-bias memory of the run (:func:`sahrs.estimator.gyro_bias_memory`).
    mag_bias_b_nT : (N, 3)
        Residual magnetic-bias estimate (nT).
    air_data_bias : (N, 4)
        Estimates of the air-data error states ``AIR_BIAS``: alpha-vane bias (rad),
        beta-vane bias (rad), lateral load-factor bias (g), relative error of the
        load-factor roll's numerator (docs/estimator.md section 3a); 0 for a state with
        zero prior sigma. NaN in files that do not have them.
    aligned : (N,) bool
    status : (N, 3) int8
        :class:`Status` per group of :data:`MEASUREMENTS`.
    nis : (N, 3)
        Normalized innovation squared when an update was formed (NaN otherwise).
    integrity : (N,) int8 or None
        :class:`Integrity` bits per frame (None in files that do not have them).
    """

    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    mag_heading: np.ndarray
    roll_sigma: np.ndarray
    pitch_sigma: np.ndarray
    heading_sigma: np.ndarray
    C_bn: np.ndarray
    gyro_bias_b: np.ndarray
    mag_bias_b_nT: np.ndarray
    aligned: np.ndarray
    status: np.ndarray
    nis: np.ndarray
    air_data_bias: np.ndarray
    integrity: np.ndarray | None = None
    gyro_bias_sigma_b: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def rows(self, rows: slice) -> Estimates:
        """The estimates of the frames ``rows`` (views of these arrays)."""
        return Estimates(**{f.name: None if getattr(self, f.name) is None else getattr(self, f.name)[rows]
                            for f in fields(self)})

    def blocks(self, size: int):
        """The estimates in consecutive blocks of ``size`` rows (views), at least one (an
        empty one for estimates without rows)."""
        return (self.rows(slice(i, i + size)) for i in range(0, max(len(self), 1), size))

    def padded_before(self, time_s) -> Estimates:
        """These estimates on the longer time axis ``time_s`` that ends with ``self.time_s``:
        the earlier rows, before the estimator was switched on, hold no estimate (NaN
        angles and sigmas, not aligned, every group :attr:`Status.ALIGNING`)."""
        time_s = np.asarray(time_s, dtype=float)
        n, k = time_s.shape[0], len(self)
        if n < k or not np.array_equal(time_s[n - k:], self.time_s):
            raise ValueError("padded_before: time_s must end with the estimates' own time axis")

        def pad(a, fill):
            a = np.asarray(a)
            out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
            out[n - k:] = a
            return out

        flags = self.integrity if self.integrity is not None else np.zeros(k, np.int8)
        bias_sigma = None if self.gyro_bias_sigma_b is None else pad(self.gyro_bias_sigma_b, np.nan)
        return Estimates(
            time_s, *(pad(getattr(self, f), np.nan) for f in (
                "roll", "pitch", "heading", "mag_heading", "roll_sigma", "pitch_sigma", "heading_sigma", "C_bn",
                "gyro_bias_b", "mag_bias_b_nT")),
            aligned=pad(self.aligned, False), status=pad(self.status, Status.ALIGNING), nis=pad(self.nis, np.nan),
            air_data_bias=pad(self.air_data_bias, np.nan), integrity=pad(flags, 0), gyro_bias_sigma_b=bias_sigma,
        )  # fmt: skip

    @property
    def roll_deg(self) -> np.ndarray:
        """Roll in degrees, (-180, 180]."""
        return np.degrees(self.roll)

    @property
    def pitch_deg(self) -> np.ndarray:
        """Pitch in degrees, [-90, 90]."""
        return np.degrees(self.pitch)

    @property
    def heading_deg(self) -> np.ndarray:
        """True heading in degrees, [0, 360), as in the estimates file."""
        return np.degrees(self.heading) % 360.0


ROW = np.dtype(state.OUTPUT.descr + [("time_s", np.float64)])
"""One streaming frame's estimates as :class:`Estimator` stores them (a row of floats):
the kernel's :data:`~sahrs.estimator.state.OUTPUT` record, then the frame's time."""


def _span(field):
    dtype, offset = ROW.fields[field]
    return offset // 8, offset // 8 + max(1, int(np.prod(dtype.shape)))


def _read_only(buf):
    """A memoryview of a read-only view of the float vector ``buf``: what a
    :class:`FrameEstimate` reads its row from (its arrays cannot be written; the
    estimator writes through ``buf``)."""
    view = buf.view()
    view.flags.writeable = False
    return memoryview(view)


def _float_field(field, doc):
    i = _span(field)[0]
    return property(lambda fe: fe._m[fe._o + i], doc=doc)


def _array_field(field, doc, shape=None):
    a, b = _span(field)
    if shape is None:
        return property(lambda fe: fe._m.obj[fe._o + a:fe._o + b], doc=doc)
    return property(lambda fe: fe._m.obj[fe._o + a:fe._o + b].reshape(shape), doc=doc)


class FrameEstimate:
    """One frame of :class:`Estimates` (scalars; ``C_bn`` (3, 3), vectors (3,)); immutable.

    Angles in radians as everywhere inside sahrs (heading in [-pi, pi)); ``roll_deg``,
    ``pitch_deg`` and ``heading_deg`` (0-360) give them as the files carry them.

    ``FrameEstimate(time_s, roll, pitch, heading, mag_heading, roll_sigma, pitch_sigma,
    heading_sigma, C_bn, gyro_bias_b, mag_bias_b_nT, aligned, status, nis, air_data_bias,
    integrity=0, gyro_bias_sigma_b=(nan, nan, nan))`` (by position or name) makes one;
    :meth:`Estimator.step` returns one that reads the row the estimator wrote for the
    frame (no copy per frame). Like a named
    tuple it iterates, indexes and unpacks in the order of :attr:`_fields`, and has
    :meth:`_asdict` and :meth:`_replace`. The arrays are views of the frame's row; a
    frame kept keeps the estimator's block of rows alive
    (:data:`sahrs.estimator.stream.N_ROWS` frames).
    """

    # a memoryview of the float vector that holds the frame's ROW (its items are Python
    # floats; .obj is the vector), and where the row starts
    __slots__ = ("_m", "_o")
    _fields = ("time_s", "roll", "pitch", "heading", "mag_heading", "roll_sigma", "pitch_sigma", "heading_sigma",
               "C_bn", "gyro_bias_b", "mag_bias_b_nT", "aligned", "status", "nis", "air_data_bias", "integrity",
               "gyro_bias_sigma_b")

    time_s = _float_field("time_s", "Time of the frame (s).")
    roll = _float_field("roll", "Roll (rad); NaN before the provisional attitude exists.")
    pitch = _float_field("pitch", "Pitch (rad).")
    heading = _float_field("heading", "True heading (rad), in [-pi, pi).")
    mag_heading = _float_field("mag_heading", "Magnetic heading (rad): heading minus the IGRF declination.")
    roll_sigma = _float_field("roll_sigma", "1-sigma of roll (rad).")
    pitch_sigma = _float_field("pitch_sigma", "1-sigma of pitch (rad).")
    heading_sigma = _float_field("heading_sigma", "1-sigma of heading (rad).")
    C_bn = _array_field("C_bn", "Attitude DCM (3, 3).", (3, 3))
    gyro_bias_b = _array_field("gyro_bias", "Gyro-bias estimate (3,) rad/s.")
    gyro_bias_sigma_b = _array_field("gyro_bias_sigma", "Its 1-sigma (3,) rad/s, as Estimates.gyro_bias_sigma_b.")
    mag_bias_b_nT = _array_field("mag_bias", "Residual magnetic-bias estimate (3,) nT.")
    nis = _array_field("nis", "Normalized innovation squared per group of MEASUREMENTS (NaN: no update).")
    air_data_bias = _array_field("air_bias", "Air-data error estimates (4,), as Estimates.air_data_bias.")

    @property
    def aligned(self) -> bool:
        """Aligned (the first pitch and roll block updates applied)."""
        return self._m[self._o + _ALIGNED] == 1.0

    @property
    def status(self) -> np.ndarray:
        """:class:`Status` per group of :data:`MEASUREMENTS` (3,) int8."""
        return self._m.obj[self._o + _STATUS[0]:self._o + _STATUS[1]].astype(np.int8)

    @property
    def integrity(self) -> int:
        """:class:`Integrity` bits of the frame."""
        return int(self._m[self._o + _INTEGRITY])

    def __init__(self, *values, **named):
        given = dict(zip(self._fields, values))
        if len(values) > len(self._fields) or set(given) & set(named) or set(named) - set(self._fields):
            raise TypeError(f"FrameEstimate takes the fields {self._fields} once each, by position or name")
        given = {"integrity": 0, "gyro_bias_sigma_b": (np.nan, np.nan, np.nan), **given, **named}
        missing = [f for f in self._fields if f not in given]
        if missing:
            raise TypeError(f"FrameEstimate missing {missing}")
        row = np.empty(ROW.itemsize // 8)
        for name, field in _FRAME_FIELDS:
            a, b = _span(field)
            row[a:b] = np.ravel(np.asarray(given[name], dtype=float))
        self._m, self._o = _read_only(row), 0

    def __iter__(self):
        return (getattr(self, f) for f in self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __getitem__(self, i):
        return tuple(self)[i]

    def _asdict(self) -> dict:
        return dict(zip(self._fields, self))

    def _replace(self, **changes) -> FrameEstimate:
        return FrameEstimate(**{**self._asdict(), **changes})

    def __reduce__(self):
        return FrameEstimate, tuple(self)

    def __repr__(self) -> str:
        return "FrameEstimate(" + ", ".join(f"{f}={v!r}" for f, v in self._asdict().items()) + ")"

    @property
    def roll_deg(self) -> float:
        """Roll in degrees, (-180, 180]."""
        return math.degrees(self.roll)

    @property
    def pitch_deg(self) -> float:
        """Pitch in degrees, [-90, 90]."""
        return math.degrees(self.pitch)

    @property
    def heading_deg(self) -> float:
        """True heading in degrees, [0, 360), as in the estimates file."""
        return math.degrees(self.heading) % 360.0


# FrameEstimate field <- ROW field
_FRAME_FIELDS = tuple(zip(FrameEstimate._fields, (
    "time_s", "roll", "pitch", "heading", "mag_heading", "roll_sigma", "pitch_sigma", "heading_sigma", "C_bn",
    "gyro_bias", "mag_bias", "aligned", "status", "nis", "air_bias", "integrity", "gyro_bias_sigma")))  # fmt: skip
_ALIGNED, _INTEGRITY, _STATUS = _span("aligned")[0], _span("integrity")[0], _span("status")
_new_frame = object.__new__


# ------------------------------------------------------------------ reference field (IGRF)

_EARTH_RADIUS_M = 6371000.0  # distance moved since the last evaluation, spherical Earth


@njit(cache=True)
def _schedule_frame(sched, t, lat, lon, alt, year, interval, distance):
    """Is an IGRF evaluation due at this frame? One schedule for batch (:func:`_igrf_schedule`)
    and streaming (:func:`sahrs.estimator.stream.step`).

    ``sched`` holds (t, lat, lon, alt, year) of the last evaluation (NaN: none) and the
    last valid alt and year; when due, ``sched[1:5]`` is the evaluation point (lat, lon,
    alt, year). Position gaps hold the last position; evaluation happens at the first
    frame with a position and date, then when ``interval`` has passed or the position has
    moved ``distance`` (or the date changed by more than a day).
    """
    if alt == alt:
        sched[5] = alt
    if year == year:
        sched[6] = year
    if not (lat == lat and lon == lon and sched[6] == sched[6]):
        return False
    a = sched[5] if sched[5] == sched[5] else 0.0
    if sched[0] == sched[0]:
        dlat = lat - sched[1]
        dlon = (lon - sched[2] + math.pi) % (2.0 * math.pi) - math.pi
        d = _EARTH_RADIUS_M * math.sqrt(dlat * dlat + (math.cos(lat) * dlon) ** 2)
        if not (t - sched[0] >= interval or d >= distance or abs(sched[6] - sched[4]) > 1.0 / 365.0):
            return False
    sched[0] = t
    sched[1] = lat
    sched[2] = lon
    sched[3] = a
    sched[4] = sched[6]
    return True


@njit(cache=True)
def _igrf_schedule(t, lat, lon, alt, year, sched, interval, distance, due, points):
    """:func:`_schedule_frame` over a record: ``due`` (N,) and the evaluation ``points`` (N, 4)."""
    for k in range(t.shape[0]):
        due[k] = _schedule_frame(sched, t[k], lat[k], lon[k], alt[k], year[k], interval, distance)
        if due[k]:
            for j in range(4):
                points[k, j] = sched[1 + j]


def _new_schedule() -> np.ndarray:
    return np.full(7, np.nan)


def _field_at(point) -> np.ndarray:
    """IGRF at (lat, lon, alt_m, year), the single-point evaluator (same in batch and streaming)."""
    from sahrs.igrf import field_ned_point

    return np.asarray(field_ned_point(float(point[0]), float(point[1]), float(point[2]), float(point[3])), dtype=float)


def reference_field(sensors: SensorData, settings: Settings | None = None) -> np.ndarray:
    """IGRF field (N, 3) nT along the record as the estimator uses it (held between evaluations).

    Evaluated at the record's coarse position (``lat``, ``lon``), barometric altitude and
    ``decimal_year``, again only when ``settings.igrf_interval_s`` has passed or the
    position has moved ``settings.igrf_distance_m``; NaN before a position and date are
    known. The streaming :class:`Estimator` follows the same schedule.
    """
    settings = settings or Settings()
    n = len(sensors)
    due = np.zeros(n, dtype=np.bool_)
    sched = _new_schedule()
    points = np.full((n, 4), np.nan)
    _igrf_schedule(
        np.ascontiguousarray(sensors.time_s, float), np.ascontiguousarray(sensors.lat, float),
        np.ascontiguousarray(sensors.lon, float), np.ascontiguousarray(sensors.baro_alt_m, float),
        np.ascontiguousarray(sensors.decimal_year, float), sched,
        settings.igrf_interval_s, settings.igrf_distance_m, due, points,
    )  # fmt: skip
    idx = np.flatnonzero(due)
    field = np.full((n, 3), np.nan)
    if idx.size == 0:
        return field
    values = np.array([_field_at(points[k]) for k in idx])
    seg = np.searchsorted(idx, np.arange(n), side="right") - 1
    ok = seg >= 0
    field[ok] = values[seg[ok]]
    return field


# ------------------------------------------------------------------------------- batch


def _cal_record(calibration: Calibration | None, settings: Settings, gyro_bias: GyroBias | None = None) -> np.ndarray:
    """The kernel's calibration record: the covariance of M given the bias and the bias
    variances (:meth:`Calibration.matrix_covariance_given_bias`; zeros without one), and
    the gyro-bias prior: the memory's mean and variance (:mod:`sahrs.estimator.memory`), or
    zero mean and the settings' ``gyro_bias_sigma_deg_s``."""
    if calibration is not None and not isinstance(calibration, Calibration):
        raise TypeError(f"calibration must be a sahrs Calibration or None, not {type(calibration).__name__}")
    gyro_bias = check_gyro_bias(gyro_bias, math.radians(settings.gyro_bias_max_deg_s))
    if gyro_bias is None:
        prior, var = np.zeros(3), np.full(3, math.radians(settings.gyro_bias_sigma_deg_s) ** 2)
    else:
        prior, var = gyro_bias.bias_b, gyro_bias.prior_variance(math.radians(settings.gyro_bias_repeatability_deg_s))
    mag = () if calibration is None else calibration.matrix_covariance_given_bias()
    return state.new_cal(*mag, gyro_prior=prior, gyro_var=var)


def _check_sensors(sensors) -> int:
    if not isinstance(sensors, SensorData):
        hint = " (pass record.sensors)" if hasattr(sensors, "sensors") else ""
        raise TypeError(f"run_batch needs SensorData, not {type(sensors).__name__}{hint}")
    n = len(sensors)
    shapes = {
        "gyro_b": (n, 3), "mag_b_nT": (n, 3), "load_factor_b": (n, 3), "tas_m_s": (n,), "alpha": (n,),
        "beta": (n,), "baro_alt_m": (n,), "baro_alt_rate_m_s": (n,), "lat": (n,), "lon": (n,),
        "decimal_year": (n,),
    }  # fmt: skip
    for name, shape in shapes.items():
        got = np.shape(getattr(sensors, name))
        if got != shape:
            raise InputError(f"sensor array {name} has shape {got}, expected {shape}")
    t = np.asarray(sensors.time_s, float)
    if not np.all(np.isfinite(t)):
        raise InputError(f"time_s is not finite at row {int(np.flatnonzero(~np.isfinite(t))[0])}")
    if n > 1:
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            raise InputError(f"time_s is not strictly increasing at row {int(bad[0]) + 1}")
    return n


def _inputs(sensors: SensorData, field: np.ndarray, calibration: Calibration | None, cal: np.ndarray,
            rows=slice(None)) -> np.ndarray:
    """The kernel's input records of ``rows``: the gyro less the gyro-bias prior's mean
    (``cal``, the kernel's calibration record), the magnetic reading calibrated."""
    t = sensors.time_s[rows]
    inp = np.empty(len(t), state.INPUT)
    inp["t"] = t
    inp["gyro"] = sensors.gyro_b[rows] - cal[0]["gyro_prior"]
    mag = sensors.mag_b_nT[rows]
    inp["mag"] = mag if calibration is None else calibration.apply(mag)
    inp["tas"] = sensors.tas_m_s[rows]
    inp["alpha"] = sensors.alpha[rows]
    inp["beta"] = sensors.beta[rows]
    inp["alt"] = sensors.baro_alt_m[rows]
    inp["alt_rate"] = sensors.baro_alt_rate_m_s[rows]
    inp["nf"] = sensors.load_factor_b[rows]
    inp["field"] = field[rows]
    return inp


#: Frames per block of :func:`run_batch`: the kernel's input and output records exist
#: for one block at a time, the estimates' columns for the whole record (for one block
#: in :func:`run_batch_blocks`).
_BATCH_FRAMES = 8192

# Estimates field <- kernel output field (float columns copied as they are).
_FLOAT_OUTPUTS = (
    ("roll", "roll"), ("pitch", "pitch"), ("heading", "heading"), ("mag_heading", "mag_heading"),
    ("roll_sigma", "roll_sigma"), ("pitch_sigma", "pitch_sigma"), ("heading_sigma", "heading_sigma"),
    ("C_bn", "C_bn"), ("gyro_bias_b", "gyro_bias"), ("mag_bias_b_nT", "mag_bias"), ("nis", "nis"),
    ("air_data_bias", "air_bias"), ("gyro_bias_sigma_b", "gyro_bias_sigma"),
)  # fmt: skip


def _empty_estimates(time_s) -> Estimates:
    """Estimates of every frame of ``time_s``, to be filled block by block (:func:`_fill`)."""
    n = len(time_s)
    cols = {name: np.empty((n,) + state.OUTPUT[field].shape) for name, field in _FLOAT_OUTPUTS}
    return Estimates(time_s=np.array(time_s, dtype=float), aligned=np.empty(n, np.bool_),
                     status=np.empty((n,) + state.OUTPUT["status"].shape, np.int8),
                     integrity=np.empty(n, np.int8), **cols)


def _fill(est: Estimates, rows: slice, out) -> None:
    """Copy the kernel's output records ``out`` into the estimates' ``rows``."""
    for name, field in _FLOAT_OUTPUTS:
        getattr(est, name)[rows] = out[field]
    est.aligned[rows] = out["aligned"] == 1.0
    est.status[rows] = out["status"]
    est.integrity[rows] = out["integrity"]


def _params(settings: Settings) -> np.ndarray:
    return settings.to_params().view(PARAM_DTYPE)


def run_batch(
    sensors: SensorData,
    calibration: Calibration | None = None,
    settings: Settings | None = None,
    *,
    field_n_nT=None,
    gyro_bias: GyroBias | None = None,
) -> Estimates:
    """Run the estimator over a whole record (paper §3); one estimate per input row.

    Parameters
    ----------
    sensors : SensorData
        The record's sensors (no INS field exists). NaN marks missing samples.
    calibration : Calibration or None
        Stored magnetic-detector calibration (paper §5) applied to the raw reading;
        its covariance enters the measurement noise and the residual-bias prior. None:
        the reading is used as it is.
    settings : Settings or None
        Tuning; defaults when None.
    field_n_nT : array_like (3,) or (N, 3), optional
        Reference field in NED (nT) instead of IGRF along the track (tests, or a user
        field model). NaN rows: no reference.
    gyro_bias : GyroBias, optional
        A gyro-bias memory (an earlier run's :func:`sahrs.estimator.gyro_bias_memory`) as
        the gyro-bias prior instead of zero and ``settings.gyro_bias_sigma_deg_s``
        (:mod:`sahrs.estimator.memory`).

    Returns
    -------
    Estimates
    """
    run = _prepare(sensors, calibration, settings, field_n_nT, gyro_bias)
    est = _empty_estimates(sensors.time_s)
    for rows, block in _run_frames(sensors, calibration, *run):
        _fill(est, rows, block)
    return est


def run_batch_blocks(
    sensors: SensorData,
    calibration: Calibration | None = None,
    settings: Settings | None = None,
    *,
    field_n_nT=None,
    gyro_bias: GyroBias | None = None,
):
    """:func:`run_batch` a block of frames at a time: an iterator of the
    :class:`Estimates` of consecutive blocks of rows, together the same numbers as
    :func:`run_batch`'s (at least one block: an empty one for a record without rows).

    A caller that writes each block as it comes (``sahrs run``) holds one block's
    estimates at a time. The arguments are checked as the first block is asked for.
    """
    run = _prepare(sensors, calibration, settings, field_n_nT, gyro_bias)
    empty = True
    for rows, block in _run_frames(sensors, calibration, *run):
        est = _empty_estimates(sensors.time_s[rows])
        _fill(est, slice(None), block)
        empty = False
        yield est
    if empty:
        yield _empty_estimates(sensors.time_s[:0])


def _prepare(sensors, calibration, settings, field_n_nT, gyro_bias):
    """The arguments checked, and what the kernel needs: (frames, reference field,
    calibration record, parameters, state, work record)."""
    settings = settings or Settings()
    if not isinstance(settings, Settings):
        raise TypeError(f"settings must be Settings or None, not {type(settings).__name__}")
    n = _check_sensors(sensors)
    if field_n_nT is None:
        field = reference_field(sensors, settings)
    else:
        field = np.broadcast_to(np.asarray(field_n_nT, dtype=float), (n, 3))
    return n, field, _cal_record(calibration, settings, gyro_bias), _params(settings), state.new_state(), state.new_work()


def _run_frames(sensors, calibration, n, field, cal, prm, st, work):
    """The estimator over the record, one block of frames after the other: yields
    (rows, the kernel's output records of these rows, valid until the next block)."""
    out = np.empty(min(n, _BATCH_FRAMES), state.OUTPUT)
    for i0 in range(0, n, _BATCH_FRAMES):  # the state carries over: the frames run as one block would
        rows = slice(i0, min(n, i0 + _BATCH_FRAMES))
        block = out[: rows.stop - i0]
        ekf.run_frames(_inputs(sensors, field, calibration, cal, rows), prm, cal, st, block, work)
        yield rows, block


# --------------------------------------------------------------------------- streaming


class Estimator:
    """Streaming estimator: feed one frame, get one estimate (as an avionics computer does).

    Gives bit-identical numbers to :func:`run_batch` on the same frames (same compiled
    kernel, same state, same IGRF evaluation schedule, same calibration arithmetic).
    One compiled call per frame (:func:`sahrs.estimator.stream.step`) checks the frame,
    runs the EKF and writes the frame's row; Python finishes only the unusual frames
    (a refused one, an IGRF evaluation due, a new block of rows).

    >>> est = Estimator()
    >>> fe = est.step(0.0, gyro_b=(0.0, 0.0, 0.0))
    >>> fe.aligned
    False
    """

    def __init__(self, settings: Settings | None = None, calibration: Calibration | None = None, *, field_n_nT=None,
                 gyro_bias: GyroBias | None = None):
        """``gyro_bias``: a gyro-bias memory as the prior (:func:`run_batch`)."""
        from sahrs.estimator import stream  # compiled code loaded on first use, not by `import sahrs`

        self.settings = settings or Settings()
        if not isinstance(self.settings, Settings):
            raise TypeError(f"settings must be Settings or None, not {type(self.settings).__name__}")
        igrf = (self.settings.igrf_interval_s, self.settings.igrf_distance_m)
        cal = _cal_record(calibration, self.settings, gyro_bias)
        self._buf = stream.new_buffer(_params(self.settings), cal, calibration, field_n_nT, igrf)
        self._rows = _read_only(self._buf)  # what the frames read their rows from
        self._stream = stream
        self._step, self._pack = stream.step, stream.pack_sample

    @property
    def _state(self) -> np.ndarray:
        """The filter state (one :data:`~sahrs.estimator.state.STATE` record; a view)."""
        return self._stream.part(self._buf, "state")

    def step(
        self,
        time_s: float,
        gyro_b,
        mag_b_nT=None,
        tas_m_s: float = np.nan,
        alpha: float = np.nan,
        beta: float = np.nan,
        baro_alt_m: float = np.nan,
        baro_alt_rate_m_s: float = np.nan,
        load_factor_b=None,
        lat: float = np.nan,
        lon: float = np.nan,
        decimal_year: float = np.nan,
    ) -> FrameEstimate:
        """Process one frame. Missing samples: None or NaN. Units as :class:`SensorData`.

        A refused frame (:func:`sahrs.validation.check_sample`: time not
        increasing or jumping, value not finite or out of range, wrong shape) raises
        :class:`~sahrs.errors.InputError` and leaves the estimator unchanged.
        """
        if mag_b_nT is None:
            mag_b_nT = _NO_VECTOR
        if load_factor_b is None:
            load_factor_b = _NO_VECTOR
        buf = self._buf
        if (isinstance(time_s, float) and isinstance(tas_m_s, float) and isinstance(alpha, float)
                and isinstance(beta, float) and isinstance(baro_alt_m, float) and isinstance(baro_alt_rate_m_s, float)
                and isinstance(lat, float) and isinstance(lon, float) and isinstance(decimal_year, float)):
            # floats (numpy's float64 is one) as they are; bool, int, arrays: the general path
            self._pack(buf, 0, time_s, tas_m_s, alpha, beta, baro_alt_m, baro_alt_rate_m_s, lat, lon, decimal_year)
            try:
                at = self._step(buf, gyro_b, mag_b_nT, load_factor_b)
            except TypeError:  # a vector that is not a float64 array (3,): the general path decides
                at = self._stream.REFUSED
        else:
            at = self._stream.REFUSED
        if at < 0:
            frame = {"time_s": time_s, "gyro_b": gyro_b, "mag_b_nT": mag_b_nT, "tas_m_s": tas_m_s, "alpha": alpha,
                     "beta": beta, "baro_alt_m": baro_alt_m, "baro_alt_rate_m_s": baro_alt_rate_m_s,
                     "load_factor_b": load_factor_b, "lat": lat, "lon": lon, "decimal_year": decimal_year}  # fmt: skip
            at = self._unusual(at, frame)
        fe = _new_frame(FrameEstimate)
        fe._m = self._rows
        fe._o = at
        return fe

    def _unusual(self, code, frame) -> int:
        """Finish a frame the compiled step returned ``code`` (< 0) for; returns its row's offset.

        Refused: :func:`~sahrs.validation.check_sample` gives the verdict, an error naming
        the argument, or acceptance of another form (lists, integers, other layouts),
        which runs again as floats and float64 arrays. IGRF due: the field evaluated
        (the batch's evaluator), then the rest of the frame. No room: a new block of rows.
        """
        stream, checked = self._stream, False
        vectors = tuple(frame[name] for name in stream.VECTORS)
        while code < 0:
            if code == stream.NO_ROOM:
                self._buf = stream.next_block(self._buf)
                self._rows = _read_only(self._buf)
            elif code == stream.IGRF_DUE:
                stream.set_field(self._buf, _field_at(stream.due_point(self._buf)))
                code = stream.finish(self._buf)
                continue
            elif checked:
                raise AssertionError(f"the compiled check refused a frame check_sample accepts: {frame}")
            else:
                check_sample(stream.last_time(self._buf), **frame)  # raises InputError naming the argument
                checked = True
                vectors = tuple(_NO_VECTOR if frame[n] is None else np.array(frame[n], dtype=np.float64)
                                for n in stream.VECTORS)  # fmt: skip
                scalars = (math.nan if frame[n] is None else float(frame[n]) for n in stream.SAMPLE)
                self._pack(self._buf, 0, *scalars)
            code = self._step(self._buf, *vectors)
        return code


_NO_VECTOR = np.full(3, np.nan)  # a missing vector sample (the compiled step only reads it)
