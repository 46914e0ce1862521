"""Headless core of the host: executive, stages, runner, session, recording, spec, experiment (no file formats)."""
