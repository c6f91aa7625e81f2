"""The machine file: a railroad excavator's geometry, masses and hydraulics.

A machine file is TOML, with the keys of ``docs/interfaces.md`` (the project's public
contract). :func:`load_machine` reads one from a path or by the name of a built-in, and
validates it in two stages:

1. structure and single values (pydantic): unknown keys, missing keys, wrong types, and
   values a machine cannot have (negative masses, efficiencies above 1, factors below 1);
2. plausibility (:data:`PLAUSIBLE`): every length, coordinate, mass, count, pressure and
   factor within bounds no railroad excavator comes near (a link of 1e300 mm or 1e-300 mm,
   99999999999999999999 cylinders), so that every number the model computes is finite;
3. relations between values (:func:`_relation_errors`): a rod not thinner than its bore,
   a stroke whose ends the cylinder's pins cannot reach, a dead centre inside a stroke,
   a return pressure that leaves no push force.

Every problem is reported as ``FILE: KEY: REASON``; a file's problems are reported
together, one line each, at most :data:`MAX_PROBLEMS` of them and then how many more
(:class:`MachineFileError`; the wording is :mod:`railspectrum.inputfile`'s, which the tool
catalogue shares). Only a regular file of at most :data:`MAX_FILE_BYTES` is read
as a machine (a FIFO or a device is refused without reading it); UTF-8, with or without a
byte-order mark.

Units are in the key names: mm, kg, MPa. Frames follow ``docs/model.md``: absolute x across
the track, y up, z along the track; each link's local x runs from its joint to its next
joint, y is up when the link is horizontal.
"""

from railspectrum.errors import MachineFileError
from railspectrum.inputfile import MAX_PROBLEMS
from railspectrum.machine.keys import KeyDoc, field_description, key_reference
from railspectrum.machine.model import (
    AXLE_STATES,
    CYLINDER_NAMES,
    LINK_NAMES,
    LONG_KEY,
    MAX_FILE_BYTES,
    MAX_KEY_PARTS,
    MAX_MASS_KG,
    MAX_NESTING,
    MIN_PIN_RADIUS_MM,
    OSCILLATING_AXLES,
    PLAUSIBLE,
    STRUCTURE_KEYS,
    TRACK_FILE_KEYS,
    Cylinder,
    Duty,
    DutyEntry,
    Link,
    Machine,
    Platform,
    Safety,
    Sector,
    Tool,
    Track,
    Undercarriage,
    WorkingField,
)
from railspectrum.machine.reader import (
    DEFAULT_MACHINE,
    builtin_machines,
    load_machine,
    machine_bytes,
    parse_machine,
    require_machine,
    toml_tables,
    validate_machine,
    with_overrides,
    with_track_file,
)

__all__ = [
    "AXLE_STATES",
    "CYLINDER_NAMES",
    "DEFAULT_MACHINE",
    "LINK_NAMES",
    "LONG_KEY",
    "MAX_FILE_BYTES",
    "MAX_KEY_PARTS",
    "MAX_MASS_KG",
    "MAX_NESTING",
    "MAX_PROBLEMS",
    "MIN_PIN_RADIUS_MM",
    "OSCILLATING_AXLES",
    "PLAUSIBLE",
    "STRUCTURE_KEYS",
    "TRACK_FILE_KEYS",
    "Cylinder",
    "Duty",
    "DutyEntry",
    "KeyDoc",
    "Link",
    "Machine",
    "MachineFileError",
    "Platform",
    "Safety",
    "Sector",
    "Tool",
    "Track",
    "Undercarriage",
    "WorkingField",
    "builtin_machines",
    "field_description",
    "key_reference",
    "load_machine",
    "machine_bytes",
    "parse_machine",
    "require_machine",
    "toml_tables",
    "validate_machine",
    "with_overrides",
    "with_track_file",
]
