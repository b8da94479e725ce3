"""Run sahrs and the AHRS filters people already use on the same record, and judge them alike.

Peers (optional extra ``sahrs[peers]``; a peer that is not installed is skipped with a
note):

=================  ===============================================  ===================
name               library and filter                               frames it expects
=================  ===============================================  ===================
``imufusion``      x-io's Fusion (Madgwick's revised AHRS), C       body FRD, earth NED
``vqf``            VQF (Laidig & Seel 2023), C++, online 9D         body FLU, earth ENU
``ahrs-madgwick``  ``ahrs`` package, Madgwick's MARG filter         body FLU, earth NWU
``ahrs-mahony``    ``ahrs`` package, Mahony's complementary filter  body FLU, earth ENU
=================  ===============================================  ===================

Each is fed what an AHRS gets: the gyros (voted rate), the **load factor as the
accelerometer** (specific force ``f = -n g0``, in g for Fusion and m/s^2 for the
others) and the magnetometer (calibrated with the same :class:`Calibration` as sahrs
when one is given, else raw). Frames were established by feeding each library a known
static attitude (``tests/test_compare.py`` keeps checking it). The peers reference
heading to magnetic north; the IGRF declination is added so that all are judged on
true heading. Missing samples are held (zero-order hold). Settings are each library's
documented defaults (Fusion: the example settings of its README: gain 0.5, 2000 deg/s
range, 10 deg acceleration and magnetic rejection, 5 s rejection timeout).

What to expect: these filters take the accelerometer as the direction of gravity. In a
sustained coordinated turn the load factor points along the body z axis, so they
converge to wings level (roll error about the bank angle, 28-31 deg in a 30 deg turn),
which the SAHRS roll measurement (paper §3.2) is built to avoid.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from sahrs.data import hold_last
from sahrs.errors import InputError
from sahrs.rotation import euler_from_dcm
from sahrs import G0

__all__ = ["PEERS", "PeerEstimate", "Comparison", "run_peer", "compare", "compare_estimates", "skipped_note", "peer_available", "quat_to_dcm", "accelerometer_from_load_factor"]


#: Peer name -> (python module it needs, description).
PEERS = {
    "imufusion": ("imufusion", "Fusion (x-io, Madgwick's revised AHRS)"),
    "vqf": ("vqf", "VQF 9D (Laidig & Seel)"),
    "ahrs-madgwick": ("ahrs", "ahrs package: Madgwick MARG"),
    "ahrs-mahony": ("ahrs", "ahrs package: Mahony"),
}

_FLU = np.diag([1.0, -1.0, -1.0])  # FRD <-> FLU (its own inverse)
_ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_NWU_TO_NED = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class PeerEstimate:
    """A peer filter's attitude on the record's time base (rad; true heading)."""

    name: str
    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    C_bn: np.ndarray
    seconds: float
    note: str = ""


@dataclass(frozen=True)
class Comparison:
    """Estimates and evaluations of sahrs and the peers on one record."""

    results: dict  # label -> EvaluationResult
    estimates: dict  # label -> Estimates / PeerEstimate
    seconds: dict  # label -> wall time of the filter run (s)
    notes: tuple = field(default=())

    def table(self) -> str:
        from sahrs.evaluation.tables import format_error_table

        lines = [format_error_table(self.results)]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "filters": {k: {"seconds": self.seconds.get(k), **v.to_dict()} for k, v in self.results.items()},
            "notes": list(self.notes),
        }


def peer_available(name: str) -> bool:
    """True when the peer's library can be imported."""
    import importlib.util

    if name not in PEERS:
        raise InputError(f"unknown peer {name!r}; choose from {', '.join(PEERS)}")
    return importlib.util.find_spec(PEERS[name][0]) is not None


def quat_to_dcm(q) -> np.ndarray:
    """Rotation matrices (N, 3, 3) from scalar-first unit quaternions (N, 4) (frame b to frame e)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def accelerometer_from_load_factor(load_factor_b) -> np.ndarray:
    """Specific force (m/s^2, body FRD) from the load factor: ``f = -n g0``."""
    return -np.asarray(load_factor_b, dtype=float) * G0


def _declination(sensors) -> np.ndarray:
    """IGRF declination (rad) at each sample (evaluated every ~1 s and interpolated)."""
    from sahrs.igrf import field_ned

    t = sensors.time_s
    n = len(t)
    step = max(1, n // max(1, int((t[-1] - t[0]) / 1.0)) if n > 1 else 1)
    k = np.unique(np.r_[np.arange(0, n, step), n - 1])
    lat, lon = hold_last(sensors.lat, leading="first")[k], hold_last(sensors.lon, leading="first")[k]
    alt = hold_last(sensors.baro_alt_m, leading="first")[k]
    alt = np.where(np.isfinite(alt), alt, 0.0)
    year = hold_last(sensors.decimal_year, leading="first")[k]
    if not (np.isfinite(lat).all() and np.isfinite(lon).all() and np.isfinite(year).all()):
        raise InputError("the record has no position/date for IGRF: the peers' magnetic heading cannot be made true")
    f = field_ned(lat, lon, alt, year)
    D = np.arctan2(f[:, 1], f[:, 0])
    return np.interp(t, t[k], np.unwrap(D))


def _inputs(sensors, calibration):
    gyr = hold_last(sensors.gyro_b, leading="first")
    acc = hold_last(accelerometer_from_load_factor(sensors.load_factor_b), leading="first")
    mag_raw = np.asarray(sensors.mag_b_nT, dtype=float)
    mag = calibration.apply(mag_raw) if calibration is not None else mag_raw
    mag = hold_last(mag, leading="first")
    if not np.isfinite(gyr).all() or not np.isfinite(acc).all():
        raise InputError("the record has no gyro or load-factor samples at all")
    has_mag = bool(np.isfinite(mag).all())
    dt = float(np.median(np.diff(sensors.time_s)))
    return gyr, acc, mag, has_mag, dt


def run_peer(name: str, sensors, calibration=None) -> PeerEstimate:
    """Run one peer filter over the record's sensors; attitude on the record's time base."""
    if not peer_available(name):
        raise InputError(f"peer {name} needs the Python package {PEERS[name][0]} (pip install 'sahrs[peers]')")
    gyr, acc, mag, has_mag, dt = _inputs(sensors, calibration)
    mag_uT = mag / 1000.0
    note = "" if has_mag else "no magnetometer: 6-axis (heading unobserved)"
    t0 = time.perf_counter()
    if name == "imufusion":
        import imufusion

        ahrs = imufusion.Ahrs()
        s = imufusion.AhrsSettings()
        s.convention = imufusion.CONVENTION_NED
        s.gain = 0.5
        s.gyroscope_range = 2000.0
        s.acceleration_rejection = 10.0
        s.magnetic_rejection = 10.0
        s.sample_rate = int(round(1.0 / dt))
        s.rejection_timeout = int(5 * round(1.0 / dt))
        ahrs.set_settings(s)
        gyr_deg = np.degrees(gyr)
        acc_g = acc / G0
        q = np.empty((len(gyr), 4))
        for k in range(len(gyr)):
            if has_mag:
                ahrs.update(gyr_deg[k], acc_g[k], mag_uT[k])
            else:
                ahrs.update_no_magnetometer(gyr_deg[k], acc_g[k])
            q[k] = ahrs.get_quaternion()
        C_bn = quat_to_dcm(q)  # FRD -> NED directly
    elif name == "vqf":
        from vqf import VQF

        v = VQF(dt)
        out = v.updateBatch(
            np.ascontiguousarray(gyr @ _FLU),
            np.ascontiguousarray(acc @ _FLU),
            np.ascontiguousarray(mag_uT @ _FLU) if has_mag else None,
        )
        q = out["quat9D"] if has_mag else out["quat6D"]
        C_bn = _ENU_TO_NED @ quat_to_dcm(q) @ _FLU
    elif name in ("ahrs-madgwick", "ahrs-mahony"):
        import ahrs.filters as af

        cls = af.Madgwick if name == "ahrs-madgwick" else af.Mahony
        f = cls(gyr=gyr @ _FLU, acc=acc @ _FLU, mag=(mag_uT @ _FLU) if has_mag else None, frequency=1.0 / dt)
        earth = _NWU_TO_NED if name == "ahrs-madgwick" else _ENU_TO_NED
        C_bn = earth @ quat_to_dcm(f.Q) @ _FLU
    else:  # pragma: no cover - guarded by peer_available
        raise InputError(f"unknown peer {name!r}")
    seconds = time.perf_counter() - t0
    # magnetic -> true heading
    D = _declination(sensors)
    cD, sD = np.cos(D), np.sin(D)
    Rz = np.zeros((len(D), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = cD, -sD, sD, cD, 1.0
    C_bn = Rz @ C_bn
    roll, pitch, heading = euler_from_dcm(C_bn)
    return PeerEstimate(name, np.asarray(sensors.time_s, float).copy(), roll, pitch, heading, C_bn, seconds, note)


def compare(
    record,
    *,
    calibration=None,
    estimates=None,
    peers=tuple(PEERS),
    settings=None,
    reference_kind: str = "auto",
    skip_s: float = 120.0,
    progress: bool = False,
) -> Comparison:
    """Run sahrs (unless ``estimates`` are given) and each peer on ``record``; evaluate all alike.

    Parameters
    ----------
    record : FlightRecord
        With a reference (truth or INS) for the evaluation.
    calibration : Calibration, optional
        Used by sahrs and to calibrate the peers' magnetometer.
    estimates : Estimates, optional
        sahrs' estimates of this record (not recomputed).
    peers : sequence of str
        Names from :data:`PEERS`; those not installed are skipped with a note.
    settings : sahrs.estimator.Settings, optional
    reference_kind, skip_s
        As :func:`sahrs.evaluation.evaluate`.
    progress : bool
        A tqdm bar over the filters.
    """
    unknown = [p for p in peers if p not in PEERS]
    if unknown:
        raise InputError(f"unknown peer {unknown[0]!r}; choose from {', '.join(PEERS)}")
    ests, notes = {}, []
    todo = ["sahrs"] + list(peers)
    bar = _bar(len(todo), "filters", progress)
    try:
        for label in todo:
            if bar is not None:
                bar.set_postfix_str(label)
            if label == "sahrs":
                if estimates is None:
                    from sahrs.estimator import run_batch

                    t0 = time.perf_counter()
                    estimates = run_batch(record.sensors, calibration=calibration, settings=settings)
                    ests[label] = (estimates, time.perf_counter() - t0)
                else:
                    ests[label] = (estimates, None)
            elif not peer_available(label):
                notes.append(skipped_note(label))
            else:
                est = run_peer(label, record.sensors, calibration)
                ests[label] = (est, est.seconds)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return compare_estimates(record, ests, notes=notes, calibration_given=calibration is not None,
                             reference_kind=reference_kind, skip_s=skip_s)


def skipped_note(name: str) -> str:
    return f"{name} skipped: Python package {PEERS[name][0]} not installed (pip install 'sahrs[peers]')"


def compare_estimates(record, estimates: dict, *, notes=(), calibration_given: bool = True,
                      reference_kind: str = "auto", skip_s: float = 120.0) -> Comparison:
    """Evaluate already computed estimates alike: ``label -> (estimates, seconds or None)``."""
    from sahrs.evaluation.evaluate import evaluate

    results, ests, seconds, notes = {}, {}, {}, list(notes)
    for label, (est, secs) in estimates.items():
        ests[label] = est
        if secs is not None:
            seconds[label] = secs
        note = getattr(est, "note", "")
        if note:
            notes.append(f"{label}: {note}")
        results[label] = evaluate(est, record, skip_s=skip_s, reference_kind=reference_kind, name=label)
    if not calibration_given:
        notes.append("no calibration given: the peers got the raw magnetometer")
    return Comparison(results, ests, seconds, tuple(notes))


def _bar(total, desc, progress):
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is in the sim extra
        return None
    return tqdm(total=total, desc=desc, unit="filter", leave=False)
