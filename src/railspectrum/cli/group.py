"""The command group and how each failure ends (:func:`failure`).

:func:`railspectrum.cli.main` runs the group; this module is imported by it once the
signal handling is in place (it imports click; each command's module, and through it the
rest, is imported only when that command runs: :data:`COMMANDS`).
"""

from __future__ import annotations

import errno
from dataclasses import dataclass
from gettext import gettext
from types import ModuleType

import click

from railspectrum.errors import CheckFailed, ExitStatus, InputError, MachineFileError
from railspectrum.io.files import OutputBusy, OutputRefused
from railspectrum.process import Interrupted, interrupted_line

__all__ = ["Session", "cli", "failure"]

def _short_help(text: str, max_length: int = 45) -> str:
    """A command's help condensed to ``max_length`` characters, as click condenses the help
    of a loaded command (the first sentence, or the words that fit and "..."): the commands
    not yet imported are listed the same way. Click's own helper for this is private and
    deprecated, so its rule is written here."""
    end = text.find("\n\n")
    words = (text[:end] if end != -1 else text).split()
    if words and words[0] == "\b":
        words = words[1:]
    if not words:
        return ""
    total, last, i = 0, len(words) - 1, 0
    for i, word in enumerate(words):
        total += len(word) + (i > 0)
        if total > max_length:
            break
        if word[-1] == ".":
            return " ".join(words[: i + 1])
        if total == max_length and i != last:
            break
    else:
        return " ".join(words)
    total += len("...")
    while i > 0:
        total -= len(words[i]) + (i > 0)
        if total <= max_length:
            break
        i -= 1
    return " ".join(words[:i]) + "..."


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


#: Each command: the module that defines it (as the attribute of its name) and the first
#: paragraph of its help, which ``railspectrum --help`` shortens as click does, without
#: importing the module (tests/test_cli.py checks it against the command's own help).
COMMANDS: dict[str, tuple[str, str]] = {
    "machines": ("check", "List the built-in machines, or write one into a file "
                          "(--export NAME FILE)."),
    "keys": ("check", "Every key of a machine file: its kind, unit, default, bounds and "
                      "meaning."),
    "run": ("run", "Sweep the whole working space: tables, figures, lift chart, report and "
                   "explorer."),
    "point": ("point", "Evaluate one configuration: allowable load, reduced force and "
                       "moment, wheel loads."),
    "chart": ("chart", "Rated lift-capacity charts (ISO 10567): chart.csv and a PNG per "
                       "duty, in its own folder."),
    "draw": ("point", "Draw the machine: side view in the boom plane and plan of the wheels "
                      "with their loads."),
    "check": ("check", "Check a machine: masses, forces, ranges, and whether it can work. "
                       "Exit 1 if not."),
    "study": ("study", "Run a study: many variants of a machine, each swept over its working "
                       "space."),
    "calibrate": ("calibrate", "Fit a machine file's unknown keys to a published lift "
                               "chart: calibrated.toml, with σ."),
    "replay": ("replay", "Replay a rated-capacity indicator's log: wheel loads, rainflow "
                         "cycles, equivalent loads."),
    "tools": ("tools", "Evaluate each tool of a catalogue, carrying its rated payload, over "
                       "the working space."),
}


def _command_module(module: str) -> ModuleType:
    """The module ``railspectrum.cli.MODULE`` of :data:`COMMANDS`, imported now (each
    import written out, so that tests/test_layers.py sees it)."""
    if module == "check":
        from railspectrum.cli import check

        return check
    if module == "run":
        from railspectrum.cli import run  # the module, not the command

        return run
    if module == "point":
        from railspectrum.cli import point

        return point
    if module == "chart":
        from railspectrum.cli import chart

        return chart
    if module == "study":
        from railspectrum.cli import study

        return study
    if module == "tools":
        from railspectrum.cli import tools

        return tools
    if module == "replay":
        from railspectrum.cli import replay

        return replay
    if module == "calibrate":
        from railspectrum.cli import calibrate

        return calibrate
    raise KeyError(module)


class _LazyGroup(click.Group):
    """A group that imports a command's module only when the command is used (click's
    lazy-loading pattern): ``railspectrum run`` does not load chart, study or tools."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*COMMANDS, *self.commands})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in COMMANDS:
            command = getattr(_command_module(COMMANDS[cmd_name][0]), cmd_name)
            assert isinstance(command, click.Command) and command.name == cmd_name
            self.add_command(command)
        return self.commands.get(cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands and their short help, as :meth:`click.Group.format_commands` (no
        command is hidden) but from :data:`COMMANDS` for those not loaded."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(name) for name in names)
        rows = [(name, self.commands[name].get_short_help_str(limit) if name in self.commands
                 else _short_help(COMMANDS[name][1], limit)) for name in names]
        with formatter.section(gettext("Commands")):
            formatter.write_dl(rows)


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="railspectrum")
@click.option("--traceback", is_flag=True, expose_value=False, is_eager=True,
              callback=_traceback_option,
              help="Show the full traceback of any error (also: RAILSPECTRUM_DEBUG=1).")
def cli() -> None:
    """Allowable loads and rail-wheel load spectra of a railroad excavator.

    MACHINE is a machine file (TOML) or the name of a built-in machine
    (see `railspectrum machines`); without it, the built-in 22 t machine.
    """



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
                                   for line in exc.lines()] + (
            [_one_line(f"railspectrum: {exc.hint}")] if exc.hint else [])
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



