"""Rate propagation of the body-to-NED matrix (paper §3.1).

The attitude matrix obeys (paper §3.1, Etkin)::

    dC_bn/dt = C_bn [omega]x,      [omega]x = [[0, -r, q], [r, 0, -p], [-q, p, 0]]

with omega = (p, q, r) the body rate relative to NED: the measured gyro rate minus the
estimated bias (Earth and transport rates, below 0.02 deg/s, are absorbed by the bias
states). It is integrated once per frame (30 Hz by default, any frame rate works: the
actual time step of each frame is used) with the second-order Runge-Kutta scheme
(Heun)::

    k1 = C [w_a]x
    k2 = (C + dt k1) [w_b]x
    C+ = C + dt/2 (k1 + k2)

``w_a = w_b = omega_k`` when each gyro sample is the mean rate over the frame interval
(integrating sensors, the default), ``w_a = omega_{k-1}, w_b = omega_k`` for
instantaneous samples. With a constant rate this is ``C (I + W + W^2/2)``, ``W =
[omega]x dt``: exact to second order. After each step the matrix is re-orthonormalized
(``C <- C - C (C^T C - I) / 2``), so rounding and the third-order truncation never
accumulate into a non-rotation. Euler angles are read by the paper's formulas; nothing
in the propagation depends on them, so there is no gimbal limit (loops, vertical flight).

The compiled scalar kernels (``rk2_step``, ``orthonormalize_inplace``,
``euler_from_dcm_scalar``) are what the estimator kernel calls every frame; the numpy
function :func:`propagate` runs them over a whole record. Beside them, the compiled 3x3
helpers every kernel shares (no allocation; the outputs are caller-owned):
:func:`copy33`, :func:`matmul3`, :func:`inv3`, :func:`dcm_from_euler_into`,
:func:`correction_rotation` (the Rodrigues formula of an error-state rotation vector, with
its small-angle series) and :func:`rotation_about_axis` (the same for a unit axis and an
angle).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "propagate", "rk2_step", "orthonormalize_inplace", "euler_from_dcm_scalar", "copy33", "matmul3", "inv3",
    "dcm_from_euler_into", "rotation_about_axis", "correction_rotation",
]  # fmt: skip


@njit(cache=True, error_model="numpy")
def rk2_step(C, wa, wb, dt, out):
    """One Heun (RK2) step of ``dC/dt = C [w]x`` from rate ``wa`` to ``wb``; writes ``out``.

    Parameters
    ----------
    C : ndarray (3, 3)
        C_bn at the start of the step (not modified unless ``out is C``... it must not be).
    wa, wb : ndarray (3,)
        Body rates (rad/s) at the start and end of the step (equal for interval averages).
    dt : float
        Step (s).
    out : ndarray (3, 3)
        C_bn at the end of the step (not yet re-orthonormalized).
    """
    ax, ay, az = wa[0] * dt, wa[1] * dt, wa[2] * dt
    bx, by, bz = wb[0] * dt, wb[1] * dt, wb[2] * dt
    for i in range(3):
        c0, c1, c2 = C[i, 0], C[i, 1], C[i, 2]
        # row of k1*dt = row(C) [a]x
        k0 = c1 * az - c2 * ay
        k1 = -c0 * az + c2 * ax
        k2 = c0 * ay - c1 * ax
        # row of (C + k1 dt) [b]x dt
        d0, d1, d2 = c0 + k0, c1 + k1, c2 + k2
        m0 = d1 * bz - d2 * by
        m1 = -d0 * bz + d2 * bx
        m2 = d0 * by - d1 * bx
        out[i, 0] = c0 + 0.5 * (k0 + m0)
        out[i, 1] = c1 + 0.5 * (k1 + m1)
        out[i, 2] = c2 + 0.5 * (k2 + m2)


@njit(cache=True, error_model="numpy")
def orthonormalize_inplace(C):
    """``C <- C - C (C^T C - I) / 2`` in place (first-order nearest rotation), no allocation."""
    e00 = C[0, 0] * C[0, 0] + C[1, 0] * C[1, 0] + C[2, 0] * C[2, 0] - 1.0
    e11 = C[0, 1] * C[0, 1] + C[1, 1] * C[1, 1] + C[2, 1] * C[2, 1] - 1.0
    e22 = C[0, 2] * C[0, 2] + C[1, 2] * C[1, 2] + C[2, 2] * C[2, 2] - 1.0
    e01 = C[0, 0] * C[0, 1] + C[1, 0] * C[1, 1] + C[2, 0] * C[2, 1]
    e02 = C[0, 0] * C[0, 2] + C[1, 0] * C[1, 2] + C[2, 0] * C[2, 2]
    e12 = C[0, 1] * C[0, 2] + C[1, 1] * C[1, 2] + C[2, 1] * C[2, 2]
    for i in range(3):
        c0, c1, c2 = C[i, 0], C[i, 1], C[i, 2]
        C[i, 0] = c0 - 0.5 * (c0 * e00 + c1 * e01 + c2 * e02)
        C[i, 1] = c1 - 0.5 * (c0 * e01 + c1 * e11 + c2 * e12)
        C[i, 2] = c2 - 0.5 * (c0 * e02 + c1 * e12 + c2 * e22)


@njit(cache=True, error_model="numpy")
def euler_from_dcm_scalar(C):
    """(roll, pitch, heading) in rad by the paper's formulas (heading in [-pi, pi])."""
    s = C[2, 0]
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    return math.atan2(C[2, 1], C[2, 2]), -math.asin(s), math.atan2(C[1, 0], C[0, 0])


@njit(cache=True, error_model="numpy")
def _propagate_kernel(C0, omega, time_s, instantaneous, out):
    C = C0.copy()
    tmp = np.empty((3, 3))
    out[0] = C
    n = omega.shape[0]
    for k in range(1, n):
        dt = time_s[k] - time_s[k - 1]
        if instantaneous:
            rk2_step(C, omega[k - 1], omega[k], dt, tmp)
        else:
            rk2_step(C, omega[k], omega[k], dt, tmp)
        orthonormalize_inplace(tmp)
        C[:, :] = tmp
        out[k] = C


def propagate(C0, omega_b, time_s, sampling: str = "average") -> np.ndarray:
    """Propagate ``C_bn`` over a record of body rates (paper §3.1).

    Parameters
    ----------
    C0 : array_like (3, 3)
        C_bn at ``time_s[0]``.
    omega_b : array_like (N, 3)
        Body rates relative to NED (rad/s), e.g. measured rates minus bias. Row 0 is
        used only with ``sampling="instantaneous"``.
    time_s : array_like (N,)
        Strictly increasing times (s); any spacing.
    sampling : {"average", "instantaneous"}
        ``average``: row k is the mean rate over (t[k-1], t[k]]; ``instantaneous``:
        the rate at t[k].

    Returns
    -------
    ndarray (N, 3, 3)
        C_bn at each time.

    Examples
    --------
    One second of 0.1 rad/s yaw rate at 30 Hz turns the heading by 0.1 rad:

    >>> C = propagate(np.eye(3), np.tile([0.0, 0.0, 0.1], (31, 1)), np.arange(31) / 30.0)
    >>> round(float(np.degrees(np.arctan2(C[-1, 1, 0], C[-1, 0, 0]))), 3)
    5.73
    """
    C0 = np.ascontiguousarray(C0, dtype=float)
    omega = np.ascontiguousarray(omega_b, dtype=float)
    t = np.ascontiguousarray(time_s, dtype=float)
    if C0.shape != (3, 3):
        raise ValueError(f"C0 must be (3, 3), got {C0.shape}")
    if omega.ndim != 2 or omega.shape[1] != 3 or omega.shape[0] != t.shape[0]:
        raise ValueError(f"omega_b must be (N, 3) with N = len(time_s), got {omega.shape} and {t.shape}")
    if sampling not in ("average", "instantaneous"):
        raise ValueError(f"sampling must be 'average' or 'instantaneous', not {sampling!r}")
    if t.shape[0] > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("time_s must be strictly increasing")
    out = np.empty((t.shape[0], 3, 3))
    if t.shape[0]:
        _propagate_kernel(C0, omega, t, sampling == "instantaneous", out)
    return out


# ------------------------------------------------------------------ compiled 3x3 helpers


@njit(cache=True, error_model="numpy")
def copy33(src, dst):
    """dst[:, :] = src for 3 x 3 (explicit loops: no broadcasting machinery to compile)."""
    for i in range(3):
        for j in range(3):
            dst[i, j] = src[i, j]


@njit(cache=True, error_model="numpy")
def matmul3(A, B, out):
    """out = A B for 3 x 3 (out must not alias A or B)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, error_model="numpy")
def inv3(A, out):
    """out = A^-1 by the adjugate; False (out untouched) when |det A| < 1e-14."""
    det = (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )
    if abs(det) < 1e-14:
        return False
    out[0, 0] = (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) / det
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) / det
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) / det
    out[1, 0] = (A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]) / det
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) / det
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) / det
    out[2, 0] = (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]) / det
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) / det
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) / det
    return True


@njit(cache=True, error_model="numpy")
def dcm_from_euler_into(roll, pitch, heading, C):
    """C_bn of ZYX Euler angles (:func:`sahrs.rotation.dcm_from_euler`), written into C."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(heading), math.sin(heading)
    C[0, 0] = ct * cp
    C[0, 1] = sf * st * cp - cf * sp
    C[0, 2] = cf * st * cp + sf * sp
    C[1, 0] = ct * sp
    C[1, 1] = sf * st * sp + cf * cp
    C[1, 2] = cf * st * sp - sf * cp
    C[2, 0] = -st
    C[2, 1] = sf * ct
    C[2, 2] = cf * ct


@njit(cache=True, error_model="numpy")
def rotation_about_axis(x, y, z, angle, R):
    """Rotation matrix by ``angle`` about the unit axis (x, y, z), into R: the Rodrigues
    formula of :func:`correction_rotation` for the rotation vector ``-angle (x, y, z)``.
    """
    correction_rotation(-angle * x, -angle * y, -angle * z, R)


@njit(cache=True, error_model="numpy")
def correction_rotation(x0, x1, x2, R):
    """R = exp(-[x]x) for the attitude error state x (Rodrigues, series below 1e-4 rad).

    Its first-order form is the paper's correction matrix ``I - [x]x``
    (:func:`sahrs.rotation.small_rotation_paper`); the exact rotation keeps C orthonormal
    also for the large corrections of the initialization (the difference is second
    order: below 1e-6 rad for |x| < 1e-3).
    """
    th2 = x0 * x0 + x1 * x1 + x2 * x2
    if th2 < 1e-8:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    # R = I - a K + b K^2, K = [x]x ; K^2 = x x^T - th2 I
    R[0, 0] = 1.0 + b * (x0 * x0 - th2)
    R[1, 1] = 1.0 + b * (x1 * x1 - th2)
    R[2, 2] = 1.0 + b * (x2 * x2 - th2)
    R[0, 1] = a * x2 + b * x0 * x1
    R[1, 0] = -a * x2 + b * x0 * x1
    R[0, 2] = -a * x1 + b * x0 * x2
    R[2, 0] = a * x1 + b * x0 * x2
    R[1, 2] = a * x0 + b * x1 * x2
    R[2, 1] = -a * x0 + b * x1 * x2
