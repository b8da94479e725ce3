"""Sensor error models (paper §2): turn a truth :class:`Trajectory` into a flight record.

Each sensor of the paper has a typed, documented error model with seeded draws:

* flight-control **rate gyros** (:class:`GyroConfig`): inertial body rate times
  ``(I + scale + misalignment)`` plus a turn-on bias drawn per flight (~1 deg/s per
  axis), a slow Gauss-Markov drift and white noise; optionally three redundant
  channels with independent errors, voted by the per-axis mid-value;
* the strap-down **magnetic detector** (:class:`MagConfig`): true field = IGRF + crustal
  anomaly (:mod:`sahrs.bench.anomaly`) rotated into body axes; raw reading
  ``(I + D) b_true + b_hard + noise`` with the hard-iron bias ``b_hard`` and the
  soft-iron/scale/misalignment matrix ``D`` of the aircraft installation;
* **air data** (:class:`AirDataConfig`): true airspeed, alpha, beta, barometric altitude
  and its rate with bias, noise and first-order lag;
* **load factor** (:class:`LoadFactorConfig`): bias and noise;
* the **INS** attitude (:class:`InsConfig`): small noise and bias, validity flag with
  optional dropouts;
* the coarse **position** for the geomagnetic model (:class:`PositionConfig`): an offset
  drawn per flight, updated at a slow rate and held in between.

Sample rates are per sensor; a sensor slower than the frame gives NaN between its
samples (not the gyros: they define the frame). By default a sensor's samples fall on
frame instants; with ``SensorConfig.own_clock`` each sensor samples the truth at its own
instants (``t0 + phase + k / rate``, the phase drawn per flight) and each frame carries
the latest sample taken since the previous frame, as a bus delivers it: up to one frame
old, and above the frame rate the samples in between are dropped.

Each error that is drawn per flight (gyro bias, scale and misalignment, air-data
biases) can instead be given as a fixed value (``GyroConfig.bias_deg_s`` ...): the
sensor family of :mod:`sahrs.bench.family` draws them from its own ranges. The defaults and the presets
(``sahrs/bench/presets/*.json``: ``default``, ``uncalibrated``, ``ideal``) are
explained with their physical reasoning in ``docs/flight-record.md``.

Seeds: every draw comes from ``numpy.random.default_rng(SeedSequence([seed, stream]))``
with one fixed stream per sensor, so that changing one sensor's settings does not
change the others' errors. ``MagConfig.unit_seed`` (if set) draws the detector's
installation errors from that seed instead: the same aircraft on several flights, as
the calibration workflow (calibrate on one flight, use on the next) needs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from sahrs import G0
from sahrs.bench.anomaly import AnomalyConfig, CrustalAnomaly
from sahrs.bench.trajectory import Trajectory
from sahrs.data import FlightRecord, InsData, SensorData, TruthData
from sahrs.errors import InputError
from sahrs.rotation import dcm_from_euler, wrap_pi
from sahrs.validation import check_setting

__all__ = [
    "GyroConfig",
    "MagConfig",
    "AnomalyConfig",
    "AirDataConfig",
    "LoadFactorConfig",
    "InsConfig",
    "PositionConfig",
    "SensorConfig",
    "PRESETS",
    "PRESET_DIR",
    "load_sensor_config",
    "sensor_config_from_dict",
    "sensor_config_to_dict",
    "simulate_sensors",
    "detector_errors",
    "true_calibration_params",
]

_DEG = math.pi / 180.0
PRESET_DIR = Path(__file__).with_name("presets")
PRESETS = ("default", "uncalibrated", "triplex", "ideal")
"""Preset names (files ``<name>.json`` in :data:`PRESET_DIR`)."""

# Seed streams, one per sensor (never renumber: flights must stay reproducible).
_STREAM = {"gyro": 1, "mag": 2, "anomaly": 3, "air": 4, "load": 5, "ins": 6, "position": 7, "clock": 8,
           "rrw": 9, "motor": 10, "unit": 102}


def _nonneg(obj, *names):
    """Each named field None, or finite and >= 0 (:func:`sahrs.validation.check_setting`)."""
    for name in names:
        value = getattr(obj, name)
        if value is not None:
            check_setting(f"{type(obj).__name__}.{name}", value, ">=0", error=ValueError)


def _fixed(obj, name, size):
    """A fixed-value field: None, or ``size`` finite numbers (stored as a tuple)."""
    value = getattr(obj, name)
    if value is None:
        return
    try:
        vals = tuple(float(v) for v in value)
    except TypeError:
        raise ValueError(f"{type(obj).__name__}.{name} must be a list of {size} numbers or null, got {value!r}") from None
    if len(vals) != size or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{type(obj).__name__}.{name} must be {size} finite numbers or null, got {value!r}")
    object.__setattr__(obj, name, vals)


def _finite_or_none(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number or null, got {value}")


def _rate(obj, name="rate_hz"):
    value = getattr(obj, name)
    if value is not None and not value > 0:
        raise ValueError(f"{type(obj).__name__}.{name} must be > 0 (or null for every frame), got {value}")


@dataclass(frozen=True)
class GyroConfig:
    """Flight-control rate gyros (EFCS), at the frame rate.

    Attributes
    ----------
    bias_sigma_deg_s : float
        Turn-on bias per axis, drawn N(0, sigma) per flight (deg/s).
    drift_sigma_deg_s : float
        Steady-state sigma of the slow drift (first-order Gauss-Markov), deg/s.
    drift_tau_s : float
        Correlation time of the drift (s).
    scale_sigma : float
        Scale-factor error per axis, N(0, sigma) (dimensionless; 0.01 = 1 %).
    misalign_sigma_deg : float
        Axis misalignment (off-diagonal terms), N(0, sigma) in deg.
    noise_deg_s : float
        White noise of each (interval-averaged) frame sample, deg/s.
    channels : int
        1, or 3 redundant channels with independent errors (voted by mid-value).
    range_deg_s : float or None
        Saturation of the output (None: none).
    random_walk_deg_s_sqrt_s : float
        Rate random walk of the bias (deg/s per sqrt(s)): a Wiener process starting at 0,
        on top of the Gauss-Markov drift (0: none).
    bias_deg_s : 3 floats or None
        Fixed turn-on bias per axis (deg/s) instead of the N(0, sigma) draw.
    scale : 3 floats or None
        Fixed scale-factor error per axis (0.01 = 1 %) instead of the draw.
    misalign_deg : 6 floats or None
        Fixed off-diagonal terms (deg, order (0,1), (0,2), (1,2), (1,0), (2,0), (2,1)).
    The fixed values need one channel (three channels with one error would not be
    independent).
    """

    bias_sigma_deg_s: float = 1.0
    drift_sigma_deg_s: float = 0.05
    drift_tau_s: float = 300.0
    scale_sigma: float = 0.01
    misalign_sigma_deg: float = 0.1
    noise_deg_s: float = 0.05
    channels: int = 1
    range_deg_s: float | None = None
    random_walk_deg_s_sqrt_s: float = 0.0
    bias_deg_s: tuple | None = None
    scale: tuple | None = None
    misalign_deg: tuple | None = None

    def __post_init__(self):
        _nonneg(self, "bias_sigma_deg_s", "drift_sigma_deg_s", "scale_sigma", "misalign_sigma_deg", "noise_deg_s",
                "random_walk_deg_s_sqrt_s")
        _fixed(self, "bias_deg_s", 3)
        _fixed(self, "scale", 3)
        _fixed(self, "misalign_deg", 6)
        if self.channels != 1 and (self.bias_deg_s, self.scale, self.misalign_deg) != (None, None, None):
            raise ValueError("GyroConfig: fixed bias_deg_s / scale / misalign_deg need channels = 1")
        if not self.drift_tau_s > 0:
            raise ValueError("GyroConfig.drift_tau_s must be > 0")
        if self.channels not in (1, 3):
            raise ValueError(f"GyroConfig.channels must be 1 or 3, got {self.channels}")
        if self.range_deg_s is not None and not self.range_deg_s > 0:
            raise ValueError("GyroConfig.range_deg_s must be > 0 or null")


@dataclass(frozen=True)
class MagConfig:
    """Strap-down magnetic detector (SMDU) in its aircraft installation.

    raw = (I + D) b_true + b_hard + noise, with ``D = diag(scale) + misalignment``.

    Attributes
    ----------
    rate_hz : float or None
        Sample rate (None: every frame); NaN rows in between.
    hard_iron_sigma_nT : float
        Hard-iron bias per axis, N(0, sigma) (nT).
    scale_max : float
        Scale error per axis, uniform in [-scale_max, scale_max].
    misalign_max_deg : float
        Each of the six off-diagonal terms of D (soft iron, axis misalignment),
        uniform in [-max, max] degrees (as a small angle, rad).
    noise_nT : float
        White noise per sample and axis (nT).
    unit_seed : int or None
        Seed of the installation errors (b_hard, D); None: drawn from the flight seed.
    motor_current_a : float
        Mean motor (battery) current, A; 0: no motor (the default). The current follows the
        specific-energy rate the motor must supply, ``I = I_mean (1 + (hdot + V dV/dt / g0)
        / 5 m/s)`` clipped to [0, 3 I_mean], times a seeded Gauss-Markov throttle activity
        (20 % rms, 20 s), logged at ``motor_rate_hz`` (held between samples, as a battery
        monitor logs it) in ``meta["motor"]`` and the flight record's ``motor_current_a``.
    motor_k_nT_per_a : 3 floats
        Interference that follows it, nT per A in body axes, added to the reading as
        ``k (I - I_mean)`` (the mean part is hard iron): ArduPilot's COMPASS_MOT model.
    motor_rate_hz : float
        Sample rate of the logged current.
    """

    rate_hz: float | None = 10.0
    hard_iron_sigma_nT: float = 50.0
    scale_max: float = 0.003
    misalign_max_deg: float = 0.2
    noise_nT: float = 30.0
    unit_seed: int | None = None
    motor_current_a: float = 0.0
    motor_k_nT_per_a: tuple = (0.0, 0.0, 0.0)
    motor_rate_hz: float = 10.0

    def __post_init__(self):
        _rate(self)
        _rate(self, "motor_rate_hz")
        _nonneg(self, "hard_iron_sigma_nT", "scale_max", "misalign_max_deg", "noise_nT", "motor_current_a")
        _fixed(self, "motor_k_nT_per_a", 3)
        if self.motor_k_nT_per_a is None:
            object.__setattr__(self, "motor_k_nT_per_a", (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class AirDataConfig:
    """Air data computer: true airspeed, alpha/beta vanes, barometric altitude and rate.

    Biases are drawn N(0, sigma) per flight (or fixed: ``tas_bias_m_s``,
    ``alpha_bias_deg``, ``beta_bias_deg``, ``baro_alt_bias_m``, null: drawn); noise is
    white per sample; each output passes a first-order lag (time constant ``*_lag_s``,
    0: none) before sampling. ``tas_scale`` is the pitot's scale error (0.02 = the
    airspeed reads 2 % high).
    """

    rate_hz: float | None = 15.0
    tas_bias_sigma_m_s: float = 1.0
    tas_noise_m_s: float = 0.5
    tas_lag_s: float = 0.1
    alpha_bias_sigma_deg: float = 0.3
    alpha_noise_deg: float = 0.1
    beta_bias_sigma_deg: float = 0.3
    beta_noise_deg: float = 0.1
    vane_lag_s: float = 0.05
    baro_alt_bias_sigma_m: float = 30.0
    baro_alt_noise_m: float = 1.0
    baro_alt_lag_s: float = 0.2
    baro_rate_noise_m_s: float = 0.3
    baro_rate_lag_s: float = 0.5
    baro_rate: bool = True
    tas_scale: float = 0.0
    tas_bias_m_s: float | None = None
    alpha_bias_deg: float | None = None
    beta_bias_deg: float | None = None
    baro_alt_bias_m: float | None = None

    _SIGNED = ("tas_scale", "tas_bias_m_s", "alpha_bias_deg", "beta_bias_deg", "baro_alt_bias_m")

    def __post_init__(self):
        _rate(self)
        _nonneg(self, *[f.name for f in dataclasses.fields(self) if f.name not in ("rate_hz", "baro_rate") + self._SIGNED])
        _finite_or_none(self, *self._SIGNED)
        if not -0.5 < self.tas_scale < 0.5:
            raise ValueError(f"AirDataConfig.tas_scale must be in (-0.5, 0.5), got {self.tas_scale}")


@dataclass(frozen=True)
class LoadFactorConfig:
    """Load factor (EFCS accelerometers), in g: bias drawn per flight, white noise."""

    rate_hz: float | None = None
    bias_sigma_g: float = 0.005
    noise_g: float = 0.005

    def __post_init__(self):
        _rate(self)
        _nonneg(self, "bias_sigma_g", "noise_g")


@dataclass(frozen=True)
class InsConfig:
    """INS attitude (for calibration and monitoring only).

    Attributes
    ----------
    bias_sigma_deg, heading_bias_sigma_deg : float
        Constant attitude error per flight (roll/pitch, heading), N(0, sigma).
    noise_deg, heading_noise_deg : float
        White noise per sample.
    dropouts : int
        Number of invalid intervals (``ins_valid = 0``, attitude NaN) placed at random.
    dropout_s : float
        Length of each dropout (s).
    """

    rate_hz: float | None = None
    bias_sigma_deg: float = 0.02
    heading_bias_sigma_deg: float = 0.05
    noise_deg: float = 0.01
    heading_noise_deg: float = 0.02
    dropouts: int = 0
    dropout_s: float = 10.0

    def __post_init__(self):
        _rate(self)
        _nonneg(self, "bias_sigma_deg", "heading_bias_sigma_deg", "noise_deg", "heading_noise_deg", "dropout_s")
        if self.dropouts < 0:
            raise ValueError("InsConfig.dropouts must be >= 0")


@dataclass(frozen=True)
class PositionConfig:
    """Coarse position for the geomagnetic model (independent of the INS).

    A horizontal offset drawn per flight (N(0, sigma) per axis, m), updated at
    ``rate_hz`` and held between updates (position is a state, not a sensor sample).
    """

    rate_hz: float = 1.0
    error_sigma_m: float = 200.0

    def __post_init__(self):
        _rate(self)
        _nonneg(self, "error_sigma_m")


@dataclass(frozen=True)
class SensorConfig:
    """All sensor error models of one simulated aircraft.

    ``own_clock``: the magnetic detector, the air data and the load factor sample the
    truth at their own instants (``t0 + phase + k / rate_hz``, phase uniform in one
    sample period, drawn per flight and sensor) instead of at frame instants; each frame
    carries the latest sample since the previous frame (module docstring).
    """

    name: str = "custom"
    description: str = ""
    gyro: GyroConfig = field(default_factory=GyroConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    anomaly: AnomalyConfig = field(default_factory=AnomalyConfig)
    air: AirDataConfig = field(default_factory=AirDataConfig)
    load_factor: LoadFactorConfig = field(default_factory=LoadFactorConfig)
    ins: InsConfig = field(default_factory=InsConfig)
    position: PositionConfig = field(default_factory=PositionConfig)
    own_clock: bool = False

    @classmethod
    def preset(cls, name: str) -> "SensorConfig":
        """A preset by name (see :data:`PRESETS`)."""
        if name not in PRESETS:
            raise InputError(f"unknown sensor preset {name!r}; choose from {', '.join(PRESETS)} or give a JSON file")
        return load_sensor_config(PRESET_DIR / f"{name}.json")


def sensor_config_from_dict(data: dict, source: str = "sensor config", base: SensorConfig | None = None) -> SensorConfig:
    """Build a :class:`SensorConfig` from a JSON-like dict, checking every key.

    Keys not given keep the value of ``base`` (or of the preset named by a ``"base"``
    key, or the dataclass defaults). Unknown keys, wrong types and values out of range
    raise :class:`InputError` naming the key (:func:`sahrs.io.jsonconfig.dataclass_from_dict`).
    """
    from sahrs.io.jsonconfig import dataclass_from_dict

    if not isinstance(data, dict):
        raise InputError(f"{source}: must be a JSON object")
    data = dict(data)
    if "base" in data:
        base_name = data.pop("base")
        if base_name not in PRESETS:
            raise InputError(f"{source}: 'base': unknown preset {base_name!r}; choose from {', '.join(PRESETS)}")
        base = SensorConfig.preset(base_name)
    return dataclass_from_dict(SensorConfig, data, source, base=base if base is not None else SensorConfig())


def sensor_config_to_dict(config: SensorConfig) -> dict:
    """JSON-able dict of a configuration (the format of the preset files)."""
    return dataclasses.asdict(config)


def load_sensor_config(spec) -> SensorConfig:
    """A preset name (``"default"``, ``"uncalibrated"``, ``"ideal"``), a JSON file, or a
    :class:`SensorConfig` (returned as is)."""
    if isinstance(spec, SensorConfig):
        return spec
    spec = str(spec)
    if spec in PRESETS and not Path(spec).exists():
        path = PRESET_DIR / f"{spec}.json"
    else:
        path = Path(spec)
        if not path.suffix == ".json" and not path.exists():
            raise InputError(f"unknown sensor preset {spec!r}; choose from {', '.join(PRESETS)} or give a JSON file")
    from sahrs.io.jsonconfig import read_json

    return sensor_config_from_dict(read_json(path, "sensor config"), source=f"sensor config {path}")


# --------------------------------------------------------------------------- models


@numba.njit(cache=True)
def _ar1(x, a, y0):
    """y[k] = a y[k-1] + (1 - a) x[k], y[-1] = y0 (first-order lag), along axis 0."""
    y = np.empty_like(x)
    prev = y0
    for k in range(x.shape[0]):
        prev = a * prev + (1.0 - a) * x[k]
        y[k] = prev
    return y


def _lag(x: np.ndarray, tau_s: float, dt: float) -> np.ndarray:
    """First-order lag (exact discretisation for a held input), started in steady state."""
    if tau_s <= 0:
        return x.copy()
    a = math.exp(-dt / tau_s)
    if x.ndim == 1:
        return _ar1(np.ascontiguousarray(x, dtype=float), a, float(x[0]))
    return np.column_stack([_ar1(np.ascontiguousarray(x[:, j], dtype=float), a, float(x[0, j])) for j in range(x.shape[1])])


def _gauss_markov(rng, n: int, sigma: float, tau_s: float, dt: float, dims: int = 3) -> np.ndarray:
    """First-order Gauss-Markov process, stationary from the start, shape (n, dims)."""
    if sigma == 0 or n == 0:
        return np.zeros((n, dims))
    a = math.exp(-dt / tau_s)
    w = rng.standard_normal((n, dims)) * sigma * math.sqrt(1.0 - a * a)
    out = np.empty((n, dims))
    x0 = rng.standard_normal(dims) * sigma
    for j in range(dims):
        # x[k] = a x[k-1] + w[k]  ==  the lag kernel on w / (1 - a)
        out[:, j] = _ar1(w[:, j] / (1.0 - a), a, x0[j])
    return out


def _sample_mask(time_s: np.ndarray, rate_hz: float | None) -> np.ndarray:
    """Frames at which a sensor running at ``rate_hz`` delivers a new sample."""
    if rate_hz is None:
        return np.ones(time_s.shape[0], dtype=bool)
    k = np.floor((time_s - time_s[0]) * rate_hz + 1e-6)
    mask = np.empty(time_s.shape[0], dtype=bool)
    mask[0] = True
    mask[1:] = k[1:] != k[:-1]
    return mask


def _own_clock(time_s: np.ndarray, rate_hz: float, phase_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A sensor on its own clock: (frames, instants) of the samples the frames carry.

    The sensor samples at ``t0 + phase_s + k / rate_hz``; each frame carries the latest
    sample taken in ``(t[j-1], t[j]]`` (frame 0: at ``t0`` only). Above the frame rate the
    earlier samples of a frame interval are dropped.
    """
    t0, t1 = float(time_s[0]), float(time_s[-1])
    k = np.arange(int(math.floor((t1 - t0 - phase_s) * rate_hz + 1e-9)) + 1)
    instants = t0 + phase_s + k / rate_hz
    instants = instants[instants <= t1]
    frames = np.searchsorted(time_s, instants - 1e-9, side="left")
    last = np.r_[frames[1:] != frames[:-1], True] if frames.size else np.zeros(0, dtype=bool)
    return frames[last], instants[last]


def _small_matrix(diag: np.ndarray, off: np.ndarray) -> np.ndarray:
    """3x3 matrix with ``diag`` on the diagonal and the six ``off`` terms elsewhere
    (order (0,1), (0,2), (1,2), (1,0), (2,0), (2,1) as the paper's x7..x12)."""
    D = np.diag(np.asarray(diag, dtype=float))
    for value, (i, j) in zip(off, ((0, 1), (0, 2), (1, 2), (1, 0), (2, 0), (2, 1))):
        D[i, j] = value
    return D


def detector_errors(config: MagConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The installation errors (hard-iron bias (3,) nT, D (3, 3)) a flight's detector has."""
    base = config.unit_seed if config.unit_seed is not None else seed
    stream = _STREAM["unit"] if config.unit_seed is not None else _STREAM["mag"]
    rng = np.random.default_rng(np.random.SeedSequence([int(base), stream, 1]))
    bias = rng.standard_normal(3) * config.hard_iron_sigma_nT
    scale = rng.uniform(-1.0, 1.0, 3) * config.scale_max
    off = rng.uniform(-1.0, 1.0, 6) * config.misalign_max_deg * _DEG
    return bias, _small_matrix(scale, off)


def true_calibration_params(bias_nT, D) -> np.ndarray:
    """The paper's x1..x12 (§5) that undo ``raw = (I + D) true + bias`` exactly.

    ``b_m = b_r - x_b - M b_r = true`` needs ``M = I - (I + D)^-1`` and
    ``x_b = (I + D)^-1 bias``.
    """
    from sahrs.calibration.model import params_from_matrix

    inv = np.linalg.inv(np.eye(3) + np.asarray(D, dtype=float))
    return params_from_matrix(inv @ np.asarray(bias_nT, dtype=float), np.eye(3) - inv)


def _rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), _STREAM[name]]))


def simulate_sensors(
    traj: Trajectory,
    config: SensorConfig | str = "default",
    seed: int = 0,
    *,
    date="2026-06-01",
) -> FlightRecord:
    """Sensor readings, INS and truth for a trajectory.

    Parameters
    ----------
    traj : Trajectory
        Truth at the frame rate (:mod:`sahrs.bench.jsbsim_flight` or
        :mod:`sahrs.bench.kinematic`).
    config : SensorConfig or str
        Error models, or a preset name / JSON file (:func:`load_sensor_config`).
    seed : int
        Seeds every draw (one stream per sensor).
    date : str 'YYYY-MM-DD' or datetime.date
        Flight date for the geomagnetic model (IGRF).

    Returns
    -------
    FlightRecord
        ``sensors`` (what the estimator may read), ``ins``, ``truth`` (attitude, segment,
        true field in body axes, true gyro bias) and ``meta`` (the trajectory's meta,
        the sensor configuration, the drawn errors, and the ``true_calibration``
        x1..x12 of the detector).
    """
    from sahrs.igrf import decimal_year_from_date

    cfg = load_sensor_config(config)
    seed = int(seed)
    t = np.asarray(traj.time_s, dtype=float)
    n = t.shape[0]
    if n < 2:
        raise InputError("a trajectory needs at least two samples")
    dt = float(np.median(np.diff(t)))
    year = float(decimal_year_from_date(date))
    C_bn = dcm_from_euler(traj.roll, traj.pitch, traj.heading)
    C_nb = np.swapaxes(C_bn, 1, 2)

    gyro_b, channels, true_bias, gyro_info = _gyros(traj, cfg.gyro, seed, dt)
    lat_meas, lon_meas, pos_off = _position_fixes(traj, cfg.position, seed)
    field_b = _true_field_b(traj, cfg, seed, year, C_nb)
    place, phases = _sampler(t, cfg, seed)

    # --- magnetic detector
    m = cfg.mag
    hard, D = detector_errors(m, seed)
    interference, motor_meta = _motor_current(traj, m, seed, dt)
    mag = place(field_b @ (np.eye(3) + D).T + hard + interference, "mag", m.rate_hz,
                _rng(seed, "mag").standard_normal((n, 3)) * m.noise_nT)

    air, air_bias = _air_data(traj, cfg.air, seed, dt, place)
    load, lf_bias = _load_factor(traj, cfg.load_factor, seed, place)
    ins, ins_bias, drop_intervals = _ins(traj, cfg.ins, seed)

    sensors = SensorData(
        time_s=t.copy(),
        gyro_b=gyro_b,
        mag_b_nT=mag,
        **air,
        load_factor_b=load,
        lat=lat_meas,
        lon=lon_meas,
        decimal_year=np.full(n, year),
        gyro_channels_b=channels,
    )
    truth = TruthData(
        roll=np.asarray(traj.roll, dtype=float).copy(),
        pitch=np.asarray(traj.pitch, dtype=float).copy(),
        heading=np.mod(traj.heading, 2 * np.pi),
        segment=np.asarray(traj.segment, dtype=object).copy(),
        field_b_nT=field_b,
        gyro_bias_b=true_bias,
    )
    meta = {
        "trajectory": dict(traj.meta),
        "seed": seed,
        "date": str(date),
        "decimal_year": year,
        "sensors": sensor_config_to_dict(cfg),
        "drawn": {
            "gyro": gyro_info,
            "mag_hard_iron_nT": hard.tolist(),
            "mag_D": D.tolist(),
            "tas_bias_m_s": float(air_bias["tas_m_s"]),
            "alpha_bias_deg": float(air_bias["alpha"] / _DEG),
            "beta_bias_deg": float(air_bias["beta"] / _DEG),
            "baro_alt_bias_m": float(air_bias["baro_alt_m"]),
            "load_factor_bias_g": lf_bias.tolist(),
            "ins_bias_deg": (ins_bias / _DEG).tolist(),
            "ins_dropouts_s": drop_intervals,
            "position_offset_m": pos_off.tolist(),
            "sample_phase_s": phases,
        },
        "true_calibration": true_calibration_params(hard, D).tolist(),
    }
    return FlightRecord(sensors=sensors, ins=ins, truth=truth, meta={**meta, **motor_meta})


def _motor_current(traj, m: MagConfig, seed: int, dt: float):
    """``(interference_b_nT (N, 3), {"motor": meta["motor"]})`` of a motor drawing current
    beside the detector (:class:`MagConfig` ``motor_*``): zeros and {} without a motor.
    ``meta["motor"]`` is the logged signal (label, values, column) and the drawn ``k``."""
    n = np.asarray(traj.time_s).shape[0]
    if m.motor_current_a <= 0:
        return np.zeros((n, 3)), {}
    t = np.asarray(traj.time_s, dtype=float)
    tas = np.asarray(traj.tas_m_s, dtype=float)
    energy_rate = np.asarray(traj.alt_rate_m_s, dtype=float) + tas * np.gradient(tas, t) / G0  # m/s
    activity = 1.0 + _gauss_markov(_rng(seed, "motor"), n, 0.2, 20.0, dt, dims=1)[:, 0]
    current = np.clip(m.motor_current_a * (1.0 + energy_rate / 5.0) * activity, 0.0, 3.0 * m.motor_current_a)
    interference = np.outer(current - m.motor_current_a, m.motor_k_nT_per_a)
    # logged at its own rate, held between samples
    step = max(1, int(round(1.0 / (m.motor_rate_hz * dt))))
    logged = current[(np.arange(n) // step) * step]
    return interference, {"motor": {"label": "bench motor current (A)", "values": logged, "column": "motor_current_a",
                                    "k_nT_per_a": list(m.motor_k_nT_per_a)}}


def _gyros(traj, g, seed, dt):
    """``(gyro_b, channels or None, true bias, drawn errors)``: one or three rate-gyro
    channels (bias, scale, misalignment, Gauss-Markov drift, rate random walk, noise,
    saturation); with three, ``gyro_b`` and the true bias are their mid-values."""
    n = traj.time_s.shape[0]
    rng = _rng(seed, "gyro")
    outputs, biases, info = [], [], []
    for _ in range(g.channels):
        # drawn even when fixed values replace them: the later draws stay the same
        bias = rng.standard_normal(3) * g.bias_sigma_deg_s * _DEG
        scale = rng.standard_normal(3) * g.scale_sigma
        off = rng.standard_normal(6) * g.misalign_sigma_deg * _DEG
        if g.bias_deg_s is not None:
            bias = np.asarray(g.bias_deg_s, dtype=float) * _DEG
        if g.scale is not None:
            scale = np.asarray(g.scale, dtype=float)
        if g.misalign_deg is not None:
            off = np.asarray(g.misalign_deg, dtype=float) * _DEG
        S = _small_matrix(scale, off)
        drift = _gauss_markov(rng, n, g.drift_sigma_deg_s * _DEG, g.drift_tau_s, dt)
        noise = rng.standard_normal((n, 3)) * g.noise_deg_s * _DEG
        if g.random_walk_deg_s_sqrt_s > 0:  # its own stream: the other draws stay the same
            steps = _rng(seed, "rrw").standard_normal((n, 3)) * (g.random_walk_deg_s_sqrt_s * _DEG * math.sqrt(dt))
            steps[0] = 0.0
            drift = drift + np.cumsum(steps, axis=0)
        out = traj.omega_ib_b @ (np.eye(3) + S).T + bias + drift + noise
        if g.range_deg_s is not None:
            out = np.clip(out, -g.range_deg_s * _DEG, g.range_deg_s * _DEG)
        outputs.append(out)
        biases.append(bias + drift)
        info.append({"bias_deg_s": (bias / _DEG).tolist(), "matrix": S.tolist()})
    if g.channels == 1:
        return outputs[0], None, biases[0], info
    channels = np.stack(outputs, axis=1)
    return np.median(channels, axis=1), channels, np.median(np.stack(biases, axis=1), axis=1), info


def _position_fixes(traj, p, seed):
    """``(lat, lon, offset_m)``: the position for the geomagnetic model, offset by one drawn
    error (north, east in m) and held between updates."""
    t = np.asarray(traj.time_s, dtype=float)
    n = t.shape[0]
    rng = _rng(seed, "position")
    pos_off = rng.standard_normal(2) * p.error_sigma_m
    upd = _sample_mask(t, p.rate_hz)
    idx = np.maximum.accumulate(np.where(upd, np.arange(n), 0))
    lat_meas = (traj.lat + pos_off[0] / 6371000.0)[idx]
    lon_meas = (traj.lon + pos_off[1] / (6371000.0 * np.cos(traj.lat)))[idx]
    return lat_meas, lon_meas, pos_off


def _true_field_b(traj, cfg, seed, year, C_nb):
    """The true field in body axes (nT): IGRF (at <= 1 Hz, interpolated: it varies over
    kilometres) plus the crustal anomaly (wavelengths >= a few km, at <= 5 Hz, interpolated:
    < 0.1 nT error at 300 m/s)."""
    from sahrs.igrf import field_ned

    t = np.asarray(traj.time_s, dtype=float)
    n = t.shape[0]
    dt = float(np.median(np.diff(t)))
    step = max(1, int(round(1.0 / dt)))
    coarse = np.unique(np.r_[np.arange(0, n, step), n - 1])
    igrf_c = field_ned(traj.lat[coarse], traj.lon[coarse], traj.alt_m[coarse], year)
    igrf_n = np.column_stack([np.interp(t, t[coarse], igrf_c[:, j]) for j in range(3)])
    anomaly = CrustalAnomaly(cfg.anomaly, _rng(seed, "anomaly"), float(traj.lat[0]), float(traj.lon[0]))
    step5 = max(1, int(round(0.2 / dt)))
    fine = np.unique(np.r_[np.arange(0, n, step5), n - 1])
    anom_c = anomaly.field_n(traj.lat[fine], traj.lon[fine], traj.alt_m[fine])
    field_n = igrf_n + np.column_stack([np.interp(t, t[fine], anom_c[:, j]) for j in range(3)])
    return np.einsum("nij,nj->ni", C_nb, field_n)


def _sampler(t, cfg, seed):
    """``(place, phases)``: ``place(x, name, rate_hz, noise)`` turns a clean frame-rate signal
    into the output of the slower sensor ``name`` (``mag``, ``air``, ``load``), NaN where it
    has no sample, sampled at its own instants with ``own_clock`` (module docstring);
    ``phases`` the drawn sample phases (s, None without own clock)."""
    clock_rng = _rng(seed, "clock")
    clocks, phases = {}, {}
    for name, rate in (("mag", cfg.mag.rate_hz), ("air", cfg.air.rate_hz), ("load", cfg.load_factor.rate_hz)):
        use = cfg.own_clock and rate is not None
        phases[name] = float(clock_rng.uniform(0.0, 1.0)) / rate if use else None
        clocks[name] = _own_clock(t, rate, phases[name]) if use else None

    def place(x, name, rate_hz, noise):
        if clocks[name] is None:
            y = x + noise
            y[~_sample_mask(t, rate_hz)] = np.nan
            return y
        frames, instants = clocks[name]
        y = np.full(x.shape, np.nan)
        if x.ndim == 1:
            y[frames] = np.interp(instants, t, x)
        else:
            y[frames] = np.column_stack([np.interp(instants, t, x[:, j]) for j in range(x.shape[1])])
        return y + noise

    return place, phases


def _air_data(traj, a, seed, dt, place):
    """The air-data outputs as SensorData fields (tas, alpha, beta, baro altitude and its
    rate), and the drawn biases by field: lag, bias, scale, noise, sampling."""
    n = traj.time_s.shape[0]
    rng = _rng(seed, "air")

    def air(x, bias_sigma, noise, lag, fixed_bias=None, scale=1.0):
        bias = rng.standard_normal() * bias_sigma
        if fixed_bias is not None:
            bias = fixed_bias
        clean = _lag(np.asarray(x, dtype=float) * scale, lag, dt) + bias
        return place(clean, "air", a.rate_hz, rng.standard_normal(n) * noise), bias

    tas, tas_bias = air(traj.tas_m_s, a.tas_bias_sigma_m_s, a.tas_noise_m_s, a.tas_lag_s, a.tas_bias_m_s,
                        1.0 + a.tas_scale)
    tas = np.where(np.isnan(tas), np.nan, np.maximum(tas, 0.0))
    alpha, alpha_bias = air(traj.alpha, a.alpha_bias_sigma_deg * _DEG, a.alpha_noise_deg * _DEG, a.vane_lag_s,
                            None if a.alpha_bias_deg is None else a.alpha_bias_deg * _DEG)
    beta, beta_bias = air(traj.beta, a.beta_bias_sigma_deg * _DEG, a.beta_noise_deg * _DEG, a.vane_lag_s,
                          None if a.beta_bias_deg is None else a.beta_bias_deg * _DEG)
    baro, baro_bias = air(traj.alt_m, a.baro_alt_bias_sigma_m, a.baro_alt_noise_m, a.baro_alt_lag_s, a.baro_alt_bias_m)
    rate_draw = air(traj.alt_rate_m_s, 0.0, a.baro_rate_noise_m_s, a.baro_rate_lag_s)[0]
    baro_rate = rate_draw if a.baro_rate else np.full(n, np.nan)
    alpha = np.clip(alpha, -0.5 * np.pi, 0.5 * np.pi)
    beta = np.clip(beta, -0.5 * np.pi, 0.5 * np.pi)
    fields = dict(tas_m_s=tas, alpha=alpha, beta=beta, baro_alt_m=baro, baro_alt_rate_m_s=baro_rate)
    return fields, dict(tas_m_s=tas_bias, alpha=alpha_bias, beta=beta_bias, baro_alt_m=baro_bias)


def _load_factor(traj, lf, seed, place):
    """``(load factor output (N, 3) g, drawn bias (3,) g)``: bias, noise, sampling."""
    n = traj.time_s.shape[0]
    rng = _rng(seed, "load")
    lf_bias = rng.standard_normal(3) * lf.bias_sigma_g
    return place(traj.load_factor_b + lf_bias, "load", lf.rate_hz, rng.standard_normal((n, 3)) * lf.noise_g), lf_bias


def _ins(traj, ic, seed):
    """``(InsData, drawn bias (3,) rad, dropout intervals)``: the INS attitude with a bias,
    noise, dropouts and its own update rate (NaN and invalid where it has no output)."""
    t = np.asarray(traj.time_s, dtype=float)
    n = t.shape[0]
    rng = _rng(seed, "ins")
    ins_bias = rng.standard_normal(3) * np.array([ic.bias_sigma_deg, ic.bias_sigma_deg, ic.heading_bias_sigma_deg]) * _DEG
    noise = rng.standard_normal((n, 3)) * np.array([ic.noise_deg, ic.noise_deg, ic.heading_noise_deg]) * _DEG
    ins_roll = wrap_pi(traj.roll + ins_bias[0] + noise[:, 0])
    ins_pitch = np.clip(traj.pitch + ins_bias[1] + noise[:, 1], -0.5 * np.pi, 0.5 * np.pi)
    ins_heading = np.mod(traj.heading + ins_bias[2] + noise[:, 2], 2 * np.pi)
    valid = np.ones(n, dtype=bool)
    drop_intervals = []
    for _ in range(ic.dropouts):
        start = float(rng.uniform(t[0], max(t[0], t[-1] - ic.dropout_s)))
        valid &= ~((t >= start) & (t < start + ic.dropout_s))
        drop_intervals.append([round(start, 3), round(start + ic.dropout_s, 3)])
    valid &= _sample_mask(t, ic.rate_hz)
    for x in (ins_roll, ins_pitch, ins_heading):
        x[~valid] = np.nan
    return InsData(roll=ins_roll, pitch=ins_pitch, heading=ins_heading, valid=valid), ins_bias, drop_intervals
