"""A problem file from datasheet values (``synth new``; paper Sec. II, Table I).

The model of eq. (1) lives on the output side of the gearbox. A rotor inertia
``J_rotor`` and a viscous damping ``b_motor`` quoted at the motor shaft reflect through
the gear ratio ``N`` (motor turns per output turn) as ``Jm = N² J_rotor`` and
``Bm = N² b_motor``; a spring and a link on the output side are already there
(``Ks``, ``Jj``). A link-inertia range over the workspace becomes an ``[uncertainty]``
entry around its midpoint. The reflection is written into the file's comments.
"""

from __future__ import annotations

import math

from .errors import InputError
from .units import parse_quantity, parse_rate_hz, parse_time


def _positive(value: float, what: str, allow_zero: bool = False) -> float:
    if not (value > 0 or (allow_zero and value == 0)):
        need = "non-negative" if allow_zero else "positive"
        raise InputError(f"{what} = {value!r} must be {need}")
    return value


def datasheet_problem(rotor_inertia: str, gear_ratio: str, motor_damping: str,
                      spring_rate: str, link_inertia: str, controller_rate: str | None = None,
                      delay: str | None = None, name: str = "new") -> tuple[str, dict]:
    """The problem-file text and the reflected values ``{Jm, Bm, Ks, Jj, Jj_range}``."""
    J_rotor = _positive(parse_quantity(rotor_inertia, "inertia", "--rotor-inertia"),
                        "--rotor-inertia")
    try:
        N = float(gear_ratio.split(":")[0]) / (float(gear_ratio.split(":")[1])
                                               if ":" in gear_ratio else 1.0)
    except (ValueError, ZeroDivisionError):
        raise InputError(f"--gear-ratio {gear_ratio!r}: a number (motor turns per output turn), "
                         "e.g. 160 or 160:1") from None
    if not (math.isfinite(N) and N >= 1):
        raise InputError(f"--gear-ratio {gear_ratio!r}: must be >= 1 (motor turns per output "
                         "turn)")
    b_motor = _positive(parse_quantity(motor_damping, "damping", "--motor-damping"),
                        "--motor-damping", allow_zero=True)
    Ks = _positive(parse_quantity(spring_rate, "stiffness", "--spring-rate"),
                   "--spring-rate")
    low_text, sep, high_text = link_inertia.partition(":")
    Jj_low = _positive(parse_quantity(low_text, "inertia", "--link-inertia"),
                       "--link-inertia")
    Jj_high = (_positive(parse_quantity(high_text, "inertia", "--link-inertia"),
                         "--link-inertia") if sep else Jj_low)
    if Jj_high < Jj_low:
        raise InputError(f"--link-inertia {link_inertia!r}: give LOW:HIGH in order")
    Jm, Bm = N * N * J_rotor, N * N * b_motor
    if not (math.isfinite(Jm) and math.isfinite(Bm)):
        raise InputError(f"--gear-ratio {gear_ratio!r}: N^2 x --rotor-inertia / --motor-damping "
                         "overflows (Jm, Bm reflected to the output side are not finite)")
    Jj = 0.5 * (Jj_low + Jj_high)
    T = parse_time(delay, "--delay") if delay is not None else 0.0
    if T < 0:
        raise InputError(f"--delay {delay!r}: must be non-negative")
    rate = parse_rate_hz(controller_rate, "--controller-rate") if controller_rate else None
    if rate is not None and not rate > 0:
        raise InputError(f"--controller-rate {controller_rate!r}: must be positive")
    lines = [
        f"# {name}: built by synth new from datasheet values.",
        "# Reflected to the output side through the gear ratio N (motor turns per output turn):",
        f"#   N = {N:.10g}",
        f"#   Jm = N^2 J_rotor = {N:.10g}^2 x {J_rotor:.6g} kg m^2 = {Jm:.6g} kg m^2",
        f"#   Bm = N^2 b_motor = {N:.10g}^2 x {b_motor:.6g} Nm s/rad = {Bm:.6g} Nm s/rad",
        f"#   Ks = {Ks:.6g} Nm/rad (spring on the output side: not reflected)",
        (f"#   Jj = {Jj:.6g} kg m^2 (link on the output side)" if not sep else
         f"#   Jj = {Jj:.6g} kg m^2, the midpoint of the workspace range "
         f"{Jj_low:.6g}-{Jj_high:.6g} kg m^2 ([uncertainty])"),
        "# Datasheet values omit friction, gearbox compliance and the loop delay: identify the",
        "# plant on the bench (synth identify) before loading gains onto hardware.",
        f'name = "{name}"',
        'description = "from datasheet values (synth new)"',
        "",
        "[plant]",
        f"Jm_kg_m2 = {Jm!r}",
        f"Bm_nm_s_per_rad = {Bm!r}",
        f"Ks_nm_per_rad = {Ks!r}",
        f"Jj_kg_m2 = {Jj!r}",
        "",
        "[design]",
        f"delay_s = {T!r}" + ("" if delay is not None else
                              "  # not on a datasheet: measure it (synth identify)"),
    ]
    if rate is not None:
        lines.append(f"sample_rate_hz = {rate!r}  # controller rate")
    lines += ["", "[requirements]", "psi_rad = 0.3", "phase_margin_deg = 30.0",
              'certificate = "design"']
    if sep and Jj_high > Jj_low:
        lines += ["", "[uncertainty]", "# the link inertia over the workspace (datasheet range)",
                  f"Jj_kg_m2 = [{Jj_low!r}, {Jj_high!r}]"]
    values = {"Jm": Jm, "Bm": Bm, "Ks": Ks, "Jj": Jj, "Jj_range": (Jj_low, Jj_high),
              "gear_ratio": N, "sample_rate_hz": rate, "delay_s": T}
    return "\n".join(lines) + "\n", values
