"""Fault injection for simulated flights, by configuration (start time, duration, size).

Faults are applied to a :class:`sahrs.data.FlightRecord` produced by the sensor models
(:func:`sahrs.bench.sensors.simulate_sensors` / :func:`sahrs.bench.simulate`): the
sensor and INS arrays are replaced by faulted copies, the truth is left as it was, and
the faults are recorded in ``meta``:

* ``meta["faults"]``: list of the faults as JSON-able dicts (``Fault.to_dict``);
* ``meta["fault"]``: (N,) object array, per frame the names of the active faults
  joined with ``+`` (``""`` when none), for timelines (the monitor writes it as the
  ``fault`` column of its output).

A configuration is a JSON list of objects (or ``{"faults": [...]}``), e.g.::

    [{"kind": "ins_step", "start_s": 300, "size": 3, "axis": "roll"},
     {"kind": "gyro_hardover", "start_s": 400, "channel": 2, "axis": "x", "size": 20},
     {"kind": "mag_stuck", "start_s": 500, "duration_s": 60}]

Kinds, with the meaning and unit of ``size`` (default in brackets):

=================  ==========================================================  ==============
kind               effect                                                      size
=================  ==========================================================  ==============
ins_freeze         INS attitude stuck at its value at ``start_s``               --
ins_drift          INS angle ``axis`` drifts linearly                           deg/min [1]
ins_step           INS angle ``axis`` steps                                     deg [3]
ins_invalid        INS validity flag 0                                          --
gyro_hardover      gyro ``channel`` axis ``axis`` (``x|y|z|all``) offset        deg/s [20]
gyro_drift         gyro ``channel`` axis ``axis`` ramps                         deg/s per s [0.5]
gyro_noise         gyro ``channel`` gets extra white noise (all axes)           deg/s 1-sigma [5]
mag_stuck          magnetic detector output stuck at its last sample            --
mag_spikes         spikes of ``size`` nT, random direction, ``rate_hz`` a second nT [10000]
mag_dropout        no magnetic samples                                          --
mag_disturbance    field offset along ``axis``: body ``x|y|z`` or NED ``n|e|d`` nT [3000]
pitot_blocked      airspeed frozen (size 0) or drifting from its last value     m/s per s [0]
alpha_stuck        angle-of-attack vane stuck at its last sample                --
airdata_dropout    no air data (tas, alpha, beta, altitude and its rate)        --
record_hole        rows removed from the record (``duration_s`` required)       --
clock_jump         ``time_s`` from ``start_s`` on shifted forward, no row lost  s [300]
=================  ==========================================================  ==============

The two record faults change the time axis and are applied after the others, in the
order given (a later fault's ``start_s`` is on the time axis the earlier ones left).
``meta["record_events"]`` lists what they did on the final time axis: ``{"kind",
"before_s", "after_s", "rows_removed"}`` (the last row before and the first row after
the discontinuity). The first row after each is labelled in ``meta["fault"]``.

``duration_s`` omitted (or null): the fault lasts to the end of the flight. Gyro faults
need a record with the three redundant channels (``SensorConfig`` option of the sensor
models); after them ``gyro_b`` is the plain average of the channels (what a consumer
that does not vote would see): run :func:`sahrs.monitor.vote_gyros` for the voted rate.
Random draws (spike times and directions, gyro noise) are seeded per fault.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from sahrs.data import FlightRecord
from sahrs.errors import InputError
from sahrs.rotation import dcm_from_euler, wrap_2pi, wrap_pi

__all__ = ["Fault", "FAULT_KINDS", "RECORD_KINDS", "apply_faults", "faults_from_json", "load_faults", "fault_labels"]

_DEG = np.pi / 180.0

FAULT_KINDS = {
    # kind: default size (None: size unused)
    "ins_freeze": None,
    "ins_drift": 1.0,
    "ins_step": 3.0,
    "ins_invalid": None,
    "gyro_hardover": 20.0,
    "gyro_drift": 0.5,
    "gyro_noise": 5.0,
    "mag_stuck": None,
    "mag_spikes": 10000.0,
    "mag_dropout": None,
    "mag_disturbance": 3000.0,
    "pitot_blocked": 0.0,
    "alpha_stuck": None,
    "airdata_dropout": None,
    "record_hole": None,
    "clock_jump": 300.0,
}
"""Fault kinds and their default ``size``."""

RECORD_KINDS = ("record_hole", "clock_jump")
"""Faults of the record's time axis (rows removed, time shifted), applied last."""

_AXES = {
    "ins": ("roll", "pitch", "heading"),
    "gyro": ("x", "y", "z", "all"),
    "mag_disturbance": ("x", "y", "z", "n", "e", "d"),
}


@dataclass(frozen=True)
class Fault:
    """One fault: see the module documentation for kinds and units.

    Attributes
    ----------
    kind : str
    start_s : float
        Start time on the record's time axis (s).
    duration_s : float or None
        None: to the end of the flight.
    size : float or None
        None: the kind's default (:data:`FAULT_KINDS`).
    axis : str or None
        INS angle (``roll|pitch|heading``, default ``roll``), gyro axis
        (``x|y|z|all``, default ``x``) or disturbance direction (default ``x``).
    channel : int
        Gyro channel, 1-based (1..3).
    rate_hz : float
        Spikes per second (``mag_spikes``).
    seed : int
        Seed of this fault's random draws.
    """

    kind: str
    start_s: float
    duration_s: float | None = None
    size: float | None = None
    axis: str | None = None
    channel: int = 1
    rate_hz: float = 2.0
    seed: int = 0

    def __post_init__(self):
        if self.kind not in FAULT_KINDS:
            raise InputError(f"unknown fault kind {self.kind!r} (known: {', '.join(FAULT_KINDS)})")
        if not np.isfinite(self.start_s):
            raise InputError(f"fault {self.kind}: start_s must be a finite number")
        if self.duration_s is not None and not self.duration_s > 0:
            raise InputError(f"fault {self.kind}: duration_s must be > 0 (or omitted), got {self.duration_s}")
        if self.size is not None and not np.isfinite(self.size):
            raise InputError(f"fault {self.kind}: size must be a finite number")
        group = "ins" if self.kind.startswith("ins_") else "gyro" if self.kind.startswith("gyro_") else self.kind
        if self.axis is not None and group in _AXES and self.axis not in _AXES[group]:
            raise InputError(f"fault {self.kind}: axis must be one of {', '.join(_AXES[group])}, got {self.axis!r}")
        if self.kind.startswith("gyro_") and self.channel not in (1, 2, 3):
            raise InputError(f"fault {self.kind}: channel must be 1, 2 or 3, got {self.channel}")
        if self.kind == "mag_spikes" and not self.rate_hz > 0:
            raise InputError("fault mag_spikes: rate_hz must be > 0")
        if self.kind == "record_hole" and self.duration_s is None:
            raise InputError("fault record_hole: duration_s (the length of the hole) is required")
        if self.kind == "clock_jump" and not self.magnitude > 0:
            raise InputError(f"fault clock_jump: size (the jump, s) must be > 0 (time only runs forward), got {self.size}")

    @property
    def magnitude(self) -> float:
        """``size`` or the kind's default."""
        d = FAULT_KINDS[self.kind]
        return float(self.size if self.size is not None else (d if d is not None else 0.0))

    @property
    def end_s(self) -> float:
        return np.inf if self.duration_s is None else self.start_s + self.duration_s

    def active(self, time_s) -> np.ndarray:
        t = np.asarray(time_s, dtype=float)
        return (t >= self.start_s) & (t < self.end_s)

    def label(self) -> str:
        if self.kind.startswith("gyro_"):
            return f"{self.kind}{self.channel}"
        return self.kind

    def to_dict(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items()
                if v is not None and not (k in ("channel", "rate_hz", "seed") and v == Fault.__dataclass_fields__[k].default)}

    @classmethod
    def from_dict(cls, d: dict, source: str = "fault") -> "Fault":
        """A fault from a JSON object; unknown keys, missing ``kind``/``start_s`` and wrong types refused."""
        from sahrs.io.jsonconfig import dataclass_from_dict

        if isinstance(d, dict) and "kind" in d:
            source = f"{source} {d['kind']}"
        return dataclass_from_dict(cls, d, source)


def faults_from_json(obj) -> tuple:
    """Faults from a parsed JSON value: a list of objects or ``{"faults": [...]}``."""
    if isinstance(obj, dict) and "faults" in obj:
        obj = obj["faults"]
    if isinstance(obj, dict):
        obj = [obj]
    if not isinstance(obj, list):
        raise InputError("fault configuration must be a list of fault objects")
    return tuple(Fault.from_dict(d) for d in obj)


def load_faults(path) -> tuple:
    """Read a fault configuration file (JSON)."""
    from sahrs.io.jsonconfig import read_json

    obj = read_json(path, "fault configuration")
    try:
        return faults_from_json(obj)
    except InputError as exc:
        raise InputError(f"fault configuration {path}: {exc}") from None


def fault_labels(time_s, faults) -> np.ndarray:
    """Per frame, the labels of the active faults joined with ``+`` ((N,) object array)."""
    t = np.asarray(time_s, dtype=float)
    out = np.full(t.shape[0], "", dtype=object)
    for f in faults:
        if f.kind in RECORD_KINDS:  # labelled on the row after the discontinuity (apply_faults)
            continue
        a = f.active(t)
        lab = f.label()
        out[a] = [(s + "+" + lab) if s else lab for s in out[a]]
    return out


def _hold_from(values, active, start_s, t):
    """Values held at the last sample at or before the fault start, where active."""
    v = values.copy()
    fin = np.isfinite(v).all(axis=1) if v.ndim == 2 else np.isfinite(v)
    before = np.flatnonzero(fin & (t <= start_s))
    if before.size == 0:
        after = np.flatnonzero(fin & active)
        if after.size == 0:
            return v
        held = values[after[0]]
    else:
        held = values[before[-1]]
    # keep the sensor's sampling pattern: only frames that carry a sample are held
    v[active & fin] = held
    return v


def apply_faults(record: FlightRecord, faults, seed: int = 0) -> FlightRecord:
    """Apply faults to a flight record; return a new record (inputs untouched).

    Parameters
    ----------
    record : FlightRecord
    faults : iterable of Fault (or of dicts, as in a configuration file)
    seed : int
        Added to each fault's own ``seed`` for its random draws.

    Returns
    -------
    FlightRecord
        Faulted sensors and INS, the same truth, ``meta["faults"]`` and ``meta["fault"]``.
    """
    faults = tuple(f if isinstance(f, Fault) else Fault.from_dict(f) for f in faults)
    s = record.sensors
    t = np.asarray(s.time_s, dtype=float)
    ins = record.ins
    sens = {
        "gyro_channels_b": None if s.gyro_channels_b is None else np.array(s.gyro_channels_b, dtype=float),
        "mag_b_nT": np.array(s.mag_b_nT, dtype=float),
        "tas_m_s": np.array(s.tas_m_s, dtype=float),
        "alpha": np.array(s.alpha, dtype=float),
        "beta": np.array(s.beta, dtype=float),
        "baro_alt_m": np.array(s.baro_alt_m, dtype=float),
        "baro_alt_rate_m_s": np.array(s.baro_alt_rate_m_s, dtype=float),
    }
    ins_att = None
    ins_valid = None
    if ins is not None:
        ins_att = np.column_stack([ins.roll, ins.pitch, ins.heading]).astype(float)
        ins_valid = np.array(ins.valid, dtype=bool)
    gyro_touched = False
    for f in faults:
        if f.kind in RECORD_KINDS:
            continue
        a = f.active(t)
        if not a.any():
            continue
        size = f.magnitude
        rng = np.random.default_rng([seed, f.seed, list(FAULT_KINDS).index(f.kind)])
        if f.kind.startswith("ins_"):
            if ins_att is None:
                raise InputError(f"fault {f.kind}: the record has no INS data")
            if f.kind == "ins_invalid":
                ins_valid[a] = False
                continue
            if f.kind == "ins_freeze":
                ins_att = _hold_from(ins_att, a, f.start_s, t)
                continue
            j = ("roll", "pitch", "heading").index(f.axis or "roll")
            if f.kind == "ins_step":
                ins_att[a, j] += size * _DEG
            else:  # drift, deg/min
                ins_att[a, j] += size * _DEG / 60.0 * (t[a] - f.start_s)
        elif f.kind.startswith("gyro_"):
            ch = sens["gyro_channels_b"]
            if ch is None:
                raise InputError(
                    f"fault {f.kind}: the record has no redundant gyro channels "
                    "(simulate with the three-channel gyro option)")
            c = f.channel - 1
            axes = [0, 1, 2] if (f.axis or "x") == "all" else ["xyz".index(f.axis or "x")]
            if f.kind == "gyro_hardover":
                for ax in axes:
                    ch[a, c, ax] += size * _DEG
            elif f.kind == "gyro_drift":
                for ax in axes:
                    ch[a, c, ax] += size * _DEG * (t[a] - f.start_s)
            else:
                ch[a, c, :] += size * _DEG * rng.standard_normal((int(a.sum()), 3))
            gyro_touched = True
        elif f.kind == "mag_stuck":
            sens["mag_b_nT"] = _hold_from(sens["mag_b_nT"], a, f.start_s, t)
        elif f.kind == "mag_dropout":
            sens["mag_b_nT"][a] = np.nan
        elif f.kind == "mag_spikes":
            m = sens["mag_b_nT"]
            rows = np.flatnonzero(a & np.isfinite(m).all(axis=1))
            if rows.size:
                dt = np.diff(t[rows], prepend=t[rows[0]] - (t[1] - t[0] if t.size > 1 else 1.0))
                hit = rows[rng.random(rows.size) < np.clip(f.rate_hz * dt, 0, 1)]
                d = rng.standard_normal((hit.size, 3))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                m[hit] += size * d
        elif f.kind == "mag_disturbance":
            axis = f.axis or "x"
            m = sens["mag_b_nT"]
            if axis in "xyz":
                v = np.zeros(3)
                v["xyz".index(axis)] = size
                m[a] += v
            else:
                if record.truth is None:
                    raise InputError("fault mag_disturbance along a NED axis needs the truth attitude")
                tr = record.truth
                C_bn = dcm_from_euler(tr.roll[a], tr.pitch[a], tr.heading[a])
                v_n = np.zeros(3)
                v_n["ned".index(axis)] = size
                m[a] += np.einsum("nji,j->ni", C_bn, v_n)  # C_nb @ v_n
        elif f.kind == "pitot_blocked":
            v = _hold_from(sens["tas_m_s"], a, f.start_s, t)
            fin = a & np.isfinite(v)
            v[fin] = np.maximum(v[fin] + size * (t[fin] - f.start_s), 0.0)  # a blocked pitot reads >= 0
            sens["tas_m_s"] = v
        elif f.kind == "alpha_stuck":
            sens["alpha"] = _hold_from(sens["alpha"], a, f.start_s, t)
        elif f.kind == "airdata_dropout":
            for k in ("tas_m_s", "alpha", "beta", "baro_alt_m", "baro_alt_rate_m_s"):
                sens[k][a] = np.nan
    new_s = dataclasses.replace(s, **{k: v for k, v in sens.items() if v is not None})
    if gyro_touched:
        new_s = dataclasses.replace(new_s, gyro_b=np.nanmean(sens["gyro_channels_b"], axis=1))
    new_ins = ins
    if ins is not None:
        new_ins = dataclasses.replace(
            ins, roll=wrap_pi(ins_att[:, 0]), pitch=np.clip(ins_att[:, 1], -np.pi / 2, np.pi / 2),
            heading=wrap_2pi(ins_att[:, 2]) if np.nanmin(ins.heading, initial=0) >= 0 else wrap_pi(ins_att[:, 2]),
            valid=ins_valid)
    meta = dict(record.meta)
    meta["faults"] = list(meta.get("faults", [])) + [f.to_dict() for f in faults]
    labels = fault_labels(t, faults)
    if "fault" in meta and meta["fault"] is not None:
        old = np.asarray(meta["fault"], dtype=object)
        labels = np.array([(o + "+" + n) if (o and n) else (o or n) for o, n in zip(old, labels)], dtype=object)
    meta["fault"] = labels
    out = FlightRecord(sensors=new_s, ins=new_ins, truth=record.truth, meta=meta)
    record_faults = [f for f in faults if f.kind in RECORD_KINDS]
    return _apply_record_faults(out, record_faults) if record_faults else out


def _take_rows(obj, keep):
    """A copy of a data class with every per-row array cut to the rows ``keep``."""
    if obj is None:
        return None
    n = keep.shape[0]
    return dataclasses.replace(obj, **{
        f.name: np.asarray(getattr(obj, f.name))[keep]
        for f in dataclasses.fields(obj)
        if isinstance(getattr(obj, f.name), np.ndarray) and getattr(obj, f.name).shape[:1] == (n,)
    })


def _apply_record_faults(record: FlightRecord, faults) -> FlightRecord:
    """Holes and clock jumps (module docstring), in order, on the time axis left by the previous."""
    meta = dict(record.meta)
    labels = np.asarray(meta["fault"], dtype=object).copy()
    sensors, ins, truth = record.sensors, record.ins, record.truth
    events = list(meta.get("record_events", []))
    for f in faults:
        t = np.asarray(sensors.time_s, dtype=float)
        if f.kind == "record_hole":
            keep = ~f.active(t)
            removed = int((~keep).sum())
            if removed == 0:
                continue
            first_out = int(np.argmax(~keep))
            after = first_out + removed  # the hole is contiguous: t is increasing
            if first_out == 0 or after >= t.shape[0]:
                raise InputError(
                    f"fault record_hole {f.start_s:g}-{f.end_s:g} s: the hole must lie inside the record "
                    f"({t[0]:.1f}-{t[-1]:.1f} s) with rows on both sides")
            events.append({"kind": "record_hole", "before_s": float(t[first_out - 1]), "after_s": float(t[after]),
                           "rows_removed": removed})
            labels[after] = (labels[after] + "+" if labels[after] else "") + f.label()
            sensors, ins, truth, labels = (_take_rows(sensors, keep), _take_rows(ins, keep), _take_rows(truth, keep),
                                           labels[keep])
        else:  # clock_jump
            jumped = t >= f.start_s
            if not jumped.any() or jumped.all():
                raise InputError(f"fault clock_jump at {f.start_s:g} s: outside the record ({t[0]:.1f}-{t[-1]:.1f} s)")
            k = int(np.argmax(jumped))
            size = f.magnitude
            new_t = t + np.where(jumped, size, 0.0)
            for e in events:
                for key in ("before_s", "after_s"):
                    if e[key] >= f.start_s:
                        e[key] += size
            events.append({"kind": "clock_jump", "before_s": float(new_t[k - 1]), "after_s": float(new_t[k]),
                           "rows_removed": 0})
            labels[k] = (labels[k] + "+" if labels[k] else "") + f.label()
            sensors = dataclasses.replace(sensors, time_s=new_t)
    meta["fault"] = labels
    meta["record_events"] = events
    return FlightRecord(sensors=sensors, ins=ins, truth=truth, meta=meta)
