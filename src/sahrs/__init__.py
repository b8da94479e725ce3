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

# The main entry points, importable from ``sahrs`` and loaded on first use (PEP 562), so
# that ``import sahrs`` stays cheap (no numpy, numba or matplotlib until one is used).
_LAZY = {
    # estimator (paper §3)
    "run_batch": "sahrs.estimator",
    "Estimator": "sahrs.estimator",
    "Estimates": "sahrs.estimator",
    "FrameEstimate": "sahrs.estimator",
    "Settings": "sahrs.estimator",
    "Status": "sahrs.estimator",
    # geomagnetic model (paper §4)
    "field_ned": "sahrs.igrf",
    "field_ned_point": "sahrs.igrf",
    # detector calibration (paper §5)
    "Calibration": "sahrs.calibration",
    "calibrate_inflight": "sahrs.calibration",
    "ground_calibrate": "sahrs.calibration",
    # INS cross-monitoring (paper §1)
    "monitor_ins": "sahrs.monitor",
    "run_monitoring": "sahrs.monitor",
    "clean_sensors": "sahrs.monitor",  # gyro voting and sensor health before run_batch
    "MonitoredEstimator": "sahrs.monitor",
    # data and files
    "FlightRecord": "sahrs.data",
    "SensorData": "sahrs.data",
    "read_record": "sahrs.io.record",
    "write_record": "sahrs.io.record",
    "read_estimates": "sahrs.io.estimates",
    "write_estimates": "sahrs.io.estimates",
    "load_calibration": "sahrs.io.calfile",
    "save_calibration": "sahrs.io.calfile",
    # rotations
    "dcm_from_euler": "sahrs.rotation",
    "euler_from_dcm": "sahrs.rotation",
    # simulation, evaluation, reports
    "simulate": "sahrs.bench",
    "evaluate": "sahrs.evaluation",
    "compare": "sahrs.evaluation.compare",
    "build_report": "sahrs.evaluation.report",
    "write_report": "sahrs.evaluation.report",
    "run_demo": "sahrs.evaluation.demo",
    # errors
    "SahrsError": "sahrs.errors",
    "InputError": "sahrs.errors",
}

__all__ = ["__version__", "G0", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sahrs' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next access is an ordinary attribute
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
