"""Simulation: scenes, readings drawn from the sensor model, a mobile robot with a sensor ring."""
