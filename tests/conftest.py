"""Shared test fixtures: where the read-only shared data lives, seeded RNGs, units."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SAHRS_SHARED", REPO.parent / "shared"))
FLIGHTLOGS = SHARED / "flightlogs"

# Physical units for tolerances: ``assert err < 0.1 * deg``.
deg = np.pi / 180.0
nT = 1.0


@pytest.fixture
def rng():
    """A seeded generator: every test that draws random numbers is reproducible."""
    return np.random.default_rng(20261212)


@pytest.fixture
def flightlogs():
    """Folder of the real flight logs; skips (saying why) where it is absent."""
    if not FLIGHTLOGS.is_dir():
        pytest.skip(f"real flight logs not found at {FLIGHTLOGS} (set SAHRS_SHARED)")
    return FLIGHTLOGS


_FLIGHTS: dict = {}


def simulated_flight(scenario: str, seed: int, **options):
    """A simulated flight (``sahrs.bench.simulate``), memoized for the whole test session.

    Many tests judge the same flights; simulating each (scenario, seed, options) once
    keeps CI short. The returned FlightRecord is frozen (read-only dataclasses); do not
    modify its arrays.
    """
    key = (scenario, seed, tuple(sorted(options.items())))
    if key not in _FLIGHTS:
        from sahrs.bench import simulate

        _FLIGHTS[key] = simulate(scenario, seed, **options)
    return _FLIGHTS[key]
