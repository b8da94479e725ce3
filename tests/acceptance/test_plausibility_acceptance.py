"""The physics plausibility checks on the JSBSim flights: no false alarm, every mistake caught.

Each scenario and seed passes unchanged; each unit mistake of
``tests/unit/test_plausibility.py`` made on a maneuvering flight is refused naming its
column.
"""

from __future__ import annotations

import dataclasses

import pytest
from conftest import simulated_flight
from unit.test_plausibility import MISTAKES

from sahrs.io import plausibility as pl

pytest.importorskip("jsbsim")

pytestmark = pytest.mark.acceptance

FLIGHTS = [("calm", 1), ("calm", 2), ("hard", 1), ("hard", 2), ("mixed", 1), ("long", 1)]


@pytest.mark.parametrize("scenario, seed", FLIGHTS)
def test_no_false_alarm(scenario, seed):
    rec = simulated_flight(scenario, seed)
    assert pl.problems(rec.sensors, rec.ins) == []
    assert pl.problems(rec.sensors, None) == []  # without the INS attitude: the gyro-based checks
    no_mag = dataclasses.replace(rec.sensors, mag_b_nT=rec.sensors.mag_b_nT * float("nan"))
    assert pl.problems(no_mag, None) == []  # and without the magnetometer: the gyro bias fitted


@pytest.mark.parametrize("scenario, seed", FLIGHTS)
@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_every_mistake_is_caught(scenario, seed, mistake):
    rec = simulated_flight(scenario, seed)
    change, column, word = MISTAKES[mistake]
    found = pl.problems(dataclasses.replace(rec.sensors, **change(rec.sensors)), rec.ins)
    assert found and column in found[0].columns and word in found[0].message, (mistake, found)
