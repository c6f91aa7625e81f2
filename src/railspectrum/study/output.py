"""The files of a study: ``study.parquet``, ``study.nc`` and ``study.html``.

* ``study.parquet`` — one row per variant, sorted by variant: ``variant``, one column per
  variable (its key text as the name), the headline results
  (:data:`~railspectrum.study.compute.RESULT_COLUMNS`) and ``error``;
* ``study.nc`` — the same as an :class:`xarray.Dataset` (:func:`study_dataset`; netCDF3,
  the bytes of xarray's scipy engine, written without xarray by
  :mod:`railspectrum.study.netcdf`): for a grid design one dimension per variable, its levels as the
  coordinate, each result an array over them; for the other designs one dimension
  ``variant``, the variables as coordinates along it. Text results are text (empty where
  null), numbers float64 with NaN where null;
* ``study.html`` — :mod:`railspectrum.study.report`.

The same rows give the same bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from railspectrum._arrow import float64_values, int64_values
from railspectrum._version import __version__
from railspectrum.study.compute import RESULT_COLUMNS
from railspectrum.study.netcdf import encode_variable, netcdf3_bytes
from railspectrum.study.spec import Study
from railspectrum.study.where import Where

if TYPE_CHECKING:
    from railspectrum.study.report import BackgroundReport

__all__ = ["column_kinds", "study_dataset", "study_nc_bytes", "study_schema", "write_outputs"]


_ARROW = {"float": pa.float64(), "int": pa.int64(), "text": pa.string()}


def column_kinds(study: Study) -> dict[str, str]:
    """The columns of ``study.parquet``: name → ``float``, ``int`` or ``text``."""
    return {"variant": "int", **{v.key: v.kind for v in study.variables}, **RESULT_COLUMNS,
            "error": "text"}


def study_schema(study: Study) -> pa.Schema:
    """The Arrow schema of ``study.parquet`` (and of every part)."""
    return pa.schema([pa.field(name, _ARROW[kind]) for name, kind in column_kinds(study).items()])


def _array(table: pa.Table, name: str, kind: str) -> NDArray[Any]:
    col = table.column(name)
    if kind == "text":
        return np.asarray(["" if v is None else v for v in col.to_pylist()], dtype=object)
    if kind == "int" and col.null_count == 0:
        return int64_values(col)
    return float64_values(col)


_Variables = dict[str, tuple[tuple[str, ...], NDArray[Any]]]


def _dataset_parts(study: Study, table: pa.Table) -> tuple[_Variables, _Variables,
                                                          dict[str, Any]]:
    """The variables of ``study.nc``: (coordinates, data, attributes), each variable as
    (dimensions, values) (see the module)."""
    kinds = column_kinds(study)
    results = [c for c in kinds if c not in {v.key for v in study.variables}]
    s = study.settings
    m = study.machine
    attrs: dict[str, Any] = {
        "title": f"railspectrum study of {m.name}",
        "program": f"railspectrum {__version__}",
        "machine": m.name, "machine_file": m.source_label, "machine_sha256": m.sha256,
        "study_file": study.label, "study_sha256": study.sha256, "design": study.kind,
        "slew_deg": study.slew_text, "positions_asked": study.positions,
        "strokes_per_cylinder": s.per_cylinder, "support_model": s.support,
        "variants": study.size,
    }
    if s.payload_kg is not None:
        attrs["payload_kg"] = s.payload_kg
    coords: _Variables
    data: _Variables
    if study.levels is not None:
        dims = tuple(v.key for v in study.variables)
        shape = tuple(len(lv) for lv in study.levels)
        coords = {
            v.key: ((v.key,), np.asarray(lv, dtype=object if v.kind == "text" else None))
            for v, lv in zip(study.variables, study.levels, strict=True)}
        data = {c: (dims, _array(table, c, kinds[c]).reshape(shape))
                            for c in results}
        return coords, data, attrs
    coords = {"variant": (("variant",), _array(table, "variant", "int"))}
    for v in study.variables:
        coords[v.key] = (("variant",), _array(table, v.key, v.kind))
    data = {c: (("variant",), _array(table, c, kinds[c])) for c in results if c != "variant"}
    return coords, data, attrs


def study_dataset(study: Study, table: pa.Table) -> Any:
    """The rows of ``study.parquet`` as an :class:`xarray.Dataset` (see the module)."""
    import xarray as xr

    coords, data, attrs = _dataset_parts(study, table)
    return xr.Dataset(data, coords=coords, attrs=attrs)


def study_nc_bytes(study: Study, table: pa.Table) -> bytes:
    """``study.nc``: :func:`study_dataset` as xarray's scipy engine writes it, without
    xarray (:mod:`railspectrum.study.netcdf`)."""
    coords, data, attrs = _dataset_parts(study, table)
    dims = {d for dims, _ in coords.values() for d in dims}
    variables = [encode_variable(name, d, values) for name, (d, values) in
                 [*data.items(), *coords.items()]]
    for var in variables:  # the coordinates that are not dimensions, by the variables
        if var.name in dims or var.name in coords:
            continue
        others = sorted(c for c, (d, _) in coords.items() if c not in dims
                        and set(d) <= set(var.dims))
        if others:
            var.attrs = {"coordinates": " ".join(others), **var.attrs}
    return netcdf3_bytes(attrs, variables)


def write_outputs(study: Study, table: pa.Table, wheres: tuple[Where, ...],
                  selected: NDArray[np.bool_], folder: Path, *, report: bool = True,
                  background: BackgroundReport | None = None) -> list[Path]:
    """Write ``study.parquet``, ``study.nc`` and ``study.html`` into ``folder``.

    Parameters
    ----------
    study
        The study.
    table
        Its rows, sorted by variant (:meth:`~railspectrum.study.parts.PartStore.assemble`).
    wheres, selected
        The ``--where`` constraints and the rows that meet them.
    folder
        Where to write (a staging folder).
    report
        Also ``study.html``.
    background
        The page's child process, started before the study computed
        (:class:`~railspectrum.study.report.BackgroundReport`): it draws the page while
        the other files are written. ``None``: the page is made here.

    Returns
    -------
    list of pathlib.Path
    """
    from railspectrum.study.report import study_html

    if report and background is not None:
        background.start(table, selected)
    paths = [folder / "study.parquet", folder / "study.nc"]
    pq.write_table(table, paths[0], compression="zstd")
    paths[1].write_bytes(study_nc_bytes(study, table))
    if report:
        paths.append(folder / "study.html")
        text = background.html() if background is not None else \
            study_html(study, table, wheres, selected)
        paths[2].write_text(text, encoding="utf-8")
    return paths
