"""Wiring: builds a world and a brain from a scenario, runs the clock, logs, scores."""
