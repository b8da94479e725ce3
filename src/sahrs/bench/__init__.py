"""Simulation bench: JSBSim truth flights, kinematic trajectories, sensor error models.

``sahrs.bench.simulate(scenario, seed, ...)`` is the one call that makes a complete
flight record (the function; its module is :mod:`sahrs.bench.simulate`, reach it with
``from sahrs.bench.simulate import ...``).
"""

from sahrs.bench.simulate import simulate

__all__ = ["simulate"]
