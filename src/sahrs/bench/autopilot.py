"""A Python autopilot for JSBSim's F-16 and the maneuvers the bench scenarios are made of.

The F-16 model's own flight-control system (FCS) stays in the loop as the inner,
stability-augmenting layer: its roll channel follows a roll-rate command
(``fcs/aileron-cmd-norm`` = 0.31821 * p), its pitch channel a blend of pitch rate and
load factor, its yaw channel is a yaw damper. This autopilot closes the outer loops
around it (see ``docs/bench-jsbsim.md``):

* lateral: bank-angle hold through a limited roll-rate command, or a roll rate directly
  (aileron rolls, loops);
* vertical: load factor at the centre of gravity by a PI loop on the stick, the load
  factor demand coming from altitude / vertical-speed hold (``nz = (1 + hddot/g) /
  (cos phi cos theta)``) or from a maneuver (loops, hard turns); for the high-alpha
  pull, angle of attack held on the elevator with the FCS bypassed
  (``fcs/fbw-override``), beyond its ~17 deg alpha limiter;
* directional: the FCS yaw damper (no washout) is cancelled by the flight loop and
  replaced by a washed-out one plus PI on sideslip, so that turns are coordinated;
* speed: PI on true airspeed through a rate-limited throttle (the afterburner makes
  thrust step with throttle).

Maneuvers are small state machines: :meth:`Maneuver.step` sets the autopilot's targets
for one control step and returns ``True`` when the maneuver is complete. Everything is
deterministic; randomness (sizes, timings) enters only through the maneuver parameters
drawn by the scenario builders in :mod:`sahrs.bench.jsbsim_flight`.

This module is internal to the bench: it works on a plain :class:`State` snapshot and
writes commands into a :class:`Commands` record; it never touches JSBSim itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from sahrs import G0

__all__ = [
    "State",
    "Commands",
    "Autopilot",
    "Maneuver",
    "Cruise",
    "Turn",
    "AltitudeChange",
    "Setup",
    "HardTurn",
    "AileronRoll",
    "Loop",
    "SplitS",
    "HighAlphaPull",
]

TWO_PI = 2.0 * math.pi
#: F-16 FCS roll channel: aileron-cmd-norm = ROLL_RATE_GAIN * p (rad/s).
ROLL_RATE_GAIN = 0.31821
#: Washout time constant of the autopilot's yaw damper (s).
YAW_WASHOUT_S = 1.5


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


@dataclass
class State:
    """What the autopilot sees at one control step (SI units, radians)."""

    t: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    heading: float = 0.0
    p: float = 0.0
    q: float = 0.0
    r: float = 0.0
    alt_m: float = 0.0
    hdot: float = 0.0
    tas: float = 0.0
    alpha: float = 0.0
    beta: float = 0.0
    nz: float = 1.0
    qbar_pa: float = 1.0


@dataclass
class Commands:
    """Normalized cockpit commands written to the FCS each step."""

    aileron: float = 0.0
    elevator: float = 0.0
    #: Wanted rudder position (normalized). The F-16 yaw damper has no washout: its
    #: turn-rate term would hold rudder against every steady turn. The flight loop
    #: therefore cancels the damper's input through ``fcs/rudder-cmd-norm`` and puts
    #: this value on ``fcs/yaw-trim-cmd-norm`` (see ``docs/bench-jsbsim.md``).
    rudder: float = 0.0
    throttle: float = 0.5
    #: Bypass the FCS pitch and roll channels (``fcs/fbw-override``): the stick and
    #: aileron commands go straight to the surfaces (high-alpha pull only).
    fbw_override: bool = False


class Autopilot:
    """Outer-loop autopilot around the F-16 FCS.

    Targets (set by maneuvers before each :meth:`update`):

    ``lateral``
        ``"bank"`` (hold :attr:`bank_cmd` with roll rate limited to :attr:`roll_rate_max`)
        or ``"rate"`` (roll rate :attr:`roll_rate_cmd`).
    ``vertical``
        ``"alt"`` (altitude :attr:`alt_cmd`, vertical speed limited to :attr:`vs_max`),
        ``"vs"`` (vertical speed :attr:`vs_cmd`), ``"nz"`` (load factor :attr:`nz_cmd`),
        ``"stick"`` (elevator command :attr:`stick_cmd` straight to the FCS) or
        ``"alpha"`` (angle of attack :attr:`alpha_cmd` with the FCS bypassed: beyond its
        ~17 deg limiter; roll then also commands the ailerons directly).
    ``speed``
        ``"tas"`` (true airspeed :attr:`tas_cmd`) or ``"throttle"`` (:attr:`throttle_cmd`).
    """

    def __init__(self, dt: float, throttle_trim: float, elevator_trim: float, qbar_ref: float):
        self.dt = dt
        self.qbar_ref = qbar_ref
        self.cmd = Commands(elevator=elevator_trim, throttle=throttle_trim)
        # targets
        self.lateral = "bank"
        self.bank_cmd = 0.0
        self.roll_rate_max = math.radians(20.0)
        self.roll_rate_cmd = 0.0
        self.vertical = "alt"
        self.alt_cmd = 0.0
        self.vs_max = 15.0
        self.hddot_max = 0.2 * G0
        self.vs_cmd = 0.0
        self.nz_cmd = 1.0
        self.nz_max = 2.5
        self.nz_min = -0.5
        self.stick_cmd = 0.0
        self.alpha_cmd = 0.0
        self._alpha_int = 0.0
        self.speed = "tas"
        self.tas_cmd = 0.0
        self.throttle_cmd = throttle_trim
        self.throttle_rate = 0.15
        self.throttle_max = 1.0
        # loop states
        self._elev_int = elevator_trim
        self._thr_int = throttle_trim
        self._rud_int = 0.0
        self._r_lp = 0.0

    # -- helpers used by maneuvers ---------------------------------------------------
    def heading_to_bank(self, st: State, heading_cmd: float, bank_max: float) -> float:
        """Bank demand that turns onto ``heading_cmd`` (proportional, limited)."""
        return _clip(1.5 * _wrap(heading_cmd - st.heading), -bank_max, bank_max)

    # -- the loops ---------------------------------------------------------------------
    def update(self, st: State) -> Commands:
        dt = self.dt
        cmd = self.cmd
        # lateral: roll-rate command to the FCS
        if self.lateral == "bank":
            p_cmd = _clip(2.0 * _wrap(self.bank_cmd - st.roll), -self.roll_rate_max, self.roll_rate_max)
        else:
            p_cmd = self.roll_rate_cmd
        direct = self.vertical == "alpha"
        cmd.fbw_override = direct
        if direct:  # surfaces directly: feed-forward plus the FCS's proportional rate gain
            cmd.aileron = _clip(ROLL_RATE_GAIN * p_cmd + 0.95 * (p_cmd - st.p), -1.0, 1.0)
        else:
            cmd.aileron = _clip(ROLL_RATE_GAIN * p_cmd, -1.0, 1.0)

        # vertical: load-factor demand, then PI on the stick
        cphi_ct = math.cos(st.roll) * math.cos(st.pitch)
        if self.vertical in ("alt", "vs"):
            if self.vertical == "alt":
                vs = _clip(0.08 * (self.alt_cmd - st.alt_m), -self.vs_max, self.vs_max)
            else:
                vs = self.vs_cmd
            hddot = _clip(0.35 * (vs - st.hdot), -self.hddot_max, self.hddot_max)
            nz_cmd = (1.0 + hddot / G0) / max(cphi_ct, 0.2) if cphi_ct > 0.0 else 1.0
        else:
            nz_cmd = self.nz_cmd
        nz_cmd = _clip(nz_cmd, self.nz_min, self.nz_max)
        if self.vertical == "stick":
            cmd.elevator = _clip(self.stick_cmd, -1.0, 0.44)
            self._elev_int = cmd.elevator
        elif direct:
            # angle of attack on the elevator itself: PI plus pitch-rate damping
            err = self.alpha_cmd - st.alpha
            self._alpha_int = _clip(self._alpha_int + err * dt, -0.5, 0.5)
            cmd.elevator = _clip(-(2.0 * err + 1.5 * self._alpha_int) + 1.0 * st.q, -1.0, 0.44)
            self._elev_int = 0.0
        else:
            sched = self.qbar_ref / max(st.qbar_pa, 2000.0)
            err = nz_cmd - st.nz
            self._elev_int = _clip(self._elev_int - 0.12 * sched * err * dt, -1.0, 0.44)
            cmd.elevator = _clip(self._elev_int - 0.03 * sched * err, -1.0, 0.44)

        # directional: yaw damper with washout (the FCS's own damper is cancelled by the
        # flight loop, see Commands.rudder) and PI on sideslip for coordinated flight
        self._r_lp += dt / YAW_WASHOUT_S * (st.r - self._r_lp)
        self._rud_int = _clip(self._rud_int - 1.0 * st.beta * dt, -0.6, 0.6)
        cmd.rudder = _clip(6.0 * (st.r - self._r_lp) + self._rud_int - 3.0 * st.beta, -1.0, 1.0)

        # speed: PI on airspeed, rate-limited throttle
        if self.speed == "tas":
            err = self.tas_cmd - st.tas
            self._thr_int = _clip(self._thr_int + 0.004 * err * dt, 0.0, self.throttle_max)
            want = _clip(self._thr_int + 0.03 * err, 0.0, self.throttle_max)
        else:
            want = self.throttle_cmd
            self._thr_int = _clip(want, 0.0, self.throttle_max)
        step = self.throttle_rate * dt
        cmd.throttle = _clip(want, cmd.throttle - step, cmd.throttle + step)
        return cmd


class Maneuver:
    """One piece of a scenario. ``label`` is the truth segment (``"calm"``/``"hard"``)."""

    label = "calm"
    #: Longest time the maneuver may take (s); the flight fails loudly beyond it.
    max_time_s = 600.0

    def begin(self, ap: Autopilot, st: State) -> None:  # pragma: no cover - trivial
        pass

    def step(self, ap: Autopilot, st: State) -> bool:
        raise NotImplementedError

    def describe(self) -> str:
        return type(self).__name__


class Cruise(Maneuver):
    """Wings-level flight on a heading at an altitude and speed for ``duration_s``."""

    def __init__(self, duration_s, heading, alt_m, tas, label="calm"):
        self.duration_s = duration_s
        self.heading = heading
        self.alt_m = alt_m
        self.tas = tas
        self.label = label
        self.max_time_s = duration_s + 1.0

    def begin(self, ap, st):
        self.t0 = st.t
        if self.heading is None:
            self.heading = st.heading
        ap.lateral, ap.roll_rate_max = "bank", math.radians(15.0)
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, 15.0, 0.2 * G0
        ap.speed, ap.tas_cmd, ap.throttle_rate, ap.throttle_max = "tas", self.tas, 0.1, 1.0
        ap.nz_min, ap.nz_max = -0.5, 2.5

    def step(self, ap, st):
        ap.bank_cmd = ap.heading_to_bank(st, self.heading, math.radians(20.0))
        return st.t - self.t0 >= self.duration_s


class Turn(Maneuver):
    """Coordinated level turn by ``delta_heading`` (rad, signed, may exceed 2 pi)."""

    def __init__(self, delta_heading, bank, alt_m, tas, label="calm"):
        self.delta = delta_heading
        self.bank = abs(bank)
        self.alt_m = alt_m
        self.tas = tas
        self.label = label

    def begin(self, ap, st):
        self.turned = 0.0
        self.last = st.heading
        self.final = _wrap(st.heading + self.delta)
        ap.lateral, ap.roll_rate_max = "bank", math.radians(15.0)
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, 15.0, 0.2 * G0
        ap.speed, ap.tas_cmd, ap.throttle_rate, ap.throttle_max = "tas", self.tas, 0.1, 1.0
        ap.nz_min, ap.nz_max = -0.5, 2.5
        # turn rate g tan(bank)/V: allow for roll-in, roll-out and slow speed
        rate = G0 * math.tan(self.bank) / max(self.tas, 100.0)
        self.max_time_s = abs(self.delta) / rate * 1.5 + 60.0

    def step(self, ap, st):
        self.turned += _wrap(st.heading - self.last)
        self.last = st.heading
        remaining = self.delta - self.turned
        if abs(remaining) > math.radians(20.0):
            ap.bank_cmd = math.copysign(self.bank, remaining)
        else:
            ap.bank_cmd = ap.heading_to_bank(st, self.final, self.bank)
        return abs(remaining) < math.radians(1.0) and abs(st.roll) < math.radians(2.0)


class AltitudeChange(Maneuver):
    """Climb or descent at ``vs`` (m/s) to ``alt_m``, holding heading and speed."""

    def __init__(self, alt_m, vs, heading, tas, label="calm"):
        self.alt_m = alt_m
        self.vs = abs(vs)
        self.heading = heading
        self.tas = tas
        self.label = label

    def begin(self, ap, st):
        if self.heading is None:
            self.heading = st.heading
        ap.lateral, ap.roll_rate_max = "bank", math.radians(15.0)
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, self.vs, 0.2 * G0
        ap.speed, ap.tas_cmd, ap.throttle_rate, ap.throttle_max = "tas", self.tas, 0.1, 1.0
        ap.nz_min, ap.nz_max = -0.5, 2.5
        self.max_time_s = abs(self.alt_m - st.alt_m) / self.vs * 1.5 + 60.0

    def step(self, ap, st):
        ap.bank_cmd = ap.heading_to_bank(st, self.heading, math.radians(20.0))
        return abs(self.alt_m - st.alt_m) < 10.0 and abs(st.hdot) < 2.0


class Setup(Maneuver):
    """Get to an entry altitude and speed (wings level), e.g. before a hard maneuver."""

    def __init__(self, alt_m, tas, heading=None, label="hard", alt_tol=100.0, tas_tol=8.0, min_time_s=4.0):
        self.alt_m = alt_m
        self.tas = tas
        self.heading = heading
        self.label = label
        self.alt_tol = alt_tol
        self.tas_tol = tas_tol
        self.min_time_s = min_time_s
        self.max_time_s = 240.0

    def begin(self, ap, st):
        self.t0 = st.t
        if self.heading is None:
            self.heading = st.heading
        ap.lateral, ap.roll_rate_max = "bank", math.radians(45.0)
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, 60.0, 0.8 * G0
        ap.nz_min, ap.nz_max = -0.5, 3.0
        ap.speed, ap.tas_cmd, ap.throttle_rate, ap.throttle_max = "tas", self.tas, 0.3, 1.0

    def step(self, ap, st):
        ap.bank_cmd = ap.heading_to_bank(st, self.heading, math.radians(30.0))
        return (
            st.t - self.t0 >= self.min_time_s
            and abs(self.alt_m - st.alt_m) < self.alt_tol
            and abs(self.tas - st.tas) < self.tas_tol
            and abs(st.roll) < math.radians(5.0)
        )


class HardTurn(Maneuver):
    """Level turn at load factor ``nz`` (4-7 g): bank from the altitude-hold law."""

    label = "hard"

    def __init__(self, nz, delta_heading, alt_m):
        self.nz = nz
        self.delta = delta_heading
        self.alt_m = alt_m

    def begin(self, ap, st):
        self.turned = 0.0
        self.last = st.heading
        self.max_time_s = 120.0
        ap.lateral, ap.roll_rate_max = "bank", math.radians(90.0)
        ap.vertical = "nz"
        ap.nz_min, ap.nz_max = -1.0, 9.0
        ap.speed, ap.tas_cmd, ap.throttle_rate, ap.throttle_max = "tas", st.tas, 0.5, 1.0
        self.n_now = 1.0

    def step(self, ap, st):
        self.turned += _wrap(st.heading - self.last)
        self.last = st.heading
        remaining = self.delta - self.turned
        sign = math.copysign(1.0, self.delta)
        # bank for a level turn at the load factor actually pulled, plus altitude hold
        vs = _clip(0.08 * (self.alt_m - st.alt_m), -30.0, 30.0)
        vert = 1.0 + _clip(0.5 * (vs - st.hdot), -0.5 * G0, 0.5 * G0) / G0
        n_eff = max(st.nz, 1.05)
        bank = math.acos(_clip(vert / (n_eff * math.cos(st.pitch)), 0.1, 1.0))
        if abs(remaining) > math.radians(30.0):
            # ramp the load factor in as the bank builds (about 1.5 s to full g)
            self.n_now = min(self.nz, self.n_now + 4.0 * ap.dt)
            ap.nz_cmd = 1.0 + (self.n_now - 1.0) * _clip(abs(st.roll) / math.radians(60.0), 0.0, 1.0)
            ap.bank_cmd = sign * max(bank, math.radians(60.0) if self.n_now < 2.0 else bank)
            return False
        # roll out: back to 1 g, wings level
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, 30.0, G0
        ap.nz_max = 9.0
        ap.bank_cmd = 0.0
        return abs(st.roll) < math.radians(5.0)


class AileronRoll(Maneuver):
    """360 deg roll at ``rate`` (rad/s, signed) with the load factor held near 1 g."""

    label = "hard"

    def __init__(self, rate, alt_m):
        self.rate = rate
        self.alt_m = alt_m
        self.max_time_s = 30.0

    def begin(self, ap, st):
        self.rolled = 0.0
        self.phase = "roll"
        ap.lateral, ap.roll_rate_cmd = "rate", self.rate
        ap.vertical, ap.nz_cmd = "nz", 1.0
        ap.nz_min, ap.nz_max = -2.0, 3.0
        ap.speed, ap.throttle_cmd, ap.throttle_rate = "throttle", 0.9, 0.5

    def step(self, ap, st):
        self.rolled += st.p * ap.dt
        if self.phase == "roll":
            ap.nz_cmd = 1.0
            # hand over to bank hold 40 deg before the full turn: it stops the roll level
            if abs(self.rolled) >= TWO_PI - math.radians(40.0):
                self.phase = "stop"
                ap.lateral, ap.bank_cmd, ap.roll_rate_max = "bank", 0.0, abs(self.rate)
                ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, 30.0, G0
            return False
        return abs(st.roll) < math.radians(5.0) and abs(st.p) < math.radians(10.0)


class Loop(Maneuver):
    """Inside loop at load factor ``nz``: 360 deg of pitch, wings held by zero roll rate."""

    label = "hard"

    def __init__(self, nz):
        self.nz = nz
        self.max_time_s = 90.0

    def begin(self, ap, st):
        self.pitched = 0.0
        ap.lateral, ap.roll_rate_cmd = "rate", 0.0
        ap.vertical = "nz"
        ap.nz_min, ap.nz_max = -1.0, 9.0
        ap.speed, ap.tas_cmd, ap.throttle_rate, ap.throttle_max = "tas", st.tas, 0.5, 1.0
        self.n_now = 1.0

    def step(self, ap, st):
        # with no roll or yaw, the flight path turns at the pitch rate
        self.pitched += st.q * ap.dt
        self.n_now = min(self.nz, self.n_now + 3.0 * ap.dt)
        if self.pitched < TWO_PI - math.radians(25.0):
            ap.nz_cmd = self.n_now
            return False
        # pull-out: level off near the entry altitude, wings level
        ap.lateral, ap.bank_cmd, ap.roll_rate_max = "bank", 0.0, math.radians(30.0)
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", st.alt_m, 40.0, G0
        ap.nz_max = self.nz
        ap.speed, ap.throttle_cmd = "throttle", 0.8
        return abs(st.pitch) < math.radians(8.0) and abs(st.hdot) < 40.0


class SplitS(Maneuver):
    """Half roll to inverted, then a pull through the lower half loop to level flight."""

    label = "hard"

    def __init__(self, nz, roll_rate):
        self.nz = nz
        self.roll_rate = roll_rate
        self.max_time_s = 90.0

    def begin(self, ap, st):
        self.phase = "roll"
        self.rolled = 0.0
        self.pitched = 0.0
        ap.lateral, ap.roll_rate_cmd = "rate", self.roll_rate
        ap.vertical, ap.nz_cmd = "nz", 0.5
        ap.nz_min, ap.nz_max = -1.5, 9.0
        ap.speed, ap.throttle_cmd, ap.throttle_rate = "throttle", 0.1, 0.5
        self.n_now = 0.5

    def step(self, ap, st):
        if self.phase == "roll":
            self.rolled += st.p * ap.dt
            ap.nz_cmd = 0.3
            if abs(self.rolled) >= math.pi - math.radians(10.0):
                self.phase = "pull"
                ap.lateral, ap.roll_rate_cmd = "rate", 0.0
            return False
        if self.phase == "pull":
            self.pitched += st.q * ap.dt
            self.n_now = min(self.nz, self.n_now + 3.0 * ap.dt)
            ap.nz_cmd = self.n_now
            if self.pitched >= math.pi - math.radians(20.0):
                self.phase = "level"
                ap.lateral, ap.bank_cmd, ap.roll_rate_max = "bank", 0.0, math.radians(30.0)
                ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", st.alt_m, 40.0, G0
                ap.nz_max = self.nz
            return False
        return abs(st.pitch) < math.radians(8.0) and abs(st.roll) < math.radians(5.0) and abs(st.hdot) < 40.0


class HighAlphaPull(Maneuver):
    """Slow down, then pull to ``alpha`` (beyond the FCS limiter) for ``hold_s``, recover.

    The FCS limits alpha to about 17 deg; for the pull the autopilot bypasses it
    (``fcs/fbw-override``) and holds the angle of attack on the elevator, with roll rate
    held at zero on the ailerons. The pull ends after ``hold_s`` or at 60 deg pitch;
    alpha is then brought back below 10 deg before the FCS is re-engaged.
    """

    label = "hard"

    def __init__(self, entry_tas, hold_s, alpha, alt_m):
        self.entry_tas = entry_tas
        self.hold_s = hold_s
        self.alpha = alpha
        self.alt_m = alt_m
        self.max_time_s = 150.0

    def begin(self, ap, st):
        self.phase = "slow"
        ap.lateral, ap.bank_cmd, ap.roll_rate_max = "bank", 0.0, math.radians(30.0)
        ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", self.alt_m, 20.0, G0
        ap.nz_min, ap.nz_max = -0.5, 3.0
        ap.speed, ap.throttle_cmd, ap.throttle_rate = "throttle", 0.0, 0.5
        self.heading = st.heading

    def step(self, ap, st):
        if self.phase == "slow":
            ap.bank_cmd = ap.heading_to_bank(st, self.heading, math.radians(20.0))
            if st.tas <= self.entry_tas:
                self.phase = "pull"
                self.t_pull = None
                ap.vertical, ap.alpha_cmd, ap._alpha_int = "alpha", st.alpha, 0.0
                ap.throttle_cmd = 1.0
                ap.lateral, ap.roll_rate_cmd = "rate", 0.0
            return False
        if self.phase == "pull":
            # ramp alpha up at 10 deg/s, hold it
            ap.alpha_cmd = min(self.alpha, ap.alpha_cmd + math.radians(10.0) * ap.dt)
            if self.t_pull is None and st.alpha > self.alpha - math.radians(1.0):
                self.t_pull = st.t
            held = self.t_pull is not None and st.t - self.t_pull >= self.hold_s
            if held or st.pitch > math.radians(60.0):
                self.phase = "unload"
            return False
        if self.phase == "unload":
            ap.alpha_cmd = max(math.radians(2.0), ap.alpha_cmd - math.radians(20.0) * ap.dt)
            if st.alpha < math.radians(10.0):
                self.phase = "recover"
                ap.vertical, ap.nz_cmd = "nz", 0.5
                ap.nz_min, ap.nz_max = -1.0, 4.0
                self.t_rec = st.t
            return False
        if self.phase == "recover":
            # push to a shallow nose-up attitude, then level off
            if st.pitch < math.radians(10.0) or st.t - self.t_rec > 10.0:
                self.phase = "level"
                ap.lateral, ap.bank_cmd = "bank", 0.0
                ap.vertical, ap.alt_cmd, ap.vs_max, ap.hddot_max = "alt", st.alt_m, 30.0, G0
            return False
        return abs(st.pitch) < math.radians(10.0) and abs(st.hdot) < 20.0 and abs(st.roll) < math.radians(5.0)
