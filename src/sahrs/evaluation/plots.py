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


def _shade(ax, series):
    """Shade hard segments and the start-up that is not counted."""
    from sahrs.evaluation.segments import runs

    t = series.time_s
    for a, b in runs(series.segment == "hard"):
        ax.axvspan(t[a], t[b - 1], color=HARD_COLOR, alpha=0.35, lw=0, zorder=0)
    skip = ~series.evaluated
    for a, b in runs(skip):
        ax.axvspan(t[a], t[b - 1], color=SKIP_COLOR, alpha=0.5, lw=0, zorder=0)


def _break_wraps(y, period=360.0):
    """NaN where a wrapped angle jumps, so lines do not cross the plot."""
    y = np.asarray(y, dtype=float).copy()
    jumps = np.flatnonzero(np.abs(np.diff(y)) > period / 2)
    y[jumps + 1] = np.nan
    return y


def attitude_figure(series, axis: str, *, reference_label: str = "reference", figure_no: int | None = None):
    """Estimated angle against the reference over time (the paper's Figures 1-3)."""
    fig, (ax,) = _figure(1, height=2.8)
    s = _stride(len(series.time_s))
    t = series.time_s[s]
    ref = series.reference[axis][s] * _DEG
    est = series.estimate[axis][s] * _DEG
    if axis == "heading":
        ref, est = _break_wraps(np.mod(ref, 360.0)), _break_wraps(np.mod(est, 360.0))
    elif axis == "roll":
        ref, est = _break_wraps(ref), _break_wraps(est)
    _shade(ax, series)
    ax.plot(t, est, color="#1f77b4", lw=1.0, label="sahrs estimate")
    ax.plot(t, ref, color="k", lw=1.0, ls="--", label=reference_label)
    ax.set_ylabel(f"{axis} (deg)")
    ax.set_xlabel("time (s)")
    title = f"{axis.capitalize()} estimate ({reference_label} dashed)"
    ax.set_title(f"Figure {figure_no}. {title}" if figure_no else title, loc="left", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def error_figure(series):
    """Errors of roll, pitch, heading with the reported +-1 sigma and +-3 sigma bands, and the rotation angle."""
    fig, axes = _figure(4, height=2.0)
    s = _stride(len(series.time_s))
    t = series.time_s[s]
    for ax, axis in zip(axes[:3], ("roll", "pitch", "heading")):
        e = series.error[axis][s] * _DEG
        sig = series.sigma[axis][s] * _DEG
        if axis != "pitch":
            e = np.where(series.vertical[s], np.nan, e)
        _shade(ax, series)
        if np.isfinite(sig).any():
            ax.fill_between(t, -3 * sig, 3 * sig, color="#9ecae1", alpha=0.45, lw=0, label="±3σ")
            ax.fill_between(t, -sig, sig, color="#3182bd", alpha=0.45, lw=0, label="±1σ")
        ax.plot(t, e, color="k", lw=0.7, label="error")
        ax.set_ylabel(f"{axis} err (deg)")
        lim = np.nanpercentile(np.abs(e[series.evaluated[s]]), 99.5) if np.isfinite(e[series.evaluated[s]]).any() else 1.0
        if np.isfinite(sig).any():
            lim = max(lim, np.nanpercentile(3 * sig[series.evaluated[s]], 95) if series.evaluated[s].any() else lim)
        lim = float(lim) if np.isfinite(lim) and lim > 0 else 1.0
        ax.set_ylim(-1.3 * lim, 1.3 * lim)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax = axes[3]
    _shade(ax, series)
    ax.plot(t, series.error["rotation"][s] * _DEG, color="#d62728", lw=0.7)
    ax.set_ylabel("rotation (deg)")
    ax.set_xlabel("time (s)")
    ev = series.evaluated[s]
    r = series.error["rotation"][s] * _DEG
    if ev.any() and np.isfinite(r[ev]).any():
        ax.set_ylim(0, 1.3 * max(float(np.nanpercentile(r[ev], 99.5)), 0.1))
    ax.grid(alpha=0.3)
    axes[0].set_title(
        "Errors (estimate - reference) with reported ±1σ / ±3σ; shaded: hard segments (orange), start-up not counted (grey)",
        loc="left",
        fontsize=10,
    )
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
    ax.set_title("Measurements used or rejected (and why)", loc="left", fontsize=10)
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
    """INS-minus-SAHRS differences against the monitor's thresholds, with alarms and faults.

    ``res`` is a :class:`sahrs.monitor.ins_monitor.InsMonitorResult`; spans where the INS
    is declared failed (display reverted to the SAHRS) are shaded grey.
    """
    fig, axes = _figure(3, height=1.6)
    t = np.asarray(res.time_s, dtype=float)
    sl = _stride(t.size)
    for ax, name in zip(axes, ("roll", "pitch", "heading")):
        d = np.degrees(np.abs(np.asarray(getattr(res, f"diff_{name}"), dtype=float)))
        thr = np.degrees(np.asarray(getattr(res, f"threshold_{name}"), dtype=float))
        ax.plot(t[sl], d[sl], lw=0.8, color="#1f77b4", label=f"|INS - SAHRS| {name}")
        ax.plot(t[sl], thr[sl], lw=0.8, color="#ff7f0e", label="threshold")
        ax.set_ylabel("deg")
        ax.grid(alpha=0.3)
        for t0, t1, _ in label_spans(t, np.where(np.asarray(res.ins_failed, bool), "failed", "")):
            ax.axvspan(t0, t1, color="0.5", alpha=0.2, lw=0)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    _mark_events(axes, fault_spans, [e.time_s for e in res.events])
    axes[0].set_title("INS cross-monitoring: differences, thresholds, alarms (dashed), faults (red), "
                      "INS failed (grey)", loc="left", fontsize=10)
    axes[-1].set_xlabel("time (s)")
    return fig


def comparison_figure(results: dict, axes_names=("roll", "heading")):
    """Roll (and heading) of sahrs and each peer against the reference over time."""
    first = next(iter(results.values())).series
    fig, axes = _figure(len(axes_names), height=2.6)
    s = _stride(len(first.time_s))
    t = first.time_s[s]
    palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")
    for ax, axis in zip(axes, axes_names):
        _shade(ax, first)
        ref = first.reference[axis][s] * _DEG
        if axis == "heading":
            ref = _break_wraps(np.mod(ref, 360.0))
        ax.plot(t, ref, color="k", lw=1.2, ls="--", label="reference", zorder=5)
        for k, (label, res) in enumerate(results.items()):
            y = res.series.estimate[axis][s] * _DEG
            y = _break_wraps(np.mod(y, 360.0)) if axis == "heading" else _break_wraps(y)
            ax.plot(t, y, color=palette[k % len(palette)], lw=1.4 if label == "sahrs" else 0.8,
                    label=label, zorder=6 if label == "sahrs" else 4)
        ax.set_ylabel(f"{axis} (deg)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=len(results) + 1)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("sahrs and the peer filters against the reference (dashed)", loc="left", fontsize=10)
    return fig
