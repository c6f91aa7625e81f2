"""The reference of the keys (``railspectrum keys``), made from the model itself."""

from __future__ import annotations

import ast
import functools
import inspect
import json
import re
from dataclasses import dataclass
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel

import railspectrum.machine.model as model_module
from railspectrum.gravity import MAX_GRADIENT_PERMILLE
from railspectrum.machine.model import MIN_PIN_RADIUS_MM, PLAUSIBLE, Machine

# --------------------------------------------------------------------------------------
# The reference of the keys (`railspectrum keys`), made from the model itself

#: Units by the ending of a key's name (the house rule: units are in the names).
_UNIT_SUFFIXES = (("_mm", "mm"), ("_kg", "kg"), ("_mpa", "MPa"), ("_kN", "kN"),
                  ("_deg", "deg"), ("_permille", "‰"), ("_m2", "m²"), ("_m2_per_t", "m²/t"),
                  ("_m_s", "m/s"), ("_m_s2", "m/s²"), ("_deg_s2", "°/s²"), ("_rpm", "rpm"),
                  ("_MPa", "MPa"), ("_kPa", "kPa"), ("_kNm2", "kN·m²"), ("_cm3", "cm³"),
                  ("_N_mm2", "N/mm²"))


@dataclass(frozen=True)
class KeyDoc:
    """One key of a machine file, as :func:`key_reference` documents it.

    Attributes
    ----------
    key
        The key as messages name it, ``*`` for any list index (``cylinders[*].bore_mm``);
        a table (``track``) or a list of tables (``links``) is a key too.
    kind
        What the value is: ``table``, ``list of tables``, ``number``, ``whole number``,
        ``text``, ``one of "a", "b"``, ``list of 2 numbers``, ``list of texts``, …
    unit
        The unit (from the key's name), or ``""``.
    default
        ``"required"``, or what a file that leaves the key out gets (``"0"``, ``"none"``).
    bounds
        The constraints of the value in words (``> 0``, ``≥ 1``, ``exactly 3 tables``) and
        its plausible range (:data:`PLAUSIBLE`), or ``""``.
    description
        What the key means (the field's description in the model, plain text).
    """

    key: str
    kind: str
    unit: str
    default: str
    bounds: str
    description: str


#: The relations between values that :func:`_relation_errors` checks, by the key it names.
_RELATIONS = {
    "track.cant_mm": "|cant_mm| < cant_base_mm",
    "track.gradient_permille": f"|gradient_permille| ≤ {MAX_GRADIENT_PERMILLE:g}",
    "working_field.max_reach_mm": "> min_reach_mm",
    "working_field.max_height_mm": "> min_height_mm",
    "working_field.slew_max_deg": "≥ slew_min_deg",
    "cylinders[*].rod_mm": "< bore_mm",
    "cylinders[*].length_min_mm": "< length_max_mm; both ends reachable by the pins",
    "cylinders[*].base_pin_mm": f"at least {MIN_PIN_RADIUS_MM:g} mm from the joint",
    "cylinders[*].rod_pin_mm": f"at least {MIN_PIN_RADIUS_MM:g} mm from the joint",
    "undercarriage.mass_kg": "the masses must not add up to 0 kg",
}


def _num_text(x: float) -> str:
    """A bound for the reference: whole numbers with thousands separators (``100,000``)."""
    return f"{int(x):,}" if float(x).is_integer() else f"{x:g}"


def _plain(text: str | None) -> str:
    """A docstring as plain text: roles and literals unmarked, lines joined."""
    text = re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text or "")
    text = text.replace("``", "")
    return " ".join(text.split())


def _parts(annotation: Any) -> tuple[Any, list[Any]]:
    """``(bare type, constraints)`` of an annotation, through Annotated, unions with None and
    the FieldInfo of a nested ``Annotated[..., Field(...)]``."""
    constraints: list[Any] = []
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            base, *extra = get_args(annotation)
            for item in extra:
                constraints.extend(getattr(item, "metadata", [item]))
            annotation = base
        elif origin in (Union, UnionType):
            args = [a for a in get_args(annotation) if a is not type(None)]
            if len(args) != 1:
                return annotation, constraints
            annotation = args[0]
        else:
            return annotation, constraints


def _kind(annotation: Any, constraints: list[Any]) -> str:
    """What a value of this (bare) annotation is, in words."""
    origin = get_origin(annotation)
    if annotation is float:
        return "number"
    if annotation is int:
        return "whole number"
    if annotation is str:
        return "text"
    if origin is Literal:
        return "one of " + ", ".join(json.dumps(a) for a in get_args(annotation))
    if origin in (list, tuple):
        args = [a for a in get_args(annotation) if a is not Ellipsis]
        item, inner = _parts(args[0]) if args else (Any, [])
        what = _kind(item, inner)
        if origin is tuple and len(args) > 1:
            return f"list of {len(args)} {what}s"
        sizes = {(getattr(c, "min_length", None), getattr(c, "max_length", None))
                 for c in constraints if hasattr(c, "min_length")}
        for lo, hi in sizes:
            if lo is not None and lo == hi:
                return f"list of {lo} {what}s"
        return f"list of {what}s"
    return getattr(annotation, "__name__", str(annotation))


def _bounds(constraints: list[Any]) -> list[str]:
    """The value constraints (``> 0``, ``≤ 1``) in words."""
    words = []
    for c in constraints:
        for attr, op in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            value = getattr(c, attr, None)
            if value is not None and type(c).__name__.lower() == attr:
                words.append(f"{op} {_num_text(value)}")
    return words


def _plausible(key: str) -> str:
    """The plausible range of a key (:data:`PLAUSIBLE`), in words, or ``""``."""
    for keys, (lo, hi, unit) in PLAUSIBLE.items():
        if key in keys or f"{key}[*]" in keys:
            u = f" {unit}" if unit else ""
            return f"plausible {_num_text(lo)} … {_num_text(hi)}{u}"
    return ""


def _default(field: Any) -> str:
    if field.is_required():
        return "required"
    if field.default_factory is not None:
        value = field.default_factory()
        return "[]" if value == [] else "a table of defaults"
    value = field.default
    if value is None:
        return "none"
    if isinstance(value, BaseModel):
        return "a table of defaults"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        return _num_text(value)
    return str(value)


@functools.cache
def _attribute_docstrings() -> dict[str, dict[str, str]]:
    """Class name → field name → the field's attribute docstring, for the model's classes.

    An attribute docstring is a string statement right after an annotated assignment in
    a class body, cleaned as :func:`inspect.cleandoc` cleans it: what pydantic's
    ``use_attribute_docstrings`` makes the field's description. Empty if the module's
    source cannot be read.
    """
    try:
        tree = ast.parse(inspect.getsource(model_module))
    except (OSError, TypeError):
        return {}
    docs: dict[str, dict[str, str]] = {}
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        docs[node.name] = {
            before.target.id: inspect.cleandoc(stmt.value.value)
            for before, stmt in zip(node.body, node.body[1:], strict=False)
            if isinstance(before, ast.AnnAssign) and isinstance(before.target, ast.Name)
            and isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
            and isinstance(stmt.value.value, str)}
    return docs


def field_description(model: type[BaseModel], name: str) -> str | None:
    """The description of field ``name`` of ``model`` (a section of :class:`Machine`).

    The field's ``description`` if the model gives one, else its attribute docstring in
    :mod:`railspectrum.machine.model` (the model's own class or the one it inherits the field from).
    """
    field = model.model_fields[name]
    if field.description:
        return field.description
    docs = _attribute_docstrings()
    for cls in model.__mro__:
        if name in docs.get(cls.__name__, {}) and cls.__module__ == model_module.__name__:
            return docs[cls.__name__][name]
    return None


def key_reference() -> list[KeyDoc]:
    """Every key a machine file may have, with its kind, unit, default, bounds and meaning.

    Made from the model (:class:`Machine` and its sections: the fields' types, defaults,
    constraints and descriptions, and :data:`PLAUSIBLE`), so that it cannot drift from what
    :func:`validate_machine` accepts. In the order of the model's fields; a table's keys
    follow it. ``railspectrum keys`` prints it.
    """
    out: list[KeyDoc] = []

    def walk(model: type[BaseModel], prefix: str) -> None:
        for name, field in model.model_fields.items():
            if field.exclude:
                continue  # set by the reader, not part of the file
            key = f"{prefix}.{field.alias or name}" if prefix else field.alias or name
            bare, constraints = _parts(field.annotation)
            constraints = [*field.metadata, *constraints]
            item = get_args(bare)[0] if get_origin(bare) is list and get_args(bare) else None
            sub = item if isinstance(item, type) and issubclass(item, BaseModel) else None
            if isinstance(bare, type) and issubclass(bare, BaseModel):
                out.append(KeyDoc(key, "table", "", _default(field), "",
                                  _plain(field_description(model, name) or bare.__doc__)))
                walk(bare, key)
                continue
            if sub is not None:
                sizes = [c for c in constraints if hasattr(c, "min_length")]
                count = (f"exactly {sizes[0].min_length} tables" if sizes and
                         sizes[0].min_length == sizes[0].max_length else "")
                out.append(KeyDoc(key, "list of tables", "", _default(field), count,
                                  _plain(field_description(model, name) or sub.__doc__)))
                walk(sub, f"{key}[*]")
                continue
            unit = next((u for end, u in _UNIT_SUFFIXES if name.endswith(end)), "")
            words = _bounds(constraints)
            plausible = _plausible(key)
            if plausible:
                words.append(plausible)
            if key in _RELATIONS:
                words.append(_RELATIONS[key])
            out.append(KeyDoc(key, _kind(bare, constraints), unit, _default(field),
                              "; ".join(words), _plain(field_description(model, name))))

    walk(Machine, "")
    return out
