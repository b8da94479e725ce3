"""The magnetic-detector error model of paper §5 and the calibration it yields.

The calibrated field in body axes is computed from the raw reading as (paper §5)::

    b_m = b_r - [x1 x2 x3]^T - M b_r,   M = [[x4,  x7,  x8],
                                             [x10, x5,  x9],
                                             [x11, x12, x6]]

x1-3 are biases (hard iron, nT), x4-6 scale errors and x7-12 misalignment
(soft iron / axis errors), all dimensionless. The 12-vector ``params`` is ordered
exactly as the paper's x1..x12.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = [
    "Calibration",
    "matrix_from_params",
    "physics_problems",
    "params_from_matrix",
    "measurement_jacobian",
    "N_PARAMS",
    "BIAS",
    "SCALE",
    "MISALIGN",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "PlausibleRange",
    "plausibility_problems",
]

N_PARAMS = 12
BIAS = slice(0, 3)  # x1-3, nT
SCALE = slice(3, 6)  # x4-6 (diagonal of M)
MISALIGN = slice(6, 12)  # x7-12 (off-diagonal of M)

# (row, col) of M for x4..x12, in the paper's order.
_M_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2), (1, 0), (2, 0), (2, 1))


# Names for files, tables and messages, in the paper's order x1..x12.
PARAM_NAMES = (
    "x1_bias_x",
    "x2_bias_y",
    "x3_bias_z",
    "x4_scale_x",
    "x5_scale_y",
    "x6_scale_z",
    "x7_M_xy",
    "x8_M_xz",
    "x9_M_yz",
    "x10_M_yx",
    "x11_M_zx",
    "x12_M_zy",
)
PARAM_UNITS = ("nT",) * 3 + ("1",) * 9


def matrix_from_params(params) -> np.ndarray:
    """M (3, 3) from the 12 parameters (uses x4..x12)."""
    p = np.asarray(params, dtype=float)
    M = np.zeros((3, 3))
    for k, (i, j) in enumerate(_M_INDEX):
        M[i, j] = p[3 + k]
    return M


def params_from_matrix(bias_nT, M) -> np.ndarray:
    """The 12 parameters from a bias (3,) and M (3, 3)."""
    p = np.empty(N_PARAMS)
    p[BIAS] = np.asarray(bias_nT, dtype=float)
    M = np.asarray(M, dtype=float)
    for k, (i, j) in enumerate(_M_INDEX):
        p[3 + k] = M[i, j]
    return p


@dataclass(frozen=True)
class Calibration:
    """A stored magnetic-detector calibration (paper §5).

    Attributes
    ----------
    params : ndarray, shape (12,)
        x1..x12 of the paper: bias (nT), scale and misalignment (dimensionless).
    covariance : ndarray, shape (12, 12)
        Covariance of ``params`` (units nT^2, nT, 1 as the parameters).
    kind : str
        ``"inflight"`` (12-state filter), ``"ground"`` (4-DOF swing) or ``"identity"``.
    provenance : dict
        Where it came from: flight, duration, residual statistics, date (JSON-able).
    """

    params: np.ndarray
    covariance: np.ndarray
    kind: str = "inflight"
    provenance: dict = field(default_factory=dict)

    @classmethod
    def identity(cls, bias_sigma_nT: float = 5000.0, matrix_sigma: float = 0.1) -> "Calibration":
        """No correction, with a covariance saying how little that is worth."""
        var = np.r_[np.full(3, bias_sigma_nT**2), np.full(9, matrix_sigma**2)]
        return cls(np.zeros(N_PARAMS), np.diag(var), kind="identity", provenance={})

    @property
    def bias_nT(self) -> np.ndarray:
        return np.asarray(self.params[BIAS], dtype=float)

    @property
    def M(self) -> np.ndarray:
        return matrix_from_params(self.params)

    @cached_property
    def _terms(self):
        """Bias and M as Python floats (the arithmetic of :meth:`apply`)."""
        return tuple(float(v) for v in self.bias_nT), tuple(tuple(float(v) for v in row) for row in self.M)

    def apply(self, mag_raw_nT) -> np.ndarray:
        """Calibrated reading ``b_m = b_r - bias - M b_r``; shape (3,) or (N, 3) kept.

        NaN rows (no sample) stay NaN. The input is not modified. Each component is
        ``b_i - bias_i - (M_i0 b_0 + M_i1 b_1 + M_i2 b_2)`` in this order, the same
        numbers for one reading (the streaming estimator) as for a whole record.
        """
        b_r = np.asarray(mag_raw_nT, dtype=float)
        if b_r.shape == (3,):
            return np.array(_calibrated(*b_r.tolist(), *self._terms))
        return np.stack(_calibrated(b_r[..., 0], b_r[..., 1], b_r[..., 2], *self._terms), axis=-1)

    def matrix_covariance_given_bias(self) -> tuple[np.ndarray, np.ndarray]:
        """Covariance of M's entries given the bias, and the bias variances.

        Returns ``(mcov, bias_var)``: ``mcov`` (9, 9) in M's row-major order (index
        ``3 i + j``), symmetrized, rows and columns of negative variances (round-off)
        zeroed; ``bias_var`` (3,) clipped at zero. It is the covariance of M *given the
        bias*: the part of the matrix error that is aliased with the bias (in level flight
        the z-column times the vertical field reads like a bias; the in-flight filter's
        bias and z-column errors are strongly anti-correlated) belongs to the bias, whose
        variance the estimator's residual magnetic-bias prior carries; counting it again as
        white reading noise would make the heading sigma several times too large. Without
        a usable bias covariance (not positive definite) the marginal matrix covariance.
        """
        cov = np.asarray(self.covariance, float)
        c_mm = 0.5 * (cov[3:, 3:] + cov[3:, 3:].T)
        c_mb = 0.5 * (cov[3:, :3] + cov[:3, 3:].T)
        c_bb = 0.5 * (cov[:3, :3] + cov[:3, :3].T)
        try:
            L = np.linalg.cholesky(c_bb)
            w = np.linalg.solve(L, c_mb.T)  # L^-1 C_bM
            c_mm = c_mm - w.T @ w
        except np.linalg.LinAlgError:
            pass
        mcov = np.zeros((9, 9))
        for q, (i, j) in enumerate(_M_INDEX):
            for r, (k, m) in enumerate(_M_INDEX):
                mcov[3 * i + j, 3 * k + m] = 0.5 * (c_mm[q, r] + c_mm[r, q])
        bad = np.diag(mcov) < 0.0
        mcov[bad, :] = 0.0
        mcov[:, bad] = 0.0
        return mcov, np.clip(np.diag(cov)[0:3], 0.0, None)


def _calibrated(b0, b1, b2, bias, M):
    """The calibration arithmetic on floats or arrays of the three components."""
    return (
        b0 - bias[0] - (M[0][0] * b0 + M[0][1] * b1 + M[0][2] * b2),
        b1 - bias[1] - (M[1][0] * b0 + M[1][1] * b1 + M[1][2] * b2),
        b2 - bias[2] - (M[2][0] * b0 + M[2][1] * b1 + M[2][2] * b2),
    )


def measurement_jacobian(mag_raw_nT) -> np.ndarray:
    """Jacobian ``H = d(bias + M b_r)/dx`` of the error model w.r.t. x1..x12.

    The calibrated reading is ``b_m(x) = b_r - h(x)`` with ``h(x) = x[0:3] + M(x) b_r``,
    which is *linear* in x. The paper's innovation ``z = b_m - C_nb b_IGRF`` is thus
    ``z = y - H x`` with the pseudo-measurement ``y = b_r - C_nb b_IGRF`` and
    ``H = dh/dx = -dz/dx`` (docs/calibration.md derives it)::

        H = [ I3 | diag(b_r) | [[b_y, b_z, 0,   0,   0,   0  ],
                                [0,   0,   b_z, b_x, 0,   0  ],
                                [0,   0,   0,   0,   b_x, b_y]] ]

    Parameters
    ----------
    mag_raw_nT : array_like, shape (3,) or (N, 3)
        Raw reading b_r (nT).

    Returns
    -------
    ndarray, shape (3, 12) or (N, 3, 12)
        Units nT/nT for the biases, nT per unit for the matrix entries.

    Examples
    --------
    >>> H = measurement_jacobian([1000.0, 2000.0, 3000.0])
    >>> H.shape
    (3, 12)
    >>> H[0, [0, 3, 6, 7]].tolist()   # d/dx1, d/dx4 = b_x, d/dx7 = b_y, d/dx8 = b_z
    [1.0, 1000.0, 2000.0, 3000.0]
    """
    b = np.asarray(mag_raw_nT, dtype=float)
    H = np.zeros(b.shape[:-1] + (3, N_PARAMS))
    for i in range(3):
        H[..., i, i] = 1.0
    for k, (i, j) in enumerate(_M_INDEX):
        H[..., i, 3 + k] = b[..., j]
    return H


@dataclass(frozen=True)
class PlausibleRange:
    """Bounds on plausible parameters: |bias| (nT), |scale error| and |misalignment|
    (dimensionless). :class:`sahrs.calibration.CalibrationSettings` carries the same names."""

    max_abs_bias_nT: float = 30000.0
    max_abs_scale: float = 0.3
    max_abs_misalign: float = 0.2


def plausibility_problems(params, settings=None) -> list[str]:
    """Messages for parameters outside the plausible ranges (empty if all plausible).

    ``settings``: anything with the fields of :class:`PlausibleRange` (e.g.
    :class:`sahrs.calibration.CalibrationSettings`); None: the defaults."""
    s = settings or PlausibleRange()
    p = np.asarray(params, float)
    out = []
    if p.shape != (N_PARAMS,) or not np.all(np.isfinite(p)):
        return [f"parameters must be 12 finite numbers, got {p.shape} {p}"]
    for k in range(N_PARAMS):
        if k < 3:
            bound, unit, v = s.max_abs_bias_nT, " nT", p[k]
        elif k < 6:
            bound, unit, v = s.max_abs_scale, "", p[k]
        else:
            bound, unit, v = s.max_abs_misalign, "", p[k]
        if abs(v) > bound:
            out.append(f"implausible {PARAM_NAMES[k]} = {v:.6g}{unit} (|value| must be <= {bound:g}{unit})")
    return out


def physics_problems(params, covariance, settings=None) -> list[str]:
    """Messages for a calibration that physics rules out (empty when plausible).

    The per-parameter bounds of :func:`plausibility_problems` hold for each axis;
    physics bounds the vectors and the matrix as a whole:

    * the hard iron is a vector: its length (not only each axis) must stay within
      ``max_abs_bias_nT``; 30,000 nT on each axis is 52,000 nT, the strength of the
      Earth's field itself, which no detector installation allows;
    * the soft-iron matrix ``I - M`` scales a field of any direction by its singular
      values: each within ``1 -+ max_abs_scale`` (else it shrinks or inflates the
      Earth's field beyond any installation's, or inverts an axis);
    * the covariance: a sigma larger than the plausible range of its parameter carries no
      information and breaks the estimator's noise model (``1e30 I``).
    """
    s = settings or PlausibleRange()
    p = np.asarray(params, float)
    P = np.asarray(covariance, float)
    out = []
    hard = float(np.linalg.norm(p[0:3]))
    if hard > s.max_abs_bias_nT:
        out.append(
            f"implausible hard iron: |x1..x3| = {hard:.0f} nT exceeds {s.max_abs_bias_nT:g} nT "
            "(the Earth's field is 22,000-67,000 nT)"
        )
    sv = np.linalg.svd(np.eye(3) - matrix_from_params(p), compute_uv=False)
    lo, hi = 1.0 - s.max_abs_scale, 1.0 + s.max_abs_scale
    if sv.min() < lo or sv.max() > hi:
        out.append(
            f"implausible soft iron: I - M scales the field by {sv.min():.3g}..{sv.max():.3g} "
            f"(must stay within {lo:g}..{hi:g})"
        )
    sig = np.sqrt(np.clip(np.diag(P), 0.0, None))
    bounds = np.r_[np.full(3, s.max_abs_bias_nT), np.full(3, s.max_abs_scale), np.full(6, s.max_abs_misalign)]
    loose = np.flatnonzero(sig > bounds)
    if loose.size:
        k = int(loose[0])
        unit = " nT" if k < 3 else ""
        out.append(
            f"implausible covariance: sigma of {PARAM_NAMES[k]} = {sig[k]:.3g}{unit} exceeds the plausible "
            f"range of the parameter ({bounds[k]:g}{unit})"
        )
    return out
