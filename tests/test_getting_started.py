"""What a new user meets first (issue 10, items 2, 5, 10, 11): a payload permitted nowhere,
the drawing's format, a machine file to start from and the reference of its keys, and big
outputs said before they are written."""

from __future__ import annotations

import json
import os
import re
import stat
import tomllib
import typing
from collections.abc import Callable
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import RunCli
from hypothesis import given
from hypothesis import strategies as st
from pydantic import BaseModel

import railspectrum
from railspectrum.errors import ExitStatus, InputError, MachineFileError
from railspectrum.io.files import format_bytes as io_format_bytes
from railspectrum.machine import Machine, field_description, key_reference, load_machine
from railspectrum.memory import format_bytes, memory_limit
from railspectrum.render.report import _results
from railspectrum.run import positions_file_bytes
from railspectrum.sweep import (
    SweepResult,
    SweepSettings,
    run_sweep,
    sweep_memory_bytes,
    working_positions,
)

# --------------------------------------------------------------------------------------
# Item 5: draw --out chooses the format from the suffix

#: The first bytes of each format (file magic).
MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".svg": b"<?xml", ".pdf": b"%PDF-"}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["m.png", "m.svg", "m.pdf", "M.SVG"])
def test_draw_writes_the_format_of_the_suffix(name: str, tmp_path: Path,
                                              run_cli: RunCli) -> None:
    out = tmp_path / name
    code, _, err = run_cli(["draw", "--slew", "38", "--out", str(out)])
    assert code == 0, err
    data = out.read_bytes()
    assert data.startswith(MAGIC[out.suffix.lower()])
    if out.suffix.lower() == ".svg":
        assert b"<svg" in data[:1000] and b"railspectrum" in data  # the stamp as dc:source
    # The same inputs, the same bytes (no date, no random ids).
    again = tmp_path / f"again{out.suffix}"
    assert run_cli(["draw", "--slew", "38", "--out", str(again)])[0] == 0
    assert again.read_bytes() == data


@pytest.mark.parametrize(("args", "expected"), [
    (["draw", "--out", "x.jpg"],
     "railspectrum: error: --out x.jpg: '.jpg' is not a picture format of a drawing; "
     "give .png, .svg or .pdf"),
    (["draw", "--out", "machine"],
     "railspectrum: error: --out machine: no suffix to choose the picture format by; "
     "give .png, .svg or .pdf"),
    (["check", "--draw", "m.gif"],
     "railspectrum: error: --draw m.gif: '.gif' is not a picture format of a drawing; "
     "give .png, .svg or .pdf"),
])
def test_draw_refuses_an_unknown_suffix(args: list[str], expected: str, tmp_path: Path,
                                        run_cli: RunCli,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, stdout, err = run_cli(args)
    assert code == ExitStatus.BAD_INPUT == 2
    assert err.splitlines() == [expected]
    assert stdout == "" and list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# Item 2: a payload permitted nowhere says so, and gives the largest payload permitted


def _words(text: str) -> str:
    return " ".join(text.split())


def test_a_payload_permitted_nowhere_gives_the_largest_permitted_one(
        tmp_path: Path, small_run: Callable[..., str], default_machine: Machine) -> None:
    out = tmp_path / "out"
    stdout = _words(small_run(out, "--payload", "50000"))
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    pay = summary["results"]["payload"]
    # Independently: the largest m_t of every configuration less the tool, and where.
    table = pq.read_table(out / "positions.parquet")
    mt = np.asarray(table["mt_kg"])
    k = int(np.argmax(mt))
    tool = default_machine.tool.mass_kg
    big = pay["largest_permitted_payload_kg"]
    assert pay["permitted_nowhere"] is True and pay["permitted_share"] == 0.0
    assert big["value"] == float(mt[k]) - tool
    assert big["limited_by"] == table["limited_by"][k].as_py()
    assert big["slew_deg"] == table["slew_deg"][k].as_py()
    assert big["strokes_mm"] == [table[c][k].as_py() for c in ("c3_mm", "c4_mm", "c5_mm")]
    assert big["tip_mm"] == {"reach": table["x6_mm"][k].as_py(),
                             "height": table["y6_mm"][k].as_py()}
    # The existing keys keep their meaning.
    assert summary["results"]["largest_allowable_mass_kg"]["value"] == float(mt[k])
    assert summary["results"]["largest_wheel_load_kN"] == {"value": None}
    strokes = ", ".join(f"{c:,.0f}" for c in big["strokes_mm"])
    assert (f"payload 50,000 kg (+ tool = {50000 + tool:,g} kg) is permitted nowhere in the "
            f"working space; the largest payload permitted anywhere is {big['value']:,.0f} kg "
            f"(limited by {big['limited_by']}, at φ2 = {big['slew_deg']:g}°, strokes "
            f"{strokes} mm, tip reach {big['tip_mm']['reach']:,.0f} mm, height "
            f"{big['tip_mm']['height']:,.0f} mm)") in stdout
    assert "largest wheel load none: the payload 50,000 kg is permitted nowhere" in stdout
    assert "allowable total mass" in stdout  # the allowable masses are still shown
    assert "no position in the working field" not in stdout
    # The report says it too.
    html = _results(summary)
    assert "no position in the working field" not in html
    assert (f"is <b>permitted nowhere</b> in the working space; the largest payload "
            f"permitted anywhere is {big['value']:,.0f} kg, limited by {big['limited_by']}, "
            f"at φ2 = {big['slew_deg']:g}°") in html


def test_the_largest_permitted_payload_is_the_threshold(default_machine: Machine) -> None:
    """Just below the largest permitted payload some position permits it, just above none."""
    settings = SweepSettings(slew_deg=(0.0, 40.0, 90.0), per_cylinder=5, payload_kg=50000.0)
    nowhere = run_sweep(default_machine, settings, keep_positions=False).summary
    big = nowhere["results"]["payload"]["largest_permitted_payload_kg"]["value"]
    for payload, expect_nowhere in ((big - 1.0, False), (big * (1 + 1e-9), True)):
        s = run_sweep(default_machine, replace(settings, payload_kg=payload),
                      keep_positions=False).summary["results"]["payload"]
        assert s["permitted_nowhere"] is expect_nowhere
        assert (s["permitted_share"] == 0.0) is expect_nowhere
        assert s["largest_permitted_payload_kg"]["value"] == big


# --------------------------------------------------------------------------------------
# Item 11: big outputs said first, --no-positions, the kept table under the memory cap


def test_no_positions_writes_everything_but_the_positions(
        tmp_path: Path, small_run: Callable[..., str]) -> None:
    full, lean = tmp_path / "full", tmp_path / "lean"
    small_run(full)
    stdout = _words(small_run(lean, "--no-positions"))
    assert sorted(p.name for p in lean.iterdir()) == [
        "collectives.csv", "equivalent_loads.csv", "spectrum.csv", "summary.json"]
    assert (f"wrote {lean}/: collectives.csv, equivalent_loads.csv, spectrum.csv, "
            f"summary.json") in stdout
    assert (lean / "spectrum.csv").read_bytes() == (full / "spectrum.csv").read_bytes()
    a = json.loads((full / "summary.json").read_text(encoding="utf-8"))
    b = json.loads((lean / "summary.json").read_text(encoding="utf-8"))
    assert "positions_file" not in a["settings"]  # a run with positions: unchanged
    assert b["settings"].pop("positions_file") is False
    assert sorted(b.pop("manifest")["files"]) == [
        "collectives.csv", "equivalent_loads.csv", "spectrum.csv"]
    assert sorted(a.pop("manifest")["files"]) == [
        "collectives.csv", "equivalent_loads.csv", "positions.parquet", "spectrum.csv"]
    assert a == b
    # A run with positions into the folder brings them back (the folder is a run folder).
    small_run(lean)
    assert (lean / "positions.parquet").is_file()


def test_the_report_names_no_missing_positions_file(small_result: SweepResult) -> None:
    from railspectrum.render.report import report_html

    with_file = report_html(small_result, [], with_drawing=False)
    assert "<code>spectrum.csv</code> and <code>positions.parquet</code>.</p>" in with_file
    summary = {**small_result.summary,
               "settings": {**small_result.summary["settings"], "positions_file": False}}
    without = report_html(replace(small_result, summary=summary), [], with_drawing=False)
    assert "and <code>positions.parquet</code>.</p>" not in without
    assert ("(this run did not write <code>positions.parquet</code>: "
            "<code>--no-positions</code>)") in without


def test_a_big_positions_file_is_announced(tmp_path: Path, run_cli: RunCli,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    import railspectrum.run

    machine = load_machine()
    settings = SweepSettings(slew_deg=(0.0, 30.0, 60.0, 90.0), per_cylinder=7)
    configurations, size = positions_file_bytes(machine, settings)
    pose, _ = working_positions(machine, 7)
    # 120 B, and 60 B of the track's columns (the built-in machine has a structure)
    assert configurations == 4 * pose.size and size == 180 * configurations
    monkeypatch.setattr(railspectrum.run, "BIG_POSITIONS_FILE_BYTES", size - 1)
    args = ["run", "--slew", "0:90:30", "--positions", "343", "--no-figures"]
    code, _, err = run_cli([*args, "--out", str(tmp_path / "a")])
    assert code == 0
    assert err.splitlines() == [
        f"positions.parquet will take about {size / 1e3:.0f} kB ({configurations:,} "
        f"configurations × about 180 B); --no-positions skips it"]
    for extra in (["--no-positions"], ["--quiet"]):  # nothing to announce, or asked not to
        assert run_cli([*args, *extra, "--out", str(tmp_path / "b")])[2] == ""
    monkeypatch.setattr(railspectrum.run, "BIG_POSITIONS_FILE_BYTES", size)
    assert run_cli([*args, "--out", str(tmp_path / "c")])[2] == ""


def test_the_readme_sweep_is_announced(capsys: pytest.CaptureFixture[str]) -> None:
    """The README's 360° × 41³ sweep (1.1 GB measured without the track's columns) is
    announced at about 1.2 GB, and with the built-in machine's track at about 1.8 GB."""
    from railspectrum.cli.run import _say_positions_size

    settings = SweepSettings(slew_deg=tuple(float(a) for a in range(0, 361, 2)),
                             per_cylinder=41)
    _say_positions_size(load_machine("tests/data/paper-22t.toml"), settings)
    assert capsys.readouterr().err == (
        "positions.parquet will take about 1.2 GB (10,159,168 configurations × about 120 B); "
        "--no-positions skips it\n")
    _say_positions_size(load_machine(), settings)
    assert capsys.readouterr().err == (
        "positions.parquet will take about 1.8 GB (10,159,168 configurations × about 180 B); "
        "--no-positions skips it\n")


@pytest.mark.slow
def test_the_positions_file_estimate_is_near_the_file(tmp_path: Path, run_cli: RunCli) -> None:
    """The expected size against the file written (0.8–1.25 of it), a mid-size sweep."""
    out = tmp_path / "o"
    assert run_cli(["run", "--slew", "0:90:10", "--positions", "27000", "--no-figures",
                    "--quiet", "--out", str(out)])[0] == 0
    settings = SweepSettings(slew_deg=tuple(float(a) for a in range(0, 91, 10)),
                             per_cylinder=30)
    _, size = positions_file_bytes(load_machine(), settings)
    assert 0.8 <= size / (out / "positions.parquet").stat().st_size <= 1.25


def test_keeping_positions_above_the_memory_cap_is_refused(default_machine: Machine) -> None:
    settings = SweepSettings(slew_deg=(0.0, 30.0), per_cylinder=7)
    needed = sweep_memory_bytes(2, 7, keep_positions=True)
    with pytest.raises(InputError) as exc:
        run_sweep(default_machine, settings, max_memory_bytes=needed - 1)
    assert str(exc.value) == (
        f"run_sweep: keeping the positions of this sweep (2 slew angles × 343 grid "
        f"positions, 240 B each) needs about {format_bytes(needed)} of memory, more than the "
        f"limit of {format_bytes(needed - 1)} (max_memory_bytes): pass keep_positions=False "
        f"(and on_table= to stream the table block by block), or fewer slew angles or "
        f"strokes per cylinder")
    # Streamed, or at the limit, the same sweep runs.
    assert run_sweep(default_machine, settings, keep_positions=False,
                     max_memory_bytes=needed - 1).positions is None
    assert run_sweep(default_machine, settings, max_memory_bytes=needed).positions is not None
    # The default limit is half of this computer's memory: the README's fine sweep, kept.
    limit, text = memory_limit(None, "max_memory_bytes")
    fine = SweepSettings(slew_deg=tuple(float(a) for a in range(0, 361)), per_cylinder=100)
    if limit is not None and sweep_memory_bytes(361, 100, keep_positions=True) > limit:
        with pytest.raises(InputError, match=r"more than " + re.escape(text)):
            run_sweep(default_machine, fine)


@pytest.mark.parametrize("value", [0, -1, 2.5, "4GiB", True])
def test_max_memory_bytes_is_a_whole_number(value: object, default_machine: Machine) -> None:
    with pytest.raises(InputError, match=re.escape(
            f"run_sweep: max_memory_bytes must be a whole number of bytes ≥ 1 or None, got "
            f"{value!r}")):
        run_sweep(default_machine, SweepSettings(slew_deg=(0.0,), per_cylinder=3),
                  max_memory_bytes=value)  # type: ignore[arg-type]


@given(st.one_of(st.integers(min_value=0, max_value=10**400),
                 st.floats(min_value=0, allow_nan=False, allow_infinity=False)))
def test_the_two_byte_formats_agree(n: float) -> None:
    """``railspectrum.memory.format_bytes`` is the twin of ``io``'s (see its docstring)."""
    assert format_bytes(n) == io_format_bytes(n)


# --------------------------------------------------------------------------------------
# Item 10: a machine file to start from, and the reference of its keys

BUILTIN = (resources.files("railspectrum.machines") / "default-22t.toml").read_bytes()


def test_export_writes_the_builtin_file_with_its_comments(tmp_path: Path,
                                                         run_cli: RunCli) -> None:
    target = tmp_path / "my-machine.toml"
    code, stdout, err = run_cli(["machines", "--export", "default-22t", str(target)])
    assert code == 0, err
    assert _words(stdout) == (f"wrote the built-in machine default-22t into {target}; edit it "
                              f"(railspectrum keys lists every key), then: railspectrum check "
                              f"{target}")
    assert target.read_bytes() == BUILTIN
    assert b"# [paper]" in BUILTIN and b"[estimate]" in BUILTIN  # the comments came along
    mine, builtin = load_machine(target), load_machine("default-22t")
    assert mine.sha256 == builtin.sha256
    assert mine.model_dump() == builtin.model_dump()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my-machine.toml"]  # nothing staged


def test_export_refuses_an_existing_file_unless_forced(tmp_path: Path,
                                                      run_cli: RunCli) -> None:
    target = tmp_path / "m.toml"
    target.write_text("# mine\n", encoding="utf-8")
    code, stdout, err = run_cli(["machines", "--export", "default-22t", str(target)])
    assert code == ExitStatus.BAD_INPUT == 2 and stdout == ""
    assert err.splitlines() == [
        f"railspectrum: error: {target}: exists; give another FILE, or --force to replace it"]
    assert target.read_text(encoding="utf-8") == "# mine\n"
    code, _, err = run_cli(["machines", "--export", "default-22t", str(target), "--force"])
    assert code == 0, err
    assert target.read_bytes() == BUILTIN
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]


@pytest.mark.parametrize(("args", "expected"), [
    (["machines", "--export", "default-23t", "x.toml"],
     "railspectrum: error: --export: 'default-23t' is not a built-in machine (built-in "
     "machines: default-22t)"),
    (["machines", "--force"], "railspectrum: error: --force: only with --export NAME FILE"),
])
def test_export_bad_input_is_one_line(args: list[str], expected: str, tmp_path: Path,
                                      run_cli: RunCli,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(args)
    assert code == 2 and err.splitlines() == [expected]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("force", [False, True])
@pytest.mark.parametrize("kind", ["fifo", "device", "link"])
def test_export_never_replaces_what_is_not_a_regular_file(kind: str, force: bool,
                                                          tmp_path: Path,
                                                          run_cli: RunCli) -> None:
    """A pipe, a device node or a symbolic link named as FILE is refused, --force or not,
    and left as it was."""
    target = tmp_path / "node"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        if os.geteuid() != 0:
            pytest.skip("making a device node needs root")
        os.mknod(target, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # as /dev/null
    else:
        (tmp_path / "elsewhere.toml").write_text("# mine\n", encoding="utf-8")
        target.symlink_to(tmp_path / "elsewhere.toml")
    before = os.lstat(target)
    code, stdout, err = run_cli(["machines", "--export", "default-22t", str(target),
                                 *(["--force"] if force else [])])
    assert (code, stdout) == (2, "")
    assert err.splitlines() == [
        f"railspectrum: error: {target}: exists and is not a regular file; --export writes "
        f"only a new file or (with --force) replaces a regular one: give another FILE"]
    after = os.lstat(target)
    assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["node", *(["elsewhere.toml"] if kind == "link" else [])])


def test_export_names_the_users_file_only(tmp_path: Path, run_cli: RunCli) -> None:
    """An error while writing names FILE, never the temporary file beside it; a name that
    fits is written whatever its length."""
    longest = tmp_path / ("m" * 255)
    code, _, err = run_cli(["machines", "--export", "default-22t", str(longest)])
    assert (code, err) == (0, "") and longest.read_bytes() == BUILTIN
    too_long = tmp_path / ("m" * 256)
    code, _, err = run_cli(["machines", "--export", "default-22t", str(too_long)])
    assert code == 1 and err.splitlines() == [f"railspectrum: error: {too_long}: File name too "
                                              f"long"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [longest.name]


def _model_keys(model: type[BaseModel], prefix: str = "") -> list[tuple[str, str | None]]:
    """Every key of the model, independently of key_reference: (key, description)."""
    out = []
    for name, field in model.model_fields.items():
        if field.exclude:
            continue
        key = f"{prefix}.{field.alias or name}" if prefix else field.alias or name
        out.append((key, field_description(model, name)))
        for sub in _models_in(field.annotation):
            many = "list" in str(field.annotation)
            out.extend(_model_keys(sub, f"{key}[*]" if many else key))
    return out


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models_in(a)]


def test_keys_lists_every_key_of_the_model(run_cli: RunCli) -> None:
    code, stdout, err = run_cli(["keys"])
    assert code == 0, err
    model = _model_keys(Machine)
    assert len(model) > 60
    listed = [line.split("  (")[0] for line in stdout.splitlines() if line and
              not line.startswith(" ") and "  (" in line]
    assert listed == [key for key, _ in model]  # every key, in the model's order, once
    assert [d.key for d in key_reference()] == listed
    for key, description in model:
        assert description, f"{key} has no description in machine.py"
    docs = {d.key: d for d in key_reference()}
    # Units from the names, defaults and bounds from the model and PLAUSIBLE.
    assert (docs["track.half_gauge_mm"].unit, docs["track.half_gauge_mm"].default,
            docs["track.half_gauge_mm"].bounds) == ("mm", "required",
                                                    "> 0; plausible 1 … 100,000 mm")
    assert docs["track.cant_base_mm"].default == "1,500"
    assert docs["track.gradient_permille"].unit == "‰"
    assert docs["cylinders[*].supply_pressure_mpa"].unit == "MPa"
    assert docs["cylinders[*].efficiency"].bounds == "> 0; ≤ 1"
    assert docs["cylinders[*].count"].kind == "whole number"
    assert docs["track.oscillating_axle"].kind == 'one of "none", "front", "rear"'
    assert docs["track.oscillating_axle"].default == '"none"'
    assert docs["undercarriage.com_mm"].kind == "list of 3 numbers"
    assert docs["links"].bounds == "exactly 3 tables"
    assert docs["duties"].default == "none" and docs["duties[*].sectors"].default == "[]"
    assert docs["working_field.slew_min_deg"].bounds == "≥ -360; ≤ 360"
    assert docs["safety.stability_factor"].bounds == "≥ 1; plausible 1 … 10"
    for factor in ("stability_factor", "wheel_lift_factor", "hydraulic_factor"):
        assert docs[f"duties[*].{factor}"].bounds == "≥ 1; plausible 1 … 10"
    assert "source_label" not in docs and "sha256" not in docs
    assert "``" not in stdout and ":mod:" not in stdout  # plain text, not reStructuredText
    assert (
        "track.half_gauge_mm  (number; mm; required; > 0; plausible 1 … 100,000 mm)\n"
        "    a1: half the distance between the two rail support lines, mm.\n") in stdout


def test_every_key_of_the_builtin_file_is_in_the_reference() -> None:
    """The keys the default machine file uses (lists as [*]) are all documented."""
    raw = tomllib.loads(BUILTIN.decode("utf-8"))
    used: set[str] = set()

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                key = f"{prefix}.{k}" if prefix else k
                used.add(key)
                walk(v, key)
        elif isinstance(node, list) and node and isinstance(node[0], dict):
            for item in node:
                walk(item, f"{prefix}[*]")

    walk(raw, "")
    assert used <= {d.key for d in key_reference()}


def test_messages_point_to_railspectrum_keys(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_bytes(BUILTIN.replace(b"[tool]\n", b"[tool]\ncolour = 1\n"))
    with pytest.raises(MachineFileError) as exc:
        load_machine(path)
    assert exc.value.problems == (
        ("tool.colour", "unknown key (a typo? railspectrum keys lists the keys)"),)
    sources = (Path(railspectrum.__file__).parent / "machine").glob("*.py")
    assert all("see docs/interfaces.md" not in s.read_text(encoding="utf-8") for s in sources)


def test_a_tool_too_heavy_everywhere_is_said(default_machine: Machine) -> None:
    from railspectrum.cli.run import _payload_text
    from railspectrum.machine import with_overrides

    heavy = with_overrides(default_machine, {"tool.mass_kg": 50000.0})
    summary = run_sweep(heavy, SweepSettings(slew_deg=(0.0, 90.0), per_cylinder=5,
                                             payload_kg=0.0), keep_positions=False).summary
    pay = summary["results"]["payload"]
    big = pay["largest_permitted_payload_kg"]
    assert pay["permitted_nowhere"] is True
    assert big["value"] == summary["results"]["largest_allowable_mass_kg"]["value"] - 50000.0 < 0
    text = _payload_text(pay)
    assert text.startswith(f"0 kg (+ tool = 50,000 kg) is permitted nowhere in the working "
                           f"space; not even the tool alone is (the largest allowable total "
                           f"mass falls {-big['value']:,.0f} kg short of the tool's mass, "
                           f"limited by {big['limited_by']}, at φ2 = {big['slew_deg']:g}°")
    assert "not even the tool alone is" in _results(summary)


def test_field_descriptions_are_the_attribute_docstrings() -> None:
    """field_description reads what pydantic's use_attribute_docstrings would have made the
    description (an independent reading: pydantic's own extractor), for every field."""
    from pydantic._internal._docs_extraction import extract_docstrings_from_cls

    import railspectrum.machine.model as machine_module

    models = [m for m in vars(machine_module).values() if isinstance(m, type)
              and issubclass(m, BaseModel) and m.__module__ == machine_module.__name__]
    assert len(models) >= 12
    for model in models:
        theirs: dict[str, str] = {}
        for cls in reversed(model.__mro__):
            if isinstance(cls, type) and issubclass(cls, BaseModel) and \
                    cls.__module__ == machine_module.__name__:
                theirs.update(extract_docstrings_from_cls(cls, use_inspect=True))
        for name in model.model_fields:
            assert field_description(model, name) == theirs.get(name), (model, name)
    assert field_description(machine_module.Track, "cant_mm") is not None
