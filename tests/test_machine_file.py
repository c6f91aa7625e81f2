"""The machine file: every class of bad file gives its own exact message (docs/interfaces.md)."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from railspectrum.machine import (
    MachineFileError,
    builtin_machines,
    load_machine,
    parse_machine,
    validate_machine,
)

DEFAULT_TEXT = (resources.files("railspectrum.machines") / "default-22t.toml").read_text(
    encoding="utf-8")


def edited(old: str, new: str, count: int = 1) -> str:
    """The default machine file with one edit, as a user would make it."""
    assert DEFAULT_TEXT.count(old) >= count, f"{old!r} not in the default file"
    return DEFAULT_TEXT.replace(old, new, count)


def problems(text: str, tmp_path: Path) -> list[str]:
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MachineFileError) as info:
        load_machine(path)
    return [line.replace(str(path), "m.toml") for line in info.value.lines()]


def test_default_machine_is_the_paper_machine() -> None:
    m = load_machine()
    assert m.source_label == "built-in:default-22t"
    assert m.mass_kg == pytest.approx(20745.0)
    assert m.mass_kg + m.tool.mass_kg == pytest.approx(20945.0)
    assert (m.track.half_gauge_mm, m.track.half_wheelbase_mm) == (717, 2400)
    assert [link.length_mm for link in m.links] == [1630, 3210, 2200]
    assert [c.bore_mm for c in m.cylinders] == [100, 180, 140]
    assert len(m.sha256) == 64
    # Paper values are never listed as estimates; estimates name real keys.
    assert "track.half_gauge_mm" not in m.estimated_keys
    assert "undercarriage.com_mm" in m.estimated_keys


def test_builtin_by_name_and_by_path_agree(tmp_path: Path) -> None:
    assert "default-22t" in builtin_machines()
    path = tmp_path / "copy.toml"
    path.write_text(DEFAULT_TEXT, encoding="utf-8")
    by_path = load_machine(path)
    by_name = load_machine("default-22t")
    assert by_path.sha256 == by_name.sha256
    assert by_path.model_dump() == by_name.model_dump()
    assert by_path.source_label == str(path)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        # unknown key: a typo must not fall back to a default
        ("mass_kg = 9000 ", "mas_kg = 9000 ",
         ["m.toml: undercarriage.mass_kg: required key is missing",
          "m.toml: undercarriage.mas_kg: unknown key (a typo? railspectrum keys lists "
          "the keys)"]),
        ("[tool]\n", "[tool]\ncolour = \"red\"\n",
         ["m.toml: tool.colour: unknown key (a typo? railspectrum keys lists the keys)"]),
        # a negative mass
        ("mass_kg = 1500 ", "mass_kg = -1500 ",
         ["m.toml: links[2].mass_kg: must be ≥ 0, got -1500"]),
        # a rod not thinner than its bore
        ("rod_mm = 90 ", "rod_mm = 180 ",
         ["m.toml: cylinders[2].rod_mm: C4: the rod (180 mm) must be thinner than the bore "
          "(180 mm)"]),
        # min length ≥ max
        ("length_min_mm = 1662 ", "length_min_mm = 2504 ",
         ["m.toml: cylinders[3].length_min_mm: C5: length_min_mm (2504) must be less than "
          "length_max_mm (2504)"]),
        # a stroke the pins cannot reach
        ("length_max_mm = 1535 ", "length_max_mm = 1800 ",
         ["m.toml: cylinders[1].length_max_mm: C3: the pins cannot reach 1800 mm (with pins "
          "961.8 mm and 728.0 mm from the joint the length lies between 233.8 and 1689.8 mm)"]),
        ("length_min_mm = 930 ", "length_min_mm = 200 ",
         ["m.toml: cylinders[1].length_min_mm: C3: the pins cannot reach 200 mm (with pins "
          "961.8 mm and 728.0 mm from the joint the length lies between 233.8 and 1689.8 mm)"]),
        # a dead centre inside the stroke (here at its end: pins and joint in line)
        ("length_max_mm = 1535 ",
         f"length_max_mm = {math.hypot(950, 150) + math.hypot(200, 700)!r} ",
         ["m.toml: cylinders[1].length_max_mm: C3: the stroke reaches the dead centre at "
          "1689.8 mm (pins and joint in line), where the cylinder has no lever arm"]),
        # a factor below 1
        ("stability_factor = 1.333333333333", "stability_factor = 0.75",
         ["m.toml: safety.stability_factor: must be ≥ 1, got 0.75"]),
        ("hydraulic_factor = 1.149425287356", "hydraulic_factor = 0.87",
         ["m.toml: safety.hydraulic_factor: must be ≥ 1, got 0.87"]),
        # other impossible values
        ("efficiency = 0.96 ", "efficiency = 1.2 ",
         ["m.toml: cylinders[1].efficiency: must be ≤ 1, got 1.2"]),
        ("half_gauge_mm = 717 ", "half_gauge_mm = 0 ",
         ["m.toml: track.half_gauge_mm: must be > 0, got 0"]),
        ("assembly = -1 ", "assembly = 0 ",
         ["m.toml: cylinders[3].assembly: must be 1 or -1, got 0"]),
        ("count = 2 ", "count = 1.5 ",
         ["m.toml: cylinders[1].count: must be a whole number, got 1.5"]),
        ("bore_mm = 100 ", "bore_mm = \"100\" ",
         ["m.toml: cylinders[1].bore_mm: must be a number, got '100'"]),
        ("com_mm = [0, 600, 0]", "com_mm = [0, 600]",
         ["m.toml: undercarriage.com_mm: must have 3 values, got 2"]),
        ("return_pressure_mpa = 1 ", "return_pressure_mpa = 40 ",
         ["m.toml: cylinders[1].return_pressure_mpa: C3: with return pressure 40 MPa against "
          "supply 33 MPa the cylinder has no pull force"]),
        ("min_reach_mm = 1500 ", "min_reach_mm = -5 ",
         ["m.toml: working_field.min_reach_mm: must be ≥ 0, got -5"]),
        ("min_reach_mm = 1500 ", "min_reach_mm = 1500\nmax_reach_mm = 1000",
         ["m.toml: working_field.max_reach_mm: max_reach_mm (1000) must be greater than "
          "min_reach_mm (1500)"]),
        ("min_reach_mm = 1500 ", "min_reach_mm = 1500\nmin_height_mm = 10\nmax_height_mm = 5",
         ["m.toml: working_field.max_height_mm: max_height_mm (5) must be greater than "
          "min_height_mm (10)"]),
        ('"tool.mass_kg",', '"tool.mas_kg",',
         ["m.toml: estimated_keys: 'tool.mas_kg' is not a key of this file"]),
    ],
)
def test_bad_value_gives_its_message(old: str, new: str, expected: list[str],
                                     tmp_path: Path) -> None:
    assert problems(edited(old, new), tmp_path) == expected


def test_every_problem_is_reported_once(tmp_path: Path) -> None:
    text = edited("mass_kg = 7800 ", "mass_kg = -7800 ")
    text = text.replace("rod_mm = 80 ", "rod_mm = 150 ")
    assert problems(text, tmp_path) == ["m.toml: platform.mass_kg: must be ≥ 0, got -7800"]
    # Relations are checked once single values are right.
    text = edited("rod_mm = 80 ", "rod_mm = 150 ")
    assert problems(text, tmp_path) == [
        "m.toml: cylinders[3].rod_mm: C5: the rod (150 mm) must be thinner than the bore "
        "(140 mm)"]


def test_link_and_cylinder_counts(tmp_path: Path) -> None:
    raw = tomllib.loads(DEFAULT_TEXT)
    raw["links"] = raw["links"][:2]
    with pytest.raises(MachineFileError) as info:
        validate_machine(raw, "m.toml")
    assert info.value.lines() == [
        "m.toml: links: needs exactly 3 [[links]] tables (L3, L4, L5), got 2"]


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("name = \n", encoding="utf-8")
    with pytest.raises(MachineFileError) as info:
        load_machine(path)
    (line,) = info.value.lines()
    assert line.startswith(f"{path}: is not valid TOML: ")
    with pytest.raises(MachineFileError) as info:
        load_machine(tmp_path / "absent.toml")
    assert info.value.lines() == [
        f"{tmp_path / 'absent.toml'}: no such file or built-in machine (built-in machines: "
        f"default-22t)"]
    with pytest.raises(MachineFileError) as info:
        parse_machine(b"\xff\xfe", "bin.toml")
    assert info.value.lines() == ["bin.toml: is not UTF-8 text"]
    with pytest.raises(MachineFileError) as info:
        load_machine(tmp_path)
    assert info.value.lines() == [f"{tmp_path}: is a directory, not a machine file"]


def test_cylinder_forces_eq24() -> None:
    """Push and pull of eq. (24) with the d_3l → d_i1 erratum (default-machine.md figures)."""
    m = load_machine()
    got = [(round(c.push_force_n / 1e3, 1), round(c.pull_force_n / 1e3, 1)) for c in m.cylinders]
    assert got == [(489.9, 238.7), (787.8, 580.2), (477.7, 313.7)]
