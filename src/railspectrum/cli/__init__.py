"""The ``railspectrum`` command line: a thin layer over the Python API.

This module holds :func:`main`, and imports only the standard library and
:mod:`railspectrum.process`: :func:`main` installs the signal handling
(:func:`railspectrum.process.install`) before anything heavy is imported, so that an
interrupt at any moment — during the imports too — ends in one line. Until then, from the
package's first line, :func:`railspectrum.process.guard` guards the program (the console
script and ``python -m railspectrum``) the same way.
The command group and how each failure ends are in :mod:`~railspectrum.cli.group` (``cli``
and ``failure`` are also reachable here, loaded when first used); the commands are in
:mod:`~railspectrum.cli.run`, :mod:`~railspectrum.cli.point` (``point``, ``draw``),
:mod:`~railspectrum.cli.chart`, :mod:`~railspectrum.cli.check` (``machines``,
``check``) and :mod:`~railspectrum.cli.study` (``study``), the option types in
:mod:`~railspectrum.cli.params`, what they share in :mod:`~railspectrum.cli.common`.

Every failure ends in one line on standard error and an exit status
(:class:`~railspectrum.errors.ExitStatus`):

* bad input — an option, an argument, a machine file, a size beyond the memory limit, an
  output folder railspectrum may not replace: ``railspectrum: error: …``, 2;
* a machine that fails ``check``: ``railspectrum: check failed: …``, 1; a file that cannot
  be written, an output folder another railspectrum is writing, too little memory:
  ``railspectrum: error: FILE: REASON``, 1;
* an interrupt (SIGINT, SIGTERM, SIGHUP): ``railspectrum: error: interrupted (SIGTERM);
  nothing was written``, 128 + the signal (130 for Ctrl-C, 143 for SIGTERM);
* anything else is a defect of railspectrum: ``railspectrum: internal error, please
  report: TYPE: MESSAGE``, 70.

``railspectrum --traceback …`` (or ``RAILSPECTRUM_DEBUG=1``) also prints the traceback of
any failure.
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING, Any

from railspectrum import process

if TYPE_CHECKING:
    from railspectrum.cli.group import Session, cli, failure

__all__ = ["DEBUG_ENV", "Session", "cli", "failure", "main"]

#: The environment variable that, set to 1, does what ``--traceback`` does.
DEBUG_ENV = "RAILSPECTRUM_DEBUG"

_LAZY = ("Session", "cli", "failure")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from railspectrum.cli import group

        return getattr(group, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _write(line: str) -> None:
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):  # standard error closed: nothing more to say
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``railspectrum`` command: run it and return its exit status.

    Parameters
    ----------
    argv
        The arguments. ``None`` (the program itself: ``railspectrum``, ``python -m
        railspectrum``) reads ``sys.argv[1:]``, and once the command has ended a signal
        changes nothing (the process ends with the command's status); a list (a caller in
        Python, the tests) gets its signal handlers back when the command has ended.

    Returns
    -------
    int
        :class:`~railspectrum.errors.ExitStatus`: 0, or as
        :func:`~railspectrum.cli.group.failure` says.
    """
    previous = process.install()
    try:
        try:
            status = _run(argv)
        finally:
            process.disarm()  # a signal before this is raised here; after it, none is
        lost = process.lost()
        if lost is not None:  # received, and its interrupt swallowed on its way
            raise lost
    except (process.Interrupted, KeyboardInterrupt) as exc:  # while ending, or reporting
        status, line = process.interrupted_line(exc)
        _write(line)
    # No signal raises from here on: disarmed, or (after one) left to its default action.
    if argv is None:
        process.finish()
    else:
        process.restore(previous)
    return status


def _run(argv: list[str] | None) -> int:
    shown = os.environ.get(DEBUG_ENV) == "1"
    session: Any = None
    try:
        from railspectrum.cli.group import Session, cli

        session = Session(traceback=shown)
        rv = cli.main(args=argv, prog_name="railspectrum", standalone_mode=False, obj=session)
    except SystemExit as exc:  # click on a broken pipe, or sys.exit() in a library
        from railspectrum.errors import ExitStatus

        if isinstance(exc.code, str):
            _write(f"railspectrum: error: {exc.code}")
            return int(ExitStatus.FAILED)
        return int(exc.code or ExitStatus.OK)
    except (Exception, KeyboardInterrupt, process.Interrupted) as exc:
        shown = session.traceback if session is not None else shown
        if shown:
            import traceback

            traceback.print_exception(exc, file=sys.stderr)
        if isinstance(exc, process.Interrupted | KeyboardInterrupt) or \
                _is_abort(exc):
            status, line = process.interrupted_line(_cause(exc))
            _write(line)
            return status
        from railspectrum.cli.group import failure

        code, lines = failure(exc, traceback_shown=shown)
        for line in lines:
            _write(line)
        return int(code)
    from railspectrum.errors import ExitStatus
    for out, root in process.left_behind():
        _write(f"railspectrum: warning: {process.left_behind_line(out, root)}")
    return rv if isinstance(rv, int) else int(ExitStatus.OK)


def _is_abort(exc: BaseException) -> bool:
    click = sys.modules.get("click")
    return click is not None and isinstance(exc, click.exceptions.Abort)


def _cause(exc: BaseException) -> BaseException:
    """The interrupt behind click's abort (click turns a KeyboardInterrupt into one)."""
    inner = exc.__cause__ or exc.__context__
    return inner if isinstance(inner, process.Interrupted | KeyboardInterrupt) else exc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
