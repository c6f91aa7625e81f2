"""Every output byte of two full runs against sha256 recorded before the house move.

The paper's machine as it was built in before the duties (issue 8),
``tests/data/paper-22t.toml``, is run as ``railspectrum run tests/data/paper-22t.toml``
and with ``--cant 150 --gradient 10``, from the project's root (so that the file label in
the outputs is that relative path). Each run is written in full (tables, figures, chart,
report, explorer) and each file's sha256 is compared with
``tests/data/golden-sha256.json``. Its one duty is the paper's ([safety]'s factors, axle
locked): these are the paper's numbers, bit for bit. A change that means to change
output bytes updates that file in the same commit and says why.

Bytes depend on the libraries that write them (the PNGs on matplotlib and Pillow, the
Parquet file on pyarrow, the explorer on plotly.js). Where an installed version differs
from the one recorded, the files that depend on it are skipped, with a message; the
tables and the summary are always compared.
"""

from __future__ import annotations

import hashlib
import json
from importlib.metadata import version
from pathlib import Path

import pytest

from railspectrum import cli

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden-sha256.json"
#: The machine of the golden runs, relative to ROOT: the built-in file before issue 8.
MACHINE = "tests/data/paper-22t.toml"
RUNS = {"default": [], "cant": ["--cant", "150", "--gradient", "10"]}

#: Which library's version each kind of file depends on (beyond numpy).
DEPENDS = {".png": ("matplotlib", "pillow", "contourpy"), ".svg": ("matplotlib", "contourpy"),
           "report.html": ("matplotlib", "pillow", "contourpy"), "explorer.html": ("plotly",),
           ".parquet": ("pyarrow",)}

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("golden")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        for name, extra in RUNS.items():
            assert cli.main(["run", MACHINE, "--quiet", "--out", str(root / name),
                             *extra]) == 0
    return root


def _depends(rel: str) -> tuple[str, ...]:
    name = rel.rsplit("/", 1)[-1]
    return DEPENDS.get(name) or DEPENDS.get(Path(name).suffix, ())


def test_every_output_byte_is_unchanged(outputs: Path) -> None:
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    written = sorted(p.relative_to(outputs).as_posix() for p in outputs.rglob("*") if p.is_file())
    assert written == sorted(golden["files"])
    changed_libs = {lib for lib, v in golden["versions"].items() if version(lib) != v}
    skipped, differ = [], []
    for rel, expected in golden["files"].items():
        if changed_libs.intersection(_depends(rel)):
            skipped.append(rel)
            continue
        if hashlib.sha256((outputs / rel).read_bytes()).hexdigest() != expected:
            differ.append(rel)
    assert not differ, f"output bytes changed: {differ}"
    if skipped:
        pytest.skip(f"{len(skipped)} files not compared: {sorted(changed_libs)} differ from "
                    f"the recorded versions")
