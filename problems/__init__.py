"""Bundled problem files (read with importlib.resources)."""
