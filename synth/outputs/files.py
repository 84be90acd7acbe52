"""Writing files safely: see :mod:`synth.core.files` (the checkpoints of the synthesis
side write through it too, so it lives in the core; re-exported here)."""

from ..core.files import check_writable, json_text, write_atomic

__all__ = ["check_writable", "json_text", "write_atomic"]
