"""A machine file with the duties of issue 8, for the tests of charts, reports and stamps.

The paper's machine as it was built in before the duties (``tests/data/paper-22t.toml``)
with ``track.oscillating_axle = "front"`` and three duties: the paper's (``[safety]``'s
factors), "rail static, axle locked" (k_s 4/3, k_1 1/0.9, k_h 1/0.87, a sector over the
front end) and "rail lift-and-carry, axle free" (k_s 1.5, k_h 1/0.87, a least wheel load
of 10 kN).
"""

from __future__ import annotations

from pathlib import Path

from railspectrum.machine import Machine, load_machine

__all__ = ["DUTIES", "PAPER", "duty_machine", "duty_machine_text"]

#: The paper's machine file, as built in before the duties.
PAPER = Path(__file__).parent / "data" / "paper-22t.toml"

#: The ``[[duties]]`` tables appended to it.
DUTIES = '''
[[duties]]
name = "paper"

[[duties]]
name = "rail static, axle locked"
axle = "locked"
stability_factor = 1.333333333333
wheel_lift_factor = 1.111111111111
hydraulic_factor = 1.149425287356
sectors = [{ name = "over the front end", slew_deg = [80, 100] }]

[[duties]]
name = "rail lift-and-carry, axle free"
axle = "free"
stability_factor = 1.5
hydraulic_factor = 1.149425287356
min_wheel_load_kN = 10
'''


def duty_machine_text() -> str:
    """The machine file's text: the paper's file, an oscillating front axle, the duties."""
    text = PAPER.read_text(encoding="utf-8")
    lines = []
    for line in text.splitlines():
        lines.append(line)
        if line.strip() == "[track]":
            lines.append('oscillating_axle = "front"')
    return "\n".join(lines) + "\n" + DUTIES


def duty_machine(folder: Path) -> tuple[Machine, Path]:
    """Write the machine file into ``folder`` and load it: (machine, path)."""
    path = folder / "duties-22t.toml"
    path.write_text(duty_machine_text(), encoding="utf-8")
    return load_machine(str(path)), path
