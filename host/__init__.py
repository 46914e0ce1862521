"""host package (see README)."""
