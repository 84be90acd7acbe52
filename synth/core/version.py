"""The installed version, read once from the package metadata (pyproject.toml is its one
source); ``0+unknown`` when synth runs from a source tree that was never installed."""

from __future__ import annotations

import functools

DISTRIBUTION = "synth-sea"


@functools.cache
def version() -> str:
    from importlib import metadata

    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "0+unknown"
