"""plant package (see README)."""
