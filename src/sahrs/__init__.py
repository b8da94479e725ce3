"""sahrs: a Synthetic Attitude and Heading Reference System.

After M. Lundberg, P.-J. Nordlund, K. Stahl-Gunnarsson, "Synthetic attitude and
heading reference for Saab Gripen" (the paper). Four parts, one subpackage each:

=========================  ==========================================  ==========
paper                      sahrs                                       section
=========================  ==========================================  ==========
geomagnetic model (IGRF)   :mod:`sahrs.igrf`                           4
detector calibration       :mod:`sahrs.calibration`                    5
rate propagation           :mod:`sahrs.propagation`                    3.1
EKF (9 + 4 states)         :mod:`sahrs.estimator`                      3.2-3.3
=========================  ==========================================  ==========

Beside the core: :mod:`sahrs.monitor` (INS cross-monitoring, gyro voting),
:mod:`sahrs.io` (flight records, calibration files, real logs), :mod:`sahrs.bench`
(simulated flights: JSBSim truth and sensor models), :mod:`sahrs.evaluation`
(requirements, reports, comparisons) and :mod:`sahrs.cli`. The core (``igrf``,
``rotation``, ``kalman``, ``propagation``, ``estimator``, ``calibration``,
``monitor``, ``data``, ``errors``) imports no I/O, CLI or simulation module.

Conventions (written once, here)
--------------------------------
Frames
    ``n``: local geodetic North-East-Down (NED). ``b``: aircraft body, x forward,
    y right wing, z down. ``e``: Earth-centred Earth-fixed.
Attitude
    ``C_bn`` is the direction cosine matrix that maps body vectors to NED
    (the paper's :math:`C_B^N`): ``v_n = C_bn @ v_b``; ``C_nb = C_bn.T``.
    Euler angles are the ZYX sequence (heading psi, pitch theta, roll phi),
    extracted as in the paper, section 3.1::

        roll    = atan2(C_bn[2, 1], C_bn[2, 2])
        pitch   = -asin(C_bn[2, 0])
        heading = atan2(C_bn[1, 0], C_bn[0, 0])

    Heading is true heading unless a name says ``mag_heading``.
Rates
    ``omega_b`` = (p, q, r): body rates in rad/s. A gyro measures the inertial
    rate; the propagation integrates the rate relative to NED (the difference,
    Earth and transport rate, is below 0.02 deg/s and is absorbed by the bias
    states; see ``docs/design.md``).
Load factor
    ``n_b = -(specific force) / g0`` in g, so that level flight gives
    ``n_b ~ (-sin(pitch), 0, +1)``; ``G0 = 9.80665 m/s^2``.
Air data
    ``alpha = atan2(w, u)``, ``beta = asin(v / |V|)`` with (u, v, w) the air-relative
    velocity in body axes; true airspeed ``tas = |V|``.
Units
    SI and radians inside; magnetic field in nanotesla (``_nT``); degrees and sensor
    units only at the edges (files, CLI, plots), with the unit in the name
    (``roll_deg``, ``field_n_nT``, ``gyro_x_deg_s``).
Shapes
    Vectors are shape (3,) or (N, 3); functions keep the input's rank.
    Matrices (3, 3) or (N, 3, 3). Time series are (N,).
Naming
    Frames in names (``mag_b``, ``field_n``), conversions ``x_from_y``
    (``dcm_from_euler``, ``euler_from_dcm``).
Data columns
    The flight-record CSV format is specified in ``docs/flight-record.md`` and
    :mod:`sahrs.io.record`.
"""

__version__ = "0.1.0"

#: Standard gravity (m/s^2): the load factor is specific force / G0.
G0 = 9.80665

__all__ = ["__version__", "G0"]
