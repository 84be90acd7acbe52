"""Sweep checkpoints: finished points saved atomically as a sweep goes, so that an
interrupted sweep (Ctrl-C, a time limit, a crash) resumes where it stopped.

The checkpoint ``OUT.checkpoint.json`` sits beside the sweep's ``--out`` file and holds
what identifies the sweep (problem hash, parameter, values, settings), its warm-start
chains and every finished point's raw result. ``synth sweep ... --resume`` reads it,
solves only the missing points along the same chains, and writes the same final file
as an uninterrupted run; the checkpoint is removed when the sweep completes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from ..core.errors import InputError
from ..core.files import json_text, write_atomic

FORMAT = "synth sweep checkpoint 1"


def checkpoint_path(out: str | Path) -> Path:
    """Where the checkpoint of the sweep writing ``out`` lives."""
    return Path(f"{out}.checkpoint.json")


@dataclass
class SweepCheckpoint:
    """A sweep's identity, chains and finished points (index -> result)."""

    path: Path
    identity: dict
    chains: list[tuple[int, int]]
    finished: dict[int, dict] = field(default_factory=dict)

    def save(self) -> None:
        """Write atomically (a temporary file, then a rename): never a torn checkpoint."""
        document = {"format": FORMAT, "identity": self.identity,
                    "chains": [list(c) for c in self.chains],
                    "finished": {str(i): r for i, r in sorted(self.finished.items())}}
        write_atomic(self.path, json_text(document), force=True)

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)

    @classmethod
    def load(cls, path: Path, identity: dict) -> SweepCheckpoint:
        """Read the checkpoint at ``path``; refuse one of another sweep (one-line error)."""
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(f"--resume: no checkpoint {path} (the sweep finished, or "
                             "never started); run without --resume") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise InputError(f"--resume: {path} is not a sweep checkpoint ({err})") from None
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            raise InputError(f"--resume: {path} is not a sweep checkpoint")
        if document.get("identity") != json.loads(json_text(identity)):
            raise InputError(f"--resume: {path} belongs to another sweep (problem, "
                             "parameter, values or settings differ); use --force to start "
                             "over")
        try:
            chains = [(int(a), int(b)) for a, b in document["chains"]]
            finished = {int(i): r for i, r in document["finished"].items()}
        except (KeyError, TypeError, ValueError, AttributeError):
            raise InputError(f"--resume: {path} is damaged; use --force to start over"
                             ) from None
        count = len(identity["values"])
        if (sorted(i for c in chains for i in range(*c)) != list(range(count))
                or not all(0 <= i < count and isinstance(r, dict) for i, r in finished.items())):
            raise InputError(f"--resume: {path} is damaged; use --force to start over")
        return cls(path, identity, chains, finished)
