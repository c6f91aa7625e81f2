"""Choosing tools: which tools a machine can carry, full, over its whole working space.

The paper's conclusion: the spectra let one select "the sizes of various manipulator tools
that do not compromise the stability of the excavator in the entire working space". A
**tool catalogue** (TOML, :func:`parse_catalogue`) lists tools, each with its own mass, the
offset of its load point below the arm tip and its rated payload (what it lifts when
full):

.. code-block:: toml

    [[tools]]
    name = "sleeper grab"
    mass_kg = 480
    load_offset_mm = 600
    rated_payload_kg = 300

For each tool, :func:`evaluate_tool` sweeps the machine with that tool in place of its
``[tool]`` (mass and load offset; the offset moves the load point, eq. 10 with φ6 = −90°)
carrying its rated payload: exactly :func:`railspectrum.sweep.run_sweep` with
``SweepSettings.payload_kg`` = the rated payload, as ``railspectrum run --payload`` on a
machine file whose ``[tool]`` is that tool. The load at the load point is then the tool's
mass plus the payload, and a position **permits** the tool where

    m_tool + m_payload ≤ m_t

m_t being the allowable total mass at the load point (eq. 25, the duty's rated mass; it
includes the tool, README "Frames, signs and units"). m_t does not depend on the tool's
mass, only (through the load point) on its offset. Every column of :data:`TOOLS_COLUMNS`
comes from that sweep's ``summary.json`` results and spectrum, so ``tools.csv`` agrees
with ``run --payload`` on every column they share.

This is a computing module: it imports the machine and the sweep, nothing of ``io`` or
``render``.
"""

from __future__ import annotations

import hashlib
import math
import os
import stat
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from annotated_types import Len
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from railspectrum.errors import InputError, MachineFileError
from railspectrum.inputfile import (
    describe,
    name_problem,
    name_text_problem,
    problems_error,
    read_at_most,
    readable_number,
    short,
    shown,
)
from railspectrum.machine import (
    MAX_FILE_BYTES,
    MAX_MASS_KG,
    PLAUSIBLE,
    Machine,
    Tool,
    require_machine,
)
from railspectrum.machine.model import NonNegative
from railspectrum.sweep import SweepResult, SweepSettings, run_sweep

__all__ = [
    "EXAMPLE_CATALOGUE",
    "MAX_TOOLS",
    "TOOLS_COLUMNS",
    "VERDICTS",
    "Catalogue",
    "CatalogueTool",
    "ToolResult",
    "evaluate_tool",
    "evaluate_tools",
    "example_catalogue_text",
    "load_catalogue",
    "parse_catalogue",
    "tool_machine",
    "validate_catalogue",
]

#: The columns of ``tools.csv``, in order (README, "Outputs of railspectrum tools").
TOOLS_COLUMNS = (
    "tool", "mass_kg", "load_offset_mm", "rated_payload_kg", "permitted_share",
    "permitted_share_min_slew", "permitted_share_min_slew_deg",
    "largest_payload_everywhere_kg", "largest_wheel_load_kN", "verdict",
)
#: The verdicts: permitted at every position of the working space, at some, at none.
VERDICTS = ("everywhere", "partly", "nowhere")
Verdict = Literal["everywhere", "partly", "nowhere"]

#: The most tools a catalogue may list (each is a sweep of the working space).
MAX_TOOLS = 200
#: The name of the built-in example catalogue (package data, ``railspectrum.catalogues``).
EXAMPLE_CATALOGUE = "example-tools.toml"
#: Plausibility bounds of the catalogue's numbers, inclusive: the machine file's for a
#: tool's mass and offset, ``--payload``'s for the payload.
_BOUNDS: dict[str, tuple[float, float, str]] = {
    "mass_kg": PLAUSIBLE[next(k for k in PLAUSIBLE if "tool.mass_kg" in k)],
    "load_offset_mm": PLAUSIBLE[next(k for k in PLAUSIBLE if "tool.load_offset_mm" in k)],
    "rated_payload_kg": (0.0, MAX_MASS_KG, "kg"),
}


class CatalogueTool(BaseModel):
    """One ``[[tools]]`` table of a catalogue."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    """The tool's name (each name once in a catalogue)."""
    mass_kg: NonNegative
    """The tool's own mass m6, kg (replaces the machine's ``tool.mass_kg``)."""
    load_offset_mm: NonNegative
    """The load point lies this far below the arm tip O6, mm (replaces
    ``tool.load_offset_mm``)."""
    rated_payload_kg: NonNegative
    """What the tool lifts when full, kg."""


class Catalogue(BaseModel):
    """A tool catalogue: its ``[[tools]]`` tables, in the file's order."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    tools: Annotated[list[CatalogueTool], Len(1, MAX_TOOLS)]
    source_label: str = Field(default="<memory>", exclude=True)
    """The file the catalogue was read from, for messages (not a key of the file)."""
    sha256: str = Field(default="", exclude=True)
    """The sha256 of the file's bytes (hex; not a key of the file)."""


def _catalogue_problem(err: Any) -> tuple[str, str]:
    """One pydantic error of a catalogue as ``(key, reason)`` (the machine file's words)."""
    loc = tuple(err["loc"])
    kind = err["type"]
    if loc == ("tools",):
        value = err.get("input")
        if kind == "missing":
            return "tools", "required key is missing (a catalogue is [[tools]] tables)"
        if kind == "too_short":
            return "tools", "give at least one [[tools]] table"
        if kind == "too_long":
            return "tools", (f"at most {MAX_TOOLS} [[tools]] tables, got "
                             f"{len(value) if isinstance(value, list) else '?'}")
        if kind == "list_type":
            return "tools", f"must be [[tools]] tables (double brackets), got {shown(value)}"
    key, reason = describe(err)
    if kind == "extra_forbidden":
        keys = ("name, mass_kg, load_offset_mm, rated_payload_kg" if len(loc) == 3
                else "tools")
        reason = f"unknown key (a catalogue's keys: {keys})"
    return key, reason


def _value_problems(catalogue: Catalogue) -> list[tuple[str, str]]:
    """Implausible values, empty and repeated names: one ``(key, reason)`` each."""
    problems: list[tuple[str, str]] = []
    seen: dict[str, int] = {}
    for k, tool in enumerate(catalogue.tools, start=1):
        key = f"tools[{k}]"
        named = name_text_problem(f"{key}.name", tool.name) or \
            name_problem(seen, k, tool.name, "tools", "tool")
        if named is not None:
            problems.append(named)
        for name, (lo, hi, unit) in _BOUNDS.items():
            value = getattr(tool, name)
            if not lo <= value <= hi:
                problems.append((f"{key}.{name}", f"{readable_number(value)} {unit} is outside "
                                                  f"the plausible range {readable_number(lo)}…"
                                                  f"{readable_number(hi)} {unit}"))
    return problems


def validate_catalogue(raw: Any, source: str = "<memory>", sha256: str = "") -> Catalogue:
    """Validate a catalogue given as the dictionary its TOML file gives.

    Raises
    ------
    MachineFileError
        With every problem, each as ``(key, reason)``: printed ``FILE: KEY: REASON``
        (``tools.toml: tools[2].mass_kg: must be ≥ 0, got -5``).
    """
    if not isinstance(raw, dict):
        raise InputError(f"validate_catalogue: raw must be a dict (the tables of a catalogue "
                         f"file), got {type(raw).__name__}")
    for hidden in ("source_label", "sha256"):
        if hidden in raw:
            raise MachineFileError(source, ((hidden, "unknown key (a catalogue's keys: "
                                                     "tools)"),))
    try:
        catalogue = Catalogue.model_validate(raw)
    except ValidationError as exc:
        raise problems_error(source, [_catalogue_problem(e) for e in exc.errors()]) from None
    problems = _value_problems(catalogue)
    if problems:
        raise problems_error(source, problems)
    return catalogue.model_copy(update={"source_label": source, "sha256": sha256})


def parse_catalogue(data: bytes, source: str = "<memory>") -> Catalogue:
    """Read the bytes of a catalogue file (UTF-8 TOML, a byte-order mark allowed).

    Parameters
    ----------
    data
        The file's bytes, at most :data:`railspectrum.machine.MAX_FILE_BYTES`.
    source
        The file's name, for messages.

    Returns
    -------
    Catalogue

    Raises
    ------
    MachineFileError
        ``FILE: KEY: REASON`` lines: not UTF-8, not TOML, unknown or missing keys, values
        that are not finite numbers ≥ 0 or not plausible (a tool's mass and offset within
        the machine file's bounds for ``[tool]``, the payload within ``--payload``'s), an
        empty name, a name given twice.
    """
    if len(data) > MAX_FILE_BYTES:
        raise MachineFileError(source, (("", _too_big(len(data))),))
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MachineFileError(source, (("", "is not UTF-8 text"),)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MachineFileError(source, (("", f"is not valid TOML: {short(str(exc), 200)}"),)) \
            from None
    except RecursionError:
        raise MachineFileError(source, (("", "is nested too deeply (a catalogue is "
                                             "[[tools]] tables of numbers and a name)"),)) \
            from None
    return validate_catalogue(raw, source, hashlib.sha256(data).hexdigest())


def _too_big(size: int | None) -> str:
    got = "more" if size is None else f"{size} bytes"
    return f"is too large for a tool catalogue: {got}, at most {MAX_FILE_BYTES} (1 MiB)"


def load_catalogue(path: str | Path) -> Catalogue:
    """Read and validate a tool catalogue file (:func:`parse_catalogue`).

    Only a regular file of at most 1 MiB is read (a folder, a FIFO or a device is refused
    without reading it).

    Raises
    ------
    MachineFileError
        ``FILE: REASON`` for a file that is missing or cannot be read, and the problems of
        :func:`parse_catalogue`.
    """
    name = os.fspath(path)

    def refuse(reason: str) -> MachineFileError:
        return MachineFileError(str(name), (("", reason),))

    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) |
                     getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise refuse("no such file (a tool catalogue: `railspectrum tools --example` "
                     "prints one)") from None
    except OSError as exc:
        raise refuse(f"cannot be read: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise refuse("is a directory, not a tool catalogue")
        if not stat.S_ISREG(st.st_mode):
            raise refuse("is not a regular file (only regular files are read)")
        if st.st_size > MAX_FILE_BYTES:
            raise refuse(_too_big(st.st_size))
        data = read_at_most(fd, MAX_FILE_BYTES)
    except OSError as exc:
        raise refuse(f"cannot be read: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise refuse(_too_big(None))
    return parse_catalogue(data, str(name))


def example_catalogue_text() -> str:
    """The built-in example catalogue (hook, sleeper grab, rail tongs, ditching bucket,
    clamshell, tiltrotator with grab; every mass marked ``[estimate]``), as TOML text."""
    return resources.files("railspectrum.catalogues").joinpath(EXAMPLE_CATALOGUE).read_text(
        encoding="utf-8")


def tool_machine(machine: Machine, tool: CatalogueTool) -> Machine:
    """The machine with ``tool`` in place of its ``[tool]``: its name, mass and load offset.

    Everything else (the file's ``source_label`` and ``sha256``, the duties, the track and
    the working field) is the machine's.
    """
    require_machine(machine, "tool_machine")
    _require_tool(tool, "tool_machine")
    return machine.model_copy(update={"tool": Tool(
        name=tool.name, mass_kg=float(tool.mass_kg), load_offset_mm=float(tool.load_offset_mm))})


def _require_tool(tool: Any, where: str) -> CatalogueTool:
    """``tool`` if it is a valid :class:`CatalogueTool` (one made without validation is
    validated as a catalogue's is); else an :class:`InputError` naming ``where``."""
    if not isinstance(tool, CatalogueTool):
        raise InputError(f"{where}: tool must be a CatalogueTool (a catalogue's tools[k], "
                         f"railspectrum.tools.load_catalogue), got {type(tool).__name__}")
    try:
        validate_catalogue({"tools": [tool.model_dump()]}, f"{where}: tool")
    except MachineFileError as exc:
        raise InputError("; ".join(exc.lines())) from None
    return tool


@dataclass(frozen=True)
class ToolResult:
    """One tool evaluated over the working space: one row of ``tools.csv``.

    Attributes
    ----------
    tool
        The catalogue's tool.
    sweep
        The sweep of the machine with that tool (:func:`tool_machine`) carrying its rated
        payload (``settings.payload_kg`` = ``rated_payload_kg``), without its positions.
    permitted_share
        The share of the working field's configurations (slew angles × positions, each
        counted once, as the sweep samples them) where m_tool + m_payload ≤ m_t; the
        sweep's ``results.payload.permitted_share``.
    permitted_share_min_slew, permitted_share_min_slew_deg
        The least share at one slew angle, and that angle, degrees (the first of equal
        ones): the critical slew angle.
    largest_payload_everywhere_kg
        The largest payload the tool can carry at every position: the least m_t of the
        sweep less the tool's mass, kg; ``None`` where even the empty tool exceeds the
        least m_t.
    largest_wheel_load_kN
        The largest wheel load with the rated payload, over the positions that permit it,
        kN (``results.largest_wheel_load_kN``); ``None`` where it is permitted nowhere.
    verdict
        ``"everywhere"`` (every configuration permits it), ``"partly"`` or ``"nowhere"``.
    """

    tool: CatalogueTool
    sweep: SweepResult
    permitted_share: float
    permitted_share_min_slew: float
    permitted_share_min_slew_deg: float
    largest_payload_everywhere_kg: float | None
    largest_wheel_load_kN: float | None
    verdict: Verdict

    def row(self) -> dict[str, Any]:
        """The row of ``tools.csv``: :data:`TOOLS_COLUMNS` → value (``None``: empty)."""
        t = self.tool
        return {"tool": t.name, "mass_kg": t.mass_kg, "load_offset_mm": t.load_offset_mm,
                "rated_payload_kg": t.rated_payload_kg,
                "permitted_share": self.permitted_share,
                "permitted_share_min_slew": self.permitted_share_min_slew,
                "permitted_share_min_slew_deg": self.permitted_share_min_slew_deg,
                "largest_payload_everywhere_kg": self.largest_payload_everywhere_kg,
                "largest_wheel_load_kN": self.largest_wheel_load_kN,
                "verdict": self.verdict}

    def critical_field(self) -> dict[str, NDArray[Any]]:
        """The columns of ``positions.parquet`` at the critical slew angle (shape ``(1, P)``):
        ``x6_mm``, ``y6_mm``, ``permitted``, ``mt_kg``, … — the tool's permitted zone."""
        return self.sweep.columns([self.permitted_share_min_slew_deg])


def evaluate_tool(machine: Machine, tool: CatalogueTool,
                  settings: SweepSettings | None = None) -> ToolResult:
    """Sweep the machine with ``tool`` carrying its rated payload (module docstring).

    Parameters
    ----------
    machine
        The machine (:func:`railspectrum.load_machine`); its ``[tool]`` is replaced.
    tool
        The catalogue's tool.
    settings
        The sweep (slew angles, strokes per cylinder, support model, duty); its
        ``payload_kg`` is replaced by the tool's rated payload. Default: the paper's sweep.

    Returns
    -------
    ToolResult

    Raises
    ------
    InputError
        As :func:`railspectrum.sweep.run_sweep`.
    """
    _require_tool(tool, "evaluate_tool")
    if settings is not None and not isinstance(settings, SweepSettings):
        raise InputError(f"evaluate_tool: settings must be a SweepSettings or None, got "
                         f"{type(settings).__name__}")
    settings = replace(settings or SweepSettings(), payload_kg=float(tool.rated_payload_kg))
    sweep = run_sweep(tool_machine(machine, tool), settings, keep_positions=False)
    results = sweep.summary["results"]
    payload = results["payload"]
    by_slew = payload["permitted_share_by_slew"]
    worst = min(by_slew, key=lambda r: r["share"])  # the first of equal ones
    spectrum = sweep.spectrum
    # (to_pylist: to_numpy would import pandas through pyarrow's pandas check)
    positions = int(sum(spectrum["positions"].to_pylist()))
    permitted = int(sum(spectrum["permitted_positions"].to_pylist()))
    verdict: Verdict = "everywhere" if permitted == positions else \
        "nowhere" if permitted == 0 else "partly"
    least = results["smallest_allowable_mass_kg"]["value"]
    spare = None if least is None else float(least) - float(tool.mass_kg)
    wheel = results["largest_wheel_load_kN"]["value"]
    return ToolResult(
        tool=tool, sweep=sweep,
        permitted_share=float(payload["permitted_share"]),
        permitted_share_min_slew=float(worst["share"]),
        permitted_share_min_slew_deg=float(worst["slew_deg"]),
        largest_payload_everywhere_kg=spare if spare is not None and spare >= 0.0 else None,
        largest_wheel_load_kN=None if wheel is None or not math.isfinite(wheel) else float(wheel),
        verdict=verdict)


def evaluate_tools(machine: Machine, catalogue: Catalogue,
                   settings: SweepSettings | None = None) -> list[ToolResult]:
    """:func:`evaluate_tool` for every tool of the catalogue, in the catalogue's order."""
    if not isinstance(catalogue, Catalogue):
        raise InputError(f"evaluate_tools: catalogue must be a Catalogue (from "
                         f"railspectrum.tools.load_catalogue), got {type(catalogue).__name__}")
    return [evaluate_tool(machine, tool, settings) for tool in catalogue.tools]
