"""Load collectives of the track (issue 13, part 2): railspectrum.collectives.

The collectives of small sweeps are held against direct computations from the sweep's
table of every configuration (``positions.parquet``'s columns, ``keep_positions``):
histograms by ⌊F / w⌋, the ``area`` weights from cells of the tip points counted
independently, the ``table`` weights row by row, F_eq from its formula.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import SMALL, RunCli

import railspectrum.collectives as collectives_module
import railspectrum.sweep as sweep_module
from railspectrum.collectives import (
    COLLECTIVES_COLUMNS,
    EQUIVALENT_COLUMNS,
    ITEMS,
    TRACK_ITEMS,
    CollectiveAccumulator,
    CollectiveSettings,
    WeightTable,
    equivalent_load,
    item_loads_kN,
    load_weight_table,
    parse_weight_table,
)
from railspectrum.errors import InputError
from railspectrum.field import cell_grid
from railspectrum.machine import Machine
from railspectrum.sweep import SweepResult, SweepSettings, iter_blocks, run_sweep

#: Which columns of positions.parquet make each item.
ITEM_COLUMNS = {"O11": ("F11_kN",), "O12": ("F12_kN",), "O13": ("F13_kN",),
                "O14": ("F14_kN",), "rail +x": ("F11_kN", "F12_kN"),
                "rail -x": ("F13_kN", "F14_kN"), "axle front": ("F11_kN", "F13_kN"),
                "axle rear": ("F12_kN", "F14_kN")}

TABLE_TEXT = """\
# a duty cycle: mostly across the track, low
slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight
0,30,-10000,2000,0.5
0,30,2000,10000,0.1
30,90,-10000,10000,0.4
"""


def _sweep(machine: Machine, collectives: CollectiveSettings,
           settings: SweepSettings = SMALL) -> SweepResult:
    return run_sweep(machine, settings, collectives=collectives)


def _column(result: SweepResult, name: str) -> np.ndarray[Any, Any]:
    assert result.positions is not None
    return np.asarray(result.positions[name].to_numpy(zero_copy_only=False), dtype=float)


def _item_loads(result: SweepResult, item: str) -> np.ndarray[Any, Any]:
    if item in TRACK_ITEMS:  # the track's response (a structure): the larger of its columns
        rail, quantities = TRACK_ITEMS[item]
        values = [_column(result, f"rail_{rail}_{q}") for q in quantities]
        return values[0] if len(values) == 1 else np.fmax(values[0], values[1])
    cols = [_column(result, c) for c in ITEM_COLUMNS[item]]
    return cols[0] if len(cols) == 1 else cols[0] + cols[1]


#: The items of the built-in machine, which has a track structure.
DEFAULT_ITEMS = (*ITEMS, *TRACK_ITEMS)


def _counted(result: SweepResult) -> np.ndarray[Any, Any]:
    assert result.positions is not None
    permitted = np.asarray(result.positions["permitted"].to_numpy(zero_copy_only=False))
    finite = np.isfinite(np.stack([_column(result, f"F1{k}_kN") for k in range(1, 5)])).all(0)
    out: np.ndarray[Any, Any] = permitted & finite
    return out


def _direct(loads: np.ndarray[Any, Any], weights: np.ndarray[Any, Any], width: float
            ) -> dict[int, float]:
    """Share per class index, by a plain loop over the configurations."""
    sums: dict[int, float] = {}
    for f, w in zip(loads, weights, strict=True):
        if w > 0:
            k = math.floor(f / width)
            sums[k] = sums.get(k, 0.0) + w
    total = sum(sums.values())
    return {k: v / total for k, v in sums.items()}


def _as_dict(result: SweepResult, item: str) -> dict[int, float]:
    assert result.collectives is not None
    c = result.collectives.item(item)
    width = result.collectives.settings.class_width_kN
    return {round(lo / width): float(s) for lo, s in zip(c.class_low_kN, c.share, strict=True)
            if s > 0}


def _assert_same(got: dict[int, float], want: dict[int, float]) -> None:
    assert sorted(got) == sorted(want)
    np.testing.assert_allclose([got[k] for k in sorted(got)], [want[k] for k in sorted(want)],
                               rtol=1e-9, atol=1e-15)


@pytest.fixture(scope="module")
def table() -> WeightTable:
    return parse_weight_table(TABLE_TEXT, "duty.csv")


@pytest.fixture(scope="module")
def results(default_machine: Machine, table: WeightTable) -> dict[str, SweepResult]:
    return {
        "positions": _sweep(default_machine, CollectiveSettings()),
        "area": _sweep(default_machine, CollectiveSettings("area")),
        "table": _sweep(default_machine, CollectiveSettings("table", table=table)),
        "payload": run_sweep(default_machine, SweepSettings(SMALL.slew_deg, 7,
                                                            payload_kg=3000.0),
                             collectives=CollectiveSettings(class_width_kN=2.5)),
    }


# --------------------------------------------------------------------------------------
# Invariants


@pytest.mark.parametrize("kind", ["positions", "area", "table", "payload"])
def test_shares_sum_to_one_and_exceedance_falls_from_one(results: dict[str, SweepResult],
                                                         kind: str) -> None:
    collectives = results[kind].collectives
    assert collectives is not None and collectives.counted_configurations > 0
    width = collectives.settings.class_width_kN
    for c in collectives.items:
        assert math.isclose(float(c.share.sum()), 1.0, rel_tol=1e-12)
        assert c.exceedance_share[0] == 1.0
        assert (np.diff(c.exceedance_share) <= 0).all()
        np.testing.assert_allclose(c.exceedance_share, np.cumsum(c.share[::-1])[::-1],
                                   rtol=1e-12)
        # Class edges: integer multiples of the width, contiguous.
        k = c.class_low_kN / width
        assert (k == np.round(k)).all() and (np.diff(k) == 1).all()
        np.testing.assert_array_equal(c.class_high_kN, (k + 1) * width)
        assert c.class_low_kN[0] <= c.smallest_kN < c.class_low_kN[0] + width
        assert c.class_high_kN[-1] - width <= c.largest_kN < c.class_high_kN[-1]


def test_equivalent_load_m1_is_the_weighted_mean_and_grows_toward_the_max(
        default_machine: Machine) -> None:
    exps = (1, 2, 3, 4, 5, 8, 16, 32, 64, 100)
    for weighting in ("positions", "area"):
        result = _sweep(default_machine, CollectiveSettings(weighting, exponents=exps))
        assert result.collectives is not None
        weights = _weights(result)
        counted = _counted(result)
        for c in result.collectives.items:
            loads = _item_loads(result, c.item)[counted]
            w = weights[counted]
            assert math.isclose(c.equivalent_load_kN[1], float(np.sum(w * loads) / np.sum(w)),
                                rel_tol=1e-12)
            eq = np.array([c.equivalent_load_kN[m] for m in exps])
            assert (np.diff(eq) >= -1e-9 * eq[1:]).all()
            assert eq[-1] <= loads.max() * (1 + 1e-12)
            assert eq[-1] >= 0.85 * loads.max()
            assert (np.diff(loads.max() - eq) <= 1e-9).all()  # the gap to the max shrinks
            for m in (3, 5):
                assert math.isclose(c.equivalent_load_kN[m], equivalent_load(loads, w, m),
                                    rel_tol=1e-12)


def test_equivalent_load_counts_tension_as_zero() -> None:
    assert equivalent_load([-10.0, 10.0], [1.0, 1.0], 1) == 5.0
    assert equivalent_load([2.0, 4.0], [1.0, 3.0], 2) == math.sqrt((4 + 3 * 16) / 4)
    assert math.isnan(equivalent_load([1.0], [0.0], 3))


# --------------------------------------------------------------------------------------
# Against direct computations


def _weights(result: SweepResult) -> np.ndarray[Any, Any]:
    """The weight of every configuration of the positions table, computed directly."""
    assert result.collectives is not None
    s = result.collectives.settings
    slew, x, y = (_column(result, c) for c in ("slew_deg", "x6_mm", "y6_mm"))
    if s.weighting == "positions":
        return np.ones(slew.size)
    if s.weighting == "area":
        cell = result.collectives.cell_mm
        assert cell is not None
        keys = [(a, math.floor(b / cell), math.floor(c / cell)) for a, b, c in zip(
            slew, x, y, strict=True)]
        count: dict[tuple[float, int, int], int] = {}
        for k in keys:
            count[k] = count.get(k, 0) + 1
        return np.array([1.0 / count[k] for k in keys])
    assert s.table is not None
    t = s.table
    row = np.full(slew.size, -1)
    for i in range(slew.size):
        for r in range(t.rows):
            if (t.slew_from_deg[r] <= slew[i] <= t.slew_to_deg[r]
                    and t.height_from_mm[r] <= y[i] <= t.height_to_mm[r]):
                row[i] = r
                break
    counts = np.bincount(row[row >= 0], minlength=t.rows)
    return np.array([t.weight[r] / counts[r] if r >= 0 else 0.0 for r in row])


@pytest.mark.parametrize("kind", ["positions", "area", "table", "payload"])
def test_histograms_against_a_direct_count(results: dict[str, SweepResult], kind: str
                                           ) -> None:
    result = results[kind]
    assert result.collectives is not None
    width = result.collectives.settings.class_width_kN
    counted = _counted(result)
    weights = _weights(result)
    for item in ITEMS:
        loads = _item_loads(result, item)
        _assert_same(_as_dict(result, item), _direct(loads[counted], weights[counted], width))


def test_area_cells_are_the_figures_and_weigh_alike(results: dict[str, SweepResult]) -> None:
    result = results["area"]
    assert result.collectives is not None
    pose = result.engine.pose
    assert result.collectives.cell_mm == cell_grid(pose.u["O6"], pose.v["O6"]).cell_mm
    assert result.summary["settings"]["collectives"]["area_cell_mm"] == \
        result.collectives.cell_mm
    # Every reached cell weighs 1 at every slew angle.
    w = _weights(result)
    acc = CollectiveAccumulator(result.collectives.settings, pose, SMALL.slew_deg)
    np.testing.assert_allclose(acc.weights(SMALL.slew_deg, pose.size).ravel(), w, rtol=1e-12)
    per_slew = w.reshape(len(SMALL.slew_deg), -1).sum(axis=1)
    cells = cell_grid(pose.u["O6"], pose.v["O6"]).occupied().sum()
    np.testing.assert_allclose(per_slew, cells, rtol=1e-12)


def test_table_weights_divide_each_rows_weight(results: dict[str, SweepResult],
                                               table: WeightTable) -> None:
    result = results["table"]
    w = _weights(result)
    slew, y = _column(result, "slew_deg"), _column(result, "y6_mm")
    # The rows' shares of the weight are their weights' (every row holds configurations).
    first = (slew <= 30) & (y <= 2000)
    assert math.isclose(float(w[first].sum()) / float(w.sum()), 0.5, rel_tol=1e-12)
    # A configuration at 30° belongs to the earlier rows (they share the edge).
    assert (w[(slew == 30) & (y <= 2000)] == w[first][0]).all()
    assert result.summary["settings"]["collectives"]["table"] == {
        "file": "duty.csv", "sha256": table.sha256, "rows": 3}


@pytest.mark.parametrize("factor", [1e-300, 1e-200, 1e-100, 1.0, 1e100, 1e200, 1e300, 1e308])
def test_table_weights_of_any_size_give_the_same_collectives(
        default_machine: Machine, results: dict[str, SweepResult], factor: float) -> None:
    """The weights are relative: the table's weights times any factor, however large or
    small (1e308: their sum overflows; 1e-300: their shares underflow), give the very same
    shares and F_eq (m = 5 among them) as the table itself, finite, without a warning."""
    rows = TABLE_TEXT.splitlines()
    scaled = "\n".join([*rows[:2], *(",".join([*r.split(",")[:4], repr(float(
        r.split(",")[4]) * factor)]) for r in rows[2:])]) + "\n"
    table = parse_weight_table(scaled, "duty.csv")
    got = _sweep(default_machine, CollectiveSettings("table", table=table)).collectives
    want = results["table"].collectives
    assert got is not None and want is not None
    assert got.counted_configurations == want.counted_configurations > 0
    assert math.isclose(got.counted_share, want.counted_share, rel_tol=1e-12)
    for item in ITEMS:
        g, w = got.item(item), want.item(item)
        assert g.share.size == w.share.size > 0
        np.testing.assert_allclose(g.share, w.share, rtol=1e-12, atol=0)
        np.testing.assert_allclose(g.exceedance_share, w.exceedance_share, rtol=1e-12, atol=0)
        assert sorted(g.equivalent_load_kN) == sorted(w.equivalent_load_kN)
        assert 5 in g.equivalent_load_kN and math.isfinite(g.equivalent_load_kN[5])
        np.testing.assert_allclose([g.equivalent_load_kN[m] for m in sorted(w.equivalent_load_kN)],
                                   [w.equivalent_load_kN[m] for m in sorted(w.equivalent_load_kN)],
                                   rtol=1e-12, atol=0)


def test_rail_and_axle_are_the_sums_of_their_wheels(results: dict[str, SweepResult]) -> None:
    result = results["positions"]
    block = result.engine.evaluate(np.asarray(SMALL.slew_deg))
    for item, (a, b) in (("rail +x", ("O11", "O12")), ("rail -x", ("O13", "O14")),
                         ("axle front", ("O11", "O13")), ("axle rear", ("O12", "O14"))):
        total = item_loads_kN(block.wheel_n, item)
        np.testing.assert_allclose(total, item_loads_kN(block.wheel_n, a)
                                   + item_loads_kN(block.wheel_n, b), rtol=1e-13)
        np.testing.assert_allclose(total.ravel(), _item_loads(result, item), rtol=1e-13)
    # The rails carry the whole normal load on level track: W = (m + m_t)·g.
    rails = item_loads_kN(block.wheel_n, "rail +x") + item_loads_kN(block.wheel_n, "rail -x")
    weight = (block.machine_mass_kg + block.load_kg) * 9.80665 / 1e3
    np.testing.assert_allclose(rails, weight, rtol=1e-9)


@pytest.mark.parametrize(("block", "chunk"), [(300, 1 << 16), (300, 100), (2000, 1000)])
def test_streamed_blocks_give_the_whole_sweeps_collectives(
        default_machine: Machine, results: dict[str, SweepResult],
        monkeypatch: pytest.MonkeyPatch, table: WeightTable, block: int, chunk: int) -> None:
    # One slew angle a block, or several; chunks of parts of a slew angle or of two.
    monkeypatch.setattr(sweep_module, "BLOCK_CONFIGURATIONS", block)
    monkeypatch.setattr(collectives_module, "_CHUNK", chunk)
    for kind, settings in (("positions", CollectiveSettings()),
                           ("table", CollectiveSettings("table", table=table))):
        whole = results[kind].collectives
        streamed = _sweep(default_machine, settings).collectives
        assert whole is not None and streamed is not None
        for a, b in zip(whole.items, streamed.items, strict=True):
            np.testing.assert_array_equal(a.class_low_kN, b.class_low_kN)
            np.testing.assert_allclose(a.share, b.share, rtol=1e-12)
            for m in (3, 4, 5):
                assert math.isclose(a.equivalent_load_kN[m], b.equivalent_load_kN[m],
                                    rel_tol=1e-12)


# --------------------------------------------------------------------------------------
# Payload mode, tension, nothing counted


def test_payload_is_counted_only_where_permitted(results: dict[str, SweepResult]) -> None:
    result = results["payload"]
    c = result.collectives
    assert c is not None
    permitted = _counted(result)
    assert 0 < permitted.sum() < permitted.size
    assert c.counted_configurations == int(permitted.sum())
    assert math.isclose(c.counted_share, permitted.mean(), rel_tol=1e-12)
    assert result.summary["results"]["collectives"]["counted_share"] == c.counted_share


def test_a_payload_permitted_nowhere_counts_nothing(default_machine: Machine,
                                                    tmp_path: Path) -> None:
    from railspectrum.run import write_run

    settings = SweepSettings((0.0, 90.0), 5, payload_kg=50_000.0)
    result, _ = write_run(default_machine, settings, tmp_path / "out", figures=False)
    c = result.collectives
    assert c is not None and c.counted_configurations == 0 and c.counted_share == 0.0
    assert all(item.share.size == 0 for item in c.items)
    text = (tmp_path / "out" / "collectives.csv").read_text(encoding="utf-8")
    assert text == ",".join(COLLECTIVES_COLUMNS) + "\n"
    rows = list(csv.DictReader(io.StringIO(
        (tmp_path / "out" / "equivalent_loads.csv").read_text(encoding="utf-8"))))
    assert len(rows) == 3 * len(DEFAULT_ITEMS) and {r["equivalent_load_kN"] for r in rows} \
        == {""}


def test_linear_support_keeps_negative_classes(default_machine: Machine) -> None:
    result = run_sweep(default_machine, SweepSettings(SMALL.slew_deg, 7, support="linear"),
                       collectives=CollectiveSettings())
    c = result.collectives
    assert c is not None
    lowest = min(float(item.class_low_kN[0]) for item in c.items if item.item in ITEMS)
    loads = np.concatenate([_column(result, f"F1{k}_kN") for k in range(1, 5)])
    assert lowest == 5.0 * math.floor(np.nanmin(loads) / 5.0) < 0
    for item in c.items:
        assert math.isclose(float(item.share.sum()), 1.0, rel_tol=1e-12)


def test_without_collectives_the_summary_is_as_before(small_result: SweepResult) -> None:
    assert small_result.collectives is None
    assert "collectives" not in small_result.summary["settings"]
    assert "collectives" not in small_result.summary["results"]


# --------------------------------------------------------------------------------------
# The weight table and the settings: exact messages


@pytest.mark.parametrize(("text", "message"), [
    ("", "t.csv: no header (the columns slew_from_deg, slew_to_deg, height_from_mm, "
         "height_to_mm, weight)"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm\n",
     "t.csv: line 1: the header must name the columns slew_from_deg, slew_to_deg, "
     "height_from_mm, height_to_mm, weight (in any order), got slew_from_deg, slew_to_deg, "
     "height_from_mm, height_to_mm"),
    ("weight,slew_from_deg,slew_to_deg,height_from_mm,height_to_mm\n",
     "t.csv: no rows after the header"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,90,0,1000\n",
     "t.csv: line 2: expected 5 values, got 4"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,90,0,1000,much\n",
     "t.csv: line 2: weight: not a number: 'much'"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,90,0,inf,1\n",
     "t.csv: line 2: height_to_mm: must be finite, got inf"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,900,0,1,1\n",
     "t.csv: line 2: slew_to_deg: 900° is outside the plausible range ±720°"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n\n90,0,0,1000,1\n",
     "t.csv: line 3: slew_to_deg (0) must be greater than slew_from_deg (90)"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,90,10,10,1\n",
     "t.csv: line 2: height_to_mm (10) must be greater than height_from_mm (10)"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,90,0,10,-1\n",
     "t.csv: line 2: weight must be ≥ 0, got -1"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,90,0,10,0\n",
     "t.csv: every weight is 0; at least one must be positive"),
    ("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n0,45,0,10,1\n"
     "45,90,0,10,1\n30,60,5,20,1\n",
     "t.csv: lines 2 and 4 overlap (slew 0…45° and 30…60°, heights 0…10 mm and 5…20 mm); "
     "rows may share an edge, not overlap"),
])
def test_bad_weight_tables_are_refused_in_one_line(text: str, message: str) -> None:
    with pytest.raises(InputError) as err:
        parse_weight_table(text.encode(), "t.csv")
    assert str(err.value) == message


def test_weight_table_files(tmp_path: Path) -> None:
    path = tmp_path / "duty.csv"
    path.write_text(TABLE_TEXT, encoding="utf-8")
    t = load_weight_table(path)
    assert t.rows == 3 and t.weight == (0.5, 0.1, 0.4) and t.source == str(path)
    with pytest.raises(InputError, match=r"^.*missing\.csv: no such file \(the weight table"):
        load_weight_table(tmp_path / "missing.csv")
    with pytest.raises(InputError, match=r": is a directory, not a weight table$"):
        load_weight_table(tmp_path)
    (tmp_path / "big.csv").write_bytes(b"#" * (65 << 10))
    with pytest.raises(InputError, match=r"big\.csv: is too large for a weight table: 66560 "):
        load_weight_table(tmp_path / "big.csv")
    (tmp_path / "latin1.csv").write_bytes("é".encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1\.csv: is not UTF-8 text \(byte 0\)$"):
        load_weight_table(tmp_path / "latin1.csv")


def test_a_table_that_misses_the_sweep_is_refused(default_machine: Machine) -> None:
    t = parse_weight_table("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n"
                           "100,200,0,1000,1\n", "far.csv")
    with pytest.raises(InputError, match=r"^far\.csv: no configuration of the sweep lies in a "
                                         r"row of positive weight \(slew angles 0 to 90°, "):
        _sweep(default_machine, CollectiveSettings("table", table=t))


def test_a_row_without_configurations_is_reported(default_machine: Machine) -> None:
    t = parse_weight_table("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n"
                           "0,90,-10000,10000,1\n100,200,0,1000,1\n", "t.csv")
    c = _sweep(default_machine, CollectiveSettings("table", table=t)).collectives
    assert c is not None and c.table_rows_without_configurations == (2,)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"weighting": "time"}, "CollectiveSettings: weighting must be one of positions, area, "
                            "table, log, got 'time'"),
    ({"weighting": "log"}, "CollectiveSettings: a log is given with, and only with, "
                           "weighting='log'"),
    ({"class_width_kN": 0.0}, "CollectiveSettings: class_width_kN must be a number from 0.01 "
                              "to 1000 kN, got 0.0"),
    ({"weighting": "table"}, "CollectiveSettings: a weight table is given with, and only "
                             "with, weighting='table'"),
    ({"exponents": (3, 0)}, "CollectiveSettings: exponents must be whole numbers ≥ 1, got "
                            "(3, 0)"),
])
def test_bad_settings_name_the_argument(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(InputError) as err:
        CollectiveSettings(**kwargs)
    assert str(err.value) == message


# --------------------------------------------------------------------------------------
# The command line


TINY = ["--slew", "0:90:30", "--positions", "343", "--no-figures", "--quiet"]


def test_run_writes_both_tables(tmp_path: Path, run_cli: RunCli) -> None:
    out = tmp_path / "out"
    code, _, err = run_cli(["run", "--out", str(out), *TINY, "--class-width", "10",
                            "--collectives-weighting", "area"])
    assert code == 0, err
    rows = list(csv.reader((out / "collectives.csv").open(encoding="utf-8")))
    assert tuple(rows[0]) == COLLECTIVES_COLUMNS
    assert [r[0] for r in rows[1:]] == sorted((r[0] for r in rows[1:]), key=DEFAULT_ITEMS.index)
    assert all(float(r[1]) % 10 == 0 and float(r[2]) - float(r[1]) == 10 for r in rows[1:])
    eq = list(csv.reader((out / "equivalent_loads.csv").open(encoding="utf-8")))
    assert tuple(eq[0]) == EQUIVALENT_COLUMNS
    assert [(r[0], r[1]) for r in eq[1:]] == [(i, m) for i in DEFAULT_ITEMS
                                               for m in ("3", "4", "5")]
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    s = summary["settings"]["collectives"]
    assert (s["weighting"], s["class_width_kN"], s["table"]) == ("area", 10.0, None)
    assert {"collectives.csv", "equivalent_loads.csv"} <= set(summary["manifest"]["files"])
    assert summary["results"]["collectives"]["equivalent_load_kN"]["rail +x"]["m3"] == \
        pytest.approx(float(eq[1 + 3 * ITEMS.index("rail +x")][2]), rel=1e-8)


def test_run_reads_a_weight_table(tmp_path: Path, run_cli: RunCli) -> None:
    path = tmp_path / "duty.csv"
    path.write_text(TABLE_TEXT, encoding="utf-8")
    code, _, err = run_cli(["run", "--out", str(tmp_path / "out"), *TINY,
                            "--collectives-table", str(path)])
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["settings"]["collectives"]["weighting"] == "table"
    assert summary["settings"]["collectives"]["table"]["file"] == str(path)


@pytest.mark.parametrize(("extra", "message"), [
    (["--collectives-weighting", "table"],
     "railspectrum: error: --collectives-weighting table needs --collectives-table CSV "
     "(weights by slew sector and tip-height band)"),
    (["--collectives-weighting", "area", "--collectives-table", "x.csv"],
     "railspectrum: error: --collectives-table is read only with --collectives-weighting "
     "table, not area"),
    (["--collectives-table", "no-such.csv"],
     "railspectrum: error: no-such.csv: no such file (the weight table of "
     "--collectives-weighting table)"),
    (["--class-width", "0"], "railspectrum: error: --class-width: must be a number from 0.01 "
                             "to 1000 kN, got 0"),
])
def test_bad_collectives_options_end_in_one_line(tmp_path: Path, run_cli: RunCli,
                                                 extra: list[str], message: str) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path / "out"), *TINY, *extra])
    assert code == 2
    assert err.strip().splitlines()[-1] == message
    assert not (tmp_path / "out").exists()



@pytest.mark.parametrize("kind", ["positions", "area"])
def test_no_permitted_mask_is_permitted_everywhere(results: dict[str, SweepResult],
                                                   kind: str) -> None:
    """At the allowable load the sweep passes no mask (None); the counts, shares and power
    sums are exactly those of an all-true mask, and of a mask that drops nothing of what
    is finite; a mask that drops configurations changes them."""
    result = results[kind]
    assert result.collectives is not None
    engine = result.engine
    settings = result.collectives.settings
    blocks = list(iter_blocks(engine, np.asarray(SMALL.slew_deg, dtype=float)))
    out = []
    for mask in ("none", "true", "half"):
        acc = CollectiveAccumulator(settings, engine.pose, SMALL.slew_deg)
        for b in blocks:
            permitted = {"none": None, "true": np.ones(b.mt_kg.shape, dtype=bool),
                         "half": np.arange(b.mt_kg.size).reshape(b.mt_kg.shape) % 2 == 0
                         }[mask]
            acc.add(b.slew_deg, b.wheel_n, permitted)
        got = acc.result()
        out.append((got.table_rows(), got.equivalent_rows()))
    assert out[0] == out[1]
    assert out[2] != out[0]
