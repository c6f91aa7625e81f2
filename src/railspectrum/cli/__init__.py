"""The ``railspectrum`` command line: a thin layer over the Python API.

This module holds the command group, :func:`main` and how each failure ends
(:mod:`railspectrum.errors`); the commands are in :mod:`~railspectrum.cli.run`,
:mod:`~railspectrum.cli.point` (``point``, ``draw``), :mod:`~railspectrum.cli.chart` and
:mod:`~railspectrum.cli.check` (``machines``, ``check``), :mod:`~railspectrum.cli.study`
(``study``), the option types in
:mod:`~railspectrum.cli.params`, what they share in :mod:`~railspectrum.cli.common`.

Every failure ends in one line on standard error and an exit status
(:class:`~railspectrum.errors.ExitStatus`):

* bad input — an option, an argument, a machine file (:class:`~railspectrum.errors.InputError`,
  :class:`~railspectrum.errors.MachineFileError`, a click usage error):
  ``railspectrum: error: …``, 2;
* a machine that fails ``check`` (:class:`~railspectrum.errors.CheckFailed`):
  ``railspectrum: check failed: …``, 1; a file that cannot be written
  (:class:`OSError`): ``railspectrum: error: FILE: REASON``, 1;
* an interrupt (Ctrl-C): 130;
* anything else is a defect of railspectrum: ``railspectrum: internal error, please
  report: TYPE: MESSAGE``, 70.

``railspectrum --traceback …`` (or ``RAILSPECTRUM_DEBUG=1``) also prints the traceback of
any failure.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from dataclasses import dataclass

import click

# The command modules by module (railspectrum.cli.run stays the module, not the command).
from railspectrum.cli import chart as _chart
from railspectrum.cli import check as _check
from railspectrum.cli import point as _point
from railspectrum.cli import run as _run
from railspectrum.cli import study as _study
from railspectrum.cli.common import err_console
from railspectrum.errors import CheckFailed, ExitStatus, InputError, MachineFileError

__all__ = ["cli", "failure", "main"]

#: The environment variable that, set to 1, does what ``--traceback`` does.
DEBUG_ENV = "RAILSPECTRUM_DEBUG"
#: What newer click raises for ``railspectrum`` without a command (its message is the help).
_NO_ARGS_IS_HELP = getattr(click.exceptions, "NoArgsIsHelpError", None)


@dataclass
class Session:
    """What :func:`main` needs to know of the options once the command has ended."""

    traceback: bool = False


def _traceback_option(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if value and isinstance(ctx.obj, Session):
        ctx.obj.traceback = True


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="railspectrum")
@click.option("--traceback", is_flag=True, expose_value=False, is_eager=True,
              callback=_traceback_option,
              help=f"Show the full traceback of any error (also: {DEBUG_ENV}=1).")
def cli() -> None:
    """Allowable loads and rail-wheel load spectra of a railroad excavator.

    MACHINE is a machine file (TOML) or the name of a built-in machine
    (see `railspectrum machines`); without it, the built-in 22 t machine.
    """


for _command in (_check.machines, _run.run, _point.point, _chart.chart, _point.draw,
                 _check.check, _study.study):
    cli.add_command(_command)


def failure(exc: BaseException, *, traceback_shown: bool = False) -> tuple[ExitStatus | int,
                                                                           list[str]]:
    """How a failure ends: the exit status and the lines for standard error.

    Parameters
    ----------
    exc
        What ended the command.
    traceback_shown
        Whether the traceback is printed too (then the internal-error line does not
        suggest ``--traceback``).

    Returns
    -------
    (ExitStatus or int, list of str)
        The status (:class:`~railspectrum.errors.ExitStatus`; 128 + the signal for an
        interrupt) and one line per problem (the help, for no command at all).
    """
    if isinstance(exc, KeyboardInterrupt | click.exceptions.Abort):
        return ExitStatus.interrupted(signal.SIGINT), [
            _error_line("interrupted; nothing was written")]
    if _NO_ARGS_IS_HELP is not None and isinstance(exc, _NO_ARGS_IS_HELP):
        return ExitStatus.BAD_INPUT, exc.format_message().splitlines()  # the help, as it is
    if isinstance(exc, click.ClickException):
        return ExitStatus.BAD_INPUT, [_error_line(exc.format_message())]
    if isinstance(exc, MachineFileError):
        return ExitStatus.BAD_INPUT, [_error_line(line) for line in exc.lines()]
    if isinstance(exc, InputError):
        return ExitStatus.BAD_INPUT, [_error_line(str(exc))]
    if isinstance(exc, CheckFailed):
        return ExitStatus.FAILED, [_one_line(f"railspectrum: check failed: {line}")
                                   for line in exc.lines()]
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return ExitStatus.FAILED, [_error_line(f"{where}{exc.strerror or exc}")]
    message = str(exc)
    what = f"{type(exc).__name__}: {message}" if message else type(exc).__name__
    hint = "" if traceback_shown else " (run again with --traceback for the details)"
    return ExitStatus.INTERNAL, [_one_line(f"railspectrum: internal error, please report: "
                                           f"{what}{hint}")]


def _one_line(text: str) -> str:
    return " ".join(text.splitlines())


def _error_line(message: str) -> str:
    return _one_line(f"railspectrum: error: {message}")


def _print(line: str) -> None:
    err_console.print(line, markup=False, emoji=False, highlight=False, soft_wrap=True)



def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``railspectrum`` command: run it and return its exit status.

    Parameters
    ----------
    argv
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        :class:`~railspectrum.errors.ExitStatus`: 0, or as :func:`failure` says.
    """
    session = Session(traceback=os.environ.get(DEBUG_ENV) == "1")
    try:
        rv = cli.main(args=argv, prog_name="railspectrum", standalone_mode=False, obj=session)
    except SystemExit as exc:  # click on a broken pipe, or sys.exit() in a library
        if isinstance(exc.code, str):
            _print(_error_line(exc.code))
            return int(ExitStatus.FAILED)
        return int(exc.code or ExitStatus.OK)
    except (Exception, KeyboardInterrupt) as exc:
        if session.traceback:
            traceback.print_exception(exc, file=sys.stderr)
        status, lines = failure(exc, traceback_shown=session.traceback)
        for line in lines:
            _print(line)
        return int(status)
    return rv if isinstance(rv, int) else int(ExitStatus.OK)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
