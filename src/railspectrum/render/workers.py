"""Worker processes of the pictures: how they start, how they leave.

The figures, the lift charts and the machine drawing are made in worker processes forked
from the run (:func:`railspectrum.render.figures.figures_in_background`), and the charts
can be started before the sweep (:class:`BackgroundCall`). This module holds what every
such process shares: whether forking is safe now (:func:`figure_start_method`) and how many
workers (:func:`figure_workers`). How a worker leaves SIGINT to the run and dies with it
(:func:`railspectrum.process.start_worker`), and the signals held while workers start
(:func:`railspectrum.process.signals_held`, the mechanism the folder's swap uses), are the
process's (:mod:`railspectrum.process`). It imports no matplotlib, so that a run can start
a child before it imports it.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from collections.abc import Callable
from typing import Any, Literal

from railspectrum.process import signals_held, start_worker

__all__ = ["MAX_WORKERS", "BackgroundCall", "StartMethod", "figure_start_method",
           "figure_workers"]

#: How :func:`figures_in_background` renders: in worker processes started this way, or
#: ``"serial"`` (in the calling process, after the block).
StartMethod = Literal["fork", "spawn", "forkserver", "serial"]

#: At most this many figure workers (fewer on fewer cores).
MAX_WORKERS = 2

def figure_workers() -> int:
    """How many worker processes render the figures: ``min(MAX_WORKERS, os.cpu_count())``."""
    return min(MAX_WORKERS, os.cpu_count() or 1)


def figure_start_method() -> StartMethod:
    """How :func:`figures_in_background` renders by default, now.

    ``"fork"`` where the platform can fork, there are two cores and no other thread of the
    process runs (``threading.active_count() == 1``): forking a process with threads can
    copy a lock that another thread holds, and the child deadlocks on it. Otherwise
    ``"serial"``. Not ``"spawn"`` or ``"forkserver"``: their workers import the caller's
    main module again (a script without an ``if __name__ == "__main__":`` guard would run
    once more in each), and each worker pays about a second of imports; with threads about
    (a progress bar, a notebook's kernel) the figures are drawn in turn instead. A caller
    that knows its main module is guarded can ask for ``"spawn"``.
    """
    if (figure_workers() >= 2 and "fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1):
        return "fork"
    return "serial"


class BackgroundCall:
    """``fun()`` computed by a forked child process while this one goes on.

    For work that needs only what exists when it starts (the lift charts need only the
    machine): started before the sweep, it uses the core that the sweep and the imports
    of the pictures leave idle. The child is started as the figure workers are
    (:func:`figure_start_method`: only where forking is safe; SIGINT left to this process,
    killed with it, :func:`railspectrum.process.start_worker`) and sends its value back
    through a pipe; no thread is left in this process, so the figure workers can still
    fork. Where forking
    is not safe, or the child fails in any way (an exception, a value that does not
    pickle, killed), :meth:`result` calls ``fun()`` here instead: the value, or the
    exception, is what calling it here gives. Use it as a context manager: on leaving,
    a child still running is killed.

    Parameters
    ----------
    fun
        A function of no arguments whose value pickles; it must not depend on which
        process runs it.
    """

    def __init__(self, fun: Callable[[], Any]) -> None:
        self._fun = fun
        self._proc: multiprocessing.process.BaseProcess | None = None
        self._conn: Any = None
        if figure_start_method() != "fork":
            return
        context = multiprocessing.get_context("fork")
        receive, send = context.Pipe(duplex=False)
        main = threading.current_thread() is threading.main_thread()
        with signals_held():
            proc = context.Process(target=_call_in_child,
                                   args=(fun, send, os.getpid() if main else None),
                                   daemon=True)
            proc.start()
        send.close()
        self._proc, self._conn = proc, receive

    @property
    def forked(self) -> bool:
        """Whether a child computes ``fun()`` (``False``: :meth:`result` computes it here)."""
        return self._proc is not None

    def result(self) -> Any:
        """The value of ``fun()``: the child's once it has sent it, else computed here."""
        proc, conn = self._proc, self._conn
        if proc is not None:
            self._proc = self._conn = None
            try:
                ok, value = conn.recv()
            except (EOFError, OSError):  # the child died without a word
                ok, value = False, None
            finally:
                conn.close()
                proc.join()
            if ok:
                return value
        return self._fun()

    def close(self) -> None:
        """Kill the child if it still runs (its value is no longer wanted)."""
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if proc is not None:
            proc.kill()
            proc.join()
            conn.close()

    def __enter__(self) -> BackgroundCall:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _call_in_child(fun: Callable[[], Any], send: Any, parent_pid: int | None) -> None:
    """The child of :class:`BackgroundCall`: ``(True, value)`` down the pipe, or
    ``(False, None)`` if anything failed (the parent then calls ``fun`` itself); never a
    traceback."""
    start_worker(parent_pid)
    try:
        try:
            message: tuple[bool, Any] = (True, fun())
            send.send(message)
        except BaseException:
            with contextlib.suppress(BaseException):
                send.send((False, None))
    finally:
        with contextlib.suppress(BaseException):
            send.close()
