"""Arrow arrays from numpy buffers (railspectrum._arrow) equal pa.array's, nulls included,
and a run without figures no longer imports pandas through pyarrow's pandas check."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railspectrum._arrow import (
    bool_array,
    dictionary_array,
    float64_array,
    float64_values,
    int8_array,
    int64_array,
    string_array,
)

SRC = Path(__file__).resolve().parents[1] / "src"

floats = st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                            st.sampled_from([0.0, -0.0, np.nan])), max_size=70)


def _same(got: pa.Array, want: pa.Array) -> None:
    assert got.type == want.type and len(got) == len(want)
    assert got.null_count == want.null_count
    assert got.is_null().equals(want.is_null())
    if pa.types.is_floating(got.type):
        # NaN is a value here (not null): compare the raw values, bit for bit.
        a = np.asarray(got.to_numpy(zero_copy_only=False))
        b = np.asarray(want.to_numpy(zero_copy_only=False))
        assert a.tobytes() == b.tobytes()
    else:
        assert got.equals(want)
    got.validate(full=True)


@settings(max_examples=60, deadline=None)
@given(floats, st.data())
def test_float64_and_bool_arrays_equal_pa_array(values: list[float], data: st.DataObject
                                                ) -> None:
    a = np.array(values, dtype=float)
    valid = np.array(data.draw(st.lists(st.booleans(), min_size=a.size, max_size=a.size)),
                     dtype=bool)
    _same(float64_array(a), pa.array(a, type=pa.float64()))
    _same(float64_array(a, valid=valid), pa.array(a, mask=~valid, type=pa.float64()))
    _same(float64_array(a, valid=np.isfinite(a)),
          pa.array(a, mask=~np.isfinite(a), type=pa.float64()))
    _same(bool_array(a > 0), pa.array(a > 0, type=pa.bool_()))
    _same(bool_array(a > 0, valid=valid), pa.array(a > 0, mask=~valid, type=pa.bool_()))
    # Sliced (not starting on a byte) and read back.
    if a.size > 3:
        _same(bool_array(a[3:] > 0, valid=valid[3:]),
              pa.array(a[3:] > 0, mask=~valid[3:], type=pa.bool_()))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.none(), st.text(max_size=6)), max_size=40))
def test_string_array_equals_pa_array(values: list[str | None]) -> None:
    _same(string_array(values), pa.array(values, type=pa.string()))


def test_dictionary_and_int8_arrays_equal_pa_array() -> None:
    codes = np.array([0, 2, 1, 1, 0, 2], dtype=np.int8)
    names = string_array(["stability", "C3", "C4"])
    want = pa.DictionaryArray.from_arrays(pa.array(codes, type=pa.int8()),
                                          pa.array(["stability", "C3", "C4"]))
    assert dictionary_array(codes, names).equals(want)
    _same(int8_array(codes, valid=codes > 0),
          pa.array(codes, mask=codes == 0, type=pa.int8()))
    with pytest.raises(ValueError, match="validity of 2 values for an array of 6"):
        float64_array(codes, valid=[True, False])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-(2**53), 2**53), max_size=40), st.data())
def test_int64_array_equals_pa_array(values: list[int], data: st.DataObject) -> None:
    valid = np.array(data.draw(st.lists(st.booleans(), min_size=len(values),
                                        max_size=len(values))), dtype=bool)
    want = pa.array(values, type=pa.int64())
    _same(int64_array(values), want)
    # Whole floats (the sweep's counts) as the safe cast of a float64 array gives them.
    _same(int64_array(np.array(values, dtype=float)), want)
    _same(int64_array(values, valid=valid), pa.array(values, mask=~valid, type=pa.int64()))


@pytest.mark.parametrize("values", [[1.0, 2.5], [1.0, np.nan], [1e19]])
def test_int64_array_refuses_what_is_not_a_whole_number(values: list[float]) -> None:
    with pytest.raises(ValueError) as refused:
        int64_array(values)
    assert str(refused.value) == "int64_array of values that are not whole numbers"


def _imported_by_a_run(out: Path, options: list[str], packages: tuple[str, ...]) -> list[str]:
    """The modules of ``packages`` (a name, or its first part) in ``sys.modules`` after
    ``railspectrum run --quiet --out OUT OPTIONS`` in a fresh process."""
    code = ("import sys, railspectrum.cli.group\n"
            "from railspectrum import cli\n"
            f"assert cli.main(['run', '--quiet', '--out', {str(out)!r}, *{options!r}]) == 0\n"
            f"print('\\n'.join(sorted(m for m in sys.modules if m in {packages!r} "
            f"or m.split('.')[0] in {packages!r})))\n")
    env = dict(os.environ, PYTHONPATH=str(SRC))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, check=True)
    return done.stdout.split()


def test_a_run_without_figures_imports_neither_pyarrow_compute_nor_numpy_ma(
        tmp_path: Path) -> None:
    """``pyarrow.compute`` (a cast imports it: 0.07 s) and ``numpy.ma`` (``np.unique``:
    0.04 s) are not needed by a run without figures (issue 11)."""
    assert _imported_by_a_run(tmp_path / "o", ["--no-figures"],
                              ("pyarrow.compute", "numpy.ma")) == []


@pytest.mark.skipif(importlib.util.find_spec("pandas") is None, reason="pandas not installed")
def test_a_run_without_figures_does_not_import_pandas(tmp_path: Path) -> None:
    assert _imported_by_a_run(tmp_path / "o", ["--no-figures"], ("pandas",)) == []


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("pandas") is None, reason="pandas not installed")
def test_a_run_with_its_pictures_does_not_import_pandas(tmp_path: Path) -> None:
    """The figures and the explorer read the spectrum with float64_values: to_numpy of an
    Arrow column imports pandas where it is installed (0.3–0.9 s before the figure workers
    start, issue 11)."""
    assert _imported_by_a_run(tmp_path / "o", [], ("pandas",)) == []


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.one_of(st.none(), st.floats(allow_nan=True)), max_size=12),
                min_size=1, max_size=4),
       st.sampled_from([pa.float64(), pa.int64(), pa.int32(), pa.int8()]),
       st.integers(0, 3), st.integers(0, 3))
def test_float64_values_equals_to_numpy(chunks: list[list[float | None]], type_: pa.DataType,
                                        start: int, stop: int) -> None:
    """float64_values reads chunked and sliced columns with nulls as to_numpy does (floats;
    whole numbers for the integer types; NaN where null)."""
    if pa.types.is_integer(type_):
        chunks = [[None if v is None or not np.isfinite(v) else int(v) % 100 for v in c]
                  for c in chunks]
    column = pa.chunked_array([pa.array(c, type=type_) for c in chunks], type=type_)
    column = column.slice(start, max(0, len(column) - start - stop))
    want = np.asarray(column.to_numpy(), dtype=float)
    for got in (float64_values(column), float64_values(column.combine_chunks())):
        assert got.dtype == np.float64
        assert got.tobytes() == want.tobytes() or np.array_equal(got, want, equal_nan=True)




def test_valid_and_int64_values_read_the_buffers() -> None:
    """valid_values and int64_values: what pyarrow's is_valid/to_numpy give, of sliced
    and chunked columns too, without its pandas check."""
    import pyarrow as pa

    from railspectrum._arrow import int64_values, valid_values

    values = pa.chunked_array([pa.array([1.5, None, 3.0, None, 5.0]).slice(1),
                               pa.array([None, 7.0])])
    assert valid_values(values).tolist() == values.is_valid().to_pylist()
    ids = pa.chunked_array([pa.array([4, 5, 6], pa.int64()).slice(1), pa.array([9], pa.int64())])
    assert int64_values(ids).tolist() == [5, 6, 9]
    with pytest.raises(ValueError):
        int64_values(pa.array([1, None], pa.int64()))
