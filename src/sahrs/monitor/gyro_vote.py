"""Redundant rate gyros: mid-value selection with fault isolation (paper §2).

The flight-control rate gyros are triple redundant (paper §2: "triple redundant and
very reliable"). The SAHRS runs on one voted rate per axis:

1. **Mid-value selection.** With three healthy channels the voted rate of each axis is
   the middle one of the three values (the median), taken after removing each
   channel's learnt offset (below; anchored so that the middle channel's offset is
   zero), so that a change of which honest channel is in the middle causes no step
   in the voted bias. One wrong channel, however wrong, can never be selected alone:
   it is either the highest or the lowest.
2. **Fault isolation.** Each channel's deviation from the mid-value is compared with
   a bound that allows for the honest differences between channels (each channel has
   its own bias, of the order of 1 deg/s, and scale-factor error, ~1 %):
   ``bound = bound_deg_s + scale_allowance * |mid-value rate|`` (per axis, the worst
   axis counts). The per-channel offset relative to the mid-value is learnt slowly
   (time constant ``offset_tau_s``, limited to ``max_offset_deg_s``, only from frames
   inside the bound and at rates below ``learn_max_rate_deg_s``, where scale-factor
   differences do not masquerade as offsets) so that the bound can stay tight. A leaky persistence counter (up by ``dt`` when the bound is
   exceeded, down by ``decay * dt`` otherwise) isolates a channel when it reaches
   ``persist_s``: a hard-over is isolated ``persist_s`` after it starts, a noisy
   channel somewhat later, noise spikes never. The isolated channel is excluded for
   the rest of the flight and reported.
3. **Two-channel operation.** After an exclusion the voted rate is the average of the
   two remaining channels with their learnt offsets removed (so that the voted rate
   keeps the bias it had under mid-value selection: no step for the estimator's bias
   states to chase), watched by a disagreement monitor with the same bound and
   persistence: when the two disagree, the fault cannot be isolated any more and every
   such frame is flagged (``dual_disagree``).

NaN in a channel means "no sample from that channel in this frame": the vote uses the
channels that have one.

Everything is causal (frame ``k`` uses frames ``<= k`` only), so the batch function
gives the numbers a streaming implementation would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sahrs.errors import InputError
from sahrs.validation import check_settings

__all__ = ["GyroVoteSettings", "GyroEvent", "GyroVote", "vote_gyros"]

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class GyroVoteSettings:
    """Tuning of the gyro voter (edges in deg/s, documented in ``docs/monitor.md``).

    Attributes
    ----------
    bound_deg_s : float
        Fixed part of the disagreement bound (deg/s): allowance for channel noise and
        the part of the channel-to-channel bias the offset learning has not absorbed.
    scale_allowance : float
        Rate-proportional part of the bound (fraction of the mid-value rate): allows
        for the channels' different scale-factor errors (each ~1 %).
    persist_s : float
        Persistence before isolation (s of accumulated exceedance).
    decay : float
        Rate at which the persistence counter decays while inside the bound (per s of
        exceedance credit per s), so that isolated noise spikes never add up.
    offset_tau_s : float
        Time constant of the learnt per-channel offset relative to the mid-value (s).
    max_offset_deg_s : float
        Largest learnt offset (deg/s): a channel that is off by more than this from the
        start is not "learnt away".
    learn_max_rate_deg_s : float
        Offsets are learnt only while the mid-value rate is below this (deg/s): at
        high rates the channels' scale-factor differences would be learnt as offsets.
    acquire_s : float
        Initial acquisition: during the first ``acquire_s`` seconds the offsets are
        learnt from every frame within ``bound + max_offset`` and no channel is isolated (channel biases of a few
        deg/s would otherwise look like faults before they are learnt).
    """

    bound_deg_s: float = 3.0
    scale_allowance: float = 0.04
    persist_s: float = 0.25
    decay: float = 0.5
    offset_tau_s: float = 60.0
    max_offset_deg_s: float = 4.0
    acquire_s: float = 5.0
    learn_max_rate_deg_s: float = 30.0

    def __post_init__(self):
        check_settings(self, {
            **dict.fromkeys(("bound_deg_s", "persist_s", "offset_tau_s"), ">0"),
            **dict.fromkeys(
                ("scale_allowance", "decay", "max_offset_deg_s", "acquire_s", "learn_max_rate_deg_s"), ">=0"),
        })  # fmt: skip


@dataclass(frozen=True)
class GyroEvent:
    """One voter event.

    ``kind`` is ``"excluded"`` (channel isolated and excluded from then on) or
    ``"dual_disagreement"`` (start of a run of frames where the two remaining channels
    disagree; ``channel`` is -1 then). ``deviation_deg_s`` is the worst-axis deviation
    from the mid-value (or between the two channels) at that frame.
    """

    time_s: float
    index: int
    kind: str
    channel: int
    deviation_deg_s: float

    def describe(self) -> str:
        if self.kind == "excluded":
            return (
                f"t={self.time_s:9.2f} s  gyro channel {self.channel + 1} isolated and excluded "
                f"(deviation {self.deviation_deg_s:.1f} deg/s from the mid-value)"
            )
        return (
            f"t={self.time_s:9.2f} s  remaining gyro channels disagree by "
            f"{self.deviation_deg_s:.1f} deg/s: fault cannot be isolated"
        )


@dataclass(frozen=True)
class GyroVote:
    """Result of :func:`vote_gyros` (N frames, K channels).

    Attributes
    ----------
    rate_b : ndarray (N, 3)
        Voted body rate (rad/s): what the estimator runs on.
    excluded : ndarray (N,) int8
        Channel excluded at that frame (0-based), -1 when none.
    n_used : ndarray (N,) int8
        Number of channels that entered the vote.
    deviation_b : ndarray (N, K)
        Worst-axis deviation of each channel from the mid-value, after removing its
        learnt offset (rad/s); NaN where the channel has no sample.
    bound : ndarray (N,)
        Disagreement bound used at that frame (rad/s).
    dual_disagree : ndarray (N,) bool
        Two-channel operation with the two channels persistently disagreeing.
    events : tuple of GyroEvent
    """

    rate_b: np.ndarray
    excluded: np.ndarray
    n_used: np.ndarray
    deviation_b: np.ndarray
    bound: np.ndarray
    dual_disagree: np.ndarray
    events: tuple


@njit(cache=True)
def _vote_kernel(t, ch, p):
    """The vote of every frame. ``p`` = (bound0, scale_allow, persist, decay, tau,
    max_off, acquire_s, learn_rate) in rad/s, s and 1 (:func:`vote_gyros`)."""
    bound0, scale_allow = p[0], p[1]
    N, K, _ = ch.shape
    rate = np.full((N, 3), np.nan)
    excluded_out = np.full(N, -1, np.int8)
    n_used = np.zeros(N, np.int8)
    dev_out = np.full((N, K), np.nan)
    bound_out = np.full(N, np.nan)
    dual = np.zeros(N, np.bool_)
    offset = np.zeros((K, 3))
    n_learn = np.zeros(K)
    count = np.zeros(K)
    dual_count = 0.0
    excluded = np.zeros(K, np.bool_)
    # events: (index, kind 0=excluded 1=dual, channel, deviation)
    ev_idx = np.empty(K + N, np.int64)
    ev_kind = np.empty(K + N, np.int8)
    ev_ch = np.empty(K + N, np.int64)
    ev_dev = np.empty(K + N)
    n_ev = 0
    vals = np.empty(K)
    avail = np.zeros(K, np.bool_)
    prev_dual = False
    for k in range(N):
        dt = t[k] - t[k - 1] if k > 0 else (t[1] - t[0] if N > 1 else 0.0)
        # channels with a full sample this frame
        m = 0
        for c in range(K):
            avail[c] = (not excluded[c] and np.isfinite(ch[k, c, 0]) and np.isfinite(ch[k, c, 1])
                        and np.isfinite(ch[k, c, 2]))
            if avail[c]:
                m += 1
        n_used[k] = m
        if m == 0:
            excluded_out[k] = _first_excluded(excluded)
            continue
        # voted rate: mid-value (>= 3), average (2), the one (1), of the channels with
        # their learnt offsets removed (anchored so that the middle offset is zero):
        # which honest channel is the middle one may change without a step in bias
        mid = rate[k]
        _vote_into(ch[k], avail, -1, offset, vals, mid)
        mag = max(abs(mid[0]), max(abs(mid[1]), abs(mid[2])))
        bound = bound0 + scale_allow * mag
        bound_out[k] = bound
        if m >= 3:
            acquiring = t[k] - t[0] < p[6]
            worst_c = _triple_frame(ch[k], avail, excluded, mid, bound, mag, dt, acquiring, p,
                                    (offset, n_learn, count), dev_out[k], vals)
            if worst_c >= 0:
                excluded[worst_c] = True
                ev_idx[n_ev], ev_kind[n_ev], ev_ch[n_ev], ev_dev[n_ev] = k, 0, worst_c, dev_out[k, worst_c]
                n_ev += 1
                # re-vote this frame without it
                n_used[k] = m - 1
                _vote_into(ch[k], avail, worst_c, offset, vals, rate[k])
        elif m == 2:
            worst = _dual_frame(ch[k], avail, offset, dev_out[k])
            if worst > bound:
                dual_count += dt
            else:
                dual_count = max(0.0, dual_count - p[3] * dt)
            is_dual = dual_count >= p[2]
            dual[k] = is_dual
            if is_dual and not prev_dual:
                ev_idx[n_ev], ev_kind[n_ev], ev_ch[n_ev], ev_dev[n_ev] = k, 1, -1, worst
                n_ev += 1
            prev_dual = is_dual
        excluded_out[k] = _first_excluded(excluded)
    return (rate, excluded_out, n_used, dev_out, bound_out, dual,
            ev_idx[:n_ev], ev_kind[:n_ev], ev_ch[:n_ev], ev_dev[:n_ev])


@njit(cache=True, inline="always")
def _vote_into(frame, avail, skip, offset, vals, out):
    """``out[a]``: the middle of the available channels but ``skip``, offsets removed."""
    K = frame.shape[0]
    for a in range(3):
        j = 0
        for c in range(K):
            if avail[c] and c != skip:
                vals[j] = frame[c, a] - offset[c, a]
                j += 1
        out[a] = _middle(vals, j)


@njit(cache=True, inline="always")
def _triple_frame(frame, avail, excluded, mid, bound, mag, dt, acquiring, p, state, dev, vals):
    """Three or more channels: each one's deviation from the mid-value (into ``dev``),
    persistence counts, offset learning and anchoring (``state`` = offset, n_learn,
    count per channel); the channel to isolate (-1: none)."""
    persist, decay, tau, max_off, learn_rate = p[2], p[3], p[4], p[5], p[7]
    offset, n_learn, count = state
    K = frame.shape[0]
    for c in range(K):
        if not avail[c]:
            continue
        worst = 0.0
        for a in range(3):
            d = abs(frame[c, a] - offset[c, a] - mid[a])
            if d > worst:
                worst = d
        dev[c] = worst
        if worst > bound and not acquiring:
            count[c] += dt
        else:
            count[c] = max(0.0, count[c] - decay * dt)
        if (worst <= bound and mag <= learn_rate) or (acquiring and worst <= bound + max_off):
            # learn the channel's honest offset (running mean, then EMA);
            # during the first acquire_s unconditionally (initial acquisition)
            n_learn[c] += 1.0
            alpha = max(dt / tau, 1.0 / n_learn[c])
            for a in range(3):
                o = offset[c, a] + alpha * (frame[c, a] - mid[a] - offset[c, a])
                offset[c, a] = min(max_off, max(-max_off, o))
    # anchor: the median of the offsets is zero (the common mode is the bias
    # of the vote, left to the estimator's bias states)
    for a in range(3):
        j = 0
        for c in range(K):
            if not excluded[c]:
                vals[j] = offset[c, a]
                j += 1
        if j >= 3:
            med = _middle(vals, j)
            for c in range(K):
                if not excluded[c]:
                    offset[c, a] -= med
    # isolate at most one channel per frame: the worst persistent one
    worst_c = -1
    for c in range(K):
        if avail[c] and count[c] >= persist:
            if worst_c < 0 or dev[c] > dev[worst_c]:
                worst_c = c
    return worst_c


@njit(cache=True, inline="always")
def _dual_frame(frame, avail, offset, dev):
    """Two channels: their largest axis difference, offsets removed (each deviates from
    the average by half of it, into ``dev``)."""
    c1 = -1
    c2 = -1
    for c in range(frame.shape[0]):
        if avail[c]:
            if c1 < 0:
                c1 = c
            else:
                c2 = c
    worst = 0.0
    for a in range(3):
        d = abs((frame[c1, a] - offset[c1, a]) - (frame[c2, a] - offset[c2, a]))
        if d > worst:
            worst = d
    dev[c1] = 0.5 * worst
    dev[c2] = 0.5 * worst
    return worst


@njit(cache=True)
def _middle(vals, j):
    """Median of ``vals[:j]`` (sorted in place by insertion: j <= a few)."""
    for i in range(1, j):
        x = vals[i]
        m = i - 1
        while m >= 0 and vals[m] > x:
            vals[m + 1] = vals[m]
            m -= 1
        vals[m + 1] = x
    if j % 2 == 1:
        return vals[j // 2]
    return 0.5 * (vals[j // 2 - 1] + vals[j // 2])


@njit(cache=True)
def _first_excluded(excluded):
    for c in range(excluded.shape[0]):
        if excluded[c]:
            return c
    return -1


def vote_gyros(channels_b, settings: GyroVoteSettings | None = None, time_s=None) -> GyroVote:
    """Vote redundant gyro channels into one body rate, isolating a failed channel.

    Parameters
    ----------
    channels_b : array_like, shape (N, K, 3)
        Rates of the K redundant channels (rad/s), K = 3 normally (1 or 2 work: no
        isolation is possible then). NaN: no sample from that channel.
    settings : GyroVoteSettings, optional
    time_s : array_like, shape (N,), optional
        Frame times (s), strictly increasing; default: 30 Hz frames from 0.

    Returns
    -------
    GyroVote
    """
    settings = settings or GyroVoteSettings()
    ch = np.ascontiguousarray(np.asarray(channels_b, dtype=float))
    if ch.ndim != 3 or ch.shape[2] != 3 or ch.shape[1] < 1:
        raise InputError(f"gyro channels must have shape (N, K, 3), got {ch.shape}")
    N = ch.shape[0]
    if time_s is None:
        t = np.arange(N) / 30.0
    else:
        t = np.ascontiguousarray(np.asarray(time_s, dtype=float))
        if t.shape != (N,):
            raise InputError(f"time_s must have shape ({N},), got {t.shape}")
        if N > 1 and not np.all(np.diff(t) > 0):
            raise InputError("time_s must be strictly increasing")
    if N == 0:
        return GyroVote(np.zeros((0, 3)), np.zeros(0, np.int8), np.zeros(0, np.int8),
                        np.zeros((0, ch.shape[1])), np.zeros(0), np.zeros(0, bool), ())
    p = (settings.bound_deg_s * _DEG, float(settings.scale_allowance), float(settings.persist_s),
         float(settings.decay), float(settings.offset_tau_s), settings.max_offset_deg_s * _DEG,
         float(settings.acquire_s), settings.learn_max_rate_deg_s * _DEG)
    out = _vote_kernel(t, ch, p)
    rate, excl, n_used, dev, bound, dual, ei, ek, ec, ed = out
    events = tuple(
        GyroEvent(float(t[i]), int(i), "excluded" if kk == 0 else "dual_disagreement", int(c),
                  float(d) / _DEG)
        for i, kk, c, d in zip(ei, ek, ec, ed)
    )
    return GyroVote(rate, excl, n_used, dev, bound, dual, events)
