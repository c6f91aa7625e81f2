"""railspectrum.sweep and railspectrum.field: the working space as the paper sweeps it
(Section 3), with counts and values worked by hand.

The paper's "5,000 positions" is n = 17 strokes per cylinder, 17³ = 4,913; its slew range
0°…90° by 2° is 46 angles. One configuration, the pose of tests/handpose.py, is evaluated
end to end against the hand values of test_stability, test_hydraulics and test_support.
"""

from __future__ import annotations

import math
from pathlib import Path

import handpose as HP
import numpy as np
import pyarrow as pa
import pytest
import strategies as S
from conftest import SMALL

from railspectrum.errors import InputError
from railspectrum.field import field_mask, slew_mask, stroke_grid
from railspectrum.gravity import STANDARD_GRAVITY
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine, load_machine
from railspectrum.sweep import (
    SPECTRUM_COLUMNS,
    SweepResult,
    SweepSettings,
    evaluate_point,
    parse_slew,
    per_cylinder,
    run_sweep,
)

G = STANDARD_GRAVITY

#: spectrum.csv's columns as the README lists them (copied, not imported: drift is caught).
README_SPECTRUM_COLUMNS = (
    "slew_deg", "positions", "mt_min_kg", "mt_max_kg", "Gt_min_kN", "Gt_max_kN",
    "Fo_min_kN", "Fo_max_kN", "Mo_min_kNm", "Mo_max_kNm", "Mox_min_kNm", "Mox_max_kNm",
    "Moz_min_kNm", "Moz_max_kNm", "F11_min_kN", "F11_max_kN", "F12_min_kN", "F12_max_kN",
    "F13_min_kN", "F13_max_kN", "F14_min_kN", "F14_max_kN", "permitted_positions",
    "permitted_share", "Ft_max_kN", "within_wheel_limit_share",
)


# --------------------------------------------------------------------------------------
# Counts


@pytest.mark.parametrize(("positions", "n"), [
    (5000, 17),  # 5000^(1/3) = 17.10 → 17: the paper's 4,913 positions
    (4913, 17),
    (729, 9),
    (125, 5),  # 125^(1/3) is 4.999999999999999 in floating point: still 5
    (68_921, 41),
    (1, 1),
    (2, 1),  # 1.26 → 1
    (4, 2),  # 1.587 → 2
])
def test_per_cylinder(positions: int, n: int) -> None:
    assert per_cylinder(positions) == n


def test_per_cylinder_needs_a_position() -> None:
    with pytest.raises(ValueError, match="positions must be at least 1, got 0"):
        per_cylinder(0)


def test_stroke_grid_of_the_papers_sweep(default_machine: Machine) -> None:
    grid = stroke_grid(default_machine, 17)
    assert grid.shape == (3, 17**3) == (3, 4913)
    # Ends of every stroke (estimates: C3 930…1535, C4 1163…1947, C5 1662…2504 mm).
    np.testing.assert_array_equal(grid[:, 0], [930.0, 1163.0, 1662.0])
    np.testing.assert_array_equal(grid[:, -1], [1535.0, 1947.0, 2504.0])
    # C5 runs fastest: 16 steps of (2504 − 1662)/16 = 52.625 mm; C4 next, (1947 − 1163)/16 =
    # 49 mm every 17 positions; C3 slowest, (1535 − 930)/16 = 37.8125 mm every 289.
    np.testing.assert_array_equal(grid[:, 1], [930.0, 1163.0, 1714.625])
    np.testing.assert_array_equal(grid[:, 17], [930.0, 1212.0, 1662.0])
    np.testing.assert_array_equal(grid[:, 289], [967.8125, 1163.0, 1662.0])
    # Every stroke value appears 17² = 289 times.
    for k in range(3):
        values, counts = np.unique(grid[k], return_counts=True)
        assert values.size == 17 and set(counts.tolist()) == {289}
    # One stroke per cylinder: mid-stroke.
    np.testing.assert_array_equal(stroke_grid(default_machine, 1)[:, 0],
                                  [1232.5, 1555.0, 2083.0])


def test_field_mask_is_the_least_reach(default_machine: Machine) -> None:
    # The default machine's working field: arm tip at least 1500 mm from the slew axis
    # (estimate); no other limit.
    pose = arm_pose(default_machine, stroke_grid(default_machine, 17))
    mask = field_mask(default_machine, pose)
    np.testing.assert_array_equal(mask, pose.u["O6"] >= 1500.0)
    assert 0 < mask.sum() < 4913
    low = S.variant(default_machine, **{"working_field.max_height_mm": 2000.0,
                                        "working_field.max_reach_mm": 6000.0})
    np.testing.assert_array_equal(field_mask(low, pose), mask & (pose.v["O6"] <= 2000.0)
                                  & (pose.u["O6"] <= 6000.0))


def test_slew_mask(default_machine: Machine) -> None:
    angles = np.array([-31.0, -30.0, 0.0, 30.0, 31.0, 329.0, 330.0, 350.0])
    assert slew_mask(default_machine, angles).all()  # no slew limit
    side = S.variant(default_machine, **{"working_field.slew_min_deg": -30.0,
                                         "working_field.slew_max_deg": 30.0})
    # Compared on the circle: 330° is −30°, 350° is −10°.
    assert slew_mask(side, angles).tolist() == [False, True, True, True, False, False, True,
                                                True]
    # One end only (issue 10, point 1): it bounds that side.
    assert slew_mask(S.variant(default_machine, **{"working_field.slew_min_deg": 0.0}),
                     angles).tolist() == [False, False, True, True, True, True, True, True]
    assert slew_mask(S.variant(default_machine, **{"working_field.slew_max_deg": 30.0}),
                     angles).tolist() == [True, True, True, True, False, False, False, False]


@pytest.mark.parametrize(("text", "expected"), [
    ("0:90:2", [float(x) for x in range(0, 91, 2)]),  # the paper's 46 angles
    ("38", [38.0]),
    ("0:90:45", [0.0, 45.0, 90.0]),
    ("-30:30:15", [-30.0, -15.0, 0.0, 15.0, 30.0]),
    ("0:1:0.1", [round(0.1 * k, 9) for k in range(11)]),  # 0.1 steps land on 1.0 exactly
    ("0:89:2", [*(float(x) for x in range(0, 89, 2)), 89.0]),  # lands on its stop
])
def test_parse_slew(text: str, expected: list[float]) -> None:
    assert parse_slew(text).tolist() == expected
    assert parse_slew("0:90:2").size == 46


_FORMS = "must be START:STOP:STEP (inclusive), A,B,C or one value, in degrees (for example 0:90:2)"


@pytest.mark.parametrize(("text", "message"), [
    ("0:90", f"slew range '0:90' {_FORMS}"),
    ("a", f"slew range 'a' {_FORMS}"),
    ("0:90:0", "slew range '0:90:0': the step must be positive, got 0"),
    ("90:0:2", "slew range '90:0:2': the stop (0) is below the start (90)"),
    ("0:100000:0.5", "slew range '0:100000:0.5' has 200001 values; at most 100000"),
])
def test_parse_slew_errors(text: str, message: str) -> None:
    with pytest.raises(InputError) as info:
        parse_slew(text)
    assert str(info.value) == message


def test_sweep_settings_default_is_the_papers_sweep() -> None:
    # slew_deg None: the circle the case needs, which for the paper's machine on level
    # track is the paper's quadrant.
    from railspectrum.sweep import resolve_settings

    settings = SweepSettings()
    assert settings.slew_deg is None
    resolved = resolve_settings(load_machine(), settings).slew_deg
    assert resolved == tuple(float(x) for x in range(0, 91, 2))
    assert resolved is not None and len(resolved) == 46
    assert settings.per_cylinder == 17
    assert settings.support == "no-tension" and settings.payload_kg is None


@pytest.mark.parametrize(("changes", "message"), [
    ({"payload_kg": -1.0},
     "SweepSettings: payload_kg must be a finite number from 0 to 1e+06 kg, got -1"),
    ({"payload_kg": math.inf},
     "SweepSettings: payload_kg must be a finite number from 0 to 1e+06 kg, got inf"),
    ({"support": "rigid"}, "SweepSettings: support must be one of no-tension, linear, got 'rigid'"),
    ({"per_cylinder": 0}, "SweepSettings: per_cylinder must be a whole number ≥ 1, got 0"),
    ({"slew_deg": ()}, "SweepSettings: slew_deg: at least one slew angle is needed"),
])
def test_sweep_settings_errors(changes: dict[str, object], message: str) -> None:
    with pytest.raises(InputError) as info:
        SweepSettings(**changes)  # type: ignore[arg-type]
    assert str(info.value) == message


# --------------------------------------------------------------------------------------
# One configuration end to end: the hand pose


def test_the_hand_pose_over_the_side(default_machine: Machine) -> None:
    # Slew 0 (test_stability): m_ts = 2838.4 kg governs (m_t3 = 5419, m_t4 = 24,045,
    # m_t5 = 19,084 kg, test_hydraulics). With m_t at the load point (x_t = 3661.56 mm):
    #   W = (20,745 + 2838.4)·g = 231.27 kN,
    #   e_x = (Σ m·x + m_t·x_t)/(M + m_t) = (3,730,204 + 2838.4·3661.56)/23,583.4 = 598.87 mm,
    #   ξ = e_x/a1 = 0.8352, e_z = 0: inside the diamond, no wheel lifts;
    #   O11 = O12 = W/4·(1 + ξ) = 106.11 kN, O13 = O14 = W/4·(1 − ξ) = 9.53 kN.
    # (Eqs. 20–29 never unload O13, O14 entirely here, unlike the paper's remark.)
    p = evaluate_point(default_machine, 0.0, HP.STROKES_MM)
    su, _ = HP.slewing_first_moment()
    x_t = HP.POINTS["load"][0]
    mts = (HP.MACHINE_KG * HP.A1 - su) / (HP.K_S * (x_t - HP.A1))
    # The engine's sums run in another order than the hand's: 1e-11.
    assert p.mts_kg == pytest.approx(mts, rel=1e-11)
    assert p.mt_kg == p.mts_kg and p.limited_by == "stability"
    assert p.payload_kg == pytest.approx(mts - HP.TOOL_KG, rel=1e-11)
    w = (HP.MACHINE_KG + mts) * G
    ex = (su + mts * x_t) / (HP.MACHINE_KG + mts)
    xi = ex / HP.A1
    assert p.resultant_mm == pytest.approx((ex, 0.0), rel=1e-11, abs=1e-9)
    assert p.reduced_force_kN == pytest.approx((0.0, -w / 1e3, 0.0), rel=1e-11)
    # M_oz = −g·Σ m·x with the load: −W·e_x.
    assert p.reduced_moment_kNm[2] == pytest.approx(-w * ex / 1e6, rel=1e-11)  # N·mm → kNm
    expected = {"O11": w / 4 * (1 + xi), "O12": w / 4 * (1 + xi), "O13": w / 4 * (1 - xi),
                "O14": w / 4 * (1 - xi)}
    for name, load in expected.items():
        assert p.wheel_loads_kN[name] == pytest.approx(load / 1e3, rel=1e-10), name
    assert [round(p.wheel_loads_kN[k], 2) for k in expected] == [106.11, 106.11, 9.53, 9.53]


def test_the_old_unit_names_are_deprecated_aliases(default_machine: Machine) -> None:
    """PointResult's attributes before the JSON's unit style (``wheel_loads_kn``, …): the
    same values, with a DeprecationWarning that names the new attribute."""
    p = evaluate_point(default_machine, 0.0, HP.STROKES_MM)
    for old, new in [("wheel_loads_kn", "wheel_loads_kN"),
                     ("reduced_force_kn", "reduced_force_kN"),
                     ("reduced_moment_knm", "reduced_moment_kNm"),
                     ("max_wheel_load_kn", "max_wheel_load_kN"),
                     ("track_force_kn", "track_force_kN")]:
        with pytest.warns(DeprecationWarning, match=rf"PointResult\.{old} is deprecated; use "
                                                    rf"PointResult\.{new}$"):
            assert getattr(p, old) == getattr(p, new)


def test_the_hand_pose_over_the_end(default_machine: Machine) -> None:
    # Slew 90°: m_ts = 27,381 kg over the wheel line (test_stability), so the boom cylinders
    # govern: m_t = m_t3 = 5419.0 kg. e_z = (3,730,204 + 5419.0·3661.56)/26,164.0 = 900.94 mm,
    # ζ = 0.3754: O11 = O13 = W/4·(1 + ζ) = 88.23 kN, O12 = O14 = W/4·(1 − ζ) = 40.07 kN.
    p = evaluate_point(default_machine, 90.0, HP.STROKES_MM)
    assert p.limited_by == "C3"
    assert round(p.mt_kg, 1) == 5419.0
    assert p.mts_kg is not None and round(p.mts_kg) == 27_381
    su, _ = HP.slewing_first_moment()
    mt = p.mt_kg
    w = (HP.MACHINE_KG + mt) * G
    zeta = (su + mt * HP.POINTS["load"][0]) / (HP.MACHINE_KG + mt) / HP.B1
    expected = {"O11": w / 4 * (1 + zeta), "O12": w / 4 * (1 - zeta),
                "O13": w / 4 * (1 + zeta), "O14": w / 4 * (1 - zeta)}
    for name, load in expected.items():
        # x = u·cos 90° is 6e-17·u, not 0: a few 1e-13 mm of e_x.
        assert p.wheel_loads_kN[name] == pytest.approx(load / 1e3, rel=1e-10), name
    assert [round(p.wheel_loads_kN[k], 2) for k in expected] == [88.23, 40.07, 88.23, 40.07]


# --------------------------------------------------------------------------------------
# The sweep


def test_run_sweep_of_the_papers_grid(default_machine: Machine) -> None:
    result = run_sweep(default_machine, SweepSettings(slew_deg=(0.0, 90.0)),
                       keep_positions=True)
    assert result.grid_positions == 4913
    pose = arm_pose(default_machine, stroke_grid(default_machine, 17))
    in_field = int((pose.u["O6"] >= 1500.0).sum())
    assert result.engine.size == in_field
    settings = result.summary["settings"]
    assert settings["strokes_per_cylinder"] == 17
    assert settings["grid_positions"] == 4913
    assert settings["positions_in_working_field"] == in_field
    assert settings["configurations"] == 2 * in_field
    assert settings["gravity_m_s2"] == [0.0, -G, 0.0]
    assert result.spectrum.column_names == list(SPECTRUM_COLUMNS) == list(
        README_SPECTRUM_COLUMNS)
    assert result.spectrum.num_rows == 2
    assert result.spectrum["positions"].to_pylist() == [in_field, in_field]
    assert result.positions is not None and result.positions.num_rows == 2 * in_field


def _check_spectrum(result: SweepResult) -> None:
    """Per slew angle, the spectrum is the min / max over the positions, and on level
    track at the allowable load G_t = g·m_t, |F_o| = g·(M + m_t) (eq. 14)."""
    table = result.positions
    assert table is not None
    slews = table["slew_deg"].to_numpy()
    mass = result.machine.mass_kg
    for row in result.spectrum.to_pylist():
        sel = slews == row["slew_deg"]
        mt = table["mt_kg"].to_numpy()[sel]
        assert row["positions"] == result.engine.size == sel.sum()
        assert row["mt_min_kg"] == mt.min() and row["mt_max_kg"] == mt.max()
        assert row["Gt_min_kN"] == pytest.approx(G * mt.min() / 1e3, rel=1e-15)
        assert row["Fo_min_kN"] == pytest.approx(G * (mass + mt.min()) / 1e3, rel=1e-12)
        assert row["Fo_max_kN"] == pytest.approx(G * (mass + mt.max()) / 1e3, rel=1e-12)
        fo = table["Fo_kN"].to_numpy()[sel]
        np.testing.assert_allclose(fo, G * (mass + mt) / 1e3, rtol=1e-12)
        for wheel in ("F11", "F12", "F13", "F14"):
            loads = table[f"{wheel}_kN"].to_numpy()[sel]
            assert row[f"{wheel}_max_kN"] == loads.max()
            assert row[f"{wheel}_min_kN"] == loads.min()
        # At the allowable load every position permits it; the wheels carry |F_o|.
        assert row["permitted_positions"] == row["positions"] and row["permitted_share"] == 1.0
        wheels = sum(table[f"F1{k}_kN"].to_numpy()[sel] for k in range(1, 5))
        np.testing.assert_allclose(wheels, fo, rtol=1e-12)
        assert row["Ft_max_kN"] == 0.0  # level track: nothing in the track's plane
        assert math.isnan(row["within_wheel_limit_share"])  # no wheel-load limit set


def test_small_sweep_spectrum_is_the_reduction_of_the_positions(
        small_result: SweepResult) -> None:
    assert small_result.settings == SMALL
    assert small_result.grid_positions == 7**3 == 343
    assert small_result.spectrum["slew_deg"].to_pylist() == list(SMALL.slew_deg)
    _check_spectrum(small_result)


def test_positions_parquet_reads_back_as_with_the_default_encodings(
        tmp_path: Path, default_machine: Machine) -> None:
    """The file's encodings (dictionary for the tip and limited_by, plain for the other
    pose columns, BYTE_STREAM_SPLIT for the result floats, zstd at level -1) change its
    bytes, not what is read back: the same table, schema and metadata as pyarrow's default
    encodings give, payload mode and a wheel-load limit (nulls in every nullable column)
    included."""
    import pyarrow.parquet as pq

    from railspectrum.io import write_parquet_stream
    from railspectrum.run import POSITIONS_DICTIONARY_COLUMNS, POSITIONS_PLAIN_COLUMNS
    from railspectrum.sweep import POSITION_POSE_COLUMNS, positions_schema

    settings = SweepSettings(slew_deg=(0.0, 30.0, 60.0), per_cylinder=6, payload_kg=1500.0)
    tables: list[pa.Table] = []
    run_sweep(default_machine, settings, keep_positions=False, on_table=tables.append)
    run_sweep(default_machine, SweepSettings(slew_deg=(10.0,), per_cylinder=5),
              keep_positions=False, on_table=tables.append)
    POSITIONS_SCHEMA = positions_schema(default_machine)  # its track columns too
    plain = pq.ParquetWriter(tmp_path / "default.parquet", POSITIONS_SCHEMA,
                             compression="zstd")
    for table in tables:
        plain.write_table(table)
    plain.close()
    with write_parquet_stream(tmp_path / "encoded.parquet", POSITIONS_SCHEMA,
                              POSITIONS_DICTIONARY_COLUMNS,
                              plain_columns=POSITIONS_PLAIN_COLUMNS) as write:
        for table in tables:
            write(table)
    before = pq.read_table(tmp_path / "default.parquet")
    after = pq.read_table(tmp_path / "encoded.parquet")
    assert after.schema.equals(before.schema, check_metadata=True)
    assert after.num_rows == before.num_rows == sum(t.num_rows for t in tables)
    for name in POSITIONS_SCHEMA.names:  # NaN (a tipping machine's wheel loads) included
        a, b = after[name].combine_chunks(), before[name].combine_chunks()
        assert a.is_null().equals(b.is_null()), name
        if pa.types.is_floating(a.type):
            bits_a = a.fill_null(0.0).to_numpy().view(np.uint64)
            assert np.array_equal(bits_a, b.fill_null(0.0).to_numpy().view(np.uint64)), name
        else:
            assert a.equals(b), name
    assert any(np.isnan(after[c].to_numpy()).any() for c in ("F11_kN", "F14_kN"))
    meta = pq.ParquetFile(tmp_path / "encoded.parquet").metadata
    encodings = {meta.row_group(0).column(k).path_in_schema: meta.row_group(0).column(k).encodings
                 for k in range(meta.num_columns)}
    assert set(POSITION_POSE_COLUMNS) == {*POSITIONS_DICTIONARY_COLUMNS,
                                          *POSITIONS_PLAIN_COLUMNS}
    assert all("RLE_DICTIONARY" in encodings[c] for c in (*POSITIONS_DICTIONARY_COLUMNS,
                                                           "limited_by"))
    assert all("RLE_DICTIONARY" not in encodings[c] and "BYTE_STREAM_SPLIT" not in
               encodings[c] for c in POSITIONS_PLAIN_COLUMNS)
    assert "BYTE_STREAM_SPLIT" in encodings["mt_kg"] and "RLE_DICTIONARY" not in \
        encodings["mt_kg"]


def test_only_the_limits_and_flags_may_be_null(tmp_path: Path) -> None:
    """``positions.parquet`` declares ``not null`` (required in Parquet) every column but
    the limits and flags of NULLABLE_POSITION_COLUMNS; each of those is null somewhere
    (unlimited, no wheel-load limit, not part of the duty), and a run of every duty of the
    duty machine, at m_t and with a payload, writes its file (a null in a not-null column
    fails the writer: ``declared non-nullable but contains nulls``)."""
    import pyarrow.parquet as pq
    from duty_machines import duty_machine

    from railspectrum.engine import Engine
    from railspectrum.io import write_parquet_stream
    from railspectrum.run import POSITIONS_DICTIONARY_COLUMNS, POSITIONS_PLAIN_COLUMNS
    from railspectrum.sweep import (
        NULLABLE_POSITION_COLUMNS,
        POSITIONS_SCHEMA,
        block_columns,
        columns_table,
    )

    assert [f.name for f in POSITIONS_SCHEMA if f.nullable] == list(NULLABLE_POSITION_COLUMNS)
    machine, _ = duty_machine(tmp_path)
    nulls = dict.fromkeys(POSITIONS_SCHEMA.names, 0)
    for duty in machine.duties:
        for payload in (None, 800.0):
            settings = SweepSettings(slew_deg=(0.0, 45.0, 90.0, 180.0), per_cylinder=6,
                                     payload_kg=payload, duty=duty.name)
            path = tmp_path / "positions.parquet"
            with write_parquet_stream(path, POSITIONS_SCHEMA, POSITIONS_DICTIONARY_COLUMNS,
                                      plain_columns=POSITIONS_PLAIN_COLUMNS) as write:
                run_sweep(machine, settings, keep_positions=False, on_table=write)
            table = pq.read_table(path)
            assert table.schema.equals(POSITIONS_SCHEMA)
            for name in nulls:
                nulls[name] += table[name].null_count
    assert {name for name, n in nulls.items() if n} == set(NULLABLE_POSITION_COLUMNS) - {
        "mt3_kg", "mt4_kg", "mt5_kg"}
    # A cylinder sets no limit only where the load has no moment about its joint: rare on
    # a grid, so made here. Its limit is then null in the table, the others not.
    engine = Engine(machine, arm_pose(machine, stroke_grid(machine, 3)))
    block = engine.evaluate([30.0])
    cols = block_columns(engine, block)
    for k, name in enumerate(("mt3_kg", "mt4_kg", "mt5_kg")):
        cols[name] = cols[name].copy()
        cols[name][0, k] = math.inf
    table = columns_table(cols)
    for k, name in enumerate(("mt3_kg", "mt4_kg", "mt5_kg")):
        assert table[name].is_null().to_pylist() == [j == k for j in range(engine.size)]
