"""A study's shortcuts give the plain sweep's bytes: each variant's row, computed with what
the variants of a batch share (the machine, its check, the engine's set-up, the poses) and
reduced to the headline alone, equals the row of the plain computation — the variant's
machine built and checked alone, ``run_sweep`` on it and the headline of its summary —
value for value and type for type, errors included; and the machine check's gate, which
looks first at the angles every symmetry keeps, finds the problems of the check that
rates every angle.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from railspectrum.check import check_machine, gate_problems
from railspectrum.engine import Engine
from railspectrum.errors import InputError, MachineFileError
from railspectrum.machine import Machine, load_machine, validate_machine
from railspectrum.study import compute as study_compute
from railspectrum.study import load_study
from railspectrum.study.compute import (
    RESULT_COLUMNS,
    StudyTask,
    compute_batch,
    headline,
)
from railspectrum.study.variables import variant_inputs
from railspectrum.sweep import (
    Reducer,
    SweepSettings,
    iter_blocks,
    load_kg_of,
    run_sweep,
    sweep_headline,
    sweep_summary_dict,
    working_positions,
)


def _plain_row(task: StudyTask, base: Machine, values: tuple[Any, ...]) -> dict[str, Any]:
    """The row of one variant computed plainly: nothing shared, the whole summary."""
    try:
        machine, settings = variant_inputs(base, task.machine_raw, task.settings,
                                           task.variables, values)
        problems = gate_problems(machine, settings.per_cylinder)
        if problems:
            raise InputError(f"machine failed check: {problems[0]}")
        row = headline(run_sweep(machine, settings, keep_positions=False).summary)
    except ValueError as exc:
        if isinstance(exc, MachineFileError):
            reason = "; ".join(f"{k}: {r}" if k else r for k, r in exc.problems)
        else:
            reason = " ".join(str(exc).split())
        return {**{c: None for c in RESULT_COLUMNS}, "error": reason}
    return {**row, "error": None}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def _write(folder: Path, variables: str, sweep: str = 'slew = "0:90:15"\npositions = 343\n',
           name: str = "study.toml") -> Path:
    path = folder / name
    path.write_text(f'machine = "default-22t"\n[sweep]\n{sweep}[design]\nkind = "grid"\n'
                    f"[variables]\n{variables}", encoding="utf-8")
    return path


def _check_study(path: Path, seed: int, batch: int = 7) -> int:
    """Every variant of the study, in shuffled batches, against the plain computation;
    the number of variants with an error."""
    study = load_study(path)
    task = StudyTask.of(study.machine, study.settings, study.variables)
    base = study.machine
    order = list(range(study.size))
    random.Random(seed).shuffle(order)
    values = {i: tuple(col[i].item() if hasattr(col[i], "item") else col[i]
                       for col in study.columns) for i in order}
    errors = 0
    for start in range(0, len(order), batch):
        ids = order[start:start + batch]
        got = compute_batch(task, ids, [values[i] for i in ids]).rows
        assert got["variant"] == ids
        for k, i in enumerate(ids):
            want = _plain_row(task, base, values[i])
            errors += want["error"] is not None
            for column, value in want.items():
                assert _same(got[column][k], value), (i, values[i], column, got[column][k],
                                                      value)
    return errors


@pytest.fixture(autouse=True)
def small_caches(monkeypatch: pytest.MonkeyPatch) -> None:
    """Caches small enough that the studies below drop and make entries again."""
    monkeypatch.setattr(study_compute, "MACHINE_CACHE_SIZE", 3)
    monkeypatch.setattr(study_compute, "POSE_CACHE_SIZE", 2)


def test_payloads_cants_bores_masses_equal_the_plain_sweep(tmp_path: Path) -> None:
    """The benchmark's mix: machines shared by payloads, poses by every variant."""
    path = _write(tmp_path, '"platform.mass_kg" = [7000, 9000]\n'
                  '"track.cant_mm" = [0, 150]\n'
                  '"payload_kg" = [0, 900, 4000, 30000]\n'
                  '"cylinders[1].bore_mm" = [60, 95, 110]\n')
    # A 60 mm bore is thinner than the rod: those machines are impossible.
    assert _check_study(path, seed=1) == 16


def test_duties_supports_limits_and_geometry_equal_the_plain_sweep(tmp_path: Path) -> None:
    """Conditions that change the engine (duty, support), a wheel-load limit, geometry, a
    tool the machine cannot hold, an empty working field, a slew range."""
    path = _write(tmp_path, '"duty" = ["paper", "rail static, axle locked", '
                  '"rail lift-and-carry, axle free"]\n'
                  '"support" = ["no-tension", "linear"]\n'
                  '"track.max_wheel_load_kN" = [60, 200]\n'
                  '"links[3].length_mm" = [2000, 2300]\n'
                  '"track.gradient_permille" = [0, 25]\n',
                  sweep='slew = "0:180:30"\npositions = 216\npayload = 500\n')
    assert _check_study(path, seed=2, batch=5) == 0
    path = _write(tmp_path, '"tool.mass_kg" = [300, 60000]\n'
                  '"working_field.min_reach_mm" = [1500, 99000]\n'
                  '"working_field.slew_min_deg" = [-60, 10]\n'
                  '"track.cant_mm" = [0, 100]\n',
                  sweep='slew = "0:90:30"\npositions = 125\n', name="other.toml")
    assert _check_study(path, seed=3, batch=3) == 12


def test_allowable_mode_and_default_slews_equal_the_plain_sweep(tmp_path: Path) -> None:
    """No payload (the loads at the allowable mass), on level track and on cant, and the
    slew angles left to each variant (its proven symmetry)."""
    path = _write(tmp_path, '"track.cant_mm" = [0, 80]\n'
                  '"undercarriage.com_mm[1]" = [0, 40]\n'
                  '"duty" = ["paper", "rail lift-and-carry, axle free"]\n'
                  '"platform.mass_kg" = [3000, 8000]\n',
                  sweep="positions = 125\n")
    assert _check_study(path, seed=4, batch=4) == 0


def _machines() -> list[Machine]:
    base = load_machine()
    raw = base.model_dump(exclude_unset=True)
    out = [base]
    for edit in ({"track": {"cant_mm": 120.0}}, {"track": {"gradient_permille": 30.0}},
                 {"tool": {"mass_kg": 4000.0}}, {"tool": {"mass_kg": 90000.0}},
                 {"undercarriage": {"com_mm": [60.0, 900.0, 0.0]}},
                 {"platform": {"mass_kg": 500.0}}, {"undercarriage": {"mass_kg": 2000.0}}):
        changed = json.loads(json.dumps(raw))
        for section, values in edit.items():
            changed[section].update(values)
        try:
            out.append(validate_machine(changed, base.source_label, base.sha256))
        except ValueError:
            continue
    return out


@pytest.mark.parametrize("n", [5, 9])
def test_gate_finds_the_problems_of_the_whole_check(n: int) -> None:
    """The gate (the symmetry's angles, the certain ones first) and the check of every
    angle of the circle fail the same machines with the same first problem."""
    for machine in _machines():
        full = check_machine(machine, n, details=True)
        gate = gate_problems(machine, n)
        if full.field_positions == 0:
            continue
        assert bool(gate) == bool(full.problems), machine.track
        if gate:
            assert gate[0] == full.problems[0]


@pytest.mark.parametrize("payload", [None, 0.0, 2500.0, 12000.0, 1e6])
@pytest.mark.parametrize("cant", [0.0, 110.0])
@pytest.mark.parametrize("support", ["no-tension", "linear"])
def test_headline_reduction_equals_the_summary(payload: float | None, cant: float,
                                               support: str) -> None:
    """``Reducer(spectrum=False)`` and :func:`sweep_headline` give the headline of the
    whole reduction's summary, over one block (``run_sweep``'s) and over several (the
    reduction across blocks; the first of equal values is the first block's)."""
    base = load_machine()
    raw = base.model_dump(exclude_unset=True)
    raw["track"]["cant_mm"] = cant
    raw["track"]["max_wheel_load_kN"] = 95.0
    machine = validate_machine(raw, base.source_label, base.sha256)
    slew = tuple(float(a) for a in range(0, 360, 20))
    for duty in [d.name for d in machine.duties]:
        settings_d = SweepSettings(slew, 7, support, payload, duty)  # type: ignore[arg-type]
        pose, grid = working_positions(machine, 7)
        engine = Engine(machine, pose, support=settings_d.support, duty=duty)
        slews = np.asarray(settings_d.slew_deg)
        load = load_kg_of(machine, settings_d)
        for parts in (1, 4):
            whole, short = Reducer(engine), Reducer(engine, spectrum=False)
            for part in np.array_split(slews, parts):
                for block in iter_blocks(engine, part, load):
                    whole.add(block)
                    short.add(block)
            want = headline(sweep_summary_dict(machine, settings_d, engine, grid, whole,
                                               slews))
            if parts == 1:
                assert want == headline(run_sweep(machine, settings_d,
                                                  keep_positions=False).summary)
            got = headline(sweep_headline(machine, settings_d, engine, short))
            for column, value in want.items():
                assert _same(got[column], value), (duty, parts, column, got[column], value)


@pytest.mark.parametrize(("variables", "design", "sweep"), [
    ('"duty" = ["paper", "rail lift-and-carry, axle free"]\n"support" = ["no-tension", '
     '"linear"]\n"cylinders[1].bore_mm" = [60, 100]\n', 'kind = "grid"',
     'slew = "0:90:45"\npositions = 27\npayload = 700\n'),
    ('"platform.mass_kg" = [7000, 8600]\n"tool.mass_kg" = [200, 90000]\n'
     '"duty" = ["paper", "rail static, axle locked"]\n', 'kind = "lhs"\nsamples = 7\nseed = 2',
     'slew = "0:90:45"\npositions = 27\n'),
    ("", 'kind = "table"\ntable = "variants.csv"', 'slew = "0"\npositions = 8\n'),
])
def test_study_nc_is_xarrays_bytes(tmp_path: Path, variables: str, design: str,
                                   sweep: str) -> None:
    """study.nc, written without xarray, is the file xarray's scipy engine writes of
    :func:`study_dataset`: text and number variables, impossible variants (their reasons
    as text, their results NaN), a sample's and a table's coordinates along ``variant``."""
    xr = pytest.importorskip("xarray")
    from railspectrum.study import run_study
    from railspectrum.study.output import study_dataset

    (tmp_path / "variants.csv").write_text(
        "support,working_field.min_reach_mm,payload_kg\nlinear,1500,0\n"
        "no-tension,99000,100\nlinear,1800,2000.5\n", encoding="utf-8")
    path = tmp_path / "study.toml"
    path.write_text(f'machine = "default-22t"\n[sweep]\n{sweep}[design]\n{design}\n'
                    + (f"[variables]\n{variables}" if variables else ""), encoding="utf-8")
    study = load_study(path)
    run = run_study(study, tmp_path / "out", scheduler="sync", report=False)
    assert run.invalid > 0
    reference = tmp_path / "xarray.nc"
    study_dataset(study, run.table).to_netcdf(reference, engine="scipy")
    assert (tmp_path / "out" / "study.nc").read_bytes() == reference.read_bytes()
    with xr.open_dataset(tmp_path / "out" / "study.nc", engine="scipy") as back:
        assert back.sizes


def test_a_configuration_is_rated_alike_among_any_positions() -> None:
    """The engine works position by position: the ratings, limits and wheel loads of a
    subset of the positions are the full field's, bit for bit, for every duty (a load
    case's too) — what lets the gate look at the positions nearest the slew axis first."""
    machine = load_machine()
    pose, _ = working_positions(machine, 9)
    rng = np.random.default_rng(5)
    angles = np.array([0.0, 37.0, 90.0, 211.0])
    for duty in machine.duties:
        whole = Engine(machine, pose, duty=duty).evaluate(angles, load_kg=None)
        for size in (1, 7, 64):
            keep = np.zeros(pose.size, dtype=bool)
            keep[rng.choice(pose.size, size, replace=False)] = True
            part = Engine(machine, pose.subset(keep), duty=duty).evaluate(angles)
            for name in ("mt_kg", "limited_by", "wheel_n", "moment_nmm"):
                a, b = getattr(whole, name)[..., keep], getattr(part, name)
                assert np.array_equal(a, b, equal_nan=name != "limited_by"), (duty.name, name)


def test_study_html_from_the_child_is_the_page_made_here(tmp_path: Path) -> None:
    """study.html drawn by the forked child (BackgroundReport) is the text study_html
    makes in this process; a child that is gone leaves the page to this process."""
    from railspectrum.study import run_study
    from railspectrum.study.report import BackgroundReport, study_html

    path = _write(tmp_path, '"platform.mass_kg" = [7000, 9000]\n"payload_kg" = [0, 800]\n',
                  sweep='slew = "0:90:45"\npositions = 27\n')
    study = load_study(path)
    run = run_study(study, tmp_path / "out", scheduler="sync")
    here = study_html(study, run.table, (), run.selected)
    assert (tmp_path / "out" / "study.html").read_text(encoding="utf-8") == here
    with BackgroundReport(study, ()) as background:
        background.close()  # the child is gone before the rows are given
        background.start(run.table, run.selected)
        assert background.html() == here


def test_studies_in_one_process_share_nothing_they_should_not(tmp_path: Path) -> None:
    """The caches serve every study a process computes: variables of other studies with
    the same values (a cant of 120 mm, a bore of 120 mm), and another grid of the same
    machine, get their own machines, checks, engines and poses."""
    first = _write(tmp_path, '"track.cant_mm" = [0, 120]\n"payload_kg" = [0, 900]\n',
                   name="a.toml")
    second = _write(tmp_path, '"cylinders[1].bore_mm" = [100, 120]\n"payload_kg" = [0, 900]\n',
                    name="b.toml")
    third = _write(tmp_path, '"cylinders[1].bore_mm" = [100, 120]\n"payload_kg" = [0, 900]\n',
                   sweep='slew = "0:90:15"\npositions = 125\n', name="c.toml")
    for path in (first, second, third, first):
        assert _check_study(path, seed=6, batch=4) == 0
