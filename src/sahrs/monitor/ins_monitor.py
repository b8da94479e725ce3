"""INS cross-monitoring and reversion to the SAHRS (paper §1: the SAHRS "cross-monitors
the INS" and "serves as a back-up in case the INS fails or data can not be displayed").

The monitor compares, every frame, the INS attitude with the SAHRS estimate. It is a
separate, downstream function: the estimator never sees INS data (it has no INS field,
:class:`sahrs.data.SensorData`), and the monitor only reads the estimator's outputs.

Tests, all causal (frame ``k`` uses frames ``<= k``):

**Level** (the primary alarm). Per axis the wrapped difference
``d = INS - SAHRS`` is compared with

    threshold = max(floor, k_sigma * sqrt(sigma_SAHRS^2 + sigma_INS^2))

where ``sigma_SAHRS`` is the estimator's own 1-sigma for that angle and ``sigma_INS``
an allowance for the INS noise. Roll, pitch and heading are compared away from the
vertical; near the vertical (``|pitch| > vertical_pitch_deg`` in either source) Euler
roll and heading are undefined, and the attitude difference is compared as one
rotation angle instead. A level alarm needs the threshold exceeded in at least
``persist_fraction`` of the frames of the last ``persist_s`` seconds (N of M), which
rules out noise and single bad samples.

**Jump.** The change of attitude over the last ``jump_window_s`` seconds, as the INS
sees it, is compared with the change the gyros measured over the same window (the
voted rate minus the SAHRS's gyro-bias estimate, integrated:
``rotation_angle(C_ins(t-W)^T C_ins(t), Q(t-W)^T Q(t))``) and with the SAHRS's own
increment; the smaller of the two counts (without gyro data: the SAHRS increment).
So neither the SAHRS's measurement corrections nor a wrong gyro-bias estimate of a
failed SAHRS can look like an INS jump. A healthy INS moves with the gyros; an INS step shows as
an increment of the step's size, whatever the SAHRS's own corrections do. The threshold
is ``jump_floor_deg`` plus ``jump_scale`` times the SAHRS path length over the window
(allowance for gyro scale-factor error during fast rotation), held for ``jump_persist_s``.

**Freeze.** The INS output has not changed at all (every angle within
``freeze_tolerance_deg`` of the previous frame) since some frame, while the SAHRS
attitude has turned by more than ``freeze_rotation_deg`` since then. A frozen INS
that is frozen in steady flight is still right; it is declared frozen as soon as the
aircraft turns.

**Diagnosis.** When a test fires, the monitor decides which source it distrusts:

* the INS, when it froze, when it jumped, or when the level test fires while the
  SAHRS is healthy (its innovations are consistent: few chi-square or disturbance
  rejections, mean normalized innovation per degree of freedom near 1, over the last
  ``health_window_s``) -- reason ``DRIFT`` for a level alarm with no jump or freeze;
* the SAHRS, when the SAHRS itself is rejecting most of its measurements or its
  innovations are inconsistent (``SAHRS_REJECTING``), or when it has just corrected
  its attitude away from what its gyros say by more than ``max_correction_deg``
  (``SAHRS_CORRECTING``), at any time from ``health_window_s`` before the
  disagreement began; for a jump, when it corrected itself so within
  ``suspect_memory_s`` before the jump (the gyro reference the jump is judged against
  is then in doubt: on a small UAV's MEMS gyros in aerobatics the autopilot's attitude
  and the gyros part by several degrees a second). The INS stays displayed then, with
  the disagreement flagged.

**Reversion.** The INS is declared failed at the first alarm that distrusts it
(latched for the rest of the flight unless ``latch`` is off) and while its own
validity flag is 0. From then on the display source is the SAHRS. The SAHRS estimate
itself is untouched (it never depended on the INS), so the switch causes no jump in
the displayed SAHRS attitude: only the source flag changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from types import SimpleNamespace

import numpy as np
from numba import njit

from sahrs.errors import InputError
from sahrs.monitor.series import decayed_path, fraction_in_window, integrate_rates, run_duration, window_start
from sahrs.rotation import dcm_from_euler, rotation_angle, wrap_pi
from sahrs.validation import check_settings

__all__ = [
    "InsMonitorSettings",
    "MonitorStatus",
    "Reason",
    "Distrust",
    "Source",
    "InsAlarm",
    "InsMonitorResult",
    "monitor_ins",
]

_DEG = np.pi / 180.0

# Estimator measurement status codes (sahrs.estimator.Status), repeated here so the
# monitor can read any Estimates-like object: USED=0, NO_SAMPLE=1, CONDITIONS=2,
# CHI2=3, DISTURBANCE=4, INVALID=5, ALIGNING=6.
_USED, _CHI2, _DISTURBANCE = 0, 3, 4
_MEAS_DOF = np.array([3.0, 1.0, 1.0])  # mag (vector), pitch, roll


class MonitorStatus(IntEnum):
    """Per-frame status of the INS comparison."""

    OK = 0  #: compared, inside every threshold
    NOT_COMPARED = 1  #: SAHRS not aligned yet, INS missing, or before ``start_s``
    SUSPECT = 2  #: a threshold is exceeded, not (yet) persistent
    ALARM = 3  #: an alarm condition holds in this frame
    INS_INVALID = 4  #: the INS says its own output is invalid (``ins_valid`` = 0)


class Reason(IntEnum):
    """Why the monitor raised an alarm / suspicion, or declared the INS failed."""

    NONE = 0
    JUMP = 1  #: INS attitude stepped while the SAHRS did not
    FROZEN = 2  #: INS output constant while the SAHRS says the aircraft turns
    DRIFT = 3  #: slow disagreement beyond the threshold, SAHRS healthy
    INVALID_FLAG = 4  #: the INS validity flag is 0
    SAHRS_REJECTING = 5  #: disagreement while the SAHRS rejects its measurements or their innovations grew
    SAHRS_UNALIGNED = 6  #: SAHRS not aligned: no comparison
    SAHRS_CORRECTING = 7  #: disagreement after the SAHRS corrected itself by a lot
    SAHRS_UNSETTLED = 8  #: disagreement before INS and SAHRS were ever seen to agree


class Distrust(IntEnum):
    NONE = 0
    INS = 1
    SAHRS = 2


class Source(IntEnum):
    """Attitude source for display."""

    INS = 0
    SAHRS = 1
    NONE = 2  #: INS failed and SAHRS not aligned: no attitude to show


@dataclass(frozen=True)
class InsMonitorSettings:
    """Thresholds of the INS monitor (angles in degrees, times in seconds).

    Defaults are chosen against the estimator's targets (issue 4: calm max 1.5 deg
    roll, 1.0 deg pitch, 2.5 deg heading; hard max 6 deg roll, 3 deg pitch) and
    the acceptance figures of the monitor (INS step of 3 deg detected within 2 s, a
    1 deg/min drift before 4 deg, a freeze within 5 s of a 3 deg attitude change,
    no false alarm in 10 flight hours); see ``docs/monitor.md``.

    Attributes
    ----------
    maneuver_allowance, maneuver_rate_deg_s, maneuver_tau_s : float
        Added to every level threshold: ``maneuver_allowance`` times the recent fast
        rotation (SAHRS rotation at rates above ``maneuver_rate_deg_s``, fading with
        ``maneuver_tau_s``). Gyro scale-factor errors (~1 %) leave an attitude error
        proportional to the rotation that the estimator removes only over the
        following tens of seconds; calm flight (turn rates of a few deg/s) adds nothing.
    k_sigma : float
        Level threshold in units of the combined 1-sigma.
    ins_sigma_deg, ins_heading_sigma_deg : float
        INS noise allowance in roll/pitch and heading.
    floor_roll_deg, floor_pitch_deg, floor_heading_deg, floor_attitude_deg : float
        Smallest level thresholds (the attitude one as one rotation angle).
    vertical_pitch_deg : float
        Above this |pitch| (either source) roll and heading are not compared; the
        rotation-angle test is used instead.
    persist_s, persist_fraction : float
        N-of-M persistence of the level test: fraction of the frames of the last
        ``persist_s`` that must exceed.
    jump_window_s, jump_floor_deg, jump_scale, jump_persist_s : float
        Jump test: window, fixed threshold, allowance per unit of SAHRS path length
        in the window, and how long it must hold.
    freeze_tolerance_deg, freeze_rotation_deg, freeze_persist_s : float
        Freeze test: a frame-to-frame change at most this large counts as "no change";
        SAHRS rotation since the INS froze that triggers; persistence.
    health_window_s, max_reject_fraction, max_nis_per_dof, min_formed : float
        SAHRS self-check over the trailing window: a measurement group with at least
        ``min_formed`` formed measurements of which more than ``max_reject_fraction``
        were rejected, or a mean normalized innovation per degree of freedom above
        ``max_nis_per_dof``, makes the SAHRS suspect.
    nis_baseline_s, nis_ratio, nis_floor_per_dof : float
        Also suspect: a group whose mean normalized innovation per degree of freedom
        over ``health_window_s`` exceeds both ``nis_floor_per_dof`` and ``nis_ratio *
        (1 + 3 sqrt(2 / n))`` times its own mean over the last ``nis_baseline_s`` (n:
        the group's samples in the window) (a sensor going bad slowly
        enough to pass the chi-square gate: a drifting pitot, a magnetic disturbance).
    suspect_memory_s : float
        A disagreement is blamed on the SAHRS when the SAHRS was suspect at any time
        from ``suspect_memory_s`` before the disagreement exceeded a threshold (a
        sensor fault pulls the SAHRS away slowly; its innovations show it early).
        A jump judged against the gyros is blamed on the SAHRS when it corrected itself
        away from them (below) within ``suspect_memory_s`` before the jump: its gyro
        reference (rate minus its bias estimate) is then in doubt.
    clear_s, agree_fraction : float
        A disagreement blamed on the SAHRS stays blamed on it until INS and SAHRS
        agree again (every difference below ``agree_fraction`` times its floor) for
        ``clear_s``: a SAHRS that went wrong is not trusted to judge the INS before it
        has been seen right again.
    correction_window_s, max_correction_deg : float
        With gyro data: the SAHRS is also suspect while its attitude has moved away
        from the integrated gyro rates (its own measurement corrections) by more than
        ``max_correction_deg`` within the last ``correction_window_s`` (healthy: a
        few tenths of a degree).
    start_s : float
        No comparison during the first ``start_s`` seconds after the first aligned
        frame: the estimator's start-up transient (issue 4 counts its errors from
        120 s after start-up).
    latch : bool
        Once declared failed by an alarm, the INS stays failed for the flight.
    """

    maneuver_allowance: float = 0.02
    maneuver_rate_deg_s: float = 10.0
    maneuver_tau_s: float = 30.0
    k_sigma: float = 3.0
    ins_sigma_deg: float = 0.1
    ins_heading_sigma_deg: float = 0.2
    floor_roll_deg: float = 2.2
    floor_pitch_deg: float = 2.0
    floor_heading_deg: float = 5.0
    floor_attitude_deg: float = 3.5
    vertical_pitch_deg: float = 60.0
    persist_s: float = 1.0
    persist_fraction: float = 0.8
    jump_window_s: float = 1.0
    jump_floor_deg: float = 1.2
    jump_scale: float = 0.03
    jump_persist_s: float = 0.2
    freeze_tolerance_deg: float = 1e-4
    freeze_rotation_deg: float = 2.0
    freeze_persist_s: float = 0.2
    health_window_s: float = 10.0
    max_reject_fraction: float = 0.5
    max_nis_per_dof: float = 6.0
    min_formed: int = 5
    nis_baseline_s: float = 300.0
    nis_ratio: float = 5.0
    nis_floor_per_dof: float = 0.5
    suspect_memory_s: float = 60.0
    clear_s: float = 10.0
    agree_fraction: float = 0.75
    correction_window_s: float = 10.0
    max_correction_deg: float = 3.0
    start_s: float = 120.0
    latch: bool = True

    def __post_init__(self):
        check_settings(self, _SETTINGS_CHECKS)
        if not 0 < self.vertical_pitch_deg < 90:
            raise InputError("InsMonitorSettings.vertical_pitch_deg must be in (0, 90)")


_SETTINGS_CHECKS = {
    **dict.fromkeys((
        "k_sigma", "floor_roll_deg", "floor_pitch_deg", "floor_heading_deg",
        "floor_attitude_deg", "persist_s", "jump_window_s", "jump_floor_deg",
        "freeze_rotation_deg", "health_window_s", "max_nis_per_dof", "maneuver_tau_s",
        "correction_window_s", "max_correction_deg", "clear_s", "agree_fraction",
        "nis_baseline_s", "nis_ratio"), ">0"),
    **dict.fromkeys((
        "nis_floor_per_dof", "suspect_memory_s", "maneuver_allowance", "maneuver_rate_deg_s", "ins_sigma_deg",
        "ins_heading_sigma_deg", "jump_scale", "jump_persist_s", "freeze_tolerance_deg", "freeze_persist_s",
        "start_s", "min_formed"), ">=0"),
    "persist_fraction": "fraction",
    "max_reject_fraction": "[0,1]",
}  # fmt: skip
"""The range rule of each :class:`InsMonitorSettings` field (:func:`sahrs.validation.check_settings`)."""


@dataclass(frozen=True)
class InsAlarm:
    """One monitor event (onset of an alarm, a declaration, a validity change).

    ``kind``: ``"alarm"`` (onset of an alarm run), ``"ins_failed"`` (INS declared
    failed: display source switched to SAHRS), ``"ins_invalid"`` / ``"ins_valid"``
    (validity flag changes). ``axis`` names the test that fired (``roll``, ``pitch``,
    ``heading``, ``attitude``, ``jump``, ``freeze``, or ``""``); ``value_deg`` and
    ``threshold_deg`` its statistic and threshold at that frame.
    """

    time_s: float
    index: int
    kind: str
    reason: Reason
    distrust: Distrust
    axis: str
    value_deg: float
    threshold_deg: float

    def describe(self) -> str:
        head = f"t={self.time_s:9.2f} s  "
        if self.kind == "ins_invalid":
            return head + "INS validity flag 0: display source -> SAHRS"
        if self.kind == "ins_valid":
            return head + "INS validity flag 1 again"
        if self.kind == "ins_failed":
            return head + f"INS declared FAILED ({self.reason.name.lower()}): display source -> SAHRS"
        what = {
            Reason.JUMP: "INS attitude jumped while the SAHRS did not",
            Reason.FROZEN: "INS output frozen while the aircraft turns",
            Reason.DRIFT: "INS drifts away from a healthy SAHRS",
            Reason.SAHRS_REJECTING: "disagreement while the SAHRS's own measurements are inconsistent",
            Reason.SAHRS_CORRECTING: "disagreement after the SAHRS corrected itself away from its gyros",
            Reason.SAHRS_UNSETTLED: "disagreement before INS and SAHRS were ever seen to agree (SAHRS start-up)",
        }.get(self.reason, self.reason.name.lower())
        return (
            head + f"ALARM {self.axis}: {self.value_deg:.2f} deg > {self.threshold_deg:.2f} deg; "
            f"{what}; distrust {self.distrust.name}"
        )


@dataclass(frozen=True)
class InsMonitorResult:
    """Per-frame report of :func:`monitor_ins` (N frames; angles in rad).

    Attributes
    ----------
    time_s : (N,)
    status : (N,) int8, :class:`MonitorStatus`
    reason : (N,) int8, :class:`Reason` of the current alarm/suspicion or declaration
    distrust : (N,) int8, :class:`Distrust`
    source : (N,) int8, :class:`Source`: attitude source for display
    ins_failed : (N,) bool, INS declared failed (latched) or invalid
    diff_roll, diff_pitch, diff_heading : (N,)
        INS minus SAHRS, wrapped to [-pi, pi).
    diff_attitude : (N,)
        Attitude difference as one rotation angle (>= 0).
    threshold_roll, threshold_pitch, threshold_heading, threshold_attitude : (N,)
        Level thresholds in force (NaN where that axis is not compared).
    jump, threshold_jump : (N,)
        Jump statistic and threshold.
    frozen_rotation : (N,)
        SAHRS rotation since the INS output stopped changing (0 while it changes).
    sahrs_suspect : (N,) bool
        The SAHRS self-check fails (rejecting or inconsistent innovations, or large
        corrections away from the gyros).
    sahrs_correction : (N,)
        Net SAHRS correction relative to the gyros over ``correction_window_s`` (rad;
        0 without gyro data).
    display_roll, display_pitch, display_heading : (N,)
        The attitude to display, from :attr:`source` (NaN when none).
    events : tuple of InsAlarm
    """

    time_s: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    distrust: np.ndarray
    source: np.ndarray
    ins_failed: np.ndarray
    diff_roll: np.ndarray
    diff_pitch: np.ndarray
    diff_heading: np.ndarray
    diff_attitude: np.ndarray
    threshold_roll: np.ndarray
    threshold_pitch: np.ndarray
    threshold_heading: np.ndarray
    threshold_attitude: np.ndarray
    jump: np.ndarray
    threshold_jump: np.ndarray
    frozen_rotation: np.ndarray
    sahrs_suspect: np.ndarray
    sahrs_correction: np.ndarray
    display_roll: np.ndarray
    display_pitch: np.ndarray
    display_heading: np.ndarray
    events: tuple

    @property
    def alarms(self) -> tuple:
        """The ``"alarm"`` and ``"ins_failed"`` events only."""
        return tuple(e for e in self.events if e.kind in ("alarm", "ins_failed"))

    @property
    def first_failure_s(self) -> float:
        """Time at which the INS was first declared failed by an alarm (NaN: never)."""
        for e in self.events:
            if e.kind == "ins_failed":
                return e.time_s
        return float("nan")


@njit(cache=True)
def _blame_sahrs(t, exceed, agree, rejecting, correcting, clear_s):
    """Latch the blame on the SAHRS for a level disagreement (0 none, 1 rejecting,
    2 correcting): set when a level threshold is exceeded while the SAHRS was recently
    suspect; kept until INS and SAHRS agree again (``agree``) for ``clear_s``. The
    state starts at 3 (not yet seen to agree): a disagreement that exists from the
    start of the comparison is the SAHRS's start-up, not an INS drift."""
    n = t.shape[0]
    out = np.zeros(n, np.int8)
    state = 3
    agree_since = np.inf
    for k in range(n):
        if exceed[k] and state == 0:
            if rejecting[k]:
                state = 1
            elif correcting[k]:
                state = 2
        if agree[k]:
            if agree_since == np.inf:
                agree_since = t[k]
        else:
            agree_since = np.inf
        if state != 0 and agree_since != np.inf and t[k] - agree_since >= clear_s:
            state = 0
        out[k] = state
    return out


def _sahrs_health(est, t, s: InsMonitorSettings):
    """SAHRS self-check over the trailing window: suspect (N,) bool."""
    n = t.shape[0]
    status = getattr(est, "status", None)
    if status is None:
        return np.zeros(n, bool)
    status = np.asarray(status)
    if status.ndim == 1:
        status = status[:, None]
    start = window_start(t, s.health_window_s)
    suspect = np.zeros(n, bool)
    formed = (status == _USED) | (status == _CHI2) | (status == _DISTURBANCE)
    rejected = (status == _CHI2) | (status == _DISTURBANCE)
    cs_f = np.vstack([np.zeros((1, status.shape[1])), np.cumsum(formed, axis=0)])
    cs_r = np.vstack([np.zeros((1, status.shape[1])), np.cumsum(rejected, axis=0)])
    k = np.arange(n)
    nf = cs_f[k + 1] - cs_f[start]
    nr = cs_r[k + 1] - cs_r[start]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(nf >= s.min_formed, nr / np.maximum(nf, 1), 0.0)
    suspect |= np.any(frac > s.max_reject_fraction, axis=1)
    nis = getattr(est, "nis", None)
    if nis is not None:
        nis = np.asarray(nis, dtype=float)
        if nis.ndim == 1:
            nis = nis[:, None]
        dof = _MEAS_DOF[: nis.shape[1]] if nis.shape[1] <= 3 else np.ones(nis.shape[1])
        per_dof = nis / dof
        ok = np.isfinite(per_dof)
        val = np.where(ok, per_dof, 0.0)
        cs_v = np.vstack([np.zeros((1, nis.shape[1])), np.cumsum(val, axis=0)])
        cs_n = np.vstack([np.zeros((1, nis.shape[1])), np.cumsum(ok, axis=0)])
        # per group: short-window mean, and its baseline over a long window
        nn = cs_n[k + 1] - cs_n[start]
        short = np.where(nn >= s.min_formed, (cs_v[k + 1] - cs_v[start]) / np.maximum(nn, 1), 0.0)
        # baseline over (t - nis_baseline_s, t - 3 health windows]: a fault that has been
        # building up for a while must not raise its own reference
        start_b = window_start(t, s.nis_baseline_s)
        end_b = np.maximum(window_start(t, 3.0 * s.health_window_s), start_b)
        nb = cs_n[end_b] - cs_n[start_b]
        base = np.where(nb >= s.min_formed, (cs_v[end_b] - cs_v[start_b]) / np.maximum(nb, 1), np.inf)
        # absolute: inconsistent whatever the estimator's scale; relative: a group
        # whose innovations grew far beyond their own recent level (a sensor going
        # bad slowly enough to pass the chi-square gate)
        suspect |= np.any(short > s.max_nis_per_dof, axis=1)
        # the mean of n chi-square samples scatters by ~sqrt(2/n) of itself: a group with
        # few samples in the window (block-averaged pitch/roll) needs a larger ratio
        ratio = s.nis_ratio * (1.0 + 3.0 * np.sqrt(2.0 / np.maximum(nn, 1)))
        suspect |= np.any((short > s.nis_floor_per_dof) & (short > ratio * base), axis=1)
    return suspect


def monitor_ins(est, ins, settings: InsMonitorSettings | None = None, omega_b=None) -> InsMonitorResult:
    """Cross-monitor the INS against the SAHRS estimate, frame by frame.

    Parameters
    ----------
    est : Estimates
        SAHRS estimates (:class:`sahrs.estimator.Estimates` or any object with the
        same fields): ``time_s, roll, pitch, heading`` (rad), ``roll_sigma,
        pitch_sigma, heading_sigma`` (rad), optional ``C_bn`` (N, 3, 3),
        ``aligned`` (N,) bool, ``status`` (N, 3) and ``nis`` (N, 3).
    ins : InsData
        INS attitude (rad) and validity on the same frames.
    settings : InsMonitorSettings, optional
    omega_b : array_like (N, 3), optional
        The (voted) gyro rate the estimator ran on (rad/s). With it, the jump test
        compares the INS attitude increments with the gyro increments (rate minus the
        SAHRS gyro-bias estimate ``est.gyro_bias_b`` when present), so that the
        SAHRS's own measurement corrections cannot look like an INS jump. Without it,
        the SAHRS attitude increments are used.

    Returns
    -------
    InsMonitorResult
    """
    s = settings or InsMonitorSettings()
    a = _attitudes(est, ins)
    lv = _level_test(est, a, s)
    jp = _jump_test(est, a, lv, s, omega_b)
    fz = _freeze_test(a, lv, jp, s)
    dg = _diagnose(est, a, lv, jp, s)
    rv = _reversion(a, lv, jp, fz, dg, s)
    return InsMonitorResult(
        time_s=a.t, status=rv.status, reason=rv.reason, distrust=rv.distrust, source=rv.source,
        ins_failed=rv.ins_failed, diff_roll=lv.d_roll, diff_pitch=lv.d_pitch, diff_heading=lv.d_head,
        diff_attitude=lv.d_att, threshold_roll=lv.thr_roll, threshold_pitch=lv.thr_pitch,
        threshold_heading=lv.thr_head, threshold_attitude=lv.thr_att, jump=jp.jump,
        threshold_jump=jp.thr_jump, frozen_rotation=fz.frozen_rot, sahrs_suspect=dg.suspect_sahrs,
        sahrs_correction=dg.correction,
        display_roll=rv.disp_roll, display_pitch=rv.disp_pitch, display_heading=rv.disp_head,
        events=_alarm_events(a, lv, jp, fz, rv, s),
    )


def _attitudes(est, ins) -> SimpleNamespace:
    """Both attitudes as checked arrays: the SAHRS's (``e_*``, ``C_est``, ``aligned``) and
    the INS's (``i_*``, ``C_ins``, ``i_fin`` finite, ``ins_valid``), and the time ``t``."""
    t = np.asarray(est.time_s, dtype=float)
    n = t.shape[0]
    for name in ("roll", "pitch", "heading", "valid"):
        arr = np.asarray(getattr(ins, name))
        if arr.shape != (n,):
            raise InputError(f"INS {name} has shape {arr.shape}, estimates have {n} frames")
    if n > 1 and not np.all(np.diff(t) > 0):
        raise InputError("estimate times must be strictly increasing")
    a = SimpleNamespace(t=t, n=n)
    a.e_roll = np.asarray(est.roll, float)
    a.e_pitch = np.asarray(est.pitch, float)
    a.e_head = np.asarray(est.heading, float)
    C_est = getattr(est, "C_bn", None)
    a.C_est = dcm_from_euler(a.e_roll, a.e_pitch, a.e_head) if C_est is None else np.asarray(C_est, float)
    aligned = np.asarray(getattr(est, "aligned", np.ones(n, bool)), bool)
    a.aligned = aligned & np.isfinite(a.e_roll) & np.isfinite(a.e_pitch) & np.isfinite(a.e_head)
    a.i_roll = np.asarray(ins.roll, float)
    a.i_pitch = np.asarray(ins.pitch, float)
    a.i_head = np.asarray(ins.heading, float)
    a.i_fin = np.isfinite(a.i_roll) & np.isfinite(a.i_pitch) & np.isfinite(a.i_head)
    a.ins_valid = np.asarray(ins.valid).astype(bool) & a.i_fin
    a.C_ins = dcm_from_euler(np.where(a.i_fin, a.i_roll, 0.0), np.where(a.i_fin, a.i_pitch, 0.0),
                             np.where(a.i_fin, a.i_head, 0.0))
    return a


def _level_test(est, a, s: InsMonitorSettings) -> SimpleNamespace:
    """The comparison window (``compare``: aligned, after the start-up transient, INS
    valid), the differences, the level thresholds and the N-of-M level alarms."""
    t, n = a.t, a.n
    first_aligned = np.argmax(a.aligned) if a.aligned.any() else n
    t_start = t[first_aligned] + s.start_s if first_aligned < n else np.inf
    lv = SimpleNamespace(compare=a.aligned & (t >= t_start) & a.ins_valid)
    compare = lv.compare
    with np.errstate(invalid="ignore"):
        lv.d_roll = wrap_pi(a.i_roll - a.e_roll)
        lv.d_pitch = a.i_pitch - a.e_pitch
        lv.d_head = wrap_pi(a.i_head - a.e_head)
    lv.d_att = np.where(a.i_fin, rotation_angle(a.C_ins, a.C_est), np.nan)

    def sig(name):
        v = getattr(est, name, None)
        return np.zeros(n) if v is None else np.nan_to_num(np.asarray(v, float), nan=np.inf)

    sr, sp, sh = sig("roll_sigma"), sig("pitch_sigma"), sig("heading_sigma")
    si = s.ins_sigma_deg * _DEG
    sih = s.ins_heading_sigma_deg * _DEG
    k = s.k_sigma
    # SAHRS rotation per frame, and the recent fast rotation (maneuver allowance)
    step = np.zeros(n)
    if n > 1:
        step[1:] = rotation_angle(a.C_est[:-1], a.C_est[1:])
    lv.step = step = np.nan_to_num(step)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if n > 1 else 1.0))
    fast = np.maximum(step - s.maneuver_rate_deg_s * _DEG * dt, 0.0)
    allowance = s.maneuver_allowance * decayed_path(t, fast, s.maneuver_tau_s) if n else np.zeros(0)
    with np.errstate(over="ignore"):  # a sigma the SAHRS does not know (re-aligning: huge or inf) judges nothing
        thr_roll = np.maximum(s.floor_roll_deg * _DEG, k * np.sqrt(sr**2 + si**2)) + allowance
        thr_pitch = np.maximum(s.floor_pitch_deg * _DEG, k * np.sqrt(sp**2 + si**2)) + allowance
        thr_head = np.maximum(s.floor_heading_deg * _DEG, k * np.sqrt(sh**2 + sih**2)) + allowance
        thr_att = np.maximum(s.floor_attitude_deg * _DEG,
                             k * np.sqrt(sp**2 + np.minimum(sr, sh) ** 2 * 2 + 3 * si**2)) + allowance
    with np.errstate(invalid="ignore"):
        lv.vertical = vertical = (np.abs(a.e_pitch) > s.vertical_pitch_deg * _DEG) | (
            np.abs(a.i_pitch) > s.vertical_pitch_deg * _DEG)
    euler_ok = compare & ~vertical
    lv.thr_roll = np.where(euler_ok, thr_roll, np.nan)
    lv.thr_head = np.where(euler_ok, thr_head, np.nan)
    lv.thr_pitch = np.where(compare, thr_pitch, np.nan)
    lv.thr_att = np.where(compare & vertical, thr_att, np.nan)

    with np.errstate(invalid="ignore"):
        lv.ex_roll = euler_ok & (np.abs(lv.d_roll) > lv.thr_roll)
        lv.ex_pitch = compare & (np.abs(lv.d_pitch) > lv.thr_pitch)
        lv.ex_head = euler_ok & (np.abs(lv.d_head) > lv.thr_head)
        lv.ex_att = compare & vertical & (lv.d_att > lv.thr_att)
    start_p = window_start(t, s.persist_s)
    # N of M over the persistence window, counted over compared frames only
    full_window = (t - t[start_p]) >= s.persist_s * 0.95 - 1e-9
    lv.alarm = {name: compare & full_window & (fraction_in_window(ex, start_p) >= s.persist_fraction)
                for name, ex in (("roll", lv.ex_roll), ("pitch", lv.ex_pitch), ("heading", lv.ex_head),
                                 ("attitude", lv.ex_att))}
    return lv


def _jump_test(est, a, lv, s: InsMonitorSettings, omega_b) -> SimpleNamespace:
    """The attitude increment over the jump window, INS against the gyros (``Q``, the
    integrated bias-corrected rate, when ``omega_b`` is given) and against the SAHRS."""
    t, n, C_est = a.t, a.n, a.C_est
    j0 = np.maximum(window_start(t, s.jump_window_s) - 1, 0)
    dC_ins = np.swapaxes(a.C_ins[j0], -1, -2) @ a.C_ins
    jp = SimpleNamespace(Q=None)
    if omega_b is not None:
        w = np.asarray(omega_b, dtype=float)
        if w.shape != (n, 3):
            raise InputError(f"omega_b has shape {w.shape}, expected ({n}, 3)")
        bias = getattr(est, "gyro_bias_b", None)
        if bias is not None:
            w = w - np.nan_to_num(np.asarray(bias, dtype=float))
        jp.Q = integrate_rates(np.ascontiguousarray(t), np.ascontiguousarray(np.nan_to_num(w)))
        dC_ref = np.swapaxes(jp.Q[j0], -1, -2) @ jp.Q
    else:
        dC_ref = np.swapaxes(C_est[j0], -1, -2) @ C_est
    jump = rotation_angle(dC_ins, dC_ref)
    # the INS increment must also disagree with the SAHRS's own: a wrong SAHRS gyro-bias
    # estimate makes the gyro reference drift, but then the SAHRS moves like the INS
    jump_vs_sahrs = rotation_angle(dC_ins, np.swapaxes(C_est[j0], -1, -2) @ C_est)
    jp.jump = np.minimum(jump, jump_vs_sahrs)
    path = np.cumsum(lv.step)
    jp.thr_jump = s.jump_floor_deg * _DEG + s.jump_scale * (path - path[j0])
    jump_ok = lv.compare & lv.compare[j0]
    jp.ex_jump = jump_ok & (jp.jump > jp.thr_jump)
    jump_dur = run_duration(jp.ex_jump, t)
    jp.alarm = jp.ex_jump & (jump_dur >= s.jump_persist_s - 1e-9)
    return jp


def _freeze_test(a, lv, jp, s: InsMonitorSettings) -> SimpleNamespace:
    """INS output unchanged while the SAHRS turns; a jump while it stands still is a freeze."""
    t, n, C_est = a.t, a.n, a.C_est
    tol = s.freeze_tolerance_deg * _DEG
    unchanged = np.zeros(n, bool)
    if n > 1:
        with np.errstate(invalid="ignore"):
            dd = np.maximum.reduce([
                np.abs(np.diff(a.i_roll)), np.abs(np.diff(a.i_pitch)), np.abs(wrap_pi(np.diff(a.i_head)))])
        unchanged[1:] = (dd <= tol) & a.ins_valid[1:] & a.ins_valid[:-1]
    idx = np.where(~unchanged, np.arange(n), 0)
    anchor = np.maximum.accumulate(idx) if n else idx
    fz = SimpleNamespace()
    fz.frozen_rot = np.nan_to_num(np.where(unchanged, rotation_angle(C_est[anchor], C_est), 0.0))
    fz.ex_freeze = lv.compare & unchanged & a.aligned[anchor] & (fz.frozen_rot > s.freeze_rotation_deg * _DEG)
    freeze_dur = run_duration(fz.ex_freeze, t)
    freeze_alarm = fz.ex_freeze & (freeze_dur >= s.freeze_persist_s - 1e-9)
    still_dur = run_duration(unchanged, t)
    fz.alarm = freeze_alarm | (jp.alarm & (np.nan_to_num(still_dur) >= s.jump_persist_s))
    return fz


def _diagnose(est, a, lv, jp, s: InsMonitorSettings) -> SimpleNamespace:
    """The SAHRS self-check (rejecting its measurements, or correcting itself away from
    the gyros by a lot) and the blame of a level disagreement: made over the whole run
    of exceedance, from ``suspect_memory_s`` before it began, so that a SAHRS that was
    suspect when the disagreement built up stays the suspect while it lasts."""
    t, n, C_est, Q = a.t, a.n, a.C_est, jp.Q
    rejecting = _sahrs_health(est, t, s)
    dg = SimpleNamespace()
    if Q is not None:
        jc = np.maximum(window_start(t, s.correction_window_s) - 1, 0)
        dg.correction = np.nan_to_num(rotation_angle(
            np.swapaxes(C_est[jc], -1, -2) @ C_est, np.swapaxes(Q[jc], -1, -2) @ Q))
    else:
        dg.correction = np.zeros(n)
    correcting = a.aligned & (dg.correction > s.max_correction_deg * _DEG)
    dg.suspect_sahrs = rejecting | correcting

    ex_level = lv.ex_roll | lv.ex_pitch | lv.ex_head | lv.ex_att
    idx = np.where(~ex_level, np.arange(n), -1)
    last_off = np.maximum.accumulate(idx) if n else idx
    run_start = np.minimum(last_off + 1, max(n - 1, 0))
    look_from = np.searchsorted(t, t[run_start] - s.suspect_memory_s)
    k_idx = np.arange(n)

    def recent(flag):
        cs = np.concatenate(([0], np.cumsum(flag, dtype=np.int64)))
        return (cs[k_idx + 1] - cs[look_from]) > 0

    with np.errstate(invalid="ignore"):
        f = s.agree_fraction * _DEG
        agree = lv.compare & np.where(
            lv.vertical, lv.d_att < f * s.floor_attitude_deg,
            (np.abs(lv.d_roll) < f * s.floor_roll_deg) & (np.abs(lv.d_pitch) < f * s.floor_pitch_deg)
            & (np.abs(lv.d_head) < f * s.floor_heading_deg))
    dg.blame = _blame_sahrs(t, ex_level, agree, recent(rejecting), recent(correcting), s.clear_s)
    # for a jump, whatever the level comparison: did the SAHRS correct itself away from its
    # gyros within suspect_memory_s before this frame (its gyro reference then suspect; the
    # reported sigma, which sets the level thresholds, does not decide who jumped)
    back = np.searchsorted(t, t - s.suspect_memory_s)
    cs = np.concatenate(([0], np.cumsum(correcting, dtype=np.int64)))
    dg.corrected_recently = (cs[k_idx + 1] - cs[back]) > 0
    dg.blame_reason = np.array([Reason.NONE, Reason.SAHRS_REJECTING, Reason.SAHRS_CORRECTING,
                                Reason.SAHRS_UNSETTLED], np.int8)[dg.blame]
    return dg


def _reversion(a, lv, jp, fz, dg, s: InsMonitorSettings) -> SimpleNamespace:
    """Reason, distrust and status per frame; the INS declared failed (latched) and the
    display source."""
    n, blame, blame_reason = a.n, dg.blame, dg.blame_reason
    jump_alarm, freeze_alarm = jp.alarm, fz.alarm
    any_level = lv.alarm["roll"] | lv.alarm["pitch"] | lv.alarm["heading"] | lv.alarm["attitude"]
    rv = SimpleNamespace(alarm=any_level | jump_alarm | freeze_alarm)
    alarm = rv.alarm
    reason = rv.reason = np.zeros(n, np.int8)
    distrust = rv.distrust = np.zeros(n, np.int8)
    # level-only alarms: INS drift unless the SAHRS is suspect
    lvl = any_level & ~jump_alarm & ~freeze_alarm
    reason[lvl] = np.where(blame[lvl] != 0, blame_reason[lvl], Reason.DRIFT)
    distrust[lvl] = np.where(blame[lvl] != 0, Distrust.SAHRS, Distrust.INS)
    # a jump: checked against the gyros and the SAHRS, it is the INS's; without gyros,
    # against the SAHRS only, it is the INS's unless the SAHRS is suspect
    jmp = jump_alarm & ~freeze_alarm
    if jp.Q is None:
        reason[jmp] = np.where(dg.suspect_sahrs[jmp], Reason.SAHRS_REJECTING, Reason.JUMP)
        distrust[jmp] = np.where(dg.suspect_sahrs[jmp], Distrust.SAHRS, Distrust.INS)
    else:
        # a jump is judged against the gyros: only a SAHRS that has just corrected itself
        # away from them (its gyro-bias estimate then suspect) is not trusted to judge it
        blamed = (blame == 2) | dg.corrected_recently
        reason[jmp] = np.where(blamed[jmp], Reason.SAHRS_CORRECTING, Reason.JUMP)
        distrust[jmp] = np.where(blamed[jmp], Distrust.SAHRS, Distrust.INS)
    # a frozen INS output is the INS's fault whatever the SAHRS's health
    reason[freeze_alarm] = Reason.FROZEN
    distrust[freeze_alarm] = Distrust.INS

    ins_invalid = ~a.ins_valid
    status = rv.status = np.full(n, MonitorStatus.OK, np.int8)
    status[~lv.compare] = MonitorStatus.NOT_COMPARED
    suspect_frame = lv.compare & (lv.ex_roll | lv.ex_pitch | lv.ex_head | lv.ex_att | jp.ex_jump | fz.ex_freeze)
    status[suspect_frame] = MonitorStatus.SUSPECT
    status[alarm] = MonitorStatus.ALARM
    status[ins_invalid] = MonitorStatus.INS_INVALID
    reason[~alarm & ~a.aligned] = Reason.SAHRS_UNALIGNED
    reason[ins_invalid] = Reason.INVALID_FLAG

    declare = alarm & (distrust == Distrust.INS)
    if s.latch:
        declared = np.maximum.accumulate(declare) if n else declare
    else:
        declared = declare
    rv.ins_failed = declared | ins_invalid
    rv.first_decl = int(np.argmax(declare)) if declare.any() else -1
    if rv.first_decl >= 0 and s.latch:
        after = declared & ~alarm & ~ins_invalid
        reason[after] = reason[rv.first_decl]
        distrust[after] = Distrust.INS
    source = rv.source = np.where(rv.ins_failed, np.where(a.aligned, Source.SAHRS, Source.NONE),
                                  Source.INS).astype(np.int8)
    rv.disp_roll = np.where(source == Source.INS, a.i_roll, np.where(source == Source.SAHRS, a.e_roll, np.nan))
    rv.disp_pitch = np.where(source == Source.INS, a.i_pitch, np.where(source == Source.SAHRS, a.e_pitch, np.nan))
    rv.disp_head = np.where(source == Source.INS, a.i_head, np.where(source == Source.SAHRS, a.e_head, np.nan))
    return rv


def _alarm_events(a, lv, jp, fz, rv, s: InsMonitorSettings) -> tuple:
    """The events: each alarm's onset (the axis that fired first in the order freeze,
    jump, roll, pitch, attitude, heading), the declaration, the validity changes."""
    t, reason, distrust, first_decl = a.t, rv.reason, rv.distrust, rv.first_decl
    values = {
        "roll": (np.abs(lv.d_roll), lv.thr_roll, lv.alarm["roll"]),
        "pitch": (np.abs(lv.d_pitch), lv.thr_pitch, lv.alarm["pitch"]),
        "heading": (np.abs(lv.d_head), lv.thr_head, lv.alarm["heading"]),
        "attitude": (lv.d_att, lv.thr_att, lv.alarm["attitude"]),
        "jump": (jp.jump, jp.thr_jump, jp.alarm),
        "freeze": (np.where(fz.ex_freeze, fz.frozen_rot, jp.jump),
                   np.where(fz.ex_freeze, s.freeze_rotation_deg * _DEG, jp.thr_jump), fz.alarm),
    }
    order = ("freeze", "jump", "roll", "pitch", "attitude", "heading")

    def at(i, kind, dis):
        axis = next(x for x in order if values[x][2][i])
        v, th, _ = values[axis]
        return InsAlarm(float(t[i]), int(i), kind, Reason(int(reason[i])), dis, axis,
                        float(v[i]) / _DEG, float(th[i]) / _DEG)

    events = []
    onset = rv.alarm & ~np.concatenate(([False], rv.alarm[:-1]))
    for i in np.flatnonzero(onset):
        events.append(at(i, "alarm", Distrust(int(distrust[i]))))
        if i == first_decl:
            events.append(at(i, "ins_failed", Distrust.INS))
    if first_decl >= 0 and not onset[first_decl]:  # declared inside an alarm run (SAHRS was suspect at onset)
        events.append(at(first_decl, "ins_failed", Distrust.INS))
    ins_invalid = ~a.ins_valid
    inv_on = ins_invalid & ~np.concatenate(([False], ins_invalid[:-1]))
    inv_off = ~ins_invalid & np.concatenate(([False], ins_invalid[:-1]))
    for i in np.flatnonzero(inv_on):
        events.append(InsAlarm(float(t[i]), int(i), "ins_invalid", Reason.INVALID_FLAG, Distrust.INS, "",
                               float("nan"), float("nan")))
    for i in np.flatnonzero(inv_off):
        events.append(InsAlarm(float(t[i]), int(i), "ins_valid", Reason.NONE, Distrust.NONE, "",
                               float("nan"), float("nan")))
    events.sort(key=lambda e: (e.index, e.kind != "alarm"))
    return tuple(events)
