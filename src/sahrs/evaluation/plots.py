"""Figures of the report, rendered off-screen (matplotlib's Agg canvas, no pyplot state).

Every function returns a :class:`matplotlib.figure.Figure`; :func:`to_data_uri` turns it
into a ``data:image/png;base64,...`` string that an HTML page embeds, so the report is
one self-contained file readable offline. Degrees at this edge.
"""

from __future__ import annotations

import base64
import io
import math

import numpy as np

from sahrs.data import hold_last

__all__ = [
    "to_data_uri",
    "attitude_figure",
    "error_figure",
    "bias_figure",
    "status_figure",
    "label_spans",
    "monitor_figure",
    "status_bins",
    "comparison_figure",
    "profile_figure",
    "calibration_residual_figure",
    "continuous_angles",
    "maneuver_spans",
    "STATUS_NAMES",
    "STATUS_COLORS",
]

_DEG = 180.0 / math.pi
MAX_POINTS = 6000

#: Status codes of the estimator's measurement groups (interfaces: sahrs.estimator.Status).
STATUS_NAMES = {
    0: "used",
    1: "no sample",
    2: "conditions",
    3: "chi-square",
    4: "disturbance",
    5: "invalid",
    6: "aligning",
}
STATUS_COLORS = {
    0: "#2ca02c",
    1: "#e8e8e8",
    2: "#f2c12e",
    3: "#d62728",
    4: "#9467bd",
    5: "#000000",
    6: "#7fa7d9",
}
HARD_COLOR = "#f4a582"
SKIP_COLOR = "#dddddd"
VERTICAL_COLOR = "#7b4fa0"


def _figure(nrows=1, height=2.6, width=10.0, sharex=True):
    try:
        from matplotlib.figure import Figure
    except ImportError:
        from sahrs.errors import SahrsError

        raise SahrsError("the report's plots need matplotlib: pip install 'sahrs[plot]'") from None

    fig = Figure(figsize=(width, height * nrows), dpi=90, layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, axes


def to_data_uri(fig, fmt: str = "png") -> str:
    """The figure as a base64 data URI (PNG by default, or SVG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt)
    mime = "image/svg+xml" if fmt == "svg" else "image/png"
    return f"data:{mime};base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _stride(n: int) -> slice:
    return slice(None, None, max(1, int(math.ceil(n / MAX_POINTS))))


def _shade(ax, series, *, vertical: bool = True):
    """Shade hard segments (orange), the start-up that is not counted (grey) and, with
    ``vertical``, the near-vertical flight where roll and heading are not counted (hatched)."""
    from sahrs.evaluation.segments import runs

    t = series.time_s
    for a, b in runs(series.segment == "hard"):
        ax.axvspan(t[a], t[b - 1], color=HARD_COLOR, alpha=0.35, lw=0, zorder=0)
    skip = ~series.evaluated
    for a, b in runs(skip):
        ax.axvspan(t[a], t[b - 1], color=SKIP_COLOR, alpha=0.5, lw=0, zorder=0)
    if vertical:
        for a, b in runs(series.vertical):
            ax.axvspan(t[a], t[max(b - 1, a)] + (t[1] - t[0] if t.size > 1 else 0.0), facecolor="none",
                       edgecolor=VERTICAL_COLOR, hatch="////", lw=0, alpha=0.6, zorder=0)


def _shade_handles(series, *, vertical: bool = True, vertical_deg: float = 60.0) -> list:
    """Legend entries for what :func:`_shade` drew (only what is on the plot)."""
    from matplotlib.patches import Patch

    out = []
    if np.any(series.segment == "hard"):
        out.append(Patch(color=HARD_COLOR, alpha=0.35, label="hard maneuvering"))
    if np.any(~series.evaluated):
        out.append(Patch(color=SKIP_COLOR, alpha=0.5, label="not counted (start-up)"))
    if vertical and np.any(series.vertical):
        out.append(Patch(facecolor="none", edgecolor=VERTICAL_COLOR, hatch="////",
                         label=f"|pitch| > {vertical_deg:g}°: roll, heading not counted"))
    return out


def _nan_unwrap(x):
    """``np.unwrap`` across NaN gaps (the gaps stay NaN)."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    out = np.full_like(x, np.nan)
    if ok.any():
        out[ok] = np.unwrap(x[ok])
    return out


def continuous_angles(reference, estimate, *, low_deg: float):
    """Reference and estimate (rad) as plot traces in degrees without false 360° jumps.

    The reference is unwrapped continuously; the estimate is drawn as the reference plus
    the wrapped error, so the vertical distance between the two traces is always the
    error the evaluation counts (an estimate of -179.9° against a reference of +179.9° is
    0.2° apart, not 359.8°). Both are then folded into ``[low_deg, low_deg + 360)`` by the
    reference's whole turns, and both lines break at the same instants (NaN), where the
    reference crosses the edge of the range.

    Returns
    -------
    ref_deg, est_deg : ndarray (N,)
    """
    ref = np.asarray(reference, dtype=float)
    est = np.asarray(estimate, dtype=float)
    ref_c = np.degrees(_nan_unwrap(ref))
    turns = np.floor((ref_c - low_deg) / 360.0)
    ref_d = ref_c - 360.0 * turns
    est_d = ref_d + np.degrees(np.angle(np.exp(1j * (est - ref))))
    alone = np.isfinite(est) & ~np.isfinite(ref)  # no reference there: the estimate folded on its own
    est_d[alone] = np.mod(np.degrees(est[alone]) - low_deg, 360.0) + low_deg
    fold = np.flatnonzero(np.diff(np.nan_to_num(turns, nan=1e9)) != 0) + 1
    ref_d[fold] = np.nan
    est_d[fold] = np.nan
    return ref_d, est_d


def _break_wraps(y, period=360.0):
    """NaN where a wrapped angle jumps, so lines do not cross the plot."""
    y = np.asarray(y, dtype=float).copy()
    jumps = np.flatnonzero(np.abs(np.diff(y)) > period / 2)
    y[jumps + 1] = np.nan
    return y


def attitude_figure(series, axis: str, *, reference_label: str = "reference", vertical_deg: float = 60.0):
    """Estimated angle against the reference over time (the paper's Figures 1-3).

    Roll and heading are drawn with :func:`continuous_angles` (no false 360° jumps); the
    near-vertical flight, where Euler roll and heading are ill-conditioned and not
    counted, is hatched.
    """
    fig, (ax,) = _figure(1, height=2.8)
    s = _stride(len(series.time_s))
    t = series.time_s[s]
    if axis in ("roll", "heading"):
        ref, est = continuous_angles(series.reference[axis], series.estimate[axis],
                                     low_deg=-180.0 if axis == "roll" else 0.0)
        ref, est = ref[s], est[s]
    else:
        ref = series.reference[axis][s] * _DEG
        est = series.estimate[axis][s] * _DEG
    _shade(ax, series)
    ax.plot(t, est, color="#1f77b4", lw=1.0, label="sahrs estimate")
    ax.plot(t, ref, color="k", lw=1.0, ls="--", label=reference_label)
    ax.set_ylabel(f"{axis} (deg)")
    ax.set_xlabel("time (s)")
    if axis == "heading":
        ax.set_yticks(range(0, 361, 90))
    elif axis == "roll" and np.nanmax(np.abs(ref)) > 90:
        ax.set_yticks(range(-180, 181, 90))
    ax.grid(alpha=0.3)
    handles = ax.get_legend_handles_labels()[0] + _shade_handles(series, vertical_deg=vertical_deg)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.25), fontsize=7,
              ncol=min(len(handles), 5), frameon=False)
    ax.set_xlim(t[0], t[-1])
    return fig


def error_figure(series, *, vertical_deg: float = 60.0):
    """The attitude error as one rotation angle (top: defined in every attitude), then the
    wrapped roll, pitch and heading errors inside the reported +-1 sigma and +-3 sigma bands.

    Roll and heading errors are not drawn in the near-vertical flight (hatched), where
    the evaluation does not count them; the rotation angle is the figure there.
    """
    fig, axes = _figure(4, height=1.9)
    s = _stride(len(series.time_s))
    t = series.time_s[s]
    ev = series.evaluated[s]
    ax = axes[0]
    _shade(ax, series)
    r = series.error["rotation"][s] * _DEG
    ax.plot(t, r, color="#d62728", lw=0.7, label="rotation angle")
    ax.set_ylabel("rotation (deg)")
    if ev.any() and np.isfinite(r[ev]).any():
        ax.set_ylim(0, 1.3 * max(float(np.nanpercentile(r[ev], 99.5)), 0.1))
    ax.grid(alpha=0.3)
    handles = ax.get_legend_handles_labels()[0] + _shade_handles(series, vertical_deg=vertical_deg)
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=7, ncol=len(handles),
              frameon=False)
    for ax, axis in zip(axes[1:], ("roll", "pitch", "heading")):
        e = series.error[axis][s] * _DEG
        sig = series.sigma[axis][s] * _DEG
        if axis != "pitch":
            e = _break_wraps(np.where(series.vertical[s], np.nan, e))
        _shade(ax, series, vertical=axis != "pitch")
        if np.isfinite(sig).any():
            ax.fill_between(t, -3 * sig, 3 * sig, color="#9ecae1", alpha=0.45, lw=0, label="±3σ")
            ax.fill_between(t, -sig, sig, color="#3182bd", alpha=0.45, lw=0, label="±1σ")
        ax.plot(t, e, color="k", lw=0.7, label=f"{axis} error")
        ax.set_ylabel(f"{axis} err (deg)")
        counted = ev & np.isfinite(e)
        lim = np.nanpercentile(np.abs(e[counted]), 99.5) if counted.any() else 1.0
        if np.isfinite(sig).any() and ev.any():
            lim = max(lim, np.nanpercentile(3 * sig[ev], 95))
        lim = float(lim) if np.isfinite(lim) and lim > 0 else 1.0
        ax.set_ylim(-1.3 * lim, 1.3 * lim)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(t[0], t[-1])
    return fig


def bias_figure(time_s, gyro_bias_b, mag_bias_b_nT, *, true_gyro_bias_b=None, true_time_s=None):
    """Gyro-bias (deg/s) and residual magnetic-bias (nT) estimates over time.

    ``true_gyro_bias_b`` (M, 3) is on ``true_time_s`` (M,) (the reference record's
    times; default ``time_s``, when the estimates have one row per record row).
    """
    fig, axes = _figure(2, height=2.4)
    s = _stride(len(time_s))
    t = np.asarray(time_s)[s]
    if true_gyro_bias_b is not None:
        t_true = np.asarray(time_s if true_time_s is None else true_time_s)
        s_true = _stride(len(t_true))
        t_true = t_true[s_true]
    colors = ("#1f77b4", "#2ca02c", "#d62728")
    for k, (c, name) in enumerate(zip(colors, "xyz")):
        axes[0].plot(t, np.asarray(gyro_bias_b)[s, k] * _DEG, color=c, lw=1.0, label=f"{name} estimate")
        if true_gyro_bias_b is not None:
            axes[0].plot(t_true, np.asarray(true_gyro_bias_b)[s_true, k] * _DEG, color=c, lw=1.0, ls="--",
                         label=f"{name} true")
        axes[1].plot(t, np.asarray(mag_bias_b_nT)[s, k], color=c, lw=1.0, label=name)
    axes[0].set_ylabel("gyro bias (deg/s)")
    axes[0].set_title("Gyro-bias estimates (states x4-x6)" + (", truth dashed" if true_gyro_bias_b is not None else ""), loc="left", fontsize=10)
    axes[1].set_ylabel("mag bias (nT)")
    axes[1].set_title("Residual magnetic-bias estimates (states x7-x9)", loc="left", fontsize=10)
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=6)
    return fig


def status_bins(status, n_bins: int):
    """Per time bin and group, the most frequent status other than ``no sample`` (else ``no sample``).

    Parameters
    ----------
    status : ndarray, shape (N, G) int
    n_bins : int

    Returns
    -------
    ndarray, shape (min(N, n_bins), G) int
    """
    st = np.asarray(status, dtype=int)
    n, g = st.shape
    n_bins = max(1, min(n, n_bins))
    edges = np.linspace(0, n, n_bins + 1).astype(int)
    codes = np.array(sorted(STATUS_NAMES))
    out = np.full((n_bins, g), 1, dtype=int)
    for k in range(g):
        onehot = st[:, k][:, None] == codes[None, :]
        counts = np.add.reduceat(onehot.astype(np.int64), edges[:-1], axis=0)
        counts[:, codes == 1] = 0  # "no sample" only when nothing else happened
        best = counts.argmax(axis=1)
        out[:, k] = np.where(counts.max(axis=1) > 0, codes[best], 1)
    return out


def label_spans(time_s, labels) -> list:
    """Spans ``(t_start, t_end, label)`` of equal non-empty labels in a per-frame label array.

    Used for injected faults (``meta["fault"]``) and alarm states on timelines.
    """
    t = np.asarray(time_s, dtype=float)
    lab = np.asarray(["" if v is None else str(v) for v in labels], dtype=object)
    spans = []
    if lab.size == 0:
        return spans
    change = np.flatnonzero(lab[1:] != lab[:-1]) + 1
    starts = np.r_[0, change]
    ends = np.r_[change, lab.size]
    for a, b in zip(starts, ends):
        if lab[a]:
            spans.append((float(t[a]), float(t[b - 1]), str(lab[a])))
    return spans


def _mark_events(axes, fault_spans, alarm_times):
    """Shade fault spans and draw alarm instants on every axis of a timeline."""
    for ax in axes:
        for k, (t0, t1, _) in enumerate(fault_spans):
            ax.axvspan(t0, t1, color="#d62728", alpha=0.12, lw=0, label="injected fault" if k == 0 else None)
        for k, ta in enumerate(alarm_times):
            ax.axvline(ta, color="#9467bd", lw=1.0, ls="--", label="monitor alarm" if k == 0 else None)


def status_figure(time_s, status, nis=None, groups=("mag", "pitch", "roll"), *, fault_spans=(), alarm_times=()):
    """Timeline of which measurement was used or why not, and the normalized innovations.

    Each column of the strip is one time bin showing its most frequent status other than
    *no sample* (a measurement slower than the frame is not "missing"). ``fault_spans``
    (from :func:`label_spans`) are shaded and ``alarm_times`` (s) drawn as dashed lines.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    nrows = 2 if nis is not None else 1
    fig, axes = _figure(nrows, height=1.9 if nis is None else 2.1)
    t = np.asarray(time_s, dtype=float)
    st = np.asarray(status)
    codes = sorted(STATUS_NAMES)
    cmap = ListedColormap([STATUS_COLORS[c] for c in codes])
    norm = BoundaryNorm(np.arange(len(codes) + 1) - 0.5, cmap.N)
    ax = axes[0]
    ax.imshow(
        status_bins(st, 1200).T,
        aspect="auto",
        interpolation="nearest",
        cmap=cmap,
        norm=norm,
        extent=(t[0], t[-1], len(groups) - 0.5, -0.5),
    )
    ax.set_yticks(range(len(groups)))
    ax.set_yticklabels(groups)
    present = [c for c in codes if np.any(st == c)]
    ax.legend(
        handles=[Patch(color=STATUS_COLORS[c], label=STATUS_NAMES[c]) for c in present],
        loc="upper center",
        bbox_to_anchor=(0.5, -0.25 if nis is None else -0.12),
        ncol=len(present) or 1,
        fontsize=8,
        frameon=False,
    )
    if nis is not None:
        ax2 = axes[1]
        nis = np.asarray(nis, dtype=float)
        for k, g in enumerate(groups):
            ok = np.flatnonzero(np.isfinite(nis[:, k]) & (nis[:, k] > 0))
            ok = ok[_stride(ok.size)]
            if ok.size:
                ax2.semilogy(t[ok], nis[ok, k], ".", ms=1.5, label=g)
        ax2.set_ylabel("normalized innovation²")
        ax2.set_xlabel("time (s)")
        ax2.set_xlim(t[0], t[-1])
        ax2.grid(alpha=0.3, which="both")
        if ax2.get_legend_handles_labels()[0]:
            ax2.legend(loc="upper right", fontsize=7, ncol=3, markerscale=6)
    else:
        ax.set_xlabel("time (s)")
    if len(fault_spans) or len(alarm_times):
        _mark_events(axes, fault_spans, alarm_times)
        axes[-1].legend(loc="upper left", fontsize=7, ncol=2) if nis is None else None
    return fig


def monitor_figure(res, *, fault_spans=()):
    """INS-minus-SAHRS differences against the monitor's thresholds.

    ``res`` is a :class:`sahrs.monitor.ins_monitor.InsMonitorResult`. An axis is drawn only
    where the monitor compares it (its threshold is in force): Euler roll and heading are
    not compared near vertical flight, where the attitude difference as one rotation
    angle (bottom panel) is compared instead; nothing is compared before the monitor
    starts (SAHRS aligning, start-up). Those stretches are shaded, and the threshold is
    drawn over the whole time axis (dotted where not in force). Alarms, injected faults
    and the INS declared failed are drawn only when there are any.
    """
    from matplotlib.patches import Patch

    from sahrs.evaluation.segments import runs

    fig, axes = _figure(4, height=1.55)
    t = np.asarray(res.time_s, dtype=float)
    sl = _stride(t.size)
    thr_any = np.zeros(t.size, bool)
    for name in ("roll", "pitch", "heading", "attitude"):
        thr_any |= np.isfinite(np.asarray(getattr(res, f"threshold_{name}"), dtype=float))
    euler_off = thr_any & ~np.isfinite(np.asarray(res.threshold_roll, dtype=float))
    failed = np.asarray(res.ins_failed, bool)
    for ax, name in zip(axes, ("roll", "pitch", "heading", "attitude")):
        d = np.degrees(np.abs(np.asarray(getattr(res, f"diff_{name}"), dtype=float)))
        thr = np.degrees(np.asarray(getattr(res, f"threshold_{name}"), dtype=float))
        on = np.isfinite(thr)
        label = "|INS − SAHRS| rotation angle" if name == "attitude" else f"|INS − SAHRS| {name}"
        ax.plot(t[sl], np.where(on, d, np.nan)[sl], lw=0.8, color="#1f77b4", label=label)
        held = hold_last(thr, leading="first")
        ax.plot(t[sl], np.where(on, thr, np.nan)[sl], lw=1.0, color="#ff7f0e", label="threshold")
        ax.plot(t[sl], np.where(on, np.nan, held)[sl], lw=0.8, color="#ff7f0e", ls=":")
        for a, b in runs(~thr_any):
            ax.axvspan(t[a], t[b - 1], color=SKIP_COLOR, alpha=0.6, lw=0, zorder=0)
        for a, b in runs(euler_off):
            ax.axvspan(t[a], t[b - 1], facecolor="none", edgecolor=VERTICAL_COLOR, hatch="////", lw=0,
                       alpha=0.6, zorder=0)
        for a, b in runs(failed):
            ax.axvspan(t[a], t[b - 1], color="0.4", alpha=0.25, lw=0)
        ax.set_ylabel("deg")
        # the threshold's usual level and the largest compared difference stay in view (a
        # threshold that opens far up for a moment is cut, not allowed to flatten the rest)
        thr_level = float(np.nanpercentile(held, 90)) if np.isfinite(held).any() else 1.0
        d_max = float(np.nanmax(d[on])) if on.any() and np.isfinite(d[on]).any() else 0.0
        top = min(max(1.3 * thr_level, 1.2 * d_max), 180.0)
        ax.set_ylim(0, top if top > 0 else 1.0)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=7, ncol=2)
    _mark_events(axes, fault_spans, [e.time_s for e in res.events])
    shading = []
    if (~thr_any).any():
        shading.append(Patch(color=SKIP_COLOR, alpha=0.6, label="not compared (SAHRS aligning, start-up, INS invalid)"))
    if euler_off.any():
        shading.append(Patch(facecolor="none", edgecolor=VERTICAL_COLOR, hatch="////",
                             label="near vertical: roll, heading not compared (rotation angle is)"))
    if failed.any():
        shading.append(Patch(color="0.4", alpha=0.25, label="INS declared failed"))
    if shading:
        axes[0].legend(handles=axes[0].get_legend_handles_labels()[0] + shading, loc="upper left", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(t[0], t[-1])
    return fig


_MANEUVER_NAMES = {
    "Cruise": "level",
    "Turn": "turn",
    "AltitudeChange": "climb/descent",
    "Setup": "",
    "HardTurn": "hard turn",
    "AileronRoll": "aileron roll",
    "Loop": "loop",
    "SplitS": "split-S",
    "HighAlphaPull": "high-α pull",
}


def maneuver_spans(meta) -> list:
    """The maneuver schedule of a simulated flight as ``(start_s, end_s, label, segment)``.

    From ``meta["trajectory"]["maneuvers"]`` (the JSBSim bench's plan as flown; also in a
    simulated record's ``.meta.json``). Set-ups between maneuvers carry an empty label.
    Empty for a record without a schedule (real flights, kinematic scenarios).
    """
    traj = (meta or {}).get("trajectory") or {}
    out = []
    for m in traj.get("maneuvers") or ():
        try:
            name = str(m["name"])
            out.append((float(m["start_s"]), float(m["end_s"]), _MANEUVER_NAMES.get(name, name),
                        str(m.get("segment", ""))))
        except (KeyError, TypeError, ValueError):
            continue
    return out


def profile_figure(record, series=None, *, maneuvers=(), reference_label: str = "reference"):
    """The flight profile: maneuver strip, altitude, airspeed, alpha, load factor, bank.

    Altitude, airspeed, alpha and load factor are the measured air data and load factor
    (what the estimator saw); bank is the reference roll. ``maneuvers`` from
    :func:`maneuver_spans` label the time axis (a strip on top, one box per maneuver,
    hard ones orange); without them the strip shows the calm/hard segments of ``series``.
    """
    from matplotlib.patches import Rectangle

    from sahrs.evaluation.segments import runs

    s_ = record.sensors
    t = np.asarray(s_.time_s, dtype=float)
    fig = _figure(1)[0]  # checks matplotlib
    fig.clear()
    fig.set_size_inches(10.0, 8.0)
    gs = fig.add_gridspec(6, 1, height_ratios=[0.55, 1, 1, 1, 1, 1])
    strip = fig.add_subplot(gs[0])
    axes = [fig.add_subplot(gs[k], sharex=strip) for k in range(1, 6)]
    sl = _stride(t.size)

    k_1s = max(1, int(round(1.0 / np.median(np.diff(t))))) if t.size > 2 else 1

    def hold(x):  # sensors slower than the frame (NaN rows in between); 1 s moving average
        x = np.asarray(x, dtype=float)
        ok = np.isfinite(x)
        if ok.sum() < 2:
            return x
        x = np.interp(t, t[ok], x[ok])
        if x.size > 3 * k_1s:
            pad = np.r_[np.full(k_1s, x[0]), x, np.full(k_1s, x[-1])]
            x = np.convolve(pad, np.ones(k_1s) / k_1s, mode="same")[k_1s:-k_1s]
        return x

    alt = hold(s_.baro_alt_m)
    tas = hold(s_.tas_m_s)
    alpha = np.degrees(hold(s_.alpha))
    nz = hold(np.asarray(s_.load_factor_b, dtype=float)[:, 2])
    if series is not None:
        t_b = series.time_s
        bank, _ = continuous_angles(series.reference["roll"], series.reference["roll"], low_deg=-180.0)
    else:
        t_b, bank = t, np.full(t.size, np.nan)
        ref = record.truth if record.truth is not None else record.ins
        if ref is not None:
            bank, _ = continuous_angles(ref.roll, ref.roll, low_deg=-180.0)
    sb = _stride(len(t_b))
    panels = ((alt, "altitude (m)", "#1f77b4"), (tas, "TAS (m/s)", "#2ca02c"), (alpha, "alpha (deg)", "#9467bd"),
              (nz, "load factor nz (g)", "#d62728"))
    for ax, (y, lab, c) in zip(axes[:4], panels):
        ax.plot(t[sl], y[sl], color=c, lw=1.0)
        ax.set_ylabel(lab, fontsize=8)
    axes[3].axhline(1.0, color="0.5", lw=0.6, ls=":")
    axes[4].plot(t_b[sb], bank[sb], color="k", lw=1.0)
    axes[4].set_ylabel(f"bank ({reference_label}, deg)", fontsize=8)
    if np.nanmax(np.abs(bank)) > 90 if np.isfinite(bank).any() else False:
        axes[4].set_yticks(range(-180, 181, 90))
    axes[4].set_xlabel("time (s)")
    strip.set_ylim(0, 1)
    strip.set_yticks([])
    strip.tick_params(labelbottom=False)
    for sp in ("left", "right", "top"):
        strip.spines[sp].set_visible(False)
    spans = list(maneuvers)
    if not spans and series is not None:
        spans = [(series.time_s[a], series.time_s[b - 1], seg, seg)
                 for seg in ("calm", "hard") for a, b in runs(series.segment == seg)]
    width = t[-1] - t[0] if t.size > 1 else 1.0
    for k, (a, b, lab, seg) in enumerate(spans):
        color = HARD_COLOR if seg == "hard" else "#c6dbef"
        if not lab:
            color = "#eeeeee"
        strip.add_patch(Rectangle((a, 0.0), b - a, 1.0, facecolor=color, edgecolor="white", lw=0.8))
        if lab:
            narrow = (b - a) < 0.06 * width
            strip.text(0.5 * (a + b), 0.5, lab, ha="center", va="center", fontsize=7,
                       rotation=90 if narrow else 0, clip_on=True)
        if seg == "hard" and lab:
            for ax in axes:
                ax.axvspan(a, b, color=HARD_COLOR, alpha=0.25, lw=0, zorder=0)
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax is not axes[-1]:
            ax.tick_params(labelbottom=False)
    strip.set_xlim(t[0], t[-1])
    return fig


def comparison_figure(results: dict):
    """One panel per filter: the rotation-angle error and the wrapped roll error over time.

    A common logarithmic scale from 0.1° to 180° so that errors two orders of magnitude
    apart stay readable side by side; hard maneuvering shaded. Roll is left out near
    vertical flight (as in the evaluation), the rotation angle is drawn everywhere.
    """
    n = len(results)
    fig, axes = _figure(n, height=1.35)
    first = next(iter(results.values())).series
    s = _stride(len(first.time_s))
    for ax, (label, res) in zip(axes, results.items()):
        ser = res.series
        t = ser.time_s[s]
        _shade(ax, ser)
        rot = np.clip(ser.error["rotation"][s] * _DEG, 0.05, 180.0)
        roll = np.abs(np.where(ser.vertical, np.nan, ser.error["roll"]))[s] * _DEG
        ax.semilogy(t, np.clip(roll, 0.05, 180.0), color="#1f77b4", lw=0.7, label="|roll error|")
        ax.semilogy(t, rot, color="#d62728", lw=0.8, label="rotation angle")
        ax.set_ylim(0.05, 200.0)
        ax.set_yticks([0.1, 1, 10, 100])
        ax.set_yticklabels(["0.1", "1", "10", "100"])
        ax.set_ylabel("deg", fontsize=8)
        ax.grid(alpha=0.3, which="major")
        ax.text(0.005, 0.9, label, transform=ax.transAxes, fontsize=9, fontweight="bold", va="top",
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1.5))
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(first.time_s[0], first.time_s[-1])
    return fig


def calibration_residual_figure(record, calibration, *, previous=None, field_n_nT=None):
    """The detector's residual against the reference field over the calibration flight.

    ``|reading - reference|`` (nT, log scale) in body axes, the reference being the field
    (IGRF, or ``field_n_nT``) rotated by the INS attitude: raw, with ``previous`` when
    given, and with ``calibration`` applied; below, the residual per body axis after
    calibration.
    """
    from sahrs.calibration.reference import ins_attitude, reference_field_n

    s_ = record.sensors
    C_bn, valid = ins_attitude(record.ins, len(s_))
    ref_b = np.einsum("nji,nj->ni", C_bn, reference_field_n(s_, field_n_nT))
    mag = np.asarray(s_.mag_b_nT, float)
    ok = np.all(np.isfinite(mag), axis=1) & valid
    t = np.asarray(s_.time_s, float)[ok]
    sl = _stride(t.size)
    fig, axes = _figure(2, height=2.4)
    raw = np.linalg.norm(mag[ok] - ref_b[ok], axis=1)
    res_after = calibration.apply(mag[ok]) - ref_b[ok]
    axes[0].semilogy(t[sl], raw[sl], lw=0.6, color="#d62728", label="raw reading")
    if previous is not None:
        prev = np.linalg.norm(previous.apply(mag[ok]) - ref_b[ok], axis=1)
        axes[0].semilogy(t[sl], prev[sl], lw=0.6, color="#ff7f0e", label="previous calibration")
    axes[0].semilogy(t[sl], np.linalg.norm(res_after, axis=1)[sl], lw=0.6, color="#1f77b4", label="calibrated")
    axes[0].set_ylabel("|reading − ref| (nT)")
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    for k, (c, name) in enumerate(zip(("#1f77b4", "#2ca02c", "#d62728"), "xyz")):
        axes[1].plot(t[sl], res_after[sl, k], lw=0.6, color=c, label=f"{name} after calibration")
    axes[1].set_ylabel("residual (nT)")
    axes[1].set_xlabel("time (s)")
    axes[1].legend(loc="upper right", fontsize=7, ncol=3)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    axes[-1].set_xlim(t[0], t[-1])
    return fig
