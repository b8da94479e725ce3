"""Magnetic detector calibration (paper §5).

:class:`Calibration` holds the 12 parameters of the paper's error model; the in-flight
12-state filter, the storage rule and the 4-DOF ground calibration build it.
"""

from sahrs.calibration.model import BIAS, MISALIGN, N_PARAMS, SCALE, Calibration, matrix_from_params, params_from_matrix

__all__ = ["Calibration", "matrix_from_params", "params_from_matrix", "N_PARAMS", "BIAS", "SCALE", "MISALIGN"]
