"""Attitude mathematics: direction cosine matrices, Euler angles, small rotations.

Conventions are those of :mod:`sahrs` (``C_bn`` maps body to NED, ZYX Euler angles).
All functions accept a single item or a stack: vectors (3,) or (N, 3), matrices
(3, 3) or (N, 3, 3), angles scalar or (N,); outputs keep the input's rank. Inputs
are never modified.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "wrap_pi",
    "wrap_angle",
    "wrap_2pi",
    "skew",
    "dcm_from_euler",
    "down_in_body",
    "euler_from_dcm",
    "dcm_from_rotvec",
    "rotvec_from_dcm",
    "rotation_angle",
    "orthonormalize",
    "small_rotation_paper",
]


def wrap_pi(angle):
    """Wrap angles to [-pi, pi).

    >>> float(wrap_pi(3 * np.pi / 2))
    -1.5707963267948966
    """
    angle = np.asarray(angle, dtype=float)
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True, error_model="numpy")
def wrap_angle(a):
    """Wrap one angle to [-pi, pi): :func:`wrap_pi` for a scalar, compiled (kernels)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_2pi(angle):
    """Wrap angles to [0, 2 pi) (headings)."""
    angle = np.asarray(angle, dtype=float)
    return angle % (2.0 * np.pi)


def skew(v):
    """Cross-product matrix: ``skew(a) @ b == cross(a, b)``.

    Parameters
    ----------
    v : array_like, shape (3,) or (N, 3)

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1] = -z
    out[..., 0, 2] = y
    out[..., 1, 0] = z
    out[..., 1, 2] = -x
    out[..., 2, 0] = -y
    out[..., 2, 1] = x
    return out


def dcm_from_euler(roll, pitch, heading):
    """Body-to-NED matrix ``C_bn`` from ZYX Euler angles (rad).

    ``C_bn = Rz(heading) @ Ry(pitch) @ Rx(roll)``.

    Parameters
    ----------
    roll, pitch, heading : float or array_like, shape (N,)

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)

    >>> C = dcm_from_euler(0.1, -0.2, 2.0)
    >>> np.allclose(euler_from_dcm(C), (0.1, -0.2, 2.0))
    True
    """
    roll, pitch, heading = np.broadcast_arrays(
        np.asarray(roll, float), np.asarray(pitch, float), np.asarray(heading, float)
    )
    cf, sf = np.cos(roll), np.sin(roll)
    ct, st = np.cos(pitch), np.sin(pitch)
    cp, sp = np.cos(heading), np.sin(heading)
    C = np.empty(roll.shape + (3, 3))
    C[..., 0, 0] = ct * cp
    C[..., 0, 1] = sf * st * cp - cf * sp
    C[..., 0, 2] = cf * st * cp + sf * sp
    C[..., 1, 0] = ct * sp
    C[..., 1, 1] = sf * st * sp + cf * cp
    C[..., 1, 2] = cf * st * sp - sf * cp
    C[..., 2, 0] = -st
    C[..., 2, 1] = sf * ct
    C[..., 2, 2] = cf * ct
    return C


def down_in_body(roll, pitch):
    """The NED down axis in body axes: the last row of :func:`dcm_from_euler`,
    ``(-sin(pitch), sin(roll) cos(pitch), cos(roll) cos(pitch))`` (heading drops out).

    Parameters
    ----------
    roll, pitch : float or array_like, shape (N,)

    Returns
    -------
    ndarray, shape (3,) or (N, 3)

    >>> np.allclose(down_in_body(0.3, -0.2), dcm_from_euler(0.3, -0.2, 1.0)[2])
    True
    """
    roll, pitch = np.broadcast_arrays(np.asarray(roll, float), np.asarray(pitch, float))
    ct = np.cos(pitch)
    return np.stack([-np.sin(pitch), np.sin(roll) * ct, np.cos(roll) * ct], axis=-1)


def euler_from_dcm(C_bn):
    """ZYX Euler angles (roll, pitch, heading) in rad from ``C_bn`` (paper §3.1).

    Heading is returned in [-pi, pi); use :func:`wrap_2pi` for 0-360 displays.
    The argument of asin is clipped to [-1, 1] so that rounding never yields NaN.

    Returns
    -------
    roll, pitch, heading : float or ndarray, shape (N,)
    """
    C = np.asarray(C_bn, dtype=float)
    roll = np.arctan2(C[..., 2, 1], C[..., 2, 2])
    pitch = -np.arcsin(np.clip(C[..., 2, 0], -1.0, 1.0))
    heading = np.arctan2(C[..., 1, 0], C[..., 0, 0])
    return roll, pitch, heading


def dcm_from_rotvec(rv):
    """Rotation matrix ``exp(skew(rv))`` (Rodrigues), shape (3, 3) or (N, 3, 3)."""
    rv = np.asarray(rv, dtype=float)
    theta = np.linalg.norm(rv, axis=-1)[..., None, None]
    K = skew(rv)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + a * K + b * (K @ K)


def rotvec_from_dcm(C):
    """Rotation vector of a rotation matrix (inverse of :func:`dcm_from_rotvec`)."""
    C = np.asarray(C, dtype=float)
    cos_t = np.clip((np.trace(C, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos_t)
    v = np.stack(
        [C[..., 2, 1] - C[..., 1, 2], C[..., 0, 2] - C[..., 2, 0], C[..., 1, 0] - C[..., 0, 1]],
        axis=-1,
    )
    s = np.sin(theta)
    small = s < 1e-6
    factor = np.where(small, 0.5 + theta**2 / 12.0, theta / (2.0 * np.where(small, 1.0, s)))
    rv = v * factor[..., None]
    # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
    near_pi = small & (theta > 1.0)
    if np.any(near_pi):
        B = (C + np.swapaxes(C, -1, -2)) / 2.0 - np.eye(3) * cos_t[..., None, None]
        Bs = np.broadcast_to(B, C.shape)[near_pi] if C.ndim == 3 else B[None]
        axes = []
        for Bi in Bs:
            k = int(np.argmax(np.diag(Bi)))
            axis = Bi[k] / np.sqrt(max(Bi[k, k], 1e-300))
            axes.append(axis / np.linalg.norm(axis) * np.pi)
        if C.ndim == 3:
            rv = rv.copy()
            rv[near_pi] = np.array(axes)
        else:
            rv = np.array(axes[0])
    return rv


def rotation_angle(C_a, C_b):
    """Angle (rad) of the rotation between two attitudes, ``|rotvec(C_a^T C_b)|``.

    Defined everywhere, including vertical flight where Euler roll and heading are not.
    """
    C_a = np.asarray(C_a, dtype=float)
    C_b = np.asarray(C_b, dtype=float)
    D = np.swapaxes(C_a, -1, -2) @ C_b
    cos_t = np.clip((np.trace(D, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    # acos is ill-conditioned near 0: use atan2 of the antisymmetric part instead.
    v = np.stack(
        [D[..., 2, 1] - D[..., 1, 2], D[..., 0, 2] - D[..., 2, 0], D[..., 1, 0] - D[..., 0, 1]],
        axis=-1,
    )
    sin_t = np.linalg.norm(v, axis=-1) / 2.0
    return np.arctan2(sin_t, cos_t)


def orthonormalize(C):
    """Nearest rotation matrix by one symmetric correction step.

    ``C <- C - 0.5 * C (C^T C - I)``: first-order exact, the standard strapdown
    re-orthonormalization applied every frame (errors there are ~1e-12).
    """
    C = np.asarray(C, dtype=float)
    E = np.swapaxes(C, -1, -2) @ C - np.eye(3)
    return C - 0.5 * C @ E


def small_rotation_paper(x):
    """The paper's attitude correction matrix (§3.1) for a small body-axis angle ``x``.

    ``C_bn_new = C_bn @ small_rotation_paper(x)`` with
    ``[[1, x3, -x2], [-x3, 1, x1], [x2, -x1, 1]] = I - skew(x)``.
    Note the sign: the paper's matrix is ``I - [x]x``, i.e. ``x`` rotates the body
    frame by ``-x``; see ``docs/design.md`` ("attitude error state") for why the
    estimator's Jacobians use exactly this matrix. The result is re-orthonormalized
    by the caller.
    """
    x = np.asarray(x, dtype=float)
    return np.eye(3) - skew(x)
