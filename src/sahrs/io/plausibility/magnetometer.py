"""Plausibility of the magnetic detector's axes: handedness, axis signs and the dip.

Part of :mod:`sahrs.io.plausibility` (the table of checks is there).
"""

from __future__ import annotations

import math

import numpy as np

from sahrs.data import SensorData
from sahrs.io.plausibility._common import Finding, _integral
from sahrs.rotation import skew


# ----------------------------------------------------------------------- magnetometer


_SIGNS = [np.array(p, float) for p in ((1, 1, 1), (-1, 1, 1), (1, -1, 1), (1, 1, -1))]
_CYCLIC = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


def _mag_kinematics(s: SensorData, t: np.ndarray, span_s: float = 10.0):
    """Residual of the body field's rotation with the gyros, per sign pattern of the axes.

    A constant field seen from rotating body axes obeys db/dt = b x omega. With a hard
    iron h and a gyro bias d (omega = omega_m - d), over a window of length T:
    db - int(b_m x omega_m) = W x h + d x S + c T, with W = int omega_m, S = int b_m and c
    a constant (-h x d, second order): least squares for (h, d, c) over all windows. The
    fraction of db left unexplained is small for the right handedness and of order one
    for a left-handed triad (one axis's sign flipped). Returns (fractions per sign
    pattern, hard iron (4, 3) fitted with each pattern) or None when the record does not turn.
    """
    mag = np.asarray(s.mag_b_nT, float)
    ok = np.isfinite(mag).all(axis=1)
    if np.count_nonzero(ok) < 100:
        return None
    tm = t[ok]
    w = np.asarray(s.gyro_b, float)

    def integral(x):
        return _integral(x, t)

    def between(c):
        return np.array([np.interp(tm[ends], t, c[:, a]) - np.interp(tm[starts], t, c[:, a])
                         for a in range(c.shape[1])]).T

    starts = np.searchsorted(tm, tm[0] + np.arange(0.0, tm[-1] - tm[0] - span_s, span_s / 2))
    ends = np.searchsorted(tm, tm[starts] + span_s)
    keep = ends < tm.shape[0]
    starts, ends = starts[keep], ends[keep]
    if starts.shape[0] < 20:
        return None
    mag_ok = mag[ok]
    b_all = np.column_stack([np.interp(t, tm, mag_ok[:, a]) for a in range(3)])
    W = between(integral(w))
    # windows where the field turned in body axes (the gyro integral alone would count their bias)
    b0, b1 = mag_ok[starts], mag_ok[ends]
    cos_turn = np.einsum("nj,nj->n", b0, b1) / (np.linalg.norm(b0, axis=1) * np.linalg.norm(b1, axis=1))
    turning = cos_turn < math.cos(math.radians(1.0))  # a standard-rate turn turns it by ~4 deg in 10 s
    if np.count_nonzero(turning) < 20:
        return None
    starts, ends, W = starts[turning], ends[turning], W[turning]
    T = tm[ends] - tm[starts]
    # the integrals are linear in the signs: b_i w_j and b_i integrated once for all patterns
    # ((b s) x w)_i = s_j b_j w_k - s_k b_k w_j for (i, j, k) cyclic
    P = between(integral(np.column_stack([b_all[:, j] * w[:, k] for _, j, k in _CYCLIC]
                                         + [b_all[:, k] * w[:, j] for _, j, k in _CYCLIC])))
    S_all = between(integral(b_all))
    db_all = mag_ok[ends] - mag_ok[starts]
    fractions, irons, biases = [], [], []
    for sign in _SIGNS:
        I = np.column_stack([sign[j] * P[:, i] - sign[k] * P[:, 3 + i] for i, j, k in _CYCLIC])
        S = S_all * sign
        db = db_all * sign
        r = db - I
        # r = [W]x h - [S]x d + T c
        J = np.concatenate([skew(W), -skew(S), T[:, None, None] * np.eye(3)[None]], axis=2)
        x, *_ = np.linalg.lstsq(J.reshape(-1, 9), r.reshape(-1), rcond=None)
        res = r - J @ x
        fractions.append(float(np.sum(res * res) / max(float(np.sum(db * db)), 1e-300)))
        irons.append(x[:3] * sign)  # in the detector's axes as given
        biases.append(x[3:6])
    return np.array(fractions), np.array(irons), np.array(biases)


def _mag(s: SensorData, t: np.ndarray):
    """(findings, gyro bias (3,) rad/s or None): the triad's handedness and axis signs, and
    the gyro bias of the right-handed fit where the field turns as the gyros say (for
    :func:`_tas_gyros`)."""
    got = _mag_kinematics(s, t)
    if got is None:
        return _dip(s, np.zeros(3)), None
    frac, irons, biases = got
    from sahrs.calibration.inflight import CalibrationSettings

    max_iron = CalibrationSettings().max_abs_bias_nT  # the calibration file's bound on the hard iron
    size = np.linalg.norm(irons, axis=1)
    best = int(np.argmin(frac))
    # a hard iron beyond any installation's is itself a sign that the triad is wrong
    implausible = size[0] > max_iron and size[best] <= max_iron
    clearer = frac[best] < frac[0] / 20.0 or (implausible and frac[best] < frac[0] / 4.0)
    if best != 0 and frac[0] > 0.005 and clearer:
        axis = "xyz"[best - 1]
        return [Finding((f"mag_{axis}_nT",), (
            f"columns mag_x_nT, mag_y_nT, mag_z_nT: the measured field does not turn with the gyros as a "
            f"right-handed triad does ({100 * frac[0]:.2g}% of its change unexplained, with a hard iron of "
            f"{size[0]:.0f} nT; with mag_{axis}_nT negated {100 * frac[best]:.2g}%, {size[best]:.0f} nT): is the "
            f"sign of mag_{axis}_nT flipped? sahrs reads the detector in body axes x forward, y right, z down"),
            float(frac[0]))], None
    bias = biases[0] if frac[0] < 0.005 else None
    return _dip(s, irons[0] if size[0] <= max_iron else np.zeros(3)), bias


def _dip(s: SensorData, h: np.ndarray) -> list[Finding]:
    """The field's dip below the horizon (from the load factor's vertical) has the IGRF sign."""
    mag = np.asarray(s.mag_b_nT, float) - h
    n_b = np.asarray(s.load_factor_b, float)
    ok = np.isfinite(mag).all(axis=1) & np.isfinite(n_b).all(axis=1) & np.isfinite(s.lat) & np.isfinite(s.lon)
    ok &= np.isfinite(s.decimal_year)
    if np.count_nonzero(ok) < 100:
        return []
    nn = np.linalg.norm(n_b, axis=1)
    calm = ok & (np.abs(nn - 1.0) < 0.1) & (np.linalg.norm(np.asarray(s.gyro_b, float), axis=1) < math.radians(5))
    if np.count_nonzero(calm) < 100:
        return []
    k = np.flatnonzero(calm)
    sin_dip = float(np.median(np.einsum("nj,nj->n", mag[k], n_b[k]) / (np.linalg.norm(mag[k], axis=1) * nn[k])))
    from sahrs.igrf import field_ned_point

    j = k[k.shape[0] // 2]
    alt = float(s.baro_alt_m[j]) if np.isfinite(s.baro_alt_m[j]) else 0.0
    f = np.asarray(field_ned_point(float(s.lat[j]), float(s.lon[j]), alt, float(s.decimal_year[j])), float)
    expected = float(f[2] / np.linalg.norm(f))
    if abs(expected) > 0.5 and sin_dip * expected < 0 and abs(sin_dip - expected) > 0.8:
        dip_deg = math.degrees(math.asin(max(-1.0, min(1.0, sin_dip))))
        return [Finding(("mag_x_nT", "mag_y_nT", "mag_z_nT"), (
            f"columns mag_x_nT, mag_y_nT, mag_z_nT: the field dips {dip_deg:.0f} deg "
            f"below the horizon where IGRF says {math.degrees(math.asin(expected)):.0f} deg: are all three "
            "axes' signs reversed (or the z axis)? sahrs reads the detector in body axes x forward, y right, "
            "z down"), sin_dip)]
    return []
