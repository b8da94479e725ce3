"""The truth trajectory: what a simulated flight really did, before any sensor error.

Both truth sources produce it: the JSBSim flights (:mod:`sahrs.bench.jsbsim_flight`)
and the kinematic generator (:mod:`sahrs.bench.kinematic`). The sensor models
(:mod:`sahrs.bench.sensors`) turn it into a :class:`sahrs.data.FlightRecord`.

Sampling convention (as integrating sensors deliver data): sample ``k`` is at time
``time_s[k]``; attitude, position and air data are values *at* that instant; body rates
and load factor are *averages over the interval* ``(time_s[k-1], time_s[k]]`` (sample 0:
the instantaneous value). With this convention, ``C_bn[k] = C_bn[k-1] @
dcm_from_rotvec(omega_nb_b[k] * dt)`` holds to second order in the step, which is
what a 30 Hz strapdown propagation needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """Truth of one flight at the frame rate (SI units, radians).

    Attributes
    ----------
    time_s : (N,)
    roll, pitch, heading : (N,)
        ZYX Euler angles of body relative to the local geodetic NED frame; true heading.
    omega_ib_b : (N, 3)
        Inertial body rate (what a perfect gyro measures), interval average, rad/s.
    omega_nb_b : (N, 3)
        Body rate relative to the local NED frame (integrates into the attitude).
    load_factor_b : (N, 3)
        n = -(specific force)/g0 at the centre of gravity, g, interval average.
    tas_m_s, alpha, beta : (N,)
        Air-relative true airspeed and aerodynamic angles (wind and turbulence included).
    alt_m, alt_rate_m_s : (N,)
        Geodetic altitude (m) and its rate hdot = -v_down (m/s).
    lat, lon : (N,)
        Geodetic position (rad).
    vel_n_m_s : (N, 3)
        Ground velocity in NED (m/s).
    segment : (N,) object
        ``"calm"`` or ``"hard"`` label per sample.
    meta : dict
        Scenario, seed, achieved ranges (g, bank, pitch, alpha), anything JSON-able.
    """

    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    omega_ib_b: np.ndarray
    omega_nb_b: np.ndarray
    load_factor_b: np.ndarray
    tas_m_s: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    alt_m: np.ndarray
    alt_rate_m_s: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    vel_n_m_s: np.ndarray
    segment: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.time_s.shape[0])
