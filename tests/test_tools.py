"""Tools (issue 13, part 1): the catalogue, each tool over the working space, tools.csv.

The verdicts are held at their edges (a tool whose mass and payload add up to the least m_t
is permitted everywhere, one above the largest m_t nowhere); ``tools.csv`` is held against
``railspectrum run --payload`` on a machine file whose ``[tool]`` is the tool, column by
column, to the digit; every class of bad catalogue against its exact message.
"""

from __future__ import annotations

import csv
import io
import json
import re
import subprocess
import sys
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path

import pytest
from conftest import SMALL, RunCli

from railspectrum.errors import MachineFileError
from railspectrum.io import format_number
from railspectrum.machine import Machine
from railspectrum.sweep import run_sweep
from railspectrum.tools import (
    TOOLS_COLUMNS,
    CatalogueTool,
    evaluate_tool,
    evaluate_tools,
    example_catalogue_text,
    parse_catalogue,
    tool_machine,
)

#: The options of the small sweep (SMALL: 4 slew angles, 7 strokes per cylinder).
SMALL_OPTS = ["--slew", "0:90:30", "--positions", "343"]

ONE_TOOL = b"""[[tools]]
name = "grab"
mass_kg = 480
load_offset_mm = 600
rated_payload_kg = 300
"""


def _read_csv(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


# --------------------------------------------------------------------------------------
# The catalogue


def test_example_catalogue_lists_the_issue_s_tools_each_mass_an_estimate() -> None:
    text = example_catalogue_text()
    catalogue = parse_catalogue(text.encode(), "example")
    assert [t.name for t in catalogue.tools] == [
        "hook", "sleeper grab", "rail tongs", "ditching bucket", "clamshell",
        "tiltrotator with grab"]
    mass_lines = [line for line in text.splitlines() if line.startswith("mass_kg")]
    assert len(mass_lines) == 6 and all("[estimate]" in line for line in mass_lines)
    # Package data: the file the wheel ships is this text.
    shipped = resources.files("railspectrum.catalogues").joinpath("example-tools.toml")
    assert shipped.read_text(encoding="utf-8") == text
    assert catalogue.sha256 and catalogue.source_label == "example"


@pytest.mark.parametrize(("text", "lines"), [
    (ONE_TOOL.replace(b"mass_kg = 480", b"mass_kg = -5"),
     ["c.toml: tools[1].mass_kg: must be ≥ 0, got -5"]),
    (ONE_TOOL + b"colour = 'red'\n",
     ["c.toml: tools[1].colour: unknown key (a catalogue's keys: name, mass_kg, "
      "load_offset_mm, rated_payload_kg)"]),
    (ONE_TOOL.replace(b"rated_payload_kg = 300\n", b""),
     ["c.toml: tools[1].rated_payload_kg: required key is missing"]),
    (ONE_TOOL.replace(b"mass_kg = 480", b"mass_kg = nan"),
     ["c.toml: tools[1].mass_kg: must be a finite number"]),
    (ONE_TOOL.replace(b"mass_kg = 480", b"mass_kg = true"),
     ["c.toml: tools[1].mass_kg: must be a number, got True"]),
    (ONE_TOOL.replace(b"mass_kg = 480", b"mass_kg = 1e300"),
     ["c.toml: tools[1].mass_kg: 1e+300 kg is outside the plausible range "
      "0…1,000,000 kg"]),
    (ONE_TOOL.replace(b"load_offset_mm = 600", b"load_offset_mm = 2e5"),
     ["c.toml: tools[1].load_offset_mm: 200,000 mm is outside the plausible range "
      "0…100,000 mm"]),
    (ONE_TOOL.replace(b"rated_payload_kg = 300", b"rated_payload_kg = 2e6"),
     ["c.toml: tools[1].rated_payload_kg: 2,000,000 kg is outside the plausible range "
      "0…1,000,000 kg"]),
    (ONE_TOOL + ONE_TOOL,
     ["c.toml: tools[2].name: tool 'grab' is named twice (also tools[1])"]),
    (ONE_TOOL.replace(b'"grab"', b'"  "'), ["c.toml: tools[1].name: a tool needs a name"]),
    (b"tools = []\n", ["c.toml: tools: give at least one [[tools]] table"]),
    (b"[tools]\nname = 'grab'\n",
     ["c.toml: tools: must be [[tools]] tables (double brackets), got a table"]),
    (b"tool = 1\n", ["c.toml: tools: required key is missing (a catalogue is [[tools]] "
                     "tables)", "c.toml: tool: unknown key (a catalogue's keys: tools)"]),
    (b"\xff\xfe", ["c.toml: is not UTF-8 text"]),
    (ONE_TOOL.replace(b'"grab"', b'"grab\\u0007"'),
     ["c.toml: tools[1].name: holds a control character (U+0007, character 5); a name is one "
      "line of printable text"]),
    (ONE_TOOL.replace(b'"grab"', b'"two\\nlines"'),
     ["c.toml: tools[1].name: holds a control character (U+000A, character 4); a name is one "
      "line of printable text"]),
    (ONE_TOOL.replace(b'"grab"', b'"' + b"g" * 2000 + b'"'),
     ["c.toml: tools[1].name: a name of 2,000 characters; at most 200"]),
])
def test_a_bad_catalogue_is_refused_with_its_lines(text: bytes, lines: list[str]) -> None:
    with pytest.raises(MachineFileError) as info:
        parse_catalogue(text, "c.toml")
    assert info.value.lines() == lines


def test_a_bad_catalogue_ends_the_command_in_its_line(run_cli: RunCli, tmp_path: Path) -> None:
    bad = tmp_path / "c.toml"
    bad.write_bytes(ONE_TOOL + ONE_TOOL)
    code, out, err = run_cli(["tools", str(bad), "--out", str(tmp_path / "o"), *SMALL_OPTS])
    assert (code, out) == (2, "")
    assert err == f"railspectrum: error: {bad}: tools[2].name: tool 'grab' is named twice " \
                  f"(also tools[1])\n"
    code, _, err = run_cli(["run", "--tools", str(tmp_path / "none.toml"), "--no-figures",
                            "--out", str(tmp_path / "r"), *SMALL_OPTS])
    assert code == 2
    assert err == (f"railspectrum: error: {tmp_path / 'none.toml'}: no such file (a tool "
                   f"catalogue: `railspectrum tools --example` prints one)\n")
    assert not (tmp_path / "o").exists() and not (tmp_path / "r").exists()


@pytest.mark.slow
def test_a_name_the_fonts_lack_is_drawn_without_a_warning(tmp_path: Path) -> None:
    """A tool named with characters the figures' fonts lack (an emoji, CJK) is drawn, and
    matplotlib's "Glyph missing" warning never reaches the user (even with every warning
    shown); the longest name allowed is drawn too."""
    catalogue = tmp_path / "c.toml"
    catalogue.write_bytes(ONE_TOOL.replace(b'"grab"', '"grab 🚂 中"'.encode())
                          + ONE_TOOL.replace(b'"grab"', b'"' + b"g" * 200 + b'"'))
    proc = subprocess.run([sys.executable, "-W", "always", "-m", "railspectrum", "tools",
                           str(catalogue), "--out", str(tmp_path / "o"), "--quiet",
                           "--slew", "0", "--positions", "125"], capture_output=True,
                          text=True, timeout=300)
    assert (proc.returncode, proc.stderr) == (0, "")
    assert len(list((tmp_path / "o" / "figures").glob("*.png"))) == 2


# --------------------------------------------------------------------------------------
# The verdicts at their edges


def test_a_tool_at_the_least_mt_is_everywhere_and_one_above_the_largest_nowhere(
        default_machine: Machine) -> None:
    offset = 600.0
    probe = run_sweep(tool_machine(default_machine, CatalogueTool(
        name="probe", mass_kg=0.0, load_offset_mm=offset, rated_payload_kg=0.0)), SMALL,
        keep_positions=False).summary["results"]
    least = probe["smallest_allowable_mass_kg"]["value"]
    most = probe["largest_allowable_mass_kg"]["value"]
    mass = 480.0
    at_least = evaluate_tool(default_machine, CatalogueTool(
        name="at least", mass_kg=mass, load_offset_mm=offset, rated_payload_kg=least - mass),
        SMALL)
    assert at_least.verdict == "everywhere"
    assert at_least.permitted_share == at_least.permitted_share_min_slew == 1.0
    assert at_least.largest_payload_everywhere_kg == pytest.approx(least - mass, rel=1e-12)
    above = evaluate_tool(default_machine, CatalogueTool(
        name="above", mass_kg=mass, load_offset_mm=offset,
        rated_payload_kg=most - mass + 1.0), SMALL)
    assert above.verdict == "nowhere"
    assert above.permitted_share == above.permitted_share_min_slew == 0.0
    assert above.largest_wheel_load_kN is None
    between = evaluate_tool(default_machine, CatalogueTool(
        name="between", mass_kg=mass, load_offset_mm=offset,
        rated_payload_kg=0.5 * (least + most) - mass), SMALL)
    assert between.verdict == "partly" and 0.0 < between.permitted_share < 1.0
    assert between.permitted_share_min_slew <= between.permitted_share
    # A tool heavier than the least m_t on its own can carry nothing everywhere.
    heavy = evaluate_tool(default_machine, CatalogueTool(
        name="heavy", mass_kg=least + 1.0, load_offset_mm=offset, rated_payload_kg=0.0), SMALL)
    assert heavy.largest_payload_everywhere_kg is None and heavy.verdict == "partly"


def test_the_tool_replaces_the_machine_s_tool_and_nothing_else(
        default_machine: Machine) -> None:
    tool = CatalogueTool(name="grab", mass_kg=480, load_offset_mm=600, rated_payload_kg=300)
    m = tool_machine(default_machine, tool)
    assert (m.tool.name, m.tool.mass_kg, m.tool.load_offset_mm) == ("grab", 480.0, 600.0)
    assert m.model_dump(exclude={"tool"}) == default_machine.model_dump(exclude={"tool"})
    assert (m.sha256, m.source_label) == (default_machine.sha256, default_machine.source_label)
    # The payload of the settings is replaced by the rated payload.
    r = evaluate_tool(default_machine, tool, replace(SMALL, payload_kg=9999.0))
    assert r.sweep.settings.payload_kg == 300.0
    assert r.sweep.summary["results"]["payload"]["total_mass_kg"] == 780.0


# --------------------------------------------------------------------------------------
# tools.csv against run --payload


def _machine_file_with_tool(tmp_path: Path, mass_kg: float, offset_mm: float) -> Path:
    text = resources.files("railspectrum.machines").joinpath("default-22t.toml").read_text(
        encoding="utf-8")
    text, n = re.subn(r"\[tool\]\nname = \"hook\"\nmass_kg = 200[^\n]*\nload_offset_mm = 0",
                      f'[tool]\nname = "grab"\nmass_kg = {mass_kg}\nload_offset_mm = '
                      f"{offset_mm}", text)
    assert n == 1
    path = tmp_path / "grab-machine.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.slow
def test_tools_csv_agrees_with_run_payload_on_every_shared_column(
        run_cli: RunCli, tmp_path: Path) -> None:
    mass, offset, payload = 480.0, 600.0, 1500.0
    catalogue = tmp_path / "c.toml"
    catalogue.write_text(f'[[tools]]\nname = "grab"\nmass_kg = {mass}\nload_offset_mm = '
                         f"{offset}\nrated_payload_kg = {payload}\n", encoding="utf-8")
    # On canted track the load offset matters (the load point's height enters the moments).
    track = ["--cant", "120", "--gradient", "8", "--duty", "rail static, axle locked"]
    code, _, err = run_cli(["tools", str(catalogue), "--out", str(tmp_path / "t"),
                            "--no-figures", *SMALL_OPTS, *track])
    assert code == 0, err
    rows = _read_csv((tmp_path / "t" / "tools.csv").read_text(encoding="utf-8"))
    assert list(rows[0]) == list(TOOLS_COLUMNS) and len(rows) == 1
    row = rows[0]
    machine = _machine_file_with_tool(tmp_path, mass, offset)
    code, _, err = run_cli(["run", str(machine), "--payload", str(payload), "--no-figures",
                            "--out", str(tmp_path / "r"), *SMALL_OPTS, *track])
    assert code == 0, err
    summary = json.loads((tmp_path / "r" / "summary.json").read_text(encoding="utf-8"))
    res = summary["results"]
    spectrum = _read_csv((tmp_path / "r" / "spectrum.csv").read_text(encoding="utf-8"))
    worst = min(spectrum, key=lambda r: float(r["permitted_share"]))
    assert 0.0 < float(row["permitted_share"]) < 1.0  # the test says something
    assert row["tool"] == "grab" and row["verdict"] == "partly"
    assert (row["mass_kg"], row["load_offset_mm"], row["rated_payload_kg"]) == (
        "480", "600", "1500")
    assert row["permitted_share"] == format_number(res["payload"]["permitted_share"])
    assert row["permitted_share_min_slew"] == worst["permitted_share"]
    assert row["permitted_share_min_slew_deg"] == worst["slew_deg"]
    assert row["largest_wheel_load_kN"] == format_number(res["largest_wheel_load_kN"]["value"])
    assert row["largest_payload_everywhere_kg"] == format_number(
        res["smallest_allowable_mass_kg"]["value"] - mass)
    # The manifest of the tools folder names what was evaluated.
    manifest = json.loads((tmp_path / "t" / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["kind"] == "tools" and manifest["catalogue"]["tools"] == ["grab"]
    assert manifest["settings"]["track"]["cant_mm"] == 120.0
    assert manifest["settings"]["duty"]["name"] == "rail static, axle locked"
    assert set(manifest["manifest"]["files"]) == {"tools.csv"}


@pytest.mark.slow
def test_run_tools_adds_tools_csv_and_leaves_the_run_s_files_as_they_were(
        run_cli: RunCli, small_run: object, tmp_path: Path) -> None:
    example = tmp_path / "example.toml"
    code, _, err = run_cli(["tools", "--example", "--out", str(example)])
    assert code == 0, err
    assert example.read_text(encoding="utf-8") == example_catalogue_text()
    code, _, err = run_cli(["tools", "--example", "--out", str(example)])
    assert code == 2 and "exists" in err
    code, out, _ = run_cli(["tools", "--example"])
    assert code == 0 and out == example_catalogue_text()
    assert tomllib.loads(out)["tools"][0]["name"] == "hook"
    small_run(tmp_path / "plain")  # type: ignore[operator]
    small_run(tmp_path / "with", "--tools", str(example))  # type: ignore[operator]
    code, _, err = run_cli(["tools", str(example), "--no-figures", "--out",
                            str(tmp_path / "t"), *SMALL_OPTS])
    assert code == 0, err
    plain, with_tools = tmp_path / "plain", tmp_path / "with"
    for name in ("spectrum.csv", "positions.parquet"):
        assert (plain / name).read_bytes() == (with_tools / name).read_bytes()
    a = json.loads((plain / "summary.json").read_text(encoding="utf-8"))
    b = json.loads((with_tools / "summary.json").read_text(encoding="utf-8"))
    assert set(b["manifest"]["files"]) == set(a["manifest"]["files"]) | {"tools.csv"}
    a.pop("manifest")
    b.pop("manifest")
    assert a == b
    text = (with_tools / "tools.csv").read_text(encoding="utf-8")
    assert text == (tmp_path / "t" / "tools.csv").read_text(encoding="utf-8")
    assert len(_read_csv(text)) == 6


def test_evaluate_tools_follows_the_catalogue(default_machine: Machine) -> None:
    catalogue = parse_catalogue(example_catalogue_text().encode(), "example")
    results = evaluate_tools(default_machine, catalogue, SMALL)
    assert [r.tool for r in results] == list(catalogue.tools)
    for r in results:
        assert r.verdict in ("everywhere", "partly", "nowhere")
        assert 0.0 <= r.permitted_share_min_slew <= r.permitted_share <= 1.0
        assert r.permitted_share_min_slew_deg in SMALL.slew_deg
        fits = r.largest_payload_everywhere_kg
        assert (r.verdict == "everywhere") == (fits is not None and
                                              r.tool.rated_payload_kg <= fits * (1 + 1e-12))


# --------------------------------------------------------------------------------------
# The figures and the report


@pytest.mark.slow
def test_each_tool_s_figure_shows_its_zone_at_the_critical_slew(
        default_machine: Machine, tmp_path: Path) -> None:
    import numpy as np

    from railspectrum.field import cell_grid
    from railspectrum.render.tools import build_tool_figure, write_tool_figures

    tool = CatalogueTool(name="hook", mass_kg=200, load_offset_mm=0, rated_payload_kg=2000)
    r = evaluate_tool(default_machine, tool, SMALL)
    assert r.verdict == "partly"
    spec, fig = build_tool_figure(r, "tool-01-hook")
    assert spec.slew_deg == r.permitted_share_min_slew_deg
    assert "tool hook (200 kg" in spec.stamp and "payload 2,000 kg" in spec.stamp
    mesh = next(c for c in fig.axes[0].collections if c.get_gid() == "zone")
    zone = np.ma.masked_invalid(np.ma.asarray(mesh.get_array())).compressed()
    # Independently: the cells of the critical angle's configurations.
    cols = r.critical_field()
    ok = np.asarray(cols["permitted"][0], dtype=bool)
    assert ok.mean() == pytest.approx(r.permitted_share_min_slew)
    pose = r.sweep.engine.pose
    grid = cell_grid(pose.u["O6"], pose.v["O6"])
    cells = {}
    for k in range(ok.size):
        cells.setdefault((int(grid.iy[k]), int(grid.ix[k])), set()).add(bool(ok[k]))
    expected = sorted(0 if s == {True} else 2 if s == {False} else 1 for s in cells.values())
    assert sorted(zone.astype(int).tolist()) == expected
    files = write_tool_figures([r], tmp_path)
    assert [p.name for p in files] == ["tool-01-hook.png"]  # PNG only unless svg
    assert b"tool hook (200 kg" in files[0].read_bytes()
    both = write_tool_figures([r], tmp_path / "svg", svg=True)
    assert [p.name for p in both] == ["tool-01-hook.png", "tool-01-hook.svg"]
    assert both[0].read_bytes() == files[0].read_bytes()


@pytest.mark.slow
def test_run_tools_report_has_the_tools_section_sorted(run_cli: RunCli, tmp_path: Path) -> None:
    example = tmp_path / "example.toml"
    example.write_text(example_catalogue_text(), encoding="utf-8")
    code, _, err = run_cli(["run", "--tools", str(example), "--out", str(tmp_path / "r"),
                            *SMALL_OPTS])
    assert code == 0, err
    out = tmp_path / "r"
    rows = _read_csv((out / "tools.csv").read_text(encoding="utf-8"))
    report = (out / "report.html").read_text(encoding="utf-8")
    section = report[report.index("<h2>Tools</h2>"):report.index("<h2>Assumptions")]
    order = [m for m in re.findall(r"<tr><td>([^<]+)</td>", section)]
    expected = [r["tool"] for r in sorted(rows, key=lambda r: -float(r["permitted_share"]))]
    assert order == expected
    for k in range(1, 7):
        assert list((out / "figures").glob(f"tool-0{k}-*.png"))
        assert f'id="tool-0{k}-' in section
