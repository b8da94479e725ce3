"""Sensor families: a seeded draw of a whole aircraft's sensor errors and of a place.

A family member is what one seed of the family gives: a :class:`SensorConfig` whose
per-flight errors are fixed values drawn from the family's ranges (not the sigmas of a
preset), the sample rates of the slower sensors (on their own clocks,
``SensorConfig.own_clock``), and the start position. ``simulate(..., sensors="random")``
and ``sahrs simulate --sensors random`` fly it; the same seed gives the same member.

The family ``random`` (:data:`RANDOM_RANGES`; one value per flight, uniform in the range,
sign uniform where the range is a magnitude):

* rate gyros: turn-on bias 0.2-2 deg/s per axis, scale factor 0.3-2 % per axis,
  misalignment up to 0.3 deg per off-diagonal term, rate random walk
  0.0005-0.003 deg/s per sqrt(s) (0.03-0.18 deg/s after an hour) on top of the preset's
  Gauss-Markov drift;
* magnetic detector: crustal anomaly 50-300 nT rms, detector noise 10-80 nT per sample,
  rate 10-50 Hz (installation errors: those of the ``default`` preset, the residual
  after a good calibration);
* air data: alpha and beta vane biases up to 1 deg, vane lag 0.02-0.3 s, pitot scale up
  to 2 %, baro altitude bias up to 60 m, baro altitude and rate lags 0.05-0.5 s, rate
  10-50 Hz;
* load factor: rate 10-50 Hz;
* place: half the seeds at 40-65 deg N (any longitude), the others anywhere between
  60 deg S and 70 deg N (uniform over the sphere's area).

The gyros stay at the frame rate: they define the 30 Hz frame of the flight record
(docs/flight-record.md); the slower sensors' samples are held into the frames.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from sahrs.bench.sensors import SensorConfig
from sahrs.errors import InputError

__all__ = ["FAMILIES", "RANDOM_RANGES", "FamilyMember", "draw_member", "is_family"]

FAMILIES = ("random",)
"""Names of the sensor families (``--sensors NAME``)."""

_STREAM = 201  # SeedSequence([seed, _STREAM]): independent of the sensors' own streams

#: The ranges of the ``random`` family (magnitudes: the sign is drawn too).
RANDOM_RANGES = {
    "gyro_bias_deg_s": (0.2, 2.0),
    "gyro_scale": (0.003, 0.02),
    "gyro_misalign_deg": (0.0, 0.3),
    "gyro_random_walk_deg_s_sqrt_s": (0.0005, 0.003),
    "anomaly_rms_nT": (50.0, 300.0),
    "mag_noise_nT": (10.0, 80.0),
    "mag_rate_hz": (10.0, 50.0),
    "vane_bias_deg": (0.0, 1.0),
    "vane_lag_s": (0.02, 0.3),
    "pitot_scale": (0.0, 0.02),
    "baro_alt_bias_m": (0.0, 60.0),
    "baro_lag_s": (0.05, 0.5),
    "air_rate_hz": (10.0, 50.0),
    "load_factor_rate_hz": (10.0, 50.0),
    "north_band_lat_deg": (40.0, 65.0),
    "elsewhere_lat_deg": (-60.0, 70.0),
}


@dataclass(frozen=True)
class FamilyMember:
    """One seed of a family: its sensor configuration and start position."""

    family: str
    seed: int
    config: SensorConfig
    lat_deg: float
    lon_deg: float

    def to_dict(self) -> dict:
        """The drawn values (JSON-able), for ``meta["family"]`` and reports."""
        g, a = self.config.gyro, self.config.air
        return {
            "family": self.family,
            "seed": self.seed,
            "lat_deg": self.lat_deg,
            "lon_deg": self.lon_deg,
            "gyro_bias_deg_s": list(g.bias_deg_s),
            "gyro_scale": list(g.scale),
            "gyro_misalign_deg": list(g.misalign_deg),
            "gyro_random_walk_deg_s_sqrt_s": g.random_walk_deg_s_sqrt_s,
            "anomaly_rms_nT": self.config.anomaly.rms_nT,
            "mag_noise_nT": self.config.mag.noise_nT,
            "mag_rate_hz": self.config.mag.rate_hz,
            "alpha_bias_deg": a.alpha_bias_deg,
            "beta_bias_deg": a.beta_bias_deg,
            "vane_lag_s": a.vane_lag_s,
            "pitot_scale": a.tas_scale,
            "baro_alt_bias_m": a.baro_alt_bias_m,
            "baro_alt_lag_s": a.baro_alt_lag_s,
            "baro_rate_lag_s": a.baro_rate_lag_s,
            "air_rate_hz": a.rate_hz,
            "load_factor_rate_hz": self.config.load_factor.rate_hz,
        }


def is_family(spec) -> bool:
    """True when a ``sensors`` argument names a family (not a preset or a file)."""
    return isinstance(spec, str) and spec in FAMILIES


def draw_member(seed: int, family: str = "random") -> FamilyMember:
    """The member of ``family`` drawn by ``seed`` (module docstring)."""
    if family not in FAMILIES:
        raise InputError(f"unknown sensor family {family!r}; choose from {', '.join(FAMILIES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _STREAM]))
    R = RANDOM_RANGES

    def mag(key, size=None):
        lo, hi = R[key]
        value = rng.uniform(lo, hi, size)
        sign = rng.choice([-1.0, 1.0], size)
        return value * sign

    def uni(key):
        return float(rng.uniform(*R[key]))

    base = SensorConfig.preset("default")
    gyro = dataclasses.replace(
        base.gyro,
        bias_deg_s=tuple(float(v) for v in mag("gyro_bias_deg_s", 3)),
        scale=tuple(float(v) for v in mag("gyro_scale", 3)),
        misalign_deg=tuple(float(v) for v in rng.uniform(-1.0, 1.0, 6) * R["gyro_misalign_deg"][1]),
        random_walk_deg_s_sqrt_s=uni("gyro_random_walk_deg_s_sqrt_s"),
    )
    anomaly = dataclasses.replace(base.anomaly, rms_nT=uni("anomaly_rms_nT"))
    mag_cfg = dataclasses.replace(base.mag, noise_nT=uni("mag_noise_nT"), rate_hz=uni("mag_rate_hz"))
    air = dataclasses.replace(
        base.air,
        alpha_bias_deg=float(mag("vane_bias_deg")),
        beta_bias_deg=float(mag("vane_bias_deg")),
        vane_lag_s=uni("vane_lag_s"),
        tas_scale=float(mag("pitot_scale")),
        baro_alt_bias_m=float(mag("baro_alt_bias_m")),
        baro_alt_lag_s=uni("baro_lag_s"),
        baro_rate_lag_s=uni("baro_lag_s"),
        rate_hz=uni("air_rate_hz"),
    )
    load = dataclasses.replace(base.load_factor, rate_hz=uni("load_factor_rate_hz"))
    if rng.random() < 0.5:
        lat = uni("north_band_lat_deg")
    else:  # uniform over the area between the two latitudes
        lo, hi = (math.sin(math.radians(x)) for x in R["elsewhere_lat_deg"])
        lat = math.degrees(math.asin(rng.uniform(lo, hi)))
    lon = float(rng.uniform(-180.0, 180.0))
    config = dataclasses.replace(
        base,
        name=f"{family}:{int(seed)}",
        description=f"member {int(seed)} of the {family} sensor family (sahrs.bench.family)",
        gyro=gyro,
        mag=mag_cfg,
        anomaly=anomaly,
        air=air,
        load_factor=load,
        own_clock=True,
    )
    return FamilyMember(family, int(seed), config, round(lat, 4), round(lon, 4))
