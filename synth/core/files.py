"""Writing files safely: atomically (temporary file, then rename), never over an
existing file unless asked, and byte-for-byte reproducible for the same inputs."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from .errors import InputError


def check_writable(path: str | Path, force: bool) -> Path:
    """Refuse early (before any work) when ``path`` exists and ``force`` is off."""
    target = Path(path)
    if target.exists() and not force:
        raise InputError(f"{target} exists; pass --force to replace it")
    if not target.parent.exists():
        raise InputError(f"{target}: folder {target.parent} does not exist")
    return target


def write_atomic(path: str | Path, data: bytes | str, force: bool = False) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename."""
    target = check_writable(path, force)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    try:
        os.fchmod(handle, 0o666 & ~_umask())  # mkstemp makes 0600; a file of ours honours
        with os.fdopen(handle, "wb") as stream:  # the umask, as open() would (0644 usually)
            stream.write(payload)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target


def _umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def json_text(data) -> str:
    """Deterministic JSON: sorted keys, no NaN/Infinity (those become null upstream)."""
    return json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n"
