"""Gyro-bias memory files: one run's gyro-bias estimate for the next (:mod:`sahrs.estimator.memory`).

A JSON object, degrees per second in the body axes (x forward, y right, z down)::

    {
      "format": "sahrs gyro-bias memory 1",
      "gyro_bias_deg_s": [0.085, 0.228, 0.056],
      "sigma_deg_s": [0.037, 0.024, 0.121],
      "source": "flight.csv",
      "end_time_s": 1234.5
    }

``gyro_bias_deg_s`` and ``sigma_deg_s`` (three numbers each, sigma > 0) are required;
``source`` and ``end_time_s`` say where the estimate comes from (the record and the time
of its last estimate), keys starting with ``_`` are comments. Anything else, a wrong
type (text, booleans, null, NaN) or a value beyond the estimator's bound is refused in
one line naming the file and the key. Written atomically (:mod:`sahrs.io.atomic`).
"""

from __future__ import annotations

import json
import math

import numpy as np

from sahrs.errors import InputError

__all__ = ["FORMAT", "read_gyro_bias", "write_gyro_bias"]

FORMAT = "sahrs gyro-bias memory 1"
_KEYS = ("format", "gyro_bias_deg_s", "sigma_deg_s", "source", "end_time_s")


def _three(path, data, key) -> np.ndarray:
    v = data.get(key)
    if v is None:
        raise InputError(f"gyro-bias file {path}: missing key '{key}' (three numbers, deg/s)")
    if not (isinstance(v, list) and len(v) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise InputError(f"gyro-bias file {path}: '{key}' must be three finite numbers (deg/s), got {v!r}")
    return np.radians(np.array(v, dtype=float))


def read_gyro_bias(path):
    """The :class:`~sahrs.estimator.GyroBias` stored in ``path``; InputError naming the problem."""
    from sahrs.estimator.memory import GyroBias
    from sahrs.io.jsonconfig import read_json

    data = read_json(path, "gyro-bias file")
    if not isinstance(data, dict):
        raise InputError(f"gyro-bias file {path}: must be a JSON object")
    unknown = [k for k in data if not (isinstance(k, str) and (k in _KEYS or k.startswith("_")))]
    if unknown:
        raise InputError(f"gyro-bias file {path}: unknown key '{unknown[0]}'; known keys: {', '.join(_KEYS)}")
    if data.get("format", FORMAT) != FORMAT:
        raise InputError(f"gyro-bias file {path}: format {data.get('format')!r}, expected {FORMAT!r}")
    bias, sigma = _three(path, data, "gyro_bias_deg_s"), _three(path, data, "sigma_deg_s")
    if not np.all(sigma > 0.0):
        raise InputError(f"gyro-bias file {path}: every 'sigma_deg_s' must be > 0")
    if "source" in data and not isinstance(data["source"], str):
        raise InputError(f"gyro-bias file {path}: 'source' must be text, got {data['source']!r}")
    if "end_time_s" in data:
        v = data["end_time_s"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"gyro-bias file {path}: 'end_time_s' must be a finite number, got {v!r}")
    return GyroBias(bias, sigma)


def write_gyro_bias(path, gyro_bias, *, source: str | None = None, end_time_s: float | None = None) -> None:
    """Write ``gyro_bias`` (:class:`~sahrs.estimator.GyroBias`) to ``path`` (atomically)."""
    from sahrs.io.atomic import atomic_write

    data = {
        "format": FORMAT,
        "gyro_bias_deg_s": [round(float(v), 6) for v in np.degrees(gyro_bias.bias_b)],
        "sigma_deg_s": [float(f"{v:.6g}") for v in np.degrees(gyro_bias.sigma_b)],
    }
    if source is not None:
        data["source"] = str(source)
    if end_time_s is not None and math.isfinite(end_time_s):
        data["end_time_s"] = round(float(end_time_s), 3)
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")
