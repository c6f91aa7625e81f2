"""Running a study: batches of variants on Dask (or in this process), parts, outputs.

:func:`run_study` is what ``railspectrum study`` does:

1. the variants not yet finished (all of them, or with ``resume`` those the parts folder
   does not hold) are sorted by geometry (so that variants sharing their arm poses share
   a batch) and cut into **batches** (:func:`batch_size`): a task is a batch, long
   enough that the scheduler's overhead (about a millisecond per task) is a small part
   of it, and short enough that every worker gets several;
2. the batches run on an **executor** (:func:`open_executor`): in this process for a
   study of a few seconds; else a ``distributed.LocalCluster`` of one single-threaded
   worker process per core (the engine is numpy-bound and partly holds the GIL); or the
   Dask cluster whose scheduler is named by ``scheduler`` (``tcp://HOST:PORT``) or by
   ``DASK_SCHEDULER_ADDRESS``. A task that fails is retried (``retries``), and one
   whose worker dies is given to another worker by the scheduler;
3. each batch's rows are written as a part as soon as they arrive
   (:class:`~railspectrum.study.parts.PartStore`);
4. when all are done, the parts are assembled, sorted by variant, and ``study.parquet``,
   ``study.nc``, ``study.html`` and ``manifest.json`` are staged and moved into the
   output folder together (:class:`railspectrum.io.StagedOutput`); the parts folder is
   removed.

The output folder and the parts folder are the study's from its start: both are locked
before anything is computed (a second study or a run into them is refused with the pid of
this one), and a folder that is not a study's (a run's, a user's) is refused then, not
after the work. A local cluster keeps its scratch space inside the staging, and its
workers leave interrupts to this process (:mod:`railspectrum.study.worker`).

The rows do not depend on the executor, the number of workers or the order in which
batches finish: each variant is computed alone, by the same code
(:func:`~railspectrum.study.compute.code_fingerprint`), and the rows are sorted.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import re
import signal
import socket
import time
import uuid
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from railspectrum._version import __version__
from railspectrum.errors import InputError
from railspectrum.io import STUDY_FOLDER, StagedOutput, atomic_path, folder_lock
from railspectrum.memory import DEFAULT_MEMORY_FRACTION, format_bytes, physical_memory_bytes
from railspectrum.study.compute import RESULT_COLUMNS, BatchResult, StudyTask, compute_batch
from railspectrum.study.output import column_kinds, study_schema, write_outputs
from railspectrum.study.parts import PartsDiskFull, PartStore, parts_folder
from railspectrum.study.spec import Study
from railspectrum.study.where import Where, parse_where, select
from railspectrum.sweep import FULL_CIRCLE_SLEWS, sweep_memory_bytes

__all__ = [
    "RETRIES",
    "StudyFailed",
    "StudyInterrupted",
    "StudyRun",
    "batch_size",
    "column_kinds",
    "open_executor",
    "run_study",
    "study_schema",
]

#: How often a batch whose task raised is tried again.
RETRIES = 2
#: Seconds of work a batch is sized for.
TARGET_BATCH_S = 1.0
#: Batches per worker at least (load balance, and what an interruption loses).
BATCHES_PER_WORKER = 4
#: Largest batch, variants.
MAX_BATCH = 1000
#: Parts (one per batch) a study aims to stay under: a larger study gets larger batches.
MAX_PARTS = 5000
#: A study estimated to take less than this in one process runs in it, s (a local
#: cluster takes a few seconds to start).
SYNC_BELOW_S = 5.0
#: Seconds to wait for a scheduler, and for its first worker.
CONNECT_TIMEOUT_S = 10
WORKER_TIMEOUT_S = 60


class StudyInterrupted(KeyboardInterrupt):
    """A study stopped by Ctrl-C or a signal; its finished parts are kept for ``--resume``.

    Attributes
    ----------
    done, total
        Variants finished (kept in the parts folder), and in all.
    parts
        The parts folder.
    cause
        The interrupt itself (a :class:`KeyboardInterrupt`, or the command line's
        exception for a signal, with its ``signum``).
    """

    def __init__(self, done: int, total: int, parts: Path,
                 cause: BaseException | None = None) -> None:
        super().__init__(done, total, parts)
        self.done, self.total, self.parts, self.cause = done, total, parts, cause

    @property
    def signum(self) -> int:
        """The signal that stopped the study (SIGINT for Ctrl-C)."""
        return int(getattr(self.cause, "signum", signal.SIGINT))


class StudyFailed(Exception):
    """A study that cannot go on (a batch that kills every worker it is given to)."""


@dataclass(frozen=True)
class Batch:
    """Variants computed together in one task.

    Attributes
    ----------
    number
        The batch's number in this run.
    variants
        The variants' numbers.
    values
        Each variant's values, one per variable (Python scalars).
    """

    number: int
    variants: list[int]
    values: list[tuple[Any, ...]]


@dataclass
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    study
        The study.
    table
        ``study.parquet``: one row per variant, sorted by variant.
    wheres, selected
        The ``--where`` constraints and the rows that meet them.
    written
        The files written into the output folder.
    computed, resumed
        Variants computed in this run, and found finished in the parts folder.
    executor, workers
        Where the batches ran, and on how many worker threads.
    batches
        Batches computed in this run.
    setup_s
        Seconds to start (or connect to) the cluster.
    wall_s
        Seconds from the first batch given out to the last result.
    compute_s
        Seconds the workers spent computing batches (summed over workers).
    """

    study: Study
    table: pa.Table
    wheres: tuple[Where, ...]
    selected: NDArray[np.bool_]
    written: list[Path]
    computed: int
    resumed: int
    executor: str
    workers: int
    batches: int
    setup_s: float
    wall_s: float
    compute_s: float
    worker_rss_mb: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Each worker's peak resident memory after its first batch and after its last, MB."""

    @property
    def workers_seen(self) -> set[str]:
        """The worker processes that computed batches (``host:pid``)."""
        return set(self.worker_rss_mb)

    @property
    def invalid(self) -> int:
        """Variants with an error."""
        return int(self.table.num_rows - self.table.column("error").null_count)

    @property
    def overhead_share(self) -> float:
        """1 − compute time / worker time (worker time = workers × wall time), or NaN."""
        if self.wall_s <= 0 or not self.computed:
            return math.nan
        return 1.0 - self.compute_s / (self.workers * self.wall_s)


def study_fingerprint(study: Study, task: StudyTask) -> str:
    """What a study's parts depend on: machine, sweep, variables, design and code."""
    digest = hashlib.sha256()
    s = study.settings
    digest.update(json.dumps({
        "code": task.code, "machine": task.key,
        "settings": [None if s.slew_deg is None else list(s.slew_deg), s.per_cylinder,
                     s.support, s.payload_kg],
        "variables": [[v.key, v.kind] for v in study.variables]}).encode())
    for col in study.columns:
        if col.dtype == object:
            digest.update("\0".join(map(str, col.tolist())).encode() + b"\1")
        else:
            digest.update(np.ascontiguousarray(col).tobytes() + b"\1")
    return digest.hexdigest()


def variant_seconds(study: Study) -> float:
    """A rough estimate of one variant's time on one core, s (for sizing batches and the
    automatic choice of executor): about 1.5 ms of set-up (a machine of its own: built,
    checked, its engine set up) and 50 ns a configuration (measured: the 46 × 2,197 of
    benchmarks/study.py's variants take about 4–6 ms)."""
    slews = len(study.settings.slew_deg or ()) or FULL_CIRCLE_SLEWS
    configurations = slews * study.settings.per_cylinder ** 3
    return 1.5e-3 + 5e-8 * configurations


def batch_size(study: Study, variants: int, workers: int) -> int:
    """Variants per batch: about :data:`TARGET_BATCH_S` of work and at least
    :data:`BATCHES_PER_WORKER` batches per worker, but no more than :data:`MAX_PARTS`
    batches in all; at most :data:`MAX_BATCH` variants."""
    by_time = max(1, round(TARGET_BATCH_S / variant_seconds(study)))
    by_balance = max(1, math.ceil(variants / (BATCHES_PER_WORKER * max(workers, 1))))
    by_parts = math.ceil(variants / MAX_PARTS)
    return max(1, min(max(min(by_time, by_balance), by_parts), MAX_BATCH))


def plan_batches(study: Study, todo: NDArray[np.int64], size: int) -> list[NDArray[np.int64]]:
    """Cut the variants ``todo`` into batches of at most ``size`` (nearly equal), sorted by
    geometry, then by the other machine-file keys, so that variants sharing their poses,
    and those sharing their machine (another payload, support model or duty), share a
    batch; each as variant numbers."""
    variables = study.variables
    keys = [j for j, v in enumerate(variables) if v.geometry] + \
        [j for j, v in enumerate(variables) if not v.geometry and not v.is_condition]
    if keys and todo.size:
        codes = [np.unique(study.columns[j][todo], return_inverse=True)[1].ravel()
                 for j in keys]
        todo = todo[np.lexsort([todo, *reversed(codes)])]
    count = math.ceil(todo.size / size) if todo.size else 0
    return list(np.array_split(todo, count)) if count else []


def _batches(study: Study, plan: list[NDArray[np.int64]]) -> Iterator[Batch]:
    """The batches of a plan, their values made only when they are given out."""
    for k, ids in enumerate(plan):
        values = list(zip(*(col[ids].tolist() for col in study.columns), strict=True))
        yield Batch(k, ids.tolist(), values)


# --------------------------------------------------------------------------------------
# Executors


class Executor(Protocol):
    """Where batches run."""

    label: str

    @property
    def workers(self) -> int:
        """Worker threads."""

    def results(self, task: StudyTask, batches: Iterator[Batch]
                ) -> Iterator[tuple[Batch, BatchResult]]:
        """Each batch with its result, in the order they finish."""

    def close(self) -> None:
        """Release the workers."""


class SyncExecutor:
    """Batches computed one after the other in this process (Dask's synchronous case)."""

    label = "in this process"
    workers = 1

    def results(self, task: StudyTask, batches: Iterator[Batch]
                ) -> Iterator[tuple[Batch, BatchResult]]:
        for b in batches:
            yield b, compute_batch(task, b.variants, b.values)

    def close(self) -> None:
        pass


class DaskExecutor:
    """Batches as tasks of a Dask cluster, at most a few per worker in flight."""

    def __init__(self, client: Any, cluster: Any, label: str) -> None:
        self.client = client
        self.cluster = cluster
        self.label = label
        self._threads, self._asked = 1, -math.inf

    @property
    def workers(self) -> int:
        return max(1, int(sum(self.client.nthreads().values())))

    def _window(self) -> int:
        """Batches in flight: two per worker thread and two more (asked every 2 s, so that
        workers that join or leave are seen)."""
        now = time.monotonic()
        if now - self._asked >= 2.0:
            self._threads, self._asked = self.workers, now
        return 2 * self._threads + 2

    def results(self, task: StudyTask, batches: Iterator[Batch]
                ) -> Iterator[tuple[Batch, BatchResult]]:
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        token = uuid.uuid4().hex[:10]
        pending = batches
        running: dict[str, tuple[Batch, Any]] = {}

        def submit(b: Batch) -> Any:
            fut = self.client.submit(compute_batch, task, b.variants, b.values,
                                     key=f"railspectrum-study-{token}-{b.number}", pure=False,
                                     retries=RETRIES)
            running[fut.key] = (b, fut)
            return fut

        window = self._window()
        futures = as_completed([submit(b) for b in islice(pending, window)], loop=self.client.loop)
        try:
            for fut in futures:
                b, _ = running.pop(fut.key)
                try:
                    result = fut.result()
                except KilledWorker as exc:
                    raise StudyFailed(
                        f"a batch of {len(b.variants)} variants (from variant {b.variants[0]}) "
                        f"ended every worker it was given to ({exc}); the finished variants "
                        f"are kept: rerun with --resume (a smaller --batch-size, more memory "
                        f"per worker?)") from None
                fut.release()
                for nxt in islice(pending, max(0, self._window() - len(running))):
                    futures.add(submit(nxt))
                yield b, result
        finally:
            if running:
                self.client.cancel([f for _, f in running.values()], force=True)

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _quiet_dask() -> None:
    """Silence distributed's logging in this process (once it is imported: importing it
    configures its loggers), every logger of it, so that nothing it logs while a cluster
    starts, works or shuts down (a closed connection at an interrupt) reaches the user."""
    import distributed  # noqa: F401  (its logging configuration first)

    names = [n for n in logging.root.manager.loggerDict if n.startswith("distributed")]
    for name in {"distributed", *names}:
        logging.getLogger(name).setLevel(logging.CRITICAL)


_ADDRESS = re.compile(r"(?:tcp|tls|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*"
                      r"[A-Za-z0-9])?):([0-9]{1,5})")


def check_scheduler(scheduler: str | None) -> str | None:
    """``scheduler`` (or ``DASK_SCHEDULER_ADDRESS``) if it is ``sync``, ``local`` or an
    address ``tcp://HOST:PORT`` (also ``tls``, ``ws``, ``wss``), looked at without
    connecting; ``None``: the automatic choice.

    Raises
    ------
    InputError
        For anything else: ``tcp://::::``, an address without a port, ``tcp:///path``.
    """
    given = scheduler
    if scheduler is None:
        scheduler = os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if scheduler is None or scheduler in ("sync", "local"):
        return scheduler
    where = "--scheduler" if given is not None else "DASK_SCHEDULER_ADDRESS"
    match = _ADDRESS.fullmatch(scheduler)
    if "://" not in scheduler:
        raise InputError(f"{where} {scheduler!r}: give sync, local or the address of a Dask "
                         f"scheduler, tcp://HOST:PORT")
    if match is None or not 1 <= int(match.group(2)) <= 65535:
        raise InputError(f"{where} {scheduler!r}: not the address of a Dask scheduler: give "
                         f"tcp://HOST:PORT (a host name or address, [IPv6] in brackets, and a "
                         f"port from 1 to 65535)")
    return scheduler


def _probe(scheduler: str) -> None:
    """Refuse a ``tcp://`` address where no Dask scheduler answers within
    :data:`CONNECT_TIMEOUT_S` (a scheduler speaks first: it sends its handshake as soon as
    it accepts a connection; distributed's own client may wait for ever on a listener that
    stays silent)."""
    match = _ADDRESS.fullmatch(scheduler)
    if match is None or not scheduler.startswith("tcp://"):
        return
    host, port = match.group(1).strip("[]"), int(match.group(2))
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S) as sock:
            if not sock.recv(1):
                raise InputError(f"--scheduler {scheduler}: the connection was closed at once "
                                 f"(not a Dask scheduler?)")
    except TimeoutError:
        raise InputError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                         f"{CONNECT_TIMEOUT_S} s") from None
    except OSError as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect "
                         f"({exc.strerror or exc})") from None


def _local_workers(workers: int | None, study: Study) -> int:
    """Worker processes of a local cluster: ``workers``, or one per core, as many as half
    of this computer's memory holds (each computes one variant's sweep at a time).

    Raises
    ------
    InputError
        If ``--workers`` asks for more than that.
    """
    n = workers or _cores()
    s = study.settings
    each = sweep_memory_bytes(len(s.slew_deg or ()) or FULL_CIRCLE_SLEWS, s.per_cylinder)
    total = physical_memory_bytes()
    if total is None:
        return n
    fits = max(1, int(total * DEFAULT_MEMORY_FRACTION) // each)
    if workers is not None and n > fits:
        raise InputError(f"--workers {n}: each worker needs about {format_bytes(each)} for a "
                         f"variant's sweep, and half of the {format_bytes(total)} this "
                         f"computer has holds {fits}: give --workers {fits} or fewer")
    return min(n, fits)


def open_executor(scheduler: str | None, workers: int | None, study: Study,
                  variants: int, scratch: Path | None = None) -> Executor:
    """The executor for ``scheduler``.

    Parameters
    ----------
    scheduler
        ``"sync"`` (this process), ``"local"`` (a local cluster), an address
        ``tcp://HOST:PORT`` (a running Dask scheduler), or ``None``: the address in
        ``DASK_SCHEDULER_ADDRESS`` if set, else this process for a study estimated to take
        under :data:`SYNC_BELOW_S` seconds, else a local cluster.
    workers
        Worker processes of a local cluster (default: one per core).
    study, variants
        The study and how many variants are left (for the automatic choice).
    scratch
        Where a local cluster's workers keep their temporary files (default: Dask's
        ``dask-scratch-space`` in the temporary folder).

    Raises
    ------
    InputError
        For a scheduler that cannot be reached, has no workers, or whose workers run other
        railspectrum code.
    """
    scheduler = check_scheduler(scheduler)
    if scheduler is None:
        serial = variants * variant_seconds(study)
        cores = workers or _cores()
        scheduler = "sync" if cores < 2 or serial < SYNC_BELOW_S or variants < 2 else "local"
    if scheduler == "sync":
        return SyncExecutor()
    _quiet_dask()
    from distributed import Client

    if scheduler == "local":
        import dask
        from distributed import LocalCluster

        n = _local_workers(workers, study)
        # Without the workers' statistical profiler (a thread that samples the computing
        # thread's stack every 10 ms: about 5 % of a variant's time).
        settings: dict[str, Any] = {"distributed.worker.profile.enabled": False}
        if scratch is not None:
            settings["temporary-directory"] = str(scratch)
        with dask.config.set(settings), warnings.catch_warnings():
            # The scheduler's HTTP server takes another port where 8787 is taken (another
            # user's cluster): nothing the user needs to hear.
            warnings.filterwarnings("ignore", message="Port .* is already in use",
                                    category=UserWarning)
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None,
                                   silence_logs=logging.CRITICAL,
                                   local_directory=None if scratch is None else str(scratch),
                                   preload=["railspectrum.study.worker"])
        try:
            client = Client(cluster, set_as_default=False)
        except BaseException:
            cluster.close()
            raise
        executor = DaskExecutor(client, cluster, f"on a local cluster of {n} worker processes")
        _check_workers(executor, "local")
        return executor
    _probe(scheduler)
    try:
        client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        reason = f"no Dask scheduler answered within {CONNECT_TIMEOUT_S} s" \
            if isinstance(exc, TimeoutError) or "timed out" in str(exc).lower() else \
            f"cannot connect ({' '.join(str(exc).split())})"
        raise InputError(f"--scheduler {scheduler}: {reason}") from None
    executor = DaskExecutor(client, None, f"on the Dask cluster at {scheduler}")
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
    except (OSError, TimeoutError):
        executor.close()
        raise InputError(f"--scheduler {scheduler}: no worker joined within "
                         f"{WORKER_TIMEOUT_S} s (start some: dask worker {scheduler})") from None
    _check_workers(executor, scheduler)
    return executor


def _check_workers(executor: DaskExecutor, scheduler: str) -> None:
    """Load railspectrum in every worker (so that start-up is not timed as computing) and
    check that it is the same code as here; close the executor if not."""
    from railspectrum.study.compute import code_fingerprint

    try:
        prints = executor.client.run(code_fingerprint)
    except Exception as exc:
        executor.close()
        raise InputError(f"--scheduler {scheduler}: the workers cannot run railspectrum "
                         f"({type(exc).__name__}: {exc}); install it on every worker") from None
    except BaseException:
        executor.close()
        raise
    wrong = sorted(w for w, fp in prints.items() if fp != code_fingerprint())
    if wrong:
        executor.close()
        raise InputError(f"--scheduler {scheduler}: the workers {', '.join(wrong)} run other "
                         f"railspectrum code than this process (another version, or another "
                         f"numpy); install the same on every worker")


# --------------------------------------------------------------------------------------
# The study


def _rows(study: Study, batch: Batch, result: BatchResult) -> dict[str, list[Any]]:
    rows: dict[str, list[Any]] = {"variant": result.rows["variant"]}
    assert rows["variant"] == batch.variants
    for j, var in enumerate(study.variables):
        rows[var.key] = [v[j] for v in batch.values]
    for name in (*RESULT_COLUMNS, "error"):
        rows[name] = result.rows[name]
    return rows


def run_study(
    study: Study,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    where: tuple[str, ...] | list[str] = (),
    batch: int | None = None,
    report: bool = True,
    progress: Callable[[int, int], None] | None = None,
    on_start: Callable[[str, int, int], None] | None = None,
    note: Callable[[str], None] | None = None,
) -> StudyRun:
    """Run a study and write ``study.parquet``, ``study.nc`` and ``study.html``.

    Parameters
    ----------
    study
        The study (:func:`railspectrum.study.load_study`).
    out_dir
        The output folder; the parts of an unfinished study live beside it, in
        ``DIR.parts`` (:func:`~railspectrum.study.parts.parts_folder`).
    scheduler, workers
        Where to run (:func:`open_executor`).
    resume
        Continue an interrupted study from its parts (without it, finding them is an
        error).
    where
        Constraints ``COLUMN OP NUMBER`` (:mod:`railspectrum.study.where`): the report lists
        the variants that meet them all.
    batch
        Variants per task (default: :func:`batch_size`).
    report
        Write ``study.html`` (the pictures take a few seconds).
    progress
        Called with (variants done, variants in all) at the start and after each batch.
    on_start
        Called with the executor's description, its worker threads and the variants to
        compute, once it is up.
    note
        Called with a line for the user (a damaged part removed, to be computed again).

    Returns
    -------
    StudyRun

    Raises
    ------
    StudyInterrupted
        On Ctrl-C (or a signal turned into :class:`KeyboardInterrupt`): the finished
        variants stay in the parts folder.
    StudyFailed
        If a batch ends every worker it is given to.
    InputError
        For bad constraints, a scheduler that cannot be used, or parts of another study.
    """
    out = Path(out_dir)
    kinds = column_kinds(study)
    wheres = parse_where(where, kinds)
    check_scheduler(scheduler)
    task = StudyTask.of(study.machine, study.settings, study.variables)
    try:
        return _run_study(study, out, task, wheres, scheduler, workers, resume, batch, report,
                          progress, on_start, note)
    except PartsDiskFull as exc:  # named by the parts folder, not by the output folder
        raise exc.error from None


def _run_study(study: Study, out: Path, task: StudyTask, wheres: tuple[Where, ...],
               scheduler: str | None, workers: int | None, resume: bool, batch: int | None,
               report: bool, progress: Callable[[int, int], None] | None,
               on_start: Callable[[str, int, int], None] | None,
               note: Callable[[str], None] | None) -> StudyRun:
    total = study.size
    # The folder and the parts folder are this study's from now to the end: locked, and
    # checked (a folder of anything but a study is refused) before anything is computed.
    with StagedOutput(out, kind=STUDY_FOLDER) as stage, folder_lock(parts_folder(out)), \
            _background_report(study, wheres, report) as background:
        store = PartStore(parts_folder(out), study_fingerprint(study, task),
                          study_schema(study), resume=resume, study=study_identity(study),
                          total=total, note=note)
        run = StudyRun(study=study, table=pa.table({}), wheres=wheres,
                       selected=np.zeros(0, dtype=bool), written=[], computed=0,
                       resumed=0, executor="", workers=0, batches=0, setup_s=0.0,
                       wall_s=0.0, compute_s=0.0)
        try:
            done = store.done()
            run.resumed = int(done.size)
            todo = np.setdiff1d(np.arange(total, dtype=np.int64), done)
            if progress is not None:
                progress(int(done.size), total)
            _compute(study, task, store, todo, run, scheduler, workers, batch, progress,
                     on_start, stage.scratch("dask"))
        except BaseException as exc:
            if not store.parts():
                store.remove()
            if _is_interrupt(exc) and not isinstance(exc, StudyInterrupted):
                # what the parts hold (a part may be written and not yet counted)
                raise StudyInterrupted(store.count(), total, store.folder, exc) from None
            raise
        try:
            run.table = store.assemble(total)
            run.selected = select(run.table, wheres)
            write_outputs(study, run.table, wheres, run.selected, stage.stage, report=report,
                          background=background)
            manifest = {"kind": "study", "program": f"railspectrum {__version__}",
                        "study": study_identity(study), "variants": total,
                        "manifest": {"files": stage.manifest()}}
            with atomic_path(stage.stage / "manifest.json") as tmp:
                tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n",
                               encoding="utf-8")
            run.written = stage.commit()
        except BaseException as exc:
            if _is_interrupt(exc):  # every variant is done: --resume only writes the files
                raise StudyInterrupted(total, total, store.folder, exc) from None
            raise
        store.remove()
    return run


@contextlib.contextmanager
def _background_report(study: Study, wheres: tuple[Where, ...], report: bool
                       ) -> Iterator[Any]:
    """The child process that makes ``study.html`` (started now, before the executor's
    threads: :class:`~railspectrum.study.report.BackgroundReport`), or ``None``."""
    if not report:
        yield None
        return
    from railspectrum.study.report import BackgroundReport

    with BackgroundReport(study, wheres) as background:
        yield background


def _is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is an interrupt (Ctrl-C, or a signal the command line turned into
    an exception that is not an :class:`Exception`)."""
    return not isinstance(exc, Exception | SystemExit | GeneratorExit)


def study_identity(study: Study) -> dict[str, Any]:
    """What the parts folder and ``manifest.json`` record of a study: its file and design."""
    return {"file": study.label, "sha256": study.sha256, "design": study.kind,
            "samples": study.samples, "seed": study.seed,
            "table": None if study.table is None else str(study.table),
            "table_sha256": study.table_sha256, "variants": study.size}


def _compute(study: Study, task: StudyTask, store: PartStore, todo: NDArray[np.int64],
             run: StudyRun, scheduler: str | None, workers: int | None, batch: int | None,
             progress: Callable[[int, int], None] | None,
             on_start: Callable[[str, int, int], None] | None, scratch: Path) -> None:
    """Compute the variants ``todo`` into parts, updating ``run`` (``scratch``: the
    local cluster's temporary files)."""
    total = study.size
    if todo.size:
        t0 = time.perf_counter()
        executor = open_executor(scheduler, workers, study, int(todo.size), scratch)
        try:
            run.setup_s = time.perf_counter() - t0
            run.executor, run.workers = executor.label, executor.workers
            if on_start is not None:
                on_start(run.executor, run.workers, int(todo.size))
            plan = plan_batches(study, todo, batch or batch_size(study, int(todo.size),
                                                                  run.workers))
            t1 = time.perf_counter()
            for b, result in executor.results(task, _batches(study, plan)):
                store.write(_rows(study, b, result))
                run.computed += len(b.variants)
                run.batches += 1
                run.compute_s += result.compute_s
                first = run.worker_rss_mb.get(result.worker, (result.peak_rss_mb,))[0]
                run.worker_rss_mb[result.worker] = (first, result.peak_rss_mb)
                if progress is not None:
                    progress(run.resumed + run.computed, total)
            run.wall_s = time.perf_counter() - t1
        except BaseException:
            with contextlib.suppress(Exception):  # what stopped the study is the report
                executor.close()
            raise
        executor.close()
