"""Observability of the twelve calibration parameters from a given set of attitudes.

Used to choose the four degrees of freedom of the ground calibration
(docs/calibration.md, "Why four"): the stacked Jacobian of the error model over the
attitudes of a ground swing (level, turned through headings) has rank 9, not 12, and
of the nine identifiable combinations only four matter for heading and stay robust
against the unknown crustal anomaly at the site and the INS heading error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sahrs.calibration.model import PARAM_NAMES, measurement_jacobian
from sahrs.rotation import dcm_from_euler

__all__ = ["stacked_jacobian", "ObservabilityReport", "observability"]


def stacked_jacobian(roll, pitch, heading, field_n_nT, column_scale=None) -> np.ndarray:
    """Jacobian (3K, 12) of ``h(x) = bias + M b_r`` stacked over K attitudes.

    The raw reading is taken as the body-axis field ``C_nb f_n`` (first order in the
    errors). ``column_scale`` (12,) multiplies the columns, e.g. by the parameters'
    prior sigma so that a column's norm is its effect on the reading in nT.
    """
    C_bn = dcm_from_euler(roll, pitch, heading)
    C_bn = C_bn.reshape(-1, 3, 3)
    b = np.einsum("nji,j->ni", C_bn, np.asarray(field_n_nT, float))
    H = measurement_jacobian(b).reshape(-1, 12)
    if column_scale is not None:
        H = H * np.asarray(column_scale, float)[None, :]
    return H


@dataclass(frozen=True)
class ObservabilityReport:
    """Singular values and null space of a stacked Jacobian.

    Attributes
    ----------
    singular_values : ndarray, shape (12,)
        Of the column-scaled stacked Jacobian divided by sqrt(K) (rms effect, nT).
    rank : int
        Number of singular values above ``rtol`` times the largest.
    null_space : ndarray, shape (12, 12 - rank)
        Unobservable directions in (scaled) parameter space.
    """

    singular_values: np.ndarray
    rank: int
    null_space: np.ndarray

    def null_space_table(self, tol: float = 1e-6) -> list[str]:
        """Each null direction as a readable combination of parameter names."""
        out = []
        for v in self.null_space.T:
            v = v / np.max(np.abs(v))
            terms = [f"{c:+.3g} {PARAM_NAMES[k]}" for k, c in enumerate(v) if abs(c) > 1e-3]
            out.append(" ".join(terms))
        return out


def observability(roll, pitch, heading, field_n_nT, column_scale=None, rtol: float = 1e-9) -> ObservabilityReport:
    """Singular values, rank and null space of the stacked Jacobian over attitudes."""
    H = stacked_jacobian(roll, pitch, heading, field_n_nT, column_scale)
    K = H.shape[0] // 3
    _, s, Vt = np.linalg.svd(H / np.sqrt(K), full_matrices=True)
    rank = int(np.count_nonzero(s > rtol * s[0]))
    return ObservabilityReport(s, rank, Vt[rank:].T.copy())
