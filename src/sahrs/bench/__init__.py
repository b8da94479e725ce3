"""Simulation bench: JSBSim truth flights, kinematic trajectories, sensor error models."""
