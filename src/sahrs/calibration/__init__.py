"""Magnetic detector calibration (paper §5).

:class:`Calibration` holds the 12 parameters of the paper's error model. Built by

* :func:`calibrate_inflight` -- the 12-state in-flight Kalman filter against the INS
  attitude and IGRF, with the crustal anomaly as a potential field in its final solve
  (:mod:`sahrs.calibration.potential`), and the storage rule (store only after a good
  flight; use it from the next one);
* :func:`ground_calibrate` -- the 4-DOF ground calibration from a compass swing
  (hard iron x1-x3 and the horizontal scale), before first flight;
* :func:`ellipsoid_fit` -- a standard ellipsoid fit, for comparison only.

Files: :mod:`sahrs.io.calfile`. Derivations and choices: docs/calibration.md.
"""

from sahrs.calibration.model import (
    BIAS,
    MISALIGN,
    N_PARAMS,
    PARAM_NAMES,
    PARAM_UNITS,
    SCALE,
    Calibration,
    matrix_from_params,
    measurement_jacobian,
    params_from_matrix,
)
from sahrs.calibration.inflight import (
    CalibrationResult,
    CalibrationSettings,
    Excitation,
    FilterTrace,
    calibrate_inflight,
    detector_faults,
    plausibility_problems,
    predicted_field_sigma,
)
from sahrs.calibration.ground import GROUND_DOF, GroundSettings, ground_calibrate, ground_transform
from sahrs.calibration.reference import ResidualStats, residual_stats
from sahrs.calibration.ellipsoid import ellipsoid_fit

__all__ = [
    "Calibration",
    "matrix_from_params",
    "params_from_matrix",
    "measurement_jacobian",
    "N_PARAMS",
    "BIAS",
    "SCALE",
    "MISALIGN",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "CalibrationResult",
    "CalibrationSettings",
    "Excitation",
    "FilterTrace",
    "calibrate_inflight",
    "detector_faults",
    "plausibility_problems",
    "predicted_field_sigma",
    "GROUND_DOF",
    "GroundSettings",
    "ground_calibrate",
    "ground_transform",
    "ResidualStats",
    "residual_stats",
    "ellipsoid_fit",
]
