"""The command group and how each failure ends (:func:`failure`).

:func:`railspectrum.cli.main` runs the group; this module is imported by it once the
signal handling is in place (it imports click and, through the commands, the rest).
"""

from __future__ import annotations

import errno
from dataclasses import dataclass

import click

# The command modules by module (railspectrum.cli.run stays the module, not the command).
from railspectrum.cli import chart as _chart
from railspectrum.cli import check as _check
from railspectrum.cli import point as _point
from railspectrum.cli import run as _run
from railspectrum.cli import study as _study
from railspectrum.cli import tools as _tools
from railspectrum.cli.signals import Interrupted, interrupted_line
from railspectrum.errors import CheckFailed, ExitStatus, InputError, MachineFileError
from railspectrum.io.files import OutputBusy, OutputRefused

__all__ = ["Session", "cli", "failure"]

#: What newer click raises for ``railspectrum`` without a command (its message is the help).
_NO_ARGS_IS_HELP = getattr(click.exceptions, "NoArgsIsHelpError", None)


@dataclass
class Session:
    """What :func:`railspectrum.cli.main` needs to know of the options once the command
    has ended."""

    traceback: bool = False


def _traceback_option(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if value and isinstance(ctx.obj, Session):
        ctx.obj.traceback = True


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="railspectrum")
@click.option("--traceback", is_flag=True, expose_value=False, is_eager=True,
              callback=_traceback_option,
              help="Show the full traceback of any error (also: RAILSPECTRUM_DEBUG=1).")
def cli() -> None:
    """Allowable loads and rail-wheel load spectra of a railroad excavator.

    MACHINE is a machine file (TOML) or the name of a built-in machine
    (see `railspectrum machines`); without it, the built-in 22 t machine.
    """


for _command in (_check.machines, _check.keys, _run.run, _point.point, _chart.chart,
                 _point.draw, _check.check, _study.study, _tools.tools):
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
    if isinstance(exc, Interrupted | KeyboardInterrupt | click.exceptions.Abort):
        inner = exc.__cause__ if isinstance(exc, click.exceptions.Abort) else exc
        status, line = interrupted_line(inner if isinstance(inner, BaseException) else exc)
        return status, [line]
    if _NO_ARGS_IS_HELP is not None and isinstance(exc, _NO_ARGS_IS_HELP):
        return ExitStatus.BAD_INPUT, exc.format_message().splitlines()  # the help, as it is
    if isinstance(exc, click.ClickException):
        return ExitStatus.BAD_INPUT, [_error_line(exc.format_message())]
    if isinstance(exc, MachineFileError):
        return ExitStatus.BAD_INPUT, [_error_line(line) for line in exc.lines()]
    if isinstance(exc, InputError | OutputRefused):
        return ExitStatus.BAD_INPUT, [_error_line(str(exc))]
    if isinstance(exc, OutputBusy):
        return ExitStatus.FAILED, [_error_line(str(exc))]
    if isinstance(exc, CheckFailed):
        return ExitStatus.FAILED, [_one_line(f"railspectrum: check failed: {line}")
                                   for line in exc.lines()]
    if isinstance(exc, MemoryError):
        return ExitStatus.FAILED, [_error_line("not enough memory for this (the estimate "
                                               "was below the limit); give fewer --positions, "
                                               "slew angles or chart cells")]
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        reason = exc.strerror or str(exc)
        if exc.errno == errno.ENOSPC and not exc.filename:
            reason = "No space left on device"
        return ExitStatus.FAILED, [_error_line(f"{where}{reason}")]
    message = str(exc)
    what = f"{type(exc).__name__}: {message}" if message else type(exc).__name__
    hint = "" if traceback_shown else " (run again with --traceback for the details)"
    return ExitStatus.INTERNAL, [_one_line(f"railspectrum: internal error, please report: "
                                           f"{what}{hint}")]


def _one_line(text: str) -> str:
    return " ".join(text.splitlines())


def _error_line(message: str) -> str:
    return _one_line(f"railspectrum: error: {message}")



