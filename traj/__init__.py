"""traj package (see README)."""
