"""Gyro-bias memory: the estimator's own gyro-bias estimate carried from one run to the next.

A SAHRS that starts in flight (paper §3: initialization without an INS) knows nothing of
its gyro biases; the settings' prior (``gyro_bias_sigma_deg_s``, 1.5 deg/s) covers any
gyro of the class. On a short record, or one without a heading reference, the filter
cannot learn the roll- and yaw-rate biases before it is judged: the yaw-rate bias
enters the load-factor roll through ``r |V|`` (0.06 deg/s at 130 m/s is 0.8 deg of
roll), and an estimate wandering within a wide prior rolls the attitude with it.
Avionics keep what they learnt: as the paper stores the magnetic calibration after a
good flight and uses it from the next, :class:`GyroBias` is the estimate at the end of
one run, with its own 1-sigma (the filter's covariance), given to the next run as its
prior. It holds nothing of an INS.

The prior's mean is subtracted from every gyro sample before the kernel (so the
kernel's bias state is the change from the memory, and its divergence bound
``gyro_bias_max_deg_s`` applies to that change); its variance per axis is the
memory's sigma squared plus ``Settings.gyro_bias_repeatability_deg_s`` squared, what a
gyro's bias may change between two runs (switch-on repeatability, temperature).
The estimates' ``gyro_bias_b`` are absolute (the memory's mean added back).

Reading and writing the JSON file: :mod:`sahrs.io.gyrobias`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sahrs.errors import InputError

__all__ = ["GyroBias", "gyro_bias_memory"]


@dataclass(frozen=True)
class GyroBias:
    """A gyro-bias estimate and its 1-sigma per body axis (rad/s).

    ``bias_b`` is what the gyros read at zero rate (the estimator subtracts it);
    ``sigma_b`` its uncertainty, each > 0.
    """

    bias_b: np.ndarray
    sigma_b: np.ndarray

    def __post_init__(self):
        b = np.array(self.bias_b, dtype=float).reshape(-1)
        s = np.array(self.sigma_b, dtype=float).reshape(-1)
        if b.shape != (3,) or s.shape != (3,):
            raise InputError(f"a gyro bias needs three axes, got bias {b.shape[0]} and sigma {s.shape[0]} values")
        if not np.all(np.isfinite(b)):
            raise InputError("gyro bias: the bias must be finite")
        if not np.all(np.isfinite(s) & (s > 0.0)):
            raise InputError("gyro bias: every sigma must be finite and > 0")
        b.flags.writeable = False
        s.flags.writeable = False
        object.__setattr__(self, "bias_b", b)
        object.__setattr__(self, "sigma_b", s)

    def prior_variance(self, repeatability: float) -> np.ndarray:
        """Variance per axis (rad^2/s^2) of this memory as the next run's prior: its own
        sigma and the change ``repeatability`` (rad/s, 1-sigma) between two runs."""
        return self.sigma_b**2 + float(repeatability) ** 2


def gyro_bias_memory(estimates) -> GyroBias | None:
    """The gyro-bias memory of a run: the estimate and its sigma at its last frame with an
    estimate; None if the filter never initialized, or if it ends re-aligning (after a
    gap or a divergence: infinite sigma), when what it knew of its gyros is not trusted.

    ``estimates``: :class:`~sahrs.estimator.Estimates` (of the whole run, or its last
    block of :func:`~sahrs.estimator.run_batch_blocks`) or a
    :class:`~sahrs.estimator.FrameEstimate`; estimates read from a file carry no bias
    sigma (InputError).
    """
    if estimates.gyro_bias_sigma_b is None:
        raise InputError("these estimates carry no gyro-bias sigma (an estimates file does not): "
                         "the memory comes from the estimator's own output")
    k = last_known_frame(estimates)
    if k is None:
        return None
    sigma = np.atleast_2d(np.asarray(estimates.gyro_bias_sigma_b, dtype=float))
    bias = np.atleast_2d(np.asarray(estimates.gyro_bias_b, dtype=float))
    if not (np.all(np.isfinite(sigma[k]) & (sigma[k] > 0.0)) and np.all(np.isfinite(bias[k]))):
        return None
    return GyroBias(bias[k], sigma[k])


def last_known_frame(estimates) -> int | None:
    """Index of the last frame of ``estimates`` (as :func:`gyro_bias_memory` takes them)
    with a gyro-bias sigma (NaN: no attitude yet); None if there is none."""
    sigma = np.atleast_2d(np.asarray(estimates.gyro_bias_sigma_b, dtype=float))
    known = np.flatnonzero(~np.any(np.isnan(sigma), axis=1))
    return int(known[-1]) if known.size else None


def check_gyro_bias(gyro_bias, bias_max: float) -> GyroBias | None:
    """``gyro_bias`` if it is None or a plausible :class:`GyroBias`; else InputError:
    every |bias| and sigma within the estimator's divergence bound ``bias_max`` (rad/s,
    ``Settings.gyro_bias_max_deg_s``)."""
    if gyro_bias is None:
        return None
    if not isinstance(gyro_bias, GyroBias):
        raise TypeError(f"gyro_bias must be a GyroBias or None, not {type(gyro_bias).__name__}")
    worst = float(max(np.max(np.abs(gyro_bias.bias_b)), np.max(gyro_bias.sigma_b)))
    if worst > bias_max:
        raise InputError(f"gyro bias memory: {math.degrees(worst):.3g} deg/s is beyond the estimator's bound "
                         f"gyro_bias_max_deg_s = {math.degrees(bias_max):.3g} deg/s: not a gyro bias")
    return gyro_bias
