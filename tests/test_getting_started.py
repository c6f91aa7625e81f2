"""What a new user meets first (issue 10, items 2, 5, 10, 11): a payload permitted nowhere,
the drawing's format, a machine file to start from and the reference of its keys, and big
outputs said before they are written."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import RunCli

from railspectrum.errors import ExitStatus

# --------------------------------------------------------------------------------------
# Item 5: draw --out chooses the format from the suffix

#: The first bytes of each format (file magic).
MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".svg": b"<?xml", ".pdf": b"%PDF-"}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["m.png", "m.svg", "m.pdf", "M.SVG"])
def test_draw_writes_the_format_of_the_suffix(name: str, tmp_path: Path,
                                              run_cli: RunCli) -> None:
    out = tmp_path / name
    code, stdout, err = run_cli(["draw", "--slew", "38", "--out", str(out)])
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
