"""Replay of saved logs, plots and the thesis's experiment report."""
