"""Truth flights from the JSBSim flight-dynamics engine (its bundled F-16), flown by a Python autopilot.

:func:`fly` returns a :class:`sahrs.bench.trajectory.Trajectory`: the truth that the
sensor models (:mod:`sahrs.bench.sensors`) turn into a flight record. Nobody on the
team wrote the dynamics: JSBSim integrates the rigid-body equations of motion of the
F-16 model over a rotating WGS84 Earth; this module only flies it
(:mod:`sahrs.bench.autopilot`) and converts its state to sahrs conventions.

Conventions checked (tests in ``tests/test_jsbsim_flight.py``, details in
``docs/bench-jsbsim.md``):

* ``attitude/phi|theta|psi-rad`` are ZYX Euler angles of the body relative to the local
  geodetic NED frame; ``psi`` is the true heading.
* ``velocities/p|q|r-rad_sec`` are body rates relative to the Earth. The inertial rate
  (what a gyro measures) is ``velocities/pi|qi|ri-rad_sec``. The rate relative to NED,
  which integrates exactly into the attitude, is the Earth-relative rate minus the
  transport rate ``omega_en`` of the geodetic frame (computed here from the WGS84
  radii of curvature).
* The load factor at the centre of gravity is ``-(total non-gravitational force) /
  (mass g0)`` from ``forces/fb[xyz]-total-lbs`` and ``inertia/mass-slugs`` (computed
  by JSBSim from the state at the *start* of a step, hence read one step later);
  ``accelerations/N[xyz]`` lag it by one step and are not used.
* ``aero/alpha-rad``, ``aero/beta-rad`` and ``velocities/vt-fps`` are relative to the
  air mass (wind and turbulence included); ``velocities/h-dot-fps = -v_down``.

Integration: JSBSim runs at ``frame_rate_hz * substeps`` (default 120 Hz at the 30 Hz
frame) with Euler for the rotational rate and Buss' second-order scheme for the
attitude, so that each step rotates the body by the trapezoidal mean of the rates at
its ends. Rates and load factor are averaged over each frame interval with the
trapezoidal rule (as an integrating sensor delivers them), so that
``C_bn[k] = C_bn[k-1] @ dcm_from_rotvec(omega_nb_b[k] * dt)`` reproduces JSBSim's
attitude.

The bundled model's symmetric flap terms are driven by a gain on the *sum* of both
flaperons, in which the aileron parts add instead of cancelling (spurious lift of up
to ~2 g and several degrees of sideslip in rolls). The flights use a copy of the
installed ``f16.xml``, made at run time in a temporary directory, with that gain
(``fcs/flaperon-mix-rad``) set to 0; nothing else is changed and nothing is written
outside the temporary directory.

Flight control: the model's FCS stays in the loop, except that the flight loop cancels
its yaw damper's input (it has no washout and would hold rudder against every turn)
and sets the autopilot's rudder on ``fcs/yaw-trim-cmd-norm``, and that the high-alpha
pull bypasses the FCS (``fcs/fbw-override``) to go beyond its ~17 deg alpha limiter.
"""

from __future__ import annotations

import array
import collections
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from typing import Callable

import numpy as np

from sahrs.bench import autopilot as ap_mod
from sahrs.bench.trajectory import Trajectory
from sahrs.errors import InputError
from sahrs.rotation import dcm_from_euler, wrap_pi
from sahrs import G0

__all__ = ["fly", "achieved_ranges", "transport_rate_n", "SCENARIOS", "DEFAULT_DURATION_S", "FLAPERON_FIX"]

#: Scenario names and their default durations (s); ``hard`` and ``hard-start`` end when
#: their plan does. (Append new names: the index seeds the scenario's draws.)
SCENARIOS = ("calm", "hard", "mixed", "long", "hard-start")
DEFAULT_DURATION_S = {"calm": 600.0, "hard": None, "mixed": 1200.0, "long": 3600.0, "hard-start": None}
_HARD_TYPICAL_S = 660.0
#: Fuel (lbs) at which consumption stops: the bundled F-16 starts with 3000 lbs, which
#: lasts about 80 minutes of calm flight (0.6-0.7 lbs/s at 200 m/s, 5 km; more with
#: afterburner); below this reserve the tanks are frozen (JSBSim ``propulsion/fuel_freeze``),
#: so that the mass stays constant and flights of hours stay in the envelope.
FUEL_RESERVE_LBS = 300.0

FT = 0.3048
G0_FPS2 = G0 / FT
KTS = 1852.0 / 3600.0
PSF = 47.880259  # Pa per lbf/ft^2
# WGS84 (JSBSim's default planet)
WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3

#: The exact text of the flaperon-mix gain in the installed f16.xml and its fix.
FLAPERON_FIX = (
    '<pure_gain name="fcs/flaperon-mix-rad">\n    <input>fcs/flaperon-summer</input>\n'
    "    <gain>1.4324</gain>",
    '<pure_gain name="fcs/flaperon-mix-rad">\n    <input>fcs/flaperon-summer</input>\n'
    "    <gain>0.0</gain>",
)

# Per-step channels: (name in the record, JSBSim property, scale to SI)
_STATE = (
    ("roll", "attitude/phi-rad", 1.0),
    ("pitch", "attitude/theta-rad", 1.0),
    ("heading", "attitude/psi-rad", 1.0),
    ("p", "velocities/p-rad_sec", 1.0),
    ("q", "velocities/q-rad_sec", 1.0),
    ("r", "velocities/r-rad_sec", 1.0),
    ("pi", "velocities/pi-rad_sec", 1.0),
    ("qi", "velocities/qi-rad_sec", 1.0),
    ("ri", "velocities/ri-rad_sec", 1.0),
    ("lat", "position/lat-geod-rad", 1.0),
    ("lon", "position/long-gc-rad", 1.0),
    ("alt", "position/geod-alt-ft", FT),
    ("vn", "velocities/v-north-fps", FT),
    ("ve", "velocities/v-east-fps", FT),
    ("vd", "velocities/v-down-fps", FT),
    ("tas", "velocities/vt-fps", FT),
    ("alpha", "aero/alpha-rad", 1.0),
    ("beta", "aero/beta-rad", 1.0),
    ("hdot", "velocities/h-dot-fps", FT),
)
_FORCE = (
    ("fx", "forces/fbx-total-lbs"),
    ("fy", "forces/fby-total-lbs"),
    ("fz", "forces/fbz-total-lbs"),
    ("mass", "inertia/mass-slugs"),
)
_IDX = {name: i for i, (name, _, _) in enumerate(_STATE)}
#: Developer hook: a list here receives one tuple per frame (autopilot tuning).
_TRACE = None


@dataclass(frozen=True)
class _Weather:
    wind_n_m_s: float = 0.0
    wind_e_m_s: float = 0.0
    turbulence: bool = False
    turb_wind_20ft_m_s: float = 0.0
    turb_severity: int = 0
    ramp_s: float = 30.0


# ----------------------------------------------------------------------------- JSBSim
class _SilentLogger:
    """Keep JSBSim's console output (banner, model report, warnings) out of the terminal.

    JSBSim >= 1.3 routes it through a thread-local logger: a silent one that keeps the
    last messages (for error reports) is installed and the previous one restored on
    exit. Older versions print only when their debug level (read from ``JSBSIM_DEBUG``
    at construction) is positive: the variable is set to 0 meanwhile.
    """

    def __init__(self, jsbsim):
        self.jsbsim = jsbsim
        self.previous = None
        self.env_before = None
        self.messages = collections.deque(maxlen=50)
        self.logger = None
        base = getattr(jsbsim, "FGLogger", None)
        if base is not None and hasattr(jsbsim, "set_logger"):
            messages = self.messages

            class Logger(base):
                def set_level(self, level):
                    pass

                def file_location(self, filename, line):
                    pass

                def message(self, message):
                    messages.append(message)

                def format(self, fmt):
                    pass

                def flush(self):
                    pass

            self.logger = Logger()

    def __enter__(self):
        self.env_before = os.environ.get("JSBSIM_DEBUG")
        os.environ["JSBSIM_DEBUG"] = "0"
        if self.logger is not None:
            self.previous = self.jsbsim.get_logger()
            self.jsbsim.set_logger(self.logger)
        return self

    def __exit__(self, *exc):
        if self.logger is not None and self.previous is not None:
            self.jsbsim.set_logger(self.previous)
        if self.env_before is None:
            os.environ.pop("JSBSIM_DEBUG", None)
        else:
            os.environ["JSBSIM_DEBUG"] = self.env_before
        return False


def _import_jsbsim():
    try:
        import jsbsim  # noqa: PLC0415 - optional dependency, imported on use
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise InputError(
            "JSBSim is not installed: install the simulation extra (pip install 'sahrs[sim]')"
        ) from err
    return jsbsim


def _load_f16(jsbsim, root: str, dt: float):
    """FGFDMExec with the F-16 (flaperon-mix gain 0) loaded from a temporary copy."""
    src = os.path.join(root, "aircraft", "f16")
    with tempfile.TemporaryDirectory(prefix="sahrs-jsbsim-") as tmp:
        dst = os.path.join(tmp, "aircraft", "f16")
        shutil.copytree(src, dst)
        path = os.path.join(dst, "f16.xml")
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        if text.count(FLAPERON_FIX[0]) != 1:
            raise RuntimeError(
                f"{path}: flaperon-mix gain not found as expected; this JSBSim's F-16 model "
                "differs from the one sahrs was checked against"
            )
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text.replace(FLAPERON_FIX[0], FLAPERON_FIX[1]))
        fdm = jsbsim.FGFDMExec(root_dir=root)
        fdm.set_debug_level(0)
        ok = fdm.load_model_with_paths(
            "f16", os.path.join(tmp, "aircraft"), os.path.join(root, "engine"),
            os.path.join(root, "systems"),
        )
        if not ok:
            raise RuntimeError("JSBSim could not load the F-16 model")
    fdm.set_dt(dt)
    return fdm


def _trim(fdm, lat, lon, alt_m, tas, heading):
    fdm["ic/lat-geod-rad"] = lat
    fdm["ic/long-gc-rad"] = lon
    fdm["ic/h-sl-ft"] = alt_m / FT
    fdm["ic/vt-kts"] = tas / KTS
    fdm["ic/psi-true-rad"] = heading
    fdm["ic/gamma-deg"] = 0.0
    fdm["ic/phi-rad"] = 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["gear/gear-cmd-norm"] = 0.0
    fdm["gear/gear-pos-norm"] = 0.0
    # attitude consistent with the trapezoidal mean of the rates (see module docstring)
    fdm["simulation/integrator/rate/rotational"] = 1  # rectangular Euler
    fdm["simulation/integrator/position/rotational"] = 7  # Buss 2nd order
    try:
        fdm["simulation/do_simple_trim"] = 1  # full trim
    except Exception as err:  # JSBSim raises its own TrimFailureError
        raise InputError(
            f"JSBSim could not trim the F-16 at {alt_m:.0f} m, {tas:.0f} m/s: {err}"
        ) from err
    if abs(fdm["attitude/phi-rad"]) > 0.02 or fdm["fcs/throttle-cmd-norm"] > 0.99:
        raise InputError(f"JSBSim trim of the F-16 at {alt_m:.0f} m, {tas:.0f} m/s is not level")


# ----------------------------------------------------------------------- scenarios
def _calm_plan(rng, duration_s, alt_m, tas, alt_band=(3000.0, 8000.0), sweep=True):
    """Level legs, coordinated turns (15-30 deg bank), climbs and descents.

    With ``sweep`` the first leg is a turn through more than 360 deg (all headings).
    """
    plan = []
    t = 0.0
    h = alt_m
    first = sweep
    # after the sweep, legs come in shuffled groups so that every group has a level
    # leg, two turns and a climb or descent
    queue = ["cruise", "alt"] if sweep else []
    while t < duration_s:
        if first:
            kind = "turn"
        else:
            if not queue:
                queue = list(rng.permutation(["cruise", "turn", "turn", "alt"]))
            kind = str(queue.pop())
        if kind == "cruise":
            d = float(rng.uniform(20.0, 60.0))
            plan.append(ap_mod.Cruise(d, None, h, tas))
            t += d
        elif kind == "turn":
            bank = math.radians(float(rng.uniform(25.0, 30.0) if first else rng.uniform(15.0, 30.0)))
            rate = G0 * math.tan(bank) / tas
            size = math.radians(float(rng.uniform(365.0, 400.0) if first else rng.uniform(60.0, 300.0)))
            if not first:  # do not overrun the planned duration by much
                size = min(size, max(math.radians(60.0), rate * (duration_s - t)))
            delta = size * float(rng.choice([-1.0, 1.0]))
            plan.append(ap_mod.Turn(delta, bank, h, tas))
            t += abs(delta) / rate + 10.0
            first = False
        else:
            lo, hi = alt_band
            new = float(np.clip(h + rng.choice([-1.0, 1.0]) * rng.uniform(500.0, 2000.0), lo, hi))
            if abs(new - h) < 300.0:
                new = lo + hi - new if abs(lo + hi - 2 * new) > 600 else (lo + hi) / 2
            vs = float(rng.uniform(8.0, 25.0))
            plan.append(ap_mod.AltitudeChange(new, vs, None, tas))
            t += abs(new - h) / vs + 15.0
            h = new
        # vary the airspeed a little between legs
        tas = float(np.clip(tas + rng.uniform(-10.0, 10.0), 180.0, 230.0))
    return plan, h, tas


def _hard_block(rng, which=("turns", "rolls", "loop", "splits", "alpha")):
    """Hard maneuvers, each after a setup to its entry altitude and speed (all labelled hard)."""
    plan = []
    for w in which:
        if w == "turns":
            alt = float(rng.uniform(3000.0, 4000.0))
            plan.append(ap_mod.Setup(alt, float(rng.uniform(255.0, 270.0))))
            sign = float(rng.choice([-1.0, 1.0]))
            plan.append(ap_mod.HardTurn(float(rng.uniform(6.0, 7.0)), sign * math.radians(rng.uniform(200, 300)), alt))
            plan.append(ap_mod.Setup(alt, float(rng.uniform(240.0, 255.0))))
            plan.append(ap_mod.HardTurn(float(rng.uniform(4.0, 5.5)), -sign * math.radians(rng.uniform(150, 250)), alt))
        elif w == "rolls":
            alt = float(rng.uniform(4000.0, 5000.0))
            plan.append(ap_mod.Setup(alt, float(rng.uniform(200.0, 230.0))))
            for _ in range(int(rng.integers(1, 3))):
                rate = math.radians(float(rng.uniform(120.0, 170.0))) * float(rng.choice([-1.0, 1.0]))
                plan.append(ap_mod.AileronRoll(rate, alt))
        elif w == "loop":
            plan.append(ap_mod.Setup(float(rng.uniform(3000.0, 3500.0)), float(rng.uniform(255.0, 270.0))))
            plan.append(ap_mod.Loop(float(rng.uniform(4.5, 5.5))))
        elif w == "splits":
            plan.append(ap_mod.Setup(float(rng.uniform(6500.0, 7000.0)), float(rng.uniform(170.0, 190.0)), alt_tol=150.0))
            plan.append(ap_mod.SplitS(float(rng.uniform(4.0, 5.0)), math.radians(float(rng.uniform(90.0, 140.0)))
                                      * float(rng.choice([-1.0, 1.0]))))
        elif w == "alpha":
            alt = float(rng.uniform(5000.0, 6000.0))
            plan.append(ap_mod.Setup(alt, float(rng.uniform(160.0, 175.0)), alt_tol=150.0))
            plan.append(ap_mod.HighAlphaPull(float(rng.uniform(125.0, 140.0)), float(rng.uniform(2.0, 4.0)),
                                             math.radians(float(rng.uniform(22.0, 28.0))), alt))
        else:  # pragma: no cover - internal
            raise ValueError(w)
    # back to calm conditions before the next calm segment (still part of the hard block)
    recover_alt = float(rng.uniform(4500.0, 5500.0))
    recover_tas = float(rng.uniform(185.0, 210.0))
    plan.append(ap_mod.Setup(recover_alt, recover_tas, alt_tol=30.0, tas_tol=3.0, min_time_s=10.0))
    return plan, recover_alt, recover_tas


def _build_plan(scenario, rng, duration_s, alt_m, tas):
    if scenario in ("calm", "long"):
        plan, _, _ = _calm_plan(rng, duration_s, alt_m, tas)
        return plan
    if scenario == "hard":
        lead = float(rng.uniform(20.0, 40.0))
        plan = [ap_mod.Cruise(lead, None, alt_m, tas)]
        block, calm_alt, tas = _hard_block(rng)
        # then at least 2 minutes of calm flight
        tail, _, _ = _calm_plan(rng, float(rng.uniform(150.0, 180.0)), calm_alt, tas, sweep=False)
        return plan + block + tail
    if scenario == "mixed":
        plan = []
        t = 0.0
        h = alt_m
        while t < duration_s:
            calm_s = float(rng.uniform(120.0, 200.0))
            part, h, tas = _calm_plan(rng, calm_s, h, tas, sweep=not plan)
            plan += part
            t += calm_s
            if t >= duration_s - 150.0:
                break
            # every block has a high-g maneuver and one more of any kind
            high_g = str(rng.choice(["turns", "loop", "splits"]))
            other = str(rng.choice([k for k in ("turns", "rolls", "loop", "splits", "alpha") if k != high_g]))
            block, h, tas = _hard_block(rng, [high_g, other] if rng.random() < 0.5 else [other, high_g])
            plan += block
            t += 150.0
        tail, _, _ = _calm_plan(rng, duration_s, h, tas, sweep=False)
        return plan + tail
    if scenario == "hard-start":
        # maneuvering from about 7 s: the flight starts at the entry conditions of the
        # first hard maneuver (its Setup is dropped; :func:`fly` trims there)
        block, calm_alt, tas = _hard_block(rng)
        lead = float(rng.uniform(6.0, 8.0))
        tail, _, _ = _calm_plan(rng, float(rng.uniform(150.0, 180.0)), calm_alt, tas, sweep=False)
        return [ap_mod.Cruise(lead, None, block[0].alt_m, block[0].tas)] + block[1:] + tail
    raise InputError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")


# ------------------------------------------------------------------------ the flight
def _check_args(scenario, seed, duration_s, lat_deg, lon_deg, alt_m, frame_rate_hz, substeps):
    if scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")

    def finite(name, value, lo, hi, unit):
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be a number, got {value!r}") from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise InputError(f"{name} = {value!r} {unit} is outside [{lo:g}, {hi:g}] {unit}")
        return v

    if duration_s is not None:
        finite("duration_s", duration_s, 1.0, 6.0 * 3600.0, "s")
    finite("lat_deg", lat_deg, -80.0, 80.0, "deg")
    finite("lon_deg", lon_deg, -180.0, 360.0, "deg")
    if alt_m is not None:
        finite("alt_m", alt_m, 2000.0, 9000.0, "m")
    finite("frame_rate_hz", frame_rate_hz, 5.0, 240.0, "Hz")
    if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer))
                                 or not 1 <= substeps <= 64):
        raise InputError(f"substeps must be an integer in [1, 64], got {substeps!r}")
    if substeps is not None and frame_rate_hz * substeps < 60.0:
        raise InputError(
            f"integration rate frame_rate_hz * substeps = {frame_rate_hz * substeps:g} Hz is below 60 Hz"
        )


def _progress_callback(progress):
    """(update(fraction), close()) for progress=False/True/callable."""
    if progress is False or progress is None:
        return None, None
    if callable(progress):
        return progress, None
    if progress is True:
        try:
            from tqdm import tqdm  # noqa: PLC0415 - optional
        except ImportError:  # pragma: no cover
            return None, None
        bar = tqdm(total=1000, unit="‰", desc="JSBSim flight", leave=False)
        state = {"n": 0}

        def update(fraction):
            n = int(fraction * 1000)
            if n > state["n"]:
                bar.update(n - state["n"])
                state["n"] = n

        return update, bar.close
    raise InputError(f"progress must be a bool or a callable(fraction), got {progress!r}")


def fly(
    scenario: str = "calm",
    seed: int = 0,
    *,
    duration_s: float | None = None,
    lat_deg: float = 58.4,
    lon_deg: float = 15.6,
    alt_m: float | None = None,
    frame_rate_hz: float = 30.0,
    wind: bool | None = None,
    turbulence: bool | None = None,
    progress: bool | Callable[[float], None] = False,
    substeps: int | None = None,
) -> Trajectory:
    """Fly one scenario with JSBSim's F-16 and return the truth at the frame rate.

    Parameters
    ----------
    scenario : {"calm", "hard", "mixed", "long", "hard-start"}
        ``calm`` (default 10 min): level legs, coordinated turns up to 30 deg bank
        sweeping all headings, climbs and descents. ``hard``: 4-7 g level turns,
        aileron rolls, a loop, a split-S, a high-alpha pull, then >= 2 min calm
        (default: until the plan ends, about 11-15 min). ``mixed`` (20 min): calm and hard
        alternating, with wind and turbulence. ``long`` (60 min): calm with turns.
        ``hard-start``: the maneuvers of ``hard`` from 6-8 s after the start (trimmed at
        the first one's entry conditions), then 150-180 s calm.
    seed : int
        Draws the start heading and the timing and size of every maneuver (and the
        wind/turbulence of ``mixed``).
    duration_s : float, optional
        Stop after this many seconds (default: the scenario's length, see
        :data:`DEFAULT_DURATION_S`); longer than the plan appends level flight.
    lat_deg, lon_deg : float
        Start position (geodetic, deg).
    alt_m : float, optional
        Start altitude (m above the WGS84 ellipsoid; default 5000 m), 2000-9000 m.
    frame_rate_hz : float
        Output sample rate (30 Hz, the paper's frame).
    wind, turbulence : bool, optional
        Steady wind (10-20 m/s, seeded direction) and MIL-F-8785C turbulence
        (``atmosphere/turbulence/milspec``); default on for ``mixed`` only. Both are
        ramped in after the trim.
    progress : bool or callable
        ``True`` shows a tqdm bar; a callable receives the completed fraction (0-1).
    substeps : int, optional
        JSBSim steps per frame (default: the least giving >= 120 Hz, 4 at 30 Hz).

    Returns
    -------
    Trajectory
        Truth at the frame rate; ``meta`` holds the scenario, the maneuvers with their
        times, and the achieved ranges (load factor, bank, pitch, alpha, sideslip,
        airspeed, altitude).

    Raises
    ------
    sahrs.errors.InputError
        Unknown scenario or a parameter out of range.
    """
    _check_args(scenario, seed, duration_s, lat_deg, lon_deg, alt_m, frame_rate_hz, substeps)
    jsbsim = _import_jsbsim()
    seed = int(seed)
    rng = np.random.default_rng([seed, SCENARIOS.index(scenario), 20261212])
    if substeps is None:
        substeps = max(1, int(math.ceil(120.0 / frame_rate_hz - 1e-9)))
    substeps = int(substeps)
    dt = 1.0 / (frame_rate_hz * substeps)
    duration = float(duration_s) if duration_s is not None else DEFAULT_DURATION_S[scenario]
    alt0 = float(alt_m) if alt_m is not None else 5000.0
    tas0 = float(rng.uniform(180.0, 210.0))
    heading0 = float(rng.uniform(0.0, 2.0 * math.pi))
    wind = (scenario == "mixed") if wind is None else bool(wind)
    turbulence = (scenario == "mixed") if turbulence is None else bool(turbulence)
    if wind:
        wspeed = float(rng.uniform(10.0, 20.0))
        wdir = float(rng.uniform(0.0, 2.0 * math.pi))  # direction the wind blows towards
        weather = _Weather(wspeed * math.cos(wdir), wspeed * math.sin(wdir))
    else:
        weather = _Weather()
    if turbulence:
        weather = _Weather(weather.wind_n_m_s, weather.wind_e_m_s, True,
                           float(rng.uniform(8.0, 15.0)), int(rng.integers(2, 4)))
    plan = _build_plan(scenario, rng, duration if duration is not None else 0.0, alt0, tas0)
    if scenario == "hard-start":  # trimmed at the first maneuver's entry altitude and speed
        alt0 = float(alt_m) if alt_m is not None else plan[0].alt_m
        tas0 = plan[0].tas
    update_progress, close_progress = _progress_callback(progress)
    try:
        with _SilentLogger(jsbsim) as log:
            return _run(jsbsim, scenario, seed, plan, duration, dt, substeps, frame_rate_hz,
                        math.radians(lat_deg), math.radians(lon_deg), alt0, tas0, heading0,
                        weather, update_progress, log)
    finally:
        if close_progress is not None:
            close_progress()


def _run(jsbsim, scenario, seed, plan, duration, dt, substeps, frame_rate_hz,
         lat, lon, alt0, tas0, heading0, weather, update_progress, log):
    root = jsbsim.get_default_root_dir()
    fdm = _load_f16(jsbsim, root, dt)
    _trim(fdm, lat, lon, alt0, tas0, heading0)
    fdm["atmosphere/randomseed"] = seed % (2**31 - 1)

    throttle_trim = fdm["fcs/throttle-cmd-norm"]
    # the trim sets fcs/pitch-trim-cmd-norm (kept); the autopilot's stick starts from
    # the trimmed fcs/elevator-cmd-norm
    ap = ap_mod.Autopilot(dt, throttle_trim, fdm["fcs/elevator-cmd-norm"], fdm["aero/qbar-psf"] * PSF)

    state_props = [p for _, p, _ in _STATE]
    state_scale = [s for _, _, s in _STATE]
    force_props = [p for _, p in _FORCE]
    n_state = len(state_props)
    states = array.array("d")
    forces = array.array("d")
    labels = []  # per frame
    events = []

    def read_state():
        states.extend([fdm[p] * s for p, s in zip(state_props, state_scale)])

    read_state()
    st = ap_mod.State()
    total_steps = None if duration is None else int(round(duration * frame_rate_hz)) * substeps
    step = 0
    k_plan = 0
    current = None
    hold = ap_mod.Cruise(1e9, None, alt0, tas0)  # after the plan: level flight
    last_report = -1.0
    fuel_check = int(round(frame_rate_hz)) * substeps  # once per simulated second
    fuel_frozen_s = None

    i_roll, i_pitch, i_heading = _IDX["roll"], _IDX["pitch"], _IDX["heading"]
    i_p, i_q, i_r = _IDX["p"], _IDX["q"], _IDX["r"]
    i_alt, i_tas, i_alpha, i_beta, i_hdot = (_IDX[k] for k in ("alt", "tas", "alpha", "beta", "hdot"))

    def pull_state(t):
        """Autopilot's view of the latest recorded state."""
        base = len(states) - n_state
        st.t = t
        st.roll = states[base + i_roll]
        st.pitch = states[base + i_pitch]
        st.heading = states[base + i_heading]
        st.p = states[base + i_p]
        st.q = states[base + i_q]
        st.r = states[base + i_r]
        st.alt_m = states[base + i_alt]
        st.tas = states[base + i_tas]
        st.alpha = states[base + i_alpha]
        st.beta = states[base + i_beta]
        st.hdot = states[base + i_hdot]
        st.qbar_pa = fdm["aero/qbar-psf"] * PSF

    st.nz = 1.0
    pull_state(0.0)
    t0_man = 0.0
    done = False
    fbw = False
    cmd_now = ap.cmd
    while True:
        t = step * dt
        if step % substeps == 0:
            # frame instant: manage the plan, check safety, report progress
            if current is None or done:
                if current is not None:
                    events.append((current.describe(), current.label, t0_man, t))
                if k_plan < len(plan):
                    current = plan[k_plan]
                    k_plan += 1
                else:
                    if total_steps is None:
                        break
                    current = hold
                    hold.alt_m, hold.tas = st.alt_m, max(st.tas, 190.0)
                current.begin(ap, st)
                t0_man = t
                done = False
            labels.append(current.label)
            if _TRACE is not None:
                _TRACE.append((t, current.describe(), st.roll, st.pitch, st.heading, st.alt_m, st.tas,
                               st.nz, st.alpha, st.beta, st.p, st.q, st.r, cmd_now.elevator, cmd_now.throttle))
            if st.alt_m < 500.0 or not math.isfinite(st.alt_m) or not math.isfinite(st.roll):
                raise RuntimeError(
                    f"{scenario} seed {seed}: the aircraft left the safe envelope at t = {t:.1f} s "
                    f"(altitude {st.alt_m:.0f} m) during {current.describe()}"
                )
            if t - t0_man > current.max_time_s:
                raise RuntimeError(
                    f"{scenario} seed {seed}: {current.describe()} did not complete within "
                    f"{current.max_time_s:.0f} s (t = {t:.1f} s)"
                )
            if total_steps is not None and step >= total_steps:
                break
            if fuel_frozen_s is None and step % fuel_check == 0 and fdm["propulsion/total-fuel-lbs"] < FUEL_RESERVE_LBS:
                fdm["propulsion/fuel_freeze"] = 1
                fuel_frozen_s = t
            if update_progress is not None:
                # hard ends with its plan: progress against its typical length
                frac = step / total_steps if total_steps else min(0.99, t / _HARD_TYPICAL_S)
                if frac - last_report >= 0.01:
                    update_progress(frac)
                    last_report = frac
        # weather ramp
        if (weather.wind_n_m_s or weather.wind_e_m_s or weather.turbulence) and t <= weather.ramp_s + dt:
            ramp = min(1.0, t / weather.ramp_s)
            fdm["atmosphere/wind-north-fps"] = ramp * weather.wind_n_m_s / FT
            fdm["atmosphere/wind-east-fps"] = ramp * weather.wind_e_m_s / FT
            if weather.turbulence:
                if step == 0:
                    fdm["atmosphere/turb-type"] = 3  # ttMilspec (Dryden, MIL-F-8785C)
                    fdm["atmosphere/turbulence/milspec/severity"] = weather.turb_severity
                fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = (
                    ramp * weather.turb_wind_20ft_m_s / FT)
        # autopilot: done-ness is evaluated on the state at this step
        if not done:
            done = current.step(ap, st)
        cmd = ap.update(st)
        if cmd.fbw_override != fbw:
            fbw = cmd.fbw_override
            fdm["fcs/fbw-override"] = 1.0 if fbw else 0.0
            if not fbw:  # re-engage the FCS without the wind-up of its integrators
                fdm["fcs/g-load-pid/initial-integrator-value"] = 0.0
                fdm["fcs/roll-rate-pid/initial-integrator-value"] = 0.0
        fdm["fcs/aileron-cmd-norm"] = cmd.aileron
        fdm["fcs/elevator-cmd-norm"] = cmd.elevator
        # cancel the FCS yaw damper's input (no washout) and set the rudder directly
        rudder_cancel = -(fdm["fcs/yaw-rate-norm"] + fdm["fcs/yaw-load-norm"])
        fdm["fcs/rudder-cmd-norm"] = rudder_cancel
        fdm["fcs/yaw-trim-cmd-norm"] = cmd.rudder - rudder_cancel
        fdm["fcs/throttle-cmd-norm"] = cmd.throttle
        if not fdm.run():
            tail = " | ".join(m.strip() for m in list(log.messages)[-5:] if m.strip())
            raise RuntimeError(f"{scenario} seed {seed}: JSBSim stopped at t = {t:.2f} s ({tail})")
        step += 1
        # forces were computed from the state at the start of the step
        fvals = [fdm[p] for p in force_props]
        forces.extend(fvals)
        st.nz = -fvals[2] / (fvals[3] * G0_FPS2)
        read_state()
        pull_state(step * dt)
    # the forces at the last state need one more step (its state is discarded)
    fdm.run()
    forces.extend([fdm[p] for p in force_props])
    if update_progress is not None:
        update_progress(1.0)
    if current is not None and (not events or events[-1][0] != current.describe() or events[-1][2] != t0_man):
        events.append((current.describe(), current.label, t0_man, step * dt))
    S = np.frombuffer(states, dtype=float).reshape(-1, n_state)
    F = np.frombuffer(forces, dtype=float).reshape(-1, len(_FORCE))
    n_frames = len(labels)
    S = S[: (n_frames - 1) * substeps + 1]
    F = F[: (n_frames - 1) * substeps + 1]
    return _to_trajectory(S, F, labels, substeps, dt, frame_rate_hz, dict(
        scenario=scenario, seed=seed, frame_rate_hz=frame_rate_hz,
        integration_hz=1.0 / dt, model="JSBSim f16 (flaperon-mix gain 0)",
        jsbsim_version=jsbsim.__version__,
        wind_n_m_s=weather.wind_n_m_s, wind_e_m_s=weather.wind_e_m_s,
        turbulence=weather.turbulence, turb_wind_20ft_m_s=weather.turb_wind_20ft_m_s,
        turb_severity=weather.turb_severity,
        fuel_frozen_s=None if fuel_frozen_s is None else round(fuel_frozen_s, 3),
        maneuvers=[dict(name=n, segment=lab, start_s=round(a, 3), end_s=round(b, 3)) for n, lab, a, b in events],
    ))


def transport_rate_n(lat, alt_m, v_n, v_e):
    """Rotation rate of the geodetic NED frame relative to the Earth, in NED (rad/s).

    ``omega_en_n = (v_e / (N + h), -v_n / (M + h), -v_e tan(lat) / (N + h))`` with the
    WGS84 radii of curvature M (meridian) and N (prime vertical).

    Parameters
    ----------
    lat, alt_m, v_n, v_e : float or ndarray (N,)

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
    """
    lat = np.asarray(lat, dtype=float)
    s2 = np.sin(lat) ** 2
    w = np.sqrt(1.0 - WGS84_E2 * s2)
    n_rad = WGS84_A / w
    m_rad = WGS84_A * (1.0 - WGS84_E2) / w**3
    return np.stack([
        np.asarray(v_e) / (n_rad + alt_m),
        -np.asarray(v_n) / (m_rad + alt_m),
        -np.asarray(v_e) * np.tan(lat) / (n_rad + alt_m),
    ], axis=-1)


def _interval_mean(x, substeps):
    """Trapezoidal mean of per-step samples over each frame interval; row 0 instantaneous."""
    n_frames = (x.shape[0] - 1) // substeps + 1
    out = np.empty((n_frames,) + x.shape[1:])
    out[0] = x[0]
    if n_frames > 1:
        body = x[1:].reshape((n_frames - 1, substeps) + x.shape[1:])
        prev = x[0:-1:substeps][: n_frames - 1]
        out[1:] = (body.sum(axis=1) - 0.5 * body[:, -1] + 0.5 * prev) / substeps
    return out


def _to_trajectory(S, F, labels, substeps, dt, frame_rate_hz, meta):
    col = _IDX
    roll, pitch, heading = S[:, col["roll"]], S[:, col["pitch"]], S[:, col["heading"]]
    C_bn = dcm_from_euler(roll, pitch, heading)
    omega_eb_b = S[:, [col["p"], col["q"], col["r"]]]
    omega_ib_b = S[:, [col["pi"], col["qi"], col["ri"]]]
    w_en_n = transport_rate_n(S[:, col["lat"]], S[:, col["alt"]], S[:, col["vn"]], S[:, col["ve"]])
    omega_nb_b = omega_eb_b - np.einsum("nji,nj->ni", C_bn, w_en_n)
    n_b = -F[:, :3] / (F[:, 3:4] * G0_FPS2)

    fr = slice(None, None, substeps)
    n = len(labels)
    tr = Trajectory(
        time_s=np.arange(n) / frame_rate_hz,
        roll=roll[fr].copy(),
        pitch=pitch[fr].copy(),
        heading=np.mod(heading[fr], 2.0 * np.pi),
        omega_ib_b=_interval_mean(omega_ib_b, substeps),
        omega_nb_b=_interval_mean(omega_nb_b, substeps),
        load_factor_b=_interval_mean(n_b, substeps),
        tas_m_s=S[fr, col["tas"]].copy(),
        alpha=S[fr, col["alpha"]].copy(),
        beta=S[fr, col["beta"]].copy(),
        alt_m=S[fr, col["alt"]].copy(),
        alt_rate_m_s=S[fr, col["hdot"]].copy(),
        lat=S[fr, col["lat"]].copy(),
        lon=wrap_pi(S[fr, col["lon"]]),
        vel_n_m_s=S[fr][:, [col["vn"], col["ve"], col["vd"]]].copy(),
        segment=np.array(labels, dtype=object),
        meta=meta,
    )
    meta["duration_s"] = float(tr.time_s[-1])
    meta["ranges"] = achieved_ranges(tr)
    return tr


def achieved_ranges(tr: Trajectory) -> dict:
    """Achieved ranges of a trajectory, per segment and overall (degrees, g, m/s, m).

    Keys: ``all``, ``calm``, ``hard`` (those present), each a dict with ``nz_g``,
    ``ny_g`` (min, max), ``bank_deg`` (max |roll|), ``pitch_deg``, ``alpha_deg`` (min,
    max), ``beta_deg`` (max |beta|), ``tas_m_s``, ``alt_m`` (min, max), ``duration_s``.
    """
    out = {}
    dt = float(tr.time_s[1] - tr.time_s[0]) if len(tr) > 1 else 0.0
    for name in ("all", "calm", "hard"):
        m = np.ones(len(tr), bool) if name == "all" else (tr.segment == name)
        if not m.any():
            continue
        d = math.degrees
        out[name] = dict(
            duration_s=round(float(m.sum() * dt), 2),
            nz_g=[round(float(tr.load_factor_b[m, 2].min()), 3), round(float(tr.load_factor_b[m, 2].max()), 3)],
            ny_g=[round(float(tr.load_factor_b[m, 1].min()), 3), round(float(tr.load_factor_b[m, 1].max()), 3)],
            bank_deg=round(d(float(np.abs(tr.roll[m]).max())), 2),
            pitch_deg=[round(d(float(tr.pitch[m].min())), 2), round(d(float(tr.pitch[m].max())), 2)],
            alpha_deg=[round(d(float(tr.alpha[m].min())), 2), round(d(float(tr.alpha[m].max())), 2)],
            beta_deg=round(d(float(np.abs(tr.beta[m]).max())), 2),
            tas_m_s=[round(float(tr.tas_m_s[m].min()), 1), round(float(tr.tas_m_s[m].max()), 1)],
            alt_m=[round(float(tr.alt_m[m].min()), 1), round(float(tr.alt_m[m].max()), 1)],
        )
    return out
