"""What a new user meets first (issue 10, items 2, 5, 10, 11): a payload permitted nowhere,
the drawing's format, a machine file to start from and the reference of its keys, and big
outputs said before they are written."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import RunCli

from railspectrum.errors import ExitStatus
from railspectrum.machine import Machine
from railspectrum.render.report import _results
from railspectrum.sweep import SweepSettings, run_sweep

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
    strokes = ", ".join(f"{c:.0f}" for c in big["strokes_mm"])
    assert (f"payload 50000 kg (+ tool = {50000 + tool:g} kg) is permitted nowhere in the "
            f"working space; the largest payload permitted anywhere is {big['value']:.0f} kg "
            f"(limited by {big['limited_by']}, at φ2 = {big['slew_deg']:g}°, strokes "
            f"{strokes} mm, tip reach {big['tip_mm']['reach']:.0f} mm, height "
            f"{big['tip_mm']['height']:.0f} mm)") in stdout
    assert "largest wheel load none: the payload 50000 kg is permitted nowhere" in stdout
    assert "allowable total mass" in stdout  # the allowable masses are still shown
    assert "no position in the working field" not in stdout
    # The report says it too.
    html = _results(summary)
    assert "no position in the working field" not in html
    assert (f"is <b>permitted nowhere</b> in the working space; the largest payload "
            f"permitted anywhere is {big['value']:.0f} kg, limited by {big['limited_by']}, "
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
