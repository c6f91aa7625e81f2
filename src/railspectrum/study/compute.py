"""Computing the variants of a study: what a worker does with a batch.

:func:`compute_batch` evaluates a batch of variants and returns one row per variant: the
variant's number, the headline results of its sweep (:data:`RESULT_COLUMNS`, the names and
meanings of ``summary.json``) and ``error``, the one-line reason a variant is impossible
(then the results are null). It runs in a worker process of a Dask cluster, or in the
study's own process; it imports neither Dask nor anything that writes files.

The arm poses of the stroke grid inside the working field do not depend on the masses,
the cylinders' bores and pressures, the track or the safety factors, nor on the payload
or the support model: variants that differ only in such variables share them. They are
computed once per distinct geometry and kept in a small cache of the worker process
(:func:`sweep_summary`); everything else is computed for each variant exactly as
:func:`railspectrum.sweep.run_sweep` computes it, so that a variant's row is the same, bit
for bit, as the summary of ``run_sweep`` on its machine alone.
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

from railspectrum._version import __version__
from railspectrum.check import gate_problems
from railspectrum.engine import LIMITS, Engine
from railspectrum.errors import InputError, MachineFileError
from railspectrum.kinematics import ArmPose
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
#: The poses of the latest geometries, with the lock of the threads that share them.
#: Module-level because they are the worker process's: a Dask worker runs the batches of
#: a study one task after another, each unpickled afresh, and the process is what they
#: share (a key is the geometry, not a hashable machine, so no functools cache).
_POSES: OrderedDict[tuple[Any, ...], tuple[ArmPose, int]] = OrderedDict()
_POSES_LOCK = threading.Lock()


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


def _pose(task: StudyTask, machine: Machine, settings: SweepSettings,
          values: tuple[Any, ...]) -> tuple[ArmPose, int]:
    geometry = tuple(v for var, v in zip(task.variables, values, strict=True) if var.geometry)
    key = (task.key, settings.per_cylinder, geometry)
    with _POSES_LOCK:  # a worker may run batches in several threads
        hit = _POSES.get(key)
        if hit is not None:
            _POSES.move_to_end(key)
            return hit
    pose, grid = working_positions(machine, settings.per_cylinder)
    for arrays in (pose.u, pose.v):
        for a in arrays.values():
            a.flags.writeable = False
    for a in (pose.strokes_mm, pose.theta_rad, pose.phi_rad):
        a.flags.writeable = False
    with _POSES_LOCK:
        _POSES[key] = (pose, grid)
        if len(_POSES) > POSE_CACHE_SIZE:
            _POSES.popitem(last=False)
    return pose, grid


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
    base = validate_machine(task.machine_raw, task.machine_source, task.machine_sha256)
    rows: dict[str, list[Any]] = {"variant": [], **{c: [] for c in RESULT_COLUMNS},
                                  "error": []}
    for variant, vals in zip(variants, values, strict=True):
        rows["variant"].append(variant)
        try:
            machine, settings = variant_inputs(base, task.machine_raw, task.settings,
                                               task.variables, vals)
            problems = gate_problems(machine, settings.per_cylinder)
            if problems:  # a machine that fails check is not computed
                raise InputError(f"machine failed check: {problems[0]}")
            summary = sweep_summary(machine, settings, _pose(task, machine, settings, vals))
        except ValueError as exc:  # an impossible variant: recorded, never fatal
            for c in RESULT_COLUMNS:
                rows[c].append(None)
            rows["error"].append(_reason(exc))
            continue
        for c, v in headline(summary).items():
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
