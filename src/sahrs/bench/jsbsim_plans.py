"""The maneuver plans of the JSBSim flights (:mod:`sahrs.bench.jsbsim_flight`).

A plan is a list of :mod:`sahrs.bench.autopilot` segments drawn from a seeded generator:
calm legs (level flight, coordinated turns, climbs and descents) and hard blocks (high-g
turns, aileron rolls, a loop, a split-S, a high-alpha pull), combined per scenario.
"""

from __future__ import annotations

import math

import numpy as np

from sahrs.bench import autopilot as ap_mod
from sahrs.errors import InputError
from sahrs import G0

#: Scenario names (append new ones: the index seeds the scenario's draws).
SCENARIOS = ("calm", "hard", "mixed", "long", "hard-start")

__all__ = ["SCENARIOS", "build_plan"]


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


def build_plan(scenario, rng, duration_s, alt_m, tas):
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
        # first hard maneuver (its Setup is dropped; :func:`sahrs.bench.jsbsim_flight.fly` trims there)
        block, calm_alt, tas = _hard_block(rng)
        lead = float(rng.uniform(6.0, 8.0))
        tail, _, _ = _calm_plan(rng, float(rng.uniform(150.0, 180.0)), calm_alt, tas, sweep=False)
        return [ap_mod.Cruise(lead, None, block[0].alt_m, block[0].tas)] + block[1:] + tail
    raise InputError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
