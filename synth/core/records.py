"""Bench-experiment records: one CSV per experiment, checked on load (paper Sec. VI-A;
docs/theory.md §13).

Format
------
Comment lines at the top, ``# key: value``, then a header row and one row per sample::

    # experiment: free
    # K1: 0.0
    # B1: 0.0
    # K2: 0.0
    # B2: 0.0
    t_s,tau_m_nm,th_m_rad,th_s_rad,tau_j_nm,r
    0.0000,0.12,0.0,0.0,0.0,0.12
    ...

Columns (SI, reflected to the output side; the order is free):

============  ======================================================================
``t_s``       sample time [s], strictly increasing, uniform (see :data:`UNIFORM_TOLERANCE`)
``tau_m_nm``  the motor torque command as the controller issued it [Nm]; the transport
              delay until it acts is identified, the hold between samples is modelled
``th_m_rad``  motor angle [rad]
``th_s_rad``  spring deflection [rad], ``th_j = th_m + th_s`` (eq. 1)
``tau_j_nm``  optional: output load cell [Nm]
``r``         optional: the excitation signal (any unit); with it the frequency responses
              are the indirect closed-loop estimates, unbiased under feedback
============  ======================================================================

Header keys: ``experiment`` (required) is ``clamped`` (output locked), ``free`` (joint
inertia attached, output free) or ``output-driven`` (torque applied at the output, the
gains running); ``K1``, ``B1``, ``K2``, ``B2`` the feedback gains active during the
test [Nm/rad, Nm s/rad] (0 or absent: open loop); ``velocity`` (backward | tustin)
and ``compute_delay_samples`` describe the firmware that ran them; ``description`` is
free text. Several files of one kind are repeats.

Every problem is one line (:class:`~synth.core.errors.InputError`): a missing or misspelt
column (did-you-mean), NaN or infinite samples, time not increasing, non-uniform
sampling, too few samples, an unknown header key.
"""

from __future__ import annotations

import difflib
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError

REQUIRED_COLUMNS = ("t_s", "tau_m_nm", "th_m_rad", "th_s_rad")
OPTIONAL_COLUMNS = ("tau_j_nm", "r")
COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
KINDS = ("clamped", "free", "output-driven")
GAIN_KEYS = ("K1", "B1", "K2", "B2")
HEADER_KEYS = ("experiment", *GAIN_KEYS, "velocity", "compute_delay_samples", "description")
UNIFORM_TOLERANCE = 1e-3  # max |dt - Ts| / Ts over the record (timestamp jitter allowed)
MIN_SAMPLES = 64
MAX_BYTES = 400_000_000  # one record file; bounded memory


@dataclass(frozen=True)
class Record:
    """One experiment: uniformly sampled signals (SI) and its header.

    ``columns`` maps each present column name to its samples; ``gains`` are K1..B2
    (zeros for open loop); ``sample_rate_hz`` is ``1 / mean(dt)``.
    """

    source: str
    kind: str
    columns: dict[str, np.ndarray]
    gains: dict[str, float]
    sample_rate_hz: float
    header: dict[str, str] = field(default_factory=dict)

    @property
    def closed_loop(self) -> bool:
        return any(v != 0 for v in self.gains.values())

    @property
    def duration_s(self) -> float:
        return len(self.columns["t_s"]) / self.sample_rate_hz

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def has(self, name: str) -> bool:
        return name in self.columns


def _hint(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else ""


def parse_record(text: str, source: str = "<record>") -> Record:
    """A :class:`Record` from the CSV text (see the module docstring)."""
    header: dict[str, str] = {}
    index, position, header_row = 0, 0, None
    while position < len(text):  # the comment lines and the header row, not the data
        end = text.find("\n", position)
        end = len(text) if end < 0 else end
        raw = text[position:end].rstrip("\r")
        position = end + 1
        if not (raw.startswith("#") or not raw.strip()):
            header_row = raw
            break
        line = raw.lstrip("#").strip()
        index += 1
        if not line:
            continue
        key, sep, value = line.partition(":")
        key = key.strip()
        if not sep:
            raise InputError(f"{source}: comment line {index}: expected '# key: value', got "
                             f"{line[:40]!r}")
        if key not in HEADER_KEYS:
            raise InputError(f"{source}: unknown header key {key!r}{_hint(key, HEADER_KEYS)} "
                             f"(known: {', '.join(HEADER_KEYS)})")
        if key in header:
            raise InputError(f"{source}: header key {key!r} is given twice")
        header[key] = value.strip()
    if header_row is None:
        raise InputError(f"{source}: no header row (expected columns {', '.join(COLUMNS)})")
    names = [n.strip() for n in header_row.split(",")]
    for name in names:
        if name not in COLUMNS:
            raise InputError(f"{source}: unknown column {name!r}{_hint(name, COLUMNS)} "
                             f"(columns: {', '.join(COLUMNS)})")
    if len(set(names)) != len(names):
        raise InputError(f"{source}: a column is given twice in the header row")
    for name in REQUIRED_COLUMNS:
        if name not in names:
            raise InputError(f"{source}: missing column {name!r} (required: "
                             f"{', '.join(REQUIRED_COLUMNS)})")
    kind = header.get("experiment")
    if kind is None:
        raise InputError(f"{source}: missing header line '# experiment: KIND' with KIND one of "
                         f"{', '.join(KINDS)}")
    if kind not in KINDS:
        raise InputError(f"{source}: experiment {kind!r} is not one of {', '.join(KINDS)}"
                         f"{_hint(kind, KINDS)}")
    gains = {}
    for key in GAIN_KEYS:
        raw = header.get(key, "0")
        try:
            gains[key] = float(raw)
        except ValueError:
            raise InputError(f"{source}: header {key}: {raw!r} is not a number (Nm/rad or "
                             "Nm s/rad)") from None
        if not math.isfinite(gains[key]):
            raise InputError(f"{source}: header {key}: {raw!r} must be finite")
    data = _numbers(text[position:], len(names), source)
    if data.size == 0:
        raise InputError(f"{source}: no data rows")
    if data.shape[1] != len(names):
        raise InputError(f"{source}: data rows have {data.shape[1]} values, the header names "
                         f"{len(names)} columns")
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise InputError(f"{source}: column {names[col]!r} row {row + 1} is {data[row, col]!r}; "
                         "every sample must be finite")
    columns = {name: data[:, i].copy() for i, name in enumerate(names)}
    return _checked(Record(source, kind, columns, gains, 0.0, header))


def _numbers(body: str, width: int, source: str) -> np.ndarray:
    """The data rows (``body``: the text after the header row) as a ``(rows, width)`` array: pandas' C reader if installed, else (and
    for any row it does not read cleanly) numpy's, with row-by-row parsing for the
    message."""
    fast = _fast_numbers(body, width)
    if fast is not None:
        return fast
    rows = [line for line in body.splitlines() if line.strip()]
    if not rows:
        return np.zeros((0, width))
    return _numpy_numbers(rows, width, source)


def _fast_numbers(body: str, width: int) -> np.ndarray | None:
    """The data rows by pandas' C reader (about 3x numpy's on bench records: 20 s at 2 kHz,
    0.026 s against 0.085 s of CPU each), when pandas is installed (``pip install
    synth-sea[fast]``); None when it is not, or the rows are anything but a clean table of
    finite numbers (then :func:`_numpy_numbers` reads them and names the problem)."""
    try:
        import pandas
    except ImportError:
        return None
    try:
        frame = pandas.read_csv(io.StringIO(body), header=None, engine="c", dtype=float)
    except (ValueError, pandas.errors.ParserError):  # not numbers, ragged rows, no rows
        return None
    data = frame.to_numpy(dtype=float)
    if data.ndim != 2 or data.shape[1] != width or not np.isfinite(data).all():
        return None
    return data


def _numpy_numbers(rows: list[str], width: int, source: str) -> np.ndarray:
    """The data rows by numpy's reader, row by row where it fails (for the message)."""
    import warnings

    text = ",".join(rows)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            flat = np.fromstring(text, dtype=float, sep=",")
        except ValueError:  # newer numpy: unmatched data is an error, not a warning
            flat = np.zeros(0)
    if flat.size == len(rows) * width and all(row.count(",") == width - 1 for row in rows):
        return flat.reshape(len(rows), width)
    for number, row in enumerate(rows, start=1):
        parts = row.split(",")
        if len(parts) != width:
            raise InputError(f"{source}: data row {number} has {len(parts)} values, the header "
                             f"names {width} columns")
        for part in parts:
            try:
                float(part)
            except ValueError:
                raise InputError(f"{source}: data row {number}: {part.strip()[:30]!r} is not a "
                                 "number") from None
    raise InputError(f"{source}: the data rows could not be read as numbers")


def _checked(record: Record) -> Record:
    """Sampling checks; fills in ``sample_rate_hz``."""
    source, t = record.source, record.columns["t_s"]
    if len(t) < MIN_SAMPLES:
        raise InputError(f"{source}: {len(t)} samples; at least {MIN_SAMPLES} are needed")
    dt = np.diff(t)
    if not (dt > 0).all():
        row = int(np.argmax(dt <= 0)) + 2
        raise InputError(f"{source}: time not increasing at row {row} (t_s = {t[row - 1]!r} s "
                         f"after {t[row - 2]!r} s)")
    period = (t[-1] - t[0]) / (len(t) - 1)
    jitter = float(np.max(np.abs(dt - period)) / period)
    if jitter > UNIFORM_TOLERANCE:
        row = int(np.argmax(np.abs(dt - period))) + 2
        raise InputError(f"{source}: non-uniform sampling: step {dt[row - 2]:.6g} s at row {row} "
                         f"differs from the mean {period:.6g} s by {jitter:.2%} (tolerance "
                         f"{UNIFORM_TOLERANCE:.1%}); resample first")
    velocity = record.header.get("velocity")
    if velocity is not None and velocity not in ("backward", "tustin"):
        raise InputError(f"{source}: header velocity: {velocity!r} is not backward or tustin")
    if "compute_delay_samples" in record.header:
        try:
            d = float(record.header["compute_delay_samples"])
        except ValueError:
            d = math.nan
        if not (math.isfinite(d) and d >= 0):
            raise InputError(f"{source}: header compute_delay_samples: "
                             f"{record.header['compute_delay_samples']!r} must be a number >= 0")
    return Record(source, record.kind, record.columns, record.gains, 1.0 / period,
                  record.header)


def load_record(path: str | Path) -> Record:
    """Read one record file (one-line :class:`InputError` on any problem)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such record file")
    if path.stat().st_size > MAX_BYTES:
        raise InputError(f"{path}: {path.stat().st_size} bytes; records above {MAX_BYTES} "
                         "bytes are refused (split or decimate it)")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not a UTF-8 text file ({err.reason})") from None
    return parse_record(text, str(path))


def record_text(record_columns: dict[str, np.ndarray], kind: str,
                gains: dict[str, float] | None = None, extra: dict[str, str] | None = None
                ) -> str:
    """The CSV text of a record (the inverse of :func:`parse_record`)."""
    if kind not in KINDS:
        raise InputError(f"experiment {kind!r} is not one of {', '.join(KINDS)}")
    lines = [f"# experiment: {kind}"]
    for key in GAIN_KEYS:
        lines.append(f"# {key}: {float((gains or {}).get(key, 0.0))!r}")
    for key, value in (extra or {}).items():
        lines.append(f"# {key}: {value}")
    names = [n for n in COLUMNS if n in record_columns]
    lines.append(",".join(names))
    data = np.column_stack([np.asarray(record_columns[n], float) for n in names])
    buffer = io.StringIO()
    np.savetxt(buffer, data, delimiter=",", fmt="%.10g")
    return "\n".join(lines) + "\n" + buffer.getvalue()
