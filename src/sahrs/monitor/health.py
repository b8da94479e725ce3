"""Sensor health: stuck outputs, spikes and dropouts, flagged before the estimator.

A pure function over :class:`sahrs.data.SensorData`: it returns a cleaned copy in which
every sample judged bad is NaN ("no sample", which the estimator simply does not use),
plus per-sensor flags and events for the report. The estimator keeps its own gates
(chi-square, magnetic disturbance, validity); this layer catches what those gates
cannot see from one sample: an output that no longer changes, and single wild samples.

Checks, per sensor (``mag`` as a 3-vector, ``tas``, ``alpha``, ``beta``,
``baro_alt``, ``load_factor`` as a 3-vector), on the sensor's own samples (NaN rows are
"no sample" and are skipped), all causal:

* **Stuck** (:attr:`HealthFlag.STUCK`): the output is bit-for-bit unchanged (within
  ``stuck_tolerance`` of the sensor's unit) for at least ``stuck_min_samples`` samples
  and either for ``stuck_time_s`` seconds or while the aircraft turned by more than
  ``stuck_rotation_deg`` (gyro rate above ``rotation_floor_deg_s``, the allowance for
  the uncorrected gyro bias, integrated over the run). A real, noisy sensor never
  repeats itself that long; a quantized one may in steady flight, but not while the
  aircraft maneuvers. Flagged from the frame the condition is met until the output
  changes again.
* **Spike** (:attr:`HealthFlag.SPIKE`): a sample departs from the prediction from the
  last accepted sample by more than a floor (at least ``spike_noise_factor`` times the
  sensor's own scatter) plus a physical rate allowance times the elapsed time. For the magnetic detector the prediction is the last accepted vector
  rotated with the measured body rate (the field is fixed in NED, so in body axes it
  turns with ``-omega``), with an allowance growing with the rotation angle (hard iron
  does not turn). A run of departures longer than ``spike_max_s`` is accepted as a
  new level (a step, which the estimator's own gates judge).
* **Dropout** (:attr:`HealthFlag.DROPOUT`): no sample for longer than
  ``max(dropout_min_s, dropout_factor * nominal interval)``; an all-zero magnetic
  vector is treated as no sample.

``baro_alt_rate_m_s`` follows ``baro_alt_m`` (the same air-data computer): samples
flagged in the altitude are removed from the rate too.
"""

from __future__ import annotations

import dataclasses
from collections import namedtuple
from dataclasses import dataclass
from enum import IntFlag

import numpy as np
from numba import njit

from sahrs.data import SensorData
from sahrs.errors import InputError
from sahrs.monitor.consistency import tas_consistency
from sahrs.validation import check_settings

__all__ = ["HealthFlag", "SensorHealthSettings", "HealthEvent", "SensorHealth", "check_sensors", "SENSORS"]

_DEG = np.pi / 180.0

SENSORS = ("mag", "tas", "alpha", "beta", "baro_alt", "load_factor")
"""Sensors checked, in report order."""


class HealthFlag(IntFlag):
    OK = 0
    STUCK = 1
    SPIKE = 2
    DROPOUT = 4
    INCONSISTENT = 8


@dataclass(frozen=True)
class SensorHealthSettings:
    """Thresholds of the sensor-health layer (sensor units: nT, m/s, deg, m, g).

    Attributes
    ----------
    stuck_min_samples : int
        Fewest identical consecutive samples that can count as stuck.
    stuck_time_s : float
        Identical for this long: stuck, whatever the aircraft does.
    stuck_rotation_deg, rotation_floor_deg_s : float
        Identical while the aircraft turned this much: stuck (sooner). Gyro rates
        below the floor (allowance for the uncorrected gyro bias) do not count.
    mag_tolerance_nT, air_tolerance, load_tolerance_g : float
        Largest sample-to-sample change that still counts as "unchanged" (nT; m/s,
        deg or m for the air data; g). 0: bit-for-bit repeats only.
    mag_spike_nT, mag_rotation_allowance_nT : float
        Magnetic spike floor, and allowance per radian of rotation since the last
        accepted sample (hard iron and scale errors do not turn with the field).
    tas_spike_m_s, tas_rate_m_s2 : float
    angle_spike_deg, angle_rate_deg_s : float
        For alpha and beta.
    alt_spike_m, alt_rate_m_s : float
    load_spike_g, load_rate_g_s : float
        Spike floors and physical rate allowances (times the time since the last
        accepted sample).
    spike_max_s : float
        A departure lasting longer than this is a new level, not a spike.
    spike_noise_factor, noise_samples : float, int
        The spike floor is at least ``spike_noise_factor`` times the sensor's own mean
        absolute sample-to-sample residual (running mean over the last
        ``noise_samples`` accepted samples): a noisy sensor (a small UAV's
        magnetometer beside its motor) is not read as a stream of spikes.
    dropout_min_s, dropout_factor : float
        Dropout when no sample for ``max(dropout_min_s, dropout_factor * nominal
        interval)``.
    mag_hold_nT, mag_hold_max_s : float
        Magnetic step hold: a departure from the gyro-propagated field accepted as a
        new level, with the sum of such steps (body axes) above ``mag_hold_nT``, holds
        the detector out (:attr:`HealthFlag.INCONSISTENT`) until a step back brings the
        sum under ``mag_hold_nT`` again, or for at most ``mag_hold_max_s``. 0: off.
    tas_consistency_m_s, tas_window_s, tas_release_m_s, tas_hold_max_s, vane_direction_sigma_deg : float
        Airspeed against the accelerometers (:func:`sahrs.monitor.consistency.tas_consistency`):
        threshold of the airspeed change over ``tas_window_s`` unexplained by the
        along-track specific force and climb, release distance, longest hold, and the
        vane direction error that widens the threshold in maneuvers. Threshold 0: off.
    """

    stuck_min_samples: int = 5
    stuck_time_s: float = 1.0
    stuck_rotation_deg: float = 3.0
    rotation_floor_deg_s: float = 2.0
    mag_tolerance_nT: float = 0.0
    air_tolerance: float = 0.0
    load_tolerance_g: float = 0.0
    mag_spike_nT: float = 1500.0
    mag_rotation_allowance_nT: float = 6000.0
    tas_spike_m_s: float = 15.0
    tas_rate_m_s2: float = 60.0
    angle_spike_deg: float = 5.0
    angle_rate_deg_s: float = 60.0
    alt_spike_m: float = 100.0
    alt_rate_m_s: float = 400.0
    load_spike_g: float = 2.0
    load_rate_g_s: float = 30.0
    spike_max_s: float = 0.5
    spike_noise_factor: float = 8.0
    noise_samples: int = 300
    dropout_min_s: float = 0.5
    dropout_factor: float = 5.0
    mag_hold_nT: float = 1500.0
    mag_hold_max_s: float = 300.0
    tas_consistency_m_s: float = 16.0
    tas_window_s: float = 20.0
    tas_release_m_s: float = 10.0
    tas_hold_max_s: float = 300.0
    vane_direction_sigma_deg: float = 2.0

    def __post_init__(self):
        check_settings(self, {f.name: ">=0" for f in dataclasses.fields(self)} | {"noise_samples": "count"})
        if self.stuck_min_samples < 2:
            raise InputError("SensorHealthSettings.stuck_min_samples must be >= 2")


@dataclass(frozen=True)
class HealthEvent:
    """A run of flagged samples of one sensor.

    ``kind``: ``stuck``, ``spike`` (one event per burst), ``dropout``, or ``constant``
    (one value over the whole record: reported, not removed, since such a channel is
    simply not measured).
    """

    sensor: str
    kind: str
    start_s: float
    end_s: float
    n_frames: int

    def describe(self) -> str:
        return (f"t={self.start_s:9.2f} s  {self.sensor} {self.kind} "
                f"until {self.end_s:.2f} s ({self.n_frames} frames)")


@dataclass(frozen=True)
class SensorHealth:
    """Flags of :func:`check_sensors`.

    Attributes
    ----------
    flags : dict str -> ndarray (N,) uint8
        :class:`HealthFlag` bits per frame for each name in :data:`SENSORS`.
    removed : dict str -> ndarray (N,) bool
        Samples set to NaN in the cleaned data (stuck, spike, zero vector).
    events : tuple of HealthEvent
    """

    flags: dict
    removed: dict
    events: tuple

    def flagged(self, sensor: str, flag: HealthFlag | None = None) -> np.ndarray:
        """Boolean mask of frames where ``sensor`` has ``flag`` (any flag if None)."""
        f = self.flags[sensor]
        return (f != 0) if flag is None else (f & int(flag)) != 0


_KernelSettings = namedtuple("_KernelSettings", (
    "rotate",  # the vector is a NED-fixed field seen in body axes (mag)
    "tol", "stuck_min", "stuck_time", "stuck_rot", "rot_floor", "spike_floor", "spike_rate", "rot_allow",
    "spike_max", "dropout_s", "noise_factor", "noise_n", "hold_floor", "hold_max",
))
"""One sensor's thresholds as :func:`_health_kernel` reads them (SI units, rad)."""


@njit(cache=True)
def _health_kernel(t, x, omega, p):
    """Flags (N,) uint8 and removed (N,) bool of one sensor ``x`` (N, m), against the
    body rate ``omega`` (N, 3); ``p`` a :class:`_KernelSettings`."""
    n, m = x.shape
    flags = np.zeros(n, np.uint8)
    removed = np.zeros(n, np.bool_)
    # a step held out since hold_t0 (the level after it disagrees with the gyro-propagated one)
    held, hold_t0 = False, 0.0
    offset = np.zeros(m)  # sum of the held steps (body axes)
    step = np.zeros(m)  # departure at the first sample of the current run of departures
    dep_start = -1.0  # time of that first sample (-1: no departure)
    # the last accepted sample (rotated into the current body frame for mag), its time,
    # the rotation since
    have_ref, ref, t_ref, rot_since_ref = False, np.zeros(m), 0.0, 0.0
    # the previous sample; the run of unchanged samples: length, start, rotation during it
    have_prev, prev, run_n, run_t0, run_rot, in_stuck = False, np.zeros(m), 0, 0.0, 0.0, False
    last_sample_t, seen = t[0], False
    noise, n_noise = 0.0, 0.0  # mean absolute residual of the accepted samples, their count
    for k in range(n):
        # rotation of the body over this frame (for mag prediction and stuck "maneuver")
        if k > 0:
            dt = t[k] - t[k - 1]
            w0, w1, w2 = omega[k, 0], omega[k, 1], omega[k, 2]
            wn = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            if run_n > 0:
                run_rot += max(wn - p.rot_floor, 0.0) * dt
            if have_ref:
                rot_since_ref += wn * dt
                if p.rotate:
                    _turn_field(ref, -w0 * dt, -w1 * dt, -w2 * dt)
        ok = _finite(x, k)
        if ok and p.rotate and _all_zero(x, k):  # a zero magnetic vector: no sample
            ok = False
            removed[k] = True
            flags[k] |= 4
        if not ok:
            if seen and t[k] - last_sample_t > p.dropout_s:
                flags[k] |= 4
            continue
        seen = True
        last_sample_t = t[k]
        # --- stuck
        if have_prev and _unchanged(x, k, prev, p.tol):
            run_n += 1
        else:
            if in_stuck:
                have_ref = False  # leaving a stuck run: start afresh from this sample
            in_stuck = False
            run_n = 1
            run_t0 = t[k]
            run_rot = 0.0
        _copy_row(prev, x, k)
        have_prev = True
        if run_n >= p.stuck_min and (t[k] - run_t0 >= p.stuck_time or run_rot >= p.stuck_rot):
            flags[k] |= 1
            removed[k] = True
            in_stuck = True
            continue
        # --- spike
        stepped = False
        if have_ref:
            dev = _distance(x, k, ref)
            allow = (max(p.spike_floor, p.noise_factor * noise) + p.spike_rate * (t[k] - t_ref)
                     + p.rot_allow * rot_since_ref)
            if dev <= allow:
                # the sensor's own sample-to-sample scatter (mean absolute residual)
                n_noise += 1.0
                noise += (dev - noise) / min(n_noise, p.noise_n)
            if dev > allow:
                if dep_start < 0:
                    dep_start = t[k]
                    for j in range(m):
                        step[j] = x[k, j] - ref[j]
                if t[k] - dep_start <= p.spike_max:
                    flags[k] |= 2
                    removed[k] = True
                    continue
                stepped = True
        if p.hold_floor > 0.0 and stepped:
            # a departure accepted as a new level: a step the gyros did not predict, measured
            # at its first sample (one sample interval of gyro propagation error)
            held_now = _add_norm(offset, step) > p.hold_floor
            if not held and held_now:
                held, hold_t0 = True, t[k]
            elif held and not held_now:
                held = False  # stepped back
        if held and t[k] - hold_t0 > p.hold_max:
            held = False  # a lasting change: the estimator's gates judge it
        if not held:
            _zero(offset)
        else:
            flags[k] |= 8
            removed[k] = True
        dep_start = -1.0
        _copy_row(ref, x, k)
        have_ref = True
        t_ref = t[k]
        rot_since_ref = 0.0
    return flags, removed


@njit(cache=True, inline="always")
def _turn_field(ref, a0, a1, a2):
    """The body vector of a NED-fixed field turned by the small rotation ``-a`` (the
    body's rotation ``a = omega dt``, first order, length kept)."""
    r0 = ref[0] + (a1 * ref[2] - a2 * ref[1])
    r1 = ref[1] + (a2 * ref[0] - a0 * ref[2])
    r2 = ref[2] + (a0 * ref[1] - a1 * ref[0])
    old = np.sqrt(ref[0] ** 2 + ref[1] ** 2 + ref[2] ** 2)
    new = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    s = old / new if new > 0 else 1.0
    ref[0] = r0 * s
    ref[1] = r1 * s
    ref[2] = r2 * s


@njit(cache=True, inline="always")
def _finite(x, k):
    for j in range(x.shape[1]):
        if not np.isfinite(x[k, j]):
            return False
    return True


@njit(cache=True, inline="always")
def _all_zero(x, k):
    for j in range(x.shape[1]):
        if x[k, j] != 0.0:
            return False
    return True


@njit(cache=True, inline="always")
def _copy_row(dst, x, k):
    for j in range(x.shape[1]):
        dst[j] = x[k, j]


@njit(cache=True, inline="always")
def _unchanged(x, k, prev, tol):
    """Every component of sample ``k`` within ``tol`` of ``prev``."""
    for j in range(x.shape[1]):
        if abs(x[k, j] - prev[j]) > tol:
            return False
    return True


@njit(cache=True, inline="always")
def _add_norm(offset, step):
    """``offset += step``; the length of the sum."""
    o2 = 0.0
    for j in range(offset.shape[0]):
        offset[j] += step[j]
        o2 += offset[j] ** 2
    return np.sqrt(o2)


@njit(cache=True, inline="always")
def _zero(v):
    for j in range(v.shape[0]):
        v[j] = 0.0


@njit(cache=True, inline="always")
def _distance(x, k, ref):
    d2 = 0.0
    for j in range(x.shape[1]):
        d2 += (x[k, j] - ref[j]) ** 2
    return np.sqrt(d2)


def _nominal_interval(t, valid):
    tv = t[valid]
    if tv.shape[0] < 3:
        return np.inf
    return float(np.median(np.diff(tv)))


def _events(name, flags, t, sample):
    """Runs of a flag over the frames that carry a sample (or a dropout flag)."""
    out = []
    for bit, kind in ((HealthFlag.STUCK, "stuck"), (HealthFlag.SPIKE, "spike"), (HealthFlag.DROPOUT, "dropout"),
                      (HealthFlag.INCONSISTENT, "inconsistent")):
        f_all = (flags & int(bit)) != 0
        if not f_all.any():
            continue
        # frames without a sample neither start nor end a run
        rows = np.flatnonzero(sample | f_all) if kind != "dropout" else np.arange(t.shape[0])
        f = f_all[rows]
        edges = np.diff(np.concatenate(([0], f.astype(np.int8), [0])))
        starts = rows[np.flatnonzero(edges == 1)]
        ends = rows[np.flatnonzero(edges == -1) - 1]
        if kind == "spike":  # report spikes as one event per burst (within 1 s)
            merged = []
            for a, b in zip(starts, ends):
                if merged and t[a] - t[merged[-1][1]] < 1.0:
                    merged[-1][1] = b
                    merged[-1][2] += int(f_all[a:b + 1].sum())
                else:
                    merged.append([a, b, int(f_all[a:b + 1].sum())])
            out += [HealthEvent(name, kind, float(t[a]), float(t[b]), c) for a, b, c in merged]
        else:
            out += [HealthEvent(name, kind, float(t[a]), float(t[b]), int(f_all[a:b + 1].sum()))
                    for a, b in zip(starts, ends)]
    return out


def check_sensors(sensors: SensorData, settings: SensorHealthSettings | None = None):
    """Flag stuck, spiking and dropped-out sensors; return cleaned data and flags.

    Parameters
    ----------
    sensors : SensorData
        As read (``gyro_b`` should be the voted rate: it tells how the aircraft turns).
    settings : SensorHealthSettings, optional

    Returns
    -------
    cleaned : SensorData
        A copy with every removed sample set to NaN (the caller's arrays are untouched).
    health : SensorHealth
    """
    s = settings or SensorHealthSettings()
    t = np.ascontiguousarray(sensors.time_s, dtype=float)
    n = t.shape[0]
    omega = np.ascontiguousarray(np.nan_to_num(np.asarray(sensors.gyro_b, float)))
    spec = {
        # name: (array (N, m), rotate, tolerance, floor, rate allowance, rotation allowance)
        "mag": (sensors.mag_b_nT, True, s.mag_tolerance_nT, s.mag_spike_nT, 0.0, s.mag_rotation_allowance_nT),
        "tas": (sensors.tas_m_s, False, s.air_tolerance, s.tas_spike_m_s, s.tas_rate_m_s2, 0.0),
        "alpha": (sensors.alpha, False, s.air_tolerance * _DEG, s.angle_spike_deg * _DEG,
                  s.angle_rate_deg_s * _DEG, 0.0),
        "beta": (sensors.beta, False, s.air_tolerance * _DEG, s.angle_spike_deg * _DEG,
                 s.angle_rate_deg_s * _DEG, 0.0),
        "baro_alt": (sensors.baro_alt_m, False, s.air_tolerance, s.alt_spike_m, s.alt_rate_m_s, 0.0),
        "load_factor": (sensors.load_factor_b, False, s.load_tolerance_g, s.load_spike_g, s.load_rate_g_s, 0.0),
    }
    flags, removed, events, cleaned = {}, {}, [], {}
    for name, (arr, rotate, tol, floor, rate, rot_allow) in spec.items():
        a = np.asarray(arr, dtype=float)
        x = np.ascontiguousarray(a.reshape(n, -1))
        valid = np.isfinite(x).all(axis=1)
        if n == 0 or not valid.any():
            flags[name] = np.zeros(n, np.uint8)
            removed[name] = np.zeros(n, bool)
            cleaned[name] = a.copy()
            continue
        xv = x[valid]
        if xv.shape[0] >= s.stuck_min_samples and np.all(xv == xv[0]):
            # one value over the whole record: a channel that carries no measurement
            # (e.g. beta = 0 written by a system without a sideslip vane), not a failure
            flags[name] = np.zeros(n, np.uint8)
            removed[name] = np.zeros(n, bool)
            cleaned[name] = a.copy()
            first, last = np.flatnonzero(valid)[[0, -1]]
            events.append(HealthEvent(name, "constant", float(t[first]), float(t[last]), int(valid.sum())))
            continue
        dropout_s = max(s.dropout_min_s, s.dropout_factor * _nominal_interval(t, valid))
        if not np.isfinite(dropout_s):
            dropout_s = np.inf
        p = _KernelSettings(
            bool(rotate), float(tol), int(s.stuck_min_samples), float(s.stuck_time_s), s.stuck_rotation_deg * _DEG,
            s.rotation_floor_deg_s * _DEG, float(floor), float(rate), float(rot_allow), float(s.spike_max_s),
            float(dropout_s), float(s.spike_noise_factor), float(s.noise_samples),
            float(s.mag_hold_nT if rotate else 0.0), float(s.mag_hold_max_s),
        )
        f, r = _health_kernel(t, x, omega, p)
        flags[name] = f
        removed[name] = r
        c = a.copy()
        c[r] = np.nan
        cleaned[name] = c
        events += _events(name, f, t, valid)
    if s.tas_consistency_m_s > 0 and n > 0:
        # on the samples that passed the per-sensor checks
        bad = tas_consistency(
            t, cleaned["tas"], cleaned["alpha"], cleaned["beta"], sensors.baro_alt_rate_m_s,
            cleaned["load_factor"], window_s=s.tas_window_s, threshold_m_s=s.tas_consistency_m_s,
            release_m_s=s.tas_release_m_s, hold_max_s=s.tas_hold_max_s,
            direction_sigma_deg=s.vane_direction_sigma_deg)
        if bad.any():
            flags["tas"] = flags["tas"] | np.where(bad, np.uint8(HealthFlag.INCONSISTENT), np.uint8(0))
            removed["tas"] = removed["tas"] | bad
            cleaned["tas"] = np.where(bad, np.nan, cleaned["tas"])
            events = [e for e in events if e.sensor != "tas"]
            events += _events("tas", flags["tas"], t, np.isfinite(np.asarray(sensors.tas_m_s, float)))
    rate = np.asarray(sensors.baro_alt_rate_m_s, dtype=float).copy()
    rate[removed["baro_alt"]] = np.nan
    out = dataclasses.replace(
        sensors,
        mag_b_nT=cleaned["mag"], tas_m_s=cleaned["tas"], alpha=cleaned["alpha"], beta=cleaned["beta"],
        baro_alt_m=cleaned["baro_alt"], baro_alt_rate_m_s=rate, load_factor_b=cleaned["load_factor"],
    )
    events.sort(key=lambda e: e.start_s)
    return out, SensorHealth(flags=flags, removed=removed, events=tuple(events))
