"""Computing the variants of a study: what a worker does with a batch.

:func:`compute_batch` evaluates a batch of variants and returns one row per variant: the
variant's number, the headline results of its sweep (:data:`RESULT_COLUMNS`, the names and
meanings of ``summary.json``) and ``error``, the one-line reason a variant is impossible
(then the results are null). It runs in a worker process of a Dask cluster, or in the
study's own process; it imports neither Dask nor anything that writes files.

What variants share is computed once, in small caches of the worker process:

* the arm poses of the stroke grid (and those inside the working field) do not depend on
  the masses, the cylinders' bores and pressures, the track or the safety factors, nor on
  the payload or the support model: variants that differ only in such variables share
  them (one entry per distinct geometry);
* variants that differ only in conditions (``payload_kg``, ``support``, ``duty``) have the
  same machine: it is built and validated once, checked once (the gate of
  :func:`railspectrum.check.gate_problems`), and the engine's slew-independent part
  (:class:`railspectrum.engine.Engine`) is set up once per support model and duty — the
  payload enters only when the engine is evaluated.

Each variant is then evaluated exactly as :func:`railspectrum.sweep.run_sweep` evaluates
it and reduced to its headline alone (:func:`railspectrum.sweep.sweep_headline`), so that
a variant's row is the same, bit for bit, as the summary of ``run_sweep`` on its machine
alone (tests/test_study_fast.py).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import socket
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from railspectrum._version import __version__
from railspectrum.check import gate_problems
from railspectrum.engine import LIMITS, Engine
from railspectrum.errors import InputError, MachineFileError
from railspectrum.kinematics import ArmPose, arm_pose
from railspectrum.machine import Machine, validate_machine
from railspectrum.study.variables import Variable, variant_inputs
from railspectrum.sweep import (
    Reducer,
    SweepSettings,
    block_columns,
    first_of_direction,
    iter_blocks,
    load_kg_of,
    resolve_settings,
    run_sweep,
    slew_mask,
    stroke_grid,
    sweep_headline,
    sweep_summary_dict,
    working_positions,
)

__all__ = [
    "RESULT_COLUMNS",
    "BatchResult",
    "StudyTask",
    "code_fingerprint",
    "compute_batch",
    "headline",
    "sweep_summary",
    "variant_headline",
]

#: Headline results of a variant: column → kind (``float``, ``int`` or ``text``). The
#: names are those of ``summary.json``'s ``results`` (and ``settings``) flattened.
RESULT_COLUMNS: dict[str, str] = {
    "largest_wheel_load_kN": "float",
    "largest_wheel_load_support": "text",
    "largest_wheel_load_slew_deg": "float",
    "smallest_allowable_mass_kg": "float",
    "smallest_allowable_mass_limited_by": "text",
    "largest_allowable_mass_kg": "float",
    **{f"limited_by_share_{name}": "float" for name in LIMITS},
    "permitted_share": "float",
    "within_wheel_limit_share": "float",
    "largest_track_force_kN": "float",
    "positions_in_working_field": "int",
}

#: Poses kept per worker process (distinct geometries); each is about 1 MB for 4,913
#: positions.
POSE_CACHE_SIZE = 8
FloatArray = NDArray[np.float64]

#: The poses of the latest geometries (and those of the whole grid, the machine check's),
#: with the lock of the threads that share them. Module-level because they are the worker
#: process's: a Dask worker runs the batches of a study one task after another, each
#: unpickled afresh, and the process is what they share (a key is the geometry, not a
#: hashable machine, so no functools cache).
_POSES: OrderedDict[tuple[Any, ...], tuple[ArmPose, int]] = OrderedDict()
_GRID_POSES: OrderedDict[tuple[Any, ...], ArmPose] = OrderedDict()
_POSES_LOCK = threading.Lock()
#: Machines kept per worker process (distinct machine-file values), each with its check
#: and its engines (about 0.5 MB each for 2,197 positions).
MACHINE_CACHE_SIZE = 16


@functools.cache
def code_fingerprint() -> str:
    """sha256 over the source of the modules that compute a variant, and numpy's version.

    Two processes with the same fingerprint compute the same bytes; a study refuses
    workers with another one, and a resumed study parts computed by another one.
    """
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256(f"railspectrum {__version__}; numpy {np.__version__}".encode())
    for path in sorted(root.glob("*.py")) + sorted((root / "study").glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class StudyTask:
    """What every batch of a study shares: the machine, the sweep, the variables.

    Attributes
    ----------
    machine_raw
        The machine as the dictionary of its file (``model_dump(exclude_unset=True)``).
    machine_source, machine_sha256
        Its ``source_label`` and ``sha256``.
    settings
        The sweep (before the conditions among the variables).
    variables
        The variables, in the order of each variant's values.
    code
        The :func:`code_fingerprint` of the study's process.
    """

    machine_raw: dict[str, Any]
    machine_source: str
    machine_sha256: str
    settings: SweepSettings
    variables: tuple[Variable, ...]
    code: str
    key: str = field(default="", compare=False)

    @classmethod
    def of(cls, machine: Machine, settings: SweepSettings,
           variables: tuple[Variable, ...]) -> StudyTask:
        """The task of a study of ``machine``."""
        raw = machine.model_dump(exclude_unset=True)
        key = hashlib.sha256(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()
        return cls(raw, machine.source_label, machine.sha256, settings, variables,
                   code_fingerprint(), key)


@dataclass(frozen=True)
class BatchResult:
    """The rows of a batch and how long they took.

    Attributes
    ----------
    rows
        Column → one value per variant: ``variant``, the variables are not included, the
        :data:`RESULT_COLUMNS` and ``error``.
    compute_s
        Time spent computing in the worker, s.
    worker
        ``host:pid`` of the process that computed it.
    peak_rss_mb
        The worker process's peak resident memory so far, MB (NaN where unknown).
    """

    rows: dict[str, list[Any]]
    compute_s: float
    worker: str
    peak_rss_mb: float = math.nan


class WrongWorker(RuntimeError):
    """A worker whose code differs from the study's (its results could differ)."""


def _geometry_key(task: StudyTask, settings: SweepSettings, values: tuple[Any, ...]
                  ) -> tuple[Any, ...]:
    """What a variant's poses depend on: the machine, the grid and its geometry variables
    (each by its key: the caches serve every study the process computes)."""
    geometry = tuple((var.key, v) for var, v in zip(task.variables, values, strict=True)
                     if var.geometry)
    return (task.key, task.machine_source, task.machine_sha256, settings.per_cylinder,
            geometry)


def _read_only(pose: ArmPose) -> ArmPose:
    for arrays in (pose.u, pose.v):
        for a in arrays.values():
            a.flags.writeable = False
    for a in (pose.strokes_mm, pose.theta_rad, pose.phi_rad):
        a.flags.writeable = False
    return pose


def _cached(cache: OrderedDict[Any, Any], key: Any, make: Any, size: int) -> Any:
    """``cache[key]``, made by ``make()`` where missing; the least recently used entry
    beyond ``size`` is dropped (a worker may run batches in several threads)."""
    with _POSES_LOCK:
        hit = cache.get(key)
        if hit is not None:
            cache.move_to_end(key)
            return hit
    made = make()
    with _POSES_LOCK:
        cache[key] = made
        if len(cache) > size:
            cache.popitem(last=False)
    return made


def _pose(task: StudyTask, machine: Machine, settings: SweepSettings,
          values: tuple[Any, ...]) -> tuple[ArmPose, int]:
    def make() -> tuple[ArmPose, int]:
        pose, grid = working_positions(machine, settings.per_cylinder)
        return _read_only(pose), grid

    hit: tuple[ArmPose, int] = _cached(_POSES, _geometry_key(task, settings, values), make,
                                       POSE_CACHE_SIZE)
    return hit


def _grid_pose(task: StudyTask, machine: Machine, settings: SweepSettings,
               values: tuple[Any, ...]) -> ArmPose:
    """The arm poses of the whole stroke grid (the machine check's), per geometry."""
    def make() -> ArmPose:
        return _read_only(arm_pose(machine, stroke_grid(machine, settings.per_cylinder)))

    hit: ArmPose = _cached(_GRID_POSES, _geometry_key(task, settings, values), make,
                           POSE_CACHE_SIZE)
    return hit


class SharedLimitsEngine(Engine):
    """An :class:`~railspectrum.engine.Engine` that keeps the hydraulic limits of the last
    slew angles it evaluated, with their least and its code (read-only): they depend on
    the machine, the duty and the angles, not on the load, so the variants that share a
    machine and differ in their payload (one engine, :func:`variant_headline`) form them
    once — on cant or a gradient, where they depend on the slew angle, about a third of a
    variant's time. The same arrays, from the same call, for the same angles (their
    bytes)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._kept: tuple[bytes, tuple[FloatArray, FloatArray, NDArray[np.int8]]] | None = None

    def hydraulic_least(self, slew_rad: FloatArray
                        ) -> tuple[FloatArray, FloatArray, NDArray[np.int8]]:
        key = np.asarray(slew_rad, dtype=float).tobytes()
        kept = self._kept
        if kept is not None and kept[0] == key:
            return kept[1]
        least = super().hydraulic_least(slew_rad)
        for a in least:
            if a.flags.writeable:
                a.flags.writeable = False
        self._kept = (key, least)
        return least


@dataclass
class _MachineEntry:
    """A machine of a study's variants, what variants that share it share: the machine
    (or the reason it is impossible), its check, and its engines with the slew angles they
    sweep (by support model, duty and the angles asked for)."""

    machine: Machine | None
    error: ValueError | None = None
    problems: list[str] | None = None
    sweeps: dict[tuple[Any, ...], tuple[Engine, FloatArray, SweepSettings]] = field(
        default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)


_MACHINES: OrderedDict[tuple[Any, ...], _MachineEntry] = OrderedDict()


def _machine_entry(task: StudyTask, base: Machine, values: tuple[Any, ...]) -> _MachineEntry:
    """The machine of a variant's machine-file values, built once per worker process."""
    keys = [(var, v) for var, v in zip(task.variables, values, strict=True)
            if not var.is_condition]
    machine_values = tuple(v for _, v in keys)
    # The machine, its values by key, and the grid its check and engines are made on.
    key = (task.key, task.machine_source, task.machine_sha256, task.settings.per_cylinder,
           tuple((var.key, v) for var, v in keys))

    def make() -> _MachineEntry:
        try:
            machine, _ = variant_inputs(base, task.machine_raw, task.settings,
                                        tuple(var for var, _ in keys), machine_values)
        except ValueError as exc:  # the machine itself is impossible
            return _MachineEntry(None, exc.with_traceback(None))
        return _MachineEntry(machine)

    entry: _MachineEntry = _cached(_MACHINES, key, make, MACHINE_CACHE_SIZE)
    return entry


def variant_headline(task: StudyTask, base: Machine, values: tuple[Any, ...]
                     ) -> dict[str, Any]:
    """The :data:`RESULT_COLUMNS` of one variant: what :func:`headline` makes of
    ``run_sweep`` on the variant's machine and settings after the gate, from what the
    variants sharing its machine or geometry share (the module docstring).

    Raises
    ------
    ValueError
        Why the variant is impossible, in the order of the plain computation: its
        machine, its conditions, the machine check, the sweep (no position in the working
        field, no slew angle in its range).
    """
    entry = _machine_entry(task, base, values)
    if entry.machine is None:
        assert entry.error is not None
        raise entry.error.with_traceback(None)
    conditions = [(var, v) for var, v in zip(task.variables, values, strict=True)
                  if var.is_condition]
    machine, settings = variant_inputs(entry.machine, task.machine_raw, task.settings,
                                       tuple(var for var, _ in conditions),
                                       tuple(v for _, v in conditions))
    with entry.lock:
        if entry.problems is None:
            entry.problems = gate_problems(machine, settings.per_cylinder,
                                           pose=_grid_pose(task, machine, settings, values))
    if entry.problems:  # a machine that fails check is not computed
        raise InputError(f"machine failed check: {entry.problems[0]}")
    settings = resolve_settings(machine, settings)  # the circle this variant needs
    key = (settings.support, settings.duty, settings.slew_deg)
    with entry.lock:
        prepared = entry.sweeps.get(key)
    if prepared is None:
        pose, _ = _pose(task, machine, settings, values)
        asked = np.asarray(settings.slew_deg, dtype=float)
        slews = asked[slew_mask(machine, asked) & first_of_direction(asked)]
        if pose.size == 0 or slews.size == 0:  # run_sweep says why
            return headline(run_sweep(machine, settings, keep_positions=False).summary)
        prepared = (SharedLimitsEngine(machine, pose, support=settings.support,
                                       duty=settings.duty), slews, settings)
        with entry.lock:
            entry.sweeps[key] = prepared
    engine, slews, _ = prepared
    reducer = Reducer(engine, spectrum=False)
    for block in iter_blocks(engine, slews, load_kg_of(machine, settings)):
        reducer.add(block)
    return headline(sweep_headline(machine, settings, engine, reducer))


def sweep_summary(machine: Machine, settings: SweepSettings,
                  pose: tuple[ArmPose, int] | None = None) -> dict[str, Any]:
    """``run_sweep(machine, settings).summary``, from arm poses already computed.

    Parameters
    ----------
    machine, settings
        As for :func:`railspectrum.sweep.run_sweep`.
    pose
        ``working_positions(machine, settings.per_cylinder)`` of a machine with the same
        geometry (``None``: computed here).

    Returns
    -------
    dict
        The summary, equal to that of ``run_sweep`` (the same steps on the same arrays).

    Raises
    ------
    ValueError
        As ``run_sweep`` does: no position in the working field, no slew angle in its range.
    """
    settings = resolve_settings(machine, settings)  # the circle this variant needs
    pose_, grid = working_positions(machine, settings.per_cylinder) if pose is None else pose
    asked = np.asarray(settings.slew_deg, dtype=float)
    slews = asked[slew_mask(machine, asked) & first_of_direction(asked)]
    if pose_.size == 0 or slews.size == 0:  # run_sweep says why
        return run_sweep(machine, settings, keep_positions=False).summary
    engine = Engine(machine, pose_, support=settings.support, duty=settings.duty)
    reducer = Reducer(engine)
    for block in iter_blocks(engine, slews, load_kg_of(machine, settings)):
        reducer.add(block, block_columns(engine, block))
    return sweep_summary_dict(machine, settings, engine, grid, reducer, slews)


def headline(summary: dict[str, Any]) -> dict[str, Any]:
    """The :data:`RESULT_COLUMNS` of a sweep's summary (``None`` where it has none)."""
    r = summary["results"]
    wheel = r["largest_wheel_load_kN"]
    low, high = r["smallest_allowable_mass_kg"], r["largest_allowable_mass_kg"]
    row: dict[str, Any] = {
        "largest_wheel_load_kN": wheel["value"],
        "largest_wheel_load_support": wheel.get("support"),
        "largest_wheel_load_slew_deg": wheel.get("slew_deg"),
        "smallest_allowable_mass_kg": low["value"],
        "smallest_allowable_mass_limited_by": low.get("limited_by"),
        "largest_allowable_mass_kg": high["value"],
    }
    for name in LIMITS:  # a track limit of a machine without a structure governs nowhere
        row[f"limited_by_share_{name}"] = r["limited_by_share"].get(name, 0.0)
    row["permitted_share"] = r["payload"]["permitted_share"] if "payload" in r else None
    row["within_wheel_limit_share"] = r["wheel_load_limit"]["within_share"] \
        if "wheel_load_limit" in r else None
    row["largest_track_force_kN"] = r["largest_track_force_kN"]["value"]
    row["positions_in_working_field"] = summary["settings"]["positions_in_working_field"]
    return row


_BASES: OrderedDict[tuple[Any, ...], Machine] = OrderedDict()


def _base_machine(task: StudyTask) -> Machine:
    """The study's machine, validated from its file's dictionary once per worker."""
    def make() -> Machine:
        return validate_machine(task.machine_raw, task.machine_source, task.machine_sha256)

    base: Machine = _cached(_BASES, (task.key, task.machine_source, task.machine_sha256),
                            make, 2)
    return base


def _reason(exc: ValueError) -> str:
    if isinstance(exc, MachineFileError):
        return "; ".join(f"{k}: {r}" if k else r for k, r in exc.problems)
    return " ".join(str(exc).split())


def compute_batch(task: StudyTask, variants: list[int], values: list[tuple[Any, ...]],
                  ) -> BatchResult:
    """Compute a batch of variants.

    Parameters
    ----------
    task
        The study's machine, sweep and variables.
    variants
        The variants' numbers.
    values
        Each variant's values, one per variable.

    Returns
    -------
    BatchResult
        One row per variant, in the order given. An impossible variant (its machine fails
        validation, or no position lies in its working field) has ``error`` set and null
        results; it never stops the batch.

    Raises
    ------
    WrongWorker
        If this process computes with other code than the study's process.
    """
    start = time.perf_counter()
    _tune_malloc()
    if task.code != code_fingerprint():
        raise WrongWorker(f"the worker {socket.gethostname()}:{os.getpid()} runs other "
                          f"railspectrum code than the study (fingerprint "
                          f"{code_fingerprint()[:12]}, the study's {task.code[:12]}): "
                          f"install the same version on every worker")
    base = _base_machine(task)
    rows: dict[str, list[Any]] = {"variant": [], **{c: [] for c in RESULT_COLUMNS},
                                  "error": []}
    for variant, vals in zip(variants, values, strict=True):
        rows["variant"].append(variant)
        try:
            row = variant_headline(task, base, vals)
        except ValueError as exc:  # an impossible variant: recorded, never fatal
            for c in RESULT_COLUMNS:
                rows[c].append(None)
            rows["error"].append(_reason(exc))
            continue
        for c, v in row.items():
            rows[c].append(v)
        rows["error"].append(None)
    return BatchResult(rows, time.perf_counter() - start,
                       f"{socket.gethostname()}:{os.getpid()}", _peak_rss_mb())


#: glibc's mallopt parameters, and the values a study's workers use: arrays up to 32 MiB
#: from the heap, which is trimmed only when 64 MiB lie free at its top.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_TRIM_BYTES, _MMAP_BYTES = 64 << 20, 32 << 20


@functools.cache  # once per process
def _tune_malloc() -> None:
    """Undo, in a Dask worker, the allocator setting that makes the engine slow.

    Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (so that freed
    memory goes back to the system at once). Setting it turns off glibc's adaptive mmap
    threshold: every array above 128 KiB is then a fresh ``mmap`` whose pages fault in on
    first touch, and a sweep takes about 1.6 times as long. Where that variable is set, the
    thresholds are set as the adaptive scheme would grow them (:data:`_MMAP_BYTES`,
    :data:`_TRIM_BYTES`); a worker then keeps at most that much freed memory. Elsewhere
    (this process, a worker without a nanny) nothing is changed.
    """
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_BYTES)
        libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_BYTES)
    except (OSError, AttributeError):  # not glibc: nothing to undo
        pass


def _peak_rss_mb() -> float:
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return math.nan
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
