"""JSBSim truth flights: conventions, truth consistency, scenarios.

The authority is JSBSim itself (its integrated attitude, velocities, air data); the
tests check that the Trajectory built from it obeys the kinematics sahrs relies on:
integrating ``omega_nb_b`` reproduces JSBSim's attitude, ``hdot = -v_down``, air data
are relative to the air mass, and the paper's equation of motion (§3.2)
``V_dot = C_nb [0 0 g] - n g - omega x V`` holds within its approximations.
Unit tests fly short pieces (tens of seconds); full scenarios are acceptance tests.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import deg
from sahrs.errors import InputError
from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, rotation_angle

jsbsim = pytest.importorskip("jsbsim")

from sahrs.bench import jsbsim_flight as jf  # noqa: E402
from sahrs.bench.trajectory import Trajectory  # noqa: E402

G0 = 9.80665
OMEGA_IE = 7.292115e-5  # JSBSim's Earth rotation rate (rad/s)


# ----------------------------------------------------------------------------- helpers
def attitude_drift(tr: Trajectory, rates: np.ndarray) -> np.ndarray:
    """Rotation angle between JSBSim's attitude and the integral of ``rates`` (rad, per frame)."""
    C_true = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    dt = np.diff(tr.time_s)
    steps = dcm_from_rotvec(rates[1:] * dt[:, None])
    C = C_true[0].copy()
    err = np.zeros(len(tr))
    for k in range(1, len(tr)):
        C = C @ steps[k - 1]
        err[k] = rotation_angle(C, C_true[k])
    return err


def eom_residual(tr: Trajectory, omega: np.ndarray) -> np.ndarray:
    """Paper §3.2 equation of motion, residual per frame interval (m/s^2), still air.

    ``V`` is the body-axis velocity (relative to the air = ground velocity in still air);
    ``dV/dt`` by differences of frames, the right side on the interval (gravity and
    ``omega x V`` at the interval midpoint, the interval-averaged load factor).
    """
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    V = np.einsum("nji,nj->ni", C, tr.vel_n_m_s)
    dt = np.diff(tr.time_s)[:, None]
    g_b = np.einsum("nji,j->ni", C, np.array([0.0, 0.0, G0]))
    lhs = (V[1:] - V[:-1]) / dt
    rhs = (0.5 * (g_b[1:] + g_b[:-1]) - tr.load_factor_b[1:] * G0
           - np.cross(omega[1:], 0.5 * (V[1:] + V[:-1])))
    return lhs - rhs


@pytest.fixture(scope="module")
def calm_piece():
    return jf.fly("calm", 3, duration_s=40.0)


@pytest.fixture(scope="module")
def hard_piece():
    # the first hard turn of seed 0 starts within 80 s; 110 s includes its 6-7 g part
    return jf.fly("hard", 0, duration_s=110.0)


# ------------------------------------------------------------------------- arguments
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(scenario="aerobatics", seed=0), "unknown scenario"),
        (dict(scenario="calm", seed=-1), "seed"),
        (dict(scenario="calm", seed=1.5), "seed"),
        (dict(scenario="calm", seed=0, duration_s=float("nan")), "duration_s"),
        (dict(scenario="calm", seed=0, duration_s=-5.0), "duration_s"),
        (dict(scenario="calm", seed=0, lat_deg=95.0), "lat_deg"),
        (dict(scenario="calm", seed=0, alt_m=100.0), "alt_m"),
        (dict(scenario="calm", seed=0, frame_rate_hz=0.0), "frame_rate_hz"),
        (dict(scenario="calm", seed=0, substeps=0), "substeps"),
        (dict(scenario="calm", seed=0, frame_rate_hz=10.0, substeps=2), "below 60 Hz"),
        (dict(scenario="calm", seed=0, duration_s=2.0, progress="yes"), "progress"),
    ],
)
def test_bad_arguments_raise_input_error(kwargs, match):
    with pytest.raises(InputError, match=match):
        jf.fly(**kwargs)


# -------------------------------------------------------------------------- structure
def test_trajectory_shapes_and_sampling(calm_piece):
    tr = calm_piece
    n = len(tr)
    assert n == 40 * 30 + 1
    np.testing.assert_allclose(np.diff(tr.time_s), 1.0 / 30.0, rtol=1e-12)
    for name in ("omega_ib_b", "omega_nb_b", "load_factor_b", "vel_n_m_s"):
        assert getattr(tr, name).shape == (n, 3)
    for name in ("roll", "pitch", "heading", "tas_m_s", "alpha", "beta", "alt_m", "lat", "lon"):
        arr = getattr(tr, name)
        assert arr.shape == (n,) and np.all(np.isfinite(arr))
    assert np.all((tr.heading >= 0) & (tr.heading < 2 * np.pi))
    assert set(tr.segment) == {"calm"}
    assert tr.meta["scenario"] == "calm" and tr.meta["seed"] == 3
    assert tr.meta["integration_hz"] == pytest.approx(120.0)
    assert abs(math.degrees(tr.lat[0]) - 58.4) < 1e-9 and abs(math.degrees(tr.lon[0]) - 15.6) < 1e-9


def test_meta_is_json_and_names_the_maneuvers(hard_piece):
    import json

    meta = json.loads(json.dumps(hard_piece.meta))
    names = [m["name"] for m in meta["maneuvers"]]
    assert names[:3] == ["Cruise", "Setup", "HardTurn"]
    assert set(meta["ranges"]) == {"all", "calm", "hard"}
    assert meta["ranges"]["hard"]["nz_g"][1] > 6.0


def test_other_frame_rate():
    tr = jf.fly("calm", 1, duration_s=20.0, frame_rate_hz=50.0)
    assert len(tr) == 1001 and tr.meta["integration_hz"] == pytest.approx(150.0)
    assert attitude_drift(tr, tr.omega_nb_b).max() < 1e-4 * deg


def test_same_seed_same_flight_other_seed_other_flight(calm_piece):
    again = jf.fly("calm", 3, duration_s=40.0)
    np.testing.assert_array_equal(again.roll, calm_piece.roll)
    np.testing.assert_array_equal(again.load_factor_b, calm_piece.load_factor_b)
    other = jf.fly("calm", 4, duration_s=5.0)
    assert abs(other.heading[0] - calm_piece.heading[0]) > 1e-3


def test_turbulence_is_seeded():
    a = jf.fly("mixed", 3, duration_s=40.0)
    b = jf.fly("mixed", 3, duration_s=40.0)
    assert a.meta["turbulence"] and a.meta["turb_severity"] >= 2
    np.testing.assert_array_equal(a.beta, b.beta)
    np.testing.assert_array_equal(a.load_factor_b, b.load_factor_b)
    # turbulence is really there: load factor and sideslip vary in "level" flight
    assert np.abs(a.load_factor_b[:, 2] - 1.0).max() > 0.1


def test_progress_callable_reaches_one():
    seen = []
    jf.fly("calm", 0, duration_s=5.0, progress=seen.append)
    assert seen and seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:]))


def test_progress_bar_runs(capfd):
    pytest.importorskip("tqdm")
    tr = jf.fly("calm", 0, duration_s=3.0, progress=True)
    assert len(tr) == 91
    assert "JSBSim flight" in capfd.readouterr().err


def test_jsbsim_output_is_silent_and_the_logger_restored(capfd):
    import os

    before_env = os.environ.get("JSBSIM_DEBUG")
    before_logger = type(jsbsim.get_logger())
    jf.fly("calm", 0, duration_s=2.0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert os.environ.get("JSBSIM_DEBUG") == before_env
    assert type(jsbsim.get_logger()) is before_logger


# ------------------------------------------------------------ conventions and truth
def test_trimmed_level_flight_load_factor(calm_piece):
    """Level 1 g flight at the start: n = (-sin theta, 0, +1) (sign convention)."""
    tr = calm_piece
    k = slice(0, 15)  # first half second: still the trimmed state
    np.testing.assert_allclose(tr.load_factor_b[k, 2], 1.0, atol=0.01)
    np.testing.assert_allclose(tr.load_factor_b[k, 0], -np.sin(tr.pitch[k]), atol=0.01)
    np.testing.assert_allclose(tr.load_factor_b[k, 1], 0.0, atol=0.01)


@pytest.mark.parametrize("piece", ["calm_piece", "hard_piece"])
def test_integrated_rates_reproduce_jsbsim_attitude(piece, request):
    tr = request.getfixturevalue(piece)
    err = attitude_drift(tr, tr.omega_nb_b)
    # measured: calm 40 s ~3e-6 deg, hard 110 s (6-7 g turn) ~1e-3 deg
    assert err.max() < (1e-4 * deg if piece == "calm_piece" else 0.005 * deg)


def test_rates_earth_and_transport_terms(calm_piece):
    """omega_ib - omega_nb = C_nb (omega_ie + omega_en): Earth rate plus transport rate."""
    tr = calm_piece
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    w_ie_n = OMEGA_IE * np.stack([np.cos(tr.lat), 0 * tr.lat, -np.sin(tr.lat)], axis=-1)
    w_en_n = jf.transport_rate_n(tr.lat, tr.alt_m, tr.vel_n_m_s[:, 0], tr.vel_n_m_s[:, 1])
    expected = np.einsum("nji,nj->ni", C, w_ie_n + w_en_n)
    diff = tr.omega_ib_b - tr.omega_nb_b
    # interval means vs. the mean of the terms at the interval ends (second order)
    np.testing.assert_allclose(diff[1:], 0.5 * (expected[1:] + expected[:-1]), atol=1e-8)
    assert np.abs(diff).max() > 3e-5  # the terms are really there (Earth rate ~7e-5)
    # integrating the gyro rate instead drifts by the Earth rate (~15 deg/h)
    drift = attitude_drift(tr, tr.omega_ib_b)[-1]
    assert 0.5 * OMEGA_IE * 40 < drift < 1.5 * (OMEGA_IE + 5e-5) * 40


def test_hdot_is_minus_v_down_and_the_altitude_rate(calm_piece):
    tr = calm_piece
    np.testing.assert_allclose(tr.alt_rate_m_s, -tr.vel_n_m_s[:, 2], atol=1e-9)
    dt = tr.time_s[1] - tr.time_s[0]
    fd = (tr.alt_m[2:] - tr.alt_m[:-2]) / (2 * dt)
    np.testing.assert_allclose(fd, tr.alt_rate_m_s[1:-1], atol=0.01)


def test_air_data_in_still_air_match_body_velocity(hard_piece):
    tr = hard_piece
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    V = np.einsum("nji,nj->ni", C, tr.vel_n_m_s)
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), tr.tas_m_s, rtol=1e-9)
    np.testing.assert_allclose(np.arctan2(V[:, 2], V[:, 0]), tr.alpha, atol=1e-9)
    np.testing.assert_allclose(np.arcsin(V[:, 1] / tr.tas_m_s), tr.beta, atol=1e-9)


def test_air_data_are_relative_to_the_air_with_wind():
    tr = jf.fly("calm", 5, duration_s=45.0, wind=True)
    wind = np.array([tr.meta["wind_n_m_s"], tr.meta["wind_e_m_s"], 0.0])
    assert np.linalg.norm(wind) >= 10.0
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    ca, sa, cb, sb = np.cos(tr.alpha), np.sin(tr.alpha), np.cos(tr.beta), np.sin(tr.beta)
    v_air_b = tr.tas_m_s[:, None] * np.stack([ca * cb, sb, sa * cb], axis=-1)
    v_air_n = np.einsum("nij,nj->ni", C, v_air_b)
    after_ramp = tr.time_s > 31.0  # wind ramped in over 30 s after the trim
    np.testing.assert_allclose(tr.vel_n_m_s[after_ramp] - v_air_n[after_ramp],
                               np.broadcast_to(wind, v_air_n[after_ramp].shape), atol=1e-6)
    # in a steady wind the paper's equation holds for the air-relative velocity as for
    # the ground velocity: the wind seen in body axes turns at -omega x w_b, which is
    # exactly the omega x V term of the difference
    k = np.nonzero(after_ramp)[0]
    dt = tr.time_s[1] - tr.time_s[0]
    g_b = np.einsum("nji,j->ni", C, np.array([0.0, 0.0, G0]))

    def residual(V):
        lhs = (V[k[1:]] - V[k[:-1]]) / dt
        rhs = (0.5 * (g_b[k[1:]] + g_b[k[:-1]]) - tr.load_factor_b[k[1:]] * G0
               - np.cross(tr.omega_ib_b[k[1:]], 0.5 * (V[k[1:]] + V[k[:-1]])))
        return np.sqrt(((lhs - rhs) ** 2).mean(axis=0))

    V_ground_b = np.einsum("nji,nj->ni", C, tr.vel_n_m_s)
    assert np.all(residual(v_air_b) < 0.03)  # measured ~(0.0002, 0.013, 0.003) m/s^2
    np.testing.assert_allclose(residual(v_air_b), residual(V_ground_b), atol=1e-3)


@pytest.mark.parametrize("piece", ["calm_piece", "hard_piece"])
def test_paper_equation_of_motion_holds(piece, request):
    """V_dot = C_nb [0 0 g] - n g - omega x V (paper §3.2), with the gyro rate as omega.

    Approximations: flat non-rotating Earth and g = g0. The residual is the Earth-rate
    (Coriolis) and gravity-model terms, ~0.01-0.04 m/s^2, plus the frame differencing in
    maneuvers; the terms themselves are 10-70 m/s^2 in hard flight.
    """
    tr = request.getfixturevalue(piece)
    res = eom_residual(tr, tr.omega_ib_b)
    rms = np.sqrt((res**2).mean(axis=0))
    assert np.all(rms < 0.05), rms
    assert np.abs(res).max() < (0.06 if piece == "calm_piece" else 0.6)
    if piece == "hard_piece":
        assert tr.load_factor_b[:, 2].max() > 6.0


def normal_gravity(lat, alt_m):
    """WGS84 normal gravity (Somigliana, with the second-order free-air term), m/s^2."""
    s2 = np.sin(lat) ** 2
    g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - 0.00669437999013 * s2)
    a, f, m = 6378137.0, 1 / 298.257223563, 0.00344978600308
    return g0 * (1 - 2 / a * (1 + f + m - 2 * f * s2) * alt_m + 3 / a**2 * alt_m**2)


def test_paper_equation_residual_is_the_neglected_earth_terms(calm_piece):
    """Adding what §3.2 neglects (Earth rate, local gravity) removes its residual.

    Exact for Earth-relative V in body axes: ``V_dot = C_nb g_n - n g0 - (omega_ib +
    C_nb omega_ie) x V``. The paper's form drops ``C_nb omega_ie x V`` (Coriolis) and
    uses g0 for the local normal gravity.
    """
    tr = calm_piece
    C = dcm_from_euler(tr.roll, tr.pitch, tr.heading)
    w_ie_b = np.einsum("nji,nj->ni", C, OMEGA_IE * np.stack(
        [np.cos(tr.lat), 0 * tr.lat, -np.sin(tr.lat)], axis=-1))
    g = normal_gravity(tr.lat, tr.alt_m)
    # exact form = paper form + (g - g0) C_nb e_z - (C_nb omega_ie) x V
    V = np.einsum("nji,nj->ni", C, tr.vel_n_m_s)
    extra = (np.einsum("nji,j->ni", C, np.array([0.0, 0.0, 1.0])) * (g - G0)[:, None]
             - np.cross(w_ie_b, V))
    paper = eom_residual(tr, tr.omega_ib_b)
    exact = paper - 0.5 * (extra[1:] + extra[:-1])
    rms_paper = np.sqrt((paper**2).mean(axis=0))
    rms_exact = np.sqrt((exact**2).mean(axis=0))
    assert np.all(rms_exact < 0.003), rms_exact  # measured ~(0.0006, 0.0003, 0.0009)
    assert rms_paper[1] > 10 * rms_exact[1]  # the Coriolis term dominates the paper's residual


def test_position_is_geodetic(calm_piece):
    """lat/lon rates = NED velocity over the WGS84 radii of curvature (geodetic, not geocentric)."""
    tr = calm_piece
    dt = tr.time_s[1] - tr.time_s[0]
    w = np.sqrt(1 - 6.69437999014e-3 * np.sin(tr.lat) ** 2)
    M = 6378137.0 * (1 - 6.69437999014e-3) / w**3
    N = 6378137.0 / w
    lat_rate = (tr.lat[2:] - tr.lat[:-2]) / (2 * dt)
    lon_rate = (tr.lon[2:] - tr.lon[:-2]) / (2 * dt)
    v_n, v_e = tr.vel_n_m_s[1:-1, 0], tr.vel_n_m_s[1:-1, 1]
    h, lat = tr.alt_m[1:-1], tr.lat[1:-1]
    # relative accuracy 1e-5 (a geocentric radius would be off by up to 0.7 %)
    np.testing.assert_allclose(lat_rate * (M[1:-1] + h), v_n, atol=1e-5 * 200 + 1e-3)
    np.testing.assert_allclose(lon_rate * (N[1:-1] + h) * np.cos(lat), v_e, atol=1e-5 * 200 + 1e-3)


def test_jsbsim_nz_lags_the_cg_force_by_one_step():
    """Why the load factor comes from forces/fb*-total-lbs: accelerations/Nz is one step late."""
    root = jsbsim.get_default_root_dir()
    with jf._SilentLogger(jsbsim):
        fdm = jf._load_f16(jsbsim, root, 1.0 / 120.0)
        jf._trim(fdm, 1.0, 0.3, 4000.0, 250.0, 0.0)
        n_force, n_jsbsim = [], []
        for i in range(240):
            fdm["fcs/elevator-cmd-norm"] = -0.8 if i > 20 else 0.0
            fdm.run()
            n_force.append(-fdm["forces/fbz-total-lbs"] / (fdm["inertia/mass-slugs"] * jf.G0_FPS2))
            n_jsbsim.append(fdm["accelerations/Nz"])
    n_force, n_jsbsim = np.array(n_force), np.array(n_jsbsim)
    assert n_force.max() > 3.0  # a real pull
    np.testing.assert_allclose(n_jsbsim[1:], n_force[:-1], atol=1e-9)  # one step late
    assert np.abs(n_jsbsim - n_force).max() > 0.05


def test_flaperon_fix_is_applied_to_a_temporary_copy(tmp_path):
    root = jsbsim.get_default_root_dir()
    with open(f"{root}/aircraft/f16/f16.xml", encoding="utf-8") as fh:
        text = fh.read()
    assert text.count(jf.FLAPERON_FIX[0]) == 1  # installed model untouched
    fdm = jf._load_f16(jsbsim, root, 1.0 / 120.0)
    fdm["fcs/aileron-cmd-norm"] = 0.5
    fdm.run_ic()
    for _ in range(60):
        fdm.run()
    assert abs(fdm["fcs/flaperon-summer"]) > 0.1  # the flaperons do move ...
    assert fdm["fcs/flaperon-mix-rad"] == 0.0  # ... but no longer act as flaps


# ------------------------------------------------------------------------ acceptance
def _heading_bins_visited(tr, mask):
    bins = np.floor(np.degrees(tr.heading[mask]) / 10.0).astype(int)
    return len(set(bins.tolist()))


@pytest.mark.acceptance
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_calm_scenario(seed):
    tr = jf.fly("calm", seed)
    r = tr.meta["ranges"]["all"]
    assert tr.time_s[-1] >= 600.0
    assert set(tr.segment) == {"calm"}
    assert 24.0 < r["bank_deg"] <= 31.0
    assert _heading_bins_visited(tr, np.ones(len(tr), bool)) == 36  # all headings
    assert r["alt_m"][1] - r["alt_m"][0] > 400.0  # climbs and descents
    assert 0.7 < r["nz_g"][0] and r["nz_g"][1] < 1.3
    assert r["beta_deg"] < 1.0  # coordinated
    assert attitude_drift(tr, tr.omega_nb_b).max() < 3e-4 * deg  # measured ~9e-5 deg


@pytest.mark.acceptance
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_hard_scenario(seed):
    tr = jf.fly("hard", seed)
    h = tr.meta["ranges"]["hard"]
    names = [m["name"] for m in tr.meta["maneuvers"]]
    for needed in ("HardTurn", "AileronRoll", "Loop", "SplitS", "HighAlphaPull"):
        assert needed in names
    assert 6.0 < h["nz_g"][1] < 7.6  # 4-7 g turns
    assert h["bank_deg"] > 170.0  # rolls and inverted flight
    assert h["pitch_deg"][1] > 80.0 and h["pitch_deg"][0] < -80.0  # loop through +-90
    assert h["alpha_deg"][1] > 20.0  # high-alpha pull beyond the FCS limiter (~17 deg)
    assert tr.meta["ranges"]["all"]["alt_m"][0] > 2000.0  # altitude margin
    # ends with at least 2 minutes of calm flight
    last_hard = np.nonzero(tr.segment == "hard")[0][-1]
    assert tr.time_s[-1] - tr.time_s[last_hard] >= 120.0
    assert tr.meta["ranges"]["calm"]["bank_deg"] < 31.0
    assert attitude_drift(tr, tr.omega_nb_b).max() < 0.01 * deg  # measured ~0.003 deg
    res = eom_residual(tr, tr.omega_ib_b)
    assert np.all(np.sqrt((res**2).mean(axis=0)) < 0.05)


@pytest.mark.acceptance
@pytest.mark.parametrize("seed", [0, 1])
def test_mixed_scenario(seed):
    tr = jf.fly("mixed", seed)
    assert tr.time_s[-1] >= 1200.0
    assert tr.meta["turbulence"] and math.hypot(tr.meta["wind_n_m_s"], tr.meta["wind_e_m_s"]) >= 10.0
    seg = tr.segment
    switches = int(np.sum(seg[1:] != seg[:-1]))
    assert switches >= 3  # calm and hard alternate
    assert tr.meta["ranges"]["hard"]["nz_g"][1] > 4.0
    assert tr.meta["ranges"]["all"]["alt_m"][0] > 2000.0
    assert attitude_drift(tr, tr.omega_nb_b).max() < 0.01 * deg


@pytest.mark.acceptance
def test_long_scenario():
    tr = jf.fly("long", 0)
    assert tr.time_s[-1] >= 3600.0
    assert set(tr.segment) == {"calm"}
    assert tr.meta["ranges"]["all"]["bank_deg"] <= 31.0
    assert attitude_drift(tr, tr.omega_nb_b).max() < 4e-4 * deg  # measured ~1e-4 deg


def test_fuel_reserve_stops_consumption(monkeypatch):
    # the F-16 starts with 3000 lbs: a reserve just below it is reached within seconds
    monkeypatch.setattr(jf, "FUEL_RESERVE_LBS", 2998.0)
    tr = jf.fly("calm", 1, duration_s=30.0)
    assert tr.meta["fuel_frozen_s"] is not None and 0.0 < tr.meta["fuel_frozen_s"] < 20.0
    monkeypatch.undo()
    assert jf.fly("calm", 1, duration_s=10.0).meta["fuel_frozen_s"] is None  # default reserve: far away


def test_hard_start_maneuvers_from_seven_seconds():
    tr = jf.fly("hard-start", 0, duration_s=60.0)
    first = tr.meta["maneuvers"][1]
    assert first["name"].startswith("HardTurn") and 5.0 < first["start_s"] < 9.0
    hard = tr.segment == "hard"
    assert tr.time_s[np.argmax(hard)] < 9.0
    assert tr.load_factor_b[tr.time_s < 25.0, 2].max() > 4.0  # a hard turn within 25 s


@pytest.mark.acceptance
def test_long_flight_beyond_the_fuel_of_the_model():
    # 100 minutes: the model's 3000 lbs of fuel ran out at about 85 minutes before the reserve
    tr = jf.fly("long", 1, duration_s=6000.0)
    assert tr.time_s[-1] >= 6000.0
    assert tr.meta["fuel_frozen_s"] is not None
    assert tr.meta["ranges"]["all"]["alt_m"][0] > 2500.0
    assert tr.meta["ranges"]["all"]["bank_deg"] <= 31.0


@pytest.mark.acceptance
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hard_start_scenario(seed):
    tr = jf.fly("hard-start", seed)
    h = tr.meta["ranges"]["hard"]
    names = [m["name"] for m in tr.meta["maneuvers"]]
    for needed in ("HardTurn", "AileronRoll", "Loop", "SplitS", "HighAlphaPull"):
        assert needed in names
    assert names[1].startswith("HardTurn") and tr.meta["maneuvers"][1]["start_s"] < 9.0
    assert 6.0 < h["nz_g"][1] < 7.6 and h["bank_deg"] > 170.0
    assert tr.meta["ranges"]["all"]["alt_m"][0] > 2000.0
    last_hard = np.nonzero(tr.segment == "hard")[0][-1]
    assert tr.time_s[-1] - tr.time_s[last_hard] >= 120.0  # ends calm
    assert attitude_drift(tr, tr.omega_nb_b).max() < 0.01 * deg
