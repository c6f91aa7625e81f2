"""Reading a machine file: bytes → TOML → :class:`~railspectrum.machine.model.Machine`.

The bounded read of a file or a built-in, the TOML tables, the two stages of validation
(pydantic, then relations between values) and the worded problems (``FILE: KEY: REASON``),
and the overrides of a study or the command line.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from railspectrum.errors import InputError, MachineFileError
from railspectrum.gravity import MAX_GRADIENT_PERMILLE
from railspectrum.inputfile import (
    describe,
    key_name,
    name_problem,
    name_text_problem,
    problems_error,
    read_at_most,
    read_regular_file,
    readable_number,
    short,
)
from railspectrum.machine.model import (
    CYLINDER_NAMES,
    LONG_KEY,
    MAX_FILE_BYTES,
    MAX_KEY_PARTS,
    MAX_NESTING,
    MIN_PIN_RADIUS_MM,
    PLAUSIBLE,
    STRUCTURE_KEYS,
    TRACK_FILE_KEYS,
    Machine,
    Track,
)

DEAD_CENTRE_TOL_MM = 1e-3


# --------------------------------------------------------------------------------------
# Reading


def builtin_machines() -> dict[str, str]:
    """The built-in machines: name → the ``name`` line of its file."""
    out: dict[str, str] = {}
    for entry in sorted(resources.files("railspectrum.machines").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text(encoding="utf-8"))
            out[entry.name.removesuffix(".toml")] = str(data.get("name", ""))
    return out


DEFAULT_MACHINE = "default-22t"


def load_machine(machine: str | Path | None = None) -> Machine:
    """Read and validate a machine file.

    Parameters
    ----------
    machine
        A path to a TOML machine file, or the name of a built-in machine
        (:func:`builtin_machines`); ``None`` gives the default 22 t machine.

    Returns
    -------
    Machine
        The validated machine, with ``source_label`` and ``sha256`` (of the file's bytes).

    Raises
    ------
    MachineFileError
        If the file is missing, is not TOML, or holds a value a machine cannot have.
    """
    if machine is None:
        machine = DEFAULT_MACHINE
    if not isinstance(machine, str | os.PathLike):
        raise InputError(f"load_machine: machine must be a path or the name of a built-in "
                         f"machine, got {type(machine).__name__}")
    if "\x00" in os.fsdecode(machine):
        raise InputError(f"load_machine: machine must be a path or the name of a built-in "
                         f"machine, got {os.fsdecode(machine)!r}, which holds a NUL character "
                         f"(no file name can)")
    return parse_machine(*machine_bytes(machine))


def machine_bytes(machine: str | Path) -> tuple[bytes, str]:
    """The bytes of a machine file and how messages name it (its ``source_label``).

    Parameters
    ----------
    machine
        A path to a machine file, or the name of a built-in machine (``built-in:NAME``).

    Raises
    ------
    MachineFileError
        If the file is missing, not a regular file, unreadable or too large.
    """
    text_path = Path(machine)
    name = str(machine)
    builtins = builtin_machines()
    if name in builtins and not os.path.lexists(text_path):
        data = resources.files("railspectrum.machines").joinpath(f"{name}.toml").read_bytes()
        return data, f"built-in:{name}"
    return _read_file(text_path, name, builtins), name


def _read_file(path: Path, name: str, builtins: dict[str, str]) -> bytes:
    """The bytes of a machine file: a regular file of at most :data:`MAX_FILE_BYTES`.

    Anything else (a folder, a FIFO, a device) is refused without reading it, so that
    nothing blocks or fills the memory.
    """
    def refuse(reason: str) -> MachineFileError:
        return MachineFileError(name, (("", reason),))

    try:
        st = os.stat(path)
    except FileNotFoundError:
        hint = f" (built-in machines: {', '.join(builtins)})" if builtins else ""
        raise refuse(f"no such file or built-in machine{hint}") from None
    except OSError as exc:
        raise refuse(f"cannot be read: {exc.strerror}") from None
    _require_regular(st, refuse)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) |
                     getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise refuse(f"cannot be read: {exc.strerror}") from None
    try:
        _require_regular(os.fstat(fd), refuse)  # the file opened is the one looked at
        data = read_at_most(fd, MAX_FILE_BYTES)
    except OSError as exc:
        raise refuse(f"cannot be read: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:  # grew since it was looked at
        raise refuse(_too_big(len(data), exact=False))
    return data


def _too_big(size: int, exact: bool = True) -> str:
    got = f"{size} bytes" if exact else "more"
    return (f"is too large for a machine file: {got}, at most {MAX_FILE_BYTES} (1 MiB; the "
            f"default machine's file has 6 kB)")


def _require_regular(st: os.stat_result, refuse: Any) -> None:
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        raise refuse("is a directory, not a machine file")
    if not stat.S_ISREG(mode):
        what = "a named pipe (FIFO)" if stat.S_ISFIFO(mode) else \
            "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else \
            "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
        raise refuse(f"is {what}, not a machine file (only regular files are read)")
    if st.st_size > MAX_FILE_BYTES:
        raise refuse(_too_big(st.st_size))


def require_machine(machine: Any, where: str) -> Machine:
    """``machine`` if it is a :class:`Machine`; else an :class:`InputError` naming ``where``.

    Parameters
    ----------
    machine
        What was given as the machine.
    where
        The function it was given to, for the message (``"run_sweep"``).

    Raises
    ------
    InputError
        ``run_sweep: machine must be a Machine (from railspectrum.load_machine), got NoneType``.
    """
    if not isinstance(machine, Machine):
        raise InputError(f"{where}: machine must be a Machine (from railspectrum.load_machine), "
                         f"got {type(machine).__name__}")
    if not any(m is machine for m in _VALIDATED):
        # A machine made without validation (Machine.model_construct, model_copy(update=…))
        # is validated as a machine file is before anything is computed with it.
        try:
            validate_machine(machine.model_dump(by_alias=True), machine.source_label,
                             machine.sha256)
        except MachineFileError as exc:
            raise InputError(f"{where}: machine is not a valid machine: "
                             + "; ".join(f"{key}: {reason}" if key else reason
                                         for key, reason in exc.problems)) from None
        _VALIDATED.append(machine)
        del _VALIDATED[:-_VALIDATED_KEPT]
    return machine


#: The machines :func:`require_machine` has validated (the latest ones, held as they are:
#: a model is not hashable), and how many are kept.
_VALIDATED: list[Machine] = []
_VALIDATED_KEPT = 16


def parse_machine(data: bytes, source: str = "<memory>") -> Machine:
    """Validate the bytes of a machine file; ``source`` names it in messages.

    The text is UTF-8; a leading byte-order mark is allowed. ``sha256`` is of the bytes as
    given.

    Raises
    ------
    MachineFileError
        If the bytes are more than :data:`MAX_FILE_BYTES`, not UTF-8, not TOML, nested
        deeper than :data:`MAX_NESTING`, or not a machine (:func:`validate_machine`).
    """
    if len(data) > MAX_FILE_BYTES:
        raise MachineFileError(source, (("", _too_big(len(data))),))
    raw = toml_tables(data, source, "a machine file")
    return validate_machine(raw, source, hashlib.sha256(data).hexdigest())


def toml_tables(data: bytes, label: str, what: str) -> dict[str, Any]:
    """The tables of a TOML file's bytes, read as a machine file is (and a study file).

    UTF-8 with or without a byte-order mark; no key of more than :data:`MAX_KEY_PARTS`
    dotted parts (found before parsing: Python's reader takes a time that grows with the
    square of it); nothing the parser cannot nest. ``what`` names the file's kind in the
    messages (``"a machine file"``).

    Raises
    ------
    MachineFileError
        ``LABEL: REASON``, one line: not UTF-8, a key too long, not TOML, nested too deep.
    """
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MachineFileError(label, (("", "is not UTF-8 text"),)) from None
    long_key = LONG_KEY.search(text)
    if long_key is not None:
        line = text.count("\n", 0, long_key.start()) + 1
        raise MachineFileError(label, (("", f"line {line}: a key of more than "
                                            f"{MAX_KEY_PARTS} dotted parts; {what} "
                                            f"nests tables at most {MAX_NESTING} deep"),))
    try:
        raw: dict[str, Any] = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MachineFileError(label, (("", f"is not valid TOML: {short(str(exc), 200)}"),)) \
            from None
    except RecursionError:
        raise MachineFileError(label, (("", f"is nested too deeply ({what} nests tables and "
                                            f"lists at most {MAX_NESTING} deep)"),)) from None
    return raw


def _too_deep(raw: Any) -> str | None:
    """The key of the first value nested deeper than :data:`MAX_NESTING`, or ``None``."""
    stack: list[tuple[Any, tuple[int | str, ...]]] = [(raw, ())]
    while stack:
        node, loc = stack.pop()
        if len(loc) > MAX_NESTING:
            return key_name(loc[:MAX_NESTING + 1])
        if isinstance(node, dict):
            stack.extend((v, (*loc, str(k))) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, (*loc, i)) for i, v in enumerate(node))
    return None


def validate_machine(raw: dict[str, Any], source: str = "<memory>", sha256: str = "") -> Machine:
    """Validate a machine given as the dictionary a TOML file would give.

    Raises
    ------
    MachineFileError
        With every problem found, each as ``(key, reason)``.
    """
    if not isinstance(raw, dict):
        raise InputError(f"validate_machine: raw must be a dict (the tables of a machine "
                         f"file), got {type(raw).__name__}")
    deep = _too_deep(raw)
    if deep is not None:
        raise MachineFileError(source, ((deep, f"nested too deeply (a machine file nests "
                                               f"tables and lists at most {MAX_NESTING} "
                                               f"deep)"),))
    for hidden in ("source_label", "sha256"):
        if hidden in raw:
            raise MachineFileError(source, ((hidden, "unknown key (a typo? "
                                             "railspectrum keys lists the keys)"),))
    try:
        machine = Machine.model_validate(raw)
    except ValidationError as exc:
        raise problems_error(source, [describe(err) for err in exc.errors()]) from None
    problems = _plausibility_errors(machine)
    if not problems:  # relations compute with the values: only once they are plausible
        problems = _relation_errors(machine, raw) + _duty_errors(machine)
    if problems:
        raise problems_error(source, problems)
    return machine.model_copy(update={"source_label": source, "sha256": sha256})


def with_overrides(machine: Machine, overrides: dict[str, Any]) -> Machine:
    """The machine with some ``section.key`` values replaced (and validated again).

    ``overrides`` maps keys such as ``"track.cant_mm"`` or ``"working_field.max_height_mm"``
    to values; ``None`` values are skipped. The result keeps the file's ``sha256``; its
    ``source_label`` says that values were replaced.

    Raises
    ------
    MachineFileError
        If a replaced value is impossible, as for a value read from a file.
    InputError
        If a key is not one that can be replaced (``track``, ``working_field``, ``safety``
        and ``tool`` keys can, and ``duties.KEY``: that key of every duty).
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    if not given:
        return machine
    raw = machine.model_dump(exclude_unset=True)
    for key, value in given.items():
        section, _, name = key.partition(".")
        if section == "duties" and name:  # a duty's key, in every duty (a what-if)
            entries = raw.get("duties") or [{"name": "paper"}]
            raw["duties"] = [{**entry, name: value} for entry in entries]
            continue
        if section not in ("track", "working_field", "safety", "tool") or not name:
            raise InputError(f"cannot override {key!r}")
        raw.setdefault(section, {})[name] = value
    return validate_machine(raw, f"{machine.source_label} (with command-line options)",
                            machine.sha256)


def with_track_file(machine: Machine, path: str | os.PathLike[str]) -> Machine:
    """The machine on the track structure of a track file (``--track FILE``).

    A track file is TOML with one ``[track]`` table of the keys :data:`TRACK_FILE_KEYS`
    (docs/interfaces.md "Track file"); they replace the machine file's (its structure is
    dropped as a whole, so the two never mix), and the machine is validated again.

    Raises
    ------
    MachineFileError
        ``FILE: KEY: REASON`` for a file that cannot be read, is not TOML, holds a key
        that is not a track key, or a value (or a missing value) the structure cannot have.
    """
    label = os.fsdecode(path)
    data = read_regular_file(path, label, "a track file", MAX_FILE_BYTES, "1 MiB")
    try:
        text = data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError:
        raise MachineFileError(label, (("", "is not UTF-8 text"),)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MachineFileError(label, (("", f"is not valid TOML: {short(str(exc), 200)}"),)) \
            from None
    problems: list[tuple[str, str]] = [
        (str(key), "not a key of a track file (it holds one [track] table)")
        for key in raw if key != "track"]
    table = raw.get("track")
    if not isinstance(table, dict):
        problems.append(("track", "a track file needs a [track] table (rail, "
                                  "sleeper_spacing_mm, track_modulus_N_mm2, "
                                  "sleeper_bearing_mm)"))
    else:
        problems += [(f"track.{key}", f"not a key of a track file (its keys: "
                                      f"{', '.join(TRACK_FILE_KEYS)})")
                     for key in table if key not in TRACK_FILE_KEYS]
    if problems:
        raise problems_error(label, problems)
    assert isinstance(table, dict)
    raw_machine = machine.model_dump(exclude_unset=True)
    track = {k: v for k, v in raw_machine["track"].items() if k not in TRACK_FILE_KEYS}
    track.update(table)
    raw_machine["track"] = track
    # The machine file's estimates of its own structure go with it.
    raw_machine["estimated_keys"] = [
        k for k in raw_machine.get("estimated_keys", [])
        if not (k.startswith("track.") and k.removeprefix("track.").split("[")[0]
                in TRACK_FILE_KEYS)]
    if not raw_machine["estimated_keys"] and "estimated_keys" not in \
            machine.model_dump(exclude_unset=True):
        del raw_machine["estimated_keys"]
    try:
        return validate_machine(raw_machine, f"{machine.source_label} (track from {label})",
                                machine.sha256)
    except MachineFileError as exc:
        ours = [key for key, _ in exc.problems
                if key.split(".")[0] == "track" and key.split(".")[-1].split("[")[0]
                in TRACK_FILE_KEYS]
        if len(ours) == len(exc.problems):
            raise MachineFileError(label, exc.problems) from None
        raise


def _has_key(raw: dict[str, Any], key: str) -> bool:
    """Whether a dotted key such as ``cylinders[2].rod_mm`` names a key of the file."""
    node: Any = raw
    for part in key.split("."):
        name, _, index = part.partition("[")
        if not isinstance(node, dict) or name not in node:
            return False
        node = node[name]
        if index:
            try:
                k = int(index.rstrip("]")) - 1
            except ValueError:
                return False
            if not isinstance(node, list) or not 0 <= k < len(node):
                return False
            node = node[k]
    return True


def _values(machine: Machine, path: str) -> list[tuple[str, Any]]:
    """The values at a key of :data:`PLAUSIBLE` (``[*]``: every list index), with their keys."""
    out: list[tuple[str, Any]] = []

    def walk(node: Any, parts: list[str], key: str) -> None:
        if not parts:
            out.append((key, node))
            return
        every = parts[0].endswith("[*]")
        name = parts[0].removesuffix("[*]")
        value = getattr(node, _attribute(node, name), None)
        if value is None:
            return
        here = f"{key}.{name}" if key else name
        if every:
            for k, item in enumerate(value):
                walk(item, parts[1:], f"{here}[{k + 1}]")
        else:
            walk(value, parts[1:], here)

    walk(machine, path.split("."), "")
    return out


def _attribute(node: Any, key: str) -> str:
    """The attribute of a model that is the file's key ``key`` (``duties`` →
    ``duty_entries``)."""
    fields = type(node).model_fields if isinstance(node, BaseModel) else {}
    return next((name for name, info in fields.items() if info.alias == key), key)


def _plausibility_errors(machine: Machine) -> list[tuple[str, str]]:
    """Values outside the bounds of :data:`PLAUSIBLE`, one problem each."""
    problems: list[tuple[str, str]] = []
    for keys, (lo, hi, unit) in PLAUSIBLE.items():
        for path in keys:
            for key, value in _values(machine, path):
                if isinstance(value, int | float) and not lo <= value <= hi:
                    u = f" {unit}" if unit else ""
                    problems.append((key, f"{readable_number(value)}{u} is outside the "
                                          f"plausible range {readable_number(lo)}…"
                                          f"{readable_number(hi)}{u}"))
    problems += _name_errors(machine)
    order = {key: i for i, key in enumerate(_all_keys(machine))}
    problems.sort(key=lambda p: order.get(p[0], len(order)))
    return problems


def _name_errors(machine: Machine) -> list[tuple[str, str]]:
    """Names (every ``name`` key) with a control character, or too long."""
    problems = []

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, BaseModel):
            for name, info in type(node).model_fields.items():
                key = info.alias or name
                value = getattr(node, name)
                here = f"{prefix}.{key}" if prefix else key
                if name == "name" and isinstance(value, str):
                    problem = name_text_problem(here, value)
                    if problem is not None:
                        problems.append(problem)
                else:
                    walk(value, here)
        elif isinstance(node, list):
            for k, item in enumerate(node):
                walk(item, f"{prefix}[{k + 1}]")

    walk(machine, "")
    return problems


def _all_keys(machine: Machine) -> list[str]:
    """Every key of the machine, in the order of the file (for the order of messages)."""
    keys: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, BaseModel):
            for name, info in type(node).model_fields.items():
                key = info.alias or name
                walk(getattr(node, name), f"{prefix}.{key}" if prefix else key)
        elif isinstance(node, list):
            for k, item in enumerate(node):
                walk(item, f"{prefix}[{k + 1}]")
        else:
            keys.append(prefix)

    walk(machine, "")
    return keys


def _structure_errors(track: Track) -> list[tuple[str, str]]:
    """A track structure given in part: the rail by name or by its three values (not
    both), and the spacing, modulus and bearing with it; limits only with a structure."""
    if not track.has_structure:
        return []
    problems: list[tuple[str, str]] = []
    if all(getattr(track, k) is None for k in STRUCTURE_KEYS[:7]):
        return [(f"track.{k}", "a limit of the track structure, which is not given: give "
                               "rail, sleeper_spacing_mm, track_modulus_N_mm2 and "
                               "sleeper_bearing_mm in [track] or --track FILE")
                for k in STRUCTURE_KEYS[7:] if getattr(track, k) is not None]
    own = ("rail_EI_kNm2", "rail_W_foot_cm3", "rail_W_head_cm3")
    given = [k for k in own if getattr(track, k) is not None]
    if track.rail is not None and given:
        problems.append((f"track.{given[0]}", f"give the rail by name (rail = "
                                              f"{track.rail!r}) or by its E·I and section "
                                              f"moduli, not both"))
    elif track.rail is None:
        for k in own:
            if getattr(track, k) is None:
                problems.append((f"track.{k}", "the track structure needs the rail: rail = "
                                               "\"60E1\" (or \"54E1\", \"49E1\"), or "
                                               "rail_EI_kNm2, rail_W_foot_cm3 and "
                                               "rail_W_head_cm3"))
                break
    for k in ("sleeper_spacing_mm", "track_modulus_N_mm2", "sleeper_bearing_mm"):
        if getattr(track, k) is None:
            problems.append((f"track.{k}", "the track structure needs it (rail, "
                                           "sleeper_spacing_mm, track_modulus_N_mm2, "
                                           "sleeper_bearing_mm)"))
    return problems


def _relation_errors(machine: Machine, raw: dict[str, Any]) -> list[tuple[str, str]]:
    """Problems that involve more than one value."""
    problems: list[tuple[str, str]] = []
    if machine.mass_kg <= 0:
        problems.append(("undercarriage.mass_kg", "the machine's masses add up to 0 kg; a "
                                                  "machine that weighs nothing cannot stand "
                                                  "on the rails"))
    for key in machine.estimated_keys:
        if not _has_key(raw, key):
            problems.append(("estimated_keys", f"{key!r} is not a key of this file"))
    track = machine.track
    if abs(track.cant_mm) >= track.cant_base_mm:
        problems.append(("track.cant_mm",
                         f"cant {track.cant_mm:g} mm must be smaller than its base "
                         f"cant_base_mm = {track.cant_base_mm:g} mm"))
    elif abs(track.gradient_permille) > MAX_GRADIENT_PERMILLE:
        problems.append(("track.gradient_permille",
                         f"gradient {track.gradient_permille:g} ‰ is steeper than any track "
                         f"(at most {MAX_GRADIENT_PERMILLE:g} ‰)"))
    problems += _structure_errors(track)
    wf = machine.working_field
    if wf.max_reach_mm is not None and wf.max_reach_mm <= wf.min_reach_mm:
        problems.append(("working_field.max_reach_mm",
                         f"max_reach_mm ({wf.max_reach_mm:g}) must be greater than "
                         f"min_reach_mm ({wf.min_reach_mm:g})"))
    if wf.min_height_mm is not None and wf.max_height_mm is not None and \
            wf.max_height_mm <= wf.min_height_mm:
        problems.append(("working_field.max_height_mm",
                         f"max_height_mm ({wf.max_height_mm:g}) must be greater than "
                         f"min_height_mm ({wf.min_height_mm:g})"))
    if wf.slew_min_deg is not None and wf.slew_max_deg is not None and \
            wf.slew_max_deg < wf.slew_min_deg:
        problems.append(("working_field.slew_max_deg",
                         f"slew_max_deg ({wf.slew_max_deg:g}) must not be below "
                         f"slew_min_deg ({wf.slew_min_deg:g})"))
    for k, cyl in enumerate(machine.cylinders):
        key = f"cylinders[{k + 1}]"
        cname = CYLINDER_NAMES[k]
        if cyl.rod_mm >= cyl.bore_mm:
            problems.append((f"{key}.rod_mm",
                             f"{cname}: the rod ({cyl.rod_mm:g} mm) must be thinner than the "
                             f"bore ({cyl.bore_mm:g} mm)"))
        if cyl.length_min_mm >= cyl.length_max_mm:
            problems.append((f"{key}.length_min_mm",
                             f"{cname}: length_min_mm ({cyl.length_min_mm:g}) must be less "
                             f"than length_max_mm ({cyl.length_max_mm:g})"))
        elif min(cyl.pin_radii_mm) < MIN_PIN_RADIUS_MM:
            pin = "rod_pin_mm" if cyl.pin_radii_mm[0] < MIN_PIN_RADIUS_MM else "base_pin_mm"
            where = "on" if min(cyl.pin_radii_mm) == 0.0 else \
                f"within {MIN_PIN_RADIUS_MM:g} mm of"
            problems.append((f"{key}.{pin}",
                             f"{cname}: the pin lies {where} the joint axis, so the cylinder "
                             f"has no lever arm"))
        else:
            ra, rb = cyl.pin_radii_mm
            shortest, longest = abs(ra - rb), ra + rb
            for end in ("length_min_mm", "length_max_mm"):
                length = getattr(cyl, end)
                if length < shortest - DEAD_CENTRE_TOL_MM or length > longest + \
                        DEAD_CENTRE_TOL_MM:
                    problems.append((f"{key}.{end}",
                                     f"{cname}: the pins cannot reach {length:g} mm (with pins "
                                     f"{ra:.1f} mm and {rb:.1f} mm from the joint the length "
                                     f"lies between {shortest:.1f} and {longest:.1f} mm)"))
                    break
            else:
                if cyl.length_min_mm <= shortest + DEAD_CENTRE_TOL_MM or \
                        cyl.length_max_mm >= longest - DEAD_CENTRE_TOL_MM:
                    at = shortest if cyl.length_min_mm <= shortest + DEAD_CENTRE_TOL_MM \
                        else longest
                    problems.append((f"{key}.length_{'min' if at == shortest else 'max'}_mm",
                                     f"{cname}: the stroke reaches the dead centre at "
                                     f"{at:.1f} mm (pins and joint in line), where the cylinder "
                                     f"has no lever arm"))
        if cyl.rod_mm < cyl.bore_mm and (cyl.pull_force_n <= 0 or cyl.push_force_n <= 0):
            problems.append((f"{key}.return_pressure_mpa",
                             f"{cname}: with return pressure {cyl.return_pressure_mpa:g} MPa "
                             f"against supply {cyl.supply_pressure_mpa:g} MPa the cylinder "
                             f"has no {'pull' if cyl.pull_force_n <= 0 else 'push'} force"))
    return problems


def _duty_errors(machine: Machine) -> list[tuple[str, str]]:
    """Problems of the ``[[duties]]`` tables and the oscillating axle."""
    problems: list[tuple[str, str]] = []
    entries = machine.duty_entries
    if entries is None:
        return problems
    if not entries:
        problems.append(("duties", "give at least one [[duties]] table, or leave the key out "
                                   "for the paper's duty"))
    seen: dict[str, int] = {}
    for k, duty in enumerate(entries, start=1):
        key = f"duties[{k}]"
        named = name_problem(seen, k, duty.name, "duties", "duty")
        if named is not None:
            problems.append(named)
        if duty.axle == "free" and machine.track.oscillating_axle == "none":
            problems.append((f"{key}.axle", f"duty {duty.name!r}: a free axle needs an "
                                            f"oscillating one, and track.oscillating_axle "
                                            f"is \"none\""))
        sector_names: dict[str, int] = {}
        for j, sector in enumerate(duty.sectors, start=1):
            skey = f"{key}.sectors[{j}]"
            if not sector.name.strip():
                problems.append((f"{skey}.name", "a sector needs a name"))
            elif sector.name in sector_names:
                problems.append((f"{skey}.name",
                                 f"sector {sector.name!r} is named twice in duty "
                                 f"{duty.name!r} (also sectors[{sector_names[sector.name]}])"))
            else:
                sector_names[sector.name] = j
            lo, hi = sector.slew_deg
            if not hi > lo:
                problems.append((f"{skey}.slew_deg",
                                 f"sector {sector.name!r}: [{lo:g}, {hi:g}] is empty; a sector "
                                 f"runs from the first angle up to the second, which must be "
                                 f"greater (across 0°, write for example [350, 370])"))
            elif hi - lo > 360.0:
                problems.append((f"{skey}.slew_deg",
                                 f"sector {sector.name!r}: [{lo:g}, {hi:g}] spans "
                                 f"{hi - lo:g}°, more than the full circle (at most 360°)"))
    return problems
