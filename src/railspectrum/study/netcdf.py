"""``study.nc`` written directly: the netCDF-3 file that xarray's scipy engine writes.

``study.nc`` is the rows of a study as an :class:`xarray.Dataset` (netCDF-3 with 64-bit
offsets, :mod:`railspectrum.study.output`). Writing it through xarray imports xarray,
pandas, dask's arrays and distributed (xarray asks them whether the data is a dask array
and which scheduler runs), and scipy's input-output package, about 0.8 s of every study.
This module writes the same bytes with numpy alone, from the dataset's variables:

1. each variable is encoded as xarray encodes it for netCDF-3: numbers float64 with a
   ``_FillValue`` of NaN, whole numbers as 32-bit integers, text as UTF-8 characters
   along a dimension ``stringN`` (N the longest value's bytes, at least 1) with
   ``_Encoding = "utf-8"``, and the coordinates that are not dimensions named in the
   ``coordinates`` attribute of each variable that spans their dimensions;
2. the file is laid out as scipy's ``netcdf_file`` lays it out (version 2): the
   dimensions in the order the encoded variables first name them, the attributes, then
   the variables sorted by shape, largest first (equal shapes in their order), each
   variable's data after the header at the offset it records, big-endian, padded to four
   bytes.

tests/test_study_fast.py holds the bytes against xarray's for grids, samples and tables,
with text variables, errors and null results.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["NcVariable", "encode_variable", "netcdf3_bytes"]

_NC_DIMENSION, _NC_VARIABLE, _NC_ATTRIBUTE = 10, 11, 12
#: netCDF-3 types by numpy kind: char, int, double.
_NC_TYPE = {"S": 2, "i": 4, "f": 6}
_ABSENT = b"\0" * 8


@dataclass
class NcVariable:
    """One variable of a netCDF-3 file: its dimensions and data (``float64``, ``int32``
    or ``S1`` characters) and its attributes in order."""

    name: str
    dims: tuple[str, ...]
    data: NDArray[Any]
    attrs: dict[str, Any] = field(default_factory=dict)


def encode_variable(name: str, dims: tuple[str, ...], values: NDArray[Any]) -> NcVariable:
    """A dataset variable encoded as xarray encodes it for netCDF-3 (module docstring):
    ``values`` float, integer or text (an ``object`` array of ``str``)."""
    if values.dtype == object:
        encoded = np.array([v.encode("utf-8") for v in values.ravel()]).reshape(values.shape)
        width = max(1, encoded.dtype.itemsize)
        chars = encoded.astype(f"S{width}").view("S1").reshape((*values.shape, width))
        return NcVariable(name, (*dims, f"string{width}"), chars, {"_Encoding": "utf-8"})
    if values.dtype.kind in "iu":
        narrow = values.astype(np.int32)
        if not np.array_equal(narrow, values):
            raise ValueError(f"{name}: values beyond the 32-bit integers of netCDF-3")
        return NcVariable(name, dims, narrow)
    return NcVariable(name, dims, values.astype(np.float64), {"_FillValue": np.float64(np.nan)})


def _int(value: int) -> bytes:
    return struct.pack(">i", value)


def _name(text: str) -> bytes:
    raw = text.encode("latin-1")
    return _int(len(raw)) + raw + b"\0" * (-len(raw) % 4)


def _attribute_values(value: Any) -> bytes:
    if isinstance(value, str):
        raw = value.encode("utf-8")
        return _int(_NC_TYPE["S"]) + _int(len(raw)) + raw + b"\0" * (-len(raw) % 4)
    array = np.atleast_1d(np.asarray(value))
    if array.dtype.kind in "iu":
        array = array.astype(">i4")
        kind = "i"
    else:
        array = array.astype(">f8")
        kind = "f"
    raw = array.tobytes()
    return _int(_NC_TYPE[kind]) + _int(array.size) + raw + b"\0" * (-len(raw) % 4)


def _attributes(attrs: dict[str, Any]) -> bytes:
    if not attrs:
        return _ABSENT
    return _int(_NC_ATTRIBUTE) + _int(len(attrs)) + b"".join(
        _name(k) + _attribute_values(v) for k, v in attrs.items())


def _kind(var: NcVariable) -> str:
    """The variable's netCDF-3 kind: ``S`` characters, ``i`` int32, ``f`` double."""
    kind = var.data.dtype.kind
    return "i" if kind in "iu" else kind


def _data(var: NcVariable) -> bytes:
    kind = _kind(var)
    if kind == "S":
        raw = var.data.tobytes()
        return raw + b"\0" * (-len(raw) % 4)
    big = var.data.astype(">i4" if kind == "i" else ">f8")
    return big.tobytes()


def netcdf3_bytes(attrs: dict[str, Any], variables: list[NcVariable]) -> bytes:
    """The netCDF-3 file (64-bit offsets) of ``variables`` and the global ``attrs``, laid
    out as scipy's ``netcdf_file`` lays it out (module docstring)."""
    dims: dict[str, int] = {}
    for var in variables:
        for name, size in zip(var.dims, var.data.shape, strict=True):
            dims.setdefault(name, int(size))
    order = sorted(range(len(variables)), key=lambda k: variables[k].data.shape,
                   reverse=True)
    ordered = [variables[k] for k in order]
    head = [b"CDF\x02", _int(0)]
    head.append(_int(_NC_DIMENSION) + _int(len(dims)) + b"".join(
        _name(n) + _int(s) for n, s in dims.items()) if dims else _ABSENT)
    head.append(_attributes(attrs))
    names = list(dims)
    blobs = [_data(var) for var in ordered]
    metas = []
    for var in ordered:
        kind = _kind(var)
        nc_type = _NC_TYPE[kind]
        vsize = var.data.size * {"S": 1, "i": 4, "f": 8}[kind]
        vsize += -vsize % 4
        metas.append(_name(var.name) + _int(len(var.dims))
                      + b"".join(_int(names.index(d)) for d in var.dims)
                      + _attributes(var.attrs) + _int(nc_type) + _int(vsize))
    if ordered:
        size = sum(len(h) for h in head) + 8 + sum(len(m) + 8 for m in metas)
        var_list = [_int(_NC_VARIABLE), _int(len(ordered))]
        offset = size
        for meta, blob in zip(metas, blobs, strict=True):
            var_list.append(meta + struct.pack(">q", offset))
            offset += len(blob)
        head.extend(var_list)
    else:
        head.append(_ABSENT)
    return b"".join(head) + b"".join(blobs)
