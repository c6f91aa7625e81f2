"""Arrow arrays built from numpy buffers, and read back into numpy, without pyarrow's
pandas check.

``pa.array(...)`` asks pyarrow's pandas shim whether its argument is a pandas object,
which imports pandas where it is installed (the ``[study]`` extra): about 0.3 s of every
process that builds a table. These helpers build the same arrays with
``pa.Array.from_buffers`` from numpy buffers (values, and a validity bitmap packed
little-endian, as Arrow lays it out), which never touches the shim. Same content as
``pa.array(values, mask=~valid, type=...)``: equal arrays, equal null masks. The other way,
``to_numpy`` (and ``np.asarray``) of an Arrow array go through the same shim, so
:func:`float64_values` reads a numeric column from its buffers.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import ArrayLike, NDArray

__all__ = ["bool_array", "dictionary_array", "float64_array", "float64_values", "int8_array",
           "int64_array", "int64_values", "string_array", "valid_values"]


def _validity(valid: ArrayLike | None, n: int) -> tuple[pa.Buffer | None, int]:
    """The validity bitmap (``None``: no nulls) and the null count."""
    if valid is None:
        return None, 0
    ok = np.ravel(np.asarray(valid, dtype=bool))
    if ok.size != n:
        raise ValueError(f"validity of {ok.size} values for an array of {n}")
    nulls = n - int(np.count_nonzero(ok))
    if nulls == 0:
        return None, 0
    return pa.py_buffer(np.packbits(ok, bitorder="little")), nulls


def _numeric(values: ArrayLike, dtype: type[np.generic], type_: pa.DataType,
             valid: ArrayLike | None) -> pa.Array:
    data = np.ascontiguousarray(np.ravel(np.asarray(values, dtype=dtype)))
    bitmap, nulls = _validity(valid, data.size)
    return pa.Array.from_buffers(type_, data.size, [bitmap, pa.py_buffer(data)],
                                 null_count=nulls)


def float64_array(values: ArrayLike, valid: ArrayLike | None = None) -> pa.Array:
    """A ``float64`` array of ``values`` (flattened), null where ``valid`` is False.

    NaN stays a value where it is valid (as ``pa.array`` of a numpy array does).
    """
    return _numeric(values, np.float64, pa.float64(), valid)


def int8_array(values: ArrayLike, valid: ArrayLike | None = None) -> pa.Array:
    """An ``int8`` array of ``values`` (flattened), null where ``valid`` is False."""
    return _numeric(values, np.int8, pa.int8(), valid)


def int64_array(values: ArrayLike, valid: ArrayLike | None = None) -> pa.Array:
    """An ``int64`` array of ``values`` (flattened), null where ``valid`` is False.

    ``values`` must be whole numbers (counts): a float with a fraction, not finite or out
    of the int64 range is refused, as pyarrow's safe cast refuses it, rather than
    truncated.
    """
    given = np.ravel(np.asarray(values))
    if given.dtype.kind == "f":
        if not bool(np.all(np.isfinite(given) & (given == np.trunc(given))
                           & (np.abs(given) < 2.0**63))):
            raise ValueError("int64_array of values that are not whole numbers")
    return _numeric(given, np.int64, pa.int64(), valid)


def bool_array(values: ArrayLike, valid: ArrayLike | None = None) -> pa.Array:
    """A ``bool`` array of ``values`` (flattened, bit-packed), null where ``valid`` is
    False."""
    bits = np.ravel(np.asarray(values, dtype=bool))
    bitmap, nulls = _validity(valid, bits.size)
    return pa.Array.from_buffers(pa.bool_(), bits.size,
                                 [bitmap, pa.py_buffer(np.packbits(bits, bitorder="little"))],
                                 null_count=nulls)


def string_array(values: Sequence[str | None]) -> pa.Array:
    """A ``string`` array (UTF-8, 32-bit offsets) of ``values``, null where ``None``."""
    encoded = [b"" if v is None else v.encode("utf-8") for v in values]
    lengths = np.fromiter((len(b) for b in encoded), dtype=np.int64, count=len(encoded))
    offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offsets[1:])
    if offsets[-1] > np.iinfo(np.int32).max:
        raise ValueError("more than 2 GiB of text in one string array")
    valid = None if all(v is not None for v in values) else [v is not None for v in values]
    bitmap, nulls = _validity(valid, len(encoded))
    return pa.Array.from_buffers(pa.string(), len(encoded),
                                 [bitmap, pa.py_buffer(offsets.astype(np.int32)),
                                  pa.py_buffer(b"".join(encoded))], null_count=nulls)


def dictionary_array(indices: NDArray[Any], dictionary: pa.Array) -> pa.DictionaryArray:
    """A dictionary array of ``int8`` ``indices`` (flattened) into ``dictionary``."""
    return pa.DictionaryArray.from_arrays(int8_array(indices), dictionary)


_NUMERIC = {pa.float64(): np.float64, pa.int64(): np.int64, pa.int32(): np.int32,
            pa.int8(): np.int8}


def float64_values(column: pa.Array | pa.ChunkedArray) -> NDArray[np.float64]:
    """The values of a numeric column as a new ``float64`` numpy array, NaN where null.

    What ``np.asarray(column.to_numpy(zero_copy_only=False), dtype=float)`` gives for a
    ``float64``, ``int64``, ``int32`` or ``int8`` column (chunked or not), read from the
    chunks' buffers. Other types go through ``to_numpy``.
    """
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    if column.type not in _NUMERIC:
        return np.asarray(column.to_numpy(zero_copy_only=False), dtype=float)
    dtype = _NUMERIC[column.type]
    out = np.empty(len(column), dtype=np.float64)
    at = 0
    for chunk in chunks:
        n = len(chunk)
        validity, data = chunk.buffers()
        if n:
            assert data is not None
            out[at:at + n] = np.frombuffer(data, dtype=dtype, count=n, offset=chunk.offset
                                           * np.dtype(dtype).itemsize)
            if chunk.null_count:
                assert validity is not None
                bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8),
                                     bitorder="little")[chunk.offset:chunk.offset + n]
                out[at:at + n][bits == 0] = np.nan
        at += n
    return out


def _chunks(column: pa.Array | pa.ChunkedArray) -> list[pa.Array]:
    return list(column.chunks) if isinstance(column, pa.ChunkedArray) else [column]


def valid_values(column: pa.Array | pa.ChunkedArray) -> NDArray[np.bool_]:
    """Where a column holds a value (not null), as a numpy ``bool`` array: what
    ``column.is_valid().to_numpy(zero_copy_only=False)`` gives, read from its validity
    bitmaps."""
    out = np.ones(len(column), dtype=bool)
    at = 0
    for chunk in _chunks(column):
        n = len(chunk)
        if n and chunk.null_count:
            validity = chunk.buffers()[0]
            assert validity is not None
            bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8),
                                 bitorder="little")[chunk.offset:chunk.offset + n]
            out[at:at + n] = bits.astype(bool)
        at += n
    return out


def int64_values(column: pa.Array | pa.ChunkedArray) -> NDArray[np.int64]:
    """The values of an ``int64`` column without nulls as a new numpy array: what
    ``column.to_numpy()`` gives, read from its chunks' buffers.

    Raises
    ------
    ValueError
        If the column is not ``int64`` or holds a null.
    """
    if column.type != pa.int64() or column.null_count:
        raise ValueError("int64_values of a column that is not int64 without nulls")
    out = np.empty(len(column), dtype=np.int64)
    at = 0
    for chunk in _chunks(column):
        n = len(chunk)
        if n:
            data = chunk.buffers()[1]
            assert data is not None
            out[at:at + n] = np.frombuffer(data, dtype=np.int64, count=n,
                                           offset=chunk.offset * 8)
        at += n
    return out
