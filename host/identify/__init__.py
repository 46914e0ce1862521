"""Friction identification on the emulated arm: Section 5.4's method (thesis.py) on the lab's bench (lab.py)."""
