"""`synth verify` / `synth optimize` output a person reads: no line wider than 100 columns
(tables wrap their long cells) unless --wide asks for the full rows; the verdict and the
readiness grade come first; a digital result states rate, estimator and computation delay
in its header."""

import pytest

from synth.cli import main

WIDTH = 100
DIGITAL_GAINS = ("K1=57901.93161500674,B1=236.64813205372292,K2=-36653.03538768733,"
                 "B2=-172.64301900392195")
COMMANDS = [
    ["verify"],
    ["verify", "--psi", "0.3", "--delay", "1ms", "--gains", DIGITAL_GAINS],
    ["verify", "--delay", "0", "--gains", DIGITAL_GAINS, "--sample-rate", "4kHz"],
    ["verify", "--uncertain", "Jj=±10%"],
    ["verify", "--environment", "stiffness=5000,damping=2", "--filter", "200Hz"],
]


def output(capsys, argv):
    main([*argv, "--time-limit", "none"])
    return capsys.readouterr().out.splitlines()


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: " ".join(a[:5]))
def test_no_line_wider_than_100_columns(argv, capsys):
    lines = output(capsys, argv)
    too_wide = [line for line in lines if len(line) > WIDTH]
    assert not too_wide, too_wide[:3]
    assert lines[1].split(":")[0] in ("VERIFIED", "NOT VERIFIED", "INCONCLUSIVE")
    assert lines[2 if "--sample-rate" not in argv else 3].startswith("readiness: ")


@pytest.mark.slow
def test_wide_gives_the_full_rows(capsys):
    narrow = output(capsys, COMMANDS[1])
    wide = output(capsys, [*COMMANDS[1], "--wide"])
    assert max(map(len, wide)) > WIDTH
    row = next(line for line in wide if "design joint stable" in line)
    assert "min zeta" in row  # the whole measured cell on one line
    assert len(wide) < len(narrow)


def test_digital_header_states_rate_estimator_and_delay(capsys):
    lines = output(capsys, COMMANDS[2])
    assert lines[2].startswith("digital 4000 Hz: ")
    setup = "\n".join(lines[:30])
    digital = next(i for i, line in enumerate(lines) if line.startswith("digital  4000 Hz"))
    text = " ".join(lines[digital:digital + 2])
    assert "1 sample(s) computation delay" in text and "velocity estimator backward" in text
    assert setup.index("digital  4000 Hz") < setup.index("gain  value")


@pytest.mark.slow
def test_robust_optimize_fits(capsys):
    lines = output(capsys, ["optimize", "--delay", "1ms", "--uncertain", "Jj=±5%"])
    assert all(len(line) <= WIDTH for line in lines), [x for x in lines if len(x) > WIDTH]
    assert lines[2].startswith("readiness: ")
