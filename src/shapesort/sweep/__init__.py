"""Sweeps over a grid of configs and seeds: the plan, the Ray Tune runner, and the summary."""
