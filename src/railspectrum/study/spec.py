"""The study file: which machine, which sweep, which design, which variables.

```toml
machine = "default-22t"                 # built-in name or path; relative to the study file
[sweep]                                 # as on the command line (railspectrum run)
slew = "0:90:2"
positions = 4913
support = "no-tension"
# payload = 1200                        # kg on the tool (the condition payload_kg)
[design]
kind = "grid"                           # "grid" (full factorial), "lhs", "table"
# samples = 200; seed = 1               # for lhs; ranges then as [low, high]
# table = "variants.csv"                # for table: one column per variable
[variables]                             # a machine-file key by its dotted path, or a condition
"platform.mass_kg" = [7000, 7800, 8600]
"cylinders[1].bore_mm" = [90, 100, 110]
"payload_kg" = [0, 1000]
```

:func:`load_study` reads and checks one, through the pipeline of the machine file and the
tool catalogue (:mod:`railspectrum.inputfile`): a bounded read of the TOML
(:func:`railspectrum.machine.toml_tables`), the tables validated by pydantic models
(:class:`StudyFile`: :class:`SweepTable`, and the design by its kind, :class:`GridDesign`,
:class:`LhsDesign`, :class:`TableDesign`; :func:`validate_study_file`), each pydantic
error worded as ``(key, reason)`` (the study file's own words, else
:func:`railspectrum.inputfile.describe`), then the variables against the machine. Every
problem is a ``FILE: KEY: REASON`` line (:class:`railspectrum.errors.MachineFileError`),
all of a file's problems together. Only the study file is checked here: whether a
variant's machine is possible is found for each variant when it is computed (an
impossible one is recorded with its reason).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from railspectrum.errors import MachineFileError
from railspectrum.inputfile import (
    describe,
    nested_too_deep,
    problems_error,
    read_regular_file,
    short,
)
from railspectrum.machine import (
    MAX_MASS_KG,
    MAX_NESTING,
    Machine,
    load_machine,
    toml_tables,
)
from railspectrum.memory import DEFAULT_MEMORY_FRACTION, format_bytes, physical_memory_bytes
from railspectrum.study.design import MAX_VARIANTS, Range, grid_design, lhs_design, read_table
from railspectrum.study.variables import KeyProblem, Variable, quote_key, resolve_variable
from railspectrum.support import DEFAULT_SUPPORT_MODEL, SUPPORT_MODELS
from railspectrum.sweep import (
    DEFAULT_POSITIONS,
    FULL_CIRCLE_SLEWS,
    SweepSettings,
    parse_slew,
    per_cylinder,
    sweep_memory_bytes,
)

__all__ = ["DESIGN_KINDS", "GridDesign", "LhsDesign", "Study", "StudyFile", "SweepTable",
           "TableDesign", "load_study", "validate_study_file"]

#: The kinds of design.
DESIGN_KINDS = ("grid", "lhs", "table")

#: ``[sweep] slew`` left out: each variant sweeps the slew angles that cover the circle
#: for its machine, track and duty (:func:`railspectrum.symmetry.default_slew_deg`).
DEFAULT_SLEW_TEXT = "the circle each variant needs (0:90:2 where symmetric)"
_SWEEP_KEYS = ("slew", "positions", "support", "payload")
_DESIGN_KEYS = {"grid": ("kind",), "lhs": ("kind", "samples", "seed"),
                "table": ("kind", "table")}
_SWEEP_CONDITIONS = {"payload": "payload_kg", "support": "support"}
#: The largest study file read, bytes.
MAX_STUDY_BYTES = 1 << 20
#: The largest design.table read, bytes (a million variants of a few variables).
MAX_TABLE_BYTES = 32 << 20


@dataclass(frozen=True)
class Study:
    """A study read from its file.

    Attributes
    ----------
    label
        How messages name the study file (the path as given).
    sha256
        sha256 of the study file's bytes.
    text
        The study file's text.
    machine
        The machine every variant starts from.
    settings
        The sweep every variant runs (before the conditions among the variables).
    slew_text, positions
        The sweep as written (slew range text, positions asked for).
    kind
        ``"grid"``, ``"lhs"`` or ``"table"``.
    samples, seed
        Of a Latin hypercube (else ``None``).
    table
        The table file of a table design (else ``None``), and its sha256.
    variables
        The variables, in the order of the file (columns of a table design).
    columns
        The design: one column of values per variable, one entry per variant.
    levels
        The levels of each variable of a grid design (else ``None``).
    """

    label: str
    sha256: str
    text: str
    machine: Machine
    settings: SweepSettings
    slew_text: str
    positions: int
    kind: str
    samples: int | None
    seed: int | None
    table: Path | None
    table_sha256: str | None
    variables: tuple[Variable, ...]
    columns: tuple[NDArray[Any], ...]
    levels: tuple[tuple[Any, ...], ...] | None

    @property
    def size(self) -> int:
        """Number of variants N."""
        return int(self.columns[0].size) if self.columns else 0

    def values(self, variant: int) -> tuple[Any, ...]:
        """The values of variant ``variant`` (0…N−1), one per variable, as Python scalars."""
        return tuple(col[variant].item() if isinstance(col[variant], np.generic)
                     else col[variant] for col in self.columns)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _reason(key: str, reason: str, last: bool = False) -> PydanticCustomError:
    """A problem found by a validator of the study file, worded here: ``KEY: REASON``
    (``last``: listed after the other problems of its table)."""
    return PydanticCustomError("study", "{reason}", {"key": key, "reason": reason,
                                                     "last": last})


def _slew_angles(value: Any) -> tuple[str, tuple[float, ...]]:
    """``[sweep] slew`` as written and its angles, deg (:func:`railspectrum.sweep.parse_slew`)."""
    text = str(value) if _is_number(value) else value
    if not isinstance(text, str):
        raise _reason("sweep.slew", f"must be START:STOP:STEP or one ANGLE, in degrees, got "
                                    f"{value!r}")
    try:
        return text, tuple(float(a) for a in parse_slew(text))
    except ValueError as exc:
        raise _reason("sweep.slew", str(exc)) from None


class SweepTable(BaseModel):
    """``[sweep]`` of a study file: the sweep every variant runs, as on the command line."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    slew: Annotated[tuple[str, tuple[float, ...]], BeforeValidator(_slew_angles)] | None = None
    """The slew angles as written (``START:STOP:STEP`` or one angle) and their values, deg;
    ``None``: the circle each variant needs (:data:`DEFAULT_SLEW_TEXT`)."""
    support: Literal[SUPPORT_MODELS] = DEFAULT_SUPPORT_MODEL  # type: ignore[valid-type]
    """The support model."""
    positions: Annotated[int, Field(ge=1, validate_default=True)] = DEFAULT_POSITIONS
    """Grid positions asked for (rounded up to a cube, :func:`railspectrum.sweep.per_cylinder`)."""
    payload: Annotated[float, Field(ge=0, le=MAX_MASS_KG, allow_inf_nan=False)] | None = None
    """Kg on the tool (the condition ``payload_kg``)."""

    @field_validator("positions")
    @classmethod
    def _fits_in_memory(cls, positions: int, info: ValidationInfo) -> int:
        """A variant's sweep needs at most half of this computer's memory (checked where the
        slew angles and the support are valid: they are validated before)."""
        if "slew" not in info.data or "support" not in info.data:
            return positions
        slew = info.data["slew"]
        n = per_cylinder(positions)
        count = (len(slew[1]) if slew is not None else 0) or FULL_CIRCLE_SLEWS
        needed = sweep_memory_bytes(count, n)
        total = physical_memory_bytes()
        if total is not None and needed > total * DEFAULT_MEMORY_FRACTION:
            raise _reason("sweep.positions", (
                f"a variant's sweep ({count:,} slew angle{'s' if count > 1 else ''} × "
                f"{n ** 3:,} grid positions) needs about {format_bytes(needed)} of memory, "
                f"more than half of the {format_bytes(total)} this computer has: give fewer "
                f"positions or slew angles"), last=True)
        return positions

    @property
    def slew_text(self) -> str:
        """The slew angles as written (:data:`DEFAULT_SLEW_TEXT` where left out)."""
        return DEFAULT_SLEW_TEXT if self.slew is None else self.slew[0]

    def settings(self) -> SweepSettings:
        """The sweep as :func:`railspectrum.sweep.run_sweep` takes it."""
        return SweepSettings((self.slew[1] or None) if self.slew is not None else None,
                             per_cylinder(self.positions), self.support, self.payload)


class GridDesign(BaseModel):
    """``[design]`` of a full-factorial study: every combination of the variables' levels."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    kind: Literal["grid"]


class LhsDesign(BaseModel):
    """``[design]`` of a Latin hypercube: ``samples`` variants drawn with ``seed``."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    kind: Literal["lhs"]
    samples: Annotated[int, Field(ge=1, le=MAX_VARIANTS)]
    """The number of variants."""
    seed: Annotated[int, Field(ge=0)] = 0
    """The seed of the draw."""


class TableDesign(BaseModel):
    """``[design]`` of variants read from a CSV file (one column per variable)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    kind: Literal["table"]
    table: Annotated[str, Field(min_length=1)]
    """The CSV file, relative to the study file."""
    _path: Path = PrivateAttr()
    _data: bytes = PrivateAttr()

    @model_validator(mode="after")
    def _read(self, info: ValidationInfo) -> TableDesign:
        table = Path((info.context or {}).get("base", ".")) / self.table
        if not os.path.lexists(table):
            raise _reason("design.table", f"no such file: {table}")
        try:
            self._data = read_regular_file(table, str(table), "a table (CSV) file",
                                           MAX_TABLE_BYTES,
                                           "32 MiB; a million variants of a few variables")
        except MachineFileError as exc:
            raise _reason("design.table", f"{table}: {exc.problems[0][1]}") from None
        self._path = table
        return self

    @property
    def path(self) -> Path:
        """The CSV file (relative to the study file's folder)."""
        return self._path

    @property
    def data(self) -> bytes:
        """The CSV file's bytes, as read."""
        return self._data


class StudyFile(BaseModel):
    """A study file's tables, validated (what :func:`load_study` reads before the machine)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    machine: Annotated[str, Field(min_length=1)] | None = None
    """A built-in machine's name, or a machine file (relative to the study file)."""
    sweep: SweepTable = SweepTable()
    """The sweep every variant runs."""
    design: Annotated[GridDesign | LhsDesign | TableDesign, Field(discriminator="kind")]
    """How the variants are chosen."""
    variables: dict[str, Any] = {}
    """The variables, by key, with their levels (grid) or ranges (lhs), as written (checked
    against the machine by :func:`load_study`)."""


def _variables_fit_the_design(raw: dict[str, Any]) -> tuple[str, str] | None:
    """``[variables]`` as the design's kind needs it (whatever else is wrong with the design):
    at least one variable for a grid or a Latin hypercube, none beside a table."""
    design, variables = raw.get("design"), raw.get("variables", {})
    kind = design.get("kind") if isinstance(design, dict) else None
    if not isinstance(variables, dict) or not isinstance(kind, str):
        return None  # said as a problem of their own
    if kind in ("grid", "lhs") and not variables:
        return "variables", (f"a \"{kind}\" design needs at least one variable ([variables] "
                             f"with \"key\" = [values])")
    if kind == "table" and variables:
        return "variables", ("a \"table\" design takes its variables from the columns of "
                             "design.table; leave [variables] out")
    return None


#: The sections of a study file in the order its problems are listed (a key outside them
#: first: an unknown key of the file).
_SECTIONS = ("machine", "sweep", "design", "variables")


def _study_problem(err: Any) -> tuple[tuple[int, int], str, str]:
    """One pydantic error of a study file: its place in the list (section, unknown keys
    first), its key and its reason, in the words of :func:`railspectrum.inputfile.describe`
    where the study file has none of its own."""
    kind = err["type"]
    loc = tuple(err["loc"])
    value = err.get("input")
    section = loc[0] if loc and loc[0] in _SECTIONS else ""
    design_kind = ""
    if section == "design" and len(loc) > 1:
        design_kind = str(loc[1])
        loc = (loc[0], *loc[2:])  # ("design", "lhs", "samples"): the union's tag dropped
    field = str(loc[1]) if len(loc) > 1 else ""
    # In the order of the file's sections, then: unknown keys, the keys in their order, the
    # checks of a table as a whole.
    order = _SWEEP_KEYS if section == "sweep" else _DESIGN_KEYS["lhs"] + ("table",)
    rank = (_SECTIONS.index(section) + 1 if section else 0,
            0 if kind == "extra_forbidden" else
            len(order) + 1 if kind == "study" and err["ctx"]["last"] else
            order.index(field) + 1 if field in order else len(order))
    if kind == "study":
        return rank, err["ctx"]["key"], err["ctx"]["reason"]
    if kind == "extra_forbidden":
        return rank, *_unknown_key(loc, design_kind)
    if kind == "union_tag_not_found":
        return rank, "design.kind", "required key is missing (\"grid\", \"lhs\" or \"table\")"
    if kind in ("union_tag_invalid", "union_tag_invalid_type") or loc == ("design", "kind"):
        tag = value.get("kind") if isinstance(value, dict) else value
        return rank, "design.kind", (f"must be \"grid\" (full factorial), \"lhs\" (Latin "
                                     f"hypercube) or \"table\", got {tag!r}")
    if len(loc) == 1 and section in ("sweep", "design", "variables"):
        if kind == "missing":
            return rank, "design", (f"required table is missing ([design] with kind = "
                                    f"{', '.join(repr(k) for k in DESIGN_KINDS)})")
        return rank, section, f"must be a table ([{section}]), got {value!r}"
    reason = {
        ("machine", ""): f"must be a built-in machine's name or a path, got {value!r}",
        ("sweep", "positions"): f"must be a whole number ≥ 1, got {value!r}",
        ("sweep", "support"): f"must be one of {', '.join(SUPPORT_MODELS)}, got {value!r}",
        ("sweep", "payload"): f"must be a finite number ≥ 0 kg, got {value!r}",
        ("design", "samples"): (
            "required for kind = \"lhs\" (the number of variants)" if kind == "missing" else
            f"must be a whole number from 1 to {MAX_VARIANTS}, got {value!r}"),
        ("design", "seed"): f"must be a whole number ≥ 0, got {value!r}",
        ("design", "table"): (
            "required for kind = \"table\" (a CSV file with one column per variable)"
            if kind == "missing" else f"must be the name of a CSV file, got {value!r}"),
    }.get((section, field))
    if (section, field) == ("sweep", "payload") and kind == "less_than_equal":
        reason = f"must be at most {MAX_MASS_KG:,.0f} kg, got {value:g}"
    if reason is None:
        key, reason = describe(err)
        return rank, key, reason
    return rank, ".".join(str(part) for part in loc), reason


def _unknown_key(loc: tuple[Any, ...], design_kind: str) -> tuple[str, str]:
    """A key the study file does not have, and what the table it stands in has."""
    if len(loc) == 1:
        return (short(quote_key(str(loc[0])), 80),
                "unknown key (a study file has machine, [sweep], [design] and [variables])")
    key = str(loc[-1])
    if loc[0] == "sweep":
        return (f"sweep.{short(quote_key(key), 80)}",
                f"unknown key ([sweep] has {', '.join(_SWEEP_KEYS)})")
    if key in ("samples", "seed", "table"):
        needs = "table" if key == "table" else "lhs"
        return f"design.{key}", f"only for kind = \"{needs}\", not \"{design_kind}\""
    return (f"design.{quote_key(key)}", f"unknown key (a \"{design_kind}\" design has "
                                        f"{', '.join(_DESIGN_KEYS[design_kind])})")


def _read_toml(path: Path, label: str) -> tuple[bytes, dict[str, Any]]:
    """The bytes and tables of a study file, read as a machine file is: a regular file of
    at most :data:`MAX_STUDY_BYTES`, UTF-8 (a byte-order mark allowed), no key of more than
    ``MAX_KEY_PARTS`` dotted parts, nothing nested deeper than ``MAX_NESTING``."""
    data = read_regular_file(path, label, "a study file", MAX_STUDY_BYTES,
                             "1 MiB; a study of a thousand variables has a few kB")
    raw = toml_tables(data, label, "a study file")
    key = nested_too_deep(raw, MAX_NESTING)
    if key is not None:
        raise MachineFileError(label, ((key, f"nested too deeply (a study file nests tables "
                                             f"and lists at most {MAX_NESTING} deep)"),))
    return data, raw


def validate_study_file(raw: Any, label: str, base: Path) -> StudyFile:
    """Validate the tables of a study file (its machine is not read yet).

    Parameters
    ----------
    raw
        The tables, as its TOML gives them.
    label
        How messages name the file.
    base
        The study file's folder (``design.table`` is relative to it).

    Raises
    ------
    MachineFileError
        With every problem, each ``FILE: KEY: REASON`` (at most
        :data:`railspectrum.inputfile.MAX_PROBLEMS` of them).
    """
    found: list[tuple[tuple[int, int], str, str]] = []
    try:
        read = StudyFile.model_validate(raw, context={"base": base})
    except ValidationError as exc:
        found = [_study_problem(e) for e in exc.errors()]
    fit = _variables_fit_the_design(raw)
    if fit is not None:
        found.append(((len(_SECTIONS), 0), *fit))
    if found:
        found.sort(key=lambda p: p[0])
        raise problems_error(label, [(key, reason) for _, key, reason in found])
    return read


def _machine_ref(name: str | None, base: Path) -> str | Path | None:
    """The study's machine: a built-in name as it is, a file relative to the study file."""
    if name is None:
        return None
    candidate = base / name
    if candidate.exists() or "/" in name or name.endswith(".toml"):
        return candidate
    return name


def _grid_levels(var: Variable, values: Any, key: str,
                 problems: list[tuple[str, str]]) -> tuple[Any, ...] | None:
    if not isinstance(values, list) or not values:
        problems.append((key, f"must be a list of the values to try, got {values!r}"))
        return None
    out: list[Any] = []
    for v in values:
        value, reason = var.check_value(v)
        if reason:
            problems.append((key, reason))
            return None
        if value in out:
            problems.append((key, f"the value {v!r} appears twice"))
            return None
        out.append(value)
    return tuple(out)


def _lhs_range(var: Variable, values: Any, key: str,
               problems: list[tuple[str, str]]) -> Range | None:
    if var.kind == "text":
        if not isinstance(values, list) or not values:
            problems.append((key, f"must be a list of the names to sample from, got "
                             f"{values!r}"))
            return None
        for v in values:
            _, reason = var.check_value(v)
            if reason:
                problems.append((key, reason))
                return None
        return Range(choices=tuple(values))
    if not isinstance(values, list) or len(values) != 2 or not all(map(_is_number, values)):
        problems.append((key, f"must be a range [low, high] for a Latin hypercube, got "
                         f"{values!r}"))
        return None
    checked = []
    for v in values:
        value, reason = var.check_value(v)
        if reason:
            problems.append((key, reason))
            return None
        checked.append(value)
    low, high = checked
    if not low < high:
        problems.append((key, f"the range [{low:g}, {high:g}] must have low < high"))
        return None
    return Range(float(low), float(high))


def load_study(path: str | Path) -> Study:
    """Read and check a study file.

    Parameters
    ----------
    path
        The study file (TOML). Its ``machine`` and ``design.table`` are relative to its
        folder.

    Returns
    -------
    Study
        With the design expanded: one column of values per variable.

    Raises
    ------
    MachineFileError
        With every problem of the study file (``FILE: KEY: REASON``), or those of its
        machine file or table file.
    """
    label = str(path)
    study_path = Path(path)
    data, raw = _read_toml(study_path, label)
    base = study_path.parent
    read = validate_study_file(raw, label, base)
    machine = load_machine(_machine_ref(read.machine, base))
    design = read.design
    kind = design.kind
    samples = design.samples if isinstance(design, LhsDesign) else None
    seed = design.seed if isinstance(design, LhsDesign) else None
    table = design.path if isinstance(design, TableDesign) else None
    problems: list[tuple[str, str]] = []

    def resolve(key: str) -> Variable:
        var = resolve_variable(machine, key)
        for option, condition in _SWEEP_CONDITIONS.items():
            if key == condition and option in read.sweep.model_fields_set:
                raise KeyProblem(f"also given as sweep.{option}: give it in one place")
        return var

    variables: list[Variable] = []
    columns: list[NDArray[Any]] = []
    levels: list[tuple[Any, ...]] | None = None
    if isinstance(design, TableDesign):
        variables, columns = read_table(design.path, str(design.path), resolve, design.data)
    else:
        specs: list[Any] = []
        for key, values in read.variables.items():
            name = f"variables.{short(quote_key(key), 80)}"
            try:
                var = resolve(key)
            except KeyProblem as exc:
                problems.append((name, str(exc)))
                continue
            spec = _grid_levels(var, values, name, problems) if kind == "grid" else \
                _lhs_range(var, values, name, problems)
            if spec is not None:
                variables.append(var)
                specs.append(spec)
        if not problems and kind == "grid":
            count = int(np.prod([len(s) for s in specs], dtype=np.float64))
            if count > MAX_VARIANTS:
                problems.append(("variables", f"the grid has {count} variants; at most "
                                 f"{MAX_VARIANTS}"))
        if problems:
            raise problems_error(label, problems)
        if kind == "grid":
            levels = specs
            columns = grid_design(variables, specs)
        else:
            assert samples is not None and seed is not None
            columns = lhs_design(variables, specs, samples, seed)
    return Study(
        label=label,
        sha256=hashlib.sha256(data).hexdigest(),
        text=data.decode("utf-8-sig"),
        machine=machine,
        settings=read.sweep.settings(),
        slew_text=read.sweep.slew_text,
        positions=read.sweep.positions,
        kind=kind,
        samples=samples,
        seed=seed,
        table=table,
        table_sha256=hashlib.sha256(design.data).hexdigest()
        if isinstance(design, TableDesign) else None,
        variables=tuple(variables),
        columns=tuple(columns),
        levels=None if levels is None else tuple(levels),
    )
