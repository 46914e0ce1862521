"""Batch runs and sweeps: many experiments in lock step (runner.py), the sweep spec and its engines."""
